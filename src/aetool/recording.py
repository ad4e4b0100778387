"""``Channel`` and ``Recording``: samples plus frozen metadata, lazily backed by HDF5.

Raw samples stay as stored (integer ADC codes stay integers); :meth:`Channel.values` applies
``physical = raw * scale + offset`` on the fly, block by block. Channels of different rates keep
their own time bases: nothing is resampled unless a method is asked to.

Processing methods (``crank_angle``, ``highpass``, ``denoise``, ``stft``, ``cycles``) live in
:mod:`aetool.signal` and are reached from here, so that this module stays about data.
Methods return new objects; the stored raw data is never overwritten.
"""

from __future__ import annotations

import html
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any, Protocol

import numpy as np

from aetool.errors import InputError


class ArrayLike(Protocol):
    """What a channel's samples can be: ``numpy.ndarray``, ``numpy.memmap``, ``h5py.Dataset``."""

    # read-only properties: an ndarray's shape and dtype are not plain attributes to mypy
    @property
    def shape(self) -> tuple[int, ...]:
        """Number of samples (one axis), as numpy gives it."""
        ...

    @property
    def dtype(self) -> np.dtype:
        """Sample type as stored (e.g. int16 counts before scaling)."""
        ...

    def __getitem__(self, key: Any) -> Any: ...


