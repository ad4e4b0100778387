"""MATLAB ``.mat`` files: v5 (``scipy.io.loadmat``) and v7.3 (HDF5, through h5py).

What a ``.mat`` file must hold to be a recording (there is no standard; this is aetool's
convention, also in ``acquisition_formats/mat.md``):

- **channels**: every real numeric (or logical) variable that is a vector (``N×1``, ``1×N`` or
  1-D) with ``N > 1`` is a channel named after the variable; all must have the same length;
- or a **matrix** ``N × C`` (rows are samples, one column per channel; a matrix with more
  columns than rows is taken as ``C × N``) whose columns are the channels, named by a
  ``channel_names`` cell/char array of ``C`` names, else ``<var>_0``, ``<var>_1``, …;
- the **sample rate** from a scalar ``fs_hz``, ``fs`` or ``Fs`` (Hz), else from a time vector
  ``time_s``, ``time`` or ``t`` (seconds; uniformity checked as for CSV: increasing, no step
  beyond 1.5× the median, no jitter above 1 %; ``t0`` = its first value), else the channel
  map's ``[time] fs_hz``;
- optional ``units`` (cell/char array aligned with ``channel_names``; for vector channels
  ``channel_names`` then lists the variables the units belong to), ``scales`` and ``offsets``
  (numeric, aligned with ``channel_names``), ``start_time`` (ISO 8601 text).
Reserved names (the ones above) are never channels; other variables (structs, cells, text,
complex, sparse, scalars) are ignored and listed in the header's ``attrs["ignored"]``.

Laziness: v5 files cannot be read lazily — a variable is one (possibly compressed) element of
the file — so each channel variable is loaded whole, one variable at a time
(``loadmat(variable_names=[...])``), and a matrix once for all its columns. v7.3 files are HDF5
and are read lazily in blocks; MATLAB stores arrays column-major, so an ``N × C`` matrix appears
in HDF5 as ``C × N`` and one channel is one contiguous row.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

FS_NAMES = ("fs_hz", "fs", "Fs")
TIME_NAMES = ("time_s", "time", "t")
META_NAMES = ("channel_names", "units", "scales", "offsets", "start_time")
RESERVED = set(FS_NAMES) | set(TIME_NAMES) | set(META_NAMES)
#: MATLAB class → numpy dtype of the channels aetool takes
NUMERIC = {
    "double": "float64",
    "single": "float32",
    "int8": "int8",
    "int16": "int16",
    "int32": "int32",
    "int64": "int64",
    "uint8": "uint8",
    "uint16": "uint16",
    "uint32": "uint32",
    "uint64": "uint64",
    "logical": "uint8",
}
USERBLOCK = 512
JITTER = 0.01
GAP = 1.5


def mat_version(path: Path) -> str | None:
    """The MAT-file version from its 128-byte header.

    Parameters
    ----------
    path : Path
        The file to look at (unreadable counts as not a MAT-file).

    Returns
    -------
    str or None
        ``"5"``, ``"7.3"``, or ``None`` for anything else.
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(128)
    except OSError:
        return None
    if len(head) < 128 or not head.startswith(b"MATLAB "):
        return None
    if head[126:128] not in (b"IM", b"MI"):
        return None
    if head.startswith(b"MATLAB 7.3 MAT-file"):
        return "7.3"
    return "5" if head[124:126] in (b"\x00\x01", b"\x01\x00") else None


def _fail(path: Path, message: str) -> FormatError:
    return FormatError(f"{path}: {message}")


def _vector_length(shape: tuple[int, ...]) -> int | None:
    dims = [d for d in shape if d != 1]
    if len(shape) == 0 or len(dims) > 1:
        return None
    return dims[0] if dims else 1


def _texts(value: Any) -> list[str]:
    """Strings from a loadmat cell array / char array / str."""
    if isinstance(value, str):
        return [value]
    arr = np.asarray(value)
    if arr.dtype.kind == "U":
        return [str(s).rstrip() for s in arr.ravel()]
    out = []
    for item in arr.ravel():
        item = np.asarray(item)
        out.append("".join(str(s) for s in item.ravel()) if item.size else "")
    return out


