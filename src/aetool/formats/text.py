"""Delimited text (CSV, TSV, semicolon, whitespace) with or without a header row.

What is detected from the first lines (a 64 KiB sample, never the whole file):

- leading ``#`` lines are a preamble and skipped (a ``# aetool: {json}`` line written by
  :meth:`TextReader.write` carries start time, units and scaling);
- the delimiter: tab, semicolon or comma when every sampled line has the same non-zero count of
  it (in that order of preference, so ``1,5;2,5`` is semicolon-delimited with decimal comma),
  else runs of whitespace;
- a header row when any field of the first row is not a number; without one the channels are
  named ``"0"``, ``"1"``, … by column index.

Time comes from, in this order: the channel map's ``[time] source`` (a header name or 0-based
index, passed as ``options["time"]``); ``[time] fs_hz``; a column whose header looks like time
(``t``, ``time``, ``time_s``, ``Time [s]``, ``time_ms``, …; a ms/µs/ns unit in the name is
honoured). The time column is not a channel and must be uniform: strictly increasing, no step
larger than 1.5× the median step (a gap), no step off the median by more than 1 % (jitter).
``fs_hz`` is ``(n - 1) / (t_last - t_first)`` — on a validated uniform axis this is the median
step's rate, less sensitive to the rounding of printed times — snapped to a whole number of Hz
when it is within 1e-9 of one (printed time stamps cannot carry more).

Reading streams line-aligned byte blocks through a compiled parser on two threads
(:mod:`aetool.formats.textstream`); lines it does not parse (quoted fields, ``NA``, words) are
handed to ``pandas.read_csv``, so what is read is what pandas reads, with numbers correctly
rounded (equal to Python's ``float()``). :meth:`read_header` counts rows by counting line ends
(no parsing) and checks the head of the time column; :meth:`TextReader.iter_chunks` parses the
channel columns block by block, yielding all channels of one block together and checking the
rest of the time column as it goes. Channels are float64: a column's type cannot be known
before the whole file is read, and float64 holds every integer below 2**53 exactly, so
integer-valued columns (ADC codes, TTL levels) keep their values. Empty fields and ``nan``
parse as NaN, ``inf`` as infinity; both are kept (the store records runs of non-finite samples).
"""

from __future__ import annotations

import csv
import io
import json
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base, textstream
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

SNIFF_BYTES = 64 << 10
SNIFF_LINES = 50
#: rows of the time column that read_header checks (the rest is checked while streaming)
HEAD_ROWS = 1 << 13
#: bytes read per block for a few rows (the header's look at the time column, read_range)
SMALL_BLOCK = 1 << 20
#: bytes per block of values written by TextReader.write
WRITE_BLOCK = 64 << 20
#: jitter and gap limits of a time column, relative to the median step
JITTER = 0.01
GAP = 1.5

_TIME_NAME = re.compile(
    r"^\s*(t|time|times|zeit|timestamp|time_?stamp|seconds|sec)"
    r"\s*[_ ]?\s*[\[\(]?\s*(s|sec|ms|us|µs|μs|ns)?\s*[\]\)]?\s*$",
    re.IGNORECASE,
)
#: what pandas reads as missing by default (besides "nan"), with the empty field
_NA_WORDS = {"", "NA", "N/A", "n/a", "NULL", "null", "None", "<NA>", "#N/A", "#NA", "-NaN", "-nan"}
_UNIT_SECONDS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9}


def time_unit(name: str) -> float | None:
    """Seconds per unit of a column whose name looks like time.

    Parameters
    ----------
    name : str
        A header field (``"t"``, ``"time_s"``, ``"Time [ms]"``, ...).

    Returns
    -------
    float or None
        Seconds per unit of the column (``"Time [ms]"`` → 1e-3), ``None`` when the name does
        not look like time.
    """
    m = _TIME_NAME.match(name)
    if not m:
        return None
    return _UNIT_SECONDS[(m.group(2) or "s").lower().replace("μ", "µ")]


