"""Roelands law and the liner temperature profile."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aetool.lubrication import _kernels as K
from aetool.lubrication.viscosity import liner_temperature, roelands


def test_reference_point():
    assert roelands(0.0, 313.15, 0.095, 313.15, 0.6, 1.1) == pytest.approx(0.095)


def test_temperature_dependence_matches_the_stated_S():
    # S = 1.10 was derived from 0.0125 Pa·s at 100 °C
    assert roelands(0.0, 373.15, 0.095, 313.15, 0.6, 1.10) == pytest.approx(0.0125, rel=0.01)


def test_pressure_viscosity_coefficient():
    # α* = (ln η0 + 9.67) Z 5.1e-9 at low pressure
    a = (math.log(0.095) + 9.67) * 0.6 * 5.1e-9
    eta = roelands(np.array([0.0, 1e5]), 313.15, 0.095, 313.15, 0.6, 1.1)
    assert math.log(eta[1] / eta[0]) / 1e5 == pytest.approx(a, rel=1e-3)


def test_kernel_matches_numpy_and_its_derivative():
    tf = ((400.0 - 138) / (313.15 - 138)) ** -1.1
    for p in (0.0, 1e6, 5e7):
        eta, dln = K.roelands(p, math.log(0.095), 0.6, tf)
        assert eta == pytest.approx(roelands(p, 400.0, 0.095, 313.15, 0.6, 1.1), rel=1e-12)
        e2, _ = K.roelands(p + 10.0, math.log(0.095), 0.6, tf)
        e1, _ = K.roelands(max(p - 10.0, 0.0), math.log(0.095), 0.6, tf)
        if p > 0:
            assert dln == pytest.approx((math.log(e2) - math.log(e1)) / 20.0, rel=1e-5)


def test_liner_temperature_profile():
    t = liner_temperature([0.0, 0.0575, 0.115, 0.2], 0.115, 413.0, 373.0)
    np.testing.assert_allclose(t, [413.0, 393.0, 373.0, 373.0])
