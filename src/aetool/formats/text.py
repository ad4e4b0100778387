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

Reading is chunked with ``pandas.read_csv(chunksize=..., engine="c")``: :meth:`read_header` scans
only the time column (or the first column) to count rows and check the time axis, and
:meth:`TextReader.iter_chunks` parses the channel columns block by block, yielding all channels
of one block together. Channels are float64: a column's type cannot be known before the whole
file is read, and float64 holds every integer below 2**53 exactly, so integer-valued columns
(ADC codes, TTL levels) keep their values. Empty fields and ``nan`` parse as NaN, ``inf`` as
infinity; both are kept (the store records runs of non-finite samples).
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterator, Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from aetool.errors import FormatError
from aetool.formats.base import (
    DEFAULT_CHUNK_SAMPLES,
    Chunk,
    FormatReader,
    Signal,
    SourceChannel,
    SourceHeader,
    rate_from_step,
    single_rate_shape,
)

SNIFF_BYTES = 64 << 10
SNIFF_LINES = 50
#: rows per block of a one-column scan (8 MiB of float64)
SCAN_ROWS = 1 << 20
#: rows of the time column that read_header checks (the rest is checked while streaming)
HEAD_ROWS = 1 << 16
#: bytes of parsed float64 values per block in iter_chunks
BLOCK_BYTES = 64 << 20
#: rows per parsed block at most: pandas' C parser is fastest on blocks of ~2**18 rows (it
#: concatenates its internal pieces for larger ones; measured 15-20 % faster than 2**21)
MAX_BLOCK_ROWS = 1 << 18
#: jitter and gap limits of a time column, relative to the median step
JITTER = 0.01
GAP = 1.5

_TIME_NAME = re.compile(
    r"^\s*(t|time|times|zeit|timestamp|time_?stamp|seconds|sec)"
    r"\s*[_ ]?\s*[\[\(]?\s*(s|sec|ms|us|µs|μs|ns)?\s*[\]\)]?\s*$",
    re.IGNORECASE,
)
_UNIT_SECONDS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9}


def time_unit(name: str) -> float | None:
    """Seconds per unit of a column whose name looks like time (``"Time [ms]"`` → 1e-3)."""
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
    if (
        sep == ";"
        and any("," in f for f in sample)
        and all(_is_number(f, ",") or not f.strip() for f in sample)
    ):
        decimal = ","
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


