"""Independent references for the solver tests: closed forms and scipy quadrature only.

Nothing here calls aetool's solver.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq


def _i2(t: float) -> float:
    """∫ dt/(1+t²)²."""
    if math.isinf(t):
        return math.copysign(math.pi / 4, t)
    return t / (2 * (1 + t * t)) + 0.5 * math.atan(t)


def _i3(t: float) -> float:
    """∫ dt/(1+t²)³."""
    if math.isinf(t):
        return math.copysign(3 * math.pi / 16, t)
    return t / (4 * (1 + t * t) ** 2) + 3 * t / (8 * (1 + t * t)) + 3 / 8 * math.atan(t)


def parabolic_reference(X: float) -> tuple[float, float]:
    """(C, s_c) for the rigid parabolic ring with the Reynolds condition.

    Reynolds in s = x/sqrt(2 R h0): dp̃/ds = (s² − s_c²)/(1 + s²)³, p̃(−X) = 0 (flooded inlet),
    p̃(s_c) = dp̃/ds(s_c) = 0 (rupture); W' = C η U R/h0 with C = 12 ∫_{−X}^{s_c} p̃ ds
    (U the sliding speed: dp/dx = 6 η U (h − h*)/h³).
    """

    def ptil(s: float, sc: float) -> float:
        g = lambda t: (_i2(t) - _i3(t)) - sc * sc * _i3(t)  # noqa: E731
        return g(s) - g(-X)

    hi = X if math.isfinite(X) else 5.0
    sc = brentq(lambda c: ptil(c, c), 1e-6, hi - 1e-12, xtol=1e-14)
    lo = -X if math.isfinite(X) else -np.inf
    c = 12.0 * quad(lambda s: ptil(s, sc), lo, sc, epsabs=0, epsrel=1e-12, limit=200)[0]
    return c, sc


def squeeze_reference(x: np.ndarray, h_func, eta: float, V: float) -> tuple[np.ndarray, float]:
    """Pressure at x and load per unit length for a rigid symmetric film approaching at dh/dt = V.

    d/dx(h³/(12η) dp/dx) = V, symmetric about the middle, p = 0 at both edges:
    p(x) = 12 η V ∫_0^x (t − x_c)/h(t)³ dt,  W' = −12 η V ∫ (x − x_c)²/h³ dx.
    """
    b = float(x[-1])
    xc = 0.5 * b

    def p_at(xi: float) -> float:
        xi = min(xi, b - xi)  # symmetric: integrate from the nearer edge (no cancellation)
        return 12 * eta * V * quad(lambda t: (t - xc) / h_func(t) ** 3, 0.0, xi, epsrel=1e-12)[0]

    p = np.array([p_at(float(xi)) for xi in x])
    w = -12 * eta * V * quad(lambda t: (t - xc) ** 2 / h_func(t) ** 3, 0.0, b, epsrel=1e-12)[0]
    return p, w


def gaussian_integral_quad(n: float, lam: float) -> float:
    """F_n(λ) = 1/sqrt(2π) ∫_λ^∞ (s − λ)^n exp(−s²/2) ds by adaptive quadrature."""
    val = quad(
        lambda s: (s - lam) ** n * math.exp(-0.5 * s * s),
        lam,
        np.inf,
        epsabs=0,
        epsrel=1e-12,
        limit=200,
    )[0]
    return val / math.sqrt(2 * math.pi)


def f2_closed(lam: float) -> float:
    """F_2(λ) = (1 + λ²)/2 erfc(λ/√2) − λ exp(−λ²/2)/√(2π)."""
    return 0.5 * (1 + lam * lam) * math.erfc(lam / math.sqrt(2)) - lam * math.exp(
        -0.5 * lam * lam
    ) / math.sqrt(2 * math.pi)