def check_time(path: Path, t: np.ndarray, name: str) -> tuple[float, float]:
    """Sample rate and start of a uniform time vector.

    Parameters
    ----------
    path : Path
        The file, named in messages.
    t : numpy.ndarray
        Time stamps [s]: finite, increasing, no step beyond 1.5× the median, jitter ≤ 1 %.
    name : str
        The variable's name, named in messages.

    Returns
    -------
    tuple of (float, float)
        ``(fs_hz, t0_s)``: rate [Hz] (snapped to whole Hz within rounding) and first time
        stamp [s]; :class:`FormatError` naming the offending sample otherwise.
    """
    t = np.asarray(t, dtype=np.float64).ravel()
    if len(t) < 2:
        raise _fail(path, f"time vector {name!r} has {len(t)} sample(s): no sample rate")
    if not np.isfinite(t).all():
        i = int(np.argmax(~np.isfinite(t)))
        raise _fail(path, f"time vector {name!r} is not a number at sample {i} ({t[i]})")
    d = np.diff(t)
    step = float(np.median(d))
    for mask, what in (
        (d <= 0, "goes backwards or stands still"),
        (d > GAP * step, f"has a gap (step > {GAP}× the median step {step:.6g} s)"),
        (
            np.abs(d - step) > JITTER * step,
            f"is not uniform (step off the median {step:.6g} s by > 1 %)",
        ),
    ):
        if mask.any():
            i = int(np.argmax(mask))
            raise _fail(
                path,
                f"time vector {name!r} {what} at sample {i + 1}: {t[i]:.9g} s → {t[i + 1]:.9g} s",
            )
    fs = (len(t) - 1) / (t[-1] - t[0])
    nearest = round(fs)
    if nearest > 0 and abs(fs - nearest) <= 1e-9 * fs:
        fs = float(nearest)
    return fs, float(t[0])


# --------------------------------------------------------------------------- file access


class _V5:
    """v5 access through scipy: ``whosmat`` for the catalogue, one variable per load."""

    def __init__(self, path: Path):
        import scipy.io

        self.path = path
        self._sio = scipy.io
        _check_v5_elements(path)
        try:
            self.vars = {name: (tuple(shape), cls) for name, shape, cls in scipy.io.whosmat(path)}
        except Exception as exc:  # scipy raises ValueError, TypeError, OSError, zlib errors...
            raise _fail(path, f"corrupt or truncated MAT v5 file ({_one_line(exc)})") from exc

    def load(self, name: str) -> Any:
        try:
            return self._sio.loadmat(self.path, variable_names=[name], squeeze_me=False)[name]
        except Exception as exc:
            raise _fail(self.path, f"cannot load variable {name!r} ({_one_line(exc)})") from exc

    def text(self, name: str) -> list[str]:
        return _texts(self.load(name))

    def shape(self, name: str) -> tuple[int, ...]:
        """The MATLAB shape (rows, columns, ...)."""
        return self.vars[name][0]

    def cls(self, name: str) -> str:
        return self.vars[name][1]

    def close(self) -> None:
        pass  # nothing stays open: scipy opens the file for each load


