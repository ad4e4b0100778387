"""aetool: acoustic-emission bench data tied to a ring–liner mixed-lubrication model.

The public API is small and imported lazily, so that ``import aetool`` is quick and a notebook
pays for h5py, scipy or numba only when it uses them.
"""

from __future__ import annotations

import importlib
from typing import Any

from aetool._version import __version__

# public name -> "module:attribute"
_PUBLIC = {
    "read": "aetool.io:read",
    "open_store": "aetool.store:open_store",
    "campaign_index": "aetool.inventory:campaign_index",
    "ingest": "aetool.io:ingest",
    "Recording": "aetool.recording:Recording",
    "Channel": "aetool.recording:Channel",
    "simulate": "aetool.lubrication.simulate:simulate",
    "load_case": "aetool.lubrication.case:load_case",
    "synthesize": "aetool.synth:synthesize",
    "wear": "aetool.validate.wear:module",
    "validate": "aetool.validate:_package",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    try:
        target = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'aetool' has no attribute {name!r}") from None
    module_name, attr = target.split(":")
    value = getattr(importlib.import_module(module_name), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
