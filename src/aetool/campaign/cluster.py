"""A dask.distributed client for aetool's batch work: a local cluster, a remote one, or none.

The numba kernels are CPU-bound and single-threaded per call, so a local cluster runs one
process per worker with one thread each, and each worker's numba pool is pinned to one thread
(``NUMBA_NUM_THREADS=1`` in its environment) so that N workers use N cores, not N². aetool's
own helper threads are sized for that one core too (``AETOOL_THREADS=1``, see
:mod:`aetool._cores`): beside N-1 busy workers they would only take turns with their task.

The workers keep glibc's own allocator tuning. dask's nanny sets ``MALLOC_TRIM_THRESHOLD_``
before it spawns a worker (``distributed.nanny.pre-spawn-environ``) so that freed memory goes
back to the operating system at once; but setting any malloc threshold also switches off
glibc's adaptive mmap threshold, so every array above 128 kB is then mapped fresh and
zero-filled on first touch. The signal path allocates many blocks of 0.1-30 MB, and with that
setting a worker took 7x the page faults and 35-40 % more CPU time than this process for the
same recordings (``benchmarks/bench_batch.py``). Without it, glibc raises its threshold to
at most 32 MB and reuses freed blocks, as it does in-process; larger arrays are still
returned on free. A value the user exported keeps precedence.
dask.distributed is the optional ``scale`` extra: without it, asking for a cluster is an
:class:`InputError` that says how to install it.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator
from typing import Any

from aetool.errors import InputError

# environment of every local worker process: one thread for numba and the BLAS libraries, and
# aetool's own helper threads (text parsing, the signal path's stages) sized for one core
WORKER_ENV = {
    "AETOOL_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


# dask configuration a local cluster is started with: ``None`` unsets dask's default
NANNY_PRE_SPAWN = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def have_distributed() -> bool:
    """Whether dask.distributed can be imported.

    Returns
    -------
    bool
        True when the ``scale`` extra (dask.distributed) is installed.
    """
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def check_request(workers: int | None, scheduler: str | None) -> None:
    """Check a ``--workers`` / ``--scheduler`` request before any work starts.

    Parameters
    ----------
    workers : int or None
        Local worker processes asked for (``None`` or 1: run in this process).
    scheduler : str or None
        Address of an existing scheduler (``tcp://host:8786``).

    Raises
    ------
    InputError
        Both given, a worker count below 1, or dask.distributed not installed while a cluster
        was asked for.
    """
    if workers is not None and scheduler is not None:
        raise InputError("--workers and --scheduler exclude each other; give one of them")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InputError(f"--workers {workers!r}; expected a worker count >= 1")
    if scheduler is not None and not scheduler.strip():
        raise InputError("--scheduler ''; expected a scheduler address such as tcp://host:8786")
    wants_cluster = scheduler is not None or (workers is not None and workers > 1)
    if wants_cluster and not have_distributed():
        option = "--scheduler" if scheduler is not None else "--workers"
        raise InputError(
            f"{option} needs dask.distributed, which is not installed; install aetool[scale] "
            "(pip install 'aetool[scale]')"
        )


@contextlib.contextmanager
def client_for(
    workers: int | None = None, scheduler: str | None = None, timeout_s: float = 10.0
) -> Iterator[Any]:
    """A dask.distributed Client for the request, closed (and its local cluster stopped) on exit.

    Parameters
    ----------
    workers : int or None
        ``N > 1`` starts a LocalCluster of N worker processes with one thread each (numba
        pinned to one thread); ``None`` or 1 asks for no cluster.
    scheduler : str or None
        Connect to this existing scheduler instead (its workers are used as they are).
    timeout_s : float
        Seconds to wait for the scheduler connection [s].

    Yields
    ------
    distributed.Client or None
        The client, or ``None`` when the work should run in this process.

    Raises
    ------
    InputError
        A bad request (see :func:`check_request`) or a scheduler that cannot be reached.
    """
    check_request(workers, scheduler)
    if scheduler is None and (workers is None or workers <= 1):
        yield None
        return
    import dask
    from distributed import Client, LocalCluster

    # the scheduler's and nanny's INFO lines (worker started, dashboard) are not ours to print
    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.core"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    with warnings.catch_warnings(), dask.config.set(NANNY_PRE_SPAWN):
        # the scheduler's HTTP port moves on when another cluster holds 8787: nothing to report
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=WORKER_ENV,
            silence_logs=logging.WARNING,
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


__all__ = ["NANNY_PRE_SPAWN", "WORKER_ENV", "check_request", "client_for", "have_distributed"]
