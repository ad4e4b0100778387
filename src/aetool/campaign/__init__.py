"""Campaigns: parameter sweeps of the lubrication model, in this process or on a dask cluster.

:func:`run_sweep` runs a SWEEP.toml (:mod:`aetool.campaign.spec`) into an output directory of
per-point RUN.h5 files, a ledger and a summary table; :func:`client_for` is the cluster helper
the other batch commands share.
"""

from aetool.campaign.cluster import client_for
from aetool.campaign.spec import Sweep, load_sweep
from aetool.campaign.sweep import SweepResult, run_sweep

__all__ = ["Sweep", "SweepResult", "client_for", "load_sweep", "run_sweep"]
