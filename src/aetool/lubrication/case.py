"""Simulation case files (TOML) loaded into frozen, validated dataclasses.

Units are in the key names (``bore_mm``, ``elastic_pressure_MPa``); the dataclasses hold SI
values. Each table's keys are declared once (:class:`aetool.config.Key`: name with unit, range,
default): the same declaration reads the file and checks a dataclass built in Python, and a bad
value raises :class:`InputError` naming the file, the table and key, the value and the expected
range with its unit. Unknown keys are errors too (with the closest known key), so that a typo
cannot silently fall back to a default. The ``[numerics]`` and ``[output]`` tables are optional
(defaults below); ``[liner_dynamics]`` is needed by the improved models; everything else is
required.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from aetool.config import (
    OMIT,
    REQUIRED,
    Checked,
    Document,
    Key,
    Table,
    check_keys,
    parse_toml,
    read_text,
    setting_error,
)
from aetool.errors import InputError

KELVIN = 273.15


def _pos(name: str, **kw: Any) -> Key:
    """A number key that must be > 0."""
    return Key(name, "number", lo=0.0, lo_open=True, **kw)


def _in(name: str, lo: float, hi: float, **kw: Any) -> Key:
    """A number key in ``[lo, hi]`` (``lo_open``/``hi_open`` to refuse a bound)."""
    return Key(name, "number", lo=lo, hi=hi, **kw)


# --------------------------------------------------------------------------------------------
# the keys of each table (ranges in the unit of the key's name)

#: the engine's geometry and speed, the same in a case file and a channel map's ``[engine]``
ENGINE_GEOMETRY_KEYS = (
    _pos("bore_mm"),
    _pos("stroke_mm"),
    _pos("conrod_mm"),
    _in("compression_ratio", 1.0, 40.0, lo_open=True),
    _in("rpm", 0.0, 20000.0, lo_open=True),
)
ENGINE_KEYS = (
    *ENGINE_GEOMETRY_KEYS,
    _in("torque_Nm", 0.0, 1e5, attr="torque"),
    _pos("reciprocating_mass_kg", attr="reciprocating_mass"),
    _in("piston_clearance_mm", 0.0, 10.0),
)
#: informative keys of ``[engine]``, read and not used (see the case files' comment)
ENGINE_INFO_KEYS = (Key("displacement_L", "number", OMIT, lo=0.0, lo_open=True),)
RING_KEYS = (
    Key("name", "string", "top"),
    _pos("axial_height_mm"),
    _pos("radial_thickness_mm"),
    Key("profile", "string", choices=("parabolic", "table")),
    _pos("elastic_pressure_MPa"),
    _pos("roughness_um"),
    _pos("youngs_modulus_GPa"),
    _in("poisson_ratio", 0.0, 0.5, hi_open=True),
    _in("back_pressure_fraction", 0.0, 1.0),
)
#: the face profile's keys (the film module checks their values against the ring face)
RING_PARABOLIC_KEYS = (Key("crown_height_um", attr="crown"), Key("crown_offset_mm"))
RING_TABLE_KEYS = (
    Key("profile_x_mm", "numbers", attr="profile_x"),
    Key("profile_h_um", "numbers", attr="profile_h"),
)
PACK_RING_KEYS = (
    Key("name", "string"),
    _pos("distance_from_crown_mm"),
    _pos("axial_height_mm"),
)
LINER_DYNAMICS_KEYS = (
    _pos("length_mm"),
    _pos("wall_mm"),
    _in("density_kgm3", 500.0, 25000.0, attr="density"),
    _in("crown_below_top_mm", 0.0, 1e3),
    _pos("skirt_below_crown_mm"),
    _pos("piston_mass_kg", attr="piston_mass"),
    _in("impact_duration_ms", 0.0, 50.0, lo_open=True),
    Key("mode_frequencies_Hz", "numbers", lo=0.0, lo_open=True, attr="frequencies"),
    Key("mode_orders", "integers", lo=0, hi=20, attr="orders"),
    Key("mode_axial", "integers", lo=1, hi=4, attr="axial"),
    Key("damping_ratios", "numbers", lo=0.0, hi=1.0, lo_open=True, hi_open=True, attr="damping"),
    _in("deformation_scale", 0.0, 1.0),
    Key("modal_masses_kg", "numbers", (), lo=0.0, lo_open=True, attr="modal_masses"),
    Key("strips", "integer", 64, lo=2, hi=1024, expected="an even whole number in [2, 1024]"),
    Key("fine_step_deg", "number", 0.02),
    Key("cycles", "integer", 4, lo=1, hi=50),
    Key("fe_file", "string", "", expected="a path"),
)
NUMERICS_KEYS = (
    Key("cavitation", "string", "jfo", choices=("jfo", "reynolds")),
    Key("nodes", "integer", 201, lo=11, hi=100001),
    Key("step_deg", "number", 0.5),
    Key("warmup_cycles", "integer", 1, lo=0, hi=20),
    _in("tol_pressure", 0.0, 1e-2, lo_open=True, default=1e-9),
    _in("tol_film", 0.0, 1e-2, lo_open=True, default=1e-9),
    _in("tol_force", 0.0, 1e-2, lo_open=True, default=1e-7),
    Key("max_newton", "integer", 60, lo=2, hi=10000),
    Key("max_balance", "integer", 60, lo=2, hi=10000),
    _pos("initial_h_um", default=2.0, attr="initial_h"),
)
#: ``h_min_bounds_um = [lower, upper]`` of ``[numerics]``: the bracket of the minimum film
H_MIN_BOUNDS_KEY = Key("h_min_bounds_um", "numbers", [1e-3, 200.0], lo=0.0, lo_open=True)
OUTPUT_KEYS = (
    Key(
        "field_angles_deg",
        "numbers",
        [0.0, 90.0, 180.0, 270.0, 360.0, 370.0, 380.0, 450.0, 540.0, 630.0],
        lo=0.0,
        hi=720.0,
        hi_open=True,
    ),
)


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
        check_keys(self, "engine", ENGINE_KEYS)
        if not self.conrod > self.stroke / 2:
            raise setting_error(
                "",
                "engine",
                "conrod_mm",
                _mm(self.conrod),
                f"expected > crank radius {_mm(self.stroke / 2):g} mm",
            )

    @property
    def crank_radius(self) -> float:
        """Crank radius, half the stroke, m."""
        return self.stroke / 2.0


@dataclass(frozen=True)
class Pressure:
    """Cylinder pressure source: the built-in model (calibrated to ``peak``) or a trace file.

    Pressures are absolute, Pa; angles °CA; the ignition delay s.
    """

    source: str = field(
        metadata={"key": Key("source", "string", choices=("model", "trace")), "for": "all"}
    )
    ambient: float = field(metadata={"key": _pos("ambient_bar"), "for": "all"})
    peak: float = field(
        default=math.nan, metadata={"key": _in("peak_bar", 1.0, 400.0, lo_open=True)}
    )
    intake: float = field(default=math.nan, metadata={"key": _pos("intake_bar")})
    exhaust: float = field(default=math.nan, metadata={"key": _pos("exhaust_bar")})
    soi_deg_btdc: float = field(
        default=math.nan, metadata={"key": _in("soi_deg_btdc", -20.0, 60.0, unit="deg")}
    )
    ignition_delay: float = field(
        default=math.nan, metadata={"key": _in("ignition_delay_ms", 0.0, 10.0)}
    )
    duration_deg: float = field(default=math.nan, metadata={"key": _in("duration_deg", 1.0, 180.0)})
    wiebe_a: float = field(default=math.nan, metadata={"key": _pos("wiebe_a")})
    wiebe_m: float = field(
        default=math.nan, metadata={"key": _in("wiebe_m", -0.9, 10.0, lo_open=True, unit="-")}
    )
    n_compression: float = field(
        default=math.nan, metadata={"key": _in("n_compression", 1.0, 1.67, lo_open=True)}
    )
    n_expansion: float = field(
        default=math.nan, metadata={"key": _in("n_expansion", 1.0, 1.67, lo_open=True)}
    )
    ivc_deg: float = field(default=math.nan, metadata={"key": _in("ivc_deg", 180.0, 300.0)})
    evo_deg: float = field(default=math.nan, metadata={"key": _in("evo_deg", 400.0, 540.0)})
    file: str = field(
        default="",
        metadata={"key": Key("file", "string", expected="a path to a CSV trace"), "for": "trace"},
    )

    @classmethod
    def keys_for(cls, source: str) -> tuple[Key, ...]:
        """The keys of a pressure source.

        Parameters
        ----------
        source : str
            ``"all"`` (the keys every source has: ``source``, ``ambient_bar``), ``"model"`` or
            ``"trace"``.

        Returns
        -------
        tuple of Key
            Their declarations, in field order.
        """
        return tuple(
            replace(f.metadata["key"], attr=f.name)
            for f in fields(cls)
            if f.metadata.get("for", "model") == source
        )

    def __post_init__(self) -> None:
        check_keys(self, "pressure", self.keys_for("all"))
        if self.source == "trace":
            if not self.file:
                raise InputError(
                    "[pressure] file is missing; expected a CSV trace path when source = 'trace'"
                )
            return
        check_keys(self, "pressure", self.keys_for("model"))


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
        check_keys(self, "ring", RING_KEYS)
        if self.profile == "parabolic":
            # the film check (crown > 0, offset on the face) lives with the profile itself
            from aetool.lubrication.film import parabolic_profile

            check_keys(self, "ring", RING_PARABOLIC_KEYS)
            parabolic_profile([0.0], self.axial_height, self.crown, self.crown_offset)
        else:
            from aetool.lubrication.film import table_profile

            table_profile([0.0], self.profile_x, self.profile_h, self.axial_height)

    def face_profile(self, x: Any) -> Any:
        """Profile height above the lowest point at x (m).

        Parameters
        ----------
        x : array_like
            Axial positions across the ring face from its lower edge, m.

        Returns
        -------
        ndarray
            Profile height above the lowest point of the face, m.
        """
        from aetool.lubrication.film import parabolic_profile, table_profile

        if self.profile == "parabolic":
            return parabolic_profile(x, self.axial_height, self.crown, self.crown_offset)
        return table_profile(x, self.profile_x, self.profile_h, self.axial_height)


@dataclass(frozen=True)
class Liner(Checked, table="liner"):
    """Liner surface and temperature. Roughness m, modulus Pa, temperatures K."""

    roughness: float = field(metadata={"key": _pos("roughness_um")})
    youngs_modulus: float = field(metadata={"key": _pos("youngs_modulus_GPa")})
    poisson_ratio: float = field(metadata={"key": _in("poisson_ratio", 0.0, 0.5, hi_open=True)})
    temperature_tdc: float = field(metadata={"key": _in("temperature_tdc_C", -30.0, 350.0)})
    temperature_bdc: float = field(metadata={"key": _in("temperature_bdc_C", -30.0, 350.0)})


@dataclass(frozen=True)
class Oil(Checked, table="oil"):
    """Lubricant. Viscosity Pa·s at ``viscosity_temperature`` (K), density kg/m³."""

    viscosity: float = field(metadata={"key": _pos("viscosity_Pas")})
    viscosity_temperature: float = field(
        metadata={"key": _in("viscosity_temperature_C", -30.0, 300.0)}
    )
    density: float = field(metadata={"key": _pos("density_kgm3")})
    roelands_Z: float = field(metadata={"key": _in("roelands_Z", 0.0, 2.0, lo_open=True)})
    roelands_S: float = field(metadata={"key": _in("roelands_S", 0.0, 5.0, lo_open=True)})
    ambient_temperature: float = field(metadata={"key": _in("ambient_temperature_C", -50.0, 100.0)})


@dataclass(frozen=True)
class Contact(Checked, table="contact"):
    """Greenwood–Tripp and boundary friction parameters (dimensionless)."""

    sigma_beta_mu: float = field(metadata={"key": _pos("sigma_beta_mu")})
    sigma_over_beta: float = field(metadata={"key": _pos("sigma_over_beta")})
    boundary_friction: float = field(metadata={"key": _in("boundary_friction", 0.0, 1.0)})
    f52: str = field(metadata={"key": Key("f52", "string", choices=("exact", "fit"))})
    modulus: str = field(metadata={"key": Key("modulus", "string", choices=("1/E", "2/E"))})


@dataclass(frozen=True)
class Boundary(Checked, table="boundary"):
    """Edge pressures: inter-ring gauge pressure = fraction × cylinder gauge pressure; cavitation
    pressure (gauge, Pa)."""

    inter_ring_fraction: float = field(metadata={"key": _in("inter_ring_fraction", 0.0, 1.0)})
    cavitation_pressure: float = field(
        metadata={"key": _in("cavitation_pressure_Pa", -101325.0, 1e6)}
    )


@dataclass(frozen=True)
class PackRing:
    """One ring of the pack: distance from the crown to the ring's axial centre line (m)."""

    name: str
    distance_from_crown: float
    axial_height: float

    def __post_init__(self) -> None:
        check_keys(self, f"ring_pack.rings[{self.name}]", PACK_RING_KEYS)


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
        check_keys(self, t, LINER_DYNAMICS_KEYS)
        n = len(self.frequencies)
        if n == 0:
            raise setting_error("", t, "mode_frequencies_Hz", [], "expected at least one mode")
        for key, seq in (
            ("mode_orders", self.orders),
            ("mode_axial", self.axial),
            ("damping_ratios", self.damping),
        ):
            if len(seq) != n:
                raise setting_error(
                    "", t, key, list(seq), f"{len(seq)} values; expected one per mode ({n})"
                )
        if self.modal_masses and len(self.modal_masses) != n:
            raise setting_error(
                "",
                t,
                "modal_masses_kg",
                list(self.modal_masses),
                f"{len(self.modal_masses)} values; expected one per mode ({n})",
            )
        if self.strips % 2:
            raise setting_error(
                "", t, "strips", self.strips, "expected an even whole number in [2, 1024]"
            )
        check_step_deg(self.fine_step_deg, "fine_step_deg", t)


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
        check_keys(self, "numerics", NUMERICS_KEYS)
        check_step_deg(self.step_deg, "step_deg", "numerics")
        bounds = [_um(self.h_min_lower), _um(self.h_min_upper)]
        if not 0 < self.h_min_lower < self.h_min_upper:
            raise setting_error(
                "",
                "numerics",
                "h_min_bounds_um",
                bounds,
                "expected [lower, upper] µm with 0 < lower < upper",
            )
        if not self.h_min_lower <= self.initial_h <= self.h_min_upper:
            raise setting_error(
                "",
                "numerics",
                "initial_h_um",
                _um(self.initial_h),
                f"expected a value in [{bounds[0]:g}, {bounds[1]:g}] µm (h_min_bounds_um)",
            )


