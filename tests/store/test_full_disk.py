"""A full disk is an error, never a crash: ingest and process on a small tmpfs swept from 1 to
30 MB of space end in exit 0 with the store correctly written, or in one line (exit 2) with
the store byte-identical; never a signal (HDF5 used to segfault after ENOSPC) or a traceback.
Skips where a tmpfs cannot be mounted (needs root)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from support import SAMPLES, file_digest

sys.path.insert(0, str(Path(__file__).parent))
from storetree import copy_store, parts_of, store_digest

CLI = "import sys; from aetool.cli import main; sys.exit(main(sys.argv[1:]))"
SIZES_MB = (1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 15, 20, 25, 30)  # the whole sweep: slow stage
SIZES_QUICK_MB = SIZES_MB[::2]  # every other size (both outcomes still occur): default stage


def aetool(*argv, timeout=300) -> subprocess.CompletedProcess:
    env = {**os.environ, "AETOOL_PROGRESS": "0"}
    return subprocess.run(
        [sys.executable, "-c", CLI, *map(str, argv)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


@pytest.fixture
def tmpfs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    mounted = []

    def mount(size_mb: int) -> Path:
        if mounted:
            subprocess.run(["umount", str(mnt)], check=True)
            mounted.clear()
        proc = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(mnt)],
            capture_output=True,
        )
        if proc.returncode:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        mounted.append(size_mb)
        return mnt

    yield mount
    if mounted:
        subprocess.run(["umount", str(mnt)], check=False)


def assert_clean(proc: subprocess.CompletedProcess, what: str) -> None:
    assert proc.returncode in (0, 2), f"{what}: exit {proc.returncode}: {proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr and "HDF5-DIAG" not in proc.stderr, (
        f"{what}: {proc.stderr[-2000:]}"
    )
    if proc.returncode == 2:
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("aetool: "), f"{what}: {proc.stderr[-2000:]}"


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("full_disk_src")
    rng = np.random.default_rng(0)
    small, big = folder / "small.bin", folder / "big.bin"
    get_reader("binary").write(
        small, [Signal("AE", rng.integers(-30000, 30000, 400_000).astype(np.int16), 1e6)]
    )
    # incompressible, so that gzip needs about as much space as the raw samples
    get_reader("binary").write(
        big,
        [
            Signal("AE", rng.integers(-30000, 30000, 2_000_000).astype(np.int16), 1e6),
            Signal("P", rng.normal(size=2_000_000).astype(np.float32), 1e6),
        ],
    )
    return {"small": small, "big": big}


@pytest.mark.parametrize(
    "sizes",
    [
        pytest.param(SIZES_QUICK_MB, id="quick"),
        pytest.param(SIZES_MB, id="sweep", marks=pytest.mark.slow),
    ],
)
@pytest.mark.parametrize("layout", ["single-file", "linked"])
@pytest.mark.parametrize("compression", ["none", "gzip"])
def test_ingest_on_a_full_disk(tmpfs, sources, tmp_path, compression, layout, sizes):
    outcomes = {0: 0, 2: 0}
    for size in sizes:
        mnt = tmpfs(size)
        store = mnt / "s.h5"
        first = aetool("ingest", sources["small"], "-o", store, "--layout", layout)
        assert_clean(first, f"{size} MB first ingest")
        if first.returncode:
            assert not store.exists()
            outcomes[2] += 1
            continue
        before, before_tree = file_digest(store), store_digest(store)
        proc = aetool("ingest", sources["big"], "-o", store, "--compression", compression)
        assert_clean(proc, f"{size} MB {compression}")
        outcomes[proc.returncode] += 1
        if proc.returncode == 2:
            assert "the store is unchanged" in proc.stderr
            assert file_digest(store) == before
            assert store_digest(store) == before_tree
        else:
            info = json.loads(aetool("info", store, "--json").stdout)
            assert sorted(r["id"] for r in info["recordings"]) == ["big", "small"]
        assert [p.name for p in mnt.iterdir() if p.name.endswith(".tmp")] == []
    assert outcomes[0] and outcomes[2]  # the sweep crosses from refusals to writes


@pytest.mark.parametrize("layout", ["single-file", "linked"])
def test_process_on_a_full_disk(tmpfs, tmp_path, layout):
    sample = SAMPLES / "qch1125_1800rpm_40Nm.wav"
    if not sample.exists():
        pytest.skip("bundled samples not generated yet")
    stored = tmp_path / "stored.h5"
    proc = aetool(
        "ingest",
        sample,
        "-o",
        stored,
        "--channels",
        sample.with_name(sample.stem + ".channels.toml"),
        "--layout",
        layout,
    )
    assert proc.returncode == 0, proc.stderr
    # the whole store: its index and its part files (a linked store is both)
    size_mb = sum(p.stat().st_size for p in [stored, *parts_of(stored)]) / 1e6
    outcomes = {0: 0, 2: 0}
    for extra in (0.0, 0.3, 1.0, 2.5, 6.0):
        mnt = tmpfs(int(np.ceil(size_mb + extra)))
        store = copy_store(stored, mnt)
        before = store_digest(store)
        proc = aetool("process", store, "--json")
        assert_clean(proc, f"process with {extra} MB spare")
        outcomes[proc.returncode] += 1
        if proc.returncode == 2:
            assert "unchanged" in proc.stderr
            assert store_digest(store) == before
        else:
            assert json.loads(proc.stdout)["recordings"][0]["cycles"] > 0
            assert json.loads(aetool("info", store, "--json").stdout)["recordings"][0]["processed"]
        assert [p.name for p in mnt.iterdir() if p.name.endswith(".tmp")] == []
    assert outcomes[0] and outcomes[2]  # the sweep crosses from refusals to writes
