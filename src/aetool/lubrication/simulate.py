"""Run the ring–liner mixed-lubrication model over one engine cycle.

Three models (Li et al. 2017, Section 4.1):

- ``original``: rigid liner, one axial line across the ring face, Patir–Cheng stress factors.
- ``improved1``: the liner's dynamic deformation under the ring in the film (eqs. 13–14), on
  ``strips`` axial lines around the circumference sharing the rigid ring's radial force balance;
  Patir–Cheng stress factors.
- ``improved2``: improved1 with the shear-stress factors φf, φfs, φfp computed locally at every
  node of the m × n grid in every step from the local film (eqs. 16–18, tabulated from
  deterministic patch solutions, :mod:`aetool.lubrication.stressfactors`).

``film="2d"`` solves the full 2D average Reynolds equation across the strips (the reference);
the default independent strips are the fast mode.

``simulate(case, model="original")`` marches a warm-up cycle (so that the squeeze film and the
JFO film content are periodic) and records one cycle of ``720/step_deg`` steps. The improved
models warm up on the rigid liner to 630° and on the deformed liner from there, so that the
recorded cycle starts from a film consistent with the deformation. Each step solves
the radial force balance of the ring,

    (p_elastic + p_back) B L = ∫ (p + P_a) dA,

for h_min with the squeeze velocity implicit, ``dh/dt = (h − h_prev)/Δt``. Every step that does
not converge is flagged in ``result.converged``; nothing is dropped silently.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool._numba import compile_ahead
from aetool.engine import kinematics
from aetool.engine.pressure import CylinderPressure, SingleZoneModel, from_trace
from aetool.errors import InputError
from aetool.liner.deformation import Deformation, ring_face_z
from aetool.lubrication import _kernels as K
from aetool.lubrication.case import Case, check_step_deg, load_case
from aetool.lubrication.comparison import ModelComparison
from aetool.lubrication.contact import composite_modulus, f52_table, gt_constant
from aetool.lubrication.film import nodes as face_nodes
from aetool.lubrication.flowfactors import sigma_ratio_factor
from aetool.lubrication.result import SimulationResult
from aetool.lubrication.viscosity import liner_temperature, temperature_factor
from aetool.progress import progress
from aetool.progress import status as status_line

MODELS = ("original", "improved1", "improved2")
CHOICES = (*MODELS, "all")
STEPS_PER_MODE_PERIOD = 12  # the film must resolve the liner's highest mode
# candidate crank steps (°) for the improved models, coarsest first; each divides 720
_STEPS = (
    0.5,
    0.4,
    0.3,
    0.25,
    0.2,
    0.16,
    0.15,
    0.125,
    0.1,
    0.08,
    0.075,
    0.0625,
    0.05,
    0.04,
    0.025,
    0.02,
)


def check_model(model: str) -> tuple[str, ...]:
    """The models a ``--model`` value runs.

    Parameters
    ----------
    model : str
        ``original``, ``improved1``, ``improved2`` or ``all``.

    Returns
    -------
    tuple of str
        The model names, in run order (``all``: the three).

    Raises
    ------
    InputError
        An unknown name.
    """
    if model == "all":
        return MODELS
    if model in MODELS:
        return (model,)
    raise InputError(f"--model {model!r}; expected one of {', '.join(CHOICES)}")


def max_step_deg(frequency_hz: float, rpm: float) -> float:
    """Largest crank step with ``STEPS_PER_MODE_PERIOD`` steps per period of a liner mode.

    Parameters
    ----------
    frequency_hz : float
        Mode frequency [Hz].
    rpm : float
        Engine speed [rev/min] (6·rpm degrees of crank per second).

    Returns
    -------
    float
        Crank step [°].
    """
    return 6.0 * rpm / (STEPS_PER_MODE_PERIOD * frequency_hz)


def choose_step(case: Case, step_deg: float | None) -> tuple[float, str]:
    """The crank step for the improved models and a note saying why.

    A step given explicitly (``--step-deg``) must resolve the highest liner mode; otherwise the
    case's step is refined to the coarsest candidate that does. An FE deformation (no modes)
    keeps the step as given.

    Parameters
    ----------
    case : Case
        Lubrication case (its ``[liner_dynamics]`` frequencies and ``numerics.step_deg``).
    step_deg : float or None
        Crank step asked for [°], or None for the case's.

    Returns
    -------
    step_deg : float
        The crank step to use [°] (divides 720).
    note : str
        Why the case's step was refined (for stderr and RUN.h5), ``""`` if it was not.

    Raises
    ------
    InputError
        An explicit step too coarse for the highest mode.
    """
    ld = case.liner_dynamics
    if ld is None or ld.fe_file:
        step = case.numerics.step_deg if step_deg is None else step_deg
        return step, ""
    f_max = max(ld.frequencies)
    limit = max_step_deg(f_max, case.engine.rpm) * (1 + 1e-9)
    if step_deg is not None:
        if step_deg > limit:
            raise InputError(
                f"--step-deg {step_deg:g} is too coarse for the liner's {f_max:g} Hz mode at "
                f"{case.engine.rpm:g} rpm: {STEPS_PER_MODE_PERIOD} steps per period need "
                f"≤ {limit:.3g}°"
            )
        return step_deg, ""
    if case.numerics.step_deg <= limit:
        return case.numerics.step_deg, ""
    step = next(c for c in _STEPS if c <= limit)
    return step, (
        f"crank step {step:g}° for the improved models ({STEPS_PER_MODE_PERIOD}+ steps per period"
        f" of the {f_max:g} Hz liner mode at {case.engine.rpm:g} rpm; the case asks "
        f"{case.numerics.step_deg:g}°)"
    )


def cylinder_pressure(case: Case) -> tuple[CylinderPressure, dict[str, float | str]]:
    """The case's cylinder pressure: a trace file, or the calibrated single-zone model.

    Parameters
    ----------
    case : Case
        Lubrication case; ``[pressure] source`` selects ``trace`` (``file``, relative to the
        case file) or the model (its parameters).

    Returns
    -------
    trace : CylinderPressure
        Absolute pressure over the cycle.
    info : dict
        How it was made, for RUN.h5: ``file`` for a trace; ``heat_release_J`` [J],
        ``soc_deg`` and ``peak_deg`` [°] for the model.
    """
    pr = case.pressure
    if pr.source == "trace":
        path = Path(pr.file)
        if not path.is_absolute():
            path = Path(case.base_dir) / path
        return read_trace(path, pr.ambient), {"file": str(path)}
    eng = case.engine
    model = SingleZoneModel(
        bore_m=eng.bore,
        stroke_m=eng.stroke,
        conrod_m=eng.conrod,
        compression_ratio=eng.compression_ratio,
        rpm=eng.rpm,
        peak_Pa=pr.peak,
        intake_Pa=pr.intake,
        exhaust_Pa=pr.exhaust,
        ambient_Pa=pr.ambient,
        soi_deg_btdc=pr.soi_deg_btdc,
        ignition_delay_ms=pr.ignition_delay * 1e3,
        duration_deg=pr.duration_deg,
        wiebe_a=pr.wiebe_a,
        wiebe_m=pr.wiebe_m,
        n_compression=pr.n_compression,
        n_expansion=pr.n_expansion,
        ivc_deg=pr.ivc_deg,
        evo_deg=pr.evo_deg,
    )
    trace, q = model.calibrated()
    return trace, {"heat_release_J": q, "soc_deg": model.soc_deg, "peak_deg": trace.peak_deg}


def read_trace(path: Path, ambient_Pa: float) -> CylinderPressure:
    """A CSV pressure trace with a header: ``crank_deg`` and ``p_Pa`` (or ``p_bar``), absolute.

    Parameters
    ----------
    path : Path
        CSV file covering one full cycle 0–720° (see :func:`aetool.engine.pressure.from_trace`).
    ambient_Pa : float
        Gauge reference [Pa].

    Returns
    -------
    CylinderPressure
        The trace, ``source="trace"``.

    Raises
    ------
    InputError
        Unreadable file, a missing column, or not one full cycle of positive pressures.
    """
    try:
        import pandas as pd

        df = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"pressure.file {path}: cannot read ({exc})") from None
    if "crank_deg" not in df:
        raise InputError(f"pressure.file {path}: no 'crank_deg' column")
    if "p_Pa" in df:
        p = df["p_Pa"].to_numpy(float)
    elif "p_bar" in df:
        p = df["p_bar"].to_numpy(float) * 1e5
    else:
        raise InputError(f"pressure.file {path}: no 'p_Pa' or 'p_bar' column")
    return from_trace(
        df["crank_deg"].to_numpy(float), p, ambient_Pa, name=f"pressure.file {path.name}"
    )


@dataclass
class _Setup:
    """Everything the kernels need for one cycle (SI): the per-step schedule, the film
    constants and, for the plots and RUN.h5, the piston velocity, pressures and temperature."""

    crank_deg: NDArray
    x: NDArray
    schedule: K.Schedule
    physics: K.Physics
    p_cyl: NDArray
    p_inter: NDArray
    temperature: NDArray
    E_composite: float

    @property
    def dt(self) -> float:
        return self.schedule.dt

    @property
    def vp(self) -> NDArray:
        return self.schedule.vp

    @property
    def profile(self) -> NDArray:
        return self.physics.profile


def _no_table() -> NDArray:
    return np.zeros((2, 3))


def setup(
    case: Case,
    pressure: CylinderPressure,
    step_deg: float,
    n_nodes: int,
    strips: int = 1,
    coupled: bool = False,
    stress_table: tuple[float, float, NDArray] | None = None,
    parallel: bool = False,
) -> _Setup:
    """Per-step boundary conditions, loads and viscosity factors for the whole cycle.

    Parameters
    ----------
    case : Case
        Lubrication case (engine, ring, liner, oil, contact, boundary conditions).
    pressure : CylinderPressure
        Cylinder pressure over the cycle (top-edge pressure, back pressure, inter-ring).
    step_deg : float
        Crank step [°], dividing 720.
    n_nodes : int
        Nodes across the ring face.
    strips : int
        Equal circumferential strips sharing the circumference (one: the rigid-liner ring).
    coupled : bool
        Solve the full 2D average Reynolds equation across the strips.
    stress_table : (float, float, ndarray), optional
        ``(H0, dH, table)`` of local stress factors (improved model 2) over H = H0 + k·dH;
        default the Patir–Cheng fits.
    parallel : bool
        Let the kernels solve many strips in numba threads.

    Returns
    -------
    _Setup
        Crank grid [°], node positions [m], the per-step schedule (sliding speed [m/s], edge
        pressures [Pa], ring load per circumference [N/m], viscosity factor [−]), the film
        constants, and the piston velocity, pressures [Pa] and liner temperature [K] for the
        result.
    """
    eng, ring, liner, oil = case.engine, case.ring, case.liner, case.oil
    n_steps = round(720.0 / step_deg)
    crank = np.arange(n_steps) * step_deg
    omega = kinematics.omega(eng.rpm)
    dt = math.radians(step_deg) / omega
    vp = kinematics.velocity(crank, eng.crank_radius, eng.conrod, eng.rpm)
    # exact dead centres: round-off (~1e-15 m/s) must not pick a friction direction
    vp[np.abs(vp) < 1e-9 * eng.crank_radius * omega] = 0.0
    s = kinematics.displacement(crank, eng.crank_radius, eng.conrod)
    p_cyl = pressure.gauge(crank)
    p_cav = case.boundary.cavitation_pressure
    p_inter = np.maximum(case.boundary.inter_ring_fraction * p_cyl, 0.0)
    # edges: flooded, at cylinder (top) and inter-ring (bottom) pressure, never below p_cav
    P0 = np.maximum(p_cyl, p_cav) - p_cav
    PN = np.maximum(p_inter, p_cav) - p_cav
    circumference = math.pi * eng.bore
    back = ring.back_pressure_fraction * np.maximum(p_cyl, 0.0)
    load = (ring.elastic_pressure + back) * ring.axial_height * circumference
    temperature = liner_temperature(s, eng.stroke, liner.temperature_tdc, liner.temperature_bdc)
    tf = temperature_factor(temperature, oil.viscosity_temperature, oil.roelands_S)
    x = face_nodes(ring.axial_height, n_nodes)
    profile = np.ascontiguousarray(ring.face_profile(x), dtype=float)
    e_comp = composite_modulus(
        liner.youngs_modulus,
        liner.poisson_ratio,
        ring.youngs_modulus,
        ring.poisson_ratio,
        case.contact.modulus,
    )
    x0, tdx, lnf, dlnf = f52_table()
    sf_H0, sf_dH, sf_table = stress_table if stress_table is not None else (0.0, 1.0, _no_table())
    physics = K.Physics(
        dx=float(x[1] - x[0]),
        p_cav=float(p_cav),
        sigma=float(case.sigma),
        vr=float(sigma_ratio_factor(liner.roughness, ring.roughness)),
        gt_k=float(gt_constant(case.contact.sigma_beta_mu, case.contact.sigma_over_beta, e_comp)),
        tab_x0=float(x0),
        tab_dx=float(tdx),
        tab_lnf=np.ascontiguousarray(lnf, dtype=float),
        tab_dlnf=np.ascontiguousarray(dlnf, dtype=float),
        use_fit=case.contact.f52 == "fit",
        ln_eta0=math.log(oil.viscosity),
        Z=float(oil.roelands_Z),
        jfo=case.numerics.cavitation == "jfo",
        mu_f=float(case.contact.boundary_friction),
        profile=profile,
        dprofile=np.ascontiguousarray(np.gradient(profile, x), dtype=float),
        weights=np.full(strips, circumference / strips),
        coupled=bool(coupled),
        dy=circumference / strips,
        local_stress=stress_table is not None,
        sf_H0=float(sf_H0),
        sf_dH=float(sf_dH),
        sf_table=np.ascontiguousarray(sf_table, dtype=float),
        parallel=bool(parallel),
    )
    schedule = K.Schedule(
        dt=float(dt),
        U=np.ascontiguousarray(-vp),
        vp=np.ascontiguousarray(vp),
        P0=np.ascontiguousarray(P0, dtype=float),
        PN=np.ascontiguousarray(PN, dtype=float),
        load=np.ascontiguousarray(load, dtype=float),
        tf=np.ascontiguousarray(tf, dtype=float),
    )
    return _Setup(
        crank_deg=crank,
        x=x,
        schedule=schedule,
        physics=physics,
        p_cyl=p_cyl,
        p_inter=p_inter,
        temperature=temperature,
        E_composite=e_comp,
    )


def tolerances(num: Any, tol_coupling: float = 1e-8, max_coupling: int = 50) -> K.Tolerances:
    """The kernels' convergence settings from a case's ``[numerics]``.

    Parameters
    ----------
    num : Numerics
        The case's ``[numerics]`` (``tol_pressure``, ``tol_film``, ``tol_force``,
        ``max_newton``, ``max_balance``, the h_min bracket [m]).
    tol_coupling : float
        2D film: relative pressure change [−] at which the block-Jacobi sweeps stop.
    max_coupling : int
        2D film: largest number of those sweeps per evaluation.

    Returns
    -------
    Tolerances
        The kernels' typed bundle.
    """
    return K.Tolerances(
        tol_p=float(num.tol_pressure),
        max_newton=int(num.max_newton),
        tol_h=float(num.tol_film),
        tol_f=float(num.tol_force),
        max_balance=int(num.max_balance),
        h_lo=float(num.h_min_lower),
        h_hi=float(num.h_min_upper),
        tol_coupling=float(tol_coupling),
        max_coupling=int(max_coupling),
    )


def new_state(st: _Setup, num: Any, strips: int, deform0: NDArray | None = None) -> K.State:
    """A start for the march: linear edge-to-edge pressure, full film at the initial h_min.

    Parameters
    ----------
    st : _Setup
        The cycle's setup (node grid, first step's edge pressures, physics).
    num : Numerics
        The case's ``[numerics]`` (``initial_h`` [m]).
    strips : int
        Number of circumferential strips.
    deform0 : ndarray, shape (strips, nodes), optional
        Liner deformation [m] at the first step; default none.

    Returns
    -------
    State
        Pressure above p_cav [Pa] and void fraction per strip and node, the film content [m]
        and the ln h_min history.
    """
    n = st.x.size
    state = K.State(
        np.zeros((strips, n)),
        np.zeros((strips, n)),
        np.zeros((strips, n)),
        np.array([math.log(num.initial_h)] * 2 + [0.0]),
    )
    d0 = np.zeros((strips, n)) if deform0 is None else deform0
    K.init_state(num.initial_h, st.schedule.P0[0], st.schedule.PN[0], d0, st.physics, state)
    return state


def _field_indices(angles: tuple[float, ...], step_deg: float, n_steps: int) -> NDArray:
    idx = sorted({round(a / step_deg) % n_steps for a in angles})
    return np.asarray(idx, dtype=np.int64)


def run_steps(
    st: _Setup,
    tol: K.Tolerances,
    state: K.State,
    k0: int,
    k1: int,
    record: bool,
    out: NDArray,
    status: NDArray,
    ws: K.Workspace | None = None,
    deform: NDArray | None = None,
    field_idx: NDArray | None = None,
    fields: NDArray | None = None,
) -> None:
    """March the compiled stepper over steps ``k0:k1`` (the kernel's argument list in one place).

    Parameters
    ----------
    st : _Setup
        The cycle's setup (schedule and physics).
    tol : Tolerances
        Convergence settings (:func:`tolerances`).
    state : State
        Carries P, r, the film content and the h_min history from call to call (in place).
    k0 : int
        First step index.
    k1 : int
        One past the last step index.
    record : bool
        Write the per-step results into ``out``, ``status`` (and ``fields``).
    out : ndarray, shape (n_steps, N_OUT)
        Per-step results, columns ``C_*`` of the kernels (SI units).
    status : ndarray of int64, shape (n_steps,)
        Per-step convergence status (``OK``, ``BALANCE_FAILED``, ...).
    ws : Workspace, optional
        Scratch arrays of the right size; default made here.
    deform : ndarray, optional
        Liner deformation under the ring for these steps [m], (k1 − k0, strips, nodes), or
        (1, strips, nodes) for a constant one; default none.
    field_idx : ndarray of int64, optional
        Step indices at which to keep the whole film (pressure, gap, fill, asperity pressure).
    fields : ndarray, shape (len(field_idx), 4, strips, nodes), optional
        Where those films go.
    """
    ns, n = state.P.shape
    if ws is None:
        ws = K.workspace(ns, n)
    if deform is None:
        deform = np.zeros((1, ns, n))
    if field_idx is None:
        field_idx = np.zeros(0, dtype=np.int64)
    if fields is None:
        fields = np.zeros((0, 4, ns, n))
    K.run_steps(
        k0,
        k1,
        record,
        deform,
        st.schedule,
        st.physics,
        tol,
        state,
        ws,
        field_idx,
        out,
        status,
        fields,
    )


def _compile_kernels(calls: list[tuple[Any, ...]], show_progress: bool, model: str) -> None:
    """Compile the stepper for these argument lists before the timed loop, saying so on
    stderr when numba's cache does not have it (a first run: about a minute, which would
    otherwise show as a progress bar with an ETA of an hour). Improved model 2's local
    stress factors are a second signature, so ``--model all`` may say it twice."""
    t0 = time.perf_counter()

    def say() -> None:
        text = f"aetool: compiling kernels (first run only) for {model} ..."
        status_line(text, show_progress, end="")

    if compile_ahead(K.run_steps, calls, on_cold=say):
        status_line(f" done in {time.perf_counter() - t0:.0f} s", show_progress)


def _thread_count() -> int:
    import numba

    return int(numba.get_num_threads())


class _numba_threads:
    """Run with ``n`` numba threads (0: all), restoring the previous count afterwards."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.before: int | None = None

    def __enter__(self) -> None:
        if self.n == 1:
            return
        import numba

        self.before = numba.get_num_threads()
        # numba.config sets its NUMBA_* attributes at run time, so mypy cannot see them
        all_threads = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        numba.set_num_threads(self.n or all_threads)

    def __exit__(self, *exc: object) -> None:
        if self.before is not None:
            import numba

            numba.set_num_threads(self.before)


