"""AE events in crank-angle windows: peak angle, amplitude, prominence, SNR and a bootstrap CI.

For each window (default ``[350, 370]`` around combustion TDC and ``[375, 385]``, where Li et
al. 2017 predict and observe the asperity-friction burst) on the AE RMS cycle matrix:

* **peak**: the maximum bin of the curve in the window, refined by a parabola through it and
  its two neighbours (sub-bin angle and amplitude);
* **baseline**: the median of the curve over the surrounding region — ``baseline_deg`` each side
  of the window, excluding every configured window;
* **noise**: the robust standard deviation (1.4826 · MAD) of the curve about a straight-line
  fit over the same region — the bin-to-bin scatter a peak must rise above;
* **prominence** = amplitude − baseline; **SNR** = 20·log10(prominence / noise) dB.

**Detection rule.** An event is reported only if ``snr_db ≥ min_snr_db`` (default 16 dB:
prominence ≥ 6.3 × noise) and the peak is an interior maximum of the window (not on its first
or last bin, which would mean the curve is still rising into a neighbour). Over a window of
W independent noise-only bins the largest excursion is ≈ sqrt(2 ln W) noise (3.3 for W = 200,
10 dB), so 16 dB leaves a margin of ≈ 2× for non-Gaussian bins. When the rule fails, the
event's ``peak_deg``, ``peak_ci_deg``, ``amplitude`` and ``prominence`` are ``None`` and
``detected`` is false; ``snr_db`` stays as the statistic the decision was made on.

The same is done per cycle (each row of the matrix, against its own baseline and noise), and
on the ensemble (mean over cycles); detection is decided on the ensemble.

**Reported angle.** When the event is detected in at least half of the cycles (and ≥ 3), the
reported ``peak_deg`` is the median of the per-cycle peak angles (``peak_method =
"cycle_median"``): an AE burst rises fast and decays slowly, and its angle jitters from cycle
to cycle, so the ensemble mean is the burst convolved with the jitter and its peak is pulled
toward the tail (≈ 0.2–0.3° for 0.3° jitter at 1000 rpm on the bench simulator); the median of
the cycles' own peaks is not. Otherwise it is the ensemble peak (``"ensemble"``). The
ensemble peak is always given as ``ensemble_peak_deg``. The **confidence interval** is a
percentile bootstrap over cycles (``n_boot`` resamples with replacement, fixed ``seed``, central
``ci`` interval) of the same statistic: the median of resampled per-cycle peaks, or the
parabolic peak of the resampled ensemble.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aetool.errors import InputError
from aetool.signal.angle import CycleMatrix

DEFAULT_WINDOWS: tuple[tuple[float, float], ...] = ((350.0, 370.0), (375.0, 385.0))
_MAD_TO_STD = 1.4826


@dataclass(frozen=True)
class EventSettings:
    """Event detection settings (see the module notes).

    Parameters
    ----------
    windows
        Crank-angle windows ``(lo, hi)`` in degrees, 0 ≤ lo < hi ≤ 720.
    baseline_deg
        Width of the baseline region each side of a window, deg.
    min_snr_db
        Detection threshold, dB.
    n_boot
        Bootstrap resamples for the peak-angle CI.
    ci
        Confidence level of the interval (0–1).
    seed
        Bootstrap seed.
    statistic
        Ensemble statistic: ``"mean"`` or ``"median"``.
    """

    windows: tuple[tuple[float, float], ...] = DEFAULT_WINDOWS
    baseline_deg: float = 30.0
    min_snr_db: float = 16.0
    n_boot: int = 200
    ci: float = 0.95
    seed: int = 0
    statistic: str = "mean"

    def __post_init__(self) -> None:
        wins = tuple((float(lo), float(hi)) for lo, hi in self.windows)
        for lo, hi in wins:
            if not 0.0 <= lo < hi <= 720.0:
                raise InputError(
                    f"events window = [{lo:g}, {hi:g}] deg: expected 0 ≤ lo < hi ≤ 720"
                )
        object.__setattr__(self, "windows", wins)
        if not self.baseline_deg > 0:
            raise InputError(f"events baseline_deg = {self.baseline_deg!r}: expected > 0 deg")
        if self.n_boot < 10:
            raise InputError(f"events n_boot = {self.n_boot!r}: expected ≥ 10 resamples")
        if not 0 < self.ci < 1:
            raise InputError(f"events ci = {self.ci!r}: expected a level between 0 and 1")
        if self.statistic not in ("mean", "median"):
            raise InputError(f"events statistic = {self.statistic!r}: expected 'mean' or 'median'")


@dataclass(frozen=True)
class Event:
    """The result for one window (ensemble fields; per-cycle arrays in ``per_cycle``)."""

    window_deg: tuple[float, float]
    detected: bool
    peak_deg: float | None
    peak_ci_deg: tuple[float, float] | None
    amplitude: float | None
    prominence: float | None
    snr_db: float | None
    baseline: float
    noise: float
    n_cycles: int
    cycles_detected: int
    per_cycle: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    ensemble_peak_deg: float | None = None
    peak_method: str = "ensemble"

    def to_json(self) -> dict[str, Any]:
        """The window's ensemble result as a JSON-ready mapping.

        Returns
        -------
        dict of str to Any
            Window, peak and CI [deg], amplitude, prominence, baseline and noise (matrix
            unit), SNR [dB], cycle counts and the spread of the per-cycle peaks [deg];
            non-finite values become ``None``.
        """
        pc = self.per_cycle
        ang = pc.get("peak_deg", np.empty(0))
        det = pc.get("detected", np.zeros(0, dtype=bool))
        sel = ang[det] if ang.size else ang
        return {
            "window_deg": [self.window_deg[0], self.window_deg[1]],
            "peak_deg": _num(self.peak_deg),
            "peak_ci_deg": None
            if self.peak_ci_deg is None
            else [_num(self.peak_ci_deg[0]), _num(self.peak_ci_deg[1])],
            "peak_method": self.peak_method,
            "ensemble_peak_deg": _num(self.ensemble_peak_deg),
            "amplitude": _num(self.amplitude),
            "prominence": _num(self.prominence),
            "snr_db": _num(self.snr_db),
            "detected": bool(self.detected),
            "baseline": _num(self.baseline),
            "noise": _num(self.noise),
            "cycles": self.n_cycles,
            "cycles_detected": self.cycles_detected,
            "cycle_peak_std_deg": _num(float(np.std(sel, ddof=1))) if sel.size > 1 else None,
        }


def _num(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class EventResult:
    """Events of every window, with the settings used."""

    events: tuple[Event, ...]
    settings: EventSettings
    quantity: str = "AE RMS"
    unit: str = ""

    def to_json(self) -> list[dict[str, Any]]:
        """Every window's result as JSON-ready mappings.

        Returns
        -------
        list of dict
            One :meth:`Event.to_json` mapping per window, in window order.
        """
        return [e.to_json() for e in self.events]

    def to_dataframe(self) -> Any:
        """One row per window.

        Returns
        -------
        pandas.DataFrame
            The fields of :meth:`Event.to_json`, with the window and the CI split into
            ``window_lo_deg`` / ``window_hi_deg`` and ``ci_lo_deg`` / ``ci_hi_deg`` [deg].
        """
        import pandas as pd

        rows = []
        for e in self.to_json():
            ci = e.pop("peak_ci_deg") or [None, None]
            lo, hi = e.pop("window_deg")
            rows.append(
                {
                    "window_lo_deg": lo,
                    "window_hi_deg": hi,
                    **e,
                    "ci_lo_deg": ci[0],
                    "ci_hi_deg": ci[1],
                }
            )
        return pd.DataFrame(rows)

    def to_tree(self) -> dict[str, Any]:
        """The events as a nested mapping for the store.

        Returns
        -------
        dict of str to Any
            ``window_<i>``: the ensemble fields and the per-cycle arrays (``cycle_<name>``);
            ``settings``: the detection settings.
        """
        tree: dict[str, Any] = {}
        for i, e in enumerate(self.events):
            sub: dict[str, Any] = {k: v for k, v in e.to_json().items() if v is not None}
            sub.update({f"cycle_{k}": np.asarray(v) for k, v in e.per_cycle.items()})
            tree[f"window_{i}"] = sub
        tree["settings"] = {
            "windows": [list(w) for w in self.settings.windows],
            "baseline_deg": self.settings.baseline_deg,
            "min_snr_db": self.settings.min_snr_db,
            "n_boot": self.settings.n_boot,
            "ci": self.settings.ci,
            "seed": self.settings.seed,
            "statistic": self.settings.statistic,
        }
        return tree

    def plot(self, matrix: CycleMatrix, ax: Any = None, gain_dB: float | None = None) -> Any:
        """The ensemble curve around the windows with each detected peak and its CI.

        Peaks are labelled with their amplitude (in the matrix's unit, and in dB_AE when
        ``gain_dB`` — the preamplifier gain of the AE channel — is given or in the matrix
        attributes) and their SNR (prominence over the baseline noise, dB).

        Parameters
        ----------
        matrix : CycleMatrix
            The cycle matrix the events were detected on.
        ax : matplotlib Axes, optional
            Axes to draw into; a new figure when ``None``.
        gain_dB : float, optional
            AE preamplifier gain [dB], for amplitudes in dB_AE.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the plot.
        """
        if gain_dB is None:
            gain_dB = matrix.attrs.get("gain_dB")
        from aetool._plotting import amplitude_text

        lo = min(w[0] for w in self.settings.windows) - self.settings.baseline_deg
        hi = max(w[1] for w in self.settings.windows) + self.settings.baseline_deg
        fig = matrix.plot(ax=ax, xlim=(max(0.0, lo), min(720.0, hi)))
        ax = fig.axes[0]
        for e in self.events:
            ax.axvspan(*e.window_deg, color="0.5", alpha=0.08)
            # a detected event always has its peak, CI and amplitude; the checks narrow the types
            if (
                e.detected
                and e.peak_deg is not None
                and e.peak_ci_deg is not None
                and e.amplitude is not None
            ):
                ax.plot([e.peak_deg], [e.amplitude], "v", color="C3", ms=7)
                ax.errorbar(
                    [e.peak_deg],
                    [e.amplitude],
                    xerr=[[e.peak_deg - e.peak_ci_deg[0]], [e.peak_ci_deg[1] - e.peak_deg]],
                    color="C3",
                    capsize=3,
                    label=f"peak {e.peak_deg:.2f}°, {amplitude_text(e.amplitude, self.unit, gain_dB)}, "
                    f"SNR {e.snr_db:.1f} dB",
                )
        ax.legend(loc="upper right", fontsize=8)
        return fig

    def _repr_html_(self) -> str:
        return events_html(self)


def events_html(result: EventResult, gain_dB: float | None = None) -> str:
    """HTML table of events: units in the headers, amplitude in the signal's unit and, with the
    AE preamplifier gain, in dB_AE; "SNR" is prominence over baseline noise, in dB.

    Parameters
    ----------
    result : EventResult
        The events.
    gain_dB : float, optional
        AE preamplifier gain [dB]; adds an amplitude column in dB_AE.

    Returns
    -------
    str
        An HTML fragment (caption and table).
    """
    from aetool._plotting import db_ae

    u = result.unit or "-"
    head = [
        "window [deg]",
        "detected",
        "peak [deg]",
        f"{result.settings.ci:.0%} CI [deg]",
        f"amplitude [{u}]",
    ]
    if gain_dB is not None:
        head.append("amplitude [dB_AE]")
    head += [f"prominence [{u}]", "SNR [dB]", "cycles detected"]

    def f(v: Any, fmt: str = ".4g") -> str:
        return (
            "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
        )

    rows = []
    for e in result.events:
        ci = "–" if e.peak_ci_deg is None else f"{e.peak_ci_deg[0]:.2f}–{e.peak_ci_deg[1]:.2f}"
        cells = [
            f"{e.window_deg[0]:g}–{e.window_deg[1]:g}",
            "yes" if e.detected else "no",
            f(e.peak_deg, ".2f"),
            ci,
            f(e.amplitude),
        ]
        if gain_dB is not None:
            cells.append(
                f(None if e.amplitude is None else db_ae(e.amplitude, result.unit, gain_dB), ".1f")
            )
        cells += [f(e.prominence), f(e.snr_db, ".1f"), f"{e.cycles_detected} of {e.n_cycles}"]
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    gain = "" if gain_dB is None else f", preamplifier gain {gain_dB:g} dB"
    return (
        f"<b>Events ({html.escape(result.quantity)})</b> — SNR = 20·log10(prominence / baseline noise)"
        f"{html.escape(gain)}<table><tr>"
        + "".join(f"<th>{html.escape(h)}</th>" for h in head)
        + "</tr>"
        + "".join(rows)
        + "</table>"
    )


# ---------------------------------------------------------------------- peak geometry


def parabolic_peak(y: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex of the parabola through three samples around a maximum.

    Parameters
    ----------
    y : ndarray
        Samples (any unit) on a uniform grid.
    i : int
        Index of the local maximum.

    Returns
    -------
    offset : float
        Vertex position relative to ``i`` [bins], in [−0.5, 0.5]; 0 at the ends of ``y`` or
        where the three samples do not make a maximum.
    height : float
        Vertex height (unit of ``y``).
    """
    if i <= 0 or i >= y.size - 1:
        return 0.0, float(y[i])
    a, b, c = float(y[i - 1]), float(y[i]), float(y[i + 1])
    den = a - 2.0 * b + c
    if not den < 0:  # flat or not a maximum: no refinement
        return 0.0, b
    delta = 0.5 * (a - c) / den
    delta = min(0.5, max(-0.5, delta))
    return delta, b - 0.25 * (a - c) * delta


