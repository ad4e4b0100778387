"""Predicted friction events against measured AE: per-window criteria and one score in [0, 1].

Both curves are on the crank-angle convention 0–720°, combustion TDC at 360°. The measured
curve is the recording's AE RMS per crank-angle bin (ensemble over cycles, the signal path's
statistic); the predicted curve is the magnitude of the model's asperity friction,
interpolated (periodically) onto the recording's bin centres. For each event window
W = [lo, hi] with margin M (default 20°) and region R = [lo − M, hi + M]:

* **present** (p ∈ {0, 1}): the measured event passes the signal path's detection rule
  (:func:`aetool.signal.events.detect_events`: SNR ≥ ``min_snr_db``, interior maximum of W).
* **offset**: Δ = measured peak angle − predicted peak angle. The measured angle and its
  bootstrap interval come from the signal path's event code; the predicted angle is the
  highest local maximum of |F_asperity| inside W, else the highest one inside R (the model's
  nearest peak), refined by a parabola through the step and its neighbours.
  ``s_offset = clip(1 − max(0, |Δ| − u) / T, 0, 1)`` with u = the larger half of the
  bootstrap interval + half the model's crank step (what the two angles are uncertain by)
  and T = 10° (an offset 10° beyond that scores 0).
* **shape**: r = Pearson correlation of the two curves over R, each normalised to [0, 1]
  over R (min–max); ``s_shape = max(0, r)``.
* **prominence**: for each curve, ρ = (peak in W − median over the stroke) / (maximum over
  the stroke outside R − median over the stroke), where the stroke is the 180° half-revolution
  holding the window's centre (the expansion stroke 360–540° for 375–385°); ρ = ∞ where the
  rest of the stroke is flat (no asperity contact). For the AE, ρ is taken on the median over
  cycles, so that a spurious burst in one cycle does not count as the rest of the stroke. ``s_ρ = ρ / (1 + ρ)`` (0.5: the event
  stands no higher than the rest of the stroke; → 1: it stands far above it) and
  ``s_prominence = min(s_ρ,measured, s_ρ,predicted)`` — the event must stand out in both.

Per window: ``score_w = p · (0.5 s_offset + 0.25 s_shape + 0.25 s_prominence)``; the score is
the mean of ``score_w`` over the windows, and ``passed = score ≥ fail_under`` (default 0.5).
An absent event scores 0; an event 15° away from the prediction scores at most 0.5 (and
less unless the shapes correlate perfectly), so it fails the default threshold.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from aetool.errors import InputError
from aetool.signal.events import EventSettings, detect_events, parabolic_peak
from aetool.validate.inputs import MeasuredAE, ModelRun, load_measured, load_run

if TYPE_CHECKING:
    from aetool.validate.pairing import ValidationSet

DEFAULT_WINDOWS: tuple[tuple[float, float], ...] = ((375.0, 385.0),)
#: margin around each window for the shape comparison and the model's nearest peak, deg
DEFAULT_MARGIN_DEG = 20.0
#: offset beyond the angles' uncertainty at which the offset criterion reaches 0, deg
OFFSET_TOLERANCE_DEG = 10.0
DEFAULT_FAIL_UNDER = 0.5
WEIGHTS = {"offset": 0.5, "shape": 0.25, "prominence": 0.25}


def check_windows(
    windows: Sequence[Sequence[float]] | None, key: str = "--window"
) -> tuple[tuple[float, float], ...]:
    """Event windows, checked.

    Parameters
    ----------
    windows : sequence of (float, float) or None
        Crank-angle windows LO HI [°]; None or empty gives ``DEFAULT_WINDOWS`` (375–385°).
    key : str
        Option or key name for the message.

    Returns
    -------
    tuple of (float, float)
        The windows ``((lo, hi), ...)`` [°].

    Raises
    ------
    InputError
        A window without two values, or not 0 ≤ lo < hi ≤ 720.
    """
    if windows is None or len(windows) == 0:
        return DEFAULT_WINDOWS
    out = []
    for w in windows:
        if len(w) != 2:
            raise InputError(f"{key} {list(w)!r}: expected two crank angles LO HI in degrees")
        lo, hi = float(w[0]), float(w[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 720.0):
            why = "empty (lo ≥ hi)" if lo >= hi else "outside 0–720°"
            raise InputError(f"{key} [{lo:g}, {hi:g}] deg: {why}; expected 0 ≤ LO < HI ≤ 720")
        out.append((lo, hi))
    return tuple(out)


@dataclass(frozen=True)
class WindowCriteria:
    """The comparison in one window (angles in deg; ``None`` where undefined)."""

    window_deg: tuple[float, float]
    margin_deg: float
    present: bool
    measured_peak_deg: float | None
    measured_peak_ci_deg: tuple[float, float] | None
    measured_snr_db: float | None
    measured_amplitude: float
    predicted_peak_deg: float
    predicted_peak_N: float
    predicted_peak_where: str
    offset_deg: float | None
    uncertainty_deg: float
    shape_r: float
    prominence_measured: float
    prominence_predicted: float
    s_offset: float
    s_shape: float
    s_prominence: float
    score: float

    def to_json(self) -> dict[str, Any]:
        """The window's entry of ``validate --json``.

        Returns
        -------
        dict
            Every field (angles [°], SNR [dB], amplitude [AE unit], |F| [N], ratios and the
            criterion scores [0, 1]); non-finite numbers and an unbounded ρ are None.
        """

        def num(v: Any) -> Any:
            if v is None:
                return None
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "window_deg": list(self.window_deg),
            "margin_deg": self.margin_deg,
            "present": self.present,
            "measured_peak_deg": num(self.measured_peak_deg),
            "measured_peak_ci_deg": None
            if self.measured_peak_ci_deg is None
            else [num(x) for x in self.measured_peak_ci_deg],
            "measured_snr_db": num(self.measured_snr_db),
            "measured_amplitude": num(self.measured_amplitude),
            "predicted_peak_deg": num(self.predicted_peak_deg),
            "predicted_peak_N": num(self.predicted_peak_N),
            "predicted_peak_where": self.predicted_peak_where,
            "offset_deg": num(self.offset_deg),
            "uncertainty_deg": num(self.uncertainty_deg),
            "shape_r": num(self.shape_r),
            # ρ may be infinite (a flat rest of the stroke): JSON has no ∞, so None means "unbounded"
            "prominence_ratio_measured": num(self.prominence_measured),
            "prominence_ratio_predicted": num(self.prominence_predicted),
            "s_offset": self.s_offset,
            "s_shape": self.s_shape,
            "s_prominence": self.s_prominence,
            "score": self.score,
        }


def _periodic_interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    ok = np.isfinite(fp)
    return np.interp(x, xp[ok], fp[ok], period=720.0)


def _in(angle: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (angle >= lo) & (angle <= hi)


def predicted_peak(
    crank_deg: np.ndarray, force: np.ndarray, window: tuple[float, float], margin_deg: float
) -> tuple[float, float, str]:
    """The model's peak for a window.

    The highest local maximum inside the window (``"window"``), else the highest inside
    window ± margin (``"margin"``), else the largest value inside window ± margin
    (``"edge"``); a maximum is refined by a parabola through it and its neighbours.

    Parameters
    ----------
    crank_deg : ndarray, shape (n,)
        Uniform crank grid of the model over one cycle [°].
    force : ndarray, shape (n,)
        |F_asperity| on that grid [N] (NaN taken as 0).
    window : (float, float)
        Event window LO HI [°].
    margin_deg : float
        Margin around the window [°].

    Returns
    -------
    angle_deg : float
        Peak crank angle [°].
    force_N : float
        Peak value [N].
    where : str
        ``"window"``, ``"margin"`` or ``"edge"``.
    """
    from scipy.signal import find_peaks

    y = np.nan_to_num(force)
    n = y.size
    # the cycle is periodic: pad by one step each side so that 0° and 720° can be peaks
    padded = np.concatenate((y[-1:], y, y[:1]))
    idx = find_peaks(padded)[0] - 1
    idx = idx[(idx >= 0) & (idx < n)]
    lo, hi = window
    step = float(np.median(np.diff(crank_deg)))
    for where, (a, b) in (("window", (lo, hi)), ("margin", (lo - margin_deg, hi + margin_deg))):
        sel = idx[_in(crank_deg[idx], a, b)]
        if sel.size:
            i = int(sel[np.argmax(y[sel])])
            delta, amp = parabolic_peak(padded, i + 1)
            return float(crank_deg[i] + delta * step), float(amp), where
    region = np.flatnonzero(_in(crank_deg, lo - margin_deg, hi + margin_deg))
    if region.size == 0:
        region = np.arange(n)
    i = int(region[np.argmax(y[region])])
    return float(crank_deg[i]), float(y[i]), "edge"


def prominence_ratio(
    angle: np.ndarray, y: np.ndarray, window: tuple[float, float], margin_deg: float
) -> float:
    """How far an event stands above the rest of its stroke.

    ρ = (peak in the window − stroke median) / (maximum over the stroke outside window ± margin
    − stroke median), the stroke being the 180° half-revolution holding the window's centre.

    Parameters
    ----------
    angle : ndarray
        Crank angle of each sample [°] (0–720).
    y : ndarray
        The curve (AE in its unit, or |F| [N]); NaN samples are ignored.
    window : (float, float)
        Event window LO HI [°].
    margin_deg : float
        Margin around the window left out of the "rest" [°].

    Returns
    -------
    float
        ρ ≥ 0 [−]; ∞ where the rest of the stroke is flat, NaN when the window or the stroke
        holds no sample.
    """
    lo, hi = window
    k = math.floor(min(0.5 * (lo + hi), 719.999) / 180.0)
    stroke = _in(angle, 180.0 * k, 180.0 * (k + 1)) & np.isfinite(y)
    inside = _in(angle, lo, hi) & np.isfinite(y)
    rest = stroke & ~_in(angle, lo - margin_deg, hi + margin_deg)
    if not inside.any() or not stroke.any():
        return float("nan")
    base = float(np.median(y[stroke]))
    peak = float(np.max(y[inside])) - base
    other = (float(np.max(y[rest])) - base) if rest.any() else 0.0
    scale = max(abs(peak), abs(base), 1e-300)
    if other <= 1e-9 * scale:
        return math.inf if peak > 0 else 0.0
    return max(0.0, peak / other)


def _s_ratio(rho: float) -> float:
    if math.isnan(rho):
        return 0.0
    return 1.0 if math.isinf(rho) else rho / (1.0 + rho)


def shape_correlation(measured: np.ndarray, predicted: np.ndarray) -> float:
    """Pearson correlation of two curves on the same grid.

    Parameters
    ----------
    measured : ndarray
        First curve (the normalised AE).
    predicted : ndarray
        Second curve, same shape (the normalised |F_asperity|).

    Returns
    -------
    float
        r in [−1, 1] over the bins where both are finite; 0 when fewer than 3 bins remain or
        either curve is flat there.
    """
    ok = np.isfinite(measured) & np.isfinite(predicted)
    a, b = measured[ok], predicted[ok]
    if a.size < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def normalise(y: np.ndarray) -> np.ndarray:
    """Min–max normalisation to [0, 1].

    Parameters
    ----------
    y : ndarray
        A curve in any unit; NaN values are ignored for the range and kept.

    Returns
    -------
    ndarray
        ``(y − min)/(max − min)`` [−], zeros for a flat curve.
    """
    lo, hi = np.nanmin(y), np.nanmax(y)
    return (y - lo) / (hi - lo) if hi > lo else np.zeros_like(y)


def compare(
    measured: MeasuredAE,
    run: ModelRun,
    windows: Sequence[Sequence[float]] | None = None,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    fail_under: float = DEFAULT_FAIL_UNDER,
) -> ValidationResult:
    """Compare one processed recording with one model run (see the module notes for the score).

    Parameters
    ----------
    measured : MeasuredAE
        From :func:`aetool.validate.inputs.load_measured`.
    run : ModelRun
        From :func:`aetool.validate.inputs.load_run`.
    windows : sequence of (lo, hi), optional
        Event windows in deg (default ``[(375, 385)]``).
    margin_deg : float
        Margin around each window for the shape and the model's nearest peak, deg.
    fail_under : float
        Threshold of ``passed``, in [0, 1].

    Returns
    -------
    ValidationResult
    """
    wins = check_windows(windows)
    if not margin_deg > 0:
        raise InputError(f"--margin (margin_deg) = {margin_deg!r}: expected > 0 deg")
    if not 0.0 <= fail_under <= 1.0:
        raise InputError(f"--fail-under {fail_under!r}: expected a score between 0 and 1")
    s = measured.event_settings
    # detect with the signal path's own settings and windows plus ours, so that the baseline
    # regions exclude the same windows as in `aetool process` (same numbers for the same window)
    extra = tuple(w for w in wins if w not in s.windows)
    settings = EventSettings(**{**s.__dict__, "windows": s.windows + extra})
    events = detect_events(measured.ae, settings)
    by_window = {e.window_deg: e for e in events.events}
    angle = measured.ae.angle_deg
    ae_curve = measured.ae.ensemble(s.statistic)
    # the prominence of the AE uses the median over cycles: a spurious burst in one cycle (a
    # knock on the block, an over-range) is not "the rest of the stroke"; the event, which
    # recurs every cycle, survives the median
    ae_median = measured.ae.ensemble("median")
    model_curve = _periodic_interp(angle, run.crank_deg, run.friction_asperity_N)
    out = []
    for lo, hi in wins:
        ev = by_window[(lo, hi)]
        region = _in(angle, lo - margin_deg, hi + margin_deg)
        p_deg, p_N, where = predicted_peak(
            run.crank_deg, run.friction_asperity_N, (lo, hi), margin_deg
        )
        present = bool(ev.detected)
        ci = ev.peak_ci_deg
        half_ci = (
            0.0
            if ci is None or ev.peak_deg is None
            else max(ev.peak_deg - ci[0], ci[1] - ev.peak_deg, 0.0)
        )
        u = half_ci + 0.5 * run.step_deg
        offset = None if ev.peak_deg is None else float(ev.peak_deg - p_deg)
        s_off = (
            0.0
            if offset is None
            else float(np.clip(1.0 - max(0.0, abs(offset) - u) / OFFSET_TOLERANCE_DEG, 0, 1))
        )
        r = shape_correlation(normalise(ae_curve[region]), normalise(model_curve[region]))
        rho_m = prominence_ratio(angle, ae_median, (lo, hi), margin_deg)
        rho_p = prominence_ratio(angle, model_curve, (lo, hi), margin_deg)
        s_shape = max(0.0, r)
        s_prom = min(_s_ratio(rho_m), _s_ratio(rho_p))
        score = float(present) * (
            WEIGHTS["offset"] * s_off + WEIGHTS["shape"] * s_shape + WEIGHTS["prominence"] * s_prom
        )
        inside = _in(angle, lo, hi)
        amp = (
            float(np.nanmax(ae_curve[inside]))
            if np.isfinite(ae_curve[inside]).any()
            else float("nan")
        )
        out.append(
            WindowCriteria(
                (lo, hi),
                float(margin_deg),
                present,
                ev.peak_deg,
                ci,
                ev.snr_db,
                amp,
                p_deg,
                p_N,
                where,
                offset,
                u,
                r,
                rho_m,
                rho_p,
                s_off,
                s_shape,
                s_prom,
                float(score),
            )
        )
    total = float(np.mean([w.score for w in out]))
    return ValidationResult(
        measured, run, tuple(out), total, float(fail_under), ae_curve, model_curve
    )


@dataclass(frozen=True)
class ValidationResult:
    """One recording against one model run.

    Attributes
    ----------
    score : float
        Mean of the per-window scores, in [0, 1].
    passed : bool
        ``score ≥ fail_under``.
    windows : tuple of WindowCriteria
        The per-window breakdown.
    criteria : dict
        The breakdown as plain values (first window; every window under ``"windows"``).
    """

    measured: MeasuredAE
    run: ModelRun
    windows: tuple[WindowCriteria, ...]
    score: float
    fail_under: float
    ae_curve: np.ndarray = field(repr=False)
    model_curve_N: np.ndarray = field(repr=False)

    @property
    def passed(self) -> bool:
        """Whether the score reaches ``fail_under`` (the CLI's exit 0 rather than 1)."""
        return self.score >= self.fail_under

    @property
    def criteria(self) -> dict[str, Any]:
        """The first window's criterion scores (``present``, ``offset``, ``shape``,
        ``prominence``), its r and ρ, the weights, the margin [°] and the offset tolerance [°]."""
        first = self.windows[0]
        return {
            "present": first.present,
            "offset": first.s_offset,
            "shape": first.s_shape,
            "prominence": first.s_prominence,
            "shape_r": first.shape_r,
            "prominence_ratio_measured": first.to_json()["prominence_ratio_measured"],
            "prominence_ratio_predicted": first.to_json()["prominence_ratio_predicted"],
            "weights": dict(WEIGHTS),
            "margin_deg": first.margin_deg,
            "offset_tolerance_deg": OFFSET_TOLERANCE_DEG,
        }

    def to_json(self) -> dict[str, Any]:
        """The ``validate --json`` record of this pair.

        Returns
        -------
        dict
            ``score``, ``passed``, ``fail_under``, ``criteria``, the first window's peak
            angles and offset [°], every window (``windows`` and the ``*_per_window`` lists),
            and the ``recording`` and ``run`` it compared (operating points in rpm and N·m).
        """
        wins = [w.to_json() for w in self.windows]
        first = wins[0]
        return {
            "score": self.score,
            "passed": self.passed,
            "fail_under": self.fail_under,
            "criteria": self.criteria,
            "measured_peak_deg": first["measured_peak_deg"],
            "predicted_peak_deg": first["predicted_peak_deg"],
            "offset_deg": first["offset_deg"],
            "measured_peak_ci_deg": first["measured_peak_ci_deg"],
            "windows": wins,
            "measured_peak_deg_per_window": [w["measured_peak_deg"] for w in wins],
            "predicted_peak_deg_per_window": [w["predicted_peak_deg"] for w in wins],
            "offset_deg_per_window": [w["offset_deg"] for w in wins],
            "recording": {
                "store": str(self.measured.store),
                "id": self.measured.recording_id,
                "rpm": self.measured.op.rpm,
                "torque_Nm": self.measured.op.torque_Nm,
                "rpm_mean": self.measured.rpm_mean
                if math.isfinite(self.measured.rpm_mean)
                else None,
            },
            "run": {
                "path": str(self.run.path),
                "model": self.run.model,
                "dataset": self.run.dataset,
                "case": self.run.case_name,
                "rpm": self.run.op.rpm,
                "torque_Nm": self.run.op.torque_Nm,
                "step_deg": self.run.step_deg,
            },
        }

    def to_dataframe(self) -> Any:
        """One row per window; units in the column names.

        Returns
        -------
        pandas.DataFrame
            Recording, model, window and margin [°], the measured and predicted peaks [°],
            SNR [dB], peak force [N], offset [°], r, ρ and the criterion scores.
        """
        import pandas as pd

        rows = []
        for w in self.windows:
            ci = w.measured_peak_ci_deg or (None, None)
            rows.append(
                {
                    "recording": self.measured.recording_id,
                    "model": self.run.model,
                    "window_lo_deg": w.window_deg[0],
                    "window_hi_deg": w.window_deg[1],
                    "margin_deg": w.margin_deg,
                    "present": w.present,
                    "measured_peak_deg": w.measured_peak_deg,
                    "measured_ci_lo_deg": ci[0],
                    "measured_ci_hi_deg": ci[1],
                    "measured_snr_dB": w.measured_snr_db,
                    "predicted_peak_deg": w.predicted_peak_deg,
                    "predicted_peak_N": w.predicted_peak_N,
                    "offset_deg": w.offset_deg,
                    "shape_r": w.shape_r,
                    "prominence_ratio_measured": w.prominence_measured,
                    "prominence_ratio_predicted": w.prominence_predicted,
                    "s_offset": w.s_offset,
                    "s_shape": w.s_shape,
                    "s_prominence": w.s_prominence,
                    "score": w.score,
                }
            )
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None, margin_deg: float | None = None) -> Any:
        """AE versus crank angle with the windows shaded and the predicted asperity friction on a
        twin axis (Li et al. 2017 Fig. 19 style).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into these axes; default a new figure.
        margin_deg : float, optional
            Range shown beyond the windows on each side [°]; default
            :data:`aetool.validate.plots.VIEW_MARGIN_DEG`.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from aetool.validate.plots import comparison_figure

        return comparison_figure(self, ax=ax, margin_deg=margin_deg)

    def _repr_html_(self) -> str:
        verdict = "passed" if self.passed else "failed"
        head = (
            f"<b>Validation</b>: score {self.score:.3f} ({verdict} at {self.fail_under:g}); recording "
            f"{html.escape(self.measured.recording_id)} ({html.escape(self.measured.op.label())}) against model "
            f"{html.escape(self.run.model)} of {html.escape(str(self.run.path))} "
            f"({html.escape(self.run.dataset)}, {html.escape(self.run.op.label())})<br>"
        )
        return head + self.to_dataframe().to_html(index=False, float_format=lambda v: f"{v:.3f}")


def validate(
    store: str | Path,
    run: str | Path | Sequence[str | Path],
    id: str | None = None,
    model: str | None = None,
    windows: Sequence[Sequence[float]] | None = None,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    fail_under: float = DEFAULT_FAIL_UNDER,
    force: bool = False,
) -> ValidationResult | ValidationSet:
    """Score predicted friction events against the measured AE of a store.

    Parameters
    ----------
    store : str or Path
        The store; its recordings must have been processed (``aetool process``).
    run : path, or sequence of paths, or a folder
        RUN.h5 file(s) of ``aetool simulate``; a folder stands for every ``*.h5`` in it.
    id : str, optional
        Recording to compare (default: the recording(s) at each run's operating point).
    model : str, optional
        Model group (default ``improved2`` if present, else ``original``).
    windows : sequence of (lo, hi), optional
        Event windows in deg (default ``[(375, 385)]``).
    margin_deg : float
        Margin around each window, deg.
    fail_under : float
        Threshold of ``passed``.
    force : bool
        Pair a run and a recording at different operating points instead of refusing.

    Returns
    -------
    ValidationResult
        For one run and one recording; a :class:`aetool.validate.pairing.ValidationSet` (the
        pairs, the load trend, the mean score) when several runs are given.
    """
    from aetool.validate.pairing import run_paths, validate_pairs

    paths = run_paths(run)
    check_windows(windows)
    result = validate_pairs(
        store,
        paths,
        rec_id=id,
        model=model,
        windows=windows,
        margin_deg=margin_deg,
        fail_under=fail_under,
        force=force,
    )
    if isinstance(run, str | Path) and not Path(run).is_dir() and len(result.pairs) == 1:
        return result.pairs[0]
    return result


__all__ = ["ValidationResult", "WindowCriteria", "compare", "load_measured", "load_run", "validate"]
