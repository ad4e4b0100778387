"""Crank angle θ(t) from the recording: toothed wheel, N-ppr encoder, angle or speed channel.

Conventions (``docs/model.md``, section 1): θ in degrees, unwrapped (continuous over
the recording); within a cycle ``θ mod 720`` runs 0–720 with **combustion (firing) TDC at
360°**. ``tdc_offset_deg`` (``[crank]`` table) is the crank angle from the reference edge (the
first tooth after the gap, or the TDC marker's edge) to TDC.

Sources, most accurate first:

1. ``encoder`` channel. With ``missing > 0`` a toothed wheel (``teeth``-``missing``, e.g.
   60-2, 36-1; ``gaps=2`` for 36-2-2 style wheels with two gaps); with ``missing = 0`` an
   N-ppr encoder plus a once-per-revolution ``tdc`` marker. Edges are found by
   :func:`aetool.signal.edges.find_edges` (streamed, sub-sample); each tooth edge gets its
   exact angle; between edges θ(t) is PCHIP-interpolated (monotone, C¹), so firing speed
   fluctuations within a cycle and run-up/down are followed tooth by tooth.
2. ``angle`` channel (precomputed crank angle in degrees, wrapping at 360 or 720).
3. ``speed`` channel (rpm): integrated, with a ``tdc`` marker to re-anchor every revolution if
   there is one; flagged ``accuracy = "low"``.

The 0°/360° ambiguity of one revolution is resolved by ``phase``: ``"pressure"`` (the TDC
with the higher cylinder pressure is the firing TDC = 360°), ``"cam"`` (the cam marker's edge
lies nearest ``cam_angle_deg``; the default 180° means "somewhere in the revolution 0–360°
that ends at firing TDC"; give the true angle for two-gap wheels) or
``"none"`` (the first reference revolution is taken as 0–360°, with a warning).

Missed and extra teeth are found by period-ratio tests against the median of the neighbouring
periods and by counting teeth between references; a revolution with exactly one missed or one
extra tooth is repaired (midpoint insertion / removal of the spurious edge) and reported; any
other anomaly, or more repairs than ``max_repairs``, raises :class:`InputError` with the
count and the times.
"""

from __future__ import annotations

import html
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import median_filter

from aetool.config import Key, check_keys, setting_error
from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal.edges import debounce, detect_edges, find_edges, pulse_edges_in, remove_glitches
from aetool.wheel import Wheel

#: default plausible speed range, rpm
RPM_RANGE = (100.0, 10000.0)
#: knot rate kept from a dense angle or speed channel (knots per second)
_KNOTS_PER_S = 20000.0


#: the decoder's own ``[crank]`` settings beyond the wheel (:data:`aetool.wheel.WHEEL_KEYS`)
DECODE_KEYS: tuple[Key, ...] = (
    Key("rpm_min", "number", RPM_RANGE[0], lo=0.0, lo_open=True),
    Key("rpm_max", "number", RPM_RANGE[1], lo=0.0, lo_open=True),
    Key("max_repairs", "integer", 10, lo=0),
    Key("min_period_fraction", "number", 0.3, lo=0.0, hi=1.0, hi_open=True),
    Key("pressure_window_deg", "number", 40.0, lo=0.0, hi=180.0, lo_open=True),
    Key("min_cycles", "integer", 2, lo=1),
    Key("chunk_samples", "integer", 1 << 22, lo=1024),
    Key("source", "string", "auto", choices=("auto", "encoder", "angle", "speed")),
)


@dataclass(frozen=True)
class CrankSettings(Wheel):
    """Settings of crank decoding: the wheel (:class:`aetool.wheel.Wheel`, the ``[crank]``
    table, with its one rule for decodable wheels) plus decoding limits.

    Attributes
    ----------
    rpm_min, rpm_max : float
        Plausible speed range in rpm; a revolution outside it is an error.
    max_repairs : int
        Missed/extra teeth that may be repaired before the recording is refused.
    min_period_fraction : float
        Edges closer than this fraction of the shortest plausible tooth period (at ``rpm_max``)
        are bounce and dropped.
    pressure_window_deg : float
        Half-width of the window around each candidate TDC searched for the pressure peak, deg.
    min_cycles : int
        Complete 720° cycles required.
    chunk_samples : int
        Samples per block when streaming a channel.
    source : str
        ``"auto"`` (encoder, else angle, else speed), or one of those roles.

    Notes
    -----
    ``hysteresis`` ``None`` means 0.2 for ``threshold = "auto"`` and 0.3 for a numeric one;
    ``cam_angle_deg`` within ±90° of the true edge is enough for one-gap wheels.
    """

    rpm_min: float = RPM_RANGE[0]
    rpm_max: float = RPM_RANGE[1]
    max_repairs: int = 10
    min_period_fraction: float = 0.3
    pressure_window_deg: float = 40.0
    min_cycles: int = 2
    chunk_samples: int = 1 << 22
    source: str = "auto"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_keys(self, "crank", DECODE_KEYS)
        if not self.rpm_min < self.rpm_max:
            raise setting_error(
                "",
                "crank",
                "rpm_min",
                self.rpm_min,
                f"expected 0 < rpm_min < rpm_max = {self.rpm_max} rpm",
            )

    @classmethod
    def from_recording(cls, recording: Recording, **overrides: Any) -> CrankSettings:
        """The recording's ``[crank]`` table with ``overrides`` (``None`` values ignored).

        Parameters
        ----------
        recording : Recording
            The recording; its ``crank`` mapping is the channel map's ``[crank]`` table.
        **overrides
            Settings that replace the recording's (``None``: keep it).

        Returns
        -------
        CrankSettings
            The checked settings.
        """
        known = set(cls.__dataclass_fields__)
        table = {
            k: v for k, v in dict(recording.crank or {}).items() if k in known and v is not None
        }
        table.update({k: v for k, v in overrides.items() if v is not None})
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise InputError(
                f"crank_angle: unknown setting {unknown[0]!r} (expected {sorted(known)})"
            )
        return cls(**table)


