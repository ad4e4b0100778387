"""Fixtures of the sweep tests."""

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
