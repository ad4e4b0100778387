"""Piston slap: the lateral force of the piston on the liner over one cycle.

The side-thrust force (corrected eq. 2, :func:`aetool.engine.slap.side_thrust`) presses the
piston against one side of the bore: the thrust side (φ = 0) while F_y > 0, the anti-thrust side
(φ = π) while F_y < 0. At each sign change the piston leaves one wall and crosses the skirt
clearance under the new side thrust, ``m_p ÿ = F_y(t)`` from rest, and strikes the other wall:
these are the paper's impacts A–F (six per cycle at the usual firing engine). The model:

- while in contact, the liner carries |F_y| at the contact side;
- in flight across the clearance it carries nothing;
- at arrival, an impact of impulse ``J = m_p v`` (a plastic, oil-damped impact: the skirt does
  not rebound) is delivered as a half-sine pulse of duration ``impact_duration``;
- the load acts at the skirt's centre, which moves with the piston, ``z = z_skirt_TDC + s(θ)``.

Everything is on a fine, uniform time grid over one cycle (``fine_steps``), periodic in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aetool.engine import kinematics
from aetool.engine.slap import side_thrust


@dataclass(frozen=True)
class SlapLoad:
    """The force of the piston on the liner over one cycle (fine grid, SI).

    Attributes
    ----------
    crank_deg : ndarray (n,)
        Fine crank grid over [0, 720).
    dt : float
        Time step of that grid (s).
    side_thrust_N : ndarray (n,)
        Side-thrust force F_y (N), > 0 toward the thrust side.
    force_N : ndarray (n,)
        Force on the liner (N, ≥ 0): |F_y| in contact, the impact pulses, 0 in flight.
    side : ndarray (n,) of int
        +1 thrust side (φ = 0), −1 anti-thrust side (φ = π), the side the force acts on.
    z_m : ndarray (n,)
        Axial position of the load below the liner top (m).
    impacts : list of dict
        Each impact: ``crank_deg`` (arrival), ``leave_deg`` (sign change), ``side``,
        ``velocity_m_s``, ``impulse_Ns``.
    """

    crank_deg: NDArray
    dt: float
    side_thrust_N: NDArray
    force_N: NDArray
    side: NDArray
    z_m: NDArray
    impacts: list[dict[str, float]]


def slap_load(
    crank_deg: NDArray,
    p_gauge_Pa: NDArray,
    *,
    bore_m: float,
    crank_radius_m: float,
    conrod_m: float,
    rpm: float,
    reciprocating_mass_kg: float,
    piston_mass_kg: float,
    clearance_m: float,
    impact_duration_s: float,
    skirt_tdc_m: float,
) -> SlapLoad:
    """Force of the piston on the liner on the uniform fine grid ``crank_deg`` over one cycle.

    Parameters
    ----------
    crank_deg : ndarray (n,)
        Uniform grid over [0, 720) (°).
    p_gauge_Pa : ndarray (n,)
        Cylinder gauge pressure on that grid (Pa).
    bore_m : float
        Cylinder bore [m] (the crown area for the gas force).
    crank_radius_m : float
        Crank radius [m].
    conrod_m : float
        Con-rod length [m].
    rpm : float
        Engine speed (rev/min).
    reciprocating_mass_kg : float
        Mass in the inertia force of eq. 2 (kg).
    piston_mass_kg : float
        Mass that moves laterally in the slap (piston, pin, rings; kg).
    clearance_m : float
        Diametral skirt clearance: the lateral travel between the walls (m).
    impact_duration_s : float
        Duration of the half-sine impact pulse (s).
    skirt_tdc_m : float
        Axial position of the skirt's load point below the liner top at TDC (m).

    Returns
    -------
    SlapLoad
        Side thrust [N], the force on the liner [N] (|F_y| in contact, half-sine impulse
        pulses m·v at each of the side changes, 0 in flight), its side, axial position [m] and
        the list of impacts.
    """
    th = np.asarray(crank_deg, dtype=float)
    n = th.size
    dt = math.radians(th[1] - th[0]) / kinematics.omega(rpm)
    area = math.pi * bore_m**2 / 4.0
    fy = side_thrust(th, p_gauge_Pa * area, reciprocating_mass_kg, crank_radius_m, conrod_m, rpm)
    z = skirt_tdc_m + kinematics.displacement(th, crank_radius_m, conrod_m)
    sign = np.sign(fy)
    # fill exact zeros (dead centres) with the following sign so that changes are clean
    for i in range(n - 1, -1, -1):
        if sign[i] == 0:
            sign[i] = sign[(i + 1) % n] if sign[(i + 1) % n] != 0 else 1.0
    changes = np.nonzero(sign != np.roll(sign, 1))[0]  # index where the new sign starts
    force = np.abs(fy)
    side = sign.astype(np.int64)
    impacts: list[dict[str, float]] = []
    pulse = np.zeros(n)
    n_pulse = max(2, round(impact_duration_s / dt))
    for j, i0 in enumerate(changes):
        i_end = changes[(j + 1) % changes.size] if changes.size > 1 else i0 + n
        length = (i_end - i0) % n or n
        idx = (i0 + np.arange(length)) % n
        # flight from rest under the new side thrust: v = ∫F/m, y = ∫v (trapezoid)
        a = np.abs(fy[idx]) / piston_mass_kg
        v = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)))
        y = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
        hit = np.nonzero(y >= clearance_m)[0]
        if hit.size == 0:
            # the thrust changes back before the piston gets across: no impact, no contact
            force[idx] = 0.0
            continue
        k = int(hit[0])
        force[idx[:k]] = 0.0  # in flight
        vel = float(v[k])
        J = piston_mass_kg * vel
        t_rel = (np.arange(n_pulse) + 0.5) / n_pulse
        shape = np.sin(np.pi * t_rel)
        shape *= J / (shape.sum() * dt)  # the pulse's impulse is exactly J
        pidx = (idx[k] + np.arange(n_pulse)) % n
        pulse[pidx] += shape
        side[pidx] = int(sign[i0])
        impacts.append(
            {
                "leave_deg": float(th[i0]),
                "crank_deg": float(th[idx[k]]),
                "side": int(sign[i0]),
                "velocity_m_s": vel,
                "impulse_Ns": J,
            }
        )
    impacts.sort(key=lambda d: d["crank_deg"])
    return SlapLoad(th, dt, fy, force + pulse, side, z, impacts)
