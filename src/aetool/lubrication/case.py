"""Simulation case files (TOML) loaded into frozen, validated dataclasses.

Units are in the key names (``bore_mm``, ``elastic_pressure_MPa``); the dataclasses hold SI
values. Every value is checked in ``__post_init__``; a bad one raises :class:`InputError` naming
the key, the value with its unit, and the expected range. Unknown keys are errors too, so that a
typo cannot silently fall back to a default. The ``[numerics]`` and ``[output]`` tables are
optional (defaults below); everything else is required.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from aetool.errors import InputError

KELVIN = 273.15


# --------------------------------------------------------------------------------------------
# validation helpers: the message names the TOML key and its unit


def _num(key: str, value: Any, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{key} = {value!r}; expected a finite number in {unit}")
    return float(value)


def _positive(key: str, value: Any, unit: str) -> float:
    v = _num(key, value, unit)
    if not v > 0:
        raise InputError(f"{key} = {value!r} {unit}; expected > 0 {unit}")
    return v


def _range(
    key: str,
    value: Any,
    unit: str,
    lo: float,
    hi: float,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    v = _num(key, value, unit)
    bad = (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi)
    if bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise InputError(
            f"{key} = {value!r} {unit}; expected a value in {lb}{lo:g}, {hi:g}{rb} {unit}"
        )
    return v


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise InputError(
            f"{key} = {value!r}; expected one of {', '.join(repr(c) for c in choices)}"
        )
    return str(value)


# --------------------------------------------------------------------------------------------
# sections (SI inside)


@dataclass(frozen=True)
class Engine:
    """Engine geometry and operating point. Lengths m, speed rev/min, torque N·m, mass kg."""

    bore: float
    stroke: float
    conrod: float
    compression_ratio: float
    rpm: float
    torque: float
    reciprocating_mass: float
    piston_clearance: float

    def __post_init__(self) -> None:
        _positive("engine.bore_mm", self.bore * 1e3, "mm")
        _positive("engine.stroke_mm", self.stroke * 1e3, "mm")
        _positive("engine.conrod_mm", self.conrod * 1e3, "mm")
        if not self.conrod > self.stroke / 2:
            raise InputError(
                f"engine.conrod_mm = {self.conrod * 1e3:g} mm; expected > crank radius {self.stroke * 500:g} mm"
            )
        _range("engine.compression_ratio", self.compression_ratio, "-", 1.0, 40.0, lo_open=True)
        _range("engine.rpm", self.rpm, "rev/min", 0.0, 20000.0, lo_open=True)
        _range("engine.torque_Nm", self.torque, "N·m", 0.0, 1e5)
        _positive("engine.reciprocating_mass_kg", self.reciprocating_mass, "kg")
        _range("engine.piston_clearance_mm", self.piston_clearance * 1e3, "mm", 0.0, 10.0)

    @property
    def crank_radius(self) -> float:
        return self.stroke / 2.0


@dataclass(frozen=True)
class Pressure:
    """Cylinder pressure source: the built-in model (calibrated to ``peak``) or a trace file.

    Pressures are absolute, Pa; angles °CA; the ignition delay s.
    """

    source: str
    ambient: float
    peak: float = float("nan")
    intake: float = float("nan")
    exhaust: float = float("nan")
    soi_deg_btdc: float = float("nan")
    ignition_delay: float = float("nan")
    duration_deg: float = float("nan")
    wiebe_a: float = float("nan")
    wiebe_m: float = float("nan")
    n_compression: float = float("nan")
    n_expansion: float = float("nan")
    ivc_deg: float = float("nan")
    evo_deg: float = float("nan")
    file: str = ""

    def __post_init__(self) -> None:
        _choice("pressure.source", self.source, ("model", "trace"))
        _positive("pressure.ambient_bar", self.ambient / 1e5, "bar")
        if self.source == "trace":
            if not self.file:
                raise InputError(
                    "pressure.file is missing; expected a CSV trace path when source = 'trace'"
                )
            return
        _range("pressure.peak_bar", self.peak / 1e5, "bar", 1.0, 400.0, lo_open=True)
        _positive("pressure.intake_bar", self.intake / 1e5, "bar")
        _positive("pressure.exhaust_bar", self.exhaust / 1e5, "bar")
        _range("pressure.soi_deg_btdc", self.soi_deg_btdc, "°CA", -20.0, 60.0)
        _range("pressure.ignition_delay_ms", self.ignition_delay * 1e3, "ms", 0.0, 10.0)
        _range("pressure.duration_deg", self.duration_deg, "°CA", 1.0, 180.0)
        _positive("pressure.wiebe_a", self.wiebe_a, "-")
        _range("pressure.wiebe_m", self.wiebe_m, "-", -0.9, 10.0, lo_open=True)
        _range("pressure.n_compression", self.n_compression, "-", 1.0, 1.67, lo_open=True)
        _range("pressure.n_expansion", self.n_expansion, "-", 1.0, 1.67, lo_open=True)
        _range("pressure.ivc_deg", self.ivc_deg, "°CA", 180.0, 300.0)
        _range("pressure.evo_deg", self.evo_deg, "°CA", 400.0, 540.0)


@dataclass(frozen=True)
class Ring:
    """The simulated ring. Lengths m, pressures Pa, modulus Pa.

    ``profile`` is ``"parabolic"`` (``crown``, ``crown_offset``) or ``"table"``
    (``profile_x``, ``profile_h``).
    """

    name: str
    axial_height: float
    radial_thickness: float
    profile: str
    elastic_pressure: float
    roughness: float
    youngs_modulus: float
    poisson_ratio: float
    back_pressure_fraction: float
    crown: float = float("nan")
    crown_offset: float = 0.0
    profile_x: tuple[float, ...] = ()
    profile_h: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _positive("ring.axial_height_mm", self.axial_height * 1e3, "mm")
        _positive("ring.radial_thickness_mm", self.radial_thickness * 1e3, "mm")
        _choice("ring.profile", self.profile, ("parabolic", "table"))
        _positive("ring.elastic_pressure_MPa", self.elastic_pressure / 1e6, "MPa")
        _positive("ring.roughness_um", self.roughness * 1e6, "µm")
        _positive("ring.youngs_modulus_GPa", self.youngs_modulus / 1e9, "GPa")
        _range("ring.poisson_ratio", self.poisson_ratio, "-", 0.0, 0.5, hi_open=True)
        _range("ring.back_pressure_fraction", self.back_pressure_fraction, "-", 0.0, 1.0)
        if self.profile == "parabolic":
            # the film check (crown > 0, offset on the face) lives with the profile itself
            from aetool.lubrication.film import parabolic_profile

            _num("ring.crown_height_um", self.crown * 1e6, "µm")
            _num("ring.crown_offset_mm", self.crown_offset * 1e3, "mm")
            parabolic_profile([0.0], self.axial_height, self.crown, self.crown_offset)
        else:
            from aetool.lubrication.film import table_profile

            table_profile([0.0], self.profile_x, self.profile_h, self.axial_height)

    def face_profile(self, x: Any) -> Any:
        """Profile height above the lowest point at x (m)."""
        from aetool.lubrication.film import parabolic_profile, table_profile

        if self.profile == "parabolic":
            return parabolic_profile(x, self.axial_height, self.crown, self.crown_offset)
        return table_profile(x, self.profile_x, self.profile_h, self.axial_height)


@dataclass(frozen=True)
class Liner:
    """Liner surface and temperature. Roughness m, modulus Pa, temperatures K."""

    roughness: float
    youngs_modulus: float
    poisson_ratio: float
    temperature_tdc: float
    temperature_bdc: float

    def __post_init__(self) -> None:
        _positive("liner.roughness_um", self.roughness * 1e6, "µm")
        _positive("liner.youngs_modulus_GPa", self.youngs_modulus / 1e9, "GPa")
        _range("liner.poisson_ratio", self.poisson_ratio, "-", 0.0, 0.5, hi_open=True)
        _range("liner.temperature_tdc_C", self.temperature_tdc - KELVIN, "°C", -30.0, 350.0)
        _range("liner.temperature_bdc_C", self.temperature_bdc - KELVIN, "°C", -30.0, 350.0)


@dataclass(frozen=True)
class Oil:
    """Lubricant. Viscosity Pa·s at ``viscosity_temperature`` (K), density kg/m³."""

    viscosity: float
    viscosity_temperature: float
    density: float
    roelands_Z: float
    roelands_S: float
    ambient_temperature: float

    def __post_init__(self) -> None:
        _positive("oil.viscosity_Pas", self.viscosity, "Pa·s")
        _range(
            "oil.viscosity_temperature_C", self.viscosity_temperature - KELVIN, "°C", -30.0, 300.0
        )
        _positive("oil.density_kgm3", self.density, "kg/m³")
        _range("oil.roelands_Z", self.roelands_Z, "-", 0.0, 2.0, lo_open=True)
        _range("oil.roelands_S", self.roelands_S, "-", 0.0, 5.0, lo_open=True)
        _range("oil.ambient_temperature_C", self.ambient_temperature - KELVIN, "°C", -50.0, 100.0)


@dataclass(frozen=True)
class Contact:
    """Greenwood–Tripp and boundary friction parameters (dimensionless)."""

    sigma_beta_mu: float
    sigma_over_beta: float
    boundary_friction: float
    f52: str
    modulus: str

    def __post_init__(self) -> None:
        _positive("contact.sigma_beta_mu", self.sigma_beta_mu, "-")
        _positive("contact.sigma_over_beta", self.sigma_over_beta, "-")
        _range("contact.boundary_friction", self.boundary_friction, "-", 0.0, 1.0)
        _choice("contact.f52", self.f52, ("exact", "fit"))
        _choice("contact.modulus", self.modulus, ("1/E", "2/E"))


@dataclass(frozen=True)
class Boundary:
    """Edge pressures: inter-ring gauge pressure = fraction × cylinder gauge pressure; cavitation
    pressure (gauge, Pa)."""

    inter_ring_fraction: float
    cavitation_pressure: float

    def __post_init__(self) -> None:
        _range("boundary.inter_ring_fraction", self.inter_ring_fraction, "-", 0.0, 1.0)
        _range("boundary.cavitation_pressure_Pa", self.cavitation_pressure, "Pa", -101325.0, 1e6)


@dataclass(frozen=True)
class PackRing:
    """One ring of the pack: distance from the crown to the ring's axial centre line (m)."""

    name: str
    distance_from_crown: float
    axial_height: float

    def __post_init__(self) -> None:
        _positive(
            f"ring_pack.rings[{self.name}].distance_from_crown_mm",
            self.distance_from_crown * 1e3,
            "mm",
        )
        _positive(f"ring_pack.rings[{self.name}].axial_height_mm", self.axial_height * 1e3, "mm")


