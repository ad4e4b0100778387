"""Channel maps (TOML): which channel of a recording plays which role.

The format is fixed in ``docs/files.md`` ("Channel maps") and ``acquisition_formats/CHANNEL_MAP.md``: ``[channels.<name>]`` tables (the table name is the
role for the standard roles, else a plain channel name), ``[time]``, ``[crank]``, ``[engine]``,
and, for raw binary files, ``[binary]``. Without a map every source channel is taken under its
own name, its role guessed from the name when the name makes it obvious.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from aetool.config import OMIT, Document, Key, Table, read_text
from aetool.errors import InputError
from aetool.formats.base import SourceChannel, SourceHeader
from aetool.lubrication.case import ENGINE_GEOMETRY_KEYS
from aetool.wheel import WHEEL_KEYS, Wheel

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
    """The role a channel name makes obvious, else ``"other"``.

    Parameters
    ----------
    name : str
        Source channel name (a TDMS/MDF group prefix is ignored).

    Returns
    -------
    str
        One of :data:`ROLES`, or ``"other"``.
    """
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
class ChannelMap:
    """A parsed channel map; ``text`` is the TOML as given (stored with the recording)."""

    channels: tuple[ChannelSpec, ...] = ()
    time: Mapping[str, Any] = field(default_factory=dict)
    binary: Mapping[str, Any] = field(default_factory=dict)
    crank: Wheel = field(default_factory=Wheel)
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
        """Engine speed of the operating point (``[engine] rpm``), rpm; ``None`` when not given."""
        value = self.engine.get("rpm")
        return None if value is None else float(value)

    @property
    def torque_Nm(self) -> float | None:
        """Brake torque of the operating point (``[engine] torque_Nm``), N·m; ``None`` when not given."""
        value = self.engine.get("torque_Nm")
        return None if value is None else float(value)


#: keys of a ``[channels.<name>]`` table (``source`` and ``role`` are read on their own)
CHANNEL_KEYS: tuple[Key, ...] = (
    Key("unit", "string", None),
    Key("scale", "number", 1.0),
    Key("offset", "number", 0.0),
    Key("gain_dB", "number", None, lo=-200.0, hi=200.0, hi_open=True, lo_open=True),
)
#: keys of ``[engine]`` (operating point and geometry), each optional, checked and kept as
#: given (in the units of their names: the combustion analysis reads them so). Geometry and
#: speed follow the case files' rule; the torque may be negative (a motored run).
ENGINE_KEYS: tuple[Key, ...] = (
    *(replace(k, default=OMIT) for k in ENGINE_GEOMETRY_KEYS),
    Key("torque_Nm", "number", OMIT),
)
#: keys of ``[time]`` that are checked here (the rest belong to the text and binary readers)
TIME_KEYS: tuple[Key, ...] = (Key("fs_hz", "number", OMIT, lo=0.0, lo_open=True),)


def _channel(table: Table, name: str) -> ChannelSpec:
    if not name.strip():
        raise InputError(f'{table.where}: [channels.""]: a channel needs a name')
    source = table.raw("source")
    if (
        not isinstance(source, str | int)
        or isinstance(source, bool)
        or (isinstance(source, int) and source < 0)
    ):
        raise table.error("source", source, "expected a name or 0-based index")
    role = table.raw("role", name if name in ROLES else "other")
    if role not in (*ROLES, "other"):
        raise table.error("role", role, f"expected one of {[*ROLES, 'other']}")
    values = table.read(CHANNEL_KEYS)
    if values["scale"] == 0:
        raise table.error(
            "scale", table.raw("scale"), "expected a non-zero factor (value = raw * scale + offset)"
        )
    table.done()
    return ChannelSpec(name=name, role=str(role), source=source, **values)


def parse_channel_map(text: str, path: Path | None = None) -> ChannelMap:
    """Parse channel-map TOML text.

    Parameters
    ----------
    text : str
        The map's TOML.
    path : Path or None
        The file it came from, for the messages and :attr:`ChannelMap.path`.

    Returns
    -------
    ChannelMap
        The map, ``text`` kept as given.

    Raises
    ------
    InputError
        One line naming the file, the table and key, and what is wrong.
    """
    where = str(path) if path else "channel map"
    doc = Document(text, where, ("channels", "time", "crank", "engine", "binary"))
    doc.done()
    channels = doc.raw("channels", {})
    if not isinstance(channels, dict):
        raise InputError(f"{where} channels = {channels!r}: expected tables [channels.<name>]")
    specs = [
        _channel(Table(table, f"channels.{name}", where), name) for name, table in channels.items()
    ]
    crank = doc.table("crank", {}).build(Wheel, WHEEL_KEYS)
    time = doc.table("time", {})
    time.read(TIME_KEYS)  # checked; the table is kept as given for the readers
    engine = doc.table("engine", {})
    engine.read(ENGINE_KEYS)
    engine.done()
    binary = doc.table("binary", {})
    return ChannelMap(
        channels=tuple(specs),
        time=dict(time.data),
        binary=dict(binary.data),
        crank=crank,
        engine=dict(engine.data),
        text=text,
        path=path,
    )


def gain_dB_of(channel_map_text: str, role: str = "ae") -> float | None:
    """The ``gain_dB`` of the first channel with ``role`` in a channel map's text, if given.

    Parameters
    ----------
    channel_map_text : str
        The map's TOML as stored with a recording (empty: none).
    role : str
        Channel role to look for.

    Returns
    -------
    float or None
        The preamplifier gain, dB; ``None`` when no such channel gives one or the text is not a valid map.
    """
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
    """Read and parse a channel-map file.

    Parameters
    ----------
    path : str or Path
        The ``.channels.toml`` file (UTF-8).

    Returns
    -------
    ChannelMap
        The parsed map.

    Raises
    ------
    InputError
        The file cannot be read, is not UTF-8 or not valid TOML, or a key is wrong.
    """
    path = Path(path)
    return parse_channel_map(read_text(path, "channel map"), path)


def beside(path: str | Path) -> Path | None:
    """The channel map that sits beside a recording (``<stem>.channels.toml``), if any.

    ``run.csv`` → ``run.channels.toml``; a multi-file recording (``run.pridb``) the same.

    Parameters
    ----------
    path : str or Path
        The recording's (first) file.

    Returns
    -------
    Path or None
        The map's path, ``None`` when there is no such file.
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
    is kept too, under its own name with a guessed role (nothing is silently dropped).

    Parameters
    ----------
    header : SourceHeader
        The file's channels as its reader lists them.
    cmap : ChannelMap or None
        The channel map; ``None``: every channel under its own name and guessed role.

    Returns
    -------
    list of ResolvedChannel
        The map's channels in its order, then the others in the file's order.
    """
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
    """A store-safe channel name: HDF5 path separators and blanks replaced.

    Parameters
    ----------
    name : str
        Source channel name.

    Returns
    -------
    str
        The name with ``/``, ``\\`` and blanks replaced by ``_`` (``"channel"`` if nothing is left).
    """
    clean = re.sub(r"[/\\\s]+", "_", name.strip()).strip("_.")
    return clean or "channel"
