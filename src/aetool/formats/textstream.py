"""Streaming numeric text: line-aligned byte blocks parsed on two threads.

The file is read in blocks of :data:`BLOCK_BYTES` that end at a line end (the cut line is
carried into the next block). Each block is parsed by the compiled kernel of
:mod:`aetool.formats._textparse` on a worker thread (the kernel releases the GIL), so parsing
runs on both cores while the caller writes the previous block; blocks come back in file
order. Memory is bounded: at most :data:`IN_FLIGHT` blocks are read ahead.

Lines the kernel does not parse (a quoted field, ``NA``, a word) go to ``foreign``, a callable
given by the reader that parses them as pandas would (``foreign(data, n_lines)`` →
``(n_wanted, n_lines)`` float64), at most :data:`FOREIGN_LINES` lines at a time before the
kernel takes over again.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aetool._cores import usable_cores
from aetool.errors import FormatError

#: bytes per parsed block (about 65 000 rows of four columns). Small enough that a block's
#: float64 array stays under numpy's 4 MiB huge-page threshold: zeroing fresh 2 MiB pages
#: cost more system time here than the parse gained from larger blocks (measured).
BLOCK_BYTES = 2 << 20
#: blocks read ahead of the consumer
IN_FLIGHT = 4
#: lines handed to pandas at a time when the kernel meets something it does not parse
FOREIGN_LINES = 4096
#: fields left to float() per kernel call before they are converted
SLOW_FIELDS = 1 << 14
#: bytes after a block's end in its buffer (the kernel's sentinel goes there)
PAD = 8
#: a longer line is no delimited text (a binary file that passed the probe, a corrupt file)
MAX_LINE_BYTES = 64 << 20

Foreign = Callable[[bytes, int], np.ndarray]


@dataclass(frozen=True)
class Dialect:
    """What the kernel needs to know of a file's text layout."""

    sep: str | None  # one character, or None for runs of blanks
    decimal: str
    n_cols: int  # fields per line
    line_bytes: float = 16.0  # typical bytes per line, newline included (sizes the blocks)


@dataclass
class _Block:
    """One parsed block: ``values[k, :rows]`` is the k-th wanted column."""

    rows: int
    values: np.ndarray
    error: tuple[str, int, str] | None = None  # (what, row in the block, detail)


def data_offset(path: Path, skip_lines: int) -> int:
    """Byte offset of the first data line.

    Parameters
    ----------
    path : Path
        The text file.
    skip_lines : int
        Lines before the data (preamble and header).

    Returns
    -------
    int
        Offset [bytes] of the line after the first ``skip_lines`` lines (after a UTF-8
        byte-order mark when there are none to skip).
    """
    if skip_lines == 0:
        with open(path, "rb") as fh:
            return 3 if fh.read(3) == b"\xef\xbb\xbf" else 0
    seen = 0
    offset = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            count = block.count(b"\n")
            if seen + count >= skip_lines:
                at = -1
                for _ in range(skip_lines - seen):
                    at = block.index(b"\n", at + 1)
                return offset + at + 1
            seen += count
            offset += len(block)
    return offset


