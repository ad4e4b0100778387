"""NI TDMS files (LabVIEW, DAQmx, SignalExpress) through npTDMS, read lazily.

Every numeric channel of every group becomes one source channel named ``"group/channel"``.
The file is opened with :meth:`nptdms.TdmsFile.open` (metadata only) and samples are read with
``channel.read_data(offset, length, scaled=False)``: a whole file is never loaded.

Scaling
    The file's own NI scaling is applied. Where the chain of ``NI_Scale[i]`` entries that feeds
    the final scale is linear (``Linear`` scales and polynomials of degree ≤ 1, fed by the raw
    data or a DAQmx raw scaler), the stored integers are kept and the composed slope/intercept
    go into ``scale``/``offset``. Any other scaling (thermocouple, RTD, table, strain, add, ...)
    is evaluated by npTDMS and the channel is stored as scaled ``float64`` values
    (``attrs["tdms_scaling"] = "evaluated"``).
Time
    ``wf_increment`` gives the sample rate; ``wf_start_time`` (UTC) plus ``wf_start_offset``
    give the channel's first-sample time. The header's ``start_time`` is the earliest channel
    start (truncated to whole microseconds); each channel's ``t0_s`` carries the rest, so
    sub-microsecond TDMS time stamps are not lost. A ``wf_start_time`` of the LabVIEW epoch
    (1904-01-01, relative-time waveforms) counts as "no absolute time".
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, closing
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

_MAGIC = b"TDSm"
#: LabVIEW's time-stamp epoch: a wf_start_time equal to it means "relative time"
_LABVIEW_EPOCH = np.datetime64("1904-01-01T00:00:00", "ns")
#: npTDMS's marker for "this scale reads the raw data"
_RAW_SOURCE = 0xFFFFFFFF


class _Collect(logging.Handler):
    """Collects npTDMS's log warnings: it logs (and carries on) where a file is cut off."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


#: npTDMS warnings that mean the file ends before its segments say it does
_TRUNCATION_HINTS = ("less data than expected", "metadata is incomplete", "not a multiple")


def _timestamp_ns(value: Any) -> np.datetime64 | None:
    """A TDMS time stamp as ``datetime64[ns]``, rounded (not truncated) to the nanosecond.

    npTDMS's own ``as_datetime64`` goes through a float and turns 0.25 s into 0.249999999 s.
    """
    if value is None:
        return None
    if hasattr(value, "second_fractions"):  # TdmsTimestamp: seconds since 1904 + 2**-64 units
        ns = int(value.seconds) * 10**9 + ((int(value.second_fractions) * 10**9 + 2**63) >> 64)
        return _LABVIEW_EPOCH + np.timedelta64(ns, "ns")
    return np.datetime64(value, "ns")


def _linear_chain(scaling: Any, index: int) -> tuple[float, float, int | None] | None:
    """Compose the linear scales feeding scale ``index``.

    Returns ``(slope, intercept, daqmx_scaler_id)`` (scaler id ``None`` when the chain starts at
    the raw data), or ``None`` when a non-linear scale is in the chain.
    """
    from nptdms import scaling as sc

    slope, intercept = 1.0, 0.0
    seen = set()
    while index != _RAW_SOURCE:
        if index in seen or not 0 <= index < len(scaling.scalings):
            return None
        seen.add(index)
        s = scaling.scalings[index]
        if isinstance(s, sc.DaqMxScalerScaling):
            return slope, intercept, s.scale_id
        if isinstance(s, sc.LinearScaling):
            a, b = float(s.slope), float(s.intercept)
        elif isinstance(s, sc.PolynomialScaling) and len(s.coefficients) <= 2:
            coef = [*list(s.coefficients), 0.0, 0.0]
            a, b = float(coef[1]), float(coef[0])
        else:
            return None
        # outer(inner(x)) = slope*(a*x + b) + intercept
        slope, intercept = slope * a, slope * b + intercept
        index = s.input_source
    return slope, intercept, None


