"""Provenance: every processing step records its name, parameters and the package version."""

from __future__ import annotations

import json
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

from aetool._version import __version__


def history_entry(step: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """One history record, written only after the step has succeeded.

    Parameters
    ----------
    step : str
        The command or stage (``"ingest"``, ``"process"``, ...).
    parameters : mapping
        Its settings; values JSON cannot hold are stored as their ``str``.

    Returns
    -------
    dict
        ``step``, ``parameters`` (JSON-clean copy), ``aetool_version`` and ``time`` (UTC, ISO
        8601 to the second).
    """
    return {
        "step": step,
        "parameters": json.loads(json.dumps(dict(parameters), default=str)),
        "aetool_version": __version__,
        "time": datetime.now(UTC).isoformat(timespec="seconds"),
    }
