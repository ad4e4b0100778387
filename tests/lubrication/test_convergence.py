"""Grid and time-step convergence: halving both changes h_min and cycle-mean friction < 1 %."""

from __future__ import annotations

import numpy as np
import pytest

import aetool

pytestmark = pytest.mark.slow


def test_halving_grid_and_step(case, result):
    fine = aetool.simulate(case, step_deg=0.25, nodes=401)
    assert fine.converged.all()
    coarse = result
    # compare at the coarse crank angles
    h_f = fine.hmin[::2]
    assert abs(coarse.hmin.mean() / fine.hmin.mean() - 1) < 0.01
    assert abs(coarse.hmin.min() / fine.hmin.min() - 1) < 0.01
    assert np.max(np.abs(coarse.hmin / h_f - 1)) < 0.02  # pointwise, everywhere in the cycle
    for f_c, f_f in (
        (coarse.friction_total, fine.friction_total),
        (coarse.friction_viscous, fine.friction_viscous),
    ):
        assert abs(np.abs(f_c).mean() / np.abs(f_f).mean() - 1) < 0.01
    assert abs(coarse.friction_power.mean() / fine.friction_power.mean() - 1) < 0.01