def count_newlines(path: Path) -> int:
    """Number of ``\\n`` bytes in ``path``.

    Each half of the file is counted on its own thread (the kernel releases the GIL), each
    read in blocks into one reused buffer.

    Parameters
    ----------
    path : Path
        The text file.

    Returns
    -------
    int
        Line ends in the file.
    """
    size = path.stat().st_size
    threads = min(2, usable_cores()) if size > 4 * BLOCK_BYTES else 1
    bounds = [size * k // threads for k in range(threads + 1)]
    if threads == 1:
        return _count_range(path, 0, size)
    with ThreadPoolExecutor(threads) as pool:
        parts = pool.map(_count_range, [path] * threads, bounds[:-1], bounds[1:])
        return sum(parts)


def _count_range(path: Path, start: int, stop: int) -> int:
    from aetool.formats import _textparse as kernel

    buf = np.empty(4 * BLOCK_BYTES, dtype=np.uint8)  # reused: fresh pages cost a fault each
    view = buf.data
    count = 0
    with open(path, "rb", buffering=0) as fh:
        fh.seek(start)
        left = stop - start
        while left > 0 and (n := fh.readinto(view[: min(len(buf), left)])):
            count += int(kernel.count_newlines(buf, n))
            left -= n
    return count


class _Inline:
    """An executor that runs each task at once in the calling thread (for a few rows)."""

    def __enter__(self) -> _Inline:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def submit(self, fn: Callable[..., _Block], *args: object) -> Future[_Block]:
        future: Future[_Block] = Future()
        try:
            future.set_result(fn(*args))
        except BaseException as exc:
            future.set_exception(exc)
        return future


def iter_blocks(
    path: Path,
    dialect: Dialect,
    usecols: Sequence[int],
    nrows: int,
    offset: int,
    foreign: Foreign,
    first_line: int,
    block_bytes: int | None = None,
    threads: int | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Parse the data rows of ``path`` from byte ``offset``, block by block.

    Parameters
    ----------
    path : Path
        The text file.
    dialect : Dialect
        Separator, decimal mark and field count per line.
    usecols : sequence of int
        File columns to parse (0-based).
    nrows : int
        Rows to parse at most.
    offset : int
        Byte offset of row 0 (:func:`data_offset`).
    foreign : Foreign
        Parser of the lines the compiled kernel leaves (quoted fields, ``NA`` words):
        ``foreign(data, n_lines)`` returns their ``(len(usecols), n_lines)`` values as pandas
        reads them.
    first_line : int
        1-based line number of row 0, for messages.
    block_bytes : int or None
        Read size [bytes] (default :data:`BLOCK_BYTES`; smaller for a few rows).
    threads : int or None
        Parsing threads (default: up to two, no more than the cores this process may use,
        :func:`aetool._cores.usable_cores`; 0 parses in the calling thread, one block at a
        time, for a few rows).

    Yields
    ------
    tuple of (int, numpy.ndarray)
        ``(first row, values)``: ``values`` is a fresh ``(len(usecols), rows)`` float64 array
        whose k-th row is file column ``usecols[k]``.

    Raises
    ------
    FormatError
        A line with more fields than the first row, or lines pandas cannot parse either.
    """
    from aetool.formats import _textparse as kernel

    block_bytes = BLOCK_BYTES if block_bytes is None else block_bytes
    colmap = np.full(dialect.n_cols, -1, dtype=np.int64)
    for k, col in enumerate(usecols):
        colmap[col] = k
    sep = kernel.WHITESPACE if dialect.sep is None else ord(dialect.sep)
    dec = ord(dialect.decimal)

    # rows per byte, learnt from the blocks parsed so far: a block's array is sized from it
    # instead of counting its line ends first (a second pass over the bytes)
    density = [1.0 / max(1.0, dialect.line_bytes)]

    def parse(data: np.ndarray, size: int) -> _Block:
        cap = int(size * density[0] * 1.1) + 1024
        out = np.empty((len(usecols), cap), dtype=np.float64)
        slow = np.empty((SLOW_FIELDS, 4), dtype=np.int64)
        pos = row = 0
        while pos < size:
            if row == cap:  # denser than estimated: grow (rare after the first block)
                cap = row + int(kernel.count_newlines(data[pos:], size - pos)) + 1
                out = _grown(out, row, cap)
            status, pos, row, nslow = kernel.parse_rows(
                data, pos, size, sep, dec, colmap, out, row, cap, slow, 0
            )
            for start, stop, k, r in slow[:nslow]:
                text = data[start:stop].tobytes().decode("latin-1").strip()
                out[k, r] = float(text.replace(dialect.decimal, "."))
            if status == kernel.TOO_MANY:
                return _Block(row, out, ("fields", row, _line_text(data, pos, size)))
            if status == kernel.FOREIGN:
                stop = _line_end(data, pos, size, FOREIGN_LINES)
                span = data[pos:stop].tobytes()
                n = span.count(b"\n") + (not span.endswith(b"\n"))
                if row + n > cap:
                    cap = row + n + int((size - stop) * density[0] * 1.1) + 1024
                    out = _grown(out, row, cap)
                try:
                    out[:, row : row + n] = foreign(span, n)
                except FormatError as exc:
                    return _Block(row, out, ("foreign", row, str(exc)))
                pos, row = stop, row + n
        density[0] = max(density[0] * 0.5, row / max(1, size))  # follows the file, never to 0
        return _Block(row, out)

    if threads is None:
        threads = min(2, usable_cores())
    in_flight = IN_FLIGHT if threads else 1
    pending: deque[tuple[Future[_Block], np.ndarray]] = deque()
    free: list[np.ndarray] = []  # byte buffers no task holds any more
    done = 0  # rows yielded
    executor = ThreadPoolExecutor(threads) if threads else _Inline()
    with open(path, "rb", buffering=0) as fh, executor as pool:
        fh.seek(offset)
        carry = np.empty(0, dtype=np.uint8)  # the cut line at the end of the last block
        eof = False

        def submit() -> None:
            nonlocal carry, eof
            while True:
                if len(carry) > MAX_LINE_BYTES:
                    raise FormatError(
                        f"{path}: no line end in the {len(carry)} bytes after byte "
                        f"{fh.tell() - len(carry)}: not line-oriented text"
                    )
                # a line longer than half a block makes the block bigger, not the read wrong
                want = max(block_bytes, len(carry) + block_bytes // 2)
                buf = free.pop() if free else np.empty(block_bytes + PAD, dtype=np.uint8)
                if len(buf) < want + PAD:
                    buf = np.empty(want + PAD, dtype=np.uint8)
                size = len(carry)
                buf[:size] = carry
                view = buf.data
                while size < want and (n := fh.readinto(view[size:want])):
                    size += n
                eof = size < want
                end = size if eof else _after_last_newline(buf, size)
                carry = buf[end:size].copy()
                if end:
                    pending.append((pool.submit(parse, buf, end), buf))
                if end or eof:
                    return
                # no line end in the whole block yet: read on into a bigger one

        try:
            while not eof and len(pending) < in_flight:
                submit()
            while pending and done < nrows:
                future, buf = pending.popleft()
                block = future.result()
                free.append(buf)
                if block.error is not None:
                    what, row, detail = block.error
                    line = first_line + done + row
                    if what == "fields":
                        raise FormatError(
                            f"{path}: line {line} has more than the {dialect.n_cols} fields of "
                            f"the first row: {detail}"
                        )
                    raise FormatError(
                        f"{path}: cannot parse the rows from line {line} on ({detail})"
                    )
                rows = min(block.rows, nrows - done)
                if rows:
                    yield done, block.values[:, :rows]
                done += rows
                if not eof and (threads or done < nrows):  # inline: no block past the rows
                    submit()
        finally:  # also when the consumer stops early: queued blocks are not parsed
            for future, _ in pending:
                future.cancel()


def _after_last_newline(buf: np.ndarray, size: int) -> int:
    """Position after the last line end in ``buf[:size]``, or 0; searched from the end."""
    stop = size
    while stop > 0:
        start = max(0, stop - (1 << 16))
        at = buf[start:stop].tobytes().rfind(b"\n")
        if at >= 0:
            return start + at + 1
        stop = start
    return 0


def _grown(out: np.ndarray, rows: int, cap: int) -> np.ndarray:
    """A ``(k, cap)`` array holding the first ``rows`` columns of ``out``."""
    bigger = np.empty((out.shape[0], cap), dtype=out.dtype)
    bigger[:, :rows] = out[:, :rows]
    return bigger


def _line_end(data: np.ndarray, pos: int, size: int, lines: int) -> int:
    """Position after the ``lines``-th line end from ``pos`` (or ``size``)."""
    ends = np.flatnonzero(data[pos:size] == 10)
    return size if len(ends) < lines else pos + int(ends[lines - 1]) + 1


def _line_text(data: np.ndarray, pos: int, size: int) -> str:
    stop = _line_end(data, pos, min(size, pos + 200), 1)
    return repr(data[pos:stop].tobytes().decode("latin-1").rstrip("\r\n")[:80])
