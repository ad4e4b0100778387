"""The liner deformation a case asks for: the modal model under its slap load, or an FE import.

Also where things sit on the liner: the ring's face and the skirt's load point below the liner
top, from the case's ``[liner_dynamics]`` geometry and ``[[ring_pack.rings]]``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.engine import kinematics
from aetool.errors import InputError
from aetool.liner.modal import ModalDeformation, Mode, mean_square_axial, modal_response
from aetool.liner.slap import SlapLoad, slap_load

if TYPE_CHECKING:
    from aetool.engine.pressure import CylinderPressure
    from aetool.lubrication.case import Case, LinerDynamics


class Deformation(Protocol):
    """What the solver needs of a deformation: Δ under the ring, and whether it covers it."""

    @property
    def source(self) -> str:
        """Where the deformation comes from (file or ``"modal"``), for messages."""
        ...

    def sample(self, crank_deg: ArrayLike, z_m: ArrayLike, phi_rad: ArrayLike) -> NDArray: ...

    def covers(self, z_lo: float, z_hi: float) -> bool: ...


def _dynamics(case: Case) -> LinerDynamics:
    if case.liner_dynamics is None:
        raise InputError(
            f"{case.name}: [liner_dynamics] table is missing; the improved models need the "
            "liner's modes and geometry (see simulations/qch1125_1800rpm_40Nm.toml)"
        )
    return case.liner_dynamics


def ring_top_edge_tdc(case: Case) -> float:
    """Axial position (m below the liner top) of the simulated ring's top edge at TDC."""
    ld = _dynamics(case)
    ring = case.ring
    pack = {p.name: p for p in case.ring_pack}
    if ring.name not in pack:
        raise InputError(
            f"ring.name = {ring.name!r} is not in [[ring_pack.rings]] ({', '.join(pack)}); "
            "the ring's place on the piston is needed for the liner deformation under it"
        )
    return ld.crown_below_top + pack[ring.name].distance_from_crown - ring.axial_height / 2.0


def ring_face_z(case: Case, crank_deg: ArrayLike, x_m: ArrayLike) -> NDArray:
    """Axial positions (m below the liner top) of the ring face's nodes ``x_m`` (from its top
    edge) at each crank angle: shape (len(crank_deg), len(x_m))."""
    eng = case.engine
    s = kinematics.displacement(np.asarray(crank_deg, dtype=float), eng.crank_radius, eng.conrod)
    return ring_top_edge_tdc(case) + s[:, None] + np.asarray(x_m, dtype=float)[None, :]


def modes(case: Case) -> tuple[Mode, ...]:
    """The case's liner modes, modal masses filled in from the shell where not given."""
    ld = _dynamics(case)
    r_mean = case.engine.bore / 2.0 + ld.wall / 2.0
    shell = ld.density * 2 * math.pi * r_mean * ld.wall * ld.length
    out = []
    for k, f in enumerate(ld.frequencies):
        m = ld.modal_masses[k] if ld.modal_masses else (
            shell * mean_square_axial(ld.axial[k]) * (0.5 if ld.orders[k] > 0 else 1.0)
        )
        out.append(Mode(float(f), int(ld.orders[k]), int(ld.axial[k]), float(ld.damping[k]),
                        float(m)))
    return tuple(out)


def slap(case: Case, pressure: CylinderPressure) -> SlapLoad:
    """The piston's lateral load on the liner over one cycle, on the fine grid."""
    ld = _dynamics(case)
    eng = case.engine
    n = round(720.0 / ld.fine_step_deg)
    th = np.arange(n) * ld.fine_step_deg
    skirt_tdc = ld.crown_below_top + ld.skirt_below_crown
    return slap_load(
        th,
        pressure.gauge(th),
        bore_m=eng.bore,
        crank_radius_m=eng.crank_radius,
        conrod_m=eng.conrod,
        rpm=eng.rpm,
        reciprocating_mass_kg=eng.reciprocating_mass,
        piston_mass_kg=ld.piston_mass,
        clearance_m=eng.piston_clearance,
        impact_duration_s=ld.impact_duration,
        skirt_tdc_m=skirt_tdc,
    )


def modal_deformation(case: Case, pressure: CylinderPressure,
                      scale: float | None = None) -> ModalDeformation:
    """The modal model's deformation for the case, driven by its cylinder pressure."""
    ld = _dynamics(case)
    load = slap(case, pressure)
    ms = modes(case)
    deformation = modal_response(
        ms, ld.length, load.crank_deg, load.dt, load.force_N, load.side, load.z_m,
        ld.deformation_scale if scale is None else scale, ld.cycles,
    )
    deformation.info.update(
        impacts=load.impacts,
        modal_masses_kg=[m.mass_kg for m in ms],
        side_thrust_peak_N=float(np.max(np.abs(load.side_thrust_N))),
    )
    return deformation


def case_deformation(case: Case, pressure: CylinderPressure,
                     fe_file: str | Path | None = None, **fe_options: Any) -> Deformation:
    """The deformation the improved models use: ``fe_file`` (or the case's
    ``liner_dynamics.fe_file``) imported from an FE result, else the modal model."""
    ld = _dynamics(case)
    path = fe_file or ld.fe_file
    if path:
        from aetool.liner.fe_import import load_fe_deformation

        p = Path(path)
        if not p.is_absolute() and not fe_file:
            p = Path(case.base_dir) / p
        return load_fe_deformation(p, rpm=case.engine.rpm, **fe_options)
    return modal_deformation(case, pressure)