def _mm(x_m: float) -> float:
    return float(f"{x_m * 1e3:.12g}")


def _um(x_m: float) -> float:
    return float(f"{x_m * 1e6:.12g}")


def check_step_deg(step: Any, key: str = "step_deg", table: str = "") -> float:
    """A crank step that divides 720° into a whole number of steps (and is ≤ 10°).

    Parameters
    ----------
    step : Any
        The step as given, deg.
    key : str
        Its name for the message (``step_deg``, ``--step-deg``).
    table : str
        Its table (``numerics``); empty for an option.

    Returns
    -------
    float
        The step, deg.

    Raises
    ------
    InputError
        ``[numerics] step_deg = 0.7: expected … dividing 720°``, or ``--step-deg = 0.7: …``.
    """
    spec = Key(key, "number", lo=0.0, hi=10.0, lo_open=True, unit="deg")
    try:
        v = float(spec.check(step))
    except ValueError as exc:
        why = str(exc)
    else:
        n = 720.0 / v
        if abs(n - round(n)) <= 1e-9 * n:
            return v
        why = "does not divide 720°; expected 720/step to be a whole number"
    if table:
        raise setting_error("", table, key, step, why)
    raise InputError(f"{key} = {step!r} deg: {why}")


@dataclass(frozen=True)
class Output(Checked, table="output", keys=OUTPUT_KEYS):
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
        """A copy with some numerical settings changed (validated).

        Parameters
        ----------
        **changes
            :class:`Numerics` fields to change (SI, e.g. ``step_deg=0.25``).

        Returns
        -------
        Case
            The copy (its numerics checked).
        """
        return replace(self, numerics=replace(self.numerics, **changes))

    def to_dict(self) -> dict[str, Any]:
        """The case as nested dicts (SI values), without its TOML text.

        Returns
        -------
        dict
            Every table's fields.
        """
        return {k: v for k, v in asdict(self).items() if k not in ("text",)}