def _check_v5_elements(path: Path) -> None:
    """Walk the top-level data elements: whosmat stops silently at a truncated one."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        fh.seek(126)
        order = "<" if fh.read(2) == b"IM" else ">"
        pos = 128
        while pos < size:
            if pos + 8 > size:
                raise _fail(
                    path, f"truncated MAT v5 file: {size - pos} stray bytes at offset {pos}"
                )
            fh.seek(pos)
            kind, nbytes = np.frombuffer(fh.read(8), dtype=f"{order}u4")
            end = pos + 8 + int(nbytes)
            if end > size:
                raise _fail(
                    path,
                    f"truncated MAT v5 file: the variable at offset {pos} declares {int(nbytes)} "
                    f"bytes but the file ends at {size}",
                )
            if kind not in (14, 15):
                raise _fail(
                    path,
                    f"corrupt MAT v5 file: top-level element of type {int(kind)} at offset {pos} "
                    "(expected a matrix or a compressed matrix)",
                )
            fh.seek(pos + 8)
            body = fh.read(int(nbytes))
            if kind == 15:
                body = _inflate(path, pos, body, size)
                if len(body) < 8:
                    raise _fail(
                        path,
                        f"corrupt MAT v5 file: compressed element at offset {pos} holds no matrix",
                    )
                inner_kind, inner_n = np.frombuffer(body[:8], dtype=f"{order}u4")
                if inner_kind != 14 or 8 + int(inner_n) > len(body):
                    raise _fail(
                        path,
                        f"corrupt MAT v5 file: compressed element at offset {pos} holds no whole matrix",
                    )
                body = body[8 : 8 + int(inner_n)]
            _check_matrix(path, pos, body, order, depth=0)
            if kind != 15:  # uncompressed elements are padded to 8 bytes
                end += -end % 8
            pos = end


#: MAT v5 data types (miINT8 ... miUTF32) and their item sizes in bytes (miUTF8: 1, variable)
_MI_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
_MI_NUMERIC = {1, 2, 3, 4, 5, 6, 7, 9, 12, 13}
#: how deep cells and structs may nest, and how many elements a cell or struct may declare
_MAX_DEPTH, _MAX_CHILDREN = 16, 1 << 20


def _inflate(path: Path, pos: int, body: bytes, file_size: int) -> bytes:
    """A compressed element's content, bounded (deflate expands at most about 1032:1)."""
    import zlib

    limit = max(1 << 20, 1100 * len(body))
    try:
        d = zlib.decompressobj()
        out = d.decompress(body, limit)
    except zlib.error as exc:
        raise _fail(
            path, f"corrupt MAT v5 file: compressed element at offset {pos} ({exc})"
        ) from None
    if d.unconsumed_tail:
        raise _fail(
            path,
            f"corrupt MAT v5 file: compressed element at offset {pos} expands beyond {limit} bytes",
        )
    return out


def _elements(path: Path, at: int, body: bytes, order: str) -> Iterator[tuple[int, bytes]]:
    """``(type, data)`` of the sub-elements of a matrix, each checked to fit its parent."""
    pos = 0
    while pos < len(body):
        if pos + 8 > len(body):
            raise _fail(
                path, f"corrupt MAT v5 file: matrix at offset {at}: a sub-element tag is cut off"
            )
        word, nbytes = (int(x) for x in np.frombuffer(body[pos : pos + 8], dtype=f"{order}u4"))
        if word >> 16:  # small element: type and size in one word, data in the next 4 bytes
            kind, nbytes, start, step = word & 0xFFFF, word >> 16, pos + 4, 8
            if nbytes > 4:
                raise _fail(
                    path,
                    f"corrupt MAT v5 file: matrix at offset {at}: small element of {nbytes} bytes",
                )
        else:
            kind, start = word, pos + 8
            step = 8 + nbytes + (-nbytes % 8)
        if kind not in _MI_SIZES and kind != 14:
            raise _fail(
                path,
                f"corrupt MAT v5 file: matrix at offset {at}: sub-element of unknown type {kind}",
            )
        if start + nbytes > len(body):
            raise _fail(
                path,
                f"corrupt MAT v5 file: matrix at offset {at}: a sub-element of {nbytes} bytes "
                "runs past its matrix",
            )
        yield kind, body[start : start + nbytes]
        pos += step


