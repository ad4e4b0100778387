"""Fixtures of the solver tests: the case files and one shared simulated cycle."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "simulations"


@pytest.fixture(scope="session")
def case_path() -> Path:
    return SIM / "qch1125_1800rpm_40Nm.toml"


@pytest.fixture(scope="session")
def case(case_path):
    import aetool

    return aetool.load_case(case_path)


@pytest.fixture(scope="session")
def result(case):
    """The 1800 rpm / 40 Nm cycle at the case's default settings (201 nodes, 0.5°)."""
    import aetool

    return aetool.simulate(case)


@pytest.fixture(scope="session")
def coarse_result(case):
    """A cheap cycle (1°, 101 nodes) for checks that do not need resolution."""
    import aetool

    return aetool.simulate(case, step_deg=1.0, nodes=101)
