"""Channel maps (TOML): which channel of a recording plays which role.

The format is fixed in ``docs/files.md`` ("Channel maps") and ``acquisition_formats/CHANNEL_MAP.md``: ``[channels.<name>]`` tables (the table name is the
role for the standard roles, else a plain channel name), ``[time]``, ``[crank]``, ``[engine]``,
and, for raw binary files, ``[binary]``. Without a map every source channel is taken under its
own name, its role guessed from the name when the name makes it obvious.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aetool.errors import InputError
from aetool.formats.base import SourceChannel, SourceHeader

ROLES = ("ae", "encoder", "tdc", "cam", "speed", "pressure", "angle")

_ROLE_PATTERNS = {
    "ae": r"(^|[^a-z])(ae|acoustic)([^a-z]|$)",
    "encoder": r"encoder|crank_?wheel|teeth|tooth|^enc",
    "tdc": r"(^|[^a-z])tdc([^a-z]|$)",
    "cam": r"(^|[^a-z])cam([^a-z]|$)",
    "speed": r"speed|rpm",
    "pressure": r"press|cyl_?p|p_?cyl",
    "angle": r"crank_?angle|angle_?deg",
}


def guess_role(name: str) -> str:
    """The role a channel name makes obvious, else ``"other"``."""
    low = name.lower().rsplit("/", 1)[-1]
    for role, pattern in _ROLE_PATTERNS.items():
        if re.search(pattern, low):
            return role
    return "other"


@dataclass(frozen=True)
class ChannelSpec:
    """One ``[channels.<name>]`` table."""

    name: str
    role: str
    source: str | int
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    gain_dB: float | None = None  # preamplifier gain ahead of the recorder (AE sensors), dB


@dataclass(frozen=True)
class CrankSpec:
    """The ``[crank]`` table: wheel geometry and how phase is found
    (``acquisition_formats/CHANNEL_MAP.md``)."""

    teeth: int = 60
    missing: int = 2
    #: gaps per revolution: 1 (60-2, 36-1) or 2 (36-2-2 style)
    gaps: int = 1
    #: crank degrees from the reference edge to TDC; None: not given (0° with a warning)
    tdc_offset_deg: float | None = None
    edge: str = "rising"
    phase: str = "pressure"
    threshold: float | str = "auto"
    #: half-width of the Schmitt band as a fraction of the (local) swing; None: decoder default
    hysteresis: float | None = None
    #: pulses narrower than this are glitches, crank degrees; None: a fifth of the pitch
    min_pulse_deg: float | None = None
    #: crank angle (0–720°, combustion TDC at 360°) of the cam marker's rising edge, for
    #: phase = "cam"; None: the decoder's default (the edge lies in the revolution 0–360°)
    cam_angle_deg: float | None = None

    def __post_init__(self) -> None:
        for key in ("teeth", "missing", "gaps"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise InputError(f"[crank] {key} = {value!r}: expected a whole number")
        for key in ("tdc_offset_deg", "hysteresis", "min_pulse_deg", "cam_angle_deg"):
            value = getattr(self, key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                                      or not math.isfinite(value)):
                raise InputError(f"[crank] {key} = {value!r}: expected a finite number")
        if self.teeth < 2:
            raise InputError(f"[crank] teeth = {self.teeth}: needs at least 2 tooth positions")
        if not 0 <= self.missing < self.teeth:
            raise InputError(f"[crank] missing = {self.missing}: expected 0 ≤ missing < teeth")
        if self.edge not in ("rising", "falling"):
            raise InputError(f"[crank] edge = {self.edge!r}: expected 'rising' or 'falling'")
        if self.phase not in ("pressure", "cam", "none"):
            raise InputError(f"[crank] phase = {self.phase!r}: expected 'pressure', 'cam' or 'none'")
        if not (self.threshold == "auto" or (isinstance(self.threshold, int | float)
                                             and not isinstance(self.threshold, bool)
                                             and math.isfinite(self.threshold))):
            raise InputError(f"[crank] threshold = {self.threshold!r}: expected a number or 'auto'")
        if self.hysteresis is not None and not 0 < self.hysteresis < 0.5:
            raise InputError(f"[crank] hysteresis = {self.hysteresis!r}: expected 0 < h < 0.5 (fraction of the swing)")
        if self.min_pulse_deg is not None and not 0 <= self.min_pulse_deg < 180.0 / self.teeth:
            raise InputError(f"[crank] min_pulse_deg = {self.min_pulse_deg!r}: expected 0 ≤ width < half a pitch")
        if self.cam_angle_deg is not None and not 0 <= self.cam_angle_deg < 720:
            raise InputError(f"[crank] cam_angle_deg = {self.cam_angle_deg}: expected 0 ≤ angle < 720 deg")
        if self.gaps not in (1, 2):
            raise InputError(f"[crank] gaps = {self.gaps}: expected 1 or 2 gaps per revolution")


@dataclass(frozen=True)
class ChannelMap:
    """A parsed channel map; ``text`` is the TOML as given (stored with the recording)."""

    channels: tuple[ChannelSpec, ...] = ()
    time: Mapping[str, Any] = field(default_factory=dict)
    binary: Mapping[str, Any] = field(default_factory=dict)
    crank: CrankSpec = field(default_factory=CrankSpec)
    engine: Mapping[str, Any] = field(default_factory=dict)
    text: str = ""
    path: Path | None = None

    @property
    def reader_options(self) -> dict[str, Any]:
        """What a format reader needs from the map (text and raw formats only)."""
        options: dict[str, Any] = {}
        if self.time:
            options["time"] = dict(self.time)
        if self.binary:
            options["binary"] = dict(self.binary)
        return options

    @property
    def rpm(self) -> float | None:
        value = self.engine.get("rpm")
        return None if value is None else float(value)

    @property
    def torque_Nm(self) -> float | None:
        value = self.engine.get("torque_Nm")
        return None if value is None else float(value)


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where} {key} = {value!r}: expected a finite number")
    return float(value)


#: keys of a ``[channels.<name>]`` table
CHANNEL_KEYS = ("source", "role", "unit", "scale", "offset", "gain_dB")
#: keys of ``[engine]`` (operating point and geometry)
ENGINE_KEYS = ("rpm", "torque_Nm", "bore_mm", "stroke_mm", "conrod_mm", "compression_ratio")


def _check_engine(where: str, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{where} [engine]: expected a table")
    extra = sorted(set(table) - set(ENGINE_KEYS))
    if extra:
        raise InputError(f"{where} [engine]: unknown key {extra[0]!r} (expected {list(ENGINE_KEYS)})")
    for key, value in table.items():
        x = _number(where, f"[engine] {key}", value)
        if key == "torque_Nm":
            continue
        if x <= 0:
            unit = {"rpm": "rpm", "compression_ratio": ""}.get(key, "mm")
            raise InputError(f"{where} [engine] {key} = {value!r}: expected > 0 {unit}".rstrip())
    return dict(table)


def parse_channel_map(text: str, path: Path | None = None) -> ChannelMap:
    """Parse channel-map TOML text; :class:`InputError` names the key that is wrong."""
    where = str(path) if path else "channel map"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from exc
    known = {"channels", "time", "crank", "engine", "binary"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"{where}: unknown table [{unknown[0]}] (expected {sorted(known)})")
    specs = []
    channels = data.get("channels", {})
    if not isinstance(channels, dict):
        raise InputError(f"{where} channels = {channels!r}: expected tables [channels.<name>]")
    for name, table in channels.items():
        key = f"[channels.{name}]"
        if not name.strip():
            raise InputError(f'{where} [channels.""]: a channel needs a name')
        if not isinstance(table, dict):
            raise InputError(f"{where} {key}: expected a table")
        extra = sorted(set(table) - set(CHANNEL_KEYS))
        if extra:
            raise InputError(f"{where} {key}: unknown key {extra[0]!r} (expected {list(CHANNEL_KEYS)})")
        if "source" not in table:
            raise InputError(f"{where} {key}: missing key 'source'")
        source = table["source"]
        if not isinstance(source, str | int) or isinstance(source, bool) or (isinstance(source, int) and source < 0):
            raise InputError(f"{where} {key} source = {source!r}: expected a name or 0-based index")
        role = table.get("role", name if name in ROLES else "other")
        if role not in (*ROLES, "other"):
            raise InputError(f"{where} {key} role = {role!r}: expected one of {[*ROLES, 'other']}")
        unit = table.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise InputError(f"{where} {key} unit = {unit!r}: expected a unit name (\"V\", \"bar\")")
        scale = _number(where, f"{key} scale", table.get("scale", 1.0))
        if scale == 0:
            raise InputError(f"{where} {key} scale = 0: expected a non-zero factor (value = raw * scale + offset)")
        gain = None if "gain_dB" not in table else _number(where, f"{key} gain_dB", table["gain_dB"])
        if gain is not None and not -200.0 < gain < 200.0:
            raise InputError(f"{where} {key} gain_dB = {gain!r}: expected a finite gain in dB (-200 … 200)")
        specs.append(
            ChannelSpec(
                name=name,
                role=str(role),
                source=source,
                unit=unit,
                scale=scale,
                offset=_number(where, f"{key} offset", table.get("offset", 0.0)),
                gain_dB=gain,
            )
        )
    crank_table = data.get("crank", {})
    if not isinstance(crank_table, dict):
        raise InputError(f"{where} crank = {crank_table!r}: expected a table [crank]")
    allowed = set(CrankSpec.__dataclass_fields__)
    extra = sorted(set(crank_table) - allowed)
    if extra:
        raise InputError(f"{where} [crank]: unknown key {extra[0]!r} (expected {sorted(allowed)})")
    try:
        crank = CrankSpec(**crank_table)
    except InputError as exc:
        raise InputError(f"{where} {exc}") from exc
    time = data.get("time", {})
    if not isinstance(time, dict):
        raise InputError(f"{where} time = {time!r}: expected a table [time]")
    if "fs_hz" in time and _number(where, "[time] fs_hz", time["fs_hz"]) <= 0:
        raise InputError(f"{where} [time] fs_hz = {time['fs_hz']}: expected > 0 Hz")
    engine = _check_engine(where, data.get("engine", {}))
    binary = data.get("binary", {})
    if not isinstance(binary, dict):
        raise InputError(f"{where} binary = {binary!r}: expected a table [binary]")
    return ChannelMap(
        channels=tuple(specs),
        time=time,
        binary=binary,
        crank=crank,
        engine=engine,
        text=text,
        path=path,
    )


def gain_dB_of(channel_map_text: str, role: str = "ae") -> float | None:
    """The ``gain_dB`` of the first channel with ``role`` in a channel map's text, if given."""
    if not channel_map_text:
        return None
    try:
        cmap = parse_channel_map(channel_map_text)
    except InputError:
        return None
    for spec in cmap.channels:
        if spec.role == role and spec.gain_dB is not None:
            return spec.gain_dB
    return None


