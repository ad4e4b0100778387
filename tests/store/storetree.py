"""Helpers for tests of the linked layout: a digest of the whole store (index and part files)
and a copy of it that keeps the two together."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path


def parts_of(store: Path) -> list[Path]:
    """The part files beside a linked store, sorted."""
    folder = store.with_name(store.name + ".d")
    return sorted(folder.iterdir()) if folder.is_dir() else []


def store_digest(store: Path) -> str:
    """sha256 over the index's bytes and every part file's name and bytes."""
    digest = hashlib.sha256(Path(store).read_bytes())
    for part in parts_of(Path(store)):
        digest.update(part.name.encode())
        digest.update(part.read_bytes())
    return digest.hexdigest()


def copy_store(store: Path, folder: Path) -> Path:
    """Copy a store (index and parts folder, same names) into ``folder``; returns the copy."""
    store = Path(store)
    shutil.copyfile(store, folder / store.name)
    parts = store.with_name(store.name + ".d")
    if parts.is_dir():
        shutil.copytree(parts, folder / parts.name)
    return folder / store.name
