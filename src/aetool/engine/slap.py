"""Piston inertia force and side-thrust force (paper eq. 2, corrected).

Eq. (2) of Li et al. (2017) prints ``sqrt(1 + (λ sin ωt)²)``; the slider-crank geometry gives
``cos β = sqrt(1 − λ² sin² θ)`` for the con-rod angle β, so the side thrust is

    F_y = [P_c − m r ω² (cos θ + λ cos 2θ)] · λ sin θ / sqrt(1 − (λ sin θ)²)

with P_c the gas force on the crown (N) and m the reciprocating mass (kg). F_y > 0 pushes the
piston toward the thrust side for θ in (0°, 180°) under a positive axial load.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.engine.kinematics import _check, omega


def inertia_force(
    crank_deg: ArrayLike, mass_kg: float, crank_radius_m: float, conrod_m: float, rpm: float
) -> NDArray:
    """Reciprocating inertia force ``m r ω² (cos θ + λ cos 2θ)`` in N (positive toward the crown
    at TDC, i.e. it subtracts from the gas force)."""
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    return mass_kg * crank_radius_m * omega(rpm) ** 2 * (np.cos(th) + lam * np.cos(2.0 * th))


def side_thrust(
    crank_deg: ArrayLike,
    gas_force_N: ArrayLike,
    mass_kg: float,
    crank_radius_m: float,
    conrod_m: float,
    rpm: float,
) -> NDArray:
    """Piston side-thrust force F_y in N (eq. 2 with ``1 − …`` under the root)."""
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    axial = np.asarray(gas_force_N, dtype=float) - inertia_force(
        crank_deg, mass_kg, crank_radius_m, conrod_m, rpm
    )
    ls = lam * np.sin(th)
    return axial * ls / np.sqrt(1.0 - ls * ls)