class TextReader(FormatReader):
    """Delimited text (``.csv``, ``.txt``, ``.tsv``, ``.dat``), one row per sample."""

    name: ClassVar[str] = "csv"
    extensions: ClassVar[tuple[str, ...]] = (".csv", ".txt", ".tsv", ".dat")
    description: ClassVar[str] = "delimited text: comma, tab, semicolon or whitespace"
    writable: ClassVar[bool] = True
    single_rate: ClassVar[bool] = True

    def can_read(self, path: Path) -> bool:
        """True for text whose first lines split into columns (a header allowed)."""
        try:
            return sniff(Path(path))["n_cols"] >= 1
        except Exception:  # a probe never raises
            return False

    # ------------------------------------------------------------------ parsing helpers

    def _reader(self, path: Path, info: Mapping[str, Any], *, stream: bool, **extra: Any):
        """``pandas.read_csv`` with the sniffed dialect.

        Streaming reads let pandas take the header row (``header=0``: cheaper than passing
        ``names``); range reads skip straight to their first row without one. Columns are
        always addressed by position (``usecols`` of indices).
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
        }
        if stream:
            kwargs["skiprows"] = info["preamble"]
            kwargs["header"] = 0 if info["header"] is not None else None
        else:
            kwargs["header"] = None
        kwargs.update(extra)
        try:
            return pd.read_csv(path, **kwargs)
        except (ValueError, OSError, pd.errors.ParserError) as exc:
            raise FormatError(f"{path}: cannot parse as delimited text ({_one_line(exc)})") from exc

    def _blocks(
        self, path: Path, info: Mapping[str, Any], rows: int, usecols: list[int], nrows: int
    ) -> Iterator[tuple[int, list[np.ndarray]]]:
        """(first row, one float64 array per column in usecols order); errors name the line."""
        import pandas as pd

        reader = self._reader(path, info, stream=True, chunksize=rows, usecols=usecols, nrows=nrows)
        row = 0
        with reader:
            while True:
                try:
                    df = next(reader)
                except StopIteration:
                    return
                except (ValueError, pd.errors.ParserError) as exc:
                    raise FormatError(
                        f"{path}: cannot parse the rows from line {info['skip'] + row + 1} on "
                        f"({_one_line(exc)})"
                    ) from exc
                # one contiguous float64 array per column (pandas keeps one block per column)
                yield (
                    row,
                    [np.ascontiguousarray(df.iloc[:, k].to_numpy()) for k in range(df.shape[1])],
                )
                row += len(df)

    def _count_rows(self, path: Path, info: Mapping[str, Any]) -> int:
        """Data rows: newlines counted in 16 MiB blocks (no parsing), less blank lines at the end.

        Blank lines inside the data are rows too (``skip_blank_lines=False``): a missing row
        parses as NaN (the store masks it), and in the time column it is reported by line.
        """
        newlines, last = 0, b""
        buffer = bytearray(16 << 20)  # one reused buffer: fresh 16 MiB objects cost page faults
        view = memoryview(buffer)
        with open(path, "rb", buffering=0) as fh:
            while n := fh.readinto(buffer):
                block = view[:n]
                newlines += buffer.count(b"\n", 0, n)
                tail = bytes(block[-SNIFF_BYTES:])
                last = (last + tail)[-SNIFF_BYTES:] if n < SNIFF_BYTES else tail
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

    def _last_time(self, path: Path, info: Mapping[str, Any], t_idx: int, n: int) -> float:
        """The time on the last data row, from the file's last 64 KiB."""
        size = path.stat().st_size
        with open(path, "rb") as fh:
            fh.seek(max(0, size - SNIFF_BYTES))
            tail = fh.read().decode(info["encoding"], errors="replace")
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

    def read_header(self, path: Path, options: Mapping[str, Any] | None = None) -> SourceHeader:
        """Dialect, channels, row count and time base.

        The row count comes from counting newlines (no parsing); the time base from the first
        and last time stamps, and the first :data:`HEAD_ROWS` rows of the time column are
        checked for uniformity here. The rest of the time column is checked while
        :meth:`iter_chunks` streams (``aetool ingest`` fails before writing anything), so
        ingesting costs one parse of the file, not two.
        """
        path = Path(path)
        if not path.is_file():
            raise FormatError(f"{path}: no such file")
        info = sniff(path)
        if info["header"] is not None:
            names = _unique(info["header"])
        else:
            names = [str(i) for i in range(info["n_cols"])]
        time_opts = dict((options or {}).get("time") or {})
        fs_given = time_opts.get("fs_hz")
        if fs_given is not None and (
            isinstance(fs_given, bool) or not isinstance(fs_given, int | float) or not fs_given > 0
        ):
            raise FormatError(f"{path}: [time] fs_hz = {fs_given!r}: expected a sample rate > 0 Hz")
        t_idx, t_unit = self._time_column(path, info, names, time_opts)
        n = self._count_rows(path, info)
        if n <= 0:
            raise FormatError(f"{path}: no data rows")
        t0 = 0.0
        if t_idx is not None:
            head = self._reader(path, info, stream=True, nrows=min(n, HEAD_ROWS), usecols=[t_idx])
            head = head.iloc[:, 0].to_numpy()
            t0 = float(head[0]) * t_unit
            if n < 2:
                if fs_given is None:
                    raise FormatError(
                        f"{path}: one data row: the time column gives no sample rate; set [time] fs_hz"
                    )
                fs = float(fs_given)
            else:
                t_last = self._last_time(path, info, t_idx, n) * t_unit
                if not t_last > t0:
                    raise FormatError(
                        f"{path}: time goes backwards or stands still: first row {t0:.9g} s, "
                        f"last row (line {info['skip'] + n}) {t_last:.9g} s"
                    )
                fs = rate_from_step((t_last - t0) / (n - 1))
                if fs_given is not None and abs(fs - fs_given) > 0.01 * fs_given:
                    raise FormatError(
                        f"{path}: the time column gives {fs:.9g} Hz but [time] fs_hz = {fs_given}: "
                        "remove one of them"
                    )
            _TimeCheck(path, info["skip"], t_unit, 1.0 / fs).feed(0, head)
        else:
            fs = float(fs_given)  # _time_column guarantees it is there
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
        private = {"text": info, "rows": n, "time": (t_idx, t_unit, t0, fs)}
        return SourceHeader(
            path=path,
            format=self.name,
            channels=tuple(channels),
            start_time=start_time,
            reader_version=self.version(),
            attrs=attrs,
            private=private,
        )

    # ------------------------------------------------------------------ samples

    def read_range(self, header: SourceHeader, name: str, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` of one column (pandas skips to ``start`` without converting)."""
        ch = header.channel(name)
        info = header.private["text"]
        stop = min(stop, header.private["rows"])
        if stop <= start:
            return np.empty(0, dtype=np.float64)
        t_idx, t_unit, _, fs = header.private["time"]
        cols = sorted({ch.index} | ({t_idx} if t_idx is not None else set()))
        df = self._reader(
            header.path,
            info,
            stream=False,
            skiprows=info["skip"] + start,
            nrows=stop - start,
            usecols=cols,
        )
        block = df.to_numpy(dtype=np.float64).T
        if block.shape[1] != stop - start:
            raise FormatError(
                f"{header.path}: file changed since its header was read ({block.shape[1]} rows at {start})"
            )
        if t_idx is not None:
            _TimeCheck(header.path, info["skip"], t_unit, 1.0 / fs).feed(
                start, block[cols.index(t_idx)]
            )
        return np.ascontiguousarray(block[cols.index(ch.index)])

    def iter_chunks(
        self,
        header: SourceHeader,
        names: Sequence[str] | None = None,
        chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
    ) -> Iterator[Chunk]:
        """All wanted channels of each block together; the time column is checked as it
        streams (a gap or step → :class:`FormatError` naming the line and the times)."""
        info = header.private["text"]
        names = self.wanted(header, names)
        wanted = [header.channel(n) for n in names]
        if not wanted:
            return
        t_idx, t_unit, _, fs = header.private["time"]
        cols = sorted({c.index for c in wanted} | ({t_idx} if t_idx is not None else set()))
        pos = {c: i for i, c in enumerate(cols)}
        check = (
            _TimeCheck(header.path, info["skip"], t_unit, 1.0 / fs) if t_idx is not None else None
        )
        rows = max(1, min(chunk_samples, MAX_BLOCK_ROWS, BLOCK_BYTES // (8 * len(cols))))
        total = 0
        for row, block in self._blocks(header.path, info, rows, cols, header.private["rows"]):
            if check is not None:
                check.feed(row, block[pos[t_idx]])
            for ch in wanted:
                yield Chunk(ch.name, row, block[pos[ch.index]])
            total = row + len(block[0])
        if total != header.private["rows"]:
            raise FormatError(
                f"{header.path}: {total} data rows, but {header.private['rows']} lines were "
                "counted (blank lines of spaces, or the file changed since its header was read)"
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
        delimiter
            ``","``, ``"\\t"``, ``";"`` or ``" "``.
        header
            Write the header row (channel names); without it, columns are read back as
            ``"0"``, ``"1"``, … and the time needs ``[time] source = 0`` (or ``fs_hz``).
        time_column
            Write the ``time_s`` column (else reading back needs ``[time] fs_hz``).
        """
        import pandas as pd

        path = Path(path)
        if delimiter not in (",", "\t", ";", " "):
            raise ValueError(f"csv: delimiter {delimiter!r}: expected ',', tab, ';' or ' '")
        n, fs = single_rate_shape("csv", signals)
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
        step = max(1, BLOCK_BYTES // (24 * len(columns)))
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
        t = t * self.unit if self.unit != 1.0 else t
        if self.last is not None:
            prev, cur, base = np.concatenate(([self.last], t[:-1])), t, row
        else:
            prev, cur, base = t[:-1], t[1:], row + 1  # base: row of cur[0]
        self.last = float(t[-1])
        d = cur - prev
        # one pass on the hot path: a NaN, a backward step, a gap and jitter all fail this test
        ok = np.abs(d - self.step) <= JITTER * self.step
        if ok.all() and (base > row or np.isfinite(t[0])):
            return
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
            f"{self.path}: {what} at line {self.skip + base + i + 1}: {prev[i]:.9g} s → "
            f"{cur[i]:.9g} s; aetool needs uniform sampling"
        )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