def _check_matrix(path: Path, at: int, body: bytes, order: str, depth: int) -> None:
    """Check a miMATRIX element's structure before scipy parses it: scipy's compiled reader
    trusts the tags and sizes, so one flipped byte there can crash the process."""
    if depth > _MAX_DEPTH:
        raise _fail(
            path, f"corrupt MAT v5 file: matrix at offset {at} nests deeper than {_MAX_DEPTH}"
        )
    if not body:
        return  # an empty matrix element (MATLAB writes these for empty cells)
    parts = iter(_elements(path, at, body, order))

    def take(what: str, kinds: set[int]) -> bytes:
        try:
            kind, data = next(parts)
        except StopIteration:
            raise _fail(path, f"corrupt MAT v5 file: matrix at offset {at} has no {what}") from None
        if kind not in kinds:
            raise _fail(path, f"corrupt MAT v5 file: matrix at offset {at}: {what} of type {kind}")
        return data

    flags = take("array flags", {6})
    if len(flags) != 8:
        raise _fail(
            path, f"corrupt MAT v5 file: matrix at offset {at}: array flags of {len(flags)} bytes"
        )
    word = int(np.frombuffer(flags[:4], dtype=f"{order}u4")[0])
    cls, is_complex = word & 0xFF, bool(word & 0x0800)
    if not 1 <= cls <= 17:
        raise _fail(path, f"corrupt MAT v5 file: matrix at offset {at}: unknown array class {cls}")
    dims_raw = take("dimensions", {5})
    if len(dims_raw) < 8 or len(dims_raw) % 4:
        raise _fail(
            path, f"corrupt MAT v5 file: matrix at offset {at}: dimensions of {len(dims_raw)} bytes"
        )
    dims = np.frombuffer(dims_raw, dtype=f"{order}i4")
    if (dims < 0).any():
        raise _fail(
            path, f"corrupt MAT v5 file: matrix at offset {at}: negative dimension {dims.tolist()}"
        )
    count = int(np.prod(dims.astype(object)))
    take("name", {1, 2})
    if 6 <= cls <= 15:  # numeric: the real (and imaginary) part hold exactly count items
        for part in ("real part", "imaginary part")[: 1 + is_complex]:
            kind, data = next(parts, (None, b""))
            if kind not in _MI_NUMERIC:
                raise _fail(
                    path, f"corrupt MAT v5 file: matrix at offset {at}: {part} of type {kind}"
                )
            if len(data) != count * _MI_SIZES[kind]:
                raise _fail(
                    path,
                    f"corrupt MAT v5 file: matrix at offset {at}: {part} of {len(data)} bytes for "
                    f"{count} values of {_MI_SIZES[kind]} bytes",
                )
    elif cls == 4:  # char
        kind, data = next(parts, (None, b""))
        if kind not in (1, 2, 3, 4, 16, 17, 18):
            raise _fail(path, f"corrupt MAT v5 file: matrix at offset {at}: text of type {kind}")
        if kind != 16 and len(data) != count * _MI_SIZES[kind]:
            raise _fail(
                path,
                f"corrupt MAT v5 file: matrix at offset {at}: text of {len(data)} bytes for {count} "
                "characters",
            )
    elif cls in (1, 2, 3):  # cell, struct, object: sub-matrices, checked in turn
        n_fields = 1
        if cls == 3:
            take("class name", {1, 2})
        if cls in (2, 3):
            length = take("field name length", {5})
            width = int(np.frombuffer(length[:4], dtype=f"{order}i4")[0]) if len(length) >= 4 else 0
            names = take("field names", {1, 2})
            if width <= 0 or len(names) % width:
                raise _fail(
                    path, f"corrupt MAT v5 file: matrix at offset {at}: field names do not fit"
                )
            n_fields = len(names) // width
        if count * n_fields > _MAX_CHILDREN:
            raise _fail(
                path, f"corrupt MAT v5 file: matrix at offset {at}: {count * n_fields} elements"
            )
        for _ in range(count * n_fields):
            kind, data = next(parts, (None, b""))
            if kind != 14:
                raise _fail(
                    path,
                    f"corrupt MAT v5 file: matrix at offset {at}: a cell or field of type {kind}",
                )
            _check_matrix(path, at, data, order, depth + 1)
    else:  # sparse and function handles: every sub-element has a known type and fits (checked)
        for _ in parts:
            pass


