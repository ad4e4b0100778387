"""Edges of a pulse channel (toothed wheel, encoder, TDC and cam markers), streamed.

The channel is read in blocks of bounded size; a Schmitt trigger (hysteresis between a low
and a high threshold) runs over each block with its state carried over, so an edge that
straddles two blocks is found once and a multi-MHz channel is never held in memory. Edge
times are sub-sample: the crossing of the mid level is interpolated linearly between the two
samples around it. Contact bounce and noise on slow edges are handled twice: by the
hysteresis (a bounce that does not go back below the low threshold is not an edge) and by a
minimum period between accepted edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aetool.errors import InputError
from aetool.recording import Channel

#: blocks sampled (evenly over the channel) to set automatic thresholds
_LEVEL_PROBES = 16
_LEVEL_PROBE_SAMPLES = 1 << 15


@dataclass(frozen=True)
class Thresholds:
    """Hysteresis thresholds of a pulse channel, in the channel's unit."""

    lo: float
    hi: float
    mid: float
    auto: bool


def thresholds(channel: Channel, threshold: float | str = "auto", hysteresis: float = 0.3) -> Thresholds:
    """Hysteresis thresholds from the channel's two levels.

    Parameters
    ----------
    channel
        The pulse channel.
    threshold
        ``"auto"``: the mid level halfway between the low and high levels (the 2nd and 98th
        percentiles of samples probed evenly over the channel); or a number (channel unit)
        used as the mid level.
    hysteresis
        Half-width of the hysteresis band as a fraction of the level difference (0.3: the
        signal must pass 20 % and 80 % of the swing).
    """
    n = channel.n_samples
    if n < 4:
        raise InputError(f"channel {channel.name!r}: {n} samples, too few for edge detection")
    step = max(1, n // _LEVEL_PROBES)
    probes = [channel.values(s, min(n, s + _LEVEL_PROBE_SAMPLES)) for s in range(0, n, step)][:_LEVEL_PROBES]
    probe = np.concatenate(probes)
    probe = probe[np.isfinite(probe)]
    if probe.size == 0:
        raise InputError(f"channel {channel.name!r}: no finite samples")
    # extreme percentiles: a marker is high for only ~1 % of a revolution
    low, high = np.percentile(probe, [0.1, 99.9])
    swing = float(high - low)
    if not swing > 0:
        raise InputError(f"channel {channel.name!r}: flat signal (level {low:g} {channel.unit}), no edges")
    if threshold == "auto":
        mid = 0.5 * (low + high)
        auto = True
    else:
        mid = float(threshold)
        auto = False
        if not low < mid < high:
            raise InputError(
                f"channel {channel.name!r}: [crank] threshold = {mid:g} {channel.unit} is outside the "
                f"signal's levels {low:g}..{high:g} {channel.unit}"
            )
    half = hysteresis * swing
    return Thresholds(lo=mid - half, hi=mid + half, mid=mid, auto=auto)


def find_edges(
    channel: Channel,
    polarity: str = "rising",
    threshold: float | str = "auto",
    min_period_s: float = 0.0,
    chunk_samples: int = 1 << 22,
    min_pulse_s: float | None = None,
) -> tuple[np.ndarray, Thresholds]:
    """Times of the rising (or falling) edges of a pulse channel, streamed in blocks.

    Parameters
    ----------
    channel
        Pulse channel (any unit).
    polarity
        ``"rising"`` or ``"falling"``.
    threshold
        See :func:`thresholds`.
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
    from aetool.signal._kernels import EDGE_CARRY0, detect_edges_block

    if polarity not in ("rising", "falling"):
        raise InputError(f"edge = {polarity!r}: expected 'rising' or 'falling'")
    th = thresholds(channel, threshold)
    want = 1 if polarity == "rising" else -1
    carry = EDGE_CARRY0
    found_pos = []
    found_pol = []
    for start, block in channel.iter_values(chunk_samples):
        pos, pol, carry = detect_edges_block(block, start, th.lo, th.hi, th.mid, carry)
        found_pos.append(pos)
        found_pol.append(pol)
    positions = np.concatenate(found_pos) if found_pos else np.empty(0)
    polarity_arr = np.concatenate(found_pol) if found_pol else np.empty(0, dtype=np.int8)
    times = channel.t0_s + positions / channel.fs_hz
    glitch = 0.5 * min_period_s if min_pulse_s is None else min_pulse_s
    if glitch > 0 and times.size > 1:
        times, polarity_arr = remove_glitches(times, polarity_arr, glitch)
    times = times[polarity_arr == want]
    if min_period_s > 0 and times.size > 1:
        times = debounce(times, min_period_s)
    return times, th


def remove_glitches(times: np.ndarray, polarity: np.ndarray, min_pulse_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Drop both edges of every pulse (or dropout) shorter than ``min_pulse_s``.

    A spike (EMI, a single bad sample) that crosses both thresholds makes a rising and a
    falling edge microseconds apart; a real tooth is high for about half a pitch.
    """
    short = np.flatnonzero(np.diff(times) < min_pulse_s)
    if short.size == 0:
        return times, polarity
    keep = np.ones(times.size, dtype=bool)
    for i in short:  # rare path
        if keep[i] and keep[i + 1]:
            keep[i] = keep[i + 1] = False
    return times[keep], polarity[keep]


def debounce(times: np.ndarray, min_period_s: float) -> np.ndarray:
    """Drop edges that follow the previously kept one by less than ``min_period_s``."""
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
