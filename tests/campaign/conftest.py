"""Fixtures of the sweep and batch tests."""

from __future__ import annotations

import pytest
from sweep_support import make_sweep


@pytest.fixture(scope="session")
def serial_run(tmp_path_factory):
    """The tiny sweep run once in this process: (sweep file, SweepResult)."""
    from aetool.campaign import run_sweep

    root = tmp_path_factory.mktemp("serial")
    sweep = make_sweep(root)
    return sweep, run_sweep(sweep, root / "out", show_progress=False)


@pytest.fixture(scope="module")
def client():
    """A local cluster of two single-threaded worker processes, shared by one module's tests
    (its own per module: a test that kills a worker leaves the next module a fresh cluster)."""
    pytest.importorskip("distributed")
    from aetool.campaign import client_for

    with client_for(2) as c:  # LocalCluster(n_workers=2, threads_per_worker=1, processes=True)
        yield c
