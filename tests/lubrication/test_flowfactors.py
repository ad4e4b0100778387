"""Patir–Cheng factors against the table of docs/model.md (section 6) (γ = 1, without the σ-ratio factor)."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.lubrication.flowfactors import average_gap, flow_factors, sigma_ratio_factor

TABLE = {  # H: (φx, φs, φf, φfs, φfp)
    1.0: (0.486, 0.796, 1.637, 1.147, 0.276),
    2.0: (0.706, 0.727, 1.746, 0.732, 0.626),
    3.0: (0.832, 0.553, 1.167, 0.300, 0.807),
    5.0: (0.945, 0.323, 1.045, 0.049, 0.948),
}


@pytest.mark.parametrize("H", sorted(TABLE))
def test_table(H):
    f = flow_factors([H])
    got = [f[k][0] for k in ("phi_x", "phi_s", "phi_f", "phi_fs", "phi_fp")]
    np.testing.assert_allclose(got, TABLE[H], atol=1e-3)


def test_phi_f_continuous_and_tends_to_one():
    f = flow_factors([3.0 - 1e-9, 3.0 + 1e-9, 30.0, 300.0, 3000.0])["phi_f"]
    assert f[0] == pytest.approx(7 / 6, rel=1e-7)
    assert f[1] == pytest.approx(7 / 6, rel=1e-7)
    assert 1.0 < f[2] < 1.002
    assert f[3] == pytest.approx(1.0, abs=1e-4)
    assert f[4] == pytest.approx(1.0, abs=1e-6)


def test_shear_flow_factor_branches_join():
    f = flow_factors([5.0, 5.0 + 1e-9])["phi_s"]
    assert f[0] == pytest.approx(f[1], rel=2e-3)  # the fits meet within their accuracy


def test_sigma_ratio_factor():
    assert sigma_ratio_factor(0.8e-6, 0.4e-6) == pytest.approx(0.6)


def test_average_gap_limits():
    s = 1e-6
    assert average_gap(5e-6, s) == pytest.approx(5e-6, rel=1e-6)
    assert average_gap(0.0, s) == pytest.approx(s / np.sqrt(2 * np.pi))