class _V73:
    """v7.3 access through h5py (lazy); shapes are reported in MATLAB order."""

    def __init__(self, path: Path):
        import h5py

        self.path = path
        try:
            self.file = h5py.File(path, "r")
        except OSError as exc:
            raise _fail(
                path, f"corrupt or truncated MAT v7.3 (HDF5) file ({_one_line(exc)})"
            ) from exc
        self.vars: dict[str, tuple[tuple[int, ...], str]] = {}
        for name, obj in self.file.items():
            if name.startswith("#") or not isinstance(obj, h5py.Dataset):
                continue
            cls = obj.attrs.get("MATLAB_class", b"")
            cls = cls.decode() if isinstance(cls, bytes) else str(cls)
            if obj.attrs.get("MATLAB_empty", 0):
                continue
            if obj.attrs.get("MATLAB_sparse") is not None or obj.dtype.names:
                cls = "complex" if obj.dtype.names else "sparse"
            self.vars[name] = (tuple(reversed(obj.shape)), cls)

    def close(self) -> None:
        self.file.close()

    def shape(self, name: str) -> tuple[int, ...]:
        return self.vars[name][0]

    def cls(self, name: str) -> str:
        return self.vars[name][1]

    def load(self, name: str) -> np.ndarray:
        return np.asarray(self.file[name][()]).T

    def text(self, name: str) -> list[str]:
        ds = self.file[name]
        cls = self.cls(name)
        try:
            if cls == "char":
                return [_h5_chars(ds[()])]
            if cls == "cell":
                out = []
                for ref in np.asarray(ds[()]).T.ravel():
                    item = self.file[ref]
                    out.append("" if item.attrs.get("MATLAB_empty", 0) else _h5_chars(item[()]))
                return out
        except (KeyError, ValueError, TypeError, OSError) as exc:
            raise _fail(
                self.path, f"cannot read text variable {name!r} ({_one_line(exc)})"
            ) from exc
        raise _fail(
            self.path, f"variable {name!r} is {cls}, expected a cell or char array of names"
        )


def _h5_chars(codes: np.ndarray) -> str:
    return "".join(chr(int(c)) for c in np.asarray(codes).T.ravel())


@contextmanager
def _mat_file(path: Path) -> Iterator[_V5 | _V73]:
    """The file's catalogue (and, for v7.3, the open HDF5 file), closed on exit."""
    version = mat_version(path)
    if version not in ("5", "7.3"):
        raise _fail(path, "not a MATLAB v5 or v7.3 MAT-file (no 'MATLAB 5.0/7.3 MAT-file' header)")
    mat = _V73(path) if version == "7.3" else _V5(path)
    try:
        yield mat
    finally:
        mat.close()


@dataclass(frozen=True)
class _Entry:
    """Where one channel lives: its variable, its column in the matrix (``None`` for a vector
    variable) and whether that matrix is stored ``C × N``."""

    var: str
    col: int | None
    transposed: bool


@dataclass
class _Open:
    """The open file, where each channel lives, and (v5) the one variable and the one channel
    column loaded at a time: v5 variables cannot be read in part."""

    path: Path
    mat: _V5 | _V73
    entries: Mapping[str, _Entry]
    var: str | None = None
    data: Any = None
    channel: str | None = None
    column: np.ndarray | None = None


# --------------------------------------------------------------------------- reader


