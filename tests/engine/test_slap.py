"""Side thrust (eq. 2 with 1 − … under the root) against the con-rod force resolved by geometry."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.engine import slap

R, L, RPM, M = 0.0575, 0.19, 1800.0, 2.9


def test_side_thrust_is_axial_force_times_tan_beta():
    th = np.linspace(0, 720, 1441)
    t = np.deg2rad(th)
    gas = 5e4 * (1 + np.cos(t / 2))
    beta = np.arcsin(R * np.sin(t) / L)  # con-rod angle from the pin positions
    axial = gas - slap.inertia_force(th, M, R, L, RPM)
    np.testing.assert_allclose(
        slap.side_thrust(th, gas, M, R, L, RPM), axial * np.tan(beta), rtol=1e-12, atol=1e-9
    )


def test_inertia_force_at_tdc():
    w = 2 * np.pi * RPM / 60
    assert slap.inertia_force(0.0, M, R, L, RPM) == pytest.approx(M * R * w**2 * (1 + R / L))


def test_side_thrust_changes_sign_with_crank_side():
    gas = np.full(2, 1e5)
    f = slap.side_thrust(np.array([30.0, 330.0]), gas, 0.0, R, L, RPM)
    assert f[0] > 0 > f[1]
