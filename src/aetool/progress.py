"""Progress bars on stderr (tqdm), shown only for work longer than about a second."""

from __future__ import annotations

import sys
from typing import Any

from tqdm.auto import tqdm


def progress(total: float | None = None, desc: str = "", unit: str = "it", **kwargs: Any) -> tqdm:
    """A tqdm bar on stderr that appears only if the work takes longer than one second.

    ``AETOOL_PROGRESS=0`` (or a non-interactive run with ``disable=None``) keeps it quiet.
    """
    import os

    disable = os.environ.get("AETOOL_PROGRESS", "1") == "0"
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
