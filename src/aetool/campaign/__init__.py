"""Campaigns: parameter sweeps of the lubrication model, in this process or on a dask cluster.

:func:`run_sweep` runs a SWEEP.toml (:mod:`aetool.campaign.spec`) into an output directory of
per-point RUN.h5 files, a ledger and a summary table; :func:`client_for` is the cluster helper
the other batch commands share.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from aetool.campaign.cluster import client_for
    from aetool.campaign.spec import Sweep, load_sweep
    from aetool.campaign.sweep import SweepResult, run_sweep

# imported on first use: the command line builds every subcommand's parser (and so imports
# this package) for any command, and a sweep's modules need not load for those
_LAZY = {
    "client_for": "aetool.campaign.cluster",
    "Sweep": "aetool.campaign.spec",
    "load_sweep": "aetool.campaign.spec",
    "SweepResult": "aetool.campaign.sweep",
    "run_sweep": "aetool.campaign.sweep",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Sweep", "SweepResult", "client_for", "load_sweep", "run_sweep"]
