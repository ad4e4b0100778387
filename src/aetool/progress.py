"""Progress bars on stderr (tqdm), shown only for work longer than about a second."""

from __future__ import annotations

import sys
from typing import Any

from tqdm.auto import tqdm


def _shown(enabled: bool) -> bool:
    import os

    return enabled and os.environ.get("AETOOL_PROGRESS", "1") != "0"


def status(text: str, enabled: bool = True, end: str = "\n") -> None:
    """Write one status line (or the start of one, ``end=""``) on stderr, at once.

    For a wait that no progress bar can measure, such as compiling kernels. Silenced like the
    bars: ``enabled=False`` or ``AETOOL_PROGRESS=0``.

    Parameters
    ----------
    text : str
        The message, without a trailing newline.
    enabled : bool
        False writes nothing (an API call that asked for no progress output).
    end : str
        Written after ``text``; ``""`` leaves the line open for a later ``status(..., end="\\n")``.
    """
    if _shown(enabled):
        sys.stderr.write(text + end)
        sys.stderr.flush()


def progress(
    total: float | None = None,
    desc: str = "",
    unit: str = "it",
    enabled: bool = True,
    **kwargs: Any,
) -> tqdm:
    """A tqdm bar on stderr that appears only if the work takes longer than one second.

    ``enabled=False`` (an API call that asked for no bar) or ``AETOOL_PROGRESS=0`` gives a
    silent bar with the same interface, so callers never branch on it.

    Parameters
    ----------
    total : float, optional
        Amount of work in ``unit`` (None: unknown, no ETA).
    desc : str
        Label in front of the bar.
    unit : str
        Unit of the counts (``"step"``, ``"B"``, ...).
    enabled : bool
        False gives the silent bar.
    **kwargs
        Passed to :class:`tqdm.tqdm` (``unit_scale``, ...).

    Returns
    -------
    tqdm.tqdm
        The bar, usable as a context manager; it is removed from the terminal when closed.
    """
    disable = not _shown(enabled)
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        delay=1.0,
        disable=disable,
        dynamic_ncols=True,
        leave=False,
        **kwargs,
    )