class MatReader(
    FormatReader,
    name="mat",
    extensions=(".mat",),
    description="MATLAB MAT-file v5 (scipy) and v7.3 (HDF5)",
    writable=True,
    single_rate=True,
):
    """MATLAB ``.mat`` v5 and v7.3 holding channel vectors or an ``N × C`` matrix."""

    def _probe(self, path: Path) -> bool:
        return mat_version(path) is not None

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        if not path.is_file():
            raise FormatError(f"{path}: no such file")
        if path.stat().st_size == 0:
            raise FormatError(f"{path}: file is empty")
        with _mat_file(path) as mat:
            return self._parse(path, mat, options)

    def _parse(self, path: Path, mat: _V5 | _V73, options: Mapping[str, Any]) -> SourceHeader:
        version = "7.3" if isinstance(mat, _V73) else "5"
        names_meta = mat.text("channel_names") if "channel_names" in mat.vars else None
        vectors: list[tuple[str, int, str]] = []  # (variable, length, dtype)
        matrices: list[tuple[str, int, int, str]] = []  # (variable, rows, cols, dtype)
        ignored = []
        for var, (shape, cls) in mat.vars.items():
            if var in RESERVED:
                continue
            dtype = NUMERIC.get(cls)
            length = _vector_length(shape)
            if dtype is None or len(shape) > 2:
                ignored.append(var)
            elif length is not None and length > 1:
                vectors.append((var, length, dtype))
            elif length is None:
                matrices.append((var, shape[0], shape[1], dtype))
            else:
                ignored.append(var)  # scalars
        # complex v5 variables show as 'double' in whosmat; they are caught when loaded
        layout: list[dict[str, Any]] = []
        if len(matrices) > 1:
            raise _fail(
                path,
                f"{len(matrices)} matrices ({', '.join(m[0] for m in matrices)}): expected one "
                "N × C matrix of channels, or channel vectors",
            )
        if matrices:
            var, rows, cols, dtype = matrices[0]
            transposed = False
            if names_meta is not None and len(names_meta) == rows and rows != cols:
                transposed = True
            elif names_meta is None and cols > rows:
                transposed = True
            n, c = (cols, rows) if transposed else (rows, cols)
            if names_meta is not None and len(names_meta) != c:
                raise _fail(
                    path,
                    f"channel_names has {len(names_meta)} names but matrix {var!r} is "
                    f"{rows} × {cols} ({c} channels)",
                )
            labels = names_meta if names_meta is not None else [f"{var}_{j}" for j in range(c)]
            for j, label in enumerate(labels):
                layout.append(
                    {"name": label, "var": var, "col": j, "n": n, "dtype": dtype, "T": transposed}
                )
        for var, length, dtype in vectors:
            layout.append(
                {"name": var, "var": var, "col": None, "n": length, "dtype": dtype, "T": False}
            )
        if not layout:
            raise _fail(
                path,
                "no channels: expected numeric vectors of equal length or an N × C matrix "
                f"(variables: {', '.join(mat.vars) or 'none'})",
            )
        lengths = {e["n"] for e in layout}
        if len(lengths) > 1:
            detail = ", ".join(f"{e['name']}={e['n']}" for e in layout)
            raise _fail(path, f"channels of unequal length claim one sample rate ({detail})")
        n = lengths.pop()
        if len({e["name"] for e in layout}) != len(layout):
            raise _fail(path, "channel names repeat (channel_names vs variable names)")
        fs, t0 = self._rate(path, mat, n, options)
        # per-channel metadata aligned with channel_names
        meta: dict[str, dict[str, Any]] = {}
        if names_meta is not None:
            for key, kind in (("units", "text"), ("scales", "num"), ("offsets", "num")):
                if key not in mat.vars:
                    continue
                values = (
                    mat.text(key)
                    if kind == "text"
                    else [float(v) for v in np.asarray(mat.load(key), dtype=np.float64).ravel()]
                )
                if len(values) != len(names_meta):
                    raise _fail(
                        path,
                        f"{key} has {len(values)} entries, channel_names has {len(names_meta)}",
                    )
                for label, value in zip(names_meta, values):
                    meta.setdefault(label, {})[key] = value
        elif "units" in mat.vars and len(layout) == 1:
            meta[layout[0]["name"]] = {"units": mat.text("units")[0]}
        start_time = None
        if "start_time" in mat.vars:
            text = mat.text("start_time")[0]
            try:
                start_time = datetime.fromisoformat(text)
            except ValueError as exc:
                raise _fail(path, f"start_time = {text!r}: expected ISO 8601") from exc
        channels = []
        for i, e in enumerate(layout):
            m = meta.get(e["name"], {})
            channels.append(
                SourceChannel(
                    name=e["name"],
                    dtype=e["dtype"],
                    n_samples=n,
                    fs_hz=fs,
                    t0_s=t0,
                    unit=str(m.get("units", "")),
                    scale=float(m.get("scales", 1.0)),
                    offset=float(m.get("offsets", 0.0)),
                    index=i,
                    attrs={"mat_variable": e["var"]},
                )
            )
        return self._source_header(
            path,
            channels,
            start_time,
            {"mat_version": version, "ignored": ignored},
            {e["name"]: _Entry(e["var"], e["col"], e["T"]) for e in layout},
        )

    def _rate(
        self, path: Path, mat: _V5 | _V73, n: int, options: Mapping[str, Any]
    ) -> tuple[float, float]:
        for var in FS_NAMES:
            if var in mat.vars:
                value = np.asarray(mat.load(var))
                if (
                    value.size != 1
                    or value.dtype.kind not in "iuf"
                    or not float(value.ravel()[0]) > 0
                ):
                    raise _fail(
                        path,
                        f"sample rate {var!r} = {value.ravel()[:3]}: expected one number > 0 Hz",
                    )
                return float(value.ravel()[0]), 0.0
        for var in TIME_NAMES:
            if var in mat.vars:
                t = np.asarray(mat.load(var))
                if t.dtype.kind not in "iuf":
                    raise _fail(path, f"time vector {var!r} is {mat.cls(var)}, expected numbers")
                if t.size != n:
                    raise _fail(path, f"time vector {var!r} has {t.size} samples, the channels {n}")
                return check_time(path, t, var)
        fs = (options.get("time") or {}).get("fs_hz")
        if fs is not None:
            return float(fs), 0.0
        raise _fail(
            path,
            "no sample rate: expected a scalar variable fs_hz/fs/Fs or a time vector time_s/time/t "
            "(or [time] fs_hz in the channel map)",
        )

    # ------------------------------------------------------------------ samples

    @contextmanager
    def _open(self, header: SourceHeader) -> Iterator[_Open]:
        with _mat_file(header.path) as mat:
            yield _Open(header.path, mat, header.private)

    def _read(self, state: _Open, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        entry = state.entries[channel.name]
        if isinstance(state.mat, _V73):
            return _h5_slice(state.mat, entry, start, stop)
        if state.channel != channel.name:
            if state.var != entry.var:
                state.var, state.data, state.column = None, None, None  # free the last one first
                state.data, state.var = state.mat.load(entry.var), entry.var
            state.column, state.channel = (
                _column(state.path, entry, channel, state.data),
                channel.name,
            )
        assert state.column is not None
        # a copy: a view would keep the whole column alive as long as one block of it is
        return state.column[start:stop].copy()

    # ------------------------------------------------------------------ writing

    def write(
        self,
        path: Path,
        signals: Sequence[Signal],
        start_time: datetime | None = None,
        *,
        version: str = "5",
    ) -> list[Path]:
        """Write ``signals`` as one column vector each, plus ``fs_hz``, ``channel_names``,
        ``units``, ``scales``, ``offsets`` (and ``start_time``).

        Variable names are the signal names made into MATLAB identifiers (``"AE 1"`` →
        ``AE_1``); ``channel_names`` then lists those variables.

        Parameters
        ----------
        path : Path
            The ``.mat`` file to write.
        signals : sequence of Signal
            Sharing one sample rate [Hz] (stored as ``fs_hz``) and length.
        start_time : datetime or None
            Stored as ISO 8601 text in ``start_time``.
        version : str
            ``"5"`` (``scipy.io.savemat``, whole arrays in memory) or ``"7.3"`` (HDF5 with the
            512-byte MATLAB userblock, written block by block).

        Returns
        -------
        list of Path
            ``[path]``.
        """
        path = Path(path)
        if version not in ("5", "7.3"):
            raise ValueError(f"mat: version {version!r}: expected '5' or '7.3'")
        _, fs = base.single_rate_shape("mat", signals)
        names = [_identifier(s.name) for s in signals]
        if len(set(names)) != len(names) or set(names) & RESERVED:
            raise ValueError(f"mat: variable names {names} repeat or use a reserved name")
        meta = {
            "fs_hz": float(fs),
            "channel_names": names,
            "units": [s.unit for s in signals],
            "scales": np.array([float(s.scale) for s in signals]),
            "offsets": np.array([float(s.offset) for s in signals]),
        }
        if start_time is not None:
            meta["start_time"] = start_time.isoformat()
        if version == "5":
            import scipy.io

            data: dict[str, Any] = {
                nm: np.asarray(s.data).reshape(-1, 1) for nm, s in zip(names, signals)
            }
            data.update(meta)
            data["channel_names"] = np.array(names, dtype=object)
            data["units"] = np.array([s.unit for s in signals], dtype=object)
            scipy.io.savemat(path, data, oned_as="column")
        else:
            _write_v73(path, dict(zip(names, (s.data for s in signals))), meta)
        return [path]


def _column(path: Path, entry: _Entry, channel: SourceChannel, data: Any) -> np.ndarray:
    """One channel's samples out of its loaded v5 variable."""
    arr = np.asarray(data)
    if arr.dtype.kind == "c":
        raise _fail(path, f"variable {entry.var!r} is complex: not a channel")
    if entry.col is not None:
        arr = arr[entry.col, :] if entry.transposed else arr[:, entry.col]
    return np.ascontiguousarray(arr.ravel(), dtype=channel.dtype)


def _h5_slice(mat: _V73, entry: _Entry, start: int, stop: int) -> np.ndarray:
    """Samples ``start:stop`` of one channel of a v7.3 file (HDF5 holds the transpose of the
    MATLAB array, so a matrix column is one contiguous HDF5 row)."""
    ds = mat.file[entry.var]
    if entry.col is None:
        block = (
            ds[0, start:stop]
            if ds.ndim == 2 and ds.shape[0] == 1
            else (ds[start:stop, 0] if ds.ndim == 2 else ds[start:stop])
        )
    elif entry.transposed:
        block = ds[start:stop, entry.col]
    else:
        block = ds[entry.col, start:stop]
    if block.dtype.kind == "V" or block.dtype.names:
        raise _fail(mat.path, f"variable {entry.var!r} is complex: not a channel")
    return np.asarray(block)


def _identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name.strip())
    if not ident or not ident[0].isalpha():
        ident = "x" + ident
    return ident[:63]