@dataclass(frozen=True)
class LinerDynamics:
    """The liner's reduced modal model and the slap load (improved models 1 and 2).

    Lengths m, density kg/m³, masses kg, durations s, frequencies Hz. ``modal_masses`` empty
    means the shell's mass times the mode shape's mean square (:mod:`aetool.liner.modal`).
    ``fe_file`` names an FE deformation export to use instead of the modal model.
    """

    length: float
    wall: float
    density: float
    crown_below_top: float
    skirt_below_crown: float
    piston_mass: float
    impact_duration: float
    frequencies: tuple[float, ...]
    orders: tuple[int, ...]
    axial: tuple[int, ...]
    damping: tuple[float, ...]
    deformation_scale: float
    modal_masses: tuple[float, ...] = ()
    strips: int = 64
    fine_step_deg: float = 0.02
    cycles: int = 4
    fe_file: str = ""

    def __post_init__(self) -> None:
        t = "liner_dynamics"
        _positive(f"{t}.length_mm", self.length * 1e3, "mm")
        _positive(f"{t}.wall_mm", self.wall * 1e3, "mm")
        _range(f"{t}.density_kgm3", self.density, "kg/m³", 500.0, 25000.0)
        _range(f"{t}.crown_below_top_mm", self.crown_below_top * 1e3, "mm", 0.0, 1e3)
        _positive(f"{t}.skirt_below_crown_mm", self.skirt_below_crown * 1e3, "mm")
        _positive(f"{t}.piston_mass_kg", self.piston_mass, "kg")
        _range(f"{t}.impact_duration_ms", self.impact_duration * 1e3, "ms", 0.0, 50.0,
               lo_open=True)
        n = len(self.frequencies)
        if n == 0:
            raise InputError(f"{t}.mode_frequencies_Hz is empty; expected at least one mode")
        for key, seq in (("mode_orders", self.orders), ("mode_axial", self.axial),
                         ("damping_ratios", self.damping)):
            if len(seq) != n:
                raise InputError(
                    f"{t}.{key} has {len(seq)} values; expected one per mode ({n})"
                )
        if self.modal_masses and len(self.modal_masses) != n:
            raise InputError(
                f"{t}.modal_masses_kg has {len(self.modal_masses)} values; expected {n}"
            )
        for f in self.frequencies:
            _positive(f"{t}.mode_frequencies_Hz", f, "Hz")
        for o in self.orders:
            if isinstance(o, bool) or not isinstance(o, int) or not 0 <= o <= 20:
                raise InputError(f"{t}.mode_orders = {o!r}; expected an integer in [0, 20]")
        for a in self.axial:
            if isinstance(a, bool) or not isinstance(a, int) or not 1 <= a <= 4:
                raise InputError(f"{t}.mode_axial = {a!r}; expected an integer in [1, 4]")
        for z in self.damping:
            _range(f"{t}.damping_ratios", z, "-", 0.0, 1.0, lo_open=True, hi_open=True)
        for m in self.modal_masses:
            _positive(f"{t}.modal_masses_kg", m, "kg")
        _range(f"{t}.deformation_scale", self.deformation_scale, "-", 0.0, 1.0)
        if isinstance(self.strips, bool) or not isinstance(self.strips, int) or not (
            2 <= self.strips <= 1024 and self.strips % 2 == 0
        ):
            raise InputError(
                f"{t}.strips = {self.strips!r}; expected an even integer in [2, 1024]"
            )
        check_step_deg(self.fine_step_deg, f"{t}.fine_step_deg")
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or not (
            1 <= self.cycles <= 50
        ):
            raise InputError(f"{t}.cycles = {self.cycles!r}; expected an integer in [1, 50]")


