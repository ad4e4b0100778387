"""Greenwood–Tripp asperity contact (paper eqs. 5–7).

``P_a(h) = K F_5/2(h/σ)`` with ``K = (16√2/15) π (σβμ)² E' sqrt(σ/β)``. The Gaussian integrals

    F_n(λ) = 1/sqrt(2π) ∫_λ^∞ (s − λ)^n exp(−s²/2) ds = Γ(n+1)/sqrt(2π) exp(−λ²/4) D_{−n−1}(λ)

are evaluated exactly through the parabolic cylinder function D_ν (scipy ``pbdv``); the solver's
kernels interpolate ``ln F_5/2`` from a table of the exact values (cubic Hermite with the exact
derivative ``dF_n/dλ = −n F_{n−1}``). The common fit ``F_5/2 ≈ 4.4068e-5 (4 − λ)^6.804`` is kept as
an option (``contact.f52 = "fit"``); it is 11 % low at λ = 0 and 74 % low at λ = 3.

Modulus convention: with ``modulus = "1/E"`` (default, paper eq. 7) the composite modulus is
``1/E' = (1 − ν1²)/E1 + (1 − ν2²)/E2``; with ``"2/E"`` it is ``2/E' = …`` (E' twice as large), as
in several ring-pack codes.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.errors import InputError

TABLE_X0 = 0.0
TABLE_DX = 0.01
TABLE_X1 = 12.0  # F_5/2(12) ≈ 1e-34: contact is nil beyond


def gaussian_integral(n: float, lam: ArrayLike) -> NDArray:
    """Exact ``F_n(λ)`` for n > −1 via parabolic cylinder functions.

    Parameters
    ----------
    n : float
        Order (2 and 2.5 in the Greenwood–Tripp model).
    lam : array_like
        Separation ratio h/σ, −.

    Returns
    -------
    ndarray
        F_n(λ) [−], shape of ``lam``.
    """
    from scipy.special import gamma, pbdv

    lam = np.asarray(lam, dtype=float)
    d, _ = pbdv(-n - 1.0, lam)
    return gamma(n + 1.0) / math.sqrt(2.0 * math.pi) * np.exp(-lam * lam / 4.0) * d


def f52_fit(lam: ArrayLike) -> NDArray:
    """The common power-law fit of F_5/2: ``4.4068e-5 (4 − λ)^6.804`` for λ < 4, else 0.

    Parameters
    ----------
    lam : array_like
        Separation ratio λ = h/σ [−].

    Returns
    -------
    ndarray
        Fitted F_5/2(λ) [−], shape of ``lam`` (11 % low at λ = 0, 74 % low at λ = 3).
    """
    lam = np.asarray(lam, dtype=float)
    return np.where(lam < 4.0, 4.4068e-5 * np.clip(4.0 - lam, 0.0, None) ** 6.804, 0.0)


def _f_table_trapezoid(n: float, lam: NDArray) -> NDArray:
    """F_n(λ) for n = 1.5, 2.5 by the trapezoid rule after t = u²:

    ``F_n(λ) = 1/sqrt(2π) ∫_0^∞ 2 u^(2n+1) exp(−(u² + λ)²/2) du``. The integrand is smooth and
    even in u with super-exponential decay, so the trapezoid rule converges geometrically (to
    round-off with du = 0.004). NumPy only, so that a solver run does not import scipy.special.
    """
    u = np.arange(0.0, 4.0, 0.004)
    g = 2.0 * u ** (2.0 * n + 1.0) * np.exp(-0.5 * (u[None, :] ** 2 + lam[:, None]) ** 2)
    return (g.sum(axis=1) - 0.5 * g[:, 0]) * 0.004 / math.sqrt(2.0 * math.pi)


@lru_cache(maxsize=1)
def f52_table() -> tuple[float, float, NDArray, NDArray]:
    """(x0, dx, ln F_5/2, d ln F_5/2/dλ) on λ = 0 … 12 for the kernels' interpolation.

    Built from exact values (see :func:`_f_table_trapezoid`; checked against the
    parabolic-cylinder closed form in the tests) with ``dF_5/2/dλ = −2.5 F_3/2``.
    """
    x = np.arange(TABLE_X0, TABLE_X1 + 0.5 * TABLE_DX, TABLE_DX)
    f52 = _f_table_trapezoid(2.5, x)
    f32 = _f_table_trapezoid(1.5, x)
    return TABLE_X0, TABLE_DX, np.log(f52), -2.5 * f32 / f52


def composite_modulus(
    e1: float, nu1: float, e2: float, nu2: float, convention: str = "1/E"
) -> float:
    """Composite elastic modulus E' of the ring–liner pair.

    Parameters
    ----------
    e1 : float
        Young's modulus of the first surface [Pa].
    nu1 : float
        Poisson's ratio of the first surface [−].
    e2 : float
        Young's modulus of the second surface [Pa].
    nu2 : float
        Poisson's ratio of the second surface [−].
    convention : {"1/E", "2/E"}
        ``"1/E"``: 1/E' = (1 − ν1²)/E1 + (1 − ν2²)/E2 (paper eq. 7); ``"2/E"``: 2/E' = … (E'
        twice as large), as several ring-pack codes use.

    Returns
    -------
    float
        E' [Pa].

    Raises
    ------
    InputError
        Unknown ``convention``.
    """
    inv = (1.0 - nu1**2) / e1 + (1.0 - nu2**2) / e2
    if convention == "1/E":
        return 1.0 / inv
    if convention == "2/E":
        return 2.0 / inv
    raise InputError(f"contact.modulus = {convention!r}; expected '1/E' or '2/E'")


def gt_constant(sigma_beta_mu: float, sigma_over_beta: float, e_composite: float) -> float:
    """Greenwood–Tripp constant ``K = (16√2/15) π (σβμ)² E' sqrt(σ/β)``, so that ``P_a = K F_5/2(h/σ)``.

    Parameters
    ----------
    sigma_beta_mu : float
        Roughness parameter σβμ [−] (asperity density × radius × composite roughness).
    sigma_over_beta : float
        Ratio σ/β of the composite roughness to the asperity radius [−].
    e_composite : float
        Composite modulus E' [Pa] (:func:`composite_modulus`).

    Returns
    -------
    float
        K [Pa].
    """
    return (
        16.0
        * math.sqrt(2.0)
        / 15.0
        * math.pi
        * sigma_beta_mu**2
        * e_composite
        * math.sqrt(sigma_over_beta)
    )


def asperity_pressure(h: ArrayLike, sigma: float, k_gt: float, exact: bool = True) -> NDArray:
    """Greenwood–Tripp mean asperity contact pressure (paper eq. 5).

    Parameters
    ----------
    h : array_like
        Nominal separation of the mean planes [m].
    sigma : float
        Composite RMS roughness σ [m].
    k_gt : float
        Greenwood–Tripp constant K [Pa] (:func:`gt_constant`).
    exact : bool
        Exact F_5/2 (parabolic cylinder functions), or the power-law fit.

    Returns
    -------
    ndarray
        Asperity pressure P_a [Pa], shape of ``h``.
    """
    lam = np.asarray(h, dtype=float) / sigma
    f = gaussian_integral(2.5, lam) if exact else f52_fit(lam)
    return k_gt * f


def f52_kernel(lam: ArrayLike, exact: bool = True) -> NDArray:
    """F_5/2 as the solver's kernels evaluate it (table interpolation or the fit), for checks.

    Parameters
    ----------
    lam : array_like
        Separation ratio λ = h/σ [−].
    exact : bool
        The table of exact values (cubic Hermite in ln F_5/2), or the power-law fit.

    Returns
    -------
    ndarray
        F_5/2(λ) [−], flattened to 1-D.
    """
    from aetool.lubrication import _kernels as K

    x0, dx, lnf, dlnf = f52_table()
    return K.f52_array(np.ascontiguousarray(lam, dtype=float).ravel(), x0, dx, lnf, dlnf, not exact)
