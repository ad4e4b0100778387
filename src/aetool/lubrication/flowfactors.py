"""Patir–Cheng flow and shear-stress factors for isotropic roughness (γ = 1).

H = h/σ with σ the composite RMS roughness. Fits (Patir & Cheng, J. Lubr. Technol. 100, 1978,
and 101, 1979), as written in ``docs/model.md`` (section 6, "Flow factors"):

- ``φx = 1 − 0.90 exp(−0.56 H)``; φy = φx (γ = 1). Valid for H > 0.5; below, the value at 0.5.
- ``φs = Vr · 1.899 H^0.98 exp(−0.92 H + 0.05 H²)`` (H ≤ 5), ``Vr · 1.126 exp(−0.25 H)`` (H > 5).
- ``φf``: closed form in z = H/3 (two branches, continuous at z = 1 where it equals 7/6).
- ``φfs = Vr · 11.1 H^2.31 exp(−2.38 H + 0.11 H²)`` for H < 7, else 0.
- ``φfp = 1 − 1.40 exp(−0.66 H)`` (H > 0.5; below, the value at 0.5).

``Vr = (σ1² − σ2²)/σ²`` (σ1 the moving liner, σ2 the ring) is applied by the solver; the
functions here return the factors **without** it. The solver's kernels use the same compiled
scalar functions, so what is tested here is what the solver uses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

NAMES = ("phi_x", "phi_s", "phi_f", "phi_fs", "phi_fp")


def flow_factors(H: ArrayLike) -> dict[str, NDArray]:
    """All five Patir–Cheng factors at given film ratios (the solver's compiled fits).

    Parameters
    ----------
    H : array_like
        Film ratio H = h/σ [−] (nominal separation over composite roughness).

    Returns
    -------
    dict of str to ndarray
        ``phi_x``, ``phi_s``, ``phi_f``, ``phi_fs``, ``phi_fp`` [−] (``NAMES``), each of
        the shape of ``H``; φs and φfs without the factor Vr.
    """
    from aetool.lubrication import _kernels as K

    h = np.asarray(H, dtype=float)
    tab = K.factors_array(np.ascontiguousarray(h.ravel()))
    return {name: tab[:, j].reshape(h.shape) for j, name in enumerate(NAMES)}


def sigma_ratio_factor(sigma_liner: float, sigma_ring: float) -> float:
    """Roughness variance ratio ``Vr = (σ1² − σ2²)/(σ1² + σ2²)`` of the shear-flow factors.

    Parameters
    ----------
    sigma_liner : float
        RMS roughness σ1 of the liner (the moving surface in the ring's frame) [m].
    sigma_ring : float
        RMS roughness σ2 of the ring face [m].

    Returns
    -------
    float
        Vr [−], in [−1, 1]; > 0 when the liner is the rougher surface.
    """
    return (sigma_liner**2 - sigma_ring**2) / (sigma_liner**2 + sigma_ring**2)


def average_gap(h: ArrayLike, sigma: float) -> NDArray:
    """Average gap h_T of Gaussian roughness at a nominal separation.

    ``h_T = (h/2)(1 + erf(H/√2)) + σ exp(−H²/2)/√(2π)`` with H = h/σ (→ h for H ≳ 3); the
    oil volume per area between the rough surfaces.

    Parameters
    ----------
    h : array_like
        Nominal separation of the mean planes [m].
    sigma : float
        Composite RMS roughness σ [m].

    Returns
    -------
    ndarray
        h_T [m], shape of ``h``.
    """
    from scipy.special import erf

    h = np.asarray(h, dtype=float)
    H = h / sigma
    return 0.5 * h * (1.0 + erf(H / np.sqrt(2.0))) + sigma / np.sqrt(2 * np.pi) * np.exp(
        -0.5 * H * H
    )
