"""ASAM MDF 3/4 files (INCA, CANape, Vector, DEWESoft exports) through asammdf.

Each channel group keeps its own time master: its channels share ``timebase = "group<i>"``,
``fs_hz = 1/median(diff(t))`` and ``t0_s = t[0]`` (MDF time stamps count from the header's
start time, which becomes the recording's ``start_time``, in UTC).

Conversions
    * identity and linear (``phys = a*raw + b``, also rational conversions that reduce to it)
      keep the raw integers, with ``a``/``b`` as ``scale``/``offset``;
    * other numeric conversions (algebraic formula, tables with/without interpolation,
      range → value, non-linear rational, polynomial, exp/log) are evaluated by asammdf and the
      channel holds the physical ``float64`` values (``attrs["mdf_conversion"] = "physical"``);
    * value → text tables (VTAB, VTABR, bit-field text) keep the raw integers and carry the
      table as JSON in ``attrs["value_table"]``;
    * text channels (strings, byte arrays, text → value/text conversions) are skipped and listed
      in the header attribute ``skipped_channels``.
Arrays
    Array (CA) channels are flattened: a channel ``M`` of shape ``(4, 2)`` per record becomes
    ``M[0][0]``, ``M[0][1]``, ... each an ordinary channel of the group.
Irregular time
    A group whose steps deviate from the median step by more than 1 % is still read at its median
    rate, never resampled: every channel of it gets ``attrs["time_jitter_max_s"]`` and
    ``attrs["warning"]``, and its time master is exposed as an extra channel ``time@group<i>``
    (float64 seconds), so the exact time stamps stay available.
"""

from __future__ import annotations

import json
import logging
import warnings
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, closing
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

_MAGICS = (b"MDF     ", b"UnFinMF ")
#: records per block when scanning a time master (8 MiB of float64)
_SCAN_RECORDS = 1 << 20
#: a group is "uniform" when every step is within this fraction of the median step
_JITTER_TOLERANCE = 0.01


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace").rstrip("\x00")
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    return "<conversion>"  # a nested (numeric) conversion in a value table


def _table(
    kind: str, conv: Any, keys: Mapping[str, str], n: int, text: Callable[[str], Any], **extra: Any
) -> str:
    """A value/range/bit → text table as the JSON of ``attrs["value_table"]``: for each
    ``field: block key`` of ``keys`` the ``n`` numbers ``conv[f"{key}_{i}"]`` (bit masks stay
    integers), the ``n`` texts ``text(f"text_{i}")`` (MDF 4 keeps them in the referenced
    blocks, MDF 3 in the conversion itself), then ``extra`` (the default text)."""
    table: dict[str, Any] = {"type": kind}
    for name, key in keys.items():
        cast = int if name == "masks" else float
        table[name] = [cast(conv[f"{key}_{i}"]) for i in range(n)]
    table["texts"] = [_text(text(f"text_{i}")) for i in range(n)]
    return json.dumps({**table, **extra})


_RANGES = {"lower": "lower", "upper": "upper"}