def _status_note(status: NDArray, crank: NDArray, model: str) -> str | None:
    bad = status != K.OK
    if not bad.any():
        return None
    collapsed = status == K.RING_COLLAPSE
    shown = ", ".join(f"{a:g}" for a in crank[bad][:8]) + (" ..." if bad.sum() > 8 else "")
    text = f"{model}: {int(bad.sum())} of {status.size} steps did not converge (crank deg {shown})"
    if collapsed.any():
        text += (
            f"; {int(collapsed.sum())} of them are ring collapse (h_min at its upper bound: the "
            "film cannot be made thin enough to carry the load — check "
            "ring.back_pressure_fraction and ring.elastic_pressure_MPa)"
        )
    return text


@overload
def simulate(
    case: Case | str | Path | dict[str, Any],
    model: Literal["all"],
    step_deg: float | None = ...,
    nodes: int | None = ...,
    pressure: CylinderPressure | tuple[ArrayLike, ArrayLike] | None = ...,
    pressure_info: Mapping[str, Any] | None = ...,
    cavitation: str | None = ...,
    show_progress: bool = ...,
    strips: int | None = ...,
    film: str = ...,
    deformation: Deformation | str | Path | None = ...,
    stress_table: tuple[float, float, NDArray] | None = ...,
    threads: int = ...,
) -> ModelComparison: ...


