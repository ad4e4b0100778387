"""Registry of format readers: the built-ins plus the ``aetool.formats`` entry-point group.

Nothing is imported at import time (a registry built at import time would pay for asammdf and
npTDMS on every ``aetool --help``); readers are loaded on first use. Detection is by extension
first, then by content probe; a failed detection lists every format that was tried.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping, Sequence
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError, InputError
from aetool.formats.base import (
    DEFAULT_CHUNK_SAMPLES,
    Chunk,
    FormatReader,
    SourceHeader,
    check_regular_file,
)

#: built-in format name -> "module:class"
BUILTIN: dict[str, str] = {
    "csv": "aetool.formats.text:TextReader",
    "binary": "aetool.formats.binary:BinaryReader",
    "wav": "aetool.formats.wav:WavReader",
    "mat": "aetool.formats.matlab:MatReader",
    "tdms": "aetool.formats.tdms:TdmsReader",
    "mdf": "aetool.formats.mdf:MdfReader",
    "vallen": "aetool.formats.vallen:VallenReader",
}


@cache
def _targets() -> dict[str, str]:
    targets = dict(BUILTIN)
    for ep in entry_points(group="aetool.formats"):
        targets.setdefault(ep.name, ep.value)
    return targets


def format_names() -> list[str]:
    """Names of every known format.

    Returns
    -------
    list of str
        The built-in formats, then those of ``aetool.formats`` entry points (plugins).
    """
    return list(_targets())


@cache
def get_reader(name: str) -> FormatReader:
    """The reader registered under ``name``; :class:`FormatError` if unknown or not installed."""
    targets = _targets()
    if name not in targets:
        raise FormatError(f"unknown format {name!r} (known: {', '.join(targets)})")
    module_name, _, cls_name = targets[name].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise FormatError(
            f"format {name!r} needs the python package {exc.name!r}: pip install 'aetool[formats]'"
        ) from exc
    return guard(getattr(module, cls_name)())


#: what a reader may raise on purpose: already one line naming the file
_OWN_ERRORS = (InputError,)


def _damaged(path: object, reader: FormatReader, exc: BaseException) -> FormatError:
    if isinstance(exc, MemoryError):
        what = "needs more memory than there is (a size field of the file is damaged?)"
    elif isinstance(exc, RecursionError):
        what = "is nested too deeply to read (damaged?)"
    else:
        detail = " ".join(str(exc).split())[:300]
        what = f"is damaged or not a valid {reader.name} file ({type(exc).__name__}{': ' + detail if detail else ''})"
    return FormatError(f"{path}: {what}")


def guard(reader: FormatReader) -> FormatReader:
    """Make ``reader`` safe to call on any file.

    The one place where what a third-party library raises on damaged input
    (``UnicodeDecodeError``, ``struct.error``, ``OverflowError``, h5py's ``RuntimeError``,
    ``MemoryError``, ...) becomes a one-line :class:`FormatError` naming the file, and where a
    content probe that raises means "not this format". The reader's own :class:`InputError`
    passes unchanged.

    Parameters
    ----------
    reader : FormatReader
        A reader instance (built-in or plugin).

    Returns
    -------
    FormatReader
        The same instance, its ``can_read``, ``read_header``, ``read_range`` and
        ``iter_chunks`` wrapped (once: guarding a guarded reader changes nothing).
    """
    if getattr(reader, "_guarded", False):
        return reader
    cls = type(reader)

    def can_read(path: Path) -> bool:
        try:
            return bool(cls.can_read(reader, path))
        except Exception:  # a probe that cannot even look at the file: not this format
            return False

    def read_header(path: Path, options: Mapping[str, Any] | None = None) -> SourceHeader:
        try:
            return cls.read_header(reader, path, options)
        except _OWN_ERRORS:
            raise
        except Exception as exc:
            raise _damaged(path, reader, exc) from exc

    def read_range(header: SourceHeader, name: str, start: int, stop: int) -> np.ndarray:
        try:
            return cls.read_range(reader, header, name, start, stop)
        except _OWN_ERRORS:
            raise
        except Exception as exc:
            raise _damaged(header.path, reader, exc) from exc

    def iter_chunks(
        header: SourceHeader,
        names: Sequence[str] | None = None,
        chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
        scratch: int = 0,
    ) -> Iterator[Chunk]:
        try:
            yield from cls.iter_chunks(reader, header, names, chunk_samples, scratch)
        except _OWN_ERRORS:
            raise
        except Exception as exc:
            raise _damaged(header.path, reader, exc) from exc

    # instance attributes: the reader keeps its class (isinstance, name, extensions, write)
    reader.can_read = can_read  # type: ignore[method-assign]
    reader.read_header = read_header  # type: ignore[method-assign]
    reader.read_range = read_range  # type: ignore[method-assign]
    reader.iter_chunks = iter_chunks  # type: ignore[method-assign]
    reader._guarded = True  # type: ignore[attr-defined]
    return reader


def _available() -> list[FormatReader]:
    readers = []
    for name in _targets():
        try:
            readers.append(get_reader(name))
        except FormatError:
            continue  # not installed: detection simply cannot pick it
    return readers


def detect(
    path: Path, fmt: str | None = None, options: Mapping[str, Any] | None = None
) -> FormatReader:
    """Choose the reader for ``path``: ``fmt`` if given, else by extension, else by content.

    Parameters
    ----------
    path : Path
        The source file (must be a regular file).
    fmt : str or None
        A format name that overrides detection (``--format``).
    options : mapping or None
        The channel map's reader options: a file whose extension names a format but whose
        content alone does not say enough (raw binary without a descriptor beside it) is that
        format when these describe it (a ``[binary]`` table).

    Returns
    -------
    FormatReader
        The (guarded) reader; when the extension names a format whose probe fails, that
        reader's own error says what is wrong with the file.

    Raises
    ------
    FormatError
        Naming the file and listing the formats that were tried.
    """
    path = Path(path)
    check_regular_file(path)  # a FIFO would block the first probe forever
    if fmt is not None:
        return get_reader(fmt)
    if path.stat().st_size == 0:
        raise FormatError(f"{path}: file is empty")
    suffix = "".join(path.suffixes[-1:]).lower()
    readers = _available()
    by_extension = [r for r in readers if suffix in r.extensions]
    for reader in by_extension:
        if reader.can_read(path):
            return reader
    tried = [r.name for r in by_extension]
    for reader in readers:
        if reader in by_extension:
            continue
        tried.append(reader.name)
        if reader.can_read(path):
            return reader
    if by_extension:
        # the extension says what it should be: with the channel map's options that reader
        # reads it, or says what is wrong with it
        by_extension[0].read_header(path, options)
        return by_extension[0]
    raise FormatError(f"{path}: format not recognised (tried: {', '.join(tried)}); use --format")
