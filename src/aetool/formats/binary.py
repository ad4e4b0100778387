"""Raw binary recordings described by a TOML descriptor.

Raw binary has no magic number and no header of its own, so everything about the layout comes
from a descriptor: a TOML file beside the recording (``rec.bin.toml`` or ``rec.toml`` for
``rec.bin``) or the channel map's ``[binary]`` table (``options["binary"]``), which wins when
both exist. Descriptor keys::

    dtype        = "int16"        # int8 int16 int32 int64 uint8 uint16 uint32 float32 float64
    byte_order   = "little"       # or "big" (default "little")
    layout       = "interleaved"  # sample-major: c0 c1 c2 c0 c1 c2 ...; or "blocked": all of
                                  # channel 0, then all of channel 1, ... (default "interleaved")
    channels     = 4              # channel count
    header_bytes = 0              # bytes to skip at the start of the file (default 0)
    fs_hz        = 2_000_000.0    # sample rate, Hz
    names        = ["AE", "Encoder", "TDC", "Pressure"]   # optional, one per channel
    units        = ["V", "V", "V", "bar"]                 # optional
    scales       = [3.05e-4, 1.0, 1.0, 0.01]              # optional: physical = raw*scale+offset
    offsets      = [0.0, 0.0, 0.0, 0.0]                   # optional
    start_time   = "2024-05-01T10:00:00"                  # optional, ISO 8601

Samples are read in bounded blocks with plain reads (``numpy.fromfile`` at an offset; a memory
map held for a whole pass would count the file in the process's resident memory); the file size
must be exactly ``header_bytes + n * channels * itemsize``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import MAX_CHANNELS, FormatReader, Signal, SourceChannel, SourceHeader

DTYPES = ("int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "float32", "float64")
BYTE_ORDERS: dict[str, Literal["<", ">"]] = {"little": "<", "big": ">"}
LAYOUTS = ("interleaved", "blocked")
KEYS = (
    "dtype",
    "byte_order",
    "layout",
    "channels",
    "header_bytes",
    "fs_hz",
    "names",
    "units",
    "scales",
    "offsets",
    "start_time",
)
REQUIRED = ("dtype", "channels", "fs_hz")
#: bytes read per block when streaming; 8 MiB rather than 32: ingest reads ahead on a thread,
#: and smaller blocks let that overlap the writes sooner and more evenly (200 MB of 4 × int16:
#: 0.24 s against 0.29 s). All channels of a block are read together.
BLOCK_BYTES = 8 << 20


def descriptor_paths(path: Path) -> list[Path]:
    """Where a descriptor for ``path`` may live, in the order they are tried.

    Parameters
    ----------
    path : Path
        The raw data file (``rec.bin``), whose descriptor is sought.

    Returns
    -------
    list of Path
        ``<file>.toml`` (``rec.bin.toml``), then ``<stem>.toml`` (``rec.toml``).
    """
    return [path.with_name(path.name + ".toml"), path.with_suffix(".toml")]


def find_descriptor(path: Path) -> Path | None:
    """The descriptor file beside ``path``, if there is one.

    Parameters
    ----------
    path : Path
        The raw data file.

    Returns
    -------
    Path or None
        The first of :func:`descriptor_paths` that exists (never ``path`` itself).
    """
    for candidate in descriptor_paths(path):
        if candidate != path and candidate.is_file():
            return candidate
    return None


def _load_toml(where: str, path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{where}: cannot read descriptor {path} ({exc})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(f"{where}: descriptor {path} is not valid TOML ({exc})") from exc


def _int_key(where: str, table: Mapping[str, Any], key: str, default: int | None, lo: int) -> int:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise FormatError(
            f"{where}: descriptor key {key!r} = {value!r}: expected an integer ≥ {lo}"
        )
    return value


def _list_key(
    where: str, table: Mapping[str, Any], key: str, n: int, kind: type
) -> list[Any] | None:
    if key not in table:
        return None
    value = table[key]
    ok = isinstance(value, list) and len(value) == n
    if ok and kind is float:
        ok = all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    elif ok:
        ok = all(isinstance(v, str) for v in value)
    if not ok:
        what = "numbers" if kind is float else "strings"
        raise FormatError(
            f"{where}: descriptor key {key!r} = {value!r}: expected a list of {n} {what} (one per channel)"
        )
    return [kind(v) for v in value]


def parse_descriptor(path: Path, table: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Validate a descriptor table against ``path``'s size.

    Parameters
    ----------
    path : Path
        The raw data file (its size must match the layout exactly).
    table : mapping
        The descriptor keys (a TOML file or the channel map's ``[binary]`` table).
    source : str
        Where the table came from, named in messages.

    Returns
    -------
    dict
        The parsed layout: ``dtype`` (numpy, with byte order), ``layout``, ``channels``,
        ``header_bytes``, ``fs_hz`` [Hz], per-channel ``names``/``units``/``scales``/
        ``offsets``, ``start_time``, ``n_samples`` per channel and ``source``.

    Raises
    ------
    FormatError
        Naming the file and the key that is missing, unknown, or inconsistent with the file size.
    """
    where = f"{path} (descriptor {source})"
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise FormatError(
            f"{where}: unknown descriptor key {unknown[0]!r} (expected one of {', '.join(KEYS)})"
        )
    for key in REQUIRED:
        if key not in table:
            raise FormatError(
                f"{where}: descriptor key {key!r} missing (required: {', '.join(REQUIRED)})"
            )
    dtype_name = table["dtype"]
    if dtype_name not in DTYPES:
        raise FormatError(
            f"{where}: descriptor key 'dtype' = {dtype_name!r}: expected one of {', '.join(DTYPES)}"
        )
    order = table.get("byte_order", "little")
    if order not in BYTE_ORDERS:
        raise FormatError(
            f"{where}: descriptor key 'byte_order' = {order!r}: expected 'little' or 'big'"
        )
    layout = table.get("layout", "interleaved")
    if layout not in LAYOUTS:
        raise FormatError(
            f"{where}: descriptor key 'layout' = {layout!r}: expected 'interleaved' or 'blocked'"
        )
    n_channels = _int_key(where, table, "channels", None, 1)
    if n_channels > MAX_CHANNELS:
        raise FormatError(
            f"{where}: descriptor key 'channels' = {n_channels}: at most {MAX_CHANNELS} channels"
        )
    header_bytes = _int_key(where, table, "header_bytes", 0, 0)
    fs = table["fs_hz"]
    if isinstance(fs, bool) or not isinstance(fs, int | float) or not math.isfinite(fs) or fs <= 0:
        raise FormatError(
            f"{where}: descriptor key 'fs_hz' = {fs!r}: expected a sample rate > 0 Hz"
        )
    names = _list_key(where, table, "names", n_channels, str)
    if names is not None and len(set(names)) != len(names):
        raise FormatError(f"{where}: descriptor key 'names' = {names!r}: names must be unique")
    units = _list_key(where, table, "units", n_channels, str)
    scales = _list_key(where, table, "scales", n_channels, float)
    offsets = _list_key(where, table, "offsets", n_channels, float)
    start_time = None
    if "start_time" in table:
        raw = table["start_time"]
        if isinstance(raw, datetime):  # TOML has native datetimes
            start_time = raw
        else:
            try:
                start_time = datetime.fromisoformat(str(raw))
            except ValueError as exc:
                raise FormatError(
                    f"{where}: descriptor key 'start_time' = {raw!r}: expected an ISO 8601 date-time"
                ) from exc

    dtype = np.dtype(dtype_name).newbyteorder(BYTE_ORDERS[order])
    size = path.stat().st_size
    if header_bytes > size:
        raise FormatError(
            f"{where}: descriptor key 'header_bytes' = {header_bytes} is beyond the end of the "
            f"{size}-byte file"
        )
    frame = n_channels * dtype.itemsize
    data_bytes = size - header_bytes
    if data_bytes % frame:
        raise FormatError(
            f"{where}: file size {size} bytes minus header_bytes {header_bytes} = {data_bytes} bytes is "
            f"not a multiple of channels × itemsize = {n_channels} × {dtype.itemsize} = {frame} bytes "
            "(check keys 'channels', 'dtype' and 'header_bytes')"
        )
    n_samples = data_bytes // frame
    if n_samples == 0:
        raise FormatError(f"{where}: no samples after the {header_bytes}-byte header")
    return {
        "dtype": dtype,
        "layout": layout,
        "channels": n_channels,
        "header_bytes": header_bytes,
        "fs_hz": float(fs),
        "names": names or [str(i) for i in range(n_channels)],
        "units": units or [""] * n_channels,
        "scales": scales or [1.0] * n_channels,
        "offsets": offsets or [0.0] * n_channels,
        "start_time": start_time,
        "n_samples": n_samples,
        "source": source,
    }