@overload
def simulate(
    case: Case | str | Path | dict[str, Any],
    model: Literal["original", "improved1", "improved2"] = ...,
    step_deg: float | None = ...,
    nodes: int | None = ...,
    pressure: CylinderPressure | tuple[ArrayLike, ArrayLike] | None = ...,
    pressure_info: Mapping[str, Any] | None = ...,
    cavitation: str | None = ...,
    show_progress: bool = ...,
    strips: int | None = ...,
    film: str = ...,
    deformation: Deformation | str | Path | None = ...,
    stress_table: tuple[float, float, NDArray] | None = ...,
    threads: int = ...,
) -> SimulationResult: ...


@overload
def simulate(
    case: Case | str | Path | dict[str, Any],
    model: str = ...,
    step_deg: float | None = ...,
    nodes: int | None = ...,
    pressure: CylinderPressure | tuple[ArrayLike, ArrayLike] | None = ...,
    pressure_info: Mapping[str, Any] | None = ...,
    cavitation: str | None = ...,
    show_progress: bool = ...,
    strips: int | None = ...,
    film: str = ...,
    deformation: Deformation | str | Path | None = ...,
    stress_table: tuple[float, float, NDArray] | None = ...,
    threads: int = ...,
) -> SimulationResult | ModelComparison: ...


