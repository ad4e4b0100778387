"""Paths and small helpers shared by the tests (importable as ``support``: pytest puts
``tests/`` on the path, see ``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REALDATA = REPO.parent / "shared" / "realdata"
SAMPLES = REPO / "acquisition_formats" / "samples"


def file_digest(path: Path) -> str:
    """sha256 of a file, for byte-identical checks."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def parts_of(store: Path) -> list[Path]:
    """The part files of a linked store (``<store>.d/`` beside its index), sorted; [] for one file."""
    folder = Path(store).with_name(Path(store).name + ".d")
    return sorted(folder.iterdir()) if folder.is_dir() else []


def store_digest(store: Path) -> str:
    """sha256 over a store's index bytes and every part file's name and bytes (either layout)."""
    digest = hashlib.sha256(Path(store).read_bytes())
    for part in parts_of(Path(store)):
        digest.update(part.name.encode())
        digest.update(part.read_bytes())
    return digest.hexdigest()


def copy_store(store: Path, folder: Path) -> Path:
    """Copy a store into ``folder`` under the same name: the file and, for a linked store, its
    parts folder (the index's links name ``<store name>.d/``, so a copy keeps the name)."""
    store, folder = Path(store), Path(folder)
    shutil.copyfile(store, folder / store.name)
    parts = store.with_name(store.name + ".d")
    if parts.is_dir():
        shutil.copytree(parts, folder / parts.name)
    return folder / store.name