def load_channel_map(path: str | Path) -> ChannelMap:
    """Read and parse a channel-map file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read channel map ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: channel map is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    return parse_channel_map(text, path)


def beside(path: str | Path) -> Path | None:
    """The channel map that sits beside a recording (``<stem>.channels.toml``), if any.

    ``run.csv`` → ``run.channels.toml``; a multi-file recording (``run.pridb``) the same.
    """
    p = Path(path)
    stem = p.name[: -len(p.suffix)] if p.suffix else p.name
    candidate = p.with_name(f"{stem}.channels.toml")
    return candidate if candidate.is_file() else None


@dataclass(frozen=True)
class ResolvedChannel:
    """A source channel with the name, role and scaling it gets in the store."""

    source: SourceChannel
    name: str
    role: str
    unit: str
    scale: float
    offset: float


def _find(header: SourceHeader, source: str | int, key: str) -> SourceChannel:
    if isinstance(source, int):
        for ch in header.channels:
            if ch.index == source:
                return ch
        raise InputError(
            f"{header.path}: channel map {key} source = {source}: no channel at index {source} "
            f"(file has {len(header.channels)} channels)"
        )
    for ch in header.channels:
        if ch.name == source:
            return ch
    # TDMS/MDF names may be given without their group
    matches = [ch for ch in header.channels if ch.name.rsplit("/", 1)[-1] == source]
    if len(matches) == 1:
        return matches[0]
    names = ", ".join(ch.name for ch in header.channels)
    raise InputError(
        f"{header.path}: channel map {key} source = {source!r}: no such channel (file has: {names})"
    )


def resolve(header: SourceHeader, cmap: ChannelMap | None) -> list[ResolvedChannel]:
    """Match the map against the file's channels; every source channel not named by the map
    is kept too, under its own name with a guessed role (nothing is silently dropped)."""
    resolved: list[ResolvedChannel] = []
    used: set[str] = set()
    if cmap is not None:
        for spec in cmap.channels:
            src = _find(header, spec.source, f"[channels.{spec.name}]")
            if src.name in used:
                raise InputError(
                    f"{header.path}: channel map names source {src.name!r} twice ([channels.{spec.name}])"
                )
            used.add(src.name)
            resolved.append(
                ResolvedChannel(
                    source=src,
                    name=spec.name,
                    role=spec.role,
                    unit=spec.unit if spec.unit is not None else src.unit,
                    # the format's own scaling applies first, then the map's
                    scale=src.scale * spec.scale,
                    offset=src.offset * spec.scale + spec.offset,
                )
            )
    taken = {r.name for r in resolved}
    for src in header.channels:
        if src.name in used:
            continue
        name = sanitize_name(src.name)
        base, n = name, 1
        while name in taken:
            n += 1
            name = f"{base}_{n}"
        taken.add(name)
        role = str(src.attrs.get("role_hint") or guess_role(src.name))
        if cmap is not None and cmap.channels and role in {r.role for r in resolved}:
            role = "other"  # the map already assigned that role explicitly
        resolved.append(ResolvedChannel(src, name, role, src.unit, src.scale, src.offset))
    return resolved


def sanitize_name(name: str) -> str:
    """A store-safe channel name: HDF5 path separators and blanks replaced."""
    clean = re.sub(r"[/\\\s]+", "_", name.strip()).strip("_.")
    return clean or "channel"