def simulate(
    case: Case | str | Path | dict[str, Any],
    model: str = "original",
    step_deg: float | None = None,
    nodes: int | None = None,
    pressure: CylinderPressure | tuple[ArrayLike, ArrayLike] | None = None,
    pressure_info: Mapping[str, Any] | None = None,
    cavitation: str | None = None,
    show_progress: bool = False,
    strips: int | None = None,
    film: str = "strips",
    deformation: Deformation | str | Path | None = None,
    stress_table: tuple[float, float, NDArray] | None = None,
    threads: int = 1,
) -> SimulationResult | ModelComparison:
    """Simulate one engine cycle of the ring–liner contact.

    Parameters
    ----------
    case : Case, path or dict
        The case (see :func:`aetool.lubrication.case.load_case`).
    model : {"original", "improved1", "improved2", "all"}
        ``original``: rigid liner, Patir–Cheng stress factors. ``improved1``: the liner's
        dynamic deformation in the film. ``improved2``: deformation and locally computed stress
        factors. ``all``: the three, returned as a :class:`ModelComparison`.
    step_deg : float, optional
        Crank step in degrees (must divide 720); default from the case, refined for the
        improved models until it resolves the liner's highest mode (12 steps per period).
    nodes : int, optional
        Nodes across the ring face; default from the case.
    pressure : CylinderPressure or (crank_deg, p_Pa), optional
        A measured absolute cylinder-pressure trace over one full cycle instead of the case's
        (e.g. :func:`aetool.lubrication.measured.pressure_from_store`). It also drives the
        piston slap of the improved models.
    pressure_info : mapping, optional
        Where that trace came from (recording, channel, cycles, ...): kept in the result's
        settings as ``pressure_<key>`` and so in RUN.h5.
    cavitation : {"jfo", "reynolds"}, optional
        Override the case's cavitation model.
    show_progress : bool
        Show a progress bar on stderr.
    strips : int, optional
        Circumferential strips of the improved models (even); default ``liner_dynamics.strips``.
    film : {"strips", "2d"}
        Independent axial strips sharing one force balance (fast), or the full 2D average
        Reynolds equation across them (reference).
    deformation : Deformation or path, optional
        The liner deformation for the improved models: an object with ``sample`` and
        ``covers`` (:class:`aetool.liner.field.DeformationField`), or an FE export to import;
        default the case's modal model (or its ``liner_dynamics.fe_file``).
    stress_table : (H0, dH, table), optional
        Local stress factors for improved model 2 (default the shipped table).
    threads : int
        Threads that solve the strips of the improved models in parallel (numba). The default
        1 is serial: each force-balance evaluation is a parallel region, thousands per
        second, and when another process holds a core the threads wait on each other
        (measured 6× slower on a busy 2-core machine; 1.2–1.7× faster on a quiet one —
        ``benchmarks/README.md``). 0 means all cores.

    Returns
    -------
    SimulationResult, or ModelComparison for ``model="all"``.

    Warns
    -----
    RuntimeWarning
        When steps did not converge (they are flagged and left out of every summary).
    """
    models = check_model(model)
    if film not in ("strips", "2d"):
        raise InputError(f"--film {film!r}; expected 'strips' or '2d'")
    case = load_case(case)
    if step_deg is not None:
        step_deg = check_step_deg(step_deg, "--step-deg")
    changes: dict[str, Any] = {}
    if nodes is not None:
        changes["nodes"] = nodes
    if cavitation is not None:
        changes["cavitation"] = cavitation
    improved = any(m != "original" for m in models)
    note = ""
    if improved:
        step_deg, note = choose_step(case, step_deg)
    if step_deg is not None:
        changes["step_deg"] = step_deg
    if changes:
        try:
            case = case.with_numerics(**changes)
        except InputError as exc:
            raise InputError(str(exc).replace("numerics.nodes", "--nodes")) from None
    if pressure is None:
        trace, pinfo = cylinder_pressure(case)
    elif isinstance(pressure, CylinderPressure):
        trace, pinfo = pressure, {}
    else:
        trace, pinfo = from_trace(pressure[0], pressure[1], case.pressure.ambient), {}
    # where a given trace came from (a store recording, a file) goes into the result's settings
    pinfo = {**pinfo, **dict(pressure_info or {})}

    defo = None
    if improved:
        from aetool.liner.deformation import case_deformation

        if deformation is None or isinstance(deformation, (str, Path)):
            defo = case_deformation(case, trace, fe_file=deformation)
        else:
            defo = deformation
        if strips is None:
            strips = case.liner_dynamics.strips if case.liner_dynamics else 64
        if isinstance(strips, bool) or not isinstance(strips, int) or strips < 2 or strips % 2:
            raise InputError(f"--strips {strips!r}; expected an even integer ≥ 2")
    if "improved2" in models and stress_table is None:
        from aetool.lubrication.stressfactors import stress_factor_table

        stress_table = stress_factor_table()

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise InputError(f"--threads {threads!r}; expected 0 (all cores) or a count ≥ 1")
    results = []
    for m in models:
        with _numba_threads(threads):
            res = _run_model(
                case,
                m,
                trace,
                pinfo,
                defo,
                strips or 1,
                film == "2d" and m != "original",
                stress_table if m == "improved2" else None,
                show_progress,
                threads != 1,
            )
        if note and m != "original":
            res.settings["step_note"] = note
        text = _status_note(res.status, res.crank_deg, m)
        if text:
            warnings.warn(text, RuntimeWarning, stacklevel=2)
        results.append(res)
    if model == "all":
        return ModelComparison(results)
    return results[0]


