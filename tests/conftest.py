"""Shared fixtures: where the third-party recordings are, and CLI helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from support import REALDATA, SAMPLES

os.environ.setdefault("AETOOL_PROGRESS", "0")  # keep test logs free of progress bars
os.environ.setdefault("MPLBACKEND", "Agg")

# CI runs the property tests with a fixed seed sequence (a red build must be reproducible);
# local runs explore new examples each time
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def realdata() -> Path:
    """Folder of real third-party recordings; tests using it skip where it is absent."""
    if not REALDATA.is_dir():
        pytest.skip("../shared/realdata is not present")
    return REALDATA


@pytest.fixture(scope="session")
def samples_dir() -> Path:
    """The bundled bench-simulator samples."""
    if not any(SAMPLES.glob("qch1125_*")):
        pytest.skip("bundled samples not generated yet")
    return SAMPLES


@pytest.fixture
def run_cli(capsys):
    """Run ``aetool`` in-process; returns (exit code, stdout, stderr)."""
    from aetool.cli import main

    def _run(*argv: str) -> tuple[int, str, str]:
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse usage errors
            code = exc.code if isinstance(exc.code, int) else 2
        out, err = capsys.readouterr()
        return code, out, err

    return _run