@dataclass(frozen=True)
class CrankAngle:
    """Crank angle θ(t) of a recording, with its diagnostics.

    θ is known exactly at the knots (tooth edges for an encoder) and interpolated in between
    by PCHIP (monotone). Outside the knots it is undefined (NaN).

    Attributes
    ----------
    knot_times_s, knot_angles_deg
        Knots: tooth-edge times (s) and their unwrapped crank angles (deg).
    source
        ``"encoder"``, ``"angle"`` or ``"speed"``.
    accuracy
        ``"high"`` (tooth edges or an angle channel) or ``"low"`` (integrated speed).
    phase_method
        How 0° was told from 360° (``"pressure"``, ``"cam"``, ``"none"`` or ``"channel"``).
    diagnostics
        Repaired missed/extra teeth (times), thresholds, phase confidence, warnings.
    """

    knot_times_s: np.ndarray
    knot_angles_deg: np.ndarray
    source: str
    accuracy: str
    phase_method: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    #: θ(t) and t(θ) through the knots, built from them (not arguments)
    _theta: PchipInterpolator = field(init=False, repr=False, compare=False)
    _time: PchipInterpolator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.knot_times_s, dtype=np.float64)
        a = np.asarray(self.knot_angles_deg, dtype=np.float64)
        if t.size < 2 or not (np.all(np.diff(t) > 0) and np.all(np.diff(a) > 0)):
            raise InputError("crank angle: knots must be strictly increasing in time and angle")
        object.__setattr__(self, "knot_times_s", t)
        object.__setattr__(self, "knot_angles_deg", a)
        object.__setattr__(self, "_theta", PchipInterpolator(t, a, extrapolate=False))
        object.__setattr__(self, "_time", PchipInterpolator(a, t, extrapolate=False))

    # ------------------------------------------------------------------ evaluation
    def angle_at(self, t_s: Any) -> np.ndarray:
        """Unwrapped crank angle (deg) at times ``t_s`` (s); NaN outside the knots.

        Parameters
        ----------
        t_s : array_like
            Times at which the angle is wanted, s.

        Returns
        -------
        ndarray
            Unwrapped crank angle, deg (NaN outside the knots).
        """
        return self._theta(np.asarray(t_s, dtype=np.float64))

    def time_at(self, angle_deg: Any) -> np.ndarray:
        """Time (s) at unwrapped crank angles ``angle_deg``; NaN outside the knots.

        PCHIP of t(θ) through the same knots: the inverse of :meth:`angle_at` to second order
        in the speed change across one tooth (far below 0.01° for an engine's firing ripple).

        Parameters
        ----------
        angle_deg : array_like
            Unwrapped crank angles, deg.

        Returns
        -------
        ndarray
            Times, s (NaN outside the knots).
        """
        return self._time(np.asarray(angle_deg, dtype=np.float64))

    def speed_rpm(self, t_s: Any) -> np.ndarray:
        """Instantaneous speed (rpm) at ``t_s``: dθ/dt of the interpolant / 6.

        Parameters
        ----------
        t_s : array_like
            Times at which the speed is wanted, s.

        Returns
        -------
        ndarray
            Speed, rpm (NaN outside the knots).
        """
        return self._theta.derivative()(np.asarray(t_s, dtype=np.float64)) / 6.0

    # ------------------------------------------------------------------ summary
    @property
    def t_start_s(self) -> float:
        """Time of the first knot, s."""
        return float(self.knot_times_s[0])

    @property
    def t_stop_s(self) -> float:
        """Time of the last knot, s."""
        return float(self.knot_times_s[-1])

    @property
    def rpm_mean(self) -> float:
        """Mean speed over the knots (rpm)."""
        span = self.knot_angles_deg[-1] - self.knot_angles_deg[0]
        return float(span / (self.t_stop_s - self.t_start_s) / 6.0)

    @property
    def first_cycle(self) -> int:
        """Index of the first complete cycle (cycle c spans θ ∈ [720c, 720(c+1)))."""
        return math.ceil(self.knot_angles_deg[0] / 720.0 - 1e-12)

    @property
    def n_cycles(self) -> int:
        """Number of complete 720° cycles."""
        last = math.floor(self.knot_angles_deg[-1] / 720.0 + 1e-12)
        return max(0, last - self.first_cycle)

    @property
    def cycle_indices(self) -> np.ndarray:
        """Indices ``c`` of the complete cycles (cycle c spans θ ∈ [720c, 720(c+1)) deg)."""
        return np.arange(self.first_cycle, self.first_cycle + self.n_cycles)

    @property
    def cycle_start_times_s(self) -> np.ndarray:
        """Start times (θ = 720c) of the complete cycles, s."""
        return self.time_at(720.0 * self.cycle_indices)

    def revolution_rpm(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean speed of each complete revolution: (mid times s, rpm).

        Returns
        -------
        tuple of ndarray
            Mid times of the revolutions (s) and their mean speeds (rpm); the whole span's mean when there is no complete revolution.
        """
        k0 = math.ceil(self.knot_angles_deg[0] / 360.0)
        k1 = math.floor(self.knot_angles_deg[-1] / 360.0)
        if k1 - k0 < 1:
            t = self.knot_times_s[[0, -1]]
            return np.array([t.mean()]), np.array([self.rpm_mean])
        times = self.time_at(360.0 * np.arange(k0, k1 + 1))
        return 0.5 * (times[1:] + times[:-1]), 60.0 / np.diff(times)

    def to_tree(self) -> dict[str, Any]:
        """What the store keeps (knots and diagnostics).

        Returns
        -------
        dict
            Knot arrays (s, deg), source, accuracy, phase method, mean speed (rpm), cycle count, settings and diagnostics.
        """
        return {
            "knot_times_s": self.knot_times_s,
            "knot_angles_deg": self.knot_angles_deg,
            "source": self.source,
            "accuracy": self.accuracy,
            "phase_method": self.phase_method,
            "rpm_mean": self.rpm_mean,
            "cycles": self.n_cycles,
            "first_cycle": self.first_cycle,
            "settings": dict(self.settings),
            "diagnostics": dict(self.diagnostics),
        }

    def to_dataframe(self) -> Any:
        """Knots with the interpolated speed: columns ``t_s``, ``theta_deg``, ``cycle``,
        ``cycle_angle_deg``, ``rpm``.

        Returns
        -------
        pandas.DataFrame
            One row per knot.
        """
        import pandas as pd

        t = self.knot_times_s
        a = self.knot_angles_deg
        return pd.DataFrame(
            {
                "t_s": t,
                "theta_deg": a,
                "cycle": np.floor(a / 720.0).astype(int),
                "cycle_angle_deg": np.mod(a, 720.0),
                "rpm": self.speed_rpm(t),
            }
        )

    def plot(self, ax: Any = None) -> Any:
        """Instantaneous speed versus time with cycle starts marked; returns the Figure.

        Parameters
        ----------
        ax : matplotlib Axes or None
            Axes to draw into; ``None``: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from aetool._plotting import figure_for

        fig, ax = figure_for(ax, figsize=(8, 3.5))
        t = self.knot_times_s
        ax.plot(t, self.speed_rpm(t), lw=0.8, label=f"speed ({self.source})")
        for i, ts in enumerate(self.cycle_start_times_s):
            ax.axvline(ts, color="0.7", lw=0.5, label="cycle start (0°)" if i == 0 else None)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("speed [rev/min]")
        ax.set_title(f"crank speed, mean {self.rpm_mean:.1f} rpm, {self.n_cycles} cycles")
        ax.legend(loc="best")
        if fig.get_layout_engine() is None:  # a caller's figure without a layout engine
            fig.tight_layout()
        return fig

    def _repr_html_(self) -> str:
        d = self.diagnostics
        rows = [
            ("source", self.source),
            ("accuracy", self.accuracy),
            ("phase", self.phase_method),
            ("mean speed", f"{self.rpm_mean:.2f} rpm"),
            ("complete cycles", self.n_cycles),
            ("time span", f"{self.t_start_s:.4f}–{self.t_stop_s:.4f} s"),
            ("repaired missed teeth", len(d.get("repaired_missed_s", []))),
            ("repaired extra teeth", len(d.get("repaired_extra_s", []))),
            ("weak teeth recovered", len(d.get("recovered_weak_teeth_s", []))),
            ("wheel defects (per position)", len(d.get("repaired_patterns", []))),
            ("glitch edges removed", d.get("glitch_edges_removed", 0)),
            ("polarity", d.get("polarity", "n/a")),
            ("warnings", "; ".join(d.get("warnings", [])) or "none"),
        ]
        body = "".join(f"<tr><th>{k}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<b>CrankAngle</b><table>{body}</table>"


# ====================================================================== public entry point


def crank_angle(recording: Recording, **settings: Any) -> CrankAngle:
    """Crank angle θ(t) of a recording.

    Parameters
    ----------
    recording
        The recording; its ``crank`` mapping (the channel map's ``[crank]`` table) gives the
        wheel geometry.
    **settings
        Overrides of :class:`CrankSettings` fields (``teeth``, ``missing``, ``gaps``,
        ``tdc_offset_deg``, ``edge``, ``phase``, ``threshold``, ``rpm_min``, ``rpm_max``, ...).

    Returns
    -------
    CrankAngle

    Raises
    ------
    InputError
        No usable channel (naming the missing role), no gap where one is configured, too many
        tooth errors (count and times), fewer than ``min_cycles`` complete cycles, or a speed
        outside ``rpm_min``–``rpm_max``.
    """
    cfg = CrankSettings.from_recording(recording, **settings)
    source = cfg.source
    if source == "auto":
        for role in ("encoder", "angle", "speed"):
            if recording.has_role(role):
                source = role
                break
        else:
            have = ", ".join(f"{c.name} ({c.role})" for c in recording.channels.values()) or "none"
            raise InputError(
                f"recording {recording.id!r}: no 'encoder' or 'angle' channel to derive the crank "
                f"angle from (a 'speed' channel would do at lower accuracy); channels: {have}"
            )
    warnings: list[str] = []
    diag: dict[str, Any] = {"warnings": warnings}
    if cfg.tdc_offset_deg is None and source in ("encoder", "speed"):
        warnings.append(
            "[crank] tdc_offset_deg not given: 0° assumed (the reference edge taken as TDC); "
            "measure it, or estimate it from a motored cycle's pressure (aetool crank --tdc)"
        )
    if source == "encoder":
        t, theta_p, period, phase_fixed = _from_encoder(recording, cfg, diag)
    elif source == "angle":
        t, theta_p, period, phase_fixed = _from_angle_channel(recording, cfg, diag)
    else:
        t, theta_p, period, phase_fixed = _from_speed(recording, cfg, diag)

    phase_method = "channel" if phase_fixed else cfg.phase
    if not phase_fixed:
        shift = _resolve_phase(recording, cfg, t, theta_p, period, diag)
        theta_p = theta_p + shift
    theta = theta_p - 720.0 * math.floor(theta_p[0] / 720.0)
    result = CrankAngle(
        knot_times_s=t,
        knot_angles_deg=theta,
        source=source,
        accuracy="low" if source == "speed" else "high",
        phase_method=phase_method,
        settings={k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
        diagnostics=diag,
    )
    _check_speed(recording, result, cfg)
    if result.n_cycles < cfg.min_cycles:
        raise InputError(
            f"recording {recording.id!r}: {result.n_cycles} complete 720° cycle(s) between "
            f"{result.t_start_s:.4f} s and {result.t_stop_s:.4f} s; needs at least {cfg.min_cycles}"
        )
    return result


# ====================================================================== encoder


def _from_encoder(
    rec: Recording, cfg: CrankSettings, diag: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    enc = rec.channel("encoder")
    n_pos = int(cfg.teeth)
    edges, th, teeth_high = _tooth_edges(enc, cfg, diag)
    pitch = 360.0 / n_pos
    if cfg.missing > 0:
        seg = n_pos // cfg.gaps - cfg.missing  # teeth present per segment
        if edges.size < 2 * seg + 2:
            raise InputError(
                f"encoder channel {enc.name!r}: {edges.size} edges found, fewer than two "
                f"revolutions of a {n_pos}-{cfg.missing} wheel; {_threshold_hint(th)}"
            )
        refs = _find_gaps(enc, edges, seg, cfg.missing, cfg.gaps)
        teeth_high = _check_polarity(enc, edges, refs, th, cfg, diag)
        edges = _recover_weak_teeth(enc, edges, th, teeth_high, cfg, diag)
        refs = _find_gaps(enc, edges, seg, cfg.missing, cfg.gaps)
        theta0 = -cfg.offset_deg
        t, k = _assign_teeth(enc, edges, refs, seg, cfg, diag, gap_period=cfg.missing + 1)
        seg_deg = 360.0 / cfg.gaps
        theta = theta0 + k[:, 0] * seg_deg + k[:, 1] * pitch
        t = _clean_knots(t, theta, enc.fs_hz, diag)
        return t, theta, seg_deg, False
    # N-ppr encoder + once-per-revolution TDC marker
    if not rec.has_role("tdc"):
        raise InputError(
            f"recording {rec.id!r}: [crank] missing = 0 (plain {n_pos}-ppr encoder) needs a 'tdc' "
            "marker channel, and there is none"
        )
    marker = rec.channel("tdc")
    tm = _marker_times(marker, cfg, 1)
    tm = tm[(tm > edges[0]) & (tm < edges[-1])]
    if tm.size < 2:
        raise InputError(
            f"tdc channel {marker.name!r}: {tm.size} marker edge(s) within the encoder's span; needs ≥ 2"
        )
    # marker position in edge-index space; its fractional part is fixed by the mounting
    j = np.searchsorted(edges, tm)
    u = (j - 1) + (tm - edges[j - 1]) / (edges[j] - edges[j - 1])
    frac = np.angle(np.mean(np.exp(2j * np.pi * u))) / (2 * np.pi) % 1.0
    first_after = np.rint(u - frac).astype(np.int64) + 1
    refs = first_after - 1  # period index before the first tooth after the marker
    t, k = _assign_teeth(enc, edges, refs, n_pos, cfg, diag, gap_period=None)
    theta0 = -cfg.offset_deg + (1.0 - frac) * pitch
    theta = theta0 + k[:, 0] * 360.0 + k[:, 1] * pitch
    diag["marker_fraction"] = float(frac)
    return t, theta, 360.0, False


# ---------------------------------------------------------------------- tooth edges


def _threshold_hint(th: Any) -> str:
    kind = (
        "tracking 'auto'" if th.tracking else ("'auto'" if th.auto else f"threshold = {th.mid:g}")
    )
    return (
        f"thresholds {kind}, band {th.lo:.3g}..{th.hi:.3g} on levels {th.low:.3g}..{th.high:.3g}; "
        'try threshold = "auto", a lower [crank] hysteresis, or check the channel\'s role'
    )


def _local_period(times: np.ndarray, polarity: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Local tooth period (s) at times ``at``: median of neighbouring periods of the rising
    edges (glitch edges make a few short periods, the median ignores them)."""
    up = times[polarity == 1]
    if up.size < 3:
        up = times
    if up.size < 3:
        return np.full(at.size, np.inf)
    d = np.diff(up)
    ref = median_filter(d, size=15, mode="nearest")
    return np.interp(at, 0.5 * (up[1:] + up[:-1]), ref)


def _tooth_edges(
    enc: Channel, cfg: CrankSettings, diag: dict[str, Any]
) -> tuple[np.ndarray, Any, bool]:
    """Edges of the declared polarity, glitches (pulses narrower than ``min_pulse_deg``)
    and bounce removed."""
    n_pos = int(cfg.teeth)
    pitch = 360.0 / n_pos
    times, pol, th = detect_edges(
        enc, cfg.threshold, cfg.chunk_samples, cfg.hysteresis, tracking=True
    )
    diag["thresholds"] = th.to_dict(enc.unit)
    width_deg = 0.2 * pitch if cfg.min_pulse_deg is None else float(cfg.min_pulse_deg)
    if times.size > 2 and width_deg > 0:
        mids = 0.5 * (times[1:] + times[:-1])
        limit = width_deg / pitch * _local_period(times, pol, mids)
        before = times.size
        times, pol = remove_glitches(times, pol, limit)
        times, pol = _drop_narrow_pulses(times, pol)
        diag["glitch_edges_removed"] = int(before - times.size)
    diag["min_pulse_deg"] = width_deg
    want = 1 if cfg.edge == "rising" else -1
    edges = times[pol == want]
    min_period = cfg.min_period_fraction * 60.0 / (cfg.rpm_max * n_pos)
    if min_period > 0 and edges.size > 1:
        edges = debounce(edges, min_period)
    diag["edges"] = int(edges.size)
    diag["_all_edges"] = (times, pol)
    return edges, th, True


def _clean_knots(
    t: np.ndarray, theta: np.ndarray, fs_hz: float, diag: dict[str, Any]
) -> np.ndarray:
    """Re-time knots that a glitch touching a tooth's edge has displaced.

    Each knot time is predicted from its two neighbours on either side by the cubic through
    them in θ (the speed changes smoothly over a few teeth, across the gap too); a knot off
    its prediction by more than half a sample period and eight times the median residual is
    replaced by the prediction. The largest outlier of a neighbourhood goes first.
    """
    t = t.copy()
    fixed: list[float] = []
    for _ in range(3):
        if t.size < 9:
            break
        x = theta
        res = np.zeros(t.size)
        i = np.arange(2, t.size - 2)
        pred = np.zeros(i.size)
        nb = [i - 2, i - 1, i + 1, i + 2]
        for a in nb:  # Lagrange cubic through the four neighbours, evaluated at x[i]
            w = np.ones(i.size)
            for b in nb:
                if b is not a:
                    w *= (x[i] - x[b]) / (x[a] - x[b])
            pred += w * t[a]
        res[i] = t[i] - pred
        scale = 8.0 * 1.4826 * np.median(np.abs(res[i]))
        limit = max(0.5 / fs_hz, scale)
        mag = np.abs(res)
        peak = (mag > limit) & (mag >= np.roll(mag, 1)) & (mag >= np.roll(mag, -1))
        bad = np.flatnonzero(peak)
        if bad.size == 0:
            break
        fixed.extend(float(t[j]) for j in bad)
        t[bad] = t[bad] - res[bad]
        if not np.all(np.diff(t) > 0):
            raise InputError(
                "crank angle: re-timed knots out of order (a damaged stretch of teeth)"
            )
    diag["retimed_knots_s"] = fixed
    return t


def _drop_narrow_pulses(times: np.ndarray, pol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop pulses (high or low) narrower than 0.6 of the median of their kind.

    Teeth are all alike; a pulse much narrower than the others is a weak tooth whose falling
    crossing the envelope's rise has cut short (its timing would be wrong) or a dropout: both
    its edges go, and a weak tooth is then found again and timed at its own half height.
    """
    if times.size < 16:
        return times, pol
    width = np.diff(times)
    starts_high = pol[:-1] == 1
    period = _local_period(times, pol, times[:-1])
    rel = width / period
    keep = np.ones(times.size, dtype=bool)
    for kind in (starts_high, ~starts_high):
        if kind.sum() < 8:
            continue
        ref = np.median(rel[kind])
        for i in np.flatnonzero(kind & (rel < 0.6 * ref)):
            if keep[i] and keep[i + 1]:
                keep[i] = keep[i + 1] = False
    return times[keep], pol[keep]


def _check_polarity(
    enc: Channel,
    edges: np.ndarray,
    refs: np.ndarray,
    th: Any,
    cfg: CrankSettings,
    diag: dict[str, Any],
) -> bool:
    """Whether the teeth read high: the gap (no tooth) must read low. A gap that reads high
    means a reversed pickup: the declared edge is then the teeth's other edge, and every
    angle is off by the tooth width — reported, not silent."""
    levels = []
    for g in refs[: min(refs.size, 16)]:
        tm = 0.5 * (edges[g] + edges[g + 1])
        i = round((tm - enc.t0_s) * enc.fs_hz)
        if 2 <= i < enc.n_samples - 2:
            levels.append(float(np.median(enc.values(i - 2, i + 3))))
    if not levels:
        return True
    centre = 0.5 * (th.low + th.high)
    high = float(np.median(levels)) > centre
    diag["polarity"] = "inverted" if high else "normal"
    if high:
        other = "falling" if cfg.edge == "rising" else "rising"
        diag["warnings"].append(
            f"encoder channel {enc.name!r}: the gap reads high (teeth read low: reversed pickup "
            f"polarity), so the signal's {cfg.edge} edges are the teeth's trailing edges and every "
            f"angle is offset by the tooth width unless tdc_offset_deg was measured on them; "
            f'set [crank] edge = "{other}" to time the teeth\'s leading edges'
        )
    return not high


def _recover_weak_teeth(
    enc: Channel,
    edges: np.ndarray,
    th: Any,
    teeth_high: bool,
    cfg: CrankSettings,
    diag: dict[str, Any],
) -> np.ndarray:
    """Teeth too weak for the main thresholds (a low tooth, often the first after the gap):
    in every period longer than 1.5 pitches the known teeth are blanked and a pulse at a
    whole number of pitches is looked for and timed at its own half height."""
    times, pol = diag.pop("_all_edges")
    r = _period_ratios(edges) if edges.size > 10 else np.empty(0)
    cand = np.flatnonzero(r > 1.5)
    if cand.size == 0:
        diag["recovered_weak_teeth_s"] = []
        return edges
    start_pol = 1 if teeth_high else -1
    starts = times[pol == start_pol]
    ends = times[pol == -start_pol]
    period = _local_period(times, pol, edges[cand])
    swing = th.high - th.low
    min_amp = max(6.0 * th.noise, 0.1 * swing) if math.isfinite(th.noise) else 0.1 * swing
    want = 1 if cfg.edge == "rising" else -1
    width_deg = diag.get("min_pulse_deg", 0.2 * 360.0 / cfg.teeth)
    found: list[float] = []
    for g, p in zip(cand, period):
        a, b = edges[g], edges[g + 1]
        lo_i = np.searchsorted(starts, a - 1.5 * p)
        hi_i = np.searchsorted(starts, b + 1.5 * p)
        guard = 0.08 * p
        mask = []
        for s0 in starts[lo_i:hi_i]:
            j = np.searchsorted(ends, s0)
            e0 = ends[j] if j < ends.size else s0 + 0.5 * p
            mask.append((s0 - guard, e0 + guard))
        tt, pp = pulse_edges_in(
            enc,
            a,
            b,
            mask,
            teeth_high,
            min_amp,
            width_deg / (360.0 / cfg.teeth) * p,
            median_s=0.1 * p,
        )
        tt = tt[pp == want]
        n_pitch = (tt - a) / p
        ok = (
            (np.abs(n_pitch - np.rint(n_pitch)) < 0.3)
            & (np.rint(n_pitch) >= 1)
            & (tt < b - 0.5 * p)
        )
        found.extend(float(x) for x in tt[ok])
    diag["recovered_weak_teeth_s"] = found
    if not found:
        return edges
    return np.sort(np.concatenate([edges, np.asarray(found)]))


def _period_ratios(edges: np.ndarray) -> np.ndarray:
    d = np.diff(edges)
    ref = median_filter(d, size=9, mode="nearest")
    return d / ref


def _find_gaps(
    enc: Channel, edges: np.ndarray, seg: int, missing: int, gaps: int = 1
) -> np.ndarray:
    """Period indices of the gaps (period ``g`` spans edges ``g`` → ``g+1``).

    Candidates are periods longer than 1.5 neighbours' median. The gaps form a lattice with
    ``seg`` periods between them (``seg ± 1`` across a missed or extra tooth); walking the
    lattice from the most gap-like candidate tells a real gap from a missed tooth even when
    both have the same ratio (36-1 wheels).
    """
    r = _period_ratios(edges)
    cand = np.flatnonzero(r > 1.5)
    expected = missing + 1
    if cand.size == 0:
        raise InputError(
            f"encoder channel {enc.name!r}: no gap of {missing} missing teeth found "
            f"(longest tooth period is {r.max():.2f}× its neighbours, a gap would be ≈{expected}×); "
            "a plain N-ppr encoder needs [crank] missing = 0 and a 'tdc' marker; else check [crank] "
            "teeth/missing (aetool crank STORE estimates them)"
        )
    order = cand[np.argsort(np.abs(r[cand] - expected), kind="stable")]
    best: list[int] = []
    best_score = (-1, 0)

    for anchor in order[:8]:
        lattice = _walk_lattice(r, int(anchor), seg, expected)
        # most regular steps first (a missed tooth taken as an anchor joins the lattice by
        # an irregular step), then fewer members
        steps = np.diff(lattice)
        score = (int(np.sum(np.abs(steps - seg) <= 1)), -len(lattice))
        if score > best_score:
            best, best_score = lattice, score
        if len(lattice) >= 0.9 * (r.size / seg) - 2 and score[0] == len(lattice) - 1:
            break
    n_expected = r.size // seg
    if len(best) < max(2, 0.5 * n_expected):
        raise InputError(
            f"encoder channel {enc.name!r}: no regular gap of {missing} missing teeth "
            f"(found {len(best)} gap(s) where about {n_expected} were expected, one every {seg} teeth); "
            "check [crank] teeth/missing/gaps (aetool crank STORE estimates them)"
        )
    best_arr = np.asarray(best, dtype=np.int64)
    if gaps == 1:
        # gap-like periods twice per revolution, half a revolution apart: a two-gap wheel
        like = np.flatnonzero(np.abs(r - expected) < 0.2 * expected)
        if like.size >= max(4, 1.6 * r.size / seg) and abs(np.median(np.diff(like)) - seg / 2) <= 3:
            raise InputError(
                f"encoder channel {enc.name!r}: {like.size} gaps of ≈{expected}× the tooth period, two "
                f"per revolution, where [crank] gaps = 1 is declared: set gaps = 2 (36-2-2 style "
                f"wheel) with teeth and missing per gap"
            )
    return best_arr


def _walk_lattice(r: np.ndarray, anchor: int, seg: int, expected: float) -> list[int]:
    gaps = [anchor]
    for direction in (1, -1):
        g = anchor
        while True:
            lo, hi = g + direction * (seg - 1), g + direction * (seg + 1)
            lo, hi = min(lo, hi), max(lo, hi)
            if lo < 0 or hi >= r.size:
                # near the ends the window may be partly outside: accept an in-range gap
                window = [j for j in range(max(lo, 0), min(hi, r.size - 1) + 1)]
            else:
                window = list(range(lo, hi + 1))
            window = [j for j in window if r[j] > 1.5]
            if not window:
                # lattice broken (a damaged stretch of teeth): resume at the next gap-like period
                # beyond half a revolution; the segment in between is then reported as an error
                ahead = np.arange(
                    g + direction * (seg // 2), r.size if direction > 0 else -1, direction
                )
                ahead = ahead[(ahead >= 0) & (ahead < r.size)]
                like = ahead[np.abs(r[ahead] - expected) < 0.35 * expected] if ahead.size else ahead
                if like.size == 0:
                    break
                window = [int(like[0])]
            g = min(window, key=lambda j: (abs(r[j] - expected), abs(j - (g + direction * seg))))
            gaps.append(g)
    return sorted(gaps)


def _assign_teeth(
    enc: Channel,
    edges: np.ndarray,
    refs: np.ndarray,
    seg: int,
    cfg: CrankSettings,
    diag: dict[str, Any],
    gap_period: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Give every edge a (segment, tooth) index; repair single missed/extra teeth.

    ``refs`` are period indices just before each segment's tooth 0. Returns edge times and an
    ``(n, 2)`` int array of (segment number, tooth index).
    """
    r = _period_ratios(edges)
    d = np.diff(edges)
    normal = (r > 0.5) & (r < 1.5)
    times: list[np.ndarray] = []
    index: list[np.ndarray] = []
    missed: list[float] = []
    extra: list[float] = []
    errors: list[str] = []

    def emit(seg_no: int, tt: np.ndarray, k0: int = 0) -> None:
        times.append(tt)
        index.append(np.column_stack([np.full(tt.size, seg_no), k0 + np.arange(tt.size)]))

    if gap_period is not None:
        for g in refs:
            if not 0.6 * gap_period < r[g] < 1.25 * gap_period + 0.25:
                errors.append(f"{edges[g]:.6f} s ({_gap_cause(r[g], gap_period, cfg)})")
    # leading partial segment: teeth before the first reference, counted backwards
    g0 = int(refs[0])
    j = g0
    while j > 0 and g0 - j < seg - 1 and normal[j - 1]:
        j -= 1
    emit(-1, edges[j : g0 + 1], seg - (g0 + 1 - j))
    # complete segments
    missed_pos: list[int] = []
    n_complete = 0
    for q, (ga, gb) in enumerate(itertools.pairwise(refs)):
        seg_edges = edges[ga + 1 : gb + 1]
        inner = slice(ga + 1, gb)
        count = gb - ga
        ok = normal[inner]
        n_complete += 1
        if count == seg and ok.all():
            emit(q, seg_edges)
        elif count == seg - 1 and (~ok).sum() == 1 and 1.6 < r[inner][~ok][0] < 2.5:
            i = ga + 1 + int(np.flatnonzero(~ok)[0])
            mid = edges[i] + 0.5 * d[i]
            missed.append(float(mid))
            missed_pos.append(i - ga)
            emit(q, np.insert(seg_edges, i - ga, mid))
        elif count == seg + 1 and (spurious := _extra_tooth(r, ga + 1, gb)) is not None:
            i = spurious  # period index before the spurious edge i + 1
            extra.append(float(edges[i + 1]))
            emit(q, np.delete(seg_edges, i + 1 - (ga + 1)))
        elif (
            count == seg - 1
            and ok.all()
            and gap_period is not None
            and max(r[ga], r[gb]) > gap_period + 0.5
        ):
            errors.append(
                f"{edges[ga + 1]:.6f} s ({_gap_cause(max(r[ga], r[gb]), gap_period, cfg)})"
            )
        else:
            bad = np.flatnonzero(~ok)
            what = (
                f"; period {r[ga + 1 + bad[0]]:.2f}× its neighbours at {edges[ga + 1 + bad[0]]:.6f} s"
                if bad.size
                else ""
            )
            errors.append(f"{edges[ga + 1]:.6f} s ({count} teeth where {seg} expected{what})")
    # trailing partial segment
    gl = int(refs[-1])
    j = gl + 1
    stop = j
    while stop < edges.size - 1 and stop - j < seg - 1 and normal[stop]:
        stop += 1
    emit(len(refs) - 1, edges[j : stop + 1])
    # a tooth missing at the same wheel position in most revolutions is one defect (a weak or
    # broken tooth), repaired and counted once, not once per revolution
    positions, counts = np.unique(np.asarray(missed_pos, dtype=np.int64), return_counts=True)
    patterns = [int(p) for p, c in zip(positions, counts) if c >= 2 and c >= 0.5 * n_complete]
    in_pattern = sum(int(c) for p, c in zip(positions, counts) if int(p) in patterns)
    n_repairs = len(missed) - in_pattern + len(patterns) + len(extra)
    diag["repaired_patterns"] = [
        {"tooth": p, "revolutions": int(counts[list(positions).index(p)])} for p in patterns
    ]
    for p in patterns:
        diag["warnings"].append(
            f"encoder channel {enc.name!r}: tooth {p} after the gap missing in "
            f"{int(counts[list(positions).index(p)])} of {n_complete} revolutions (weak or damaged "
            "tooth): repaired as one wheel defect; a lower [crank] hysteresis may find it"
        )
    n_err = len(errors) + max(0, n_repairs - cfg.max_repairs)
    if errors or n_repairs > cfg.max_repairs:
        where = errors[:5] or [f"{x:.6f} s" for x in sorted(missed + extra)[:5]]
        raise InputError(
            f"encoder channel {enc.name!r}: too many tooth errors: {len(errors)} unrepairable, "
            f"{len(missed)} missed and {len(extra)} extra teeth (max_repairs = {cfg.max_repairs}; "
            f"{n_err} over the limit) at "
            + ", ".join(where)
            + "; "
            + _tooth_error_hint(errors, missed, extra, cfg)
        )
    diag["repaired_missed_s"] = missed
    diag["repaired_extra_s"] = extra
    t = np.concatenate(times)
    k = np.concatenate(index)
    return t, k


def _tooth_error_hint(
    errors: list[str], missed: list[float], extra: list[float], cfg: CrankSettings
) -> str:
    """The likely cause of a refused recording, and what to try."""
    counts = [int(e.split("(")[1].split()[0]) for e in errors if "teeth where" in e]
    if len(counts) >= 3 and len(set(counts)) == 1 and len(counts) == len(errors):
        n = counts[0]
        return (
            f"every revolution holds {n} teeth between gaps: the wheel is not {cfg.teeth}-{cfg.missing}; "
            f"set [crank] teeth = {n} + missing (a {n + cfg.missing}-{cfg.missing} wheel?) or run "
            "`aetool crank STORE` to estimate it"
        )
    fewer = sum(
        1
        for e in errors
        if "teeth where" in e
        and int(e.split("(")[1].split()[0]) < int(e.split("where ")[1].split()[0])
    )
    more = sum(1 for e in errors if "teeth where" in e) - fewer
    if fewer > more or (not errors and len(missed) > len(extra)):
        return (
            'teeth lost: a weak or uneven tooth signal? keep threshold = "auto", lower [crank] hysteresis '
            "(e.g. 0.1); `aetool crank STORE` shows the weakest tooth; check teeth/missing"
        )
    if more or extra:
        return (
            "extra edges: glitches or bounce? raise [crank] min_pulse_deg, or check teeth/missing "
            "(`aetool crank STORE` estimates them)"
        )
    return (
        "check [crank] teeth/missing/gaps and edge (`aetool crank STORE` estimates them), or raise "
        "max_repairs for a damaged wheel"
    )


def _gap_cause(ratio: float, gap_period: float, cfg: CrankSettings) -> str:
    """Why a gap period has the length it has, and the setting to try."""
    wheel = f"a {cfg.teeth}-{cfg.missing} wheel shows {gap_period:g}×"
    if abs(ratio - (gap_period + 1)) < 0.4:
        return (
            f"gap period {ratio:.2f}× its neighbours: {wheel}; is the tooth next to the gap weak? "
            "lower [crank] threshold or set hysteresis (e.g. 0.1)"
        )
    if ratio > gap_period + 1.4:
        return (
            f"gap period {ratio:.2f}× its neighbours: {wheel}; several teeth lost near the gap, or "
            "a wheel with more missing teeth: check [crank] missing, threshold, hysteresis"
        )
    return (
        f"gap period {ratio:.2f}× its neighbours: {wheel}; a glitch inside the gap? set "
        "[crank] min_pulse_deg, or check [crank] missing"
    )


def _marker_glitch_s(cfg: CrankSettings) -> float:
    """Marker pulses narrower than 0.3 crank degrees at ``rpm_max`` are glitches."""
    return 0.3 / (6.0 * cfg.rpm_max)


def _marker_times(marker: Any, cfg: CrankSettings, revolutions: int) -> np.ndarray:
    """Rising-edge times [s] of a once-per-``revolutions`` marker (TDC: 1, cam: 2): edges
    closer than half that period at ``rpm_max`` and pulses narrower than the glitch width are
    dropped."""
    times, _ = find_edges(
        marker,
        "rising",
        "auto",
        0.5 * 60.0 * revolutions / cfg.rpm_max,
        cfg.chunk_samples,
        min_pulse_s=_marker_glitch_s(cfg),
    )
    return times


def _extra_tooth(r: np.ndarray, lo: int, hi: int) -> int | None:
    """The period ``i`` in ``[lo, hi - 1)`` such that periods ``i`` and ``i+1`` are the two
    halves of one tooth split by a spurious edge (ratios summing to ≈ 1, both short) while every
    other period in ``[lo, hi)`` is normal; ``None`` if there is no such unambiguous pair."""
    if hi - lo < 2:
        return None
    rr = r[lo:hi]
    pair = rr[:-1] + rr[1:]
    short = np.maximum(rr[:-1], rr[1:]) < 0.9
    score = np.where(short, np.abs(pair - 1.0), np.inf)
    j = int(np.argmin(score))
    if not score[j] < 0.2:
        return None
    others = np.delete(rr, [j, j + 1])
    if not np.all((others > 0.5) & (others < 1.5)):
        return None
    return lo + j


# ====================================================================== angle channel


def _from_angle_channel(
    rec: Recording, cfg: CrankSettings, diag: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    ch = rec.channel("angle")
    step = max(1, int(ch.fs_hz // _KNOTS_PER_S))
    n = ch.n_samples
    probe_max = max(
        float(np.nanmax(ch.values(s, min(n, s + 4096)))) for s in range(0, n, max(1, n // 16))
    )
    period = 720.0 if probe_max > 400.0 else 360.0
    knots_t: list[np.ndarray] = []
    knots_a: list[np.ndarray] = []
    prev_raw: float | None = None
    prev_unw = 0.0
    chunk = cfg.chunk_samples - cfg.chunk_samples % step
    for start, block in ch.iter_values(chunk):
        if prev_raw is None:
            unwrapped = np.unwrap(block, period=period)
        else:
            # unwrap keeps its first element: prepend the previous block's last raw sample and
            # shift by the offset accumulated so far
            unwrapped = np.unwrap(np.concatenate(([prev_raw], block)), period=period)[1:]
            unwrapped += prev_unw - prev_raw
        prev_raw, prev_unw = float(block[-1]), float(unwrapped[-1])
        sel = slice(0, None, step)
        knots_t.append(ch.t0_s + (start + np.arange(block.size)[sel]) / ch.fs_hz)
        knots_a.append(unwrapped[sel])
    t = np.concatenate(knots_t)
    a = np.concatenate(knots_a)
    if not np.all(np.diff(a) > 0):
        bad = int(np.flatnonzero(np.diff(a) <= 0)[0])
        raise InputError(
            f"angle channel {ch.name!r}: crank angle does not increase at t = {t[bad]:.6f} s"
        )
    diag["angle_period_deg"] = period
    return t, a, period, period == 720.0


# ====================================================================== speed channel

_SPEED_UNITS = {
    "rpm": 1.0,
    "1/min": 1.0,
    "r/min": 1.0,
    "min-1": 1.0,
    "": 1.0,
    "hz": 60.0,
    "rev/s": 60.0,
    "1/s": 60.0,
    "rad/s": 60.0 / (2 * math.pi),
}


def _from_speed(
    rec: Recording, cfg: CrankSettings, diag: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    ch = rec.channel("speed")
    unit = ch.unit.strip().lower()
    if unit not in _SPEED_UNITS:
        raise InputError(
            f"speed channel {ch.name!r}: unit {ch.unit!r} not understood (expected rpm, Hz or rad/s)"
        )
    to_rpm = _SPEED_UNITS[unit]
    step = max(1, int(ch.fs_hz // _KNOTS_PER_S))
    dt = 1.0 / ch.fs_hz
    acc = 0.0
    prev = None
    kt: list[np.ndarray] = []
    ka: list[np.ndarray] = []
    chunk = cfg.chunk_samples - cfg.chunk_samples % step
    for start, block in ch.iter_values(chunk):
        deg_s = 6.0 * to_rpm * block
        seq = deg_s if prev is None else np.concatenate(([prev], deg_s))
        cum = np.concatenate(([0.0], np.cumsum(0.5 * (seq[1:] + seq[:-1]) * dt)))
        if prev is not None:
            cum = cum[1:]
        cum += acc
        acc = float(cum[-1])
        prev = float(deg_s[-1])
        sel = slice(0, None, step)
        kt.append(ch.t0_s + (start + np.arange(block.size)[sel]) / ch.fs_hz)
        ka.append(cum[sel])
    t = np.concatenate(kt)
    a = np.concatenate(ka)
    ok = np.concatenate(([True], np.diff(a) > 0))
    t, a = t[ok], a[ok]
    diag["warnings"].append("crank angle integrated from the speed channel: lower accuracy")
    if rec.has_role("tdc"):
        marker = rec.channel("tdc")
        tm = _marker_times(marker, cfg, 1)
        tm = tm[(tm >= t[0]) & (tm <= t[-1])]
        if tm.size >= 2:
            # re-anchor each revolution at the marker: removes the drift of integration
            am = np.interp(tm, t, a)
            inside = (t >= tm[0]) & (t <= tm[-1])
            t, a = t[inside], a[inside]
            q = np.clip(np.searchsorted(tm, t, side="right") - 1, 0, tm.size - 2)
            frac = (a - am[q]) / (am[q + 1] - am[q])
            a = 360.0 * (q + frac) - cfg.offset_deg
            keep = np.concatenate(([True], np.diff(a) > 0))
            return t[keep], a[keep], 360.0, False
    # no marker: the pressure peak is taken as firing TDC
    if not rec.has_role("pressure"):
        raise InputError(
            f"recording {rec.id!r}: a 'speed' channel alone fixes no angle origin; needs a 'tdc' "
            "marker or a 'pressure' channel"
        )
    peak = _pressure_peak_phase(rec.channel("pressure"), t, a, cfg.chunk_samples)
    diag["warnings"].append("angle origin from the pressure peak (taken as firing TDC)")
    return t, a - peak + 360.0, 720.0, True


def _pressure_peak_phase(p: Channel, t: np.ndarray, a: np.ndarray, chunk: int) -> float:
    """Circular mean of ``a mod 720`` at the per-cycle pressure maxima."""
    best: dict[int, tuple[float, float]] = {}
    for start, block in p.iter_values(chunk):
        tt = p.t0_s + (start + np.arange(block.size)) / p.fs_hz
        aa = np.interp(tt, t, a, left=np.nan, right=np.nan)
        ok = np.isfinite(aa)
        for cyc in np.unique(np.floor(aa[ok] / 720.0)).astype(int):
            m = ok & (np.floor(aa / 720.0) == cyc)
            i = int(np.argmax(np.where(m, block, -np.inf)))
            if cyc not in best or block[i] > best[cyc][0]:
                best[cyc] = (float(block[i]), float(aa[i]))
    values = np.array([v[0] for v in best.values()])
    angles = np.array([v[1] for v in best.values()])
    # a partial cycle at either end may miss its peak: keep cycles whose maximum is a real peak
    low = np.min(values)
    angles = angles[values - low >= 0.8 * (np.median(values) - low)] * (2 * np.pi / 720.0)
    return float(np.angle(np.mean(np.exp(1j * angles))) * 720.0 / (2 * np.pi)) % 720.0


# ====================================================================== phase


def _resolve_phase(
    rec: Recording,
    cfg: CrankSettings,
    t: np.ndarray,
    theta_p: np.ndarray,
    period: float,
    diag: dict[str, Any],
) -> float:
    """The shift (a multiple of ``period``) that puts firing TDC at 360° mod 720°."""
    candidates = period * np.arange(round(720.0 / period))
    if cfg.phase == "none":
        if candidates.size > 1:
            diag["warnings"].append(
                "phase = 'none': 0° and 360° not told apart; first revolution taken as 0–360°"
            )
        return 0.0
    interp = PchipInterpolator(t, theta_p, extrapolate=False)
    if cfg.phase == "cam":
        cam = rec.channel("cam")
        tc = _marker_times(cam, cfg, 2)
        ac = interp(tc[(tc >= t[0]) & (tc <= t[-1])])
        if ac.size == 0:
            raise InputError(f"cam channel {cam.name!r}: no cam edge within the encoder's span")
        # circular distance of each cam edge to its nominal angle, for each candidate shift
        dist = [
            np.median(np.abs((ac + c - cfg.cam_angle_deg + 360.0) % 720.0 - 360.0))
            for c in candidates
        ]
        best = int(np.argmin(dist))
        diag["phase_cam_distance_deg"] = float(dist[best])
        return float(candidates[best])
    # pressure: per candidate, median over cycles of the max pressure near its firing TDC
    p = rec.channel("pressure")
    w = cfg.pressure_window_deg
    peaks: list[dict[int, float]] = [{} for _ in candidates]
    for start, block in p.iter_values(cfg.chunk_samples):
        tt = p.t0_s + (start + np.arange(block.size)) / p.fs_hz
        inside = (tt >= t[0]) & (tt <= t[-1])
        if not inside.any():
            continue
        aa = interp(tt[inside])
        vv = block[inside]
        for c, store in zip(candidates, peaks):
            phi = aa + c
            near = np.abs(np.mod(phi, 720.0) - 360.0) <= w
            if not near.any():
                continue
            cyc = np.floor(phi[near] / 720.0).astype(np.int64)
            for k in np.unique(cyc):
                v = float(vv[near][cyc == k].max())
                store[int(k)] = max(v, store.get(int(k), -np.inf))
    scores = np.array([np.median(list(s.values())) if s else -np.inf for s in peaks])
    if not np.isfinite(scores).any():
        raise InputError(f"pressure channel {p.name!r}: no samples within the encoder's span")
    best = int(np.argmax(scores))
    others = np.delete(scores, best)
    diag["phase_pressure_scores"] = [float(s) for s in scores]
    if others.size and np.isfinite(others).any():
        ratio = scores[best] / max(np.max(others), 1e-300) if np.max(others) > 0 else np.inf
        if ratio < 1.05:
            diag["warnings"].append(
                f"pressure at the candidate firing TDCs differs by only {100 * (ratio - 1):.1f} %: phase uncertain"
            )
    return float(candidates[best])


# ====================================================================== checks


def _check_speed(rec: Recording, ca: CrankAngle, cfg: CrankSettings) -> None:
    tm, rpm = ca.revolution_rpm()
    bad = (rpm < cfg.rpm_min) | (rpm > cfg.rpm_max)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"recording {rec.id!r}: speed {rpm[i]:.1f} rpm at t = {tm[i]:.4f} s is outside the plausible "
            f"range {cfg.rpm_min:g}–{cfg.rpm_max:g} rpm (crank rpm_min/rpm_max); {int(bad.sum())} revolution(s) affected"
        )


# ====================================================================== wheel check


def wheel_check(
    recording: Recording,
    threshold: float | str = "auto",
    hysteresis: float | None = None,
    chunk_samples: int = 1 << 22,
) -> dict[str, Any]:
    """What the encoder channel alone says about the wheel, and the ``[crank]`` settings to use.

    From the edges (tracking thresholds): the gap-to-tooth period ratio (missing teeth), the
    edges between gaps (teeth present), hence ``teeth``; the mean and per-revolution speed
    (one gap per revolution assumed); which way the signal is polarised (the gap reads low
    on a normal pickup); the weakest tooth (its pulse height against the median tooth's).

    Parameters
    ----------
    recording : Recording
        A recording with an ``encoder`` channel.
    threshold : float or str
        Edge threshold in the encoder's unit, or ``"auto"``.
    hysteresis : float or None
        Half-width of the Schmitt band as a fraction of the swing; ``None``: the default.
    chunk_samples : int
        Samples per streamed block.

    Returns
    -------
    dict
        JSON-able: ``teeth``, ``missing``, ``gap_ratio``, ``edges_per_revolution``,
        ``rpm_mean``, ``revolution_rpm``, ``polarity``, ``weakest_tooth``, ``suggested``
        (the ``[crank]`` table) and ``notes``.

    Raises
    ------
    InputError
        No encoder channel, too few edges, or no regular gap.
    """
    enc = recording.channel("encoder")
    times, pol, th = detect_edges(enc, threshold, chunk_samples, hysteresis, tracking=True)
    if times.size > 2:
        mids = 0.5 * (times[1:] + times[:-1])
        # a limit per interval between edges: the local pitch follows the speed
        times, pol = remove_glitches(times, pol, 0.2 * _local_period(times, pol, mids))
    rising = times[pol == 1]
    if rising.size < 20:
        raise InputError(
            f"encoder channel {enc.name!r}: {rising.size} rising edges; too few to check the wheel "
            f"({_threshold_hint(th)})"
        )
    r = _period_ratios(rising)
    gap = np.flatnonzero(r > 1.5)
    if gap.size < 2:
        raise InputError(
            f"encoder channel {enc.name!r}: no gap (longest period {r.max():.2f}× its neighbours) — a plain "
            "N-ppr encoder: set [crank] missing = 0 and map a 'tdc' marker channel"
        )
    spacing = np.diff(gap)
    present = int(np.median(spacing))
    regular = gap[np.concatenate(([True], np.abs(spacing - present) <= 1))]
    ratio = float(np.median(r[regular]))
    missing = max(1, round(ratio) - 1)
    teeth = present + missing
    notes: list[str] = []
    if abs(ratio - (missing + 1)) > 0.25:
        notes.append(
            f"gap period {ratio:.2f}× the tooth period: a {teeth}-{missing} wheel shows {missing + 1}×; "
            "is the tooth next to the gap weak? lower threshold or set hysteresis"
        )
    rev_t = rising[regular + 1]
    rev_rpm = 60.0 / np.diff(rev_t) if rev_t.size > 1 else np.array([])
    # polarity: the gap's level
    centre = 0.5 * (th.low + th.high)
    lv = []
    for g in regular[:16]:
        i = round((0.5 * (rising[g] + rising[g + 1]) - enc.t0_s) * enc.fs_hz)
        lv.append(float(np.median(enc.values(max(0, i - 2), i + 3))))
    inverted = bool(np.median(lv) > centre)
    # pulse height of every tooth position after the gap
    heights: dict[int, list[float]] = {}
    shift = 1 if inverted else 0
    for g in regular[:-1][:32]:
        for k in range(present - shift):
            a, b = (
                rising[g + 1 + k],
                rising[g + 2 + k] if g + 2 + k < rising.size else rising[g + 1 + k],
            )
            if b <= a:
                continue
            i0 = int((a - enc.t0_s) * enc.fs_hz)
            i1 = int((b - enc.t0_s) * enc.fs_hz)
            seg_x = enc.values(i0, max(i0 + 2, i1))
            # one tooth and one space lie between two rising edges: the pulse height of tooth k
            # (of tooth k + 1 on a reversed pickup, whose rising edges end the teeth)
            h = float(np.max(seg_x) - np.min(seg_x))
            heights.setdefault(k + shift, []).append(h)
    med = {k: float(np.median(v)) for k, v in heights.items()}
    typical = float(np.median(list(med.values()))) if med else math.nan
    weakest = min(med, key=lambda k: med[k]) if med else None
    weak: dict[str, Any] | None = (
        None
        if weakest is None
        else {
            "tooth": int(weakest),
            "height": med[weakest],
            "median_height": typical,
            "relative": med[weakest] / typical if typical else math.nan,
            "unit": enc.unit,
        }
    )
    edge = "falling" if inverted else "rising"
    suggested: dict[str, Any] = {
        "teeth": int(teeth),
        "missing": int(missing),
        "edge": edge,
        "threshold": "auto",
    }
    if weak is not None and weak["relative"] < 0.6:
        suggested["hysteresis"] = 0.1
        notes.append(
            f"tooth {weakest} after the gap is weak ({100 * weak['relative']:.0f} % of the median tooth): "
            "found at its own half height; hysteresis = 0.1 helps a signal this uneven"
        )
    if inverted:
        notes.append(
            "the gap reads high: reversed pickup polarity; the teeth's leading edges are the signal's "
            'falling edges (edge = "falling")'
        )
    if recording.crank.get("tdc_offset_deg") is None:
        notes.append(
            "tdc_offset_deg is not set: measure it, or estimate it from the pressure with --tdc"
        )
    return {
        "channel": enc.name,
        "teeth": int(teeth),
        "missing": int(missing),
        "gap_ratio": ratio,
        "edges_per_revolution": present,
        "revolutions": int(max(0, rev_t.size - 1)),
        "rpm_mean": float(np.mean(rev_rpm)) if rev_rpm.size else None,
        "revolution_rpm": [float(x) for x in rev_rpm],
        "polarity": "inverted" if inverted else "normal",
        "weakest_tooth": weak,
        "thresholds": th.to_dict(enc.unit),
        "suggested": suggested,
        "notes": notes,
    }
