"""Steady parabolic ring (smooth, Reynolds condition) against the analytic load and rupture point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lub_reference import parabolic_reference

from aetool.lubrication.reynolds import solve_film

# docs/model.md, section 15
C_TABLE = {
    0.5: 0.07246,
    1: 0.5055,
    2: 1.4484,
    3: 1.9047,
    5: 2.2272,
    10: 2.3891,
    20: 2.4326,
    math.inf: 2.4473,
}
B2 = 1.5e-3  # half width of the face, m
H0 = 1e-6
ETA = 0.01
U = 5.0


def _solve(X: float, cavitation: str, ds: float = 0.005):
    """Solve on s in [−X, X] (X = ∞ approximated by 200) with grid spacing ds in s units."""
    Xs = 200.0 if math.isinf(X) else X
    R = B2**2 / (2 * H0 * Xs**2)
    n = round(2 * Xs / ds) + 1
    x = np.linspace(0.0, 2 * B2, n)
    h = H0 + (x - B2) ** 2 / (2 * R)
    sol = solve_film(x, h, U, ETA, cavitation=cavitation)
    C = sol.load * H0 / (ETA * U * R)
    sc = (sol.rupture_x() - B2) / math.sqrt(2 * R * H0)
    return C, sc, 2 * Xs / (n - 1)


@pytest.mark.parametrize("X", sorted(C_TABLE))
def test_reference_reproduces_table(X):
    c, _ = parabolic_reference(X)
    assert c == pytest.approx(C_TABLE[X], rel=2e-4)


@pytest.mark.parametrize("cavitation", ["jfo", "reynolds"])
@pytest.mark.parametrize("X", sorted(C_TABLE))
def test_load_coefficient(X, cavitation):
    c_ref, sc_ref = parabolic_reference(X)
    c, sc, ds = _solve(X, cavitation, ds=0.002 if math.isinf(X) else 0.005)
    assert c == pytest.approx(c_ref, rel=5e-3)
    assert c == pytest.approx(C_TABLE[X], rel=5e-3)
    # the rupture point is resolved to one grid spacing
    assert abs(sc - sc_ref) <= max(5e-3 * sc_ref, ds)


def test_rupture_point_limit():
    _, sc, _ = _solve(math.inf, "jfo", ds=0.002)
    assert sc == pytest.approx(0.4751, rel=5e-3)
    _, sc, _ = _solve(50.0, "reynolds", ds=0.001)
    assert sc == pytest.approx(0.4751, rel=5e-3)


def test_jfo_and_reynolds_agree_without_reformation():
    Xs = 3.0
    R = B2**2 / (2 * H0 * Xs**2)
    x = np.linspace(0.0, 2 * B2, 1201)
    h = H0 + (x - B2) ** 2 / (2 * R)
    a = solve_film(x, h, U, ETA, cavitation="jfo")
    b = solve_film(x, h, U, ETA, cavitation="reynolds")
    assert a.load == pytest.approx(b.load, rel=1e-3)
    np.testing.assert_allclose(a.p, b.p, atol=2e-3 * a.p.max())


def test_load_changes_sign_with_sliding_direction_symmetrically():
    x = np.linspace(0.0, 2 * B2, 801)
    h = H0 + (x - B2) ** 2 / (2 * 0.2)
    a = solve_film(x, h, U, ETA)
    b = solve_film(x, h, -U, ETA)
    assert a.load == pytest.approx(b.load, rel=1e-10)
    np.testing.assert_allclose(a.p, b.p[::-1], atol=1e-9 * a.p.max())
