"""Paths and small helpers shared by the tests (importable as ``support``: pytest puts
``tests/`` on the path, see ``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import hashlib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REALDATA = REPO.parent / "shared" / "realdata"
SAMPLES = REPO / "acquisition_formats" / "samples"


def file_digest(path: Path) -> str:
    """sha256 of a file, for byte-identical checks."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
