"""Run a sweep: every point in its own task, in this process or on a dask.distributed cluster.

The client process is the only writer of the ledger and the summary; each task writes only its
own part file. Task failures are retried by the scheduler (``retries``), and the tasks of a
worker that dies are run again on another one; since a part file is replaced atomically at a
fixed path and rows are keyed by point id, a point is never counted twice.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aetool.campaign.cluster import check_request, client_for
from aetool.campaign.ledger import Ledger, prepare_out_dir, remove_stale_parts, write_summary
from aetool.campaign.point import (
    PointTask,
    error_rows,
    part_is_complete,
    part_path,
    part_rows,
    run_point,
    tasks_for,
)
from aetool.campaign.spec import Sweep, load_sweep
from aetool.progress import progress
from aetool.progress import status as status_line

# called on the client after each point: (point_id, rows, client or None)
PointCallback = Callable[[str, list[dict[str, Any]], Any], None]


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    sweep : Sweep
        The sweep that ran.
    out_dir : Path
        Its output directory.
    summary : pandas.DataFrame
        One row per point and model, in sweep order (``summary.parquet``).
    ran : list of str
        Points simulated in this run.
    kept : list of str
        Points whose complete part file an earlier run had left (``resume``).
    failed : dict
        Point id → error message of points that raised (after the retries).
    scheduler : str
        ``in-process``, ``local:N`` or the scheduler's address.
    seconds : float
        Wall time of the run [s].
    """

    sweep: Sweep
    out_dir: Path
    summary: Any
    ran: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    scheduler: str = "in-process"
    seconds: float = 0.0

    @property
    def nonconverged(self) -> list[str]:
        """Points with at least one model that has non-converged steps (ids)."""
        df = self.summary
        return sorted(set(df.loc[df["status"] == "not converged", "point_id"]))

    def to_json(self) -> dict[str, Any]:
        """The ``aetool simulate --sweep --json`` object (NaN written as null).

        Returns
        -------
        dict
            ``sweep``, ``out_dir``, ``summary`` (the parquet file), counts, the lists of ran /
            kept / failed / non-converged points, and ``rows`` (the summary's records).
        """
        import math

        rows = []
        for rec in self.summary.to_dict(orient="records"):
            rows.append(
                {
                    k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in rec.items()
                }
            )
        return {
            "sweep": str(self.sweep.path),
            "sweep_sha256": self.sweep.sha256,
            "out_dir": str(self.out_dir),
            "summary": str(self.out_dir / "summary.parquet"),
            "scheduler": self.scheduler,
            "points": len(self.sweep.points),
            "models": list(self.sweep.run.models),
            "ran": self.ran,
            "kept": self.kept,
            "failed": self.failed,
            "nonconverged": self.nonconverged,
            "seconds": round(self.seconds, 3),
            "rows": rows,
        }


def _frame(sweep: Sweep, rows: dict[str, list[dict[str, Any]]]) -> Any:
    import pandas as pd

    ordered = [r for pt in sweep.points for r in rows.get(pt.point_id, [])]
    df = pd.DataFrame.from_records(ordered)
    first = ["point_id", "model", *sweep.keys]
    return df[first + [c for c in df.columns if c not in first]]


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _run_local(
    todo: list[PointTask], done: Callable[[PointTask, list[dict[str, Any]] | BaseException], None]
) -> None:
    for task in todo:
        try:
            rows = run_point(task)
        except Exception as exc:  # a failed point is recorded; the others still run
            done(task, exc)
        else:
            done(task, rows)


def _run_distributed(
    client: Any,
    todo: list[PointTask],
    retries: int,
    done: Callable[[PointTask, list[dict[str, Any]] | BaseException], None],
) -> None:
    import uuid

    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    by_key: dict[str, PointTask] = {}
    futures = []
    for task in todo:
        key = f"aetool-sweep-{task.point.point_id}-{token}"
        fut = client.submit(run_point, task, key=key, retries=retries, pure=False)
        by_key[fut.key] = task
        futures.append(fut)
    try:
        for fut in as_completed(futures):
            task = by_key[fut.key]
            try:
                rows = fut.result()
            except Exception as exc:  # retries used up, or the task's workers kept dying
                done(task, exc)
            else:
                done(task, rows)
    finally:
        client.cancel([f for f in futures if not f.done()])


