"""Several operating points: runs matched to recordings by (rpm, torque), and the load trend.

A recording carries its nominal operating point from the channel map's ``[engine]`` table; a
RUN.h5 carries its case (``case_toml``, ``[engine] rpm`` and ``torque_Nm``). Each run is paired
with the recording(s) at its point; a run and a recording at different points are refused
unless ``force``. The paper's load trend (Li et al. 2017 §4.3: at a given speed, a higher load
gives a larger peak near 380° in the AE and in the model) is checked as rank agreement: the
Kendall τ between torque and the peak height at each speed, for the AE and for the model.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from aetool.errors import InputError
from aetool.validate.compare import (
    DEFAULT_FAIL_UNDER,
    DEFAULT_MARGIN_DEG,
    ValidationResult,
    compare,
)
from aetool.validate.inputs import load_measured, load_run, recording_ops


def _is_run(path: Path) -> bool:
    import h5py

    try:
        with h5py.File(path, "r") as h5:
            fmt = h5.attrs.get("format", "")
    except OSError:
        return False
    return (fmt.decode() if isinstance(fmt, bytes) else str(fmt)) == "aetool-run"


def run_paths(run: str | Path | Sequence[str | Path]) -> list[Path]:
    """RUN.h5 paths: the files given (checked when read), and in a folder its ``*.h5`` files that
    are aetool runs (sorted; a store or other HDF5 file beside them is passed over).

    Parameters
    ----------
    run : str, Path or sequence of them
        RUN.h5 files and/or folders holding them.

    Returns
    -------
    list of Path
        The run files, in the order given (a folder's sorted by name).

    Raises
    ------
    InputError
        Nothing given, or a folder holding no aetool run.
    """
    items = [run] if isinstance(run, str | Path) else list(run)
    if not items:
        raise InputError("RUN.h5: no run file given")
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = [f for f in sorted(p.glob("*.h5")) if _is_run(f)]
            if not found:
                raise InputError(
                    f"{p}: folder holds no RUN.h5 file (no *.h5 with format 'aetool-run')"
                )
            out.extend(found)
        else:
            out.append(p)
    return out


@dataclass(frozen=True)
class ValidationSet:
    """Every (recording, run) pair, and the load trend across operating points.

    ``score`` is the mean over pairs; ``passed`` requires every pair's score ≥ ``fail_under``.
    """

    pairs: tuple[ValidationResult, ...]
    trend: dict[str, Any]
    fail_under: float
    skipped: tuple[str, ...] = ()

    @property
    def score(self) -> float:
        """Mean of the pairs' scores, in [0, 1]."""
        return float(np.mean([p.score for p in self.pairs]))

    @property
    def passed(self) -> bool:
        """Whether every pair's score reaches ``fail_under``."""
        return all(p.passed for p in self.pairs)

    @property
    def criteria(self) -> dict[str, Any]:
        """Each pair's :attr:`ValidationResult.criteria`, keyed ``"<recording>|<run file>"``."""
        return {f"{p.measured.recording_id}|{p.run.path.name}": p.criteria for p in self.pairs}

    def to_json(self) -> dict[str, Any]:
        """The ``validate --json`` object (first pair's fields at the top, as for one pair).

        Returns
        -------
        dict
            The first pair's record with the set's ``score`` and ``passed``, then ``pairs``
            (every pair's record), ``trend`` (:func:`load_trend`) and ``skipped`` (run files
            matching no recording).
        """
        first = self.pairs[0].to_json()
        return {
            **first,
            "score": self.score,
            "passed": self.passed,
            "pairs": [p.to_json() for p in self.pairs],
            "trend": self.trend,
            "skipped": list(self.skipped),
        }

    def to_dataframe(self) -> Any:
        """Every pair's windows in one table (:meth:`ValidationResult.to_dataframe`).

        Returns
        -------
        pandas.DataFrame
            One row per (pair, window); units in the column names.
        """
        import pandas as pd

        return pd.concat([p.to_dataframe() for p in self.pairs], ignore_index=True)

    def plot(self) -> Any:
        """One Fig.-19-style panel per pair, stacked.

        Returns
        -------
        matplotlib.figure.Figure
            AE and predicted asperity friction [N] over crank angle [°], one row per pair.
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 3.6 * len(self.pairs)), layout="constrained")
        axes = fig.subplots(len(self.pairs), 1, squeeze=False)[:, 0]
        for ax, pair in zip(axes, self.pairs):
            pair.plot(ax=ax)
        return fig

    def _repr_html_(self) -> str:
        verdict = "passed" if self.passed else "failed"
        head = (
            f"<b>Validation of {len(self.pairs)} operating points</b>: mean score {self.score:.3f} "
            f"({verdict} at {self.fail_under:g}); load trend agrees: "
            f"{html.escape(str(self.trend.get('agrees')))}<br>"
        )
        return head + self.to_dataframe().to_html(index=False, float_format=lambda v: f"{v:.3f}")


def _match(
    store: Path, runs: list[Any], rec_id: str | None, force: bool
) -> tuple[list[tuple[Any, Any]], list[str]]:
    ops = recording_ops(store)
    if rec_id is not None:
        if rec_id not in ops:
            raise InputError(
                f"{store}: no recording {rec_id!r} (recordings: {', '.join(ops) or 'none'})"
            )
        ops = {rec_id: ops[rec_id]}
    if not ops:
        raise InputError(f"{store}: holds no recording")
    wanted: list[tuple[str, Any]] = []
    skipped: list[str] = []
    if len(runs) == 1 and len(ops) == 1:
        (rid, op), run = next(iter(ops.items())), runs[0]
        if not run.op.matches(op) and not force:
            raise InputError(
                f"{run.path}: case at {run.op.label()} but recording {rid!r} in {store} is at "
                f"{op.label()}; use --force to compare them anyway"
            )
        wanted.append((rid, run))
    else:
        for run in runs:
            at = [rid for rid, op in ops.items() if run.op.matches(op)]
            if not at:
                have = ", ".join(f"{rid!r} at {op.label()}" for rid, op in ops.items())
                if not force:
                    raise InputError(
                        f"{run.path}: case at {run.op.label()} matches no recording in {store} "
                        f"({have}); use --force to skip it"
                    )
                skipped.append(str(run.path))
                continue
            wanted.extend((rid, run) for rid in at)
    if not wanted:
        raise InputError(f"{store}: no recording at the operating point of any run given")
    # only the paired recordings must be processed; each is read once
    measured = {rid: load_measured(store, rid) for rid in dict.fromkeys(rid for rid, _ in wanted)}
    return [(measured[rid], run) for rid, run in wanted], skipped


def validate_pairs(
    store: str | Path,
    run_files: Sequence[Path],
    rec_id: str | None = None,
    model: str | None = None,
    windows: Sequence[Sequence[float]] | None = None,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    fail_under: float = DEFAULT_FAIL_UNDER,
    force: bool = False,
) -> ValidationSet:
    """Load and check every input, pair runs with recordings, score each pair, check the trend.

    Parameters
    ----------
    store : str or Path
        Processed recording store.
    run_files : sequence of Path
        RUN.h5 files (see :func:`run_paths`).
    rec_id : str, optional
        Compare every run with this recording; default: pair by operating point.
    model : str, optional
        Model group of the runs; default ``improved2`` where present, else ``original``.
    windows : sequence of (float, float), optional
        Event windows LO HI [°]; default 375–385°.
    margin_deg : float
        Margin around each window [°].
    fail_under : float
        Score below which a pair fails, in [0, 1].
    force : bool
        Skip runs that match no recording instead of refusing.

    Returns
    -------
    ValidationSet
        The scored pairs, the load trend, the threshold and the skipped run files.

    Raises
    ------
    InputError
        An unreadable input, or a run matching no recording without ``force``.
    """
    store = Path(store)
    runs = [load_run(p, model) for p in run_files]
    pairs, skipped = _match(store, runs, rec_id, force)
    results = tuple(compare(m, r, windows, margin_deg, fail_under) for m, r in pairs)
    return ValidationSet(results, load_trend(results), float(fail_under), tuple(skipped))


def _tau(x: Sequence[float], y: Sequence[float]) -> float | None:
    from scipy.stats import kendalltau

    if len(x) < 2 or len(set(x)) < 2:
        return None
    tau = kendalltau(x, y).statistic
    return None if tau is None or not math.isfinite(tau) else float(tau)


def _tau_defined(x: Sequence[float], y: Sequence[float | None]) -> float | None:
    pairs = [(xi, yi) for xi, yi in zip(x, y, strict=True) if yi is not None]
    return _tau([xi for xi, _ in pairs], [yi for _, yi in pairs])


class _TrendPoint(NamedTuple):
    recording: str
    run: str
    rpm: float
    torque_Nm: float
    window_deg: list[float]
    measured_peak: float | None
    predicted_peak_N: float | None


def load_trend(results: Sequence[ValidationResult]) -> dict[str, Any]:
    """Rank agreement of peak height with load, at each speed, in the AE and in the model.

    For each pair: the measured peak height (maximum of the AE ensemble in the first window,
    the AE channel's unit) and the predicted peak |F_asperity| (N). Per speed with ≥ 2 loads:
    Kendall τ(torque, measured) and τ(torque, predicted). ``agrees``: every such τ is > 0 for
    both curves (``None`` when no speed has two loads).

    Parameters
    ----------
    results : sequence of ValidationResult
        The scored pairs; the first window of each gives its peak heights.

    Returns
    -------
    dict
        JSON-ready: ``points`` (one dict per pair: recording, run, rpm [1/min], torque_Nm [N·m],
        window_deg [°], measured_peak [AE unit], predicted_peak_N [N]), ``by_rpm`` (per speed:
        the loads, both peak lists and ``tau_measured`` / ``tau_predicted``, ``None`` where
        undefined), ``agrees`` (bool or ``None``) and ``tau_measured_vs_predicted`` over all
        pairs.
    """
    points: list[_TrendPoint] = []
    for r in results:
        w = r.windows[0]
        rpm, torque_Nm = r.run.op.rpm, r.run.op.torque_Nm
        if rpm is None or torque_Nm is None:
            continue  # no place on a load trend (load_run always gives a run its point)
        points.append(
            _TrendPoint(
                recording=r.measured.recording_id,
                run=str(r.run.path),
                rpm=rpm,
                torque_Nm=torque_Nm,
                window_deg=list(w.window_deg),
                measured_peak=_finite(w.measured_amplitude),
                predicted_peak_N=_finite(w.predicted_peak_N),
            )
        )
    by_rpm: list[dict[str, Any]] = []
    taus: list[tuple[float, float | None]] = []
    for rpm in sorted({p.rpm for p in points}):
        pts = sorted((p for p in points if p.rpm == rpm), key=lambda p: p.torque_Nm)
        torque = [p.torque_Nm for p in pts]
        meas = [p.measured_peak for p in pts]
        pred = [p.predicted_peak_N for p in pts]
        tau_measured = _tau_defined(torque, meas)
        tau_predicted = _tau_defined(torque, pred)
        by_rpm.append(
            {
                "rpm": rpm,
                "torque_Nm": torque,
                "measured_peak": meas,
                "predicted_peak_N": pred,
                "tau_measured": tau_measured,
                "tau_predicted": tau_predicted,
            }
        )
        if tau_measured is not None:
            taus.append((tau_measured, tau_predicted))
    agrees = None if not taus else all(tp is not None and tm > 0 and tp > 0 for tm, tp in taus)
    both = [
        (p.measured_peak, p.predicted_peak_N)
        for p in points
        if p.measured_peak is not None and p.predicted_peak_N is not None
    ]
    return {
        "points": [p._asdict() for p in points],
        "by_rpm": by_rpm,
        "agrees": agrees,
        "tau_measured_vs_predicted": _tau([m for m, _ in both], [q for _, q in both]),
    }


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)