# --------------------------------------------------------------------------------------------
# TOML → dataclasses

#: the tables of a case file
TABLES = (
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
)


def _file(keys: tuple[Key, ...]) -> tuple[Key, ...]:
    """The keys as a file gives them: a key with a default may be left out, and the
    dataclass's own default then applies."""
    return tuple(k if k.default is REQUIRED else replace(k, default=OMIT) for k in keys)


def _pressure(t: Table) -> Pressure:
    common = Pressure.keys_for("all")
    source = t.get(common[0])
    return t.build(Pressure, common[1:] + Pressure.keys_for(source), source=source)


def _ring(t: Table) -> Ring:
    profile = t.get(RING_KEYS[3])
    keys = tuple(k for k in RING_KEYS if k.name != "profile")
    return t.build(
        Ring,
        keys + (RING_PARABOLIC_KEYS if profile == "parabolic" else RING_TABLE_KEYS),
        profile=profile,
    )


def _numerics(t: Table) -> Numerics:
    more = {}
    bounds = t.get(_default(H_MIN_BOUNDS_KEY, OMIT))
    if bounds is not OMIT:
        if len(bounds) != 2:
            raise t.error(
                "h_min_bounds_um", list(t.raw("h_min_bounds_um")), "expected [lower, upper] in µm"
            )
        more = {"h_min_lower": bounds[0], "h_min_upper": bounds[1]}
    return t.build(Numerics, _file(NUMERICS_KEYS), **more)