@dataclass(frozen=True)
class Channel:
    """One channel: raw samples on its own uniform time base.

    Parameters
    ----------
    name
        Name in the store.
    role
        ``ae``, ``encoder``, ``tdc``, ``cam``, ``speed``, ``pressure``, ``angle`` or ``other``.
    data
        Raw samples (lazy for stored recordings).
    fs_hz
        Sample rate in Hz.
    unit
        Physical unit of :meth:`values`.
    scale, offset
        ``physical = raw * scale + offset``.
    t0_s
        Time of sample 0 in seconds after the recording's ``start_time``.
    source_name
        The channel's name in the source file.
    gaps
        ``(start, stop)`` sample ranges that the source did not cover (zero-filled).
    invalid
        ``(start, stop)`` sample ranges holding NaN or Inf in the source.
    attrs
        Further metadata from the source.
    """

    name: str
    role: str
    data: ArrayLike
    fs_hz: float
    unit: str = ""
    scale: float = 1.0
    offset: float = 0.0
    t0_s: float = 0.0
    source_name: str = ""
    gaps: tuple[tuple[int, int], ...] = ()
    invalid: tuple[tuple[int, int], ...] = ()
    attrs: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.data.shape[0])

    @property
    def duration_s(self) -> float:
        """Length of the channel [s]: ``n_samples / fs_hz``."""
        return self.n_samples / self.fs_hz

    @property
    def raw_dtype(self) -> np.dtype:
        """NumPy dtype of the stored (raw) samples, e.g. ``int16`` ADC codes."""
        return np.dtype(self.data.dtype)

    def raw(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Raw samples ``start:stop`` as stored.

        Parameters
        ----------
        start : int
            Index of the first sample wanted.
        stop : int or None
            Index after the last one; ``None`` reads to the end of the channel.

        Returns
        -------
        numpy.ndarray
            The samples in :attr:`raw_dtype` (integer ADC codes stay integers).
        """
        return np.asarray(self.data[start : self.n_samples if stop is None else stop])

    def values(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Physical values ``start:stop``, converted from the raw samples on the fly (nothing
        stored changes).

        Parameters
        ----------
        start : int
            First sample.
        stop : int or None
            End (exclusive); ``None`` for the end of the channel.

        Returns
        -------
        numpy.ndarray
            float64 ``raw * scale + offset``, in :attr:`unit` (V for AE, bar for pressure).
        """
        raw = self.raw(start, stop)
        out = raw.astype(np.float64)
        if self.scale != 1.0:
            out *= self.scale
        if self.offset != 0.0:
            out += self.offset
        return out

    def iter_values(
        self, chunk_samples: int = 1 << 22, overlap: int = 0
    ) -> Iterator[tuple[int, np.ndarray]]:
        """Stream the physical values in blocks.

        Parameters
        ----------
        chunk_samples : int
            Samples per block (more than ``overlap``).
        overlap : int
            Samples consecutive blocks share (context for filters).

        Yields
        ------
        tuple of (int, numpy.ndarray)
            ``(start, values)``: the block's first sample and its float64 values in :attr:`unit`.
        """
        if chunk_samples <= overlap:
            raise ValueError("chunk_samples must exceed overlap")
        n = self.n_samples
        start = 0
        while start < n:
            stop = min(start + chunk_samples, n)
            yield start, self.values(start, stop)
            if stop == n:
                break
            start = stop - overlap

    def times(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Sample times of ``start:stop``.

        Parameters
        ----------
        start : int
            First sample.
        stop : int or None
            End (exclusive); ``None`` for the end of the channel. The channel's own uniform
            time base gives the times: nothing is resampled.

        Returns
        -------
        numpy.ndarray
            float64 times [s] after the recording's ``start_time``: ``t0_s + i / fs_hz``.
        """
        stop = self.n_samples if stop is None else stop
        return self.t0_s + np.arange(start, stop, dtype=np.float64) / self.fs_hz

    def with_data(self, data: ArrayLike, **changes: Any) -> Channel:
        """A new channel with other samples (the stored channel is never changed).

        Parameters
        ----------
        data : ArrayLike
            The new samples (e.g. a filtered copy).
        **changes
            Other fields to replace (``unit``, ``scale``, ``name``, ...).

        Returns
        -------
        Channel
            The copy with ``data`` and ``changes``.
        """
        return replace(self, data=data, **changes)

    def __repr__(self) -> str:
        return (
            f"<Channel {self.name!r} role={self.role} {self.n_samples} samples "
            f"@ {self.fs_hz:g} Hz, {self.raw_dtype}, unit={self.unit!r}>"
        )

    def _repr_html_(self) -> str:
        conv = (
            f"raw {self.raw_dtype} × {self.scale:g} + {self.offset:g} → {self.unit or 'unitless'}"
            if (self.scale, self.offset) != (1.0, 0.0)
            else f"{self.raw_dtype} in {self.unit or 'no unit'}"
        )
        rows = [
            ("role", self.role),
            ("samples", f"{self.n_samples} at {self.fs_hz:g} Hz ({self.duration_s:.6g} s)"),
            ("starts at", f"{self.t0_s:g} s"),
            ("values", conv),
            ("source channel", self.source_name or self.name),
            (
                "gaps (zero-filled)",
                f"{len(self.gaps)} ranges, {sum(b - a for a, b in self.gaps)} samples",
            ),
            (
                "invalid in source",
                f"{len(self.invalid)} ranges, {sum(b - a for a, b in self.invalid)} samples",
            ),
        ]
        if "gain_dB" in self.attrs:
            rows.append(("preamplifier gain", f"{self.attrs['gain_dB']} dB"))
        body = "".join(f"<tr><th>{k}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<b>Channel {html.escape(self.name)}</b><table>{body}</table>"


@dataclass(frozen=True)
class Recording:
    """Channels recorded together, with where they came from.

    Parameters
    ----------
    id
        Recording id in the store (defaults to the source file's stem).
    channels
        Channels by name, in source order.
    start_time
        Absolute start (timezone-aware where the source says so).
    rpm, torque_Nm
        Nominal operating point (from the channel map), or ``None``.
    source_path, source_sha256, format, reader_version
        Provenance of the source file.
    channel_map
        The channel-map TOML text used at ingest (``""`` if none).
    crank
        The ``[crank]`` settings as a mapping.
    history
        Processing steps applied, each ``{"step", "parameters", "aetool_version"}``.
    """

    id: str
    channels: Mapping[str, Channel]
    start_time: datetime | None = None
    rpm: float | None = None
    torque_Nm: float | None = None
    source_path: str = ""
    source_sha256: str = ""
    format: str = ""
    reader_version: str = ""
    channel_map: str = ""
    crank: Mapping[str, Any] = field(default_factory=dict)
    attrs: Mapping[str, Any] = field(default_factory=dict)
    history: tuple[Mapping[str, Any], ...] = ()

    def __getitem__(self, name: str) -> Channel:
        try:
            return self.channels[name]
        except KeyError:
            raise InputError(
                f"recording {self.id!r}: no channel {name!r} (channels: {', '.join(self.channels)})"
            ) from None

    def by_role(self, role: str) -> list[Channel]:
        """All channels with ``role``.

        Parameters
        ----------
        role : str
            ``ae``, ``encoder``, ``tdc``, ``cam``, ``speed``, ``pressure``, ``angle``, ``other``.

        Returns
        -------
        list of Channel
            In source order; empty when there is none.
        """
        return [ch for ch in self.channels.values() if ch.role == role]

    def channel(self, role: str) -> Channel:
        """The channel with ``role`` (the first, if several).

        Parameters
        ----------
        role : str
            The role wanted (``"ae"``, ``"encoder"``, ...).

        Returns
        -------
        Channel
            The channel; :class:`InputError` naming the role and listing the channels if none.
        """
        found = self.by_role(role)
        if not found:
            have = ", ".join(f"{c.name} ({c.role})" for c in self.channels.values())
            raise InputError(f"recording {self.id!r}: no {role!r} channel (channels: {have})")
        return found[0]

    def has_role(self, role: str) -> bool:
        """Whether any channel has ``role``.

        Parameters
        ----------
        role : str
            The role asked about.

        Returns
        -------
        bool
            ``True`` when :meth:`by_role` finds one.
        """
        return bool(self.by_role(role))

    def with_channels(
        self,
        channels: Sequence[Channel] | Mapping[str, Channel],
        step: str | None = None,
        parameters: Mapping[str, Any] | None = None,
    ) -> Recording:
        """A new recording with other channels (this one stays as it is).

        Parameters
        ----------
        channels : sequence of Channel or mapping of str to Channel
            The channels of the new recording (a sequence is keyed by channel name).
        step : str or None
            Name of the processing step that made them, appended to :attr:`history`.
        parameters : mapping or None
            That step's parameters, kept in its history entry.

        Returns
        -------
        Recording
            The copy with ``channels`` and the extended history.
        """
        if not isinstance(channels, Mapping):
            channels = {c.name: c for c in channels}
        history = self.history
        if step is not None:
            from aetool.provenance import history_entry

            history = (*history, history_entry(step, parameters or {}))
        return replace(self, channels=dict(channels), history=history)

    # processing, provided by aetool.signal (imported lazily: keeps `import aetool` light)
    def crank_angle(self, **kwargs: Any) -> Any:
        """Crank angle θ(t) from the encoder (or angle/speed channel); see
        :func:`aetool.signal.crank.crank_angle` for the settings.

        Returns
        -------
        CrankAngle
            θ(t) [deg] (0–720° a cycle, combustion TDC at 360°), interpolated between its
            knots (tooth edges), with its diagnostics.
        """
        from aetool.signal.crank import crank_angle

        return crank_angle(self, **kwargs)

    def highpass(self, **kwargs: Any) -> Recording:
        """High-pass the AE channel(s); see :func:`aetool.signal.filters.highpass_recording`.

        Returns
        -------
        Recording
            A new recording with the filtered AE channel(s) (history entry ``highpass``).
        """
        from aetool.signal.filters import highpass_recording

        return highpass_recording(self, **kwargs)

    def denoise(self, **kwargs: Any) -> Recording:
        """Wavelet-denoise the AE channel(s) into a new recording; see
        :func:`aetool.signal.denoise.denoise_recording` for the wavelet and threshold settings.

        Returns
        -------
        Recording
            A new recording with the denoised AE channel(s).
        """
        from aetool.signal.denoise import denoise_recording

        return denoise_recording(self, **kwargs)

    def stft(self, **kwargs: Any) -> Any:
        """Spectrogram of a channel; see :func:`aetool.signal.spectral.stft_recording`.

        Returns
        -------
        Spectrogram
            Power over segment time [s] and frequency [Hz], the segment times also as
            crank angle [deg] when the crank angle is known or computed.
        """
        from aetool.signal.spectral import stft_recording

        return stft_recording(self, **kwargs)

    def cycles(self, **kwargs: Any) -> Any:
        """Per-cycle crank-angle matrix of a channel; see :func:`aetool.signal.angle.cycles`.

        Returns
        -------
        CycleMatrix
            One row per engine cycle and one column per crank-angle bin [deg] over
            0–720° (combustion TDC at 360°): for an AE channel the RMS in each bin [V],
            for other channels the value at the bin centres.
        """
        from aetool.signal.angle import cycles

        return cycles(self, **kwargs)

    def __repr__(self) -> str:
        chans = ", ".join(f"{c.name}:{c.role}" for c in self.channels.values())
        return f"<Recording {self.id!r} [{chans}] from {self.format or '?'}>"

    def _repr_html_(self) -> str:
        from aetool.channelmap import gain_dB_of

        # which channels a processing step replaced: they no longer hold what the source held
        touched: dict[str, list[str]] = {}
        for h in self.history:
            for name in (h.get("parameters") or {}).get("channels", []) or []:
                touched.setdefault(str(name), []).append(str(h.get("step", "?")))
        gain = gain_dB_of(self.channel_map)
        rows = "".join(
            f"<tr><td>{html.escape(c.name)}</td><td>{c.role}</td><td>{html.escape(c.unit)}</td>"
            f"<td>{c.fs_hz:.10g}</td><td>{c.n_samples}</td><td>{c.raw_dtype}</td>"
            f"<td>{html.escape(' → '.join(touched.get(c.name, [])) or 'as recorded')}"
            f"{html.escape(f'; gain {gain:g} dB' if gain is not None and c.role == 'ae' else '')}</td></tr>"
            for c in self.channels.values()
        )
        op = ""
        if self.rpm is not None:
            op = f" — {self.rpm:g} rpm" + (
                f", {self.torque_Nm:g} N·m" if self.torque_Nm is not None else ""
            )
        ingest = [h for h in self.history if h.get("step") == "ingest"]
        steps = [h for h in self.history if h.get("step") != "ingest"]
        got = ""
        if ingest:
            p = ingest[-1].get("parameters") or {}
            got = f"<br>ingested {html.escape(str(ingest[-1].get('time', '')))} ({html.escape(str(p.get('format', '')))})"
        if steps:
            items = "".join(
                f"<li>{html.escape(str(h.get('step', '?')))}: "
                + html.escape(
                    ", ".join(
                        f"{k}={v}"
                        for k, v in (h.get("parameters") or {}).items()
                        if k not in ("scipy", "numpy", "pywavelets")
                    )
                )
                + "</li>"
                for h in steps
            )
            hist = f"{got}<br>processing applied, in order:<ol>{items}</ol>"
        else:
            hist = f"{got}<br>processing applied: none (raw as recorded)"
        return (
            f"<b>Recording {html.escape(self.id)}</b>{op}<br>source: {html.escape(self.source_path)}"
            f" ({html.escape(self.format or '?')}){hist}"
            "<table><tr><th>channel</th><th>role</th><th>unit</th><th>fs [Hz]</th>"
            f"<th>samples</th><th>dtype</th><th>holds</th></tr>{rows}</table>"
        )