def _run_model(
    case: Case,
    model: str,
    trace: CylinderPressure,
    pinfo: dict[str, Any],
    defo: Deformation | None,
    strips: int,
    coupled: bool,
    stress_table: tuple[float, float, NDArray] | None,
    show_progress: bool,
    parallel: bool = False,
) -> SimulationResult:
    """One model's warm-up and recorded cycle."""
    num = case.numerics
    t0 = time.perf_counter()
    rigid = model == "original"
    ns = 1 if rigid else strips
    st = setup(case, trace, num.step_deg, num.nodes, ns, coupled, stress_table, parallel)
    tol = tolerances(num)
    n_steps = st.crank_deg.size
    field_idx = _field_indices(case.output.field_angles_deg, num.step_deg, n_steps)
    out = np.full((n_steps, K.N_OUT), np.nan)
    status = np.zeros(n_steps, dtype=np.int64)
    fields = np.zeros((field_idx.size, 4, ns, num.nodes))
    chunk = max(1, n_steps // 48)
    phi = np.arange(ns) * 2.0 * np.pi / ns  # strip 0 on the thrust side
    if defo is not None:
        z = ring_face_z(case, st.crank_deg, st.x)
        if not defo.covers(float(z.min()), float(z.max())):
            what = defo.source
            if case.liner_dynamics is not None and defo.source == "modal":
                what = f"liner_dynamics.length_mm = {case.liner_dynamics.length * 1e3:g} mm"
            raise InputError(
                f"{what}: the deformation does not cover the ring's travel, "
                f"{z.min() * 1e3:.1f}–{z.max() * 1e3:.1f} mm below the liner top"
            )

    def deform_for(k0: int, k1: int) -> NDArray | None:
        if defo is None:
            return None
        th = st.crank_deg[k0:k1]
        return np.ascontiguousarray(defo.sample(th, ring_face_z(case, th, st.x), phi))

    # warm-up on the rigid liner (one strip): the squeeze film and the film content periodic
    st1 = st if rigid else setup(case, trace, num.step_deg, num.nodes, 1)
    state = new_state(st1, num, 1)
    ws1 = K.workspace(1, num.nodes)
    k_switch = n_steps if rigid else (n_steps * 7) // 8  # 630°: onto the deformed liner
    total = (num.warmup_cycles + 1) * n_steps
    h_end_warm = float("nan")
    desc = f"simulate {model}" + ("" if rigid else f" ({ns} strips{', 2D' if coupled else ''})")
    # the warm-up's call and the recorded cycle's (their types; the arrays' sizes do not matter)
    no_deform = np.zeros((1, ns, num.nodes))
    _compile_kernels(
        [
            (
                0,
                1,
                False,
                no_deform[:, :1],
                st1.schedule,
                st1.physics,
                tol,
                state,
                ws1,
                np.zeros(0, dtype=np.int64),
                out,
                status,
                np.zeros((0, 4, 1, num.nodes)),
            ),
            (
                0,
                1,
                True,
                no_deform,
                st.schedule,
                st.physics,
                tol,
                state,
                ws1,
                field_idx,
                out,
                status,
                fields,
            ),
        ],
        show_progress,
        model,
    )
    with progress(total=total, desc=desc, unit="step", enabled=show_progress) as bar:
        for cycle in range(num.warmup_cycles):
            last = cycle == num.warmup_cycles - 1
            for k0 in range(0, n_steps, chunk):
                k1 = min(n_steps, k0 + chunk)
                if last and k0 >= k_switch:
                    break
                k1 = min(k1, k_switch) if last else k1
                run_steps(st1, tol, state, k0, k1, False, out, status, ws1)
                bar.update(k1 - k0)
        ws = ws1
        if not rigid:
            state = K.State(
                np.repeat(state.P, ns, axis=0),
                np.repeat(state.r, ns, axis=0),
                np.repeat(state.m_old, ns, axis=0),
                state.u_hist.copy(),
            )
            ws = K.workspace(ns, num.nodes)
            if num.warmup_cycles > 0:
                for k0 in range(k_switch, n_steps, chunk):
                    k1 = min(n_steps, k0 + chunk)
                    run_steps(st, tol, state, k0, k1, False, out, status, ws, deform_for(k0, k1))
                    bar.update(k1 - k0)
        if num.warmup_cycles > 0:
            h_end_warm = math.exp(state.u_hist[0])
        for k0 in range(0, n_steps, chunk):
            k1 = min(n_steps, k0 + chunk)
            run_steps(
                st,
                tol,
                state,
                k0,
                k1,
                True,
                out,
                status,
                ws,
                deform_for(k0, k1),
                field_idx,
                fields,
            )
            bar.update(k1 - k0)
    seconds = time.perf_counter() - t0
    h_end = out[-1, K.C_HMIN]
    periodicity = abs(h_end - h_end_warm) / h_end if math.isfinite(h_end_warm) else float("nan")
    settings: dict[str, Any] = {
        "model": model,
        "cavitation": num.cavitation,
        "nodes": num.nodes,
        "step_deg": num.step_deg,
        "dt_s": st.dt,
        "warmup_cycles": num.warmup_cycles,
        "tol_pressure": num.tol_pressure,
        "tol_film": num.tol_film,
        "tol_force": num.tol_force,
        "max_newton": num.max_newton,
        "max_balance": num.max_balance,
        "h_min_bounds_m": [num.h_min_lower, num.h_min_upper],
        "initial_h_m": num.initial_h,
        "strips": ns,
        "threads": _thread_count() if parallel else 1,
        "film": "2d" if coupled else ("strips" if not rigid else "rigid ring, one line"),
        "stress_factors": "local (eqs. 16-18, patch table)"
        if stress_table is not None
        else "Patir-Cheng fits",
        "liner_deformation": "none (rigid liner)" if defo is None else defo.source,
        "f52": case.contact.f52,
        "modulus_convention": case.contact.modulus,
        "E_composite_Pa": st.E_composite,
        "greenwood_tripp_K_Pa": st.physics.gt_k,
        "sigma_m": st.physics.sigma,
        "sigma_ratio_factor": st.physics.vr,
        "periodicity_hmin_rel": periodicity,
        "F_viscous_N": "F_viscous_liner_N (the liner side)",
        "F_total_N": "F_viscous_liner_N + F_asperity_N",
        "pressure_source": trace.source,
        **{f"pressure_{k}": v for k, v in pinfo.items()},
    }
    liner = None
    if defo is not None:
        liner = _liner_summary(case, defo)
        settings.update({f"liner_{k}": v for k, v in liner["settings"].items()})
    return SimulationResult(
        model=model,
        case=case,
        crank_deg=st.crank_deg,
        out=out,
        status=status,
        field_crank_deg=st.crank_deg[field_idx],
        x_m=st.x,
        fields=fields,
        piston_velocity=st.vp,
        p_cyl=st.p_cyl,
        p_inter=st.p_inter,
        temperature=st.temperature,
        seconds=seconds,
        settings=settings,
        liner=liner,
    )


def _liner_summary(case: Case, defo: Deformation) -> dict[str, Any]:
    """The liner response that goes with an improved run: the radial deformation at the
    anti-thrust side at mid-stroke of the ring (where the paper puts its AE sensor), on the
    deformation's own time grid, and the settings that made it."""
    from aetool.liner.modal import ModalDeformation

    eng = case.engine
    z_mid = float(ring_face_z(case, [90.0], [0.0])[0, 0])
    info: dict[str, Any] = {"source": defo.source}
    out: dict[str, Any] = {"settings": info, "z_m": z_mid, "phi_rad": math.pi}
    if isinstance(defo, ModalDeformation):
        out["crank_deg"] = defo.crank_deg
        out["radial_m"] = defo.at(z_mid, math.pi)
        info.update(
            scale=defo.scale,
            frequencies_Hz=[m.frequency_hz for m in defo.modes],
            orders=[m.order for m in defo.modes],
            axial=[m.axial for m in defo.modes],
            damping=[m.damping for m in defo.modes],
            modal_masses_kg=[m.mass_kg for m in defo.modes],
            impacts_deg=[round(i["crank_deg"], 2) for i in defo.info.get("impacts", [])],
        )
        z0 = float(ring_face_z(case, [0.0], [0.0])[0, 0])
        info["peak_under_ring_m"] = defo.peak_m(z0, z0 + eng.stroke + case.ring.axial_height)
    else:
        th = np.asarray(getattr(defo, "crank_deg", np.arange(0.0, 720.0, 0.1)))
        out["crank_deg"] = th
        out["radial_m"] = defo.sample(th, np.full((th.size, 1), z_mid), [math.pi])[:, 0, 0]
    out["fs_hz"] = 6.0 * eng.rpm / float(out["crank_deg"][1] - out["crank_deg"][0])
    return out