def _write_v73(path: Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
    """HDF5 laid out as MATLAB 7.3 writes it: 512-byte userblock, MATLAB_class attributes,
    column vectors stored as 1 × N datasets, cell arrays as object references to ``#refs#``."""
    import h5py

    classes = {v: k for k, v in NUMERIC.items() if k != "logical"}
    with h5py.File(path, "w", userblock_size=USERBLOCK) as f:
        refs = f.create_group("#refs#")

        def numeric(name: str, data: np.ndarray, chunked: bool = False) -> None:
            data = np.asarray(data)
            cls = classes.get(data.dtype.name)
            if cls is None:
                raise ValueError(
                    f"mat: variable {name!r} has dtype {data.dtype}, which MATLAB cannot hold"
                )
            n = len(data)
            ds = f.create_dataset(name, shape=(1, n), dtype=data.dtype)
            step = 1 << 22
            for start in range(0, n, step):  # block by block: no second copy of a long channel
                ds[0, start : start + step] = data[start : start + step]
            ds.attrs["MATLAB_class"] = np.bytes_(cls)

        def chars(group: h5py.Group, name: str, text: str) -> h5py.Dataset:
            if not text:
                ds = group.create_dataset(name, data=np.array([0, 0], dtype=np.uint64))
                ds.attrs["MATLAB_empty"] = np.uint8(1)
            else:
                ds = group.create_dataset(
                    name, data=np.array([[ord(c) for c in text]], dtype=np.uint16).T
                )
            ds.attrs["MATLAB_class"] = np.bytes_("char")
            ds.attrs["MATLAB_int_decode"] = np.int32(2)
            return ds

        def cell(name: str, texts: Sequence[str]) -> None:
            ref_dtype = h5py.special_dtype(ref=h5py.Reference)
            ds = f.create_dataset(name, shape=(len(texts), 1), dtype=ref_dtype)
            for i, text in enumerate(texts):
                item = chars(refs, f"{name}_{i}", text)
                ds[i, 0] = item.ref
            ds.attrs["MATLAB_class"] = np.bytes_("cell")

        for name, data in arrays.items():
            numeric(name, data)
        f.create_dataset("fs_hz", data=np.array([[meta["fs_hz"]]])).attrs["MATLAB_class"] = (
            np.bytes_("double")
        )
        cell("channel_names", meta["channel_names"])
        cell("units", meta["units"])
        for key in ("scales", "offsets"):
            numeric(key, meta[key])
        if "start_time" in meta:
            chars(f, "start_time", meta["start_time"])
    stamp = datetime.now(UTC).strftime("%a %b %d %H:%M:%S %Y")
    text = f"MATLAB 7.3 MAT-file, Platform: aetool, Created on: {stamp} HDF5 schema 1.00 .".encode()
    head = text.ljust(116, b" ") + b" " * 8 + b"\x00\x02" + b"IM"
    with open(path, "r+b") as fh:
        fh.write(head.ljust(USERBLOCK, b"\0"))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