def _default(key: Key, default: Any) -> Key:
    return replace(key, default=default)


def _ring_pack(t: Table) -> tuple[PackRing, ...]:
    pack = tuple(r.build(PackRing, PACK_RING_KEYS) for r in t.tables("rings"))
    t.done()
    names = [p.name for p in pack]
    if len(set(names)) != len(names):
        raise t.error("rings", names, "expected unique ring names")
    dist = [p.distance_from_crown for p in pack]
    if dist != sorted(dist):
        raise t.error(
            "rings",
            names,
            "expected the rings from the crown down (increasing distance_from_crown_mm)",
        )
    return pack


def _build(doc: Document, text: str, base_dir: str) -> Case:
    doc.done()
    c = doc.table("case", {})
    name = str(c.get(Key("name", "string", "case")))
    c.get(Key("description", "string", ""))
    c.done()
    engine_t = doc.table("engine")
    engine_t.read(ENGINE_INFO_KEYS)  # informative only
    engine = engine_t.build(Engine, ENGINE_KEYS)
    liner_dynamics = None
    if "liner_dynamics" in doc.data:
        liner_dynamics = doc.table("liner_dynamics").build(
            LinerDynamics, _file(LINER_DYNAMICS_KEYS)
        )
    return Case(
        name,
        engine,
        _pressure(doc.table("pressure")),
        _ring(doc.table("ring")),
        doc.table("liner").build(Liner, Liner.keys()),
        doc.table("oil").build(Oil, Oil.keys()),
        doc.table("contact").build(Contact, Contact.keys()),
        doc.table("boundary").build(Boundary, Boundary.keys()),
        _ring_pack(doc.table("ring_pack")),
        _numerics(doc.table("numerics", {})),
        doc.table("output", {}).build(Output, _file(OUTPUT_KEYS)),
        liner_dynamics,
        text,
        base_dir,
    )


def load_case(source: str | Path | dict[str, Any] | Case) -> Case:
    """Load and validate a case from a TOML file, a dict of the same structure, or a Case.

    Parameters
    ----------
    source : str, Path, dict or Case
        A case file (``simulations/*.toml``), its content as a dict, or a case (returned as
        it is).

    Returns
    -------
    Case
        The case, SI values inside; ``text`` holds the TOML.

    Raises
    ------
    InputError
        Missing or unknown tables or keys, values out of range (the message names the file,
        the table and key, the value and the expected range with unit), or a file that is not
        valid TOML.
    """
    if isinstance(source, Case):
        return source
    if isinstance(source, dict):
        from aetool.lubrication.tomlwrite import dumps

        return _build(Document(source, "case", TABLES), dumps(source), ".")
    path = Path(source)
    text = read_text(path, "case file")
    return _build(
        Document(parse_toml(text, str(path)), str(path), TABLES), text, str(path.resolve().parent)
    )


__all__ = ["Case", "check_step_deg", "load_case"]
