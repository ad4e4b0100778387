"""What a format reader is: the plugin contract every acquisition format implements.

The shape follows ObsPy's waveform plugins (``can_read`` / ``read_header`` / chunked reading)
in xarray's ``BackendEntrypoint`` form: a small class per format, registered by name. A reader
never loads a whole recording: :meth:`FormatReader.iter_chunks` yields bounded blocks of *raw*
samples (as stored in the file, integer ADC codes stay integers) and the header carries the
linear scaling that turns them into physical values.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, BinaryIO, ClassVar, NamedTuple, TypeVar

import numpy as np

from aetool.errors import FormatError, InputError

#: default block length in samples per channel (8 Mi samples of int16 = 16 MiB)
DEFAULT_CHUNK_SAMPLES = 1 << 22
#: most channels one recording may have: a bench records tens; a damaged header declaring
#: 65535 or 10**6 would cost an HDF5 dataset (and a header entry) each
MAX_CHANNELS = 1024

_T = TypeVar("_T")
#: what a subclass may set as class keywords
_CLASS_KEYWORDS = {
    "name",
    "extensions",
    "description",
    "requires",
    "writable",
    "single_rate",
    "reuses_buffer",
    "reads_ahead",
}
#: end of a block iterator (``next``'s default: a block may be any value)
_END: Any = object()


@dataclass(frozen=True)
class SourceChannel:
    """One channel as the reader finds it in the source file.

    Parameters
    ----------
    name
        The name the file knows it by: CSV header (or column index as text), TDMS
        ``"group/channel"``, MDF channel name, Vallen ``"ch1"``.
    dtype
        NumPy dtype name of the stored (raw) samples, e.g. ``"int16"``, ``"float64"``.
    n_samples
        Number of samples.
    fs_hz
        Sample rate in Hz (uniform sampling; irregular sources give ``time_s``).
    t0_s
        Time of the first sample in seconds after the source's ``start_time``.
    unit
        Physical unit after the format's own scaling (``""`` if unknown).
    scale, offset
        The format's own linear scaling: ``physical = raw * scale + offset``.
    index
        0-based position of the channel in the file (for channel maps that address by index).
    timebase
        Name of the time base the channel shares with others (MDF channel group, Vallen
        parametric table); channels of one time base have the same length and timing.
    attrs
        Extra metadata kept with the channel in the store (text, numbers). ``role_hint``
        names the role a reader knows the channel plays (a Vallen transient channel is AE),
        used when no channel map says otherwise.
    """

    name: str
    dtype: str
    n_samples: int
    fs_hz: float
    t0_s: float = 0.0
    unit: str = ""
    scale: float = 1.0
    offset: float = 0.0
    index: int | None = None
    timebase: str = ""
    attrs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SourceHeader:
    """Everything known about a source file before reading its samples.

    Parameters
    ----------
    path
        The file given to :meth:`FormatReader.read_header`.
    format
        Name of the reader that parsed it (``"tdms"``, ``"wav"``, ...).
    channels
        Every channel the file holds, in file order.
    start_time
        Absolute time of the recording's start, where the file says.
    reader_version
        Name and version of the library that read it (provenance).
    attrs
        File-level metadata kept in the store.
    private
        The reader's own parsed layout (a frozen dataclass of that reader: offsets, group and
        channel indices, ...) that its sample hooks need; no one else reads it.
    """

    path: Path
    format: str
    channels: tuple[SourceChannel, ...]
    start_time: datetime | None = None
    reader_version: str = ""
    attrs: Mapping[str, Any] = field(default_factory=dict)
    private: Any = field(default=None, compare=False, repr=False)

    def channel(self, name: str) -> SourceChannel:
        """The channel called ``name``.

        Parameters
        ----------
        name : str
            Channel name as the file knows it (:attr:`SourceChannel.name`).

        Returns
        -------
        SourceChannel
            Its description; :class:`FormatError` naming the file and listing the channels
            when there is none of that name.
        """
        for ch in self.channels:
            if ch.name == name:
                return ch
        names = ", ".join(c.name for c in self.channels)
        raise FormatError(f"{self.path}: no channel {name!r} (channels: {names})")


class Chunk(NamedTuple):
    """A block of raw samples of one channel, starting at sample ``start``.

    ``gaps`` lists ``(start, stop)`` sample ranges (absolute, stop exclusive) inside this block
    that the reader filled with zeros because the source had no data there (Vallen records
    with gaps between them).
    """

    channel: str
    start: int
    data: np.ndarray
    gaps: tuple[tuple[int, int], ...] = ()


@dataclass(frozen=True)
class Signal:
    """One channel handed to a format writer (the bench simulator and round-trip tests).

    ``data`` holds the raw samples in the dtype the file should store; ``scale``/``offset``
    give their physical meaning where the format can carry it (``physical = raw*scale+offset``).
    """

    name: str
    data: np.ndarray
    fs_hz: float
    unit: str = ""
    scale: float = 1.0
    offset: float = 0.0


class FormatReader:
    """Base class of a format reader: the sample loop, written once for every format.

    A subclass sets ``name``, ``extensions`` (and ``description``, ``requires``) and fills in
    what differs between formats, as protected hooks:

    ``_probe(path)``
        Cheap content check (:meth:`can_read` turns an ``OSError`` into ``False``).
    ``_header(path, options)``
        Parse the metadata into a :class:`SourceHeader`; its ``private`` field holds the
        reader's own (frozen dataclass) layout.
    ``_open(header)``
        A context manager yielding the reader's open state (an open file, library handle,
        database connection, or just the layout) and closing it on exit; third-party errors
        while opening become one-line :class:`FormatError` (see :func:`library_errors`).
    ``_read(state, channel, start, stop)``
        Raw samples ``[start, stop)`` of one channel.
    ``_blocks(state, channel, chunk_samples)`` (optional)
        Sequential ``(start, samples)`` blocks of one channel, for formats that stream their
        own stored blocks (TDMS); by default ``_read`` in steps of ``chunk_samples``.
    ``_frames(state, columns, chunk_samples)`` (optional, with :meth:`_interleaved`)
        Sequential ``(start, {column: samples})`` blocks of every wanted column at once, for
        formats whose channels are interleaved sample by sample (CSV, WAV, binary).

    The base class does the rest, once: channel look-up and range checks before any read,
    the chunk iteration (blocks at most ``chunk_samples`` long, every sample exactly once,
    continuity and length checks), the conversion to each channel's declared dtype (and to
    native byte order), copies out of reused read buffers, zero-filled gap ranges, and
    turning whatever a library raises while reading into one line naming file and channel.
    """

    name: ClassVar[str] = ""
    extensions: ClassVar[tuple[str, ...]] = ()
    description: ClassVar[str] = ""
    #: python packages this reader needs beyond aetool's core dependencies
    requires: ClassVar[tuple[str, ...]] = ()
    #: whether :meth:`write` is implemented
    writable: ClassVar[bool] = False
    #: whether every channel must share one sample rate and length (CSV, binary, WAV)
    single_rate: ClassVar[bool] = False
    #: whether the blocks of ``_frames`` live in one reused read buffer (chunks then copy)
    reuses_buffer: ClassVar[bool] = False
    #: whether ``iter_chunks`` already works ahead of its consumer on threads of its own (the
    #: text parser): ingest then adds no read-ahead thread (measured: it only costs)
    reads_ahead: ClassVar[bool] = False

    def __init_subclass__(cls, **attrs: Any) -> None:
        # a reader's registration data given as class keywords (class Wav(FormatReader,
        # name="wav", ...)); plain class attributes work as well
        unknown = sorted(set(attrs) - _CLASS_KEYWORDS)
        if unknown:
            raise TypeError(f"{cls.__name__}: unknown reader setting {unknown[0]!r}")
        super().__init_subclass__()
        for key, value in attrs.items():
            setattr(cls, key, value)

    # -- the public contract ----------------------------------------------------------------

    def can_read(self, path: Path) -> bool:
        """Whether ``path`` looks like this format by its content (never raises on I/O).

        Parameters
        ----------
        path : Path
            The file to probe; only its first bytes (or a sibling descriptor) are read.

        Returns
        -------
        bool
            ``True`` when the content matches this format.
        """
        try:
            return self._probe(Path(path))
        except OSError:
            return False

    def read_header(self, path: Path, options: Mapping[str, Any] | None = None) -> SourceHeader:
        """Parse the file's metadata (no samples beyond what timing checks need).

        Parameters
        ----------
        path : Path
            The source file.
        options : mapping or None
            The channel map's reader tables: ``"time"`` (``fs_hz``, ``source``) for formats
            without their own time base, ``"binary"`` for a raw-binary descriptor.

        Returns
        -------
        SourceHeader
            Channels, timing, scaling and provenance; :class:`FormatError` naming the file and
            what is wrong when it cannot be read.
        """
        return self._header(Path(path), options or {})

    def read_range(self, header: SourceHeader, name: str, start: int, stop: int) -> np.ndarray:
        """Raw samples ``start:stop`` of one channel, as stored (integer codes stay integers).

        Parameters
        ----------
        header : SourceHeader
            What :meth:`read_header` returned for the file.
        name : str
            Channel name.
        start : int
            First sample (0-based).
        stop : int
            One past the last sample; ``start <= stop <= n_samples``.

        Returns
        -------
        numpy.ndarray
            ``stop - start`` samples of the channel's ``dtype``, a fresh array.
        """
        ch = self.check_range(header, name, start, stop)
        with self._open(header) as state:
            return self._range(header, state, ch, start, stop)

    def iter_chunks(
        self,
        header: SourceHeader,
        names: Sequence[str] | None = None,
        chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
        scratch: int = 0,
    ) -> Iterator[Chunk]:
        """Stream the named channels in bounded raw blocks (the file is opened once).

        Parameters
        ----------
        header : SourceHeader
            What :meth:`read_header` returned for the file.
        names : sequence of str or None
            Channels to read (all if ``None``); each is checked to exist before any read.
        chunk_samples : int
            Most samples per block and channel.
        scratch : int
            For a consumer that is done with a block soon (ingest writes each straight to the
            store): a channel's blocks of an interleaved file are de-interleaved into a ring of
            ``scratch`` reused arrays, so a block's array is overwritten ``scratch`` blocks of
            that channel later (readers that parse into fresh blocks hand out views of those,
            as without ``scratch``). 0 (the default): every block is a fresh array. Reusing saves
            the first touch of fresh memory for every block.

        Yields
        ------
        Chunk
            Blocks of at most ``chunk_samples`` samples, in any order, every sample of every
            named channel exactly once; ``gaps`` marks zero-filled ranges.
        """
        if chunk_samples < 1:
            raise ValueError(f"chunk_samples = {chunk_samples} must be at least 1")
        wanted = [header.channel(n) for n in self.wanted(header, names)]
        if not wanted:
            return
        with self._open(header) as state:
            if self._interleaved(header):
                yield from self._frame_chunks(header, state, wanted, chunk_samples, scratch)
                return
            # file order: a reader holding one variable or group at a time reads each once
            for ch in sorted(wanted, key=lambda c: -1 if c.index is None else c.index):
                yield from self._channel_chunks(header, state, ch, chunk_samples)

    def write(
        self, path: Path, signals: Sequence[Signal], start_time: datetime | None = None
    ) -> list[Path]:
        """Write ``signals`` to ``path`` in this format (readers with ``writable``).

        Parameters
        ----------
        path : Path
            File to write.
        signals : sequence of Signal
            Channels with their raw samples, rate [Hz] and scaling.
        start_time : datetime or None
            Absolute start of the recording, where the format can carry it.

        Returns
        -------
        list of Path
            Every file written (a binary file's descriptor, a Vallen sibling). Single-rate
            formats raise ``ValueError`` when the signals do not share one rate and length.
        """
        raise NotImplementedError(f"format {self.name!r} cannot be written")

    def version(self) -> str:
        """Name and version of the library doing the reading, stored as provenance.

        Returns
        -------
        str
            The first of ``requires`` (``"npTDMS 1.13.0"``), or aetool itself for its own
            parsers.
        """
        from importlib.metadata import metadata

        if self.requires:
            meta = metadata(self.requires[0])  # the distribution's own spelling: npTDMS
            return f"{meta['Name']} {meta['Version']}"
        from aetool._version import __version__

        return f"aetool {__version__}"

    @staticmethod
    def wanted(header: SourceHeader, names: Sequence[str] | None) -> list[str]:
        """The channel names asked for, each checked to exist before any sample is read.

        Parameters
        ----------
        header : SourceHeader
            The file's header.
        names : sequence of str or None
            Names asked for; ``None`` means every channel.

        Returns
        -------
        list of str
            The names, in the order asked.
        """
        wanted = list(names) if names is not None else [c.name for c in header.channels]
        for name in wanted:
            header.channel(name)
        return wanted

    def check_range(self, header: SourceHeader, name: str, start: int, stop: int) -> SourceChannel:
        """The channel ``name``, after checking that ``start:stop`` lies inside it.

        Parameters
        ----------
        header : SourceHeader
            The file's header.
        name : str
            Channel name.
        start : int
            First sample of the range.
        stop : int
            End of the range (exclusive).

        Returns
        -------
        SourceChannel
            The channel; :class:`FormatError` naming file, channel and range when the range
            is outside ``0:n_samples``.
        """
        ch = header.channel(name)
        if not 0 <= start <= stop <= ch.n_samples:
            raise FormatError(
                f"{header.path}: channel {name!r}: range {start}:{stop} outside 0:{ch.n_samples}"
            )
        return ch

    # -- hooks a format fills in --------------------------------------------------------------

    def _probe(self, path: Path) -> bool:
        raise NotImplementedError

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        raise NotImplementedError

    def _open(self, header: SourceHeader) -> AbstractContextManager[Any]:
        return nullcontext(header)

    def _read(self, state: Any, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        # a plugin written against the first contract overrides read_range itself (and gets
        # the header as its state from the default _open)
        if type(self).read_range is FormatReader.read_range:
            raise NotImplementedError(
                f"format {self.name!r} implements neither _read nor read_range"
            )
        return type(self).read_range(self, state, channel.name, start, stop)

    def _blocks(
        self, state: Any, channel: SourceChannel, chunk_samples: int
    ) -> Iterator[tuple[int, np.ndarray]]:
        for start in range(0, channel.n_samples, chunk_samples):
            yield (
                start,
                self._read(state, channel, start, min(start + chunk_samples, channel.n_samples)),
            )

    def _interleaved(self, header: SourceHeader) -> bool:
        return False

    def _frames(
        self, state: Any, columns: Sequence[int], chunk_samples: int
    ) -> Iterator[tuple[int, Mapping[int, np.ndarray]]]:
        raise NotImplementedError

    def _gaps(self, header: SourceHeader, channel: SourceChannel) -> tuple[tuple[int, int], ...]:
        return ()

    def _source_header(
        self,
        path: Path,
        channels: Sequence[SourceChannel],
        start_time: datetime | None,
        attrs: Mapping[str, Any],
        private: Any,
    ) -> SourceHeader:
        """The header of ``path`` as this reader (format name, library version) found it."""
        return SourceHeader(
            path=path,
            format=self.name,
            channels=tuple(channels),
            start_time=start_time,
            reader_version=self.version(),
            attrs=attrs,
            private=private,
        )

    # -- the loop, once -----------------------------------------------------------------------

    def _range(
        self, header: SourceHeader, state: Any, ch: SourceChannel, start: int, stop: int
    ) -> np.ndarray:
        if stop == start:
            return np.empty(0, dtype=ch.dtype)
        with library_errors(header.path, f"cannot read channel {ch.name!r}"):
            data = self._read(state, ch, start, stop)
        data = np.asarray(data)
        if data.shape != (stop - start,):
            got = data.shape[0] if data.ndim else 0
            raise FormatError(
                f"{header.path}: channel {ch.name!r}: got {got} samples for {start}:{stop} (file truncated?)"
            )
        return np.ascontiguousarray(data, dtype=ch.dtype)

    def _channel_chunks(
        self, header: SourceHeader, state: Any, ch: SourceChannel, chunk_samples: int
    ) -> Iterator[Chunk]:
        gaps = self._gaps(header, ch)
        position = 0
        for start, data in _guarded(
            header.path, f"cannot read channel {ch.name!r}", self._blocks(state, ch, chunk_samples)
        ):
            data = np.asarray(data)
            if start != position or data.ndim != 1 or position + data.shape[0] > ch.n_samples:
                raise FormatError(
                    f"{header.path}: channel {ch.name!r}: a block of {data.size} samples at {start}, "
                    f"expected one at {position} of {ch.n_samples} (file damaged or changed?)"
                )
            for lo in range(0, data.shape[0], chunk_samples):
                a, b = start + lo, min(start + lo + chunk_samples, start + data.shape[0])
                inside = tuple((max(g0, a), min(g1, b)) for g0, g1 in gaps if g0 < b and g1 > a)
                yield Chunk(
                    ch.name,
                    a,
                    np.ascontiguousarray(data[lo : lo + chunk_samples], dtype=ch.dtype),
                    inside,
                )
            position += data.shape[0]
        _check_length(header, ch, position)

    def _frame_chunks(
        self,
        header: SourceHeader,
        state: Any,
        wanted: Sequence[SourceChannel],
        chunk_samples: int,
        scratch: int = 0,
    ) -> Iterator[Chunk]:
        columns = sorted({_column(header, ch) for ch in wanted})
        # per channel, the ring of arrays its blocks are de-interleaved into (``scratch``)
        rings: dict[str, list[np.ndarray]] = {ch.name: [] for ch in wanted}
        turn = 0
        position = 0
        for start, block in _guarded(
            header.path, "cannot read samples", self._frames(state, columns, chunk_samples)
        ):
            rows = len(block[columns[0]])
            if start != position:
                raise FormatError(
                    f"{header.path}: a block of rows at {start}, expected one at {position} (file changed?)"
                )
            for lo in range(0, rows, chunk_samples):
                for ch in wanted:
                    part = block[_column(header, ch)][lo : lo + chunk_samples]
                    if self.reuses_buffer and scratch > 0:
                        ring = rings[ch.name]
                        if len(ring) < scratch:
                            ring.append(np.empty(part.shape[0], ch.dtype))
                        out = ring[turn % len(ring)]
                        if out.shape[0] < part.shape[0]:
                            out = ring[turn % len(ring)] = np.empty(part.shape[0], ch.dtype)
                        np.copyto(out[: part.shape[0]], part, casting="same_kind")
                        part = out[: part.shape[0]]
                    elif self.reuses_buffer:
                        # never a view into the buffer the next read overwrites
                        part = np.array(part, dtype=ch.dtype, order="C", copy=True)
                    yield Chunk(ch.name, start + lo, np.ascontiguousarray(part, dtype=ch.dtype))
                turn += 1
            position = start + rows
        for ch in wanted:
            _check_length(header, ch, position)


@dataclass(frozen=True)
class Opened:
    """An open source: the library's (or the file's) handle and the reader's layout.

    Parameters
    ----------
    path
        The file (named in errors).
    layout
        The reader's parsed layout (:attr:`SourceHeader.private`).
    handle
        What reads the samples: an open binary file, an ``asammdf.MDF``, a ``TdmsFile``.
    """

    path: Path
    layout: Any
    handle: Any


@contextmanager
def opened(header: SourceHeader, handle: AbstractContextManager[Any]) -> Iterator[Opened]:
    """The ``_open`` hook of a reader whose state is one handle that closes itself.

    Parameters
    ----------
    header : SourceHeader
        What the reader's header parse returned; its ``private`` becomes ``layout``.
    handle : context manager
        Yields the open handle and closes it on exit (a file object, ``contextlib.closing``).

    Yields
    ------
    Opened
        Path, layout and handle, for the reader's ``_read`` and ``_frames`` hooks.
    """
    with handle as h:
        yield Opened(header.path, header.private, h)


def open_binary(path: Path) -> BinaryIO:
    """Open ``path`` for plain binary reads (formats aetool parses itself: binary, WAV).

    Parameters
    ----------
    path : Path
        The source file.

    Returns
    -------
    BinaryIO
        The open file; one that cannot be opened is a :class:`FormatError` naming it.
    """
    with library_errors(path, "cannot open"):
        return open(path, "rb")


def _column(header: SourceHeader, ch: SourceChannel) -> int:
    if ch.index is None:  # interleaved formats number every column
        raise FormatError(f"{header.path}: channel {ch.name!r} has no column index")
    return ch.index


def _check_length(header: SourceHeader, ch: SourceChannel, got: int) -> None:
    if got != ch.n_samples:
        raise FormatError(
            f"{header.path}: channel {ch.name!r}: {got} of {ch.n_samples} samples in the file "
            "(truncated, or changed since its header was read?)"
        )


def _guarded(path: Path, what: str, blocks: Iterator[_T]) -> Iterator[_T]:
    """``blocks``, with what the library raises while producing one turned into one line."""
    while True:
        with library_errors(path, what):
            item = next(blocks, _END)
        if item is _END:
            return
        yield item


def one_line(exc: BaseException) -> str:
    """A library exception as one short line (their messages can span lines).

    Parameters
    ----------
    exc : BaseException
        The exception.

    Returns
    -------
    str
        ``"<ExceptionType>: <message, white space folded, at most 200 characters>"``.
    """
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:200]}" if text else type(exc).__name__


@contextmanager
def library_errors(path: Path, what: str) -> Iterator[None]:
    """Turn whatever a third-party library raises inside the block into one line.

    aetool's own :class:`InputError` passes unchanged; anything else becomes
    :class:`FormatError` ``"<path>: <what> (<ExceptionType>: <message>)"``.

    Parameters
    ----------
    path : Path
        The file being read, named first in the message.
    what : str
        What was being done, e.g. ``"corrupt MDF file"`` or ``"cannot read channel 'x'"``.

    Yields
    ------
    None
        The block runs inside.
    """
    try:
        yield
    except InputError:
        raise
    except Exception as exc:
        raise FormatError(f"{path}: {what} ({one_line(exc)})") from exc


def rate_from_step(step_s: float) -> float:
    """Sample rate from a sample interval, snapped to a whole number of Hz when the interval
    is that rate's reciprocal to within floating-point rounding.

    Parameters
    ----------
    step_s : float
        Sample interval [s], > 0.

    Returns
    -------
    float
        Sample rate [Hz]: a stored increment of 1e-5 s gives 100000.0, not 99999.99999999999.
    """
    fs = 1.0 / float(step_s)
    nearest = round(fs)
    return float(nearest) if nearest > 0 and abs(fs - nearest) <= 1e-9 * fs else fs


def single_rate_shape(fmt: str, signals: Sequence[Signal]) -> tuple[int, float]:
    """Length and rate shared by all ``signals``, for formats with one time base.

    Parameters
    ----------
    fmt : str
        Format name, for the message.
    signals : sequence of Signal
        What is to be written.

    Returns
    -------
    tuple of (int, float)
        ``(n_samples, fs_hz)``: samples per channel and sample rate [Hz]. ``ValueError`` (a
        programming error of the caller, not bad user input) when there is nothing to write or
        the signals differ in length or rate.
    """
    if not signals:
        raise ValueError(f"{fmt}: nothing to write (no signals)")
    n, fs = len(signals[0].data), signals[0].fs_hz
    for s in signals:
        if len(s.data) != n or s.fs_hz != fs:
            raise ValueError(
                f"{fmt}: signal {s.name!r} has {len(s.data)} samples at {s.fs_hz} Hz; all signals "
                f"must share {n} samples at {fs} Hz"
            )
    return n, fs


def read_block(
    fh: Any, path: Path, offset: int, dtype: np.dtype, count: int, out: np.ndarray | None = None
) -> np.ndarray:
    """Read exactly ``count`` items of ``dtype`` at byte ``offset`` of the open file ``fh``.

    Plain reads, not a memory map: pages of a mapping held for a whole pass count in the
    process's resident memory, so streaming a 2 GB file through one map looks like 2 GB RSS.

    Parameters
    ----------
    fh : binary file
        Open for reading, seekable.
    path : Path
        The file's name, for the message.
    offset : int
        Byte position of the first item.
    dtype : numpy.dtype
        Item type as stored (byte order included).
    count : int
        Number of items.
    out : numpy.ndarray or None
        A buffer of at least ``count`` items of ``dtype`` to fill: a reader that streams
        reuses one, as a fresh large array per block costs a page fault per 4 KiB page.

    Returns
    -------
    numpy.ndarray
        ``count`` items (a view of ``out`` when given). A short read (the file was truncated
        after its header was parsed) is a :class:`FormatError`.
    """
    dtype = np.dtype(dtype)
    if out is None or out.dtype != dtype or out.size < count:
        out = np.empty(count, dtype=dtype)
    target = out[:count]
    fh.seek(offset)
    got = fh.readinto(target.data.cast("B"))
    if got != count * dtype.itemsize:
        raise FormatError(
            f"{path}: file ends early ({got // dtype.itemsize} of {count} values at byte {offset})"
        )
    return target


def check_regular_file(path: Path) -> None:
    """Refuse at once what is not a regular file (after following symlinks).

    A FIFO would block the first read forever, a device never ends, a directory is no recording.

    Parameters
    ----------
    path : Path
        The file given; :class:`FormatError` naming it and what it is otherwise.
    """
    import stat

    try:
        mode = Path(path).stat().st_mode
    except FileNotFoundError:
        raise FormatError(f"{path}: no such file") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if stat.S_ISREG(mode):
        return
    kind = (
        "a directory"
        if stat.S_ISDIR(mode)
        else "a FIFO (named pipe)"
        if stat.S_ISFIFO(mode)
        else "a device"
        if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
        else "a socket"
        if stat.S_ISSOCK(mode)
        else "not a regular file"
    )
    raise FormatError(f"{path}: is {kind}, not a regular file; give a recording file")


def check_file(path: Path, is_format: bool, what: str, min_bytes: int = 1) -> None:
    """The checks every reader makes before handing a file to its library.

    Parameters
    ----------
    path : Path
        The file: it must exist, be a regular file and not be empty.
    is_format : bool
        Result of the format's content probe.
    what : str
        The message when the probe failed (``"not a TDMS file (no 'TDSm' lead-in)"``).
    min_bytes : int
        Smallest size [bytes] a valid file of the format can have (its fixed header).
    """
    check_regular_file(path)
    size = path.stat().st_size
    require(path, size > 0, "file is empty")
    require(path, is_format, what)
    require(path, size >= min_bytes, f"truncated file ({size} bytes, shorter than a header)")


def require(path: Path, condition: bool, message: str) -> None:
    """Raise :class:`FormatError` ``"<path>: <message>"`` unless ``condition`` holds.

    Parameters
    ----------
    path : Path
        The file the condition is about.
    condition : bool
        What must hold.
    message : str
        What is wrong when it does not.
    """
    if not condition:
        raise FormatError(f"{path}: {message}")