@dataclass(frozen=True)
class Numerics:
    """Solver settings (all optional in the case file)."""

    cavitation: str = "jfo"
    nodes: int = 201
    step_deg: float = 0.5
    warmup_cycles: int = 1
    tol_pressure: float = 1e-9
    tol_film: float = 1e-9
    tol_force: float = 1e-7
    max_newton: int = 60
    max_balance: int = 60
    h_min_lower: float = 1e-9
    h_min_upper: float = 2e-4
    initial_h: float = 2e-6

    def __post_init__(self) -> None:
        _choice("numerics.cavitation", self.cavitation, ("jfo", "reynolds"))
        if (
            isinstance(self.nodes, bool)
            or not isinstance(self.nodes, int)
            or not 11 <= self.nodes <= 100001
        ):
            raise InputError(
                f"numerics.nodes = {self.nodes!r}; expected an integer in [11, 100001]"
            )
        check_step_deg(self.step_deg, "numerics.step_deg")
        if (
            isinstance(self.warmup_cycles, bool)
            or not isinstance(self.warmup_cycles, int)
            or not 0 <= self.warmup_cycles <= 20
        ):
            raise InputError(
                f"numerics.warmup_cycles = {self.warmup_cycles!r}; expected an integer in [0, 20]"
            )
        for key, v in (
            ("tol_pressure", self.tol_pressure),
            ("tol_film", self.tol_film),
            ("tol_force", self.tol_force),
        ):
            _range(f"numerics.{key}", v, "-", 0.0, 1e-2, lo_open=True)
        for key, v in (("max_newton", self.max_newton), ("max_balance", self.max_balance)):
            if isinstance(v, bool) or not isinstance(v, int) or not 2 <= v <= 10000:
                raise InputError(f"numerics.{key} = {v!r}; expected an integer in [2, 10000]")
        _positive("numerics.h_min_bounds_um[0]", self.h_min_lower * 1e6, "µm")
        if not self.h_min_upper > self.h_min_lower:
            raise InputError(
                f"numerics.h_min_bounds_um = [{self.h_min_lower * 1e6:g}, {self.h_min_upper * 1e6:g}] µm; "
                "expected lower < upper"
            )
        _range(
            "numerics.initial_h_um",
            self.initial_h * 1e6,
            "µm",
            self.h_min_lower * 1e6,
            self.h_min_upper * 1e6,
        )


