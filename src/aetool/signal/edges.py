"""Edges of a pulse channel (toothed wheel, encoder, TDC and cam markers), streamed.

The channel is read in blocks of bounded size; a Schmitt trigger (hysteresis between a low
and a high threshold) runs over each block with its state carried over, so an edge that
straddles two blocks is found once and a multi-MHz channel is never held in memory. Edge
times are sub-sample: the crossing of the mid level is interpolated linearly between the two
samples around it. Contact bounce and noise on slow edges are handled twice: by the
hysteresis (a bounce that does not go back below the low threshold is not an edge) and by a
minimum period between accepted edges.

Thresholds (:func:`thresholds`):

- ``"auto"`` with ``tracking`` (crank wheels): the thresholds follow the signal's **local
  envelope** — robust high and low levels over about two tooth pitches (percentiles of
  sub-block extremes, so a narrow glitch does not lift them) — so tooth amplitude that varies
  along the revolution (run-out, air gap) or grows with speed (variable-reluctance pickups)
  loses no tooth. Where the local swing is below a quarter of the channel's swing (the gap)
  the band keeps that quarter, so noise in the gap makes no edge.
- ``"auto"`` otherwise (markers): halfway between the channel's extreme levels.
- a number: that level, in the channel's unit, is the timing level (the mid level), for every
  sample; the hysteresis band is ``± hysteresis × swing`` around it and must lie inside the
  signal's levels (else a one-line error says so: ``threshold = 0.0`` on a 0–5 V pickup
  cannot work, the signal never goes below 0 V by a band's half-width).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter, percentile_filter

from aetool.errors import InputError
from aetool.recording import Channel

#: blocks sampled (evenly over the channel) to set automatic thresholds
_LEVEL_PROBES = 16
_LEVEL_PROBE_SAMPLES = 1 << 15


@dataclass(frozen=True)
class Thresholds:
    """Hysteresis thresholds of a pulse channel, in the channel's unit.

    ``lo``, ``hi`` and ``mid`` are the band and timing level (for tracking thresholds: those of
    the channel's overall levels; the band actually used follows the local envelope).
    ``low`` and ``high`` are the channel's robust levels, ``noise`` the noise RMS estimated from
    sample-to-sample differences, ``hysteresis`` the band's half-width as a fraction of the
    (local) swing, ``window_samples`` the envelope window (0: fixed thresholds).
    """

    lo: float
    hi: float
    mid: float
    auto: bool
    low: float = math.nan
    high: float = math.nan
    noise: float = math.nan
    hysteresis: float = 0.3
    window_samples: int = 0

    @property
    def tracking(self) -> bool:
        """Whether the band follows the local envelope (``window_samples > 0``)."""
        return self.window_samples > 0

    def to_dict(self, unit: str = "") -> dict[str, object]:
        """The thresholds as a JSON-ready mapping.

        Parameters
        ----------
        unit : str
            The channel's unit, recorded with the levels.

        Returns
        -------
        dict of str to object
            Every field, ``tracking`` and ``unit``; levels in the channel's unit.
        """
        return {
            "lo": self.lo,
            "hi": self.hi,
            "mid": self.mid,
            "auto": self.auto,
            "low": self.low,
            "high": self.high,
            "noise": self.noise,
            "hysteresis": self.hysteresis,
            "tracking": self.tracking,
            "window_samples": self.window_samples,
            "unit": unit,
        }


#: band of tracking thresholds never narrower than this fraction of the channel's swing
_FLOOR_FRACTION = 0.25
#: default hysteresis (half-width of the band / swing): fixed and tracking thresholds
HYSTERESIS_FIXED = 0.3
HYSTERESIS_TRACKING = 0.2


def _probe(channel: Channel) -> np.ndarray:
    n = channel.n_samples
    step = max(1, n // _LEVEL_PROBES)
    probes = [channel.values(s, min(n, s + _LEVEL_PROBE_SAMPLES)) for s in range(0, n, step)][
        :_LEVEL_PROBES
    ]
    return np.concatenate(probes)


def _pitch_samples(probe: np.ndarray, mid: float) -> float:
    """Median spacing (samples) of upward crossings of ``mid`` in the probe (NaN if none)."""
    above = probe >= mid
    up = np.flatnonzero(~above[:-1] & above[1:])
    if up.size < 4:
        return math.nan
    d = np.diff(up)
    d = d[d > 2]
    return float(np.median(d)) if d.size else math.nan


def thresholds(
    channel: Channel,
    threshold: float | str = "auto",
    hysteresis: float | None = None,
    tracking: bool = False,
) -> Thresholds:
    """Hysteresis thresholds from the channel's two levels.

    Parameters
    ----------
    channel
        The pulse channel.
    threshold
        ``"auto"``: from the signal's levels (see the module notes); or a number (channel
        unit) used as the timing (mid) level.
    hysteresis
        Half-width of the hysteresis band as a fraction of the swing (default 0.3 for fixed
        thresholds: the signal must pass 20 % and 80 % of the swing; 0.2 for tracking ones).
    tracking
        With ``threshold = "auto"``: follow the local envelope (crank wheels).

    Returns
    -------
    Thresholds
        The band (``lo``, ``hi``) and timing level ``mid`` in the channel's unit, with the
        levels and noise they came from.

    Raises
    ------
    InputError
        Too few samples, no finite sample, a flat signal or a hysteresis outside (0, 0.5).
    """
    n = channel.n_samples
    if n < 4:
        raise InputError(f"channel {channel.name!r}: {n} samples, too few for edge detection")
    if hysteresis is not None and not (
        isinstance(hysteresis, int | float) and 0 < hysteresis < 0.5
    ):
        raise InputError(
            f"channel {channel.name!r}: [crank] hysteresis = {hysteresis!r}: expected 0 < h < 0.5 "
            "(half-width of the band as a fraction of the swing)"
        )
    probe = _probe(channel)
    probe = probe[np.isfinite(probe)]
    if probe.size == 0:
        raise InputError(f"channel {channel.name!r}: no finite samples")
    # extreme percentiles: a marker is high for only ~1 % of a revolution
    low, high = np.percentile(probe, [0.1, 99.9])
    swing = float(high - low)
    if not swing > 0:
        raise InputError(
            f"channel {channel.name!r}: flat signal (level {low:g} {channel.unit}), no edges"
        )
    noise = float(
        1.4826 * np.median(np.abs(np.diff(probe) - np.median(np.diff(probe)))) / math.sqrt(2.0)
    )
    unit = channel.unit
    if threshold == "auto":
        if tracking:
            # robust levels: a tooth wheel spends about half its time high; glitches and spikes
            # are far fewer than 1 % of the samples
            low, high = np.percentile(probe, [1.0, 99.0])
            swing = float(high - low)
            h = HYSTERESIS_TRACKING if hysteresis is None else float(hysteresis)
            mid = 0.5 * (low + high)
            pitch = _pitch_samples(probe, mid)
            # one tooth pitch: every window holds one tooth's high and low part, and a weak
            # tooth between strong ones gets thresholds of its own
            window = 0 if not math.isfinite(pitch) else max(8, round(pitch))
            return Thresholds(
                mid - h * swing,
                mid + h * swing,
                mid,
                True,
                float(low),
                float(high),
                noise,
                h,
                window,
            )
        h = HYSTERESIS_FIXED if hysteresis is None else float(hysteresis)
        mid = 0.5 * (low + high)
        return Thresholds(
            mid - h * swing, mid + h * swing, mid, True, float(low), float(high), noise, h, 0
        )
    if (
        isinstance(threshold, bool)
        or not isinstance(threshold, int | float)
        or not math.isfinite(threshold)
    ):
        raise InputError(
            f"channel {channel.name!r}: [crank] threshold = {threshold!r}: expected a number "
            f"({unit or 'channel unit'}) or 'auto'"
        )
    mid = float(threshold)
    h = HYSTERESIS_FIXED if hysteresis is None else float(hysteresis)
    if not low < mid < high:
        raise InputError(
            f"channel {channel.name!r}: [crank] threshold = {mid:g} {unit} is outside the "
            f"signal's levels {low:g}..{high:g} {unit}; use 'auto' or a level in between"
        )
    half = h * swing
    if mid - half < low or mid + half > high:
        # a Schmitt trigger needs the signal to pass both ends of the band
        raise InputError(
            f"channel {channel.name!r}: [crank] threshold = {mid:g} {unit} with hysteresis = {h:g} "
            f"(band {mid - half:g}..{mid + half:g} {unit}) reaches beyond the signal's levels "
            f"{low:g}..{high:g} {unit}: no edge could be found; lower hysteresis or move threshold "
            f"toward {0.5 * (low + high):g} {unit}"
        )
    return Thresholds(mid - half, mid + half, mid, False, float(low), float(high), noise, h, 0)


def _tracking_levels(
    x: np.ndarray, a0: int, sub: int, k: int, floor: float, h: float, centre: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample ``lo, hi, mid`` from the local envelope of ``x`` (first sample at absolute
    index ``a0``, a multiple of ``sub``): robust maxima/minima of ``sub``-sample sub-blocks over
    ``k`` sub-blocks, interpolated between sub-block centres. Where the local swing falls
    below ``floor`` (the gap, a flat stretch) the band blends into one of width ``floor``
    about the channel's ``centre``, so a flat stretch stays in the state it is in."""
    nb = -(-x.size // sub)
    pad = np.pad(x, (0, nb * sub - x.size), mode="edge").reshape(nb, sub)
    top = percentile_filter(pad.max(axis=1), 85, size=k, mode="nearest")
    bot = percentile_filter(pad.min(axis=1), 15, size=k, mode="nearest")
    centres = (np.arange(nb) + 0.5) * sub - 0.5
    idx = np.arange(x.size, dtype=np.float64)
    top = np.interp(idx, centres, top)
    bot = np.interp(idx, centres, bot)
    local = top - bot
    w = np.clip((local - 0.5 * floor) / (0.5 * floor), 0.0, 1.0)
    swing = w * local + (1.0 - w) * floor
    mid = w * (bot + 0.5 * local) + (1.0 - w) * centre
    return mid - h * swing, mid + h * swing, mid


def detect_edges(
    channel: Channel,
    threshold: float | str = "auto",
    chunk_samples: int = 1 << 22,
    hysteresis: float | None = None,
    tracking: bool = False,
) -> tuple[np.ndarray, np.ndarray, Thresholds]:
    """Every edge of a pulse channel, both polarities, streamed in blocks.

    Parameters
    ----------
    channel : Channel
        Pulse channel (any unit).
    threshold : float or "auto"
        Timing level (channel unit) or ``"auto"``; see :func:`thresholds`.
    chunk_samples : int
        Samples read per block.
    hysteresis : float, optional
        Half-width of the band as a fraction of the swing; see :func:`thresholds`.
    tracking : bool
        Follow the local envelope; see :func:`thresholds`.

    Returns
    -------
    times_s, polarity, thresholds
        Edge times (s after the recording start), +1 rising / −1 falling, the thresholds.
    """
    from aetool.signal._kernels import EDGE_CARRY0, detect_edges_block, detect_edges_tracking

    th = thresholds(channel, threshold, hysteresis, tracking)
    found_pos = []
    found_pol = []
    carry = EDGE_CARRY0
    if th.tracking:
        n = channel.n_samples
        sub = max(1, th.window_samples // 16)
        k = 2 * (th.window_samples // (2 * sub)) + 1
        margin = (k + 2) * sub
        floor = _FLOOR_FRACTION * (th.high - th.low)
        med = min(63, int(0.1 * th.window_samples)) | 1
        step = max(chunk_samples - chunk_samples % sub, sub)
        for s0 in range(0, n, step):
            s1 = min(n, s0 + step)
            a0 = max(0, s0 - margin) // sub * sub
            a1 = min(n, s1 + margin)
            x = channel.values(a0, a1)
            if med >= 3:
                # a running median removes glitches narrower than half its width and keeps a
                # tooth's edge where it is (a median does not move a monotone step)
                x = median_filter(x, size=med, mode="nearest")
            lo, hi, mid = _tracking_levels(
                x, a0, sub, k, floor, th.hysteresis, 0.5 * (th.low + th.high)
            )
            c = slice(s0 - a0, s1 - a0)
            pos, pol, carry = detect_edges_tracking(x[c], s0, lo[c], hi[c], mid[c], carry)
            found_pos.append(pos)
            found_pol.append(pol)
    else:
        for start, block in channel.iter_values(chunk_samples):
            pos, pol, carry = detect_edges_block(block, start, th.lo, th.hi, th.mid, carry)
            found_pos.append(pos)
            found_pol.append(pol)
    positions = np.concatenate(found_pos) if found_pos else np.empty(0)
    polarity = np.concatenate(found_pol) if found_pol else np.empty(0, dtype=np.int8)
    if th.tracking:
        # within a window of either end the envelope sees only part of a tooth
        inside = (positions >= th.window_samples) & (
            positions <= channel.n_samples - 1 - th.window_samples
        )
        positions, polarity = positions[inside], polarity[inside]
    return channel.t0_s + positions / channel.fs_hz, polarity, th


def find_edges(
    channel: Channel,
    polarity: str = "rising",
    threshold: float | str = "auto",
    min_period_s: float = 0.0,
    chunk_samples: int = 1 << 22,
    min_pulse_s: float | None = None,
    hysteresis: float | None = None,
    tracking: bool = False,
) -> tuple[np.ndarray, Thresholds]:
    """Times of the rising (or falling) edges of a pulse channel, streamed in blocks.

    Parameters
    ----------
    channel
        Pulse channel (any unit).
    polarity
        ``"rising"`` or ``"falling"``.
    threshold
        Timing level (channel unit) or ``"auto"``; see :func:`thresholds`.
    hysteresis
        Half-width of the band as a fraction of the swing; see :func:`thresholds`.
    tracking
        Follow the local envelope (crank wheels); see :func:`thresholds`.
    min_period_s
        Edges closer than this to the previously accepted edge are dropped (bounce).
    min_pulse_s
        Pulses (and dropouts) shorter than this are glitches: both their edges are dropped.
        Default ``min_period_s / 2``.
    chunk_samples
        Samples read per block.

    Returns
    -------
    times_s, thresholds
        Edge times in seconds after the recording start, and the thresholds used.
    """
    if polarity not in ("rising", "falling"):
        raise InputError(f"edge = {polarity!r}: expected 'rising' or 'falling'")
    times, polarity_arr, th = detect_edges(channel, threshold, chunk_samples, hysteresis, tracking)
    want = 1 if polarity == "rising" else -1
    glitch = 0.5 * min_period_s if min_pulse_s is None else min_pulse_s
    if glitch > 0 and times.size > 1:
        times, polarity_arr = remove_glitches(times, polarity_arr, glitch)
    times = times[polarity_arr == want]
    if min_period_s > 0 and times.size > 1:
        times = debounce(times, min_period_s)
    return times, th


def pulse_edges_in(
    channel: Channel,
    t_from_s: float,
    t_to_s: float,
    mask: list[tuple[float, float]],
    teeth_high: bool,
    min_amplitude: float,
    min_width_s: float,
    median_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Edges of weak pulses between ``t_from_s`` and ``t_to_s`` that the main thresholds missed.

    The known pulses (``mask``: time spans of the teeth already found) are blanked; in what is
    left, a pulse rising at least ``min_amplitude`` above the baseline (``teeth_high``; below it
    otherwise) and at least ``min_width_s`` wide is timed at the crossings of its own half
    height. A running median of ``median_s`` first removes glitches narrower than half of it
    (a median keeps a step where it is).

    Parameters
    ----------
    channel : Channel
        Pulse channel (any unit).
    t_from_s : float
        Start of the searched span [s after the recording start].
    t_to_s : float
        End of the searched span [s].
    mask : list of (float, float)
        Time spans [s] of the pulses already found, blanked before the search.
    teeth_high : bool
        Pulses go above the baseline (else below it).
    min_amplitude : float
        Smallest pulse height above the baseline (channel unit).
    min_width_s : float
        Narrowest pulse kept [s].
    median_s : float
        Running-median width [s]; 0: none.

    Returns
    -------
    times_s : ndarray
        Edge times [s after the recording start].
    polarity : ndarray of int8
        +1 rising, −1 falling, in signal terms.
    """

    from aetool.signal._kernels import detect_edges_block

    fs = channel.fs_hz
    i0 = max(0, math.floor((t_from_s - channel.t0_s) * fs))
    i1 = min(channel.n_samples, math.ceil((t_to_s - channel.t0_s) * fs) + 1)
    if i1 - i0 < 4:
        return np.empty(0), np.empty(0, dtype=np.int8)
    x = channel.values(i0, i1)
    width = int(median_s * fs) | 1
    if width >= 3:
        x = median_filter(x, size=width, mode="nearest")
    y = x if teeth_high else -x
    t = channel.t0_s + np.arange(i0, i1) / fs
    keep = np.ones(y.size, dtype=bool)
    for a, b in mask:
        keep &= ~((t >= a) & (t <= b))
    if keep.sum() < 4:
        return np.empty(0), np.empty(0, dtype=np.int8)
    base = float(np.median(y[keep]))
    y = np.where(keep, y, base)
    amp = float(np.max(y)) - base
    if not amp >= min_amplitude:
        return np.empty(0), np.empty(0, dtype=np.int8)
    lo, mid, hi = base + 0.3 * amp, base + 0.5 * amp, base + 0.7 * amp
    pos, pol, _ = detect_edges_block(y, i0, lo, hi, mid, (0, np.nan, np.nan, np.nan))
    times = channel.t0_s + pos / fs
    pol = pol if teeth_high else -pol
    if times.size >= 2 and min_width_s > 0:
        times, pol = remove_glitches(times, pol, min_width_s)
    return times, pol


def remove_glitches(
    times: np.ndarray, polarity: np.ndarray, min_pulse_s: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Drop both edges of every pulse (or dropout) shorter than ``min_pulse_s``.

    A spike (EMI, a single bad sample) that crosses both thresholds makes a rising and a
    falling edge microseconds apart; a real tooth is high for about half a pitch.

    Parameters
    ----------
    times : ndarray
        Edge times [s], increasing, both polarities.
    polarity : ndarray
        +1 / −1 per edge.
    min_pulse_s : float or ndarray
        Shortest real pulse [s], or one limit per interval between edges.

    Returns
    -------
    times : ndarray
        The kept edge times [s].
    polarity : ndarray
        Their polarities.
    """
    width = np.diff(times)
    short = np.flatnonzero(width < min_pulse_s)  # scalar or one limit per interval
    if short.size == 0:
        return times, polarity
    # narrowest first: a glitch just after a real edge makes two short intervals, and the
    # glitch's own (narrower) one is the pair to drop, not the real edge
    short = short[np.argsort(width[short], kind="stable")]
    keep = np.ones(times.size, dtype=bool)
    for i in short:  # rare path
        if keep[i] and keep[i + 1]:
            keep[i] = keep[i + 1] = False
    return times[keep], polarity[keep]


def debounce(times: np.ndarray, min_period_s: float) -> np.ndarray:
    """Drop edges that follow the previously kept one by less than ``min_period_s``.

    Parameters
    ----------
    times : ndarray
        Edge times [s], increasing.
    min_period_s : float
        Shortest real interval between edges [s].

    Returns
    -------
    ndarray
        The kept edge times [s].
    """
    gaps = np.diff(times)
    if not (gaps < min_period_s).any():
        return times
    keep = np.ones(times.size, dtype=bool)
    last = times[0]
    for i in range(1, times.size):  # rare path: only when bounce was seen
        if times[i] - last < min_period_s:
            keep[i] = False
        else:
            last = times[i]
    return times[keep]
