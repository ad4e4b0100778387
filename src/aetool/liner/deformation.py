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

    def sample(self, crank_deg: ArrayLike, z_m: ArrayLike, phi_rad: ArrayLike) -> NDArray:
        """Radial liner deformation Δ under the ring face.

        Parameters
        ----------
        crank_deg : array_like, shape (nt,)
            Crank angles [°] (0–720, combustion TDC at 360).
        z_m : array_like, shape (nt, nx)
            Axial position of each face node at each angle [m below the liner top].
        phi_rad : array_like, shape (ns,)
            Circumferential angle of each strip [rad], 0 on the thrust side.

        Returns
        -------
        ndarray, shape (nt, ns, nx)
            Δ [m], positive away from the ring (a larger gap).
        """
        ...

    def covers(self, z_lo: float, z_hi: float) -> bool:
        """Whether Δ is defined over an axial range.

        Parameters
        ----------
        z_lo : float
            Upper end of the range [m below the liner top].
        z_hi : float
            Lower end of the range [m below the liner top].

        Returns
        -------
        bool
            True when the whole range lies within the deformation's axial extent.
        """
        ...


def _dynamics(case: Case) -> LinerDynamics:
    if case.liner_dynamics is None:
        raise InputError(
            f"{case.name}: [liner_dynamics] table is missing; the improved models need the "
            "liner's modes and geometry (see simulations/qch1125_1800rpm_40Nm.toml)"
        )
    return case.liner_dynamics


def ring_top_edge_tdc(case: Case) -> float:
    """Axial position of the simulated ring's top edge at TDC.

    Parameters
    ----------
    case : Case
        Lubrication case with ``[liner_dynamics]`` (crown position) and the ring in
        ``[[ring_pack.rings]]`` (its distance from the crown).

    Returns
    -------
    float
        Position [m below the liner top].

    Raises
    ------
    InputError
        No ``[liner_dynamics]`` table, or the simulated ring is not in the ring pack.
    """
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
    """Axial positions of the ring face's nodes at each crank angle.

    Parameters
    ----------
    case : Case
        Lubrication case (crank geometry and the ring's place, see :func:`ring_top_edge_tdc`).
    crank_deg : array_like, shape (nt,)
        Crank angles [°] (0–720, combustion TDC at 360).
    x_m : array_like, shape (nx,)
        Node positions across the face [m from its top edge].

    Returns
    -------
    ndarray, shape (nt, nx)
        Position of each node [m below the liner top].
    """
    eng = case.engine
    s = kinematics.displacement(np.asarray(crank_deg, dtype=float), eng.crank_radius, eng.conrod)
    return ring_top_edge_tdc(case) + s[:, None] + np.asarray(x_m, dtype=float)[None, :]


def modes(case: Case) -> tuple[Mode, ...]:
    """The case's liner modes, modal masses filled in from the shell where not given.

    A mode's modal mass is the shell mass ρ·2π r·t·L times the mean square of its axial
    shape, halved for a circumferential order n > 0 (the mean of cos² nφ).

    Parameters
    ----------
    case : Case
        Lubrication case with ``[liner_dynamics]`` (frequencies, orders, axial shapes,
        damping, wall, length, density).

    Returns
    -------
    tuple of Mode
        One per listed frequency: frequency [Hz], order, axial index, damping ratio [−],
        modal mass [kg].
    """
    ld = _dynamics(case)
    r_mean = case.engine.bore / 2.0 + ld.wall / 2.0
    shell = ld.density * 2 * math.pi * r_mean * ld.wall * ld.length
    out = []
    for k, f in enumerate(ld.frequencies):
        m = (
            ld.modal_masses[k]
            if ld.modal_masses
            else (shell * mean_square_axial(ld.axial[k]) * (0.5 if ld.orders[k] > 0 else 1.0))
        )
        out.append(
            Mode(float(f), int(ld.orders[k]), int(ld.axial[k]), float(ld.damping[k]), float(m))
        )
    return tuple(out)


def slap(case: Case, pressure: CylinderPressure) -> SlapLoad:
    """The piston's lateral load on the liner over one cycle, on the fine grid.

    Parameters
    ----------
    case : Case
        Lubrication case with ``[liner_dynamics]`` (fine step, piston mass, skirt and crown
        positions, impact duration) and the engine (geometry, speed, piston clearance).
    pressure : CylinderPressure
        Cylinder pressure over the cycle; its gauge value drives the gas force.

    Returns
    -------
    SlapLoad
        Side thrust, the force on the liner with its impacts, side and axial position on the
        grid of ``liner_dynamics.fine_step_deg``.
    """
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


def modal_deformation(
    case: Case, pressure: CylinderPressure, scale: float | None = None
) -> ModalDeformation:
    """The modal model's deformation for the case, driven by its cylinder pressure.

    Parameters
    ----------
    case : Case
        Lubrication case with ``[liner_dynamics]``.
    pressure : CylinderPressure
        Cylinder pressure over the cycle (drives the piston slap).
    scale : float, optional
        Factor on the modal response [−]; default ``liner_dynamics.deformation_scale``
        (the calibration to the paper's 0.15 µm peak).

    Returns
    -------
    ModalDeformation
        Δ(z, φ, θ) of the modes over one cycle; ``info`` also holds the impacts, the modal
        masses [kg] and the side-thrust peak [N].
    """
    ld = _dynamics(case)
    load = slap(case, pressure)
    ms = modes(case)
    deformation = modal_response(
        ms,
        ld.length,
        load.crank_deg,
        load.dt,
        load.force_N,
        load.side,
        load.z_m,
        ld.deformation_scale if scale is None else scale,
        ld.cycles,
    )
    deformation.info.update(
        impacts=load.impacts,
        modal_masses_kg=[m.mass_kg for m in ms],
        side_thrust_peak_N=float(np.max(np.abs(load.side_thrust_N))),
    )
    return deformation


def case_deformation(
    case: Case, pressure: CylinderPressure, fe_file: str | Path | None = None, **fe_options: Any
) -> Deformation:
    """The deformation the improved models use: an FE result if one is named, else the modal model.

    Parameters
    ----------
    case : Case
        Lubrication case with ``[liner_dynamics]``.
    pressure : CylinderPressure
        Cylinder pressure over the cycle (drives the modal model).
    fe_file : str or Path, optional
        FE deformation export (see :func:`aetool.liner.fe_import.load_fe_deformation`);
        default the case's ``liner_dynamics.fe_file`` (relative to the case file).
    **fe_options
        Passed to :func:`~aetool.liner.fe_import.load_fe_deformation`.

    Returns
    -------
    Deformation
        A :class:`~aetool.liner.field.DeformationField` from the FE file, or the
        :class:`~aetool.liner.modal.ModalDeformation`.
    """
    ld = _dynamics(case)
    path = fe_file or ld.fe_file
    if path:
        from aetool.liner.fe_import import load_fe_deformation

        p = Path(path)
        if not p.is_absolute() and not fe_file:
            p = Path(case.base_dir) / p
        return load_fe_deformation(p, rpm=case.engine.rpm, **fe_options)
    return modal_deformation(case, pressure)
