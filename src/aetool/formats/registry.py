"""Registry of format readers: the built-ins plus the ``aetool.formats`` entry-point group.

Nothing is imported at import time (a registry built at import time would pay for asammdf and
npTDMS on every ``aetool --help``); readers are loaded on first use. Detection is by extension
first, then by content probe; a failed detection lists every format that was tried.
"""

from __future__ import annotations

import importlib
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path

from aetool.errors import FormatError
from aetool.formats.base import FormatReader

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
    """Names of every known format (built-in and plugins)."""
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
            f"format {name!r} needs the python package {exc.name!r}: "
            "pip install 'aetool[formats]'"
        ) from exc
    return getattr(module, cls_name)()


def _available() -> list[FormatReader]:
    readers = []
    for name in _targets():
        try:
            readers.append(get_reader(name))
        except FormatError:
            continue  # not installed: detection simply cannot pick it
    return readers


def detect(path: Path, fmt: str | None = None) -> FormatReader:
    """Choose the reader for ``path``: ``fmt`` if given, else by extension, else by content.

    Raises
    ------
    FormatError
        Naming the file and listing the formats that were tried.
    """
    path = Path(path)
    if fmt is not None:
        return get_reader(fmt)
    if not path.exists():
        raise FormatError(f"{path}: no such file")
    if path.is_file() and path.stat().st_size == 0:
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
        # the extension says what it should be: let that reader say what is wrong with it
        by_extension[0].read_header(path)
    raise FormatError(f"{path}: format not recognised (tried: {', '.join(tried)}); use --format")
