"""Helpers shared by the subcommand modules: JSON output and progress bars on stderr."""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def print_json(payload: dict[str, Any]) -> None:
    """Print exactly one JSON object on stdout (the ``--json`` contract).

    Parameters
    ----------
    payload : dict
        The command's result. numpy scalars and arrays become JSON numbers and lists; other
        objects their ``str``; NaN and infinity are refused (``ValueError``), so a command must
        turn them into ``null`` first.
    """
    sys.stdout.write(json.dumps(payload, default=_default, allow_nan=False) + "\n")
    sys.stdout.flush()


def add_json_flag(parser: Any) -> None:
    """Add ``--json``: print one JSON object on stdout instead of text.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout instead of text (progress and "
        "warnings stay on stderr)",
    )
