"""Batch ingest, process and validate: one task per input, recording or pair, on a dask cluster.

Workers only read: an ingest task converts one input into a staged file of its own
(:func:`aetool.io.stage_recording`), a process task reads one recording of the store and
returns its products, a validate task scores one (recording, run) pair. The client is the one
writer of the store: it copies finished staged recordings into store transactions in input
order (so recordings get the generations an in-process ingest gives them) and commits them in
batches as they arrive, so an interrupted batch keeps what it committed and a run again with
``resume`` does only the rest. Tasks that raise are retried by the scheduler, and the tasks of
a worker that dies run again on another one; a staged file is renamed into place whole and
named by its input, so a task run twice still gives one recording.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from aetool.campaign.cluster import check_request, client_for
from aetool.errors import InputError, StoreError
from aetool.progress import progress

#: a finished recording is committed at once when the last commit is this old (the first one
#: always), else with the next one: a commit of a single-file store copies the whole store, so
#: not one commit per recording
COMMIT_INTERVAL_S = 1.0

#: ... or when it is this many times as old as the last commit took, if that is longer
COMMIT_SPACING = 4.0

# called on the client after each task: (tasks done, client or None)
TaskCallback = Callable[[int, Any], None]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if isinstance(exc, InputError | StoreError) else f"{type(exc).__name__}: {text}"


def run_tasks(
    client: Any,
    fn: Callable[..., Any],
    arguments: Sequence[tuple[Any, ...]],
    name: str,
    retries: int = 2,
    on_task: TaskCallback | None = None,
    costs: Sequence[float] | None = None,
) -> Iterator[tuple[int, Any]]:
    """Run ``fn(*args)`` for every argument tuple and yield the outcomes as they complete.

    Parameters
    ----------
    client : distributed.Client or None
        Where the tasks run; ``None``: one after the other in this process.
    fn : callable
        A module-level function (workers import it by name).
    arguments : sequence of tuple
        One argument tuple per task.
    name : str
        Prefix of the tasks' keys (``aetool-<name>-<index>-<token>``).
    retries : int
        Times the scheduler runs a task again after it raised.
    on_task : callable, optional
        Called on the client after each task as ``on_task(tasks_done, client)``.
    costs : sequence of float, optional
        Each task's expected cost (any unit: bytes, samples); a cluster starts the costly
        ones first (see :func:`largest_first`).

    Yields
    ------
    tuple of (int, object)
        The task's index in ``arguments`` and its result, or the exception it raised (after
        the retries).
    """
    done = 0
    if client is None:
        for i, args in enumerate(arguments):
            try:
                outcome: Any = fn(*args)
            except Exception as exc:  # one failed task is reported; the others still run
                outcome = exc
            done += 1
            if on_task is not None:
                on_task(done, None)
            yield i, outcome
        return
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    keys = [f"aetool-{name}-{i}-{token}" for i in range(len(arguments))]
    futures = submit_largest_first(client, fn, arguments, keys, costs, retries)
    index = {key: i for i, key in enumerate(keys)}
    try:
        for fut in as_completed(futures):
            try:
                outcome = fut.result()
            except Exception as exc:  # retries used up, or the task's workers kept dying
                outcome = exc
            done += 1
            if on_task is not None:
                on_task(done, client)
            yield index[fut.key], outcome
    finally:
        client.cancel([f for f in futures if not f.done()])


def largest_first(costs: Sequence[float]) -> list[int]:
    """Scheduler priorities that start the costliest tasks first.

    A batch's recordings differ in length (the same duration at other speeds, other
    durations); run in input order, a long one started last keeps one worker busy while the
    others have nothing left. Longest first (Graham's LPT rule) leaves the short ones to
    fill in at the end, within 4/3 of the best possible finish.

    Parameters
    ----------
    costs : sequence of float
        Each task's expected cost, in any one unit.

    Returns
    -------
    list of int
        Each task's ``priority`` for ``Client.submit``: higher runs first; equal costs keep
        their input order.
    """
    order = sorted(range(len(costs)), key=lambda i: (-costs[i], i))
    priority = [0] * len(costs)
    for rank, i in enumerate(order):
        priority[i] = len(costs) - rank
    return priority


def submit_largest_first(
    client: Any,
    fn: Callable[..., Any],
    arguments: Sequence[tuple[Any, ...]],
    keys: Sequence[str],
    costs: Sequence[float] | None,
    retries: int,
) -> list[Any]:
    """Submit ``fn(*args)`` for every argument tuple, the costliest first.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.
    fn : callable
        A module-level function (workers import it by name).
    arguments : sequence of tuple
        One argument tuple per task.
    keys : sequence of str
        Each task's key.
    costs : sequence of float or None
        Each task's expected cost (:func:`largest_first`); ``None``: all alike.
    retries : int
        Times the scheduler runs a task again after it raised.

    Returns
    -------
    list of distributed.Future
        The tasks' futures, in the order of ``arguments``.
    """
    priority = largest_first(costs if costs is not None else [0.0] * len(arguments))
    futures: list[Any] = [None] * len(arguments)
    # submitted in priority order as well: the first tasks go to idle workers as they arrive,
    # before the scheduler has seen the priorities of the later ones
    for i in sorted(range(len(arguments)), key=lambda i: -priority[i]):
        futures[i] = client.submit(
            fn, *arguments[i], key=keys[i], retries=retries, pure=False, priority=priority[i]
        )
    return futures


def scheduler_label(client: Any, workers: int | None, scheduler: str | None) -> str:
    """How a batch ran, for its JSON record.

    Parameters
    ----------
    client : distributed.Client or None
        The client the batch used.
    workers : int or None
        ``--workers`` as given.
    scheduler : str or None
        ``--scheduler`` as given.

    Returns
    -------
    str
        ``in-process``, ``local:N`` or the scheduler's address.
    """
    if client is None:
        return "in-process"
    if scheduler is not None:
        return scheduler
    if workers is not None and workers > 1:
        return f"local:{workers}"
    return str(getattr(getattr(client, "scheduler", None), "address", "client"))


@contextlib.contextmanager
def batch_client(client: Any, workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """The given client, or one from :func:`aetool.campaign.cluster.client_for`.

    Parameters
    ----------
    client : distributed.Client or None
        An already connected client (used as it is, not closed).
    workers : int or None
        Local worker processes to start when no client is given.
    scheduler : str or None
        Existing scheduler to connect to when no client is given.

    Yields
    ------
    distributed.Client or None
        The client, ``None`` for in-process work.
    """
    if client is not None:
        yield client
        return
    with client_for(workers, scheduler) as c:
        yield c


# ------------------------------------------------------------------------------------ ingest

#: folder of a store's staged files: ``.<store name>.staging/<run token>/`` beside the store
STAGING_SUFFIX = ".staging"
_OWNER = "owner"


def _staging_root(store_path: Path) -> Path:
    target = store_path.resolve()
    return target.with_name(f".{target.name}{STAGING_SUFFIX}")


def _alive(owner: str) -> bool:
    """Whether the ``host:pid`` that made a staging folder may still be using it."""
    host, _, pid = owner.partition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return True  # another machine's: not ours to judge
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _new_staging(store_path: Path) -> Path:
    """A fresh staging folder for this run; folders of runs whose process is gone are removed."""
    root = _staging_root(store_path)
    root.mkdir(exist_ok=True)
    for old in root.iterdir():
        with contextlib.suppress(OSError):
            owner = (old / _OWNER).read_text().strip()
            if not _alive(owner):
                shutil.rmtree(old, ignore_errors=True)
    run = root / uuid.uuid4().hex[:12]
    run.mkdir()
    (run / _OWNER).write_text(f"{socket.gethostname()}:{os.getpid()}\n")
    return run


def _remove_staging(run: Path) -> None:
    shutil.rmtree(run, ignore_errors=True)
    with contextlib.suppress(OSError):
        run.parent.rmdir()  # only when no other run stages into it


@contextlib.contextmanager
def product_staging(store_path: str | Path) -> Iterator[Path]:
    """A staging folder beside the store for the products of a batch's process tasks.

    Parameters
    ----------
    store_path : str or pathlib.Path
        The store (the folder is ``.<store name>.staging/<run token>/`` beside it, so that a
        linked store takes the staged files over by a rename).

    Yields
    ------
    pathlib.Path
        The folder; removed with whatever is left in it when the block ends.
    """
    run = _new_staging(Path(store_path))
    try:
        yield run
    finally:
        _remove_staging(run)


def stage_task(
    path: str,
    staged: str,
    fmt: str | None,
    channel_map: Any,
    rec_id: str,
    compression: str,
    chunk_samples: int,
) -> dict[str, Any]:
    """One ingest task: convert an input into its staged file (runs on a worker).

    Parameters
    ----------
    path : str
        The input, as an absolute path (workers need not share the client's directory).
    staged : str
        The staged file to write.
    fmt : str or None
        Format name; detected when ``None``.
    channel_map : ChannelMap or None
        The input's parsed channel map.
    rec_id : str
        Its recording id.
    compression : str
        Dataset compression.
    chunk_samples : int
        Samples per channel read and written at a time, samples.

    Returns
    -------
    dict
        What :func:`aetool.io.stage_recording` returns.
    """
    from aetool.io import stage_recording

    return stage_recording(path, staged, fmt, channel_map, rec_id, compression, chunk_samples)


class _NothingToCommit(Exception):
    """Raised inside a transaction to roll it back when every staged recording was a no-op."""


def ingest_batch(
    inputs: Sequence[str | Path],
    store_path: str | Path,
    fmt: str | None = None,
    channel_map: Any = None,
    rec_id: str | None = None,
    force: bool = False,
    compression: str | None = None,
    chunk_samples: int | None = None,
    wait_s: float | None = None,
    layout: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    client: Any = None,
    retries: int = 2,
    show_progress: bool = True,
    on_task: TaskCallback | None = None,
) -> dict[str, Any]:
    """Ingest many inputs, each converted by its own task, committed by this process alone.

    Every input is checked first (headers, channels, sizes, ids), as :func:`aetool.io.ingest`
    does, so a bad input stops the batch before anything is written. Inputs the store already
    holds under the same id with the same sha256 (and channel map) are not converted again;
    the rules for a different source under the same id, or the same source under another id,
    are the in-process ingest's. Finished recordings are committed in input order, in
    batches (:data:`COMMIT_INTERVAL_S`), each batch one atomic store transaction.

    Parameters
    ----------
    inputs : sequence of str or pathlib.Path
        Acquisition files.
    store_path : str or pathlib.Path
        The store (created if absent). With ``scheduler``, it must be on a file system the
        workers share (they write their staged files beside it).
    fmt : str or None
        Format name; detected per input when ``None``.
    channel_map : str, pathlib.Path, ChannelMap, sequence of those, or None
        As :func:`aetool.io.ingest` takes it.
    rec_id : str or None
        Recording id (one input only).
    force : bool
        Replace recordings of the same id from another source, re-ingest identical sources.
    compression : str or None
        Dataset compression (``None``: :data:`aetool.store.DEFAULT_COMPRESSION`).
    chunk_samples : int or None
        Samples per channel read at a time (``None``: the readers' default), samples.
    wait_s : float or None
        Longest wait for another writer's lock at each commit, s.
    layout : str or None
        Layout of a store this batch creates.
    workers : int or None
        ``N > 1``: a local cluster of N single-threaded worker processes; ``None`` or 1: in
        this process.
    scheduler : str or None
        Address of an existing dask.distributed scheduler.
    resume : bool
        Complete an interrupted batch: the inputs it committed are listed as ``kept``
        (instead of ``unchanged``) and not converted again.
    client : distributed.Client or None
        An already connected client to use instead of ``workers`` / ``scheduler``.
    retries : int
        Times the scheduler retries a task that raised.
    show_progress : bool
        Show a progress bar (inputs done) on stderr.
    on_task : callable, optional
        Called on the client after each task as ``on_task(tasks_done, client)``.

    Returns
    -------
    dict
        ``{"store", "recordings", "unchanged", "kept", "failed", "commits", "scheduler",
        "seconds"}``: the ingest records of the recordings committed (input order), the
        no-op inputs, the inputs an earlier run committed (``resume``), input → one-line
        error of the inputs that failed after the retries, and the number of commits.
    """
    from aetool.formats.base import DEFAULT_CHUNK_SAMPLES
    from aetool.io import channel_maps, check_inputs, existing_recordings, sha256_of
    from aetool.store import DEFAULT_COMPRESSION, DEFAULT_WAIT_S, compression_options, locked

    t0 = time.perf_counter()
    store = Path(store_path)
    compression = DEFAULT_COMPRESSION if compression is None else compression
    chunk_samples = DEFAULT_CHUNK_SAMPLES if chunk_samples is None else chunk_samples
    wait = DEFAULT_WAIT_S if wait_s is None else wait_s
    compression_options(compression, np.dtype("int16"))  # the name checked before any work
    if client is None:
        check_request(workers, scheduler)
    paths = [Path(p) for p in inputs]
    cmaps = channel_maps(paths, channel_map)
    checked = check_inputs(paths, fmt, cmaps, rec_id)

    # the inputs already in the store: settled before anything is converted
    unchanged: list[dict[str, str]] = []
    kept: list[dict[str, str]] = []
    todo: list[int] = []
    with locked(store, wait):
        existing = existing_recordings(store)
        for i, item in enumerate(checked):
            if item.rec_id in existing and not force:
                sha = sha256_of(item.files)
                held = existing[item.rec_id]
                if held["sha256"] != sha:
                    raise StoreError(
                        f"{store}: recording {item.rec_id!r} already holds another source "
                        f"({held['source']}); use --force to replace it or --id to add it"
                    )
                if held["map_sha256"] != item.map_sha256:
                    raise StoreError(
                        f"{store}: recording {item.rec_id!r} holds this same source ingested with "
                        "another channel map (or none); use --force to replace it with this map"
                    )
                entry = {"id": item.rec_id, "source": str(item.path), "sha256": sha}
                (kept if resume else unchanged).append(entry)
                continue
            todo.append(i)
    # shas of recordings this batch did not write: the same bytes under another id are a no-op
    known_sha = {info["sha256"]: rid for rid, info in existing.items()}

    result: dict[str, Any] = {
        "store": str(store),
        "recordings": [],
        "unchanged": unchanged,
        "kept": kept,
        "failed": {},
        "commits": 0,
        "scheduler": "in-process",
        "seconds": 0.0,
    }
    if not todo:
        result["seconds"] = round(time.perf_counter() - t0, 3)
        return result
    staging = _new_staging(store)
    try:
        with batch_client(client, workers, scheduler) as c:
            result["scheduler"] = scheduler_label(c, workers, scheduler)
            arguments = [
                (
                    str(checked[i].path.resolve()),
                    str(staging / f"{n:05d}.h5"),
                    fmt,
                    cmaps[i],
                    checked[i].rec_id,
                    compression,
                    chunk_samples,
                )
                for n, i in enumerate(todo)
            ]
            _ingest_tasks(
                c,
                arguments,
                todo,
                checked,
                store,
                wait,
                layout,
                force,
                known_sha,
                retries,
                show_progress,
                on_task,
                result,
            )
    finally:
        _remove_staging(staging)
    result["seconds"] = round(time.perf_counter() - t0, 3)
    return result


def _file_bytes(path: Path) -> float:
    """A source's size [bytes] (0 when it cannot be read: the task reports that)."""
    try:
        return float(path.stat().st_size)
    except OSError:
        return 0.0


def _ingest_tasks(
    client: Any,
    arguments: list[tuple[Any, ...]],
    todo: list[int],
    checked: Sequence[Any],
    store: Path,
    wait_s: float,
    layout: str | None,
    force: bool,
    known_sha: dict[str, str],
    retries: int,
    show_progress: bool,
    on_task: TaskCallback | None,
    result: dict[str, Any],
) -> None:
    """Run the stage tasks and commit their recordings in input order, in batches."""
    ready: dict[int, dict[str, Any] | None] = {}  # task number -> staged record (None: failed)
    next_n = 0  # the first task number not committed yet
    last_commit = float("-inf")  # the first finished recording is committed at once
    # a commit that took long (a big single-file store is copied whole) waits longer for the
    # next one, so that committing stays a small part of the batch
    interval = COMMIT_INTERVAL_S

    def commit_ready() -> None:
        # the finished prefix of the input order: a recording waits for the ones before it
        nonlocal next_n, last_commit, interval
        batch: list[tuple[int, dict[str, Any]]] = []
        while next_n in ready:
            staged = ready.pop(next_n)
            if staged is not None:
                batch.append((next_n, staged))
            next_n += 1
        t = time.monotonic()
        if batch:
            _commit(
                batch, arguments, checked, todo, store, wait_s, layout, force, known_sha, result
            )
        last_commit = time.monotonic()
        interval = max(COMMIT_INTERVAL_S, COMMIT_SPACING * (last_commit - t))

    with progress(total=len(arguments), desc="ingest", unit="file", enabled=show_progress) as bar:
        sizes = [_file_bytes(checked[i].path) for i in todo]
        outcomes = run_tasks(client, stage_task, arguments, "ingest", retries, on_task, sizes)
        for n, outcome in outcomes:
            bar.update(1)
            if isinstance(outcome, BaseException):
                result["failed"][str(checked[todo[n]].path)] = _one_line(outcome)
                ready[n] = None
            else:
                for line in outcome.pop("reader_warnings", []):
                    warnings.warn(line, UserWarning, stacklevel=2)
                ready[n] = outcome
            if next_n in ready and time.monotonic() - last_commit >= interval:
                commit_ready()
        commit_ready()


def _commit(
    batch: list[tuple[int, dict[str, Any]]],
    arguments: list[tuple[Any, ...]],
    checked: Sequence[Any],
    todo: list[int],
    store: Path,
    wait_s: float,
    layout: str | None,
    force: bool,
    known_sha: dict[str, str],
    result: dict[str, Any],
) -> None:
    """One store transaction: the batch's staged recordings copied in, in input order."""
    from aetool.io import adopt_staged, existing_recordings
    from aetool.store import transaction

    committed: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    need = sum(int(staged["nbytes"]) for _, staged in batch)
    try:
        with transaction(store, wait_s, need_bytes=need, layout=layout) as w:
            # under the lock: another writer may have written since this batch started
            now = existing_recordings(store) if store.exists() else {}
            mine = {rec["id"] for rec in result["recordings"]}
            for n, staged in batch:
                item = checked[todo[n]]
                rid, sha = item.rec_id, staged["sha256"]
                if rid in now and rid not in mine and not force:
                    if now[rid]["sha256"] == sha and now[rid]["map_sha256"] == item.map_sha256:
                        skipped.append({"id": rid, "source": str(item.path), "sha256": sha})
                    else:
                        result["failed"][str(item.path)] = (
                            f"{store}: recording {rid!r} was written by another writer meanwhile; "
                            "use --force to replace it or --id to add it"
                        )
                    continue
                if known_sha.get(sha, rid) != rid and not force:
                    skipped.append({"id": known_sha[sha], "source": str(item.path), "sha256": sha})
                    continue
                adopt_staged(w, rid, arguments[n][1], int(staged["nbytes"]))
                staged = dict(staged)
                staged.pop("nbytes", None)
                staged["source"] = str(item.path)  # as given, as the in-process ingest says it
                committed.append(staged)
            if not committed:
                raise _NothingToCommit
    except _NothingToCommit:
        pass  # rolled back: the store stays byte-identical
    else:
        result["commits"] += 1
    result["recordings"].extend(committed)
    result["unchanged"].extend(skipped)


# ----------------------------------------------------------------------------------- process


_T = TypeVar("_T")


def on_recording(
    store_path: str, rec_id: str, work: Callable[[Any], _T]
) -> tuple[_T, int, list[str]]:
    """Run ``work`` on one recording of a store (a task's body, on a worker).

    Parameters
    ----------
    store_path : str
        The store, as an absolute path (read, never written).
    rec_id : str
        The recording.
    work : callable
        Called with the :class:`aetool.recording.Recording` while the store is open.

    Returns
    -------
    tuple
        What ``work`` returned, the recording's generation as it was read (the writer
        compares it before committing) and the warnings raised meanwhile (one line each:
        a worker's warnings would otherwise stay in its log).
    """
    from aetool.store import open_store

    with open_store(store_path) as store:
        generation = store.generation(rec_id)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = work(store.recording(rec_id))
    return value, generation, [str(w.message) for w in caught]


def process_task(
    store_path: str, rec_id: str, config: Any, staged: str | None = None
) -> tuple[Any, int, list[str], Any]:
    """One process task: run the pipeline on one recording, reading the store (on a worker).

    Parameters
    ----------
    store_path : str
        The store, as an absolute path.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings (windows applied).
    staged : str or None
        Where to write the products (:func:`aetool.store.stage_processed`, a file beside the
        store); ``None``: they are returned.

    Returns
    -------
    tuple
        The :class:`aetool.signal.pipeline.ProcessResult`, the recording's generation as it
        was read, the warnings raised while processing (one line each), and the products as
        the store writes them (``result.to_tree()``: its statistics are work for the worker,
        not for the one writer), or, with ``staged``, that file's path: the one writer then
        only links the file into the store, it neither receives the products nor writes them.
    """
    from aetool.signal.pipeline import run

    result, generation, messages = on_recording(
        store_path, rec_id, lambda rec: run(rec, config, progress=False)
    )
    tree = result.to_tree()
    if staged is not None:
        from aetool.store import stage_processed

        stage_processed(staged, tree)
        return result, generation, messages, staged
    return result, generation, messages, tree


def process_batch(
    store_path: str | Path,
    rec_ids: Sequence[str],
    config: Any,
    client: Any,
    retries: int = 2,
    show_progress: bool = True,
    on_task: TaskCallback | None = None,
    staging: Path | None = None,
    block_s: float | None = None,
) -> tuple[list[Any], dict[str, int], list[Any]]:
    """Process recordings of a store, one task each; the products come back to this process.

    A recording whose AE channel is longer than ``block_s`` is processed in time blocks
    instead: a crank-angle task, one task per block and a finish task that merges them
    (:mod:`aetool.campaign.blocks`); its result is the one-task result.

    Parameters
    ----------
    store_path : str or pathlib.Path
        The store (read only by the workers).
    rec_ids : sequence of str
        The recordings, checked names.
    config : PipelineConfig
        The pipeline settings (windows applied).
    client : distributed.Client or None
        Where the tasks run (``None``: in this process).
    retries : int
        Times the scheduler retries a task that raised.
    show_progress : bool
        Show a progress bar (recordings done) on stderr.
    on_task : callable, optional
        Called on the client after each recording as ``on_task(recordings_done, client)``.
    staging : pathlib.Path or None
        A folder beside the store (:func:`product_staging`) where each task writes its
        recording's products as a file; ``None``: the products come back in memory. A
        recording processed in time blocks returns its products in memory either way.
    block_s : float or None
        Time-block length [s of AE signal]; ``None``: every recording in one task.

    Returns
    -------
    tuple
        The ProcessResults in ``rec_ids`` order, each recording's generation as read, and
        their products (what ``write_processed`` takes: a product tree, or the staged file's
        path), in the same order.

    Raises
    ------
    Exception
        The first failure (in ``rec_ids`` order) after the retries: nothing is written then.
    """
    from aetool.campaign.blocks import run_blocks_here, submit_blocks

    path = str(Path(store_path).resolve())
    plans, sizes = _block_plans(path, rec_ids, config, block_s)
    outcomes: dict[int, Any] = {}
    with progress(total=len(rec_ids), desc="process", unit="rec", enabled=show_progress) as bar:
        whole = [i for i in range(len(rec_ids)) if i not in plans]
        arguments = [
            (
                path,
                rec_ids[i],
                config,
                None if staging is None else str(staging / f"{i:05d}.proc.h5"),
            )
            for i in whole
        ]
        if client is None:
            for j, outcome in run_tasks(None, process_task, arguments, "process", retries):
                outcomes[whole[j]] = outcome
                bar.update(1)
                if on_task is not None:
                    on_task(len(outcomes), None)
            for i, blocks in plans.items():
                try:
                    outcomes[i] = run_blocks_here(path, rec_ids[i], config, blocks)
                except Exception as exc:  # reported in order below, as a task's failure
                    outcomes[i] = exc
                bar.update(1)
                if on_task is not None:
                    on_task(len(outcomes), None)
        else:
            from distributed import as_completed

            token = uuid.uuid4().hex[:8]
            keys = [f"aetool-process-{i}-{token}" for i in whole]
            costs = [sizes[i] for i in whole]
            submitted = submit_largest_first(client, process_task, arguments, keys, costs, retries)
            futures = dict(zip(whole, submitted, strict=True))
            for i, blocks in plans.items():
                futures[i] = submit_blocks(
                    client, path, rec_ids[i], config, blocks, retries, f"aetool-process-{i}"
                )
            index = {fut.key: i for i, fut in futures.items()}
            try:
                for fut in as_completed(list(futures.values())):
                    try:
                        outcomes[index[fut.key]] = fut.result()
                    except Exception as exc:  # retries used up, or the workers kept dying
                        outcomes[index[fut.key]] = exc
                    bar.update(1)
                    if on_task is not None:
                        on_task(len(outcomes), client)
            finally:
                client.cancel([f for f in futures.values() if not f.done()])
    for i in range(len(rec_ids)):
        if isinstance(outcomes[i], BaseException):
            raise outcomes[i]
    results, generations, trees = [], {}, []
    for i, rid in enumerate(rec_ids):
        result, generation, messages, tree = outcomes[i]
        for message in messages:
            warnings.warn(f"{rid}: {message}", stacklevel=2)
        results.append(result)
        generations[rid] = generation
        trees.append(tree)
    return results, generations, trees


def _block_plans(
    path: str, rec_ids: Sequence[str], config: Any, block_s: float | None
) -> tuple[dict[int, list[tuple[int, int]]], list[float]]:
    """The time blocks of the recordings longer than ``block_s`` (by index in ``rec_ids``),
    and each recording's size [samples of its longest channel], the cost its task is
    scheduled by."""
    from aetool.signal.blocks import needs_blocks, plan_blocks
    from aetool.signal.pipeline import ae_channel
    from aetool.store import open_store

    plans: dict[int, list[tuple[int, int]]] = {}
    sizes: list[float] = []
    with open_store(path) as store:
        for i, rid in enumerate(rec_ids):
            rec = store.recording(rid)
            sizes.append(float(max((ch.n_samples for ch in rec.channels.values()), default=0)))
            if block_s is not None and needs_blocks(rec, config, block_s):
                ae = ae_channel(rec, config)
                plans[i] = plan_blocks(ae.n_samples, ae.fs_hz, config, block_s)
    return plans, sizes


# ---------------------------------------------------------------------------------- validate


def validate_task(
    measured: Any, run: Any, windows: Any, margin_deg: float, fail_under: float
) -> Any:
    """One validate task: score one (recording, run) pair (on a worker).

    Parameters
    ----------
    measured : MeasuredAE
        The recording's processed AE (:func:`aetool.validate.inputs.load_measured`).
    run : ModelRun
        The run (:func:`aetool.validate.inputs.load_run`).
    windows : sequence of (float, float) or None
        Event windows LO HI [°].
    margin_deg : float
        Margin around each window [°].
    fail_under : float
        Score below which the pair fails, in [0, 1].

    Returns
    -------
    ValidationResult
        The pair's scores (:func:`aetool.validate.compare.compare`).
    """
    from aetool.validate.compare import compare

    return compare(measured, run, windows, margin_deg, fail_under)


def validate_batch(
    store: str | Path,
    run_files: Sequence[Path],
    rec_id: str | None = None,
    model: str | None = None,
    windows: Sequence[Sequence[float]] | None = None,
    margin_deg: float | None = None,
    fail_under: float | None = None,
    force: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    retries: int = 2,
) -> Any:
    """:func:`aetool.validate.pairing.validate_pairs` with each pair scored by its own task.

    Parameters
    ----------
    store : str or pathlib.Path
        Processed recording store.
    run_files : sequence of pathlib.Path
        RUN.h5 files.
    rec_id : str, optional
        Compare every run with this recording; default: pair by operating point.
    model : str, optional
        Model group of the runs.
    windows : sequence of (float, float), optional
        Event windows LO HI [°].
    margin_deg : float, optional
        Margin around each window [°] (default :data:`aetool.validate.compare.DEFAULT_MARGIN_DEG`).
    fail_under : float, optional
        Score below which a pair fails, in [0, 1] (default the comparison's).
    force : bool
        Skip runs that match no recording instead of refusing.
    workers : int or None
        ``N > 1``: a local cluster of N worker processes; ``None`` or 1: in this process.
    scheduler : str or None
        Address of an existing dask.distributed scheduler.
    client : distributed.Client or None
        An already connected client to use instead.
    retries : int
        Times the scheduler retries a task that raised.

    Returns
    -------
    ValidationSet
        The same scored pairs, trend, threshold and skipped runs as the in-process call.
    """
    from aetool.validate.compare import DEFAULT_FAIL_UNDER, DEFAULT_MARGIN_DEG
    from aetool.validate.inputs import load_run

    # the pairing rules are the in-process command's own, not a copy of them
    from aetool.validate.pairing import ValidationSet, _match, load_trend

    margin = DEFAULT_MARGIN_DEG if margin_deg is None else margin_deg
    threshold = DEFAULT_FAIL_UNDER if fail_under is None else fail_under
    if client is None:
        check_request(workers, scheduler)
    store = Path(store)
    runs = [load_run(p, model) for p in run_files]
    pairs, skipped = _match(store, runs, rec_id, force)
    outcomes: dict[int, Any] = {}
    with batch_client(client, workers, scheduler) as c:
        arguments = [(m, r, windows, margin, threshold) for m, r in pairs]
        for i, outcome in run_tasks(c, validate_task, arguments, "validate", retries):
            outcomes[i] = outcome
    for i in range(len(pairs)):
        if isinstance(outcomes[i], BaseException):
            raise outcomes[i]
    results = tuple(outcomes[i] for i in range(len(pairs)))
    return ValidationSet(results, load_trend(results), float(threshold), tuple(skipped))


__all__ = [
    "COMMIT_INTERVAL_S",
    "COMMIT_SPACING",
    "batch_client",
    "ingest_batch",
    "process_batch",
    "process_task",
    "product_staging",
    "run_tasks",
    "scheduler_label",
    "stage_task",
    "validate_batch",
    "validate_task",
]