@dataclass(frozen=True)
class _Layout:
    """Where the samples are: stored dtype (with byte order), ``"interleaved"`` or
    ``"blocked"``, channel count, bytes before the first sample, samples per channel."""

    dtype: np.dtype
    layout: str
    channels: int
    header_bytes: int
    n_samples: int


class BinaryReader(
    FormatReader,
    name="binary",
    extensions=(".bin", ".raw", ".dat"),
    description="raw binary samples with a TOML descriptor",
    writable=True,
    single_rate=True,
    reuses_buffer=True,
):
    """Raw binary samples (``.bin``, ``.raw``, ``.dat``) laid out as a TOML descriptor says."""

    def _probe(self, path: Path) -> bool:
        # a descriptor (a TOML file with ``dtype`` and ``channels``) sits beside it
        try:
            desc = find_descriptor(path)
            if desc is None:
                return False
            table = tomllib.loads(desc.read_text(encoding="utf-8"))
            return "dtype" in table and "channels" in table
        except Exception:  # a probe never raises
            return False

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        if not path.is_file():
            raise FormatError(f"{path}: no such file")
        table = options.get("binary")
        files = [str(path)]
        if table:
            source = "[binary] table of the channel map"
        else:
            desc = find_descriptor(path)
            if desc is None:
                tried = " or ".join(p.name for p in descriptor_paths(path))
                raise FormatError(
                    f"{path}: raw binary needs a descriptor: {tried} beside the file, or a [binary] "
                    "table in the channel map (keys: dtype, channels, fs_hz, ...)"
                )
            table = _load_toml(str(path), desc)
            source = desc.name
            files = [str(path), str(desc)]  # the descriptor is part of the source (sha256)
        layout = parse_descriptor(path, table, source)
        channels = tuple(
            SourceChannel(
                name=layout["names"][i],
                dtype=layout["dtype"].newbyteorder("=").name,
                n_samples=layout["n_samples"],
                fs_hz=layout["fs_hz"],
                unit=layout["units"][i],
                scale=layout["scales"][i],
                offset=layout["offsets"][i],
                index=i,
            )
            for i in range(layout["channels"])
        )
        attrs = {
            "byte_order": "big" if layout["dtype"].byteorder == ">" else "little",
            "layout": layout["layout"],
            "header_bytes": layout["header_bytes"],
            "descriptor": source,
            "files": files,
        }
        return self._source_header(
            path,
            channels,
            layout["start_time"],
            attrs,
            _Layout(
                layout["dtype"],
                layout["layout"],
                layout["channels"],
                layout["header_bytes"],
                layout["n_samples"],
            ),
        )

    def _open(self, header: SourceHeader) -> AbstractContextManager[base.Opened]:
        return base.opened(header, base.open_binary(header.path))

    def _interleaved(self, header: SourceHeader) -> bool:
        # a blocked file holds each channel contiguously: the per-channel loop reads it in order
        return bool(header.private.layout == "interleaved")

    def _read(
        self, state: base.Opened, channel: SourceChannel, start: int, stop: int
    ) -> np.ndarray:
        lay: _Layout = state.layout
        index = int(channel.index or 0)
        if lay.layout == "interleaved":
            offset = lay.header_bytes + start * lay.channels * lay.dtype.itemsize
            frames = base.read_block(
                state.handle, state.path, offset, lay.dtype, (stop - start) * lay.channels
            )
            return frames.reshape(-1, lay.channels)[:, index]
        offset = lay.header_bytes + (index * lay.n_samples + start) * lay.dtype.itemsize
        return base.read_block(state.handle, state.path, offset, lay.dtype, stop - start)

    def _frames(
        self, state: base.Opened, columns: Sequence[int], chunk_samples: int
    ) -> Iterator[tuple[int, Mapping[int, np.ndarray]]]:
        lay: _Layout = state.layout
        frame = lay.channels * lay.dtype.itemsize
        step = max(1, min(chunk_samples, BLOCK_BYTES // frame))
        buffer = np.empty(step * lay.channels, dtype=lay.dtype)  # reused for every block
        for start in range(0, lay.n_samples, step):
            count = (min(start + step, lay.n_samples) - start) * lay.channels
            block = base.read_block(
                state.handle,
                state.path,
                lay.header_bytes + start * frame,
                lay.dtype,
                count,
                out=buffer,
            )
            block = block.reshape(-1, lay.channels)
            yield start, {c: block[:, c] for c in columns}

    def write(
        self,
        path: Path,
        signals: Sequence[Signal],
        start_time: datetime | None = None,
        *,
        layout: str = "interleaved",
        byte_order: str = "little",
        header_bytes: int = 0,
    ) -> list[Path]:
        """Write ``signals`` as one raw file plus its descriptor ``<file>.toml``.

        Samples are stored in their common dtype (:func:`numpy.result_type` of the signals).

        Parameters
        ----------
        path : Path
            The data file; the descriptor goes to ``<path>.toml``.
        signals : sequence of Signal
            One rate [Hz] and one length for all; names, units and scaling go to the descriptor.
        start_time : datetime or None
            Written as the descriptor's ISO 8601 ``start_time``.
        layout : str
            ``"interleaved"`` (sample-major) or ``"blocked"`` (channel after channel).
        byte_order : str
            ``"little"`` or ``"big"``.
        header_bytes : int
            Zero bytes before the samples (to exercise readers of files with a vendor header).

        Returns
        -------
        list of Path
            The data file and the descriptor.
        """
        path = Path(path)
        if layout not in LAYOUTS:
            raise ValueError(f"binary: layout {layout!r}: expected 'interleaved' or 'blocked'")
        if byte_order not in BYTE_ORDERS:
            raise ValueError(f"binary: byte_order {byte_order!r}: expected 'little' or 'big'")
        n, _ = base.single_rate_shape("binary", signals)
        common = np.result_type(*[np.asarray(s.data).dtype for s in signals])
        if common.name not in DTYPES:
            raise ValueError(
                f"binary: dtype {common.name} cannot be stored (expected one of {', '.join(DTYPES)})"
            )
        disk = common.newbyteorder(BYTE_ORDERS[byte_order])
        step = max(1, BLOCK_BYTES // (len(signals) * disk.itemsize))
        with open(path, "wb") as fh:
            fh.write(b"\0" * header_bytes)
            if layout == "interleaved":
                for start in range(0, n, step):
                    block = np.empty((min(step, n - start), len(signals)), dtype=disk)
                    for j, s in enumerate(signals):
                        block[:, j] = s.data[start : start + step]
                    fh.write(block.tobytes())
            else:
                for s in signals:
                    for start in range(0, n, step):
                        fh.write(np.asarray(s.data[start : start + step], dtype=disk).tobytes())
        desc = path.with_name(path.name + ".toml")
        desc.write_text(
            _descriptor_toml(signals, common.name, byte_order, layout, header_bytes, start_time),
            encoding="utf-8",
        )
        return [path, desc]


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return (
            repr(value)
            if math.isfinite(value)
            else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
        )
    return str(value)


def _descriptor_toml(
    signals: Sequence[Signal],
    dtype: str,
    byte_order: str,
    layout: str,
    header_bytes: int,
    start_time: datetime | None,
) -> str:
    items: dict[str, Any] = {
        "dtype": dtype,
        "byte_order": byte_order,
        "layout": layout,
        "channels": len(signals),
        "header_bytes": header_bytes,
        "fs_hz": float(signals[0].fs_hz),
        "names": [s.name for s in signals],
        "units": [s.unit for s in signals],
        "scales": [float(s.scale) for s in signals],
        "offsets": [float(s.offset) for s in signals],
    }
    if start_time is not None:
        items["start_time"] = start_time.isoformat()
    lines = ["# raw binary descriptor (aetool): see acquisition_formats/binary.md"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in items.items()]
    return "\n".join(lines) + "\n"
