"""How many cores this process may keep busy: what aetool sizes its own helper threads by.

The text parser's threads and the signal path's stage threads pay off only when there is a
free core for them. A dask worker of a local cluster runs beside as many workers as there are
cores, so its extra threads would only take turns on its one core (and cost CPU time in the
switching): its environment sets ``AETOOL_THREADS=1``. Elsewhere the count is the cores this
process is allowed to run on (``taskset``, a container's CPU set), not the machine's.
"""

from __future__ import annotations

import os

from aetool.errors import InputError

#: environment variable that caps the cores aetool's helper threads are sized for
THREADS_ENV = "AETOOL_THREADS"


def usable_cores() -> int:
    """Cores this process may keep busy with aetool's own threads.

    Returns
    -------
    int
        ``AETOOL_THREADS`` when set, else the cores in this process's CPU affinity mask
        (all of the machine's where the platform has no mask); at least 1.

    Raises
    ------
    InputError
        ``AETOOL_THREADS`` set to anything but a whole number >= 1.
    """
    value = os.environ.get(THREADS_ENV, "").strip()
    if value:
        try:
            cores = int(value)
        except ValueError:
            cores = 0
        if cores < 1:
            raise InputError(f"{THREADS_ENV}={value!r}: expected a whole number of cores >= 1")
        return cores
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no affinity masks (macOS, Windows)
        return os.cpu_count() or 1


__all__ = ["THREADS_ENV", "usable_cores"]