def _regions(
    angle: np.ndarray, lo: float, hi: float, settings: EventSettings
) -> tuple[np.ndarray, np.ndarray]:
    win = (angle >= lo) & (angle <= hi)
    b = settings.baseline_deg
    base = ((angle >= lo - b) & (angle < lo)) | ((angle > hi) & (angle <= hi + b))
    for wlo, whi in settings.windows:
        base &= ~((angle >= wlo) & (angle <= whi))
    if base.sum() < 5:
        raise InputError(
            f"events window [{lo:g}, {hi:g}] deg: fewer than 5 baseline bins within {b:g}° outside the windows; "
            "widen baseline_deg"
        )
    return np.flatnonzero(win), np.flatnonzero(base)


def _baseline_noise(y: np.ndarray, base: np.ndarray, angle: np.ndarray) -> tuple[float, float]:
    yb = y[base]
    ok = np.isfinite(yb)
    yb, ab = yb[ok], angle[base][ok]
    if yb.size < 3:
        return float("nan"), float("nan")
    level = float(np.median(yb))
    coef = np.polyfit(ab, yb, 1)
    resid = yb - np.polyval(coef, ab)
    noise = _MAD_TO_STD * float(np.median(np.abs(resid - np.median(resid))))
    return level, noise


def _measure(
    y: np.ndarray,
    win: np.ndarray,
    base: np.ndarray,
    angle: np.ndarray,
    bin_deg: float,
    min_snr_db: float,
) -> tuple[bool, float, float, float, float, float, float]:
    """(detected, peak_deg, amplitude, prominence, snr_db, baseline, noise) of one curve."""
    level, noise = _baseline_noise(y, base, angle)
    yw = np.where(np.isfinite(y[win]), y[win], -np.inf)
    j = int(np.argmax(yw))
    i = int(win[j])
    delta, amp = parabolic_peak(y, i)
    peak = float(angle[i] + delta * bin_deg)
    prom = amp - level
    if noise > 0 and prom > 0:
        snr = 20.0 * math.log10(prom / noise)
    elif prom > 0:
        snr = math.inf
    else:
        snr = -math.inf
    interior = 0 < j < win.size - 1
    detected = bool(interior and snr >= min_snr_db and math.isfinite(amp))
    return detected, peak, amp, prom, snr, level, noise


