"""Pure squeeze (U = 0) against the closed-form integral of Reynolds; exact discrete mass balance."""

from __future__ import annotations

import numpy as np
import pytest
from lub_reference import squeeze_reference

from aetool.lubrication.reynolds import solve_film

B = 3e-3
R = 0.15
H0 = 1.5e-6
ETA = 0.008


def h_func(x):
    return H0 + (x - B / 2) ** 2 / (2 * R)


@pytest.mark.parametrize("cavitation", ["jfo", "reynolds"])
def test_squeeze_pressure_and_load(cavitation):
    V = -2e-3  # approaching, m/s
    dt = 1e-5
    x = np.linspace(0.0, B, 801)
    h = h_func(x)
    # backward Euler with a rigid approach: old content = h(t − dt) = h − V dt (smooth: hT = h)
    sol = solve_film(x, h, 0.0, ETA, dt=dt, content_old=h - V * dt, cavitation=cavitation)
    p_ref, w_ref = squeeze_reference(x, h_func, ETA, V)
    assert sol.load == pytest.approx(w_ref, rel=1e-3)
    np.testing.assert_allclose(sol.p, p_ref, atol=2e-3 * p_ref.max())
    # mass: what leaves through both faces is what the approach squeezes out of the domain
    dx = x[1] - x[0]
    squeezed = -V * (B - dx)
    assert sol.flow_bottom - sol.flow_top == pytest.approx(squeezed, rel=1e-9)


def test_separating_squeeze_cavitates_only_in_jfo_sense():
    """Separation drives the film below p_cav: Reynolds clips at 0, JFO opens voids; both
    keep p >= p_cav everywhere."""
    V = 2e-3
    dt = 1e-5
    x = np.linspace(0.0, B, 401)
    h = h_func(x)
    a = solve_film(x, h, 0.0, ETA, dt=dt, content_old=h - V * dt, cavitation="jfo")
    b = solve_film(x, h, 0.0, ETA, dt=dt, content_old=h - V * dt, cavitation="reynolds")
    assert a.p.min() >= -1e-6 and b.p.min() >= -1e-6
    assert (a.fill < 1 - 1e-6).any()
    assert np.all(b.fill == 1.0)