def run_sweep(
    sweep: Sweep | str | Path,
    out_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    client: Any = None,
    retries: int = 2,
    show_progress: bool = True,
    on_point: PointCallback | None = None,
) -> SweepResult:
    """Run every point of a sweep into OUTDIR and write its ledger and summary.

    Parameters
    ----------
    sweep : Sweep, str or Path
        A loaded sweep or the SWEEP.toml file (:func:`aetool.campaign.spec.load_sweep`).
    out_dir : str or Path
        OUTDIR: ``sweep.json``, ``points/<point-id>.h5`` and ``summary.parquet`` go here.
    workers : int, optional
        ``N > 1``: a local cluster of N single-threaded worker processes; ``None`` or 1: run
        in this process (with a progress bar on stderr).
    scheduler : str, optional
        Address of an existing dask.distributed scheduler to run the points on (OUTDIR must
        be on a file system its workers share).
    resume : bool
        Complete an earlier run in OUTDIR: points with a verified complete part file are kept,
        the others run. Without it an OUTDIR that holds results is refused.
    client : distributed.Client, optional
        An already connected client to use instead of ``workers`` / ``scheduler``.
    retries : int
        Times the scheduler retries a point whose task raised.
    show_progress : bool
        Show a progress bar (points done) on stderr.
    on_point : callable, optional
        Called on the client after each point as ``on_point(point_id, rows, client)``.

    Returns
    -------
    SweepResult
        The summary DataFrame and which points ran, were kept or failed.

    Raises
    ------
    InputError
        A bad sweep file, a bad cluster request, or an OUTDIR that may not be written.
    """
    t0 = time.perf_counter()
    sw = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    if client is None:
        check_request(workers, scheduler)
    # refuse a bad OUTDIR before a cluster starts, and write nothing before it is reachable
    prepare_out_dir(out_dir, sw, resume, create=False)
    if client is not None:
        label = str(getattr(getattr(client, "scheduler", None), "address", "client"))
        result = _execute(sw, out_dir, resume, client, label, retries, show_progress, on_point)
    else:
        with client_for(workers, scheduler) as c:
            label = "in-process" if c is None else (scheduler or f"local:{workers}")
            result = _execute(sw, out_dir, resume, c, label, retries, show_progress, on_point)
    result.seconds = time.perf_counter() - t0
    return result


def _execute(
    sw: Sweep,
    out_dir: str | Path,
    resume: bool,
    client: Any,
    label: str,
    retries: int,
    show_progress: bool,
    on_point: PointCallback | None,
) -> SweepResult:
    out = prepare_out_dir(out_dir, sw, resume)
    ledger = Ledger(out, sw)
    result = SweepResult(sweep=sw, out_dir=out, summary=None, scheduler=label)
    rows: dict[str, list[dict[str, Any]]] = {}
    todo: list[PointTask] = []
    for task in tasks_for(sw, out):
        final = part_path(task)
        if resume and part_is_complete(final, task):
            rows[task.point.point_id] = part_rows(final, task)
            result.kept.append(task.point.point_id)
            ledger.mark(task.point.point_id, "kept")
        else:
            todo.append(task)
    ledger.write()

    bar: Any = None

    def done(task: PointTask, outcome: list[dict[str, Any]] | BaseException) -> None:
        pid = task.point.point_id
        if isinstance(outcome, BaseException):
            message = _one_line(outcome)
            rows[pid] = error_rows(task, message)
            result.failed[pid] = message
            ledger.mark(pid, "error", message)
        elif any(r["status"] == "error" for r in outcome):
            rows[pid] = outcome
            result.failed[pid] = outcome[0]["error"]
            ledger.mark(pid, "error", outcome[0]["error"])
        else:
            rows[pid] = outcome
            result.ran.append(pid)
            ledger.mark(pid, "done")
        if bar is not None:
            bar.update(1)
        if on_point is not None:
            on_point(pid, rows[pid], client)

    first: list[PointTask] = []
    if client is None and todo:
        # in this process the first point also compiles the solver's kernels on a cold numba
        # cache (about a minute): it runs before the bar starts, so that the bar's rate and
        # ETA are those of the points and not of the compiler
        status_line(
            f"sweep {sw.name}: first point (compiles the kernels on a first run) ...", show_progress
        )
        first, todo = todo[:1], todo[1:]
        _run_local(first, done)
    bar = progress(
        total=len(sw.points),
        desc=f"sweep {sw.name}",
        unit="point",
        enabled=show_progress,
        initial=len(result.kept) + len(first),
    )
    try:
        if client is None:
            _run_local(todo, done)
        else:
            _run_distributed(client, todo, retries, done)
    finally:
        bar.close()
        ledger.write()
    remove_stale_parts(out)  # every task has ended: a temporary file left was a dead worker's
    result.summary = _frame(sw, rows)
    write_summary(out, result.summary)
    return result


__all__ = ["SweepResult", "run_sweep"]