def check_step_deg(step: Any, key: str = "step_deg") -> float:
    """A crank step in degrees that divides 720 into a whole number of steps (and ≤ 10°)."""
    v = _range(key, step, "°CA", 0.0, 10.0, lo_open=True)
    n = 720.0 / v
    if abs(n - round(n)) > 1e-9 * n:
        raise InputError(
            f"{key} = {step!r} °CA does not divide 720°; expected 720/{key} to be a whole number"
        )
    return v


@dataclass(frozen=True)
class Output:
    """Crank angles (°) at which the pressure and film fields are stored."""

    field_angles_deg: tuple[float, ...] = (
        0.0,
        90.0,
        180.0,
        270.0,
        360.0,
        370.0,
        380.0,
        450.0,
        540.0,
        630.0,
    )

    def __post_init__(self) -> None:
        for a in self.field_angles_deg:
            _range("output.field_angles_deg", a, "°CA", 0.0, 720.0, hi_open=True)


@dataclass(frozen=True)
class Case:
    """A complete simulation case. ``text`` is the TOML it came from (stored in RUN.h5)."""

    name: str
    engine: Engine
    pressure: Pressure
    ring: Ring
    liner: Liner
    oil: Oil
    contact: Contact
    boundary: Boundary
    ring_pack: tuple[PackRing, ...]
    numerics: Numerics = field(default_factory=Numerics)
    output: Output = field(default_factory=Output)
    liner_dynamics: LinerDynamics | None = None
    text: str = ""
    base_dir: str = "."

    @property
    def sigma(self) -> float:
        """Composite RMS roughness (m)."""
        return math.hypot(self.ring.roughness, self.liner.roughness)

    def with_numerics(self, **changes: Any) -> Case:
        """A copy with some numerical settings changed (validated)."""
        from dataclasses import replace

        return replace(self, numerics=replace(self.numerics, **changes))

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if k not in ("text",)}