#: samples per channel per segment written by :meth:`TdmsReader.write`
SEGMENT_SAMPLES = 1 << 20


@dataclass(frozen=True)
class _Source:
    """Where one source channel lives: group and channel name, NI scaling ``mode``
    (``"none"``, ``"linear"``, ``"evaluated"``) and the DAQmx raw scaler it reads, if any."""

    group: str
    channel: str
    mode: str
    scaler: int | None


class TdmsReader(
    FormatReader,
    name="tdms",
    extensions=(".tdms",),
    description="NI TDMS (LabVIEW / DAQmx), via npTDMS",
    requires=("nptdms",),
    writable=True,
):
    """Reader and writer of NI TDMS files (``.tdms``)."""

    def _probe(self, path: Path) -> bool:
        with open(path, "rb") as fh:
            return fh.read(4) == _MAGIC

    # -- header -----------------------------------------------------------------------------

    def _library(self, path: Path) -> closing[Any]:
        """The file base.opened by npTDMS (metadata only), closed on exit."""
        from nptdms import TdmsFile
        from nptdms.log import log_manager

        base.check_file(path, self.can_read(path), "not a TDMS file (no 'TDSm' lead-in)", 28)
        # npTDMS prints its warnings on stderr through a handler of its own: aetool collects
        # them (below) and says what matters in its one line, so that handler stays silent
        log_manager.console_handler.setLevel(logging.CRITICAL + 1)
        logger = logging.getLogger("nptdms")
        collect = _Collect()
        logger.addHandler(collect)
        propagate, logger.propagate = logger.propagate, False
        try:
            with base.library_errors(path, "corrupt TDMS file"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                tdms = TdmsFile.open(str(path), raw_timestamps=True)
        finally:
            logger.removeHandler(collect)
            logger.propagate = propagate
        # npTDMS reads what it can of a cut-off last segment and only logs it: a recording
        # that silently lost its tail is an error here
        bad = [m for m in collect.messages if any(h in m for h in _TRUNCATION_HINTS)]
        if bad:
            tdms.close()
            raise FormatError(f"{path}: truncated or corrupt TDMS file ({bad[0]})")
        return closing(tdms)

    def _open(self, header: SourceHeader) -> AbstractContextManager[base.Opened]:
        return base.opened(header, self._library(header.path))

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        fs_default = dict(options.get("time") or {}).get("fs_hz")
        with self._library(path) as tdms, base.library_errors(path, "corrupt TDMS file"):
            return self._parse(path, tdms, fs_default)

    def _parse(self, path: Path, tdms: Any, fs_default: float | None) -> SourceHeader:
        from nptdms import types
        from nptdms.scaling import get_scaling

        found: list[dict[str, Any]] = []
        skipped: list[str] = []
        for group in tdms.groups():
            for ch in group.channels():
                cname = f"{group.name}/{ch.name}"
                props = dict(ch.properties)
                if ch.data_type in (types.String, types.TimeStamp) or len(ch) == 0:
                    skipped.append(cname)
                    continue
                scaling = get_scaling(props, group.properties, tdms.properties)
                chain = None
                if scaling is not None:
                    chain = _linear_chain(scaling, len(scaling.scalings) - 1)
                if scaling is None:
                    mode, slope, intercept, scaler = "none", 1.0, 0.0, None
                    dtype = np.dtype(ch._raw_data_dtype())
                elif chain is not None:
                    slope, intercept, scaler = chain
                    mode = "linear"
                    if scaler is None:
                        dtype = np.dtype(ch._raw_data_dtype())
                    else:
                        dtype = np.dtype(ch.scaler_data_types[scaler].nptype)
                else:
                    mode, slope, intercept, scaler = "evaluated", 1.0, 0.0, None
                    dtype = np.dtype("float64")
                if dtype.kind not in "biuf":
                    skipped.append(cname)
                    continue
                inc = props.get("wf_increment")
                if inc is not None and float(inc) > 0:
                    fs = base.rate_from_step(float(inc))
                elif fs_default is not None:
                    fs = float(fs_default)
                else:
                    raise FormatError(
                        f"{path}: channel {cname!r} has no wf_increment; give the sample rate "
                        "as [time] fs_hz in the channel map"
                    )
                start = props.get("wf_start_time")
                start_ns = _timestamp_ns(start)
                if start_ns == _LABVIEW_EPOCH:
                    start_ns = None
                ch_attrs: dict[str, Any] = {"tdms_scaling": mode, "tdms_group": group.name}
                if scaler is not None:
                    ch_attrs["daqmx_scaler"] = int(scaler)
                if mode == "evaluated":
                    ch_attrs["note"] = "non-linear NI scaling: stored as scaled float64 values"
                for key in ("NI_ChannelName", "NI_UnitDescription", "wf_xname", "wf_xunit_string"):
                    if key in props:
                        ch_attrs[key] = str(props[key])
                found.append(
                    dict(
                        name=cname,
                        dtype=dtype.name,
                        n=len(ch),
                        fs=fs,
                        offset_s=float(props.get("wf_start_offset", 0.0) or 0.0),
                        start_ns=start_ns,
                        unit=str(props.get("unit_string", "") or ""),
                        scale=float(slope),
                        offset=float(intercept),
                        attrs=ch_attrs,
                        group=group.name,
                        channel=ch.name,
                        mode=mode,
                        scaler=scaler,
                    )
                )
        base.require(path, bool(found), "no numeric channels in the TDMS file")
        starts = [f["start_ns"] for f in found if f["start_ns"] is not None]
        start_time = None
        ref_ns = None
        if starts:
            ref_ns = min(starts).astype("datetime64[us]").astype("datetime64[ns]")
            start_time = ref_ns.astype("datetime64[us]").item().replace(tzinfo=UTC)
        channels = []
        private: dict[str, _Source] = {}
        for i, f in enumerate(found):
            t0 = f["offset_s"]
            if f["start_ns"] is not None and ref_ns is not None:
                t0 += (f["start_ns"] - ref_ns).astype("int64") * 1e-9
            channels.append(
                SourceChannel(
                    name=f["name"],
                    dtype=f["dtype"],
                    n_samples=f["n"],
                    fs_hz=f["fs"],
                    t0_s=t0,
                    unit=f["unit"],
                    scale=f["scale"],
                    offset=f["offset"],
                    index=i,
                    attrs=f["attrs"],
                )
            )
            private[f["name"]] = _Source(f["group"], f["channel"], f["mode"], f["scaler"])
        attrs: dict[str, Any] = {}
        for key, value in tdms.properties.items():
            if isinstance(value, str | int | float | bool) and not isinstance(value, np.generic):
                attrs[f"tdms_{key}"] = value
        if skipped:
            attrs["skipped_channels"] = ", ".join(skipped)
        return self._source_header(path, channels, start_time, attrs, private)

    # -- samples ----------------------------------------------------------------------------

    def _read(
        self, state: base.Opened, channel: SourceChannel, start: int, stop: int
    ) -> np.ndarray:
        src = state.layout[channel.name]
        obj = state.handle[src.group][src.channel]
        data = obj.read_data(start, stop - start, scaled=src.mode == "evaluated")
        return data[src.scaler] if isinstance(data, dict) else data

    def _blocks(
        self, state: base.Opened, channel: SourceChannel, chunk_samples: int
    ) -> Iterator[tuple[int, np.ndarray]]:
        """The file's own stored chunks (npTDMS ``data_chunks``), whatever ``chunk_samples``.

        npTDMS reads a whole stored chunk to serve any range inside it, so reading by offset
        block by block would read a large segment many times over; walking the stored chunks
        reads every byte once, and memory stays bounded by the file's own chunk size.
        """
        src = state.layout[channel.name]
        for stored in state.handle[src.group][src.channel].data_chunks():
            if src.mode == "evaluated":
                yield stored.offset, np.asarray(stored[:])
                continue
            raw = stored._raw_data  # the unscaled samples; no public accessor exists
            yield stored.offset, raw.scaler_data[src.scaler] if raw.data is None else raw.data

    # -- writer -----------------------------------------------------------------------------

    def write(
        self, path: Path, signals: Sequence[Signal], start_time: datetime | None = None
    ) -> list[Path]:
        """Write ``signals`` as a TDMS file with npTDMS, in segments of
        :data:`SEGMENT_SAMPLES` samples per channel, as a DAQ logger writes them.

        Parameters
        ----------
        path : Path
            The ``.tdms`` file to write.
        signals : sequence of Signal
            Each becomes a channel of group ``"aetool"`` (a name ``"group/channel"`` picks its
            own group) with its own ``wf_increment`` = 1/rate [s] (multi-rate is fine),
            ``unit_string`` and, unless the scaling is the identity, an NI linear scale, so that
            integer samples round-trip as integers with their scaling.
        start_time : datetime or None
            Every channel's ``wf_start_time`` (converted to UTC).

        Returns
        -------
        list of Path
            ``[path]``.
        """
        from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter, types

        path = Path(path)
        if not signals:
            raise ValueError("no signals to write")
        start64 = None
        if start_time is not None:
            if start_time.tzinfo is not None:
                start_time = start_time.astimezone(UTC).replace(tzinfo=None)
            start64 = np.datetime64(start_time, "us")
        objects: list[Any] = [RootObject(properties={"name": path.stem, "writer": "aetool"})]
        groups: set[str] = set()
        for sig in signals:
            group, _, chan = sig.name.rpartition("/")
            group = group or "aetool"
            if group not in groups:
                objects.append(GroupObject(group))
                groups.add(group)
            if sig.fs_hz <= 0:
                raise ValueError(f"signal {sig.name!r}: fs_hz = {sig.fs_hz} must be > 0")
            props: dict[str, Any] = {
                "wf_increment": 1.0 / float(sig.fs_hz),
                "wf_start_offset": 0.0,
                "wf_samples": len(sig.data),
                "unit_string": sig.unit,
            }
            if start64 is not None:
                props["wf_start_time"] = start64
            if sig.scale != 1.0 or sig.offset != 0.0:
                props.update(
                    {
                        "NI_Scaling_Status": "unscaled",
                        "NI_Number_Of_Scales": 1,
                        "NI_Scale[0]_Scale_Type": "Linear",
                        "NI_Scale[0]_Linear_Slope": float(sig.scale),
                        "NI_Scale[0]_Linear_Y_Intercept": float(sig.offset),
                        "NI_Scale[0]_Linear_Input_Source": types.Uint32(_RAW_SOURCE),
                    }
                )
            objects.append((group, chan, props, sig.data))
        # segments of at most SEGMENT_SAMPLES per channel, as a DAQ logger writes them: readers
        # (ours included) then stream the file segment by segment with bounded memory
        longest = max((len(o[3]) for o in objects if isinstance(o, tuple)), default=0)
        n_segments = max(1, -(-longest // SEGMENT_SAMPLES))
        with TdmsWriter(str(path)) as writer:
            for k in range(n_segments):
                segment = []
                for obj in objects:
                    if not isinstance(obj, tuple):  # root and group objects: once
                        if k == 0:
                            segment.append(obj)
                        continue
                    group, chan, props, data = obj
                    a, b = (len(data) * k) // n_segments, (len(data) * (k + 1)) // n_segments
                    block = np.ascontiguousarray(data[a:b])
                    segment.append(ChannelObject(group, chan, block, props if k == 0 else {}))
                writer.write_segment(segment)
        return [path]
