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
    """Reciprocating inertia force ``m r ω² (cos θ + λ cos 2θ)`` (two-term approximation).

    Parameters
    ----------
    crank_deg : float or array_like
        Crank angle θ [°] (0–720, combustion TDC at 360).
    mass_kg : float
        Reciprocating mass m: piston, rings, pin and the con-rod's small-end share [kg].
    crank_radius_m : float
        Crank radius r [m].
    conrod_m : float
        Con-rod length l [m], > ``crank_radius_m``.
    rpm : float
        Engine speed [rev/min].

    Returns
    -------
    ndarray
        Inertia force [N], positive toward the crown at TDC (it subtracts from the gas
        force), shape of ``crank_deg``.
    """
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
    """Piston side-thrust force F_y (eq. 2 with ``1 − …`` under the root).

    Parameters
    ----------
    crank_deg : float or array_like
        Crank angle θ [°] (0–720, combustion TDC at 360).
    gas_force_N : float or array_like
        Gas force P_c on the crown [N] (cylinder gauge pressure × bore area), broadcast
        against ``crank_deg``.
    mass_kg : float
        Reciprocating mass [kg].
    crank_radius_m : float
        Crank radius r [m].
    conrod_m : float
        Con-rod length l [m], > ``crank_radius_m``.
    rpm : float
        Engine speed [rev/min].

    Returns
    -------
    ndarray
        Side thrust F_y [N] normal to the liner; > 0 pushes the piston toward the thrust side
        for θ in (0°, 180°) under a positive axial load.
    """
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    axial = np.asarray(gas_force_N, dtype=float) - inertia_force(
        crank_deg, mass_kg, crank_radius_m, conrod_m, rpm
    )
    ls = lam * np.sin(th)
    return axial * ls / np.sqrt(1.0 - ls * ls)
