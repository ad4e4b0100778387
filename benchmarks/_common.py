"""What the cluster benchmarks (``bench_batch.py``, ``bench_sweep.py``) measure alike."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

ROUND_TRIPS = 50


def scheduler_overhead(client: Any, identity: Callable[[int], int], tasks: int) -> str:
    """The scheduler's cost per task, as the line the benchmarks print.

    ``tasks`` trivial tasks mapped and gathered at once (the cost of a task among many), then
    :data:`ROUND_TRIPS` submitted and waited for one at a time (the latency of one task).
    ``identity`` must be a function the workers can unpickle (one of the calling script's).
    """
    client.gather(client.map(identity, range(20), pure=False))  # warm the path
    t = time.perf_counter()
    client.gather(client.map(identity, range(tasks), pure=False))
    t_map = time.perf_counter() - t
    t = time.perf_counter()
    for i in range(ROUND_TRIPS):
        client.submit(identity, i, pure=False).result()
    t_rt = time.perf_counter() - t
    return (
        f"scheduler overhead: {tasks} trivial tasks mapped+gathered in {t_map:.3f} s "
        f"= {t_map / tasks * 1e3:.2f} ms/task; submit-and-wait round trip "
        f"{t_rt / ROUND_TRIPS * 1e3:.2f} ms/task"
    )
