"""Progress bars on stderr (tqdm), shown only for work longer than about a second."""

from __future__ import annotations

import sys
from typing import Any

from tqdm.auto import tqdm


def progress(
    total: float | None = None, desc: str = "", unit: str = "it", enabled: bool = True, **kwargs: Any
) -> tqdm:
    """A tqdm bar on stderr that appears only if the work takes longer than one second.

    ``enabled=False`` (an API call that asked for no bar) or ``AETOOL_PROGRESS=0`` gives a
    silent bar with the same interface, so callers never branch on it.
    """
    import os

    disable = not enabled or os.environ.get("AETOOL_PROGRESS", "1") == "0"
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
