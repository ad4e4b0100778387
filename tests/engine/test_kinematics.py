"""Slider-crank kinematics against geometry and numerical derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.engine import kinematics as kin
from aetool.errors import InputError

R, L, RPM = 0.0575, 0.19, 1800.0


def test_displacement_from_geometry():
    th = np.linspace(0, 720, 721)
    t = np.deg2rad(th)
    # crank pin at (r sin θ, r cos θ); the small end sits on the axis at distance y below TDC
    y_pin = R * np.cos(t)
    x_pin = R * np.sin(t)
    y_piston = y_pin + np.sqrt(L**2 - x_pin**2)
    np.testing.assert_allclose(kin.displacement(th, R, L), (R + L) - y_piston, atol=1e-15)
    assert kin.displacement(180.0, R, L) == pytest.approx(2 * R)


def test_velocity_and_acceleration_are_derivatives():
    th = np.linspace(0, 720, 7201)
    w = kin.omega(RPM)
    dt = np.deg2rad(th[1] - th[0]) / w
    s = kin.displacement(th, R, L)
    v = kin.velocity(th, R, L, RPM)
    a = kin.acceleration(th, R, L, RPM)
    np.testing.assert_allclose(np.gradient(s, dt)[1:-1], v[1:-1], atol=1e-3 * v.max())
    np.testing.assert_allclose(np.gradient(v, dt)[1:-1], a[1:-1], atol=1e-3 * np.abs(a).max())
    assert v[0] == pytest.approx(0.0, abs=1e-12) and v[1800] == pytest.approx(0.0, abs=1e-9)
    assert v[900] > 0  # down-stroke from 0 to 180°


def test_bad_geometry():
    with pytest.raises(InputError, match="conrod"):
        kin.displacement(0.0, 0.1, 0.05)
