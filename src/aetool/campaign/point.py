"""One sweep point: simulate it, write ``points/<point-id>.h5`` atomically, summarise it.

The part file is a RUN.h5 (:func:`aetool.lubrication.runfile.write_run`) with the sweep's
attributes added to its root before it is moved into place, ``sweep_complete`` last::

    sweep_point_id, sweep_params (JSON: dotted case key -> value, case-file units),
    sweep_sha256 (of the sweep file), sweep_case_sha256 (of the base case), sweep_name,
    sweep_models (JSON), sweep_complete = True

A part file counts as done only if it opens, is complete and carries this point's parameters
and this sweep's hashes; anything else is run again and replaced. Since a rerun of a point
(a retried task, a worker killed after writing) replaces the same path with the same content,
a point is never duplicated.
"""

from __future__ import annotations

import json
import os
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aetool.campaign.spec import Point, RunOptions, Sweep

# columns of a summary row besides the point's parameters, in order, with their meaning
METRICS: dict[str, str] = {
    "F_asperity_peak_N": "peak |asperity friction| over converged steps [N]",
    "asperity_peak_deg": "crank angle of that peak [°CA]",
    "friction_power_mean_W": "mean dissipated friction power over converged steps [W]",
    "hmin_min_m": "smallest minimum film thickness over converged steps [m]",
    "hmin_min_deg": "crank angle of that minimum [°CA]",
    "steps": "crank steps in the cycle",
    "failed_steps": "steps that did not converge",
    "collapsed_steps": "non-converged steps that are ring collapse",
    "seconds": "solver time of the model [s]",
}


@dataclass(frozen=True)
class PointTask:
    """Everything a worker needs to run one point (picklable).

    Attributes
    ----------
    point : Point
        The point (id, parameters, case).
    run : RunOptions
        Models and solver options.
    out_dir : str
        The sweep's output directory; the part file goes to ``points/<point_id>.h5``.
    sweep_name : str
        The sweep's name.
    sweep_sha256 : str
        SHA-256 of the sweep file (hex).
    case_sha256 : str
        SHA-256 of the base case file (hex).
    """

    point: Point
    run: RunOptions
    out_dir: str
    sweep_name: str
    sweep_sha256: str
    case_sha256: str


def tasks_for(sweep: Sweep, out_dir: str | Path) -> list[PointTask]:
    """One task per point of a sweep.

    Parameters
    ----------
    sweep : Sweep
        The loaded sweep.
    out_dir : str or Path
        The sweep's output directory.

    Returns
    -------
    list of PointTask
        In sweep order.
    """
    return [
        PointTask(p, sweep.run, str(out_dir), sweep.name, sweep.sha256, sweep.case_sha256)
        for p in sweep.points
    ]


def part_path(task: PointTask) -> Path:
    """The part file of a task's point.

    Parameters
    ----------
    task : PointTask
        The task.

    Returns
    -------
    Path
        ``<out_dir>/points/<point_id>.h5``.
    """
    return Path(task.out_dir) / "points" / f"{task.point.point_id}.h5"


def _params_json(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True)


def _text(v: Any) -> Any:
    return v.decode(errors="replace") if isinstance(v, bytes) else v


def part_is_complete(path: str | Path, task: PointTask) -> bool:
    """Whether a part file is a complete result of this task's point in this sweep.

    Parameters
    ----------
    path : str or Path
        The part file.
    task : PointTask
        The point it should hold.

    Returns
    -------
    bool
        True if it opens as a RUN.h5, ``sweep_complete`` is set, its point id, parameters,
        sweep and case hashes match, and every model's group holds its per-step data.
    """
    import h5py

    p = Path(path)
    if not p.is_file():
        return False
    try:
        with h5py.File(p, "r") as h5:
            a = h5.attrs
            if _text(a.get("format")) != "aetool-run" or not bool(a.get("sweep_complete", False)):
                return False
            if _text(a.get("sweep_point_id")) != task.point.point_id:
                return False
            if _text(a.get("sweep_sha256")) != task.sweep_sha256:
                return False
            if _text(a.get("sweep_case_sha256")) != task.case_sha256:
                return False
            if json.loads(_text(a.get("sweep_params", "null"))) != json.loads(
                _params_json(task.point.params)
            ):
                return False
            for model in task.run.models:
                g = h5.get(model)
                if g is None or "crank_deg" not in g or "status" not in g:
                    return False
                if g["status"].shape != g["crank_deg"].shape:
                    return False
    except (OSError, ValueError, KeyError, RuntimeError):
        return False  # truncated or damaged: run the point again
    return True