def _is_number(field: str, decimal: str = ".") -> bool:
    text = field.strip()
    if decimal != ".":
        text = text.replace(decimal, ".")
    try:
        float(text)
    except ValueError:
        return False
    return True


def _split(line: str, sep: str | None) -> list[str]:
    if sep is None:
        return line.split()
    return next(csv.reader([line], delimiter=sep))


def sniff(path: Path) -> dict[str, Any]:
    """Delimiter, decimal mark, preamble, header and column count from the first lines.

    Parameters
    ----------
    path : Path
        The text file; only its first :data:`SNIFF_BYTES` are read.

    Returns
    -------
    dict
        ``sep`` (``None`` for runs of blanks), ``decimal``, ``encoding``, ``preamble`` and
        ``skip`` (lines before the header / the first data row), ``header`` (field names or
        ``None``), ``n_cols``, ``line_bytes`` (median line length [bytes]) and the ``# aetool:``
        ``meta``.

    Raises
    ------
    FormatError
        Empty file, binary content, no data rows.
    """
    try:
        with open(path, "rb") as fh:
            raw = fh.read(SNIFF_BYTES)
            more = bool(fh.read(1))
    except OSError as exc:
        raise FormatError(f"{path}: cannot read ({exc.strerror})") from exc
    if not raw.strip():
        raise FormatError(f"{path}: file is empty")
    if b"\0" in raw:
        raise FormatError(f"{path}: not a text file (contains NUL bytes)")
    encoding = "utf-8-sig" if raw.startswith(b"\xef\xbb\xbf") else "utf-8"
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        if more and exc.start > len(raw) - 4:
            text = raw[: exc.start].decode(encoding)  # a character cut by the sample boundary
        else:
            encoding = "latin-1"  # Windows exports with "°C" or "µs" in the header
            text = raw.decode(encoding)
    # split on "\n" only, as pandas counts lines (str.splitlines also splits on \x0c, \x1c, ...)
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    if not more and lines and lines[-1] == "":
        lines = lines[:-1]
    if more and lines:
        lines = lines[:-1]  # the last sampled line may be cut
    preamble: list[str] = []
    skip = 0
    for line in lines:
        if line.startswith("#") or not line.strip():
            if line.startswith("#"):
                preamble.append(line[1:].strip())
            skip += 1
        else:
            break
    body = [ln for ln in lines[skip : skip + SNIFF_LINES] if ln.strip()]
    if not body:
        raise FormatError(f"{path}: no data rows (only comments or blank lines)")
    sep: str | None = None
    for cand in ("\t", ";", ","):
        counts = {ln.count(cand) for ln in body}
        if len(counts) == 1 and counts.pop() > 0:
            sep = cand
            break
    if sep is None and len(body[0].split()) <= 1:
        sep = ","  # a single column
    try:
        first = _split(body[0], sep)
        data_lines = body[1:] if len(body) > 1 else body
        sample = _split(data_lines[0], sep)
    except csv.Error as exc:
        raise FormatError(f"{path}: cannot split line {skip + 1} ({exc})") from exc
    decimal = "."
    if sep == ";":
        # the first sampled row of numbers with a comma decides (rows of integers before it
        # have none; the first row may be the header)
        for line in body:
            try:
                fields = _split(line, sep)
            except csv.Error:
                break
            numbers = all(_is_number(f, ",") or f.strip() in _NA_WORDS for f in fields)
            if numbers and any("," in f for f in fields):
                decimal = ","
                break
            if not numbers and line is not body[0]:
                break
    has_header = any(f.strip() and not _is_number(f, decimal) for f in first)
    if not has_header:
        sample = first
    n_cols = len(first) if has_header else len(sample)
    if has_header and len(body) == 1:
        raise FormatError(f"{path}: a header row and no data rows")
    # pandas drops surplus fields silently when usecols is given: check the sampled rows here
    for k, line in enumerate(lines[skip:][:SNIFF_LINES]):
        if line.strip():
            try:
                count = len(_split(line, sep))
            except csv.Error:
                continue
            if count > n_cols:
                raise FormatError(
                    f"{path}: line {skip + k + 1} has {count} fields, the first row has {n_cols}"
                )
    lengths = sorted(len(ln) + 1 for ln in lines[skip + 1 :][:SNIFF_LINES] if ln.strip())
    meta: dict[str, Any] = {}
    for line in preamble:
        if line.startswith("aetool:"):
            try:
                meta = json.loads(line[len("aetool:") :])
            except json.JSONDecodeError as exc:
                raise FormatError(f"{path}: corrupt '# aetool:' preamble line ({exc})") from exc
    return {
        "sep": sep,
        "decimal": decimal,
        "encoding": encoding,
        "preamble": skip,  # comment and blank lines before the header (or the data)
        "skip": skip + (1 if has_header else 0),  # lines before the first data row
        "header": [f.strip() for f in first] if has_header else None,
        "n_cols": n_cols,
        "line_bytes": float(lengths[len(lengths) // 2]) if lengths else 16.0,
        "meta": meta if isinstance(meta, dict) else {},
    }


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for i, name in enumerate(names):
        name = name or str(i)
        if name in seen:
            seen[name] += 1
            name = f"{name}_{seen[name]}"
        seen.setdefault(name, 1)
        out.append(name)
    return out


@dataclass(frozen=True)
class _Layout:
    """What the header found: the file, its sniffed dialect (:func:`sniff`), the data row
    count, the time column (index, seconds per unit; ``None`` without one) and the rate [Hz]."""

    path: Path
    info: Mapping[str, Any]
    rows: int
    time_column: int | None
    time_unit: float
    fs_hz: float


class TextReader(
    FormatReader,
    name="csv",
    extensions=(".csv", ".txt", ".tsv", ".dat"),
    description="delimited text: comma, tab, semicolon or whitespace",
    writable=True,
    single_rate=True,
    reads_ahead=True,
):
    """Delimited text (``.csv``, ``.txt``, ``.tsv``, ``.dat``), one row per sample."""

    def _probe(self, path: Path) -> bool:
        # text whose first lines split into columns (a header allowed)
        try:
            return sniff(path)["n_cols"] >= 1
        except Exception:  # a probe never raises
            return False

    # ------------------------------------------------------------------ parsing helpers

    def _reader(self, source: Any, info: Mapping[str, Any], **extra: Any) -> Any:
        """``pandas.read_csv`` of ``source`` (lines without a header) with the sniffed dialect.

        Raises
        ------
        FormatError
            Without the file's name: the caller knows where the lines came from.
        """
        import pandas as pd

        kwargs: dict[str, Any] = {
            "sep": r"\s+" if info["sep"] is None else info["sep"],
            "engine": "c",
            "encoding": info["encoding"],
            "decimal": info["decimal"],
            "dtype": np.float64,
            # a blank line is a row (NaN): row numbers stay line numbers, counts stay counts
            "skip_blank_lines": False,
            "header": None,
        }
        kwargs.update(extra)
        try:
            return pd.read_csv(source, **kwargs)
        except (ValueError, OSError, pd.errors.ParserError) as exc:
            raise FormatError(_one_line(exc)) from exc

    def _stream(
        self,
        path: Path,
        info: Mapping[str, Any],
        usecols: list[int],
        nrows: int,
        start: int = 0,
        block_bytes: int | None = None,
        threads: int | None = None,
    ) -> Iterator[tuple[int, np.ndarray]]:
        """(first row, ``(len(usecols), rows)`` float64) blocks of data rows ``start`` on."""
        dialect = textstream.Dialect(
            info["sep"], info["decimal"], info["n_cols"], info.get("line_bytes", 16.0)
        )

        def foreign(data: bytes, n_lines: int) -> np.ndarray:
            # lines the compiled parser leaves alone: pandas reads them as it would the file
            names = list(range(info["n_cols"]))
            df = self._reader(io.BytesIO(data), info, usecols=usecols, names=names)
            if len(df) != n_lines:
                raise FormatError(f"{len(df)} rows in {n_lines} lines: lines of blanks?")
            return df.to_numpy(dtype=np.float64).T

        offset = textstream.data_offset(path, info["skip"] + start)
        first_line = info["skip"] + start + 1
        for row, values in textstream.iter_blocks(
            path, dialect, usecols, nrows, offset, foreign, first_line, block_bytes, threads
        ):
            yield start + row, values

    @staticmethod
    def _tail(path: Path) -> bytes:
        """The file's last 64 KiB (its last lines: the row count's end and the last time)."""
        size = path.stat().st_size
        with open(path, "rb") as fh:
            fh.seek(max(0, size - SNIFF_BYTES))
            return fh.read()

    def _count_rows(self, path: Path, info: Mapping[str, Any], last: bytes) -> int:
        """Data rows: line ends counted (no parsing), less blank lines at the end (``last``
        is the file's tail).

        Blank lines inside the data are rows too (``skip_blank_lines=False``): a missing row
        parses as NaN (the store masks it), and in the time column it is reported by line.
        """
        newlines = textstream.count_newlines(path)
        # lines up to and including the last one with content; trailing blank lines are no rows
        content = last.rstrip(b" \t\r\n")
        return newlines - last[len(content) :].count(b"\n") + 1 - info["skip"]

    def _time_column(
        self, path: Path, info: Mapping[str, Any], names: list[str], opts: Mapping[str, Any]
    ) -> tuple[int | None, float]:
        """Index of the time column (or None) and seconds per unit of it."""
        source = opts.get("source")
        if source is not None:
            if isinstance(source, bool) or not isinstance(source, int | str):
                raise FormatError(
                    f"{path}: [time] source = {source!r}: expected a column name or 0-based index"
                )
            if isinstance(source, int):
                if not 0 <= source < len(names):
                    raise FormatError(
                        f"{path}: [time] source = {source}: no column at index {source} "
                        f"(file has {len(names)} columns)"
                    )
                idx = source
            elif source in names:
                idx = names.index(source)
            else:
                raise FormatError(
                    f"{path}: [time] source = {source!r}: no such column (columns: {', '.join(names)})"
                )
            return idx, time_unit(names[idx]) or 1.0
        if "fs_hz" in opts:
            return None, 1.0
        if info["header"] is not None:
            for i, name in enumerate(names):
                unit = time_unit(name)
                if unit is not None:
                    return i, unit
        raise FormatError(
            f"{path}: no time column found and no sample rate given: set [time] fs_hz (or "
            "[time] source = the time column) in the channel map"
        )

    def _last_time(
        self, path: Path, info: Mapping[str, Any], t_idx: int, n: int, last: bytes
    ) -> float:
        """The time on the last data row, from the file's tail ``last``."""
        tail = last.decode(info["encoding"], errors="replace")
        lines = [ln for ln in tail.split("\n") if ln.strip()]
        line_no = info["skip"] + n
        try:
            fields = _split(lines[-1].rstrip("\r"), info["sep"])
            value = float(fields[t_idx].strip().replace(info["decimal"], "."))
        except (IndexError, ValueError, csv.Error) as exc:
            raise FormatError(
                f"{path}: cannot read the time on the last line ({line_no}): {lines[-1][:80]!r}"
            ) from exc
        return value

    # ------------------------------------------------------------------ header

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        """Dialect, channels, row count and time base.

        The row count comes from counting newlines (no parsing); the time base from the first
        and last time stamps, and the first :data:`HEAD_ROWS` rows of the time column are
        checked for uniformity here. The rest of the time column is checked while
        :meth:`iter_chunks` streams (``aetool ingest`` fails before writing anything), so
        ingesting costs one parse of the file, not two.
        """
        if not path.is_file():
            raise FormatError(f"{path}: no such file")
        info = sniff(path)
        if info["header"] is not None:
            names = _unique(info["header"])
        else:
            names = [str(i) for i in range(info["n_cols"])]
        time_opts = dict(options.get("time") or {})
        fs_given = time_opts.get("fs_hz")
        if fs_given is not None and (
            isinstance(fs_given, bool) or not isinstance(fs_given, int | float) or not fs_given > 0
        ):
            raise FormatError(f"{path}: [time] fs_hz = {fs_given!r}: expected a sample rate > 0 Hz")
        t_idx, t_unit = self._time_column(path, info, names, time_opts)
        last = self._tail(path)
        n = self._count_rows(path, info, last)
        if n <= 0:
            raise FormatError(f"{path}: no data rows")
        if n >= 2 and last[-1:] not in (b"\n", b"\r") and b"\n" in last:
            # no line end after the last row: a file cut short mid-row (14494 would be kept as
            # 1449), so the row is dropped and said so
            n -= 1
            last = last[: last.rfind(b"\n") + 1]
            warnings.warn(
                f"{path}: the last line has no line end (file cut short?): its partial row "
                f"(line {info['skip'] + n + 1}) is dropped",
                stacklevel=3,
            )
        t0 = 0.0
        if t_idx is not None:
            head = self._read_rows(path, info, [t_idx], 0, min(n, HEAD_ROWS))[0]
            t0 = float(head[0]) * t_unit
            if n < 2:
                if fs_given is None:
                    raise FormatError(
                        f"{path}: one data row: the time column gives no sample rate; set [time] fs_hz"
                    )
                fs = float(fs_given)
            else:
                t_last = self._last_time(path, info, t_idx, n, last) * t_unit
                if not t_last > t0:
                    raise FormatError(
                        f"{path}: time goes backwards or stands still: first row {t0:.9g} s, "
                        f"last row (line {info['skip'] + n}) {t_last:.9g} s"
                    )
                fs = base.rate_from_step((t_last - t0) / (n - 1))
                if fs_given is not None and abs(fs - fs_given) > 0.01 * fs_given:
                    raise FormatError(
                        f"{path}: the time column gives {fs:.9g} Hz but [time] fs_hz = {fs_given}: "
                        "remove one of them"
                    )
            _TimeCheck(path, info["skip"], t_unit, 1.0 / fs).feed(0, head)
        else:
            assert fs_given is not None  # _time_column raised without one
            fs = float(fs_given)
        meta = info["meta"]
        meta_ch = meta.get("channels") if isinstance(meta.get("channels"), dict) else {}
        channels = []
        for i, name in enumerate(names):
            if i == t_idx:
                continue
            m = meta_ch.get(name)
            m = m if isinstance(m, dict) else {}
            try:
                unit, scale, offset = (
                    str(m.get("unit", "")),
                    float(m.get("scale", 1.0)),
                    float(m.get("offset", 0.0)),
                )
            except (TypeError, ValueError) as exc:
                raise FormatError(
                    f"{path}: corrupt '# aetool:' preamble for channel {name!r} ({exc})"
                ) from exc
            channels.append(SourceChannel(name, "float64", n, fs, t0, unit, scale, offset, index=i))
        if not channels:
            raise FormatError(f"{path}: only a time column, no channels")
        start_time = None
        if meta.get("start_time"):
            try:
                start_time = datetime.fromisoformat(str(meta["start_time"]))
            except ValueError as exc:
                raise FormatError(
                    f"{path}: corrupt start_time in the '# aetool:' preamble ({exc})"
                ) from exc
        attrs = {
            "delimiter": {None: "whitespace", "\t": "tab"}.get(info["sep"], info["sep"]),
            "decimal": info["decimal"],
            "header_row": info["header"] is not None,
            "time_column": "" if t_idx is None else names[t_idx],
        }
        private = _Layout(path, info, n, t_idx, t_unit, fs)
        return self._source_header(path, channels, start_time, attrs, private)

    # ------------------------------------------------------------------ samples

    def _read_rows(
        self, path: Path, info: Mapping[str, Any], usecols: list[int], start: int, stop: int
    ) -> np.ndarray:
        """Rows ``start:stop`` of the columns ``usecols``, ``(len(usecols), rows)`` float64."""
        parts = [
            values
            for _, values in self._stream(
                path,
                info,
                usecols,
                stop - start,
                start,
                min(SMALL_BLOCK, textstream.BLOCK_BYTES),
                threads=0,
            )
        ]
        block = np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0] if parts else None
        if block is None or block.shape[1] != stop - start:
            got = 0 if block is None else block.shape[1]
            raise FormatError(
                f"{path}: file changed since its header was read ({got} rows at {start})"
            )
        return block

    def _open(self, header: SourceHeader) -> AbstractContextManager[_Layout]:
        return nullcontext(header.private)  # nothing stays open: each pass opens the file itself

    def _interleaved(self, header: SourceHeader) -> bool:
        return True

    def _check(self, lay: _Layout) -> _TimeCheck | None:
        if lay.time_column is None:
            return None
        return _TimeCheck(lay.path, lay.info["skip"], lay.time_unit, 1.0 / lay.fs_hz)

    def _read(self, state: _Layout, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        # rows start:stop of one column (line ends are counted to start, not parsed), with the
        # time column checked over them
        t_idx, index = state.time_column, int(channel.index or 0)
        cols = sorted({index} | ({t_idx} if t_idx is not None else set()))
        block = self._read_rows(state.path, state.info, cols, start, stop)
        check = self._check(state)
        if check is not None and t_idx is not None:
            check.feed(start, block[cols.index(t_idx)])
        return block[cols.index(index)]

    def _frames(
        self, state: _Layout, columns: Sequence[int], chunk_samples: int
    ) -> Iterator[tuple[int, Mapping[int, np.ndarray]]]:
        # all wanted columns of each parsed block together; the time column is checked as it
        # streams (a gap or step: FormatError naming the line and the times)
        t_idx = state.time_column
        cols = sorted(set(columns) | ({t_idx} if t_idx is not None else set()))
        pos = {c: i for i, c in enumerate(cols)}
        check = self._check(state)
        total = 0
        for row, block in self._stream(state.path, state.info, cols, state.rows):
            if check is not None and t_idx is not None:
                check.feed(row, block[pos[t_idx]])
            yield row, {c: block[pos[c]] for c in columns}
            total = row + block.shape[1]
        if total != state.rows:
            raise FormatError(
                f"{state.path}: {total} data rows, but {state.rows} lines were "
                "counted (the file changed since its header was read)"
            )

    # ------------------------------------------------------------------ writing

    def write(
        self,
        path: Path,
        signals: Sequence[Signal],
        start_time: datetime | None = None,
        *,
        delimiter: str = ",",
        header: bool = True,
        time_column: bool = True,
    ) -> list[Path]:
        """Write ``signals`` as delimited text, one row per sample.

        Values are written with Python's shortest round-trip repr (floats read back exactly;
        integers as integers). A ``# aetool: {json}`` first line keeps the start time and each
        channel's unit and scaling; a ``time_s`` first column (``i / fs``) keeps the rate.

        Parameters
        ----------
        path : Path
            The text file to write (UTF-8, ``\\n`` line ends).
        signals : sequence of Signal
            Sharing one sample rate [Hz] and length; names must be unique and not ``time_s``.
        start_time : datetime or None
            Kept in the ``# aetool:`` preamble line.
        delimiter : str
            ``","``, ``"\\t"``, ``";"`` or ``" "``.
        header : bool
            Write the header row (channel names); without it, columns are read back as
            ``"0"``, ``"1"``, … and the time needs ``[time] source = 0`` (or ``fs_hz``).
        time_column : bool
            Write the ``time_s`` column [s] (else reading back needs ``[time] fs_hz``).

        Returns
        -------
        list of Path
            ``[path]``.
        """
        import pandas as pd

        path = Path(path)
        if delimiter not in (",", "\t", ";", " "):
            raise ValueError(f"csv: delimiter {delimiter!r}: expected ',', tab, ';' or ' '")
        n, fs = base.single_rate_shape("csv", signals)
        names = [s.name for s in signals]
        if len(set(names)) != len(names) or (time_column and "time_s" in names):
            raise ValueError(f"csv: channel names must be unique and not 'time_s': {names}")
        if header and any(delimiter in nm or (delimiter == " " and not nm.strip()) for nm in names):
            raise ValueError(f"csv: a channel name contains the delimiter {delimiter!r}: {names}")
        meta = {
            "start_time": start_time.isoformat() if start_time else None,
            "channels": {
                s.name: {"unit": s.unit, "scale": float(s.scale), "offset": float(s.offset)}
                for s in signals
            },
        }
        columns = (["time_s"] if time_column else []) + names
        step = max(1, WRITE_BLOCK // (24 * len(columns)))
        with open(path, "w", encoding="utf-8", newline="") as fh:
            fh.write("# aetool: " + json.dumps(meta) + "\n")
            if header:
                fh.write(delimiter.join(columns) + "\n")
            for start in range(0, n, step):
                stop = min(start + step, n)
                block = {}
                if time_column:
                    block["time_s"] = np.arange(start, stop) / fs
                for s in signals:
                    block[s.name] = np.asarray(s.data[start:stop])
                frame = pd.DataFrame(block, columns=columns)
                frame.to_csv(fh, sep=delimiter, header=False, index=False, lineterminator="\n")
        return [path]


class _TimeCheck:
    """Streaming check that a time column steps uniformly by ``step`` seconds."""

    def __init__(self, path: Path, skip: int, unit: float, step: float):
        self.path, self.skip, self.unit, self.step = path, skip, unit, step
        self.last: float | None = None

    def feed(self, row: int, t: np.ndarray) -> None:
        """Check rows ``row : row + len(t)`` (continuing from the previous call)."""
        if len(t) == 0:
            return
        from aetool.formats._textparse import first_bad_step

        # one compiled pass on the hot path: a NaN, a backward step, a gap and jitter all fail
        prev = np.nan if self.last is None else self.last
        if first_bad_step(t, self.unit, prev, self.step, JITTER * self.step) < 0:
            self.last = float(t[-1]) * self.unit
            return
        # the failure, described from the plain arrays
        t = t * self.unit if self.unit != 1.0 else t
        if self.last is not None:
            before, cur, first = np.concatenate(([self.last], t[:-1])), t, row
        else:
            before, cur, first = t[:-1], t[1:], row + 1  # first: row of cur[0]
        d = cur - before
        ok = np.abs(d - self.step) <= JITTER * self.step
        if not np.isfinite(t).all():
            i = int(np.argmax(~np.isfinite(t)))
            raise FormatError(
                f"{self.path}: time column is not a number at line {self.skip + row + i + 1} ({t[i]})"
            )
        i = int(np.argmax(~ok))
        if d[i] <= 0:
            what = "time goes backwards or stands still"
        elif d[i] > GAP * self.step:
            what = f"gap in the time column (step > {GAP}× the step {self.step:.6g} s)"
        else:
            what = f"non-uniform time column (step differs from {self.step:.6g} s by more than {JITTER:.0%})"
        raise FormatError(
            f"{self.path}: {what} at line {self.skip + first + i + 1}: {before[i]:.9g} s → "
            f"{cur[i]:.9g} s; aetool needs uniform sampling"
        )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