# --------------------------------------------------------------------------------------------
# TOML → dataclasses


class _Table:
    """A TOML table that records which keys were read, to reject unknown (misspelt) ones."""

    def __init__(self, data: Any, name: str) -> None:
        if not isinstance(data, dict):
            raise InputError(f"[{name}] must be a table")
        self.data = data
        self.name = name
        self.used: set[str] = set()

    def req(self, key: str) -> Any:
        self.used.add(key)
        if key not in self.data:
            raise InputError(f"{self.name}.{key} is missing; add it to the [{self.name}] table")
        return self.data[key]

    def opt(self, key: str, default: Any) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def num(self, key: str, unit: str, scale: float = 1.0, default: Any = None) -> float:
        v = self.req(key) if default is None else self.opt(key, default)
        return _num(f"{self.name}.{key}", v, unit) * scale

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise InputError(f"{self.name}.{extra[0]} is not a known key of [{self.name}]")


def _tables(data: dict[str, Any], name: str) -> _Table:
    if name not in data:
        raise InputError(f"[{name}] table is missing from the case file")
    return _Table(data[name], name)


def _build(data: dict[str, Any], text: str, base_dir: str) -> Case:
    known = {
        "case",
        "engine",
        "pressure",
        "ring",
        "liner",
        "oil",
        "contact",
        "boundary",
        "ring_pack",
        "numerics",
        "output",
        "liner_dynamics",
    }
    extra = sorted(set(data) - known)
    if extra:
        raise InputError(f"[{extra[0]}] is not a known table of a case file")
    c = _Table(data.get("case", {}), "case")
    name = str(c.opt("name", "case"))
    c.opt("description", "")
    c.done()

    t = _tables(data, "engine")
    engine = Engine(
        bore=t.num("bore_mm", "mm", 1e-3),
        stroke=t.num("stroke_mm", "mm", 1e-3),
        conrod=t.num("conrod_mm", "mm", 1e-3),
        compression_ratio=t.num("compression_ratio", "-"),
        rpm=t.num("rpm", "rev/min"),
        torque=t.num("torque_Nm", "N·m"),
        reciprocating_mass=t.num("reciprocating_mass_kg", "kg"),
        piston_clearance=t.num("piston_clearance_mm", "mm", 1e-3),
    )
    t.opt("displacement_L", None)  # informative only (see the case files' comment)
    t.done()

    t = _tables(data, "pressure")
    source = _choice("pressure.source", t.req("source"), ("model", "trace"))
    if source == "model":
        pressure = Pressure(
            source=source,
            ambient=t.num("ambient_bar", "bar", 1e5),
            peak=t.num("peak_bar", "bar", 1e5),
            intake=t.num("intake_bar", "bar", 1e5),
            exhaust=t.num("exhaust_bar", "bar", 1e5),
            soi_deg_btdc=t.num("soi_deg_btdc", "°CA"),
            ignition_delay=t.num("ignition_delay_ms", "ms", 1e-3),
            duration_deg=t.num("duration_deg", "°CA"),
            wiebe_a=t.num("wiebe_a", "-"),
            wiebe_m=t.num("wiebe_m", "-"),
            n_compression=t.num("n_compression", "-"),
            n_expansion=t.num("n_expansion", "-"),
            ivc_deg=t.num("ivc_deg", "°CA"),
            evo_deg=t.num("evo_deg", "°CA"),
        )
    else:
        f = t.req("file")
        if not isinstance(f, str) or not f:
            raise InputError(f"pressure.file = {f!r}; expected a path to a CSV trace")
        pressure = Pressure(source=source, ambient=t.num("ambient_bar", "bar", 1e5), file=f)
    t.done()

    t = _tables(data, "ring")
    profile = _choice("ring.profile", t.req("profile"), ("parabolic", "table"))
    kw: dict[str, Any] = {}
    if profile == "parabolic":
        kw["crown"] = t.num("crown_height_um", "µm", 1e-6)
        kw["crown_offset"] = t.num("crown_offset_mm", "mm", 1e-3)
    else:
        xs, hs = t.req("profile_x_mm"), t.req("profile_h_um")
        if not isinstance(xs, list) or not isinstance(hs, list):
            raise InputError("ring.profile_x_mm and ring.profile_h_um must be lists of numbers")
        kw["profile_x"] = tuple(_num("ring.profile_x_mm", v, "mm") * 1e-3 for v in xs)
        kw["profile_h"] = tuple(_num("ring.profile_h_um", v, "µm") * 1e-6 for v in hs)
    ring = Ring(
        name=str(t.opt("name", "top")),
        axial_height=t.num("axial_height_mm", "mm", 1e-3),
        radial_thickness=t.num("radial_thickness_mm", "mm", 1e-3),
        profile=profile,
        elastic_pressure=t.num("elastic_pressure_MPa", "MPa", 1e6),
        roughness=t.num("roughness_um", "µm", 1e-6),
        youngs_modulus=t.num("youngs_modulus_GPa", "GPa", 1e9),
        poisson_ratio=t.num("poisson_ratio", "-"),
        back_pressure_fraction=t.num("back_pressure_fraction", "-"),
        **kw,
    )
    t.done()

    t = _tables(data, "liner")
    liner = Liner(
        roughness=t.num("roughness_um", "µm", 1e-6),
        youngs_modulus=t.num("youngs_modulus_GPa", "GPa", 1e9),
        poisson_ratio=t.num("poisson_ratio", "-"),
        temperature_tdc=t.num("temperature_tdc_C", "°C") + KELVIN,
        temperature_bdc=t.num("temperature_bdc_C", "°C") + KELVIN,
    )
    t.done()

    t = _tables(data, "oil")
    oil = Oil(
        viscosity=t.num("viscosity_Pas", "Pa·s"),
        viscosity_temperature=t.num("viscosity_temperature_C", "°C") + KELVIN,
        density=t.num("density_kgm3", "kg/m³"),
        roelands_Z=t.num("roelands_Z", "-"),
        roelands_S=t.num("roelands_S", "-"),
        ambient_temperature=t.num("ambient_temperature_C", "°C") + KELVIN,
    )
    t.done()

    t = _tables(data, "contact")
    contact = Contact(
        sigma_beta_mu=t.num("sigma_beta_mu", "-"),
        sigma_over_beta=t.num("sigma_over_beta", "-"),
        boundary_friction=t.num("boundary_friction", "-"),
        f52=t.req("f52"),
        modulus=t.req("modulus"),
    )
    t.done()

    t = _tables(data, "boundary")
    boundary = Boundary(
        inter_ring_fraction=t.num("inter_ring_fraction", "-"),
        cavitation_pressure=t.num("cavitation_pressure_Pa", "Pa"),
    )
    t.done()

    t = _tables(data, "ring_pack")
    rings_raw = t.req("rings")
    t.done()
    if not isinstance(rings_raw, list) or not rings_raw:
        raise InputError(
            "ring_pack.rings must be a non-empty array of tables ([[ring_pack.rings]])"
        )
    pack = []
    for j, rr in enumerate(rings_raw):
        rt = _Table(rr, f"ring_pack.rings[{j}]")
        pack.append(
            PackRing(
                name=str(rt.req("name")),
                distance_from_crown=rt.num("distance_from_crown_mm", "mm", 1e-3),
                axial_height=rt.num("axial_height_mm", "mm", 1e-3),
            )
        )
        rt.done()
    names = [p.name for p in pack]
    if len(set(names)) != len(names):
        raise InputError(f"ring_pack.rings names must be unique (got {names})")
    dist = [p.distance_from_crown for p in pack]
    if dist != sorted(dist):
        raise InputError(
            "ring_pack.rings must be listed from the crown down (increasing distance_from_crown_mm)"
        )

    t = _Table(data.get("numerics", {}), "numerics")
    d = Numerics()
    bounds = t.opt("h_min_bounds_um", [d.h_min_lower * 1e6, d.h_min_upper * 1e6])
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise InputError(f"numerics.h_min_bounds_um = {bounds!r}; expected [lower, upper] in µm")
    numerics = Numerics(
        cavitation=t.opt("cavitation", d.cavitation),
        nodes=t.opt("nodes", d.nodes),
        step_deg=t.opt("step_deg", d.step_deg),
        warmup_cycles=t.opt("warmup_cycles", d.warmup_cycles),
        tol_pressure=t.opt("tol_pressure", d.tol_pressure),
        tol_film=t.opt("tol_film", d.tol_film),
        tol_force=t.opt("tol_force", d.tol_force),
        max_newton=t.opt("max_newton", d.max_newton),
        max_balance=t.opt("max_balance", d.max_balance),
        h_min_lower=_num("numerics.h_min_bounds_um", bounds[0], "µm") * 1e-6,
        h_min_upper=_num("numerics.h_min_bounds_um", bounds[1], "µm") * 1e-6,
        initial_h=t.num("initial_h_um", "µm", 1e-6, default=d.initial_h * 1e6),
    )
    t.done()

    t = _Table(data.get("output", {}), "output")
    angles = t.opt("field_angles_deg", list(Output().field_angles_deg))
    if not isinstance(angles, list):
        raise InputError(
            f"output.field_angles_deg = {angles!r}; expected a list of crank angles in °"
        )
    output = Output(tuple(_num("output.field_angles_deg", a, "°CA") for a in angles))
    t.done()

    liner_dynamics = _liner_dynamics(data) if "liner_dynamics" in data else None

    return Case(
        name,
        engine,
        pressure,
        ring,
        liner,
        oil,
        contact,
        boundary,
        tuple(pack),
        numerics,
        output,
        liner_dynamics,
        text,
        base_dir,
    )


