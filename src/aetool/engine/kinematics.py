"""Slider-crank kinematics of the piston (displacement, velocity, acceleration).

Crank angle θ is in degrees with combustion TDC at 360° (gas-exchange TDC at 0°/720°); the
formulas only need θ modulo 360°. Displacement ``s`` is measured from TDC, positive toward the
crankshaft, so the piston velocity ``ds/dt`` is positive on the down-strokes (0–180°, 360–540°).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.errors import InputError


def _check(crank_radius_m: float, conrod_m: float) -> float:
    if not crank_radius_m > 0:
        raise InputError(f"engine crank radius = {crank_radius_m} m; expected > 0 m")
    if not conrod_m > crank_radius_m:
        raise InputError(
            f"engine.conrod_mm = {conrod_m * 1e3} mm; expected > crank radius "
            f"{crank_radius_m * 1e3} mm"
        )
    return crank_radius_m / conrod_m


def omega(rpm: float) -> float:
    """Crank angular speed ω of an engine speed.

    Parameters
    ----------
    rpm : float
        Engine speed [rev/min].

    Returns
    -------
    float
        ω = 2π·rpm/60 [rad/s].
    """
    return 2.0 * np.pi * rpm / 60.0


def displacement(crank_deg: ArrayLike, crank_radius_m: float, conrod_m: float) -> NDArray:
    """Piston displacement from TDC, ``s = r(1 − cos θ) + l(1 − sqrt(1 − λ² sin² θ))``.

    Parameters
    ----------
    crank_deg : float or array_like
        Crank angle θ [°] (0–720, combustion TDC at 360; only θ mod 360 matters).
    crank_radius_m : float
        Crank radius r, half the stroke [m].
    conrod_m : float
        Con-rod length l between the pin centres [m]; must exceed ``crank_radius_m``
        (λ = r/l < 1).

    Returns
    -------
    ndarray
        Displacement s [m] from TDC, positive toward the crankshaft, shape of ``crank_deg``
        (0 at TDC, 2r at BDC).
    """
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    root = np.sqrt(1.0 - (lam * np.sin(th)) ** 2)
    return crank_radius_m * (1.0 - np.cos(th)) + conrod_m * (1.0 - root)


def velocity(crank_deg: ArrayLike, crank_radius_m: float, conrod_m: float, rpm: float) -> NDArray:
    """Piston velocity ``ds/dt = r ω (sin θ + λ sin 2θ / (2 sqrt(1 − λ² sin² θ)))``.

    Parameters
    ----------
    crank_deg : float or array_like
        Crank angle θ [°] (0–720, combustion TDC at 360).
    crank_radius_m : float
        Crank radius r [m].
    conrod_m : float
        Con-rod length l [m], > ``crank_radius_m``.
    rpm : float
        Engine speed [rev/min].

    Returns
    -------
    ndarray
        Piston velocity [m/s], positive toward the crankshaft (down-strokes 0–180°, 360–540°),
        shape of ``crank_deg``.
    """
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    root = np.sqrt(1.0 - (lam * np.sin(th)) ** 2)
    return crank_radius_m * omega(rpm) * (np.sin(th) + lam * np.sin(2.0 * th) / (2.0 * root))


def acceleration(
    crank_deg: ArrayLike, crank_radius_m: float, conrod_m: float, rpm: float
) -> NDArray:
    """Exact piston acceleration ``d²s/dt²`` (derivative of :func:`velocity`).

    The usual two-term approximation ``r ω² (cos θ + λ cos 2θ)`` is what the inertia force of
    eq. (2) uses; this exact form is for checks.

    Parameters
    ----------
    crank_deg : float or array_like
        Crank angle θ [°] (0–720, combustion TDC at 360).
    crank_radius_m : float
        Crank radius r [m].
    conrod_m : float
        Con-rod length l [m], > ``crank_radius_m``.
    rpm : float
        Engine speed [rev/min], taken as constant over the cycle.

    Returns
    -------
    ndarray
        Piston acceleration [m/s²], positive toward the crankshaft, shape of ``crank_deg``.
    """
    lam = _check(crank_radius_m, conrod_m)
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    s, c = np.sin(th), np.cos(th)
    q = 1.0 - (lam * s) ** 2
    term = lam * (c * c - s * s) / np.sqrt(q) + lam**3 * s * s * c * c / q**1.5
    return crank_radius_m * omega(rpm) ** 2 * (c + term)