def part_rows(path: str | Path, task: PointTask) -> list[dict[str, Any]]:
    """The summary rows (one per model) of a complete part file.

    Parameters
    ----------
    path : str or Path
        The part file.
    task : PointTask
        Its point.

    Returns
    -------
    list of dict
        ``point_id``, ``model``, the point's parameters (case-file units), the :data:`METRICS`
        (SI; NaN where no step converged), ``status`` (``ok`` or ``not converged``) and
        ``file`` (the part file relative to the output directory).
    """
    import h5py

    from aetool.lubrication import _kernels as K

    rows = []
    with h5py.File(path, "r") as h5:
        for model in task.run.models:
            g = h5[model]
            crank = g["crank_deg"][()]
            status = g["status"][()]
            ok = status == 0
            th = crank[ok]
            fa = np.abs(g["F_asperity_N"][()][ok])
            hmin = g["hmin_m"][()][ok]
            power = g["friction_power_W"][()][ok]
            empty = th.size == 0
            nan = float("nan")
            rows.append(
                {
                    "point_id": task.point.point_id,
                    "model": model,
                    **task.point.params,
                    "F_asperity_peak_N": nan if empty else float(fa.max()),
                    "asperity_peak_deg": nan if empty else float(th[int(np.argmax(fa))]),
                    "friction_power_mean_W": nan if empty else float(power.mean()),
                    "hmin_min_m": nan if empty else float(hmin.min()),
                    "hmin_min_deg": nan if empty else float(th[int(np.argmin(hmin))]),
                    "steps": int(crank.size),
                    "failed_steps": int((~ok).sum()),
                    "collapsed_steps": int((status == K.RING_COLLAPSE).sum()),
                    "seconds": float(g.attrs.get("seconds", nan)),
                    "status": "ok" if ok.all() else "not converged",
                    "error": "",
                    "file": f"points/{task.point.point_id}.h5",
                }
            )
    return rows


def error_rows(task: PointTask, message: str) -> list[dict[str, Any]]:
    """Summary rows of a point that failed (no part file), one per model.

    Parameters
    ----------
    task : PointTask
        The point.
    message : str
        What went wrong (the exception, one line).

    Returns
    -------
    list of dict
        Same columns as :func:`part_rows`; metrics NaN, ``status`` ``error``, ``file`` empty.
    """
    nan = float("nan")
    return [
        {
            "point_id": task.point.point_id,
            "model": model,
            **task.point.params,
            **{k: (0 if k.endswith("steps") else nan) for k in METRICS},
            "status": "error",
            "error": " ".join(message.split()),
            "file": "",
        }
        for model in task.run.models
    ]


def _simulate(task: PointTask) -> list[Any]:
    from aetool.lubrication.simulate import simulate

    run = task.run
    results = []
    with warnings.catch_warnings():
        # non-convergence is in the part file's status and the summary row, not a warning
        warnings.simplefilter("ignore")
        for model in run.models:
            res = simulate(
                task.point.case,
                model=model,
                step_deg=run.step_deg,
                nodes=run.nodes,
                cavitation=run.cavitation,
                strips=run.strips,
                film=run.film,
                threads=1,
            )
            results.append(res)
    return results


def run_point(task: PointTask) -> list[dict[str, Any]]:
    """Run one point (unless its complete part file is already there) and summarise it.

    The part file is written under a temporary name in ``points/``, stamped with the sweep's
    attributes, and moved into place with ``os.replace``: it is either absent or complete.

    Parameters
    ----------
    task : PointTask
        The point and how to run it.

    Returns
    -------
    list of dict
        The point's summary rows (:func:`part_rows`), read back from the part file; for a
        point whose input the solver rejects (:class:`InputError`), its :func:`error_rows`
        (no part file, not retried).
    """
    import h5py

    from aetool.errors import InputError
    from aetool.lubrication.runfile import write_run

    final = part_path(task)
    if part_is_complete(final, task):
        return part_rows(final, task)  # an earlier attempt finished before its worker died
    try:
        results = _simulate(task)
    except InputError as exc:
        # bad input fails the same way on every attempt: report it, do not retry it
        return error_rows(task, f"InputError: {exc}")
    tmp = final.parent / f".{task.point.point_id}.{uuid.uuid4().hex}.tmp.h5"
    try:
        write_run(tmp, results)
        with h5py.File(tmp, "a") as h5:
            h5.attrs["sweep_point_id"] = task.point.point_id
            h5.attrs["sweep_params"] = _params_json(task.point.params)
            h5.attrs["sweep_sha256"] = task.sweep_sha256
            h5.attrs["sweep_case_sha256"] = task.case_sha256
            h5.attrs["sweep_name"] = task.sweep_name
            h5.attrs["sweep_models"] = json.dumps(list(task.run.models))
            h5.attrs["sweep_complete"] = True
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return part_rows(final, task)


__all__ = [
    "METRICS",
    "PointTask",
    "error_rows",
    "part_is_complete",
    "part_path",
    "part_rows",
    "run_point",
    "tasks_for",
]