def _boot_peaks(
    values: np.ndarray, win: np.ndarray, angle: np.ndarray, bin_deg: float, settings: EventSettings
) -> np.ndarray:
    nc = values.shape[0]
    rng = np.random.default_rng(settings.seed)
    idx = rng.integers(0, nc, size=(settings.n_boot, nc))
    lo = max(int(win[0]) - 1, 0)
    hi = min(int(win[-1]) + 2, values.shape[1])
    sub = np.nan_to_num(values[:, lo:hi])
    if settings.statistic == "mean":
        weights = np.zeros((settings.n_boot, nc))
        np.add.at(weights, (np.arange(settings.n_boot)[:, None], idx), 1.0 / nc)
        ens = weights @ sub
    else:
        ens = np.median(sub[idx], axis=1)
    offset = win - lo
    peaks = np.empty(settings.n_boot)
    for b in range(settings.n_boot):
        row = ens[b]
        j = int(offset[np.argmax(row[offset])])
        delta, _ = parabolic_peak(row, j)
        peaks[b] = angle[lo + j] + delta * bin_deg
    return peaks


def detect_events(
    matrix: CycleMatrix,
    settings: EventSettings | None = None,
    windows: Sequence[Sequence[float]] | None = None,
) -> EventResult:
    """Events in each window of ``settings`` (or ``windows``) on an AE RMS cycle matrix.

    Parameters
    ----------
    matrix : CycleMatrix
        AE RMS per (cycle, bin), with at least one complete cycle.
    settings : EventSettings, optional
        Windows, baseline, SNR limit and bootstrap settings (default :class:`EventSettings`).
    windows : sequence of (float, float), optional
        Crank-angle windows [deg] replacing those of ``settings``.

    Returns
    -------
    EventResult
        One :class:`Event` per window: the ensemble peak [deg] with its bootstrap CI,
        amplitude and prominence (matrix unit), SNR [dB] and the per-cycle peaks.

    Raises
    ------
    InputError
        The matrix has no complete cycle.
    """
    s = settings if settings is not None else EventSettings()
    if windows is not None:
        s = EventSettings(**{**s.__dict__, "windows": tuple(tuple(w) for w in windows)})
    if matrix.n_cycles < 1:
        raise InputError("events: the cycle matrix has no complete cycle")
    angle = matrix.angle_deg
    v = matrix.values
    ens = matrix.ensemble(s.statistic)
    out = []
    for lo, hi in s.windows:
        win, base = _regions(angle, lo, hi, s)
        if win.size < 3:
            raise InputError(
                f"events window [{lo:g}, {hi:g}] deg: narrower than 3 bins of {matrix.bin_deg:g}°"
            )
        det, peak, amp, prom, snr, level, noise = _measure(
            ens, win, base, angle, matrix.bin_deg, s.min_snr_db
        )
        per = [_measure(row, win, base, angle, matrix.bin_deg, s.min_snr_db) for row in v]
        per_cycle = {
            "cycle": matrix.cycles.astype(np.int64),
            "detected": np.array([p[0] for p in per], dtype=bool),
            "peak_deg": np.array([p[1] for p in per]),
            "amplitude": np.array([p[2] for p in per]),
            "prominence": np.array([p[3] for p in per]),
            "snr_db": np.array([p[4] for p in per]),
        }
        ci = None
        method = "ensemble"
        ens_peak = peak
        a = 100.0 * (1.0 - s.ci) / 2.0
        cyc_ok = per_cycle["detected"]
        if det and cyc_ok.sum() >= max(3, 0.5 * matrix.n_cycles):
            # per-cycle consensus: median of the cycles' own peak angles (unbiased where the
            # burst envelope is asymmetric and jitters from cycle to cycle, which shifts the
            # ensemble's peak toward the burst's tail); CI by bootstrap of that median
            angles = per_cycle["peak_deg"][cyc_ok]
            peak = float(np.median(angles))
            method = "cycle_median"
            rng = np.random.default_rng(s.seed)
            boots = np.median(
                angles[rng.integers(0, angles.size, size=(s.n_boot, angles.size))], axis=1
            )
            ci = (float(np.percentile(boots, a)), float(np.percentile(boots, 100.0 - a)))
        elif det:
            boots = _boot_peaks(v, win, angle, matrix.bin_deg, s)
            ci = (float(np.percentile(boots, a)), float(np.percentile(boots, 100.0 - a)))
        out.append(
            Event(
                window_deg=(lo, hi),
                detected=det,
                peak_deg=peak if det else None,
                peak_ci_deg=ci,
                ensemble_peak_deg=ens_peak if det else None,
                peak_method=method,
                amplitude=amp if det else None,
                prominence=prom if det else None,
                snr_db=snr,
                baseline=level,
                noise=noise,
                n_cycles=matrix.n_cycles,
                cycles_detected=int(per_cycle["detected"].sum()),
                per_cycle=per_cycle,
            )
        )
    return EventResult(tuple(out), s, matrix.quantity, matrix.unit)