def _number_list(t: _Table, key: str, unit: str, scale: float = 1.0) -> tuple[float, ...]:
    v = t.req(key)
    if not isinstance(v, list):
        raise InputError(f"{t.name}.{key} = {v!r}; expected a list of numbers in {unit}")
    return tuple(_num(f"{t.name}.{key}", x, unit) * scale for x in v)


def _int_list(t: _Table, key: str) -> tuple[int, ...]:
    v = t.req(key)
    if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool)
                                          for x in v):
        raise InputError(f"{t.name}.{key} = {v!r}; expected a list of integers")
    return tuple(v)


def _liner_dynamics(data: dict[str, Any]) -> LinerDynamics:
    t = _Table(data["liner_dynamics"], "liner_dynamics")
    masses: tuple[float, ...] = ()
    if "modal_masses_kg" in t.data:
        masses = _number_list(t, "modal_masses_kg", "kg")
    fe = t.opt("fe_file", "")
    if not isinstance(fe, str):
        raise InputError(f"liner_dynamics.fe_file = {fe!r}; expected a path")
    ld = LinerDynamics(
        length=t.num("length_mm", "mm", 1e-3),
        wall=t.num("wall_mm", "mm", 1e-3),
        density=t.num("density_kgm3", "kg/m³"),
        crown_below_top=t.num("crown_below_top_mm", "mm", 1e-3),
        skirt_below_crown=t.num("skirt_below_crown_mm", "mm", 1e-3),
        piston_mass=t.num("piston_mass_kg", "kg"),
        impact_duration=t.num("impact_duration_ms", "ms", 1e-3),
        frequencies=_number_list(t, "mode_frequencies_Hz", "Hz"),
        orders=_int_list(t, "mode_orders"),
        axial=_int_list(t, "mode_axial"),
        damping=_number_list(t, "damping_ratios", "-"),
        deformation_scale=t.num("deformation_scale", "-"),
        modal_masses=masses,
        strips=t.opt("strips", 64),
        fine_step_deg=t.opt("fine_step_deg", 0.02),
        cycles=t.opt("cycles", 4),
        fe_file=fe,
    )
    t.done()
    return ld


def load_case(source: str | Path | dict[str, Any] | Case) -> Case:
    """Load and validate a case from a TOML file, a dict of the same structure, or a Case.

    Raises
    ------
    InputError
        Missing or unknown keys, values out of range (the message names key, value, unit and the
        expected range), or a file that is not valid TOML.
    """
    if isinstance(source, Case):
        return source
    if isinstance(source, dict):
        from aetool.lubrication.tomlwrite import dumps

        return _build(source, dumps(source), ".")
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read case file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    try:
        return _build(data, text, str(path.resolve().parent))
    except InputError as exc:
        raise InputError(f"{path.name}: {exc}") from None


__all__ = ["Case", "check_step_deg", "load_case"]
