"""The simulated engine: QCH1125 geometry, cylinder pressure and in-cycle speed shape.

The cylinder pressure comes from :class:`aetool.engine.pressure.SingleZoneModel` (polytropic
compression/expansion + Wiebe heat release, SOI 14° BTDC). Here its heat release is calibrated
to the **torque** instead of a peak pressure: the net indicated work ∮p dV must equal
``4π (T_brake + T_friction)``, with the friction mean effective pressure of a DI diesel from
the Millington–Hartles correlation (Heywood, *Internal Combustion Engine Fundamentals*, 1988,
§13.6): ``fmep [kPa] = 75 + 48 N/1000 + 0.4 S̄p²``, S̄p the mean piston speed in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.engine.kinematics import acceleration, displacement, velocity
from aetool.engine.pressure import CylinderPressure, SingleZoneModel

#: QCH1125 (Li et al. 2017, Table 2; ``docs/model.md``, section 14)
BORE_M = 0.125
STROKE_M = 0.115
CRANK_RADIUS_M = STROKE_M / 2.0
CONROD_M = 0.190
COMPRESSION_RATIO = 18.0
PISTON_AREA_M2 = math.pi * BORE_M**2 / 4.0
DISPLACEMENT_M3 = PISTON_AREA_M2 * STROKE_M
CRANKCASE_PA = 101325.0

_STEP_DEG = 0.1  # pressure-trace grid


def friction_torque_Nm(rpm: float) -> float:
    """Engine friction torque, N·m, from the Millington–Hartles fmep correlation.

    Parameters
    ----------
    rpm : float
        Engine speed, rpm.

    Returns
    -------
    float
        Friction torque, N·m.
    """
    sp = 2.0 * STROKE_M * rpm / 60.0
    fmep_pa = 1e3 * (75.0 + 48.0 * rpm / 1000.0 + 0.4 * sp * sp)
    return fmep_pa * DISPLACEMENT_M3 / (4.0 * math.pi)


def _net_work_J(trace: CylinderPressure) -> float:
    th = np.append(trace.crank_deg, 720.0)
    p = np.append(trace.p_Pa, trace.p_Pa[0])
    vol = np.pi * BORE_M**2 / 4.0 * displacement(th, CRANK_RADIUS_M, CONROD_M)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(vol)))


@lru_cache(maxsize=32)
def cylinder_pressure(rpm: float, torque_Nm: float) -> tuple[CylinderPressure, float]:
    """Cylinder pressure over one cycle at an operating point, and its heat release in J.

    The single-zone equation is linear in the heat release Q, so the indicated work is
    ``W(Q) = W(0) + Q·(W(Q1) − W(0))/Q1`` and the calibration is exact with two traces.
    """
    model = SingleZoneModel(
        bore_m=BORE_M,
        stroke_m=STROKE_M,
        conrod_m=CONROD_M,
        compression_ratio=COMPRESSION_RATIO,
        rpm=float(rpm),
        peak_Pa=1.0,
    )
    target = 4.0 * math.pi * (float(torque_Nm) + friction_torque_Nm(rpm))
    q1 = 1000.0
    w0 = _net_work_J(model.trace(0.0, _STEP_DEG))
    w1 = _net_work_J(model.trace(q1, _STEP_DEG))
    q = max(0.0, (target - w0) * q1 / (w1 - w0))
    return model.trace(q, _STEP_DEG), q


def _cylinder_pressure_bar(theta_deg: ArrayLike, rpm: float, torque_Nm: float) -> NDArray:
    """Absolute cylinder pressure in bar at crank angles ``theta_deg`` (any real angles)."""
    trace, _ = cylinder_pressure(float(rpm), float(torque_Nm))
    return trace(theta_deg) / 1e5


def piston_speed(theta_deg: ArrayLike, rpm: float) -> NDArray:
    """Piston sliding speed ds/dt in m/s (slider-crank, ``docs/model.md`` section 2).

    Parameters
    ----------
    theta_deg : array_like
        Crank angles of the cycle (0–720), deg.
    rpm : float
        Mean engine speed, rpm.

    Returns
    -------
    ndarray
        Piston speed, m/s.
    """
    return velocity(theta_deg, CRANK_RADIUS_M, CONROD_M, rpm)


def side_thrust_N(theta_deg: ArrayLike, rpm: float, torque_Nm: float, mass_kg: float) -> NDArray:
    """Piston side thrust F_y in N (eq. 2 corrected, :func:`aetool.engine.slap.side_thrust`).

    Parameters
    ----------
    theta_deg : array_like
        Crank angles, combustion TDC at 360, deg.
    rpm : float
        Engine speed (sets the inertia forces), rpm.
    torque_Nm : float
        Brake torque (sets the cylinder pressure), N·m.
    mass_kg : float
        Reciprocating mass, kg.

    Returns
    -------
    ndarray
        Side thrust, N.
    """
    from aetool.engine.slap import side_thrust

    gas = (_cylinder_pressure_bar(theta_deg, rpm, torque_Nm) * 1e5 - CRANKCASE_PA) * PISTON_AREA_M2
    return side_thrust(theta_deg, gas, mass_kg, CRANK_RADIUS_M, CONROD_M, rpm)


@dataclass(frozen=True)
class SpeedShape:
    """In-cycle crank speed ω(θ)/ω̄ on a uniform grid over one cycle.

    Attributes
    ----------
    theta_deg : ndarray
        Grid 0…720° (inclusive), °.
    ratio : ndarray
        ω(θ)/ω̄, −, normalised so that a cycle lasts exactly 720°/ω̄ (the time-mean of ω is ω̄).
    fluctuation : float
        Half peak-to-peak of ``ratio``, −.
    """

    theta_deg: NDArray
    ratio: NDArray
    fluctuation: float


def speed_shape(
    rpm: float,
    torque_Nm: float,
    inertia_kgm2: float,
    mass_kg: float,
    fluctuation: float | None = None,
) -> SpeedShape:
    """Crank speed over the cycle from the torque balance on the flywheel.

    Energy method for a single cylinder (Heywood 1988 §2.x; Taylor, *The Internal Combustion
    Engine in Theory and Practice*, vol. 2, ch. 8): with the gas torque
    ``T_g = (p − p_cc) A ds/dθ``, the reciprocating inertia torque ``T_m = −m s̈ ds/dθ`` and a
    constant load + friction torque equal to their mean,
    ``½ J ω² = ½ J ω̄² + ∫ (T_g + T_m − T̄) dθ``. The speed dips through compression and rises
    after combustion TDC. ``fluctuation`` (half peak-to-peak, relative) rescales that shape.

    Parameters
    ----------
    rpm : float
        Mean speed, rpm.
    torque_Nm : float
        Brake torque, N·m.
    inertia_kgm2 : float
        Rotating inertia of crankshaft and flywheel, kg·m².
    mass_kg : float
        Reciprocating mass, kg.
    fluctuation : float or None
        Relative half peak-to-peak speed fluctuation to rescale to; ``None``: as computed.

    Returns
    -------
    SpeedShape
        ω/ω̄ over one cycle 0–720 deg.
    """
    th = np.linspace(0.0, 720.0, 14401)
    w_mean = 2.0 * math.pi * rpm / 60.0
    p = _cylinder_pressure_bar(th, rpm, torque_Nm) * 1e5
    dsdth = velocity(th, CRANK_RADIUS_M, CONROD_M, rpm) / w_mean  # m/rad
    acc = acceleration(th, CRANK_RADIUS_M, CONROD_M, rpm)
    torque = ((p - CRANKCASE_PA) * PISTON_AREA_M2 - mass_kg * acc) * dsdth
    torque = torque - np.trapezoid(torque, th) / 720.0
    dth = np.deg2rad(th[1] - th[0])
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (torque[1:] + torque[:-1]) * dth)])
    energy -= energy.mean()
    omega2 = w_mean**2 + 2.0 * energy / inertia_kgm2
    if np.any(omega2 <= 0.1 * w_mean**2):
        from aetool.errors import InputError

        raise InputError(
            f"synth flywheel_inertia_kgm2 = {inertia_kgm2}: too small for {rpm:g} rpm (the engine "
            "would stall within the cycle); expected a larger inertia"
        )
    ratio = np.sqrt(omega2) / w_mean
    if fluctuation is not None:
        half = 0.5 * (ratio.max() - ratio.min())
        ratio = 1.0 + (ratio - 1.0) * (fluctuation / half if half > 0 else 0.0)
    # cycle time must be 720°/ω̄: normalise the mean of 1/ratio over angle to one
    ratio = ratio * np.trapezoid(1.0 / ratio, th) / 720.0
    return SpeedShape(th, ratio, float(0.5 * (ratio.max() - ratio.min()) / ratio.mean()))