def _classify(conv: Any, version: str) -> tuple[str, float, float, str | None]:
    """``(mode, scale, offset, table_json)`` for one channel conversion.

    ``mode`` is ``"raw"`` (identity), ``"linear"``, ``"table"`` (value → text, raw kept),
    ``"text"`` (skip) or ``"physical"`` (evaluated by asammdf).
    """
    if conv is None:
        return "raw", 1.0, 0.0, None
    kind = int(conv.conversion_type)
    if version >= "4.00":
        from asammdf.blocks import v4_constants as c

        if kind == c.CONVERSION_TYPE_NON:
            return "raw", 1.0, 0.0, None
        if kind == c.CONVERSION_TYPE_LIN:
            return "linear", float(conv.a), float(conv.b), None
        if kind == c.CONVERSION_TYPE_RAT:
            p = [float(conv[f"P{i}"]) for i in range(1, 7)]
            if p[0] == 0 and p[3] == 0 and p[4] == 0 and p[5] != 0:
                return "linear", p[1] / p[5], p[2] / p[5], None
            return "physical", 1.0, 0.0, None
        refs = conv.referenced_blocks or {}
        n = int(getattr(conv, "val_param_nr", 0) or 0)
        default = _text(refs.get("default_addr"))
        if kind == c.CONVERSION_TYPE_TABX:
            return (
                "table",
                1.0,
                0.0,
                _table("value_to_text", conv, {"values": "val"}, n, refs.get, default=default),
            )
        if kind == c.CONVERSION_TYPE_RTABX:
            return (
                "table",
                1.0,
                0.0,
                _table("range_to_text", conv, _RANGES, n // 2, refs.get, default=default),
            )
        if kind == c.CONVERSION_TYPE_BITFIELD:
            return "table", 1.0, 0.0, _table("bitfield_text", conv, {"masks": "mask"}, n, refs.get)
        if kind in (c.CONVERSION_TYPE_TTAB, c.CONVERSION_TYPE_TRANS):
            return "text", 1.0, 0.0, None
        return "physical", 1.0, 0.0, None
    from asammdf.blocks import v2_v3_constants as c3

    if kind == c3.CONVERSION_TYPE_NONE:
        return "raw", 1.0, 0.0, None
    if kind == c3.CONVERSION_TYPE_LINEAR:
        return "linear", float(conv.a), float(conv.b), None  # asammdf: phys = raw*a + b
    if kind == c3.CONVERSION_TYPE_TABX:
        n = int(conv.ref_param_nr)
        return (
            "table",
            1.0,
            0.0,
            _table("value_to_text", conv, {"values": "param_val"}, n, conv.__getitem__, default=""),
        )
    if kind == c3.CONVERSION_TYPE_RTABX:
        refs = conv.referenced_blocks or {}
        n = int(conv.ref_param_nr) - 1
        default = _text(refs.get("default_addr"))
        return (
            "table",
            1.0,
            0.0,
            _table("range_to_text", conv, _RANGES, n, refs.get, default=default),
        )
    return "physical", 1.0, 0.0, None


def _group_timing(mdf: Any, gi: int, n: int) -> tuple[float, float, float, float, int]:
    """``(t0, step, jitter_max, dmin, records)`` of group ``gi``'s time master, read in blocks
    (``records``: how many time stamps the data really holds).

    The median step is the median of the per-block medians (exact up to one block of
    ``_SCAN_RECORDS`` records; for uniform sampling every block gives the same value).
    """
    medians, weights = [], []
    dmin, dmax = np.inf, -np.inf
    t0 = None
    last = None
    records = 0
    for offset in range(0, n, _SCAN_RECORDS):
        t = np.asarray(
            mdf.get_master(gi, record_offset=offset, record_count=_SCAN_RECORDS), dtype=np.float64
        )
        records += t.size
        if t.size < min(_SCAN_RECORDS, n - offset):
            break
        if t0 is None:
            t0 = float(t[0])
        d = np.diff(t if last is None else np.concatenate(([last], t)))
        last = t[-1]
        if d.size:
            medians.append(float(np.median(d)))
            weights.append(d.size)
            dmin, dmax = min(dmin, float(d.min())), max(dmax, float(d.max()))
    if t0 is None or not medians:
        return (t0 or 0.0), float("nan"), float("nan"), float("nan"), records
    step = float(np.median(medians)) if len(medians) > 1 else medians[0]
    jitter = max(dmax - step, step - dmin)
    return t0, step, jitter, dmin, records


def _check_layout(
    path: Path, label: str, group: Any, skip: set[str], shapes: Mapping[int, tuple[int, ...]]
) -> None:
    """Every fixed-length MDF 4 channel must lie inside its group's record.

    asammdf trusts the offsets and its C extension reads out of bounds (a segfault, not an
    exception) where a corrupt byte offset points past the record. ``skip``: array element
    channels that are read through their array; ``shapes``: the per-record shape of each array
    channel (by index), whose extent is its element size times the number of elements.
    """
    record = int(group.channel_group.samples_byte_nr)
    for ci, ch in enumerate(group.channels):
        if ch.name in skip or int(getattr(ch, "channel_type", 0)) in (
            1,
            3,
            6,
        ):  # VLSD, virtual: no record bytes
            continue
        bits = int(getattr(ch, "bit_offset", 0)) + int(ch.bit_count)
        if ci in shapes:
            bits = int(ch.bit_count) * int(np.prod(shapes[ci]))
        end = int(ch.byte_offset) + (bits + 7) // 8
        if end > record:
            raise FormatError(
                f"{path}: {label} channel {ch.name!r} lies outside its record (ends at byte "
                f"{end} of {record}): corrupt file"
            )


def _array_dims(group: Any) -> dict[int, tuple[int, ...]]:
    """Per-record shape of every array (CA) channel, by channel index, from its array block
    (no samples read: the layout is checked before asammdf reads anything)."""
    shapes: dict[int, tuple[int, ...]] = {}
    deps = getattr(group, "channel_dependencies", None) or []
    for ci, dep in enumerate(deps):
        blocks = [d for d in dep or [] if type(d).__name__ == "ChannelArrayBlock"]
        if blocks:
            ca = blocks[0]
            shapes[ci] = tuple(int(ca[f"dim_size_{i}"]) for i in range(int(ca.dims)))
    return shapes


def _array_shapes(
    mdf: Any, gi: int, group: Any, dims: Mapping[int, tuple[int, ...]], path: Path, label: str
) -> dict[int, tuple[int, ...]]:
    """The array shapes asammdf reads (one record each), which must be the declared ones."""
    shapes: dict[int, tuple[int, ...]] = {}
    for ci, declared in dims.items():
        first, _ = mdf.get(group=gi, index=ci, raw=True, samples_only=True, record_count=1)
        first = np.asarray(first)
        if first.dtype.names:
            first = first[first.dtype.names[0]]
        if first.ndim > 1:
            shapes[ci] = tuple(int(k) for k in first.shape[1:])
            if int(np.prod(shapes[ci])) != int(np.prod(declared)):
                raise FormatError(
                    f"{path}: {label} array channel {group.channels[ci].name!r} reads as "
                    f"{shapes[ci]} but declares {declared}: corrupt file"
                )
    return shapes


def _grid_deviation(mdf: Any, gi: int, n: int, t0: float, step: float) -> float:
    """Largest ``|t0 + i*step - t[i]|`` in seconds: how far the uniform grid strays from the
    recorded time stamps (clock drift adds up even where every single step is regular)."""
    worst = 0.0
    for offset in range(0, n, _SCAN_RECORDS):
        t = np.asarray(
            mdf.get_master(gi, record_offset=offset, record_count=_SCAN_RECORDS), dtype=np.float64
        )
        if t.size == 0:
            break
        grid = t0 + (offset + np.arange(t.size)) * step
        worst = max(worst, float(np.max(np.abs(grid - t))))
    return worst


@dataclass(frozen=True)
class _Source:
    """Where one source channel lives: its conversion ``mode`` (``"master"`` for an exposed
    time master), channel group and index, and the element of an array channel."""

    mode: str
    group: int
    index: int
    element: tuple[int, ...] | None


class MdfReader(
    FormatReader,
    name="mdf",
    extensions=(".mf4", ".mdf"),
    description="ASAM MDF 3/4 (INCA, CANape, ...), via asammdf",
    requires=("asammdf",),
    writable=True,
):
    """Reader and writer of ASAM MDF files (``.mf4``, ``.mdf``)."""

    def _probe(self, path: Path) -> bool:
        with open(path, "rb") as fh:
            return fh.read(8) in _MAGICS

    def _library(self, path: Path) -> closing[Any]:
        """The file base.opened by asammdf (which logs, and swallows, some parse errors: silenced,
        as aetool says what is wrong in its own line), closed on exit."""
        from asammdf import MDF

        base.check_file(
            path, self.can_read(path), "not an MDF file (no 'MDF' identification block)", 64
        )
        logger = logging.getLogger("asammdf")
        level = logger.level
        logger.setLevel(logging.CRITICAL)
        try:
            with base.library_errors(path, "corrupt MDF file"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mdf = MDF(str(path))
        finally:
            logger.setLevel(level)
        return closing(mdf)

    def _open(self, header: SourceHeader) -> AbstractContextManager[base.Opened]:
        return base.opened(header, self._library(header.path))

    # -- header -----------------------------------------------------------------------------

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        with self._library(path) as mdf, base.library_errors(path, "corrupt MDF file"):
            return self._parse(path, mdf)

    def _parse(self, path: Path, mdf: Any) -> SourceHeader:
        version = str(mdf.version)
        hd = mdf.header
        start = hd.start_time
        attrs: dict[str, Any] = {"mdf_version": version}
        if start.tzinfo is None:
            # the file says "local time" and gives no zone: keep the wall-clock reading
            attrs["start_time_zone"] = "unknown: MDF header holds recorder local time, taken as UTC"
            start = start.replace(tzinfo=UTC)
        else:
            start = start.astimezone(UTC)
        comment = getattr(hd, "comment", "")
        if comment:
            attrs["mdf_comment"] = str(comment)

        counts: dict[str, int] = {}
        for group in mdf.groups:
            for ch in group.channels:
                counts[ch.name] = counts.get(ch.name, 0) + 1

        channels: list[SourceChannel] = []
        private: dict[str, _Source] = {}
        skipped: list[str] = []
        for gi, group in enumerate(mdf.groups):
            n = int(group.channel_group.cycles_nr)
            master = mdf.masters_db.get(gi)
            label = f"group{gi}"
            if n < 2 or master is None:
                why = "fewer than 2 records" if n < 2 else "no time master"
                skipped.extend(f"{ch.name} ({label}: {why})" for ch in group.channels)
                continue
            dims = _array_dims(group)
            # asammdf also lists an array's elements as channels "A[i][j]"; the composite is
            # the authority (the element channels it writes itself can carry wrong offsets)
            elements_of = {
                group.channels[ci].name + "".join(f"[{i}]" for i in el)
                for ci, shape in dims.items()
                for el in np.ndindex(*shape)
            }
            if version >= "4.00":
                _check_layout(path, label, group, elements_of, dims)
            shapes = _array_shapes(mdf, gi, group, dims, path, label)
            t0, step, jitter, dmin, records = _group_timing(mdf, gi, n)
            if records != n:
                raise FormatError(
                    f"{path}: {label} declares {n} records but its data holds {records} "
                    "(truncated or corrupt file)"
                )
            if not step > 0:
                raise FormatError(
                    f"{path}: {label}: time master does not increase (median step {step} s)"
                )
            g_attrs: dict[str, Any] = {"mdf_group": gi}
            acq = getattr(group.channel_group, "acq_name", "")
            if acq:
                g_attrs["mdf_acq_name"] = str(acq)
            fs = base.rate_from_step(step)
            deviation = _grid_deviation(mdf, gi, n, t0, 1.0 / fs)  # of the grid actually stored
            g_attrs["time_jitter_max_s"] = jitter
            g_attrs["time_grid_max_dev_s"] = deviation
            irregular = jitter > _JITTER_TOLERANCE * step or deviation > 0.5 * step
            if irregular:
                g_attrs["warning"] = (
                    f"{label}: time stamps not uniform (steps deviate up to {jitter:.3g} s from "
                    f"the median step {step:.6g} s{', some do not increase' if dmin <= 0 else ''}; "
                    f"the uniform grid strays up to {deviation:.3g} s); fs_hz is 1/median step, "
                    f"exact times in channel 'time@{label}'"
                )
            common: dict[str, Any] = dict(n_samples=n, fs_hz=fs, t0_s=t0, timebase=label)
            for ci, ch in enumerate(group.channels):
                if ci not in shapes and ch.name in elements_of:
                    continue
                if ci == master:
                    if irregular:
                        name = f"time@{label}"
                        channels.append(
                            SourceChannel(
                                name=name,
                                dtype="float64",
                                unit="s",
                                index=len(channels),
                                attrs={**g_attrs, "mdf_conversion": "time master"},
                                **common,
                            )
                        )
                        private[name] = _Source("master", gi, ci, None)
                    continue
                dtype = np.dtype(ch.dtype_fmt)
                scalar, shape = (dtype.base, dtype.shape) if dtype.subdtype else (dtype, ())
                if ci in shapes:
                    shape = shapes[ci]
                mode, scale, offset, table = _classify(ch.conversion, version)
                if mode == "text" or scalar.kind not in "biuf":
                    skipped.append(f"{ch.name} ({label}: not numeric)")
                    continue
                store = np.dtype("float64") if mode == "physical" else scalar
                name = ch.name if counts[ch.name] == 1 else f"{ch.name}@{label}"
                conv = ch.conversion
                # the channel's own unit first (asammdf reports text-table entries as a
                # conversion "unit"); a numeric conversion's unit only when the channel has none
                unit = ch.unit or (conv.unit if conv is not None and mode != "table" else "") or ""
                c_attrs: dict[str, Any] = {**g_attrs, "mdf_conversion": mode}
                if table is not None:
                    c_attrs["value_table"] = table
                if ch.comment:
                    c_attrs["mdf_comment"] = str(ch.comment)
                elements = list(np.ndindex(*shape)) if shape else [None]
                for element in elements:
                    ename = name + "".join(f"[{i}]" for i in element) if element else name
                    channels.append(
                        SourceChannel(
                            name=ename,
                            dtype=store.name,
                            unit=str(unit),
                            scale=scale,
                            offset=offset,
                            index=len(channels),
                            attrs=c_attrs,
                            **common,
                        )
                    )
                    private[ename] = _Source(mode, gi, ci, element)
        base.require(path, bool(channels), "no numeric channels with a time base in the MDF file")
        if skipped:
            attrs["skipped_channels"] = "; ".join(skipped)
        return self._source_header(path, channels, start, attrs, private)

    # -- samples ----------------------------------------------------------------------------

    def _read(
        self, state: base.Opened, channel: SourceChannel, start: int, stop: int
    ) -> np.ndarray:
        src = state.layout[channel.name]
        if src.mode == "master":
            return np.asarray(
                state.handle.get_master(src.group, record_offset=start, record_count=stop - start)
            )
        data, _ = state.handle.get(
            group=src.group,
            index=src.index,
            raw=src.mode != "physical",
            samples_only=True,
            record_offset=start,
            record_count=stop - start,
        )
        data = np.asarray(data)
        if data.dtype.names:  # array channel: asammdf returns records of one sub-array field
            data = data[data.dtype.names[0]]
        if src.element is None:
            return data
        if data.ndim != 1 + len(src.element):
            raise FormatError(
                f"{state.path}: array channel {channel.name!r}: records have shape "
                f"{data.shape[1:]}, expected {len(src.element)} dimensions (corrupt file?)"
            )
        return data[(slice(None), *src.element)]

    # -- writer -----------------------------------------------------------------------------

    def write(
        self, path: Path, signals: Sequence[Signal], start_time: datetime | None = None
    ) -> list[Path]:
        """Write ``signals`` as MDF 4.10 with asammdf.

        Parameters
        ----------
        path : Path
            The ``.mf4`` file to write (replaced if it exists).
        signals : sequence of Signal
            Any rates: one channel group per (sample rate [Hz], length), each with its own time
            master from 0 s; ``scale``/``offset`` other than 1/0 become a linear conversion over
            the stored (integer) samples; units are kept.
        start_time : datetime or None
            The header's start time (naive times are taken as UTC).

        Returns
        -------
        list of Path
            The file asammdf wrote.
        """
        from asammdf import MDF
        from asammdf import Signal as MdfSignal

        path = Path(path)
        if not signals:
            raise ValueError("no signals to write")
        groups: dict[tuple[float, int], list[Signal]] = {}
        for sig in signals:
            if sig.fs_hz <= 0:
                raise ValueError(f"signal {sig.name!r}: fs_hz = {sig.fs_hz} must be > 0")
            groups.setdefault((float(sig.fs_hz), len(sig.data)), []).append(sig)
        mdf = MDF(version="4.10")
        try:
            if start_time is not None:
                if start_time.tzinfo is None:
                    start_time = start_time.replace(tzinfo=UTC)
                mdf.header.start_time = start_time
            for (fs, n), sigs in groups.items():
                t = np.arange(n, dtype=np.float64) / fs
                out = []
                for sig in sigs:
                    conv: dict[str, object] | None = None
                    if sig.scale != 1.0 or sig.offset != 0.0:
                        conv = {"a": float(sig.scale), "b": float(sig.offset)}
                    out.append(
                        MdfSignal(
                            np.ascontiguousarray(sig.data),
                            t,
                            name=sig.name,
                            unit=sig.unit,
                            conversion=conv,
                        )
                    )
                mdf.append(out, acq_name=f"{fs:g} Hz", comment=f"{fs:g} Hz")
            written = mdf.save(str(path), overwrite=True)
        finally:
            mdf.close()
        return [Path(written)]
