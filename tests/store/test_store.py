"""The store's promises: raw samples kept as stored, atomic writes, nothing silently lost."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.errors import StoreError
from aetool.io import ingest, read
from aetool.store import open_store
from support import file_digest

sys.path.insert(0, str(Path(__file__).parent))
import memreader
from storetree import store_digest


@pytest.fixture(autouse=True)
def _npz_format(monkeypatch):
    memreader.install(monkeypatch)
    yield
    from aetool.formats import registry

    registry._targets.cache_clear()
    registry.get_reader.cache_clear()


def make_npz(path: Path, n: int = 50_000, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    arrays = {
        "AE": rng.integers(-30000, 30000, n).astype(np.int16),
        "Pressure": rng.normal(size=n).astype(np.float32),
    }
    np.savez(path, fs_hz=np.float64(1e5), **arrays)
    return arrays


def test_ingest_keeps_raw_dtype_and_scaling(tmp_path, layout):
    arrays = make_npz(tmp_path / "rec.npz")
    store = tmp_path / "s.h5"
    result = ingest([tmp_path / "rec.npz"], store, chunk_samples=7001)
    assert result["recordings"][0]["id"] == "rec"
    with h5py.File(store, "r") as f:  # what any HDF5 tool sees
        ds = f["recordings/rec/channels/AE"]
        assert ds.dtype == np.int16  # never widened to float on disk
        assert ds.compression is None
        np.testing.assert_array_equal(ds[()], arrays["AE"])
        assert ds.attrs["scale"] == 0.5
    with open_store(store) as s:
        rec = s.recording("rec")
        np.testing.assert_array_equal(rec["AE"].values(), arrays["AE"] * 0.5)
        assert rec["AE"].role == "ae" and rec["Pressure"].role == "pressure"
        assert rec.source_sha256 == file_digest(tmp_path / "rec.npz")


def test_read_is_lazy_and_matches_ingest(tmp_path):
    arrays = make_npz(tmp_path / "rec.npz")
    rec = read(tmp_path / "rec.npz")
    np.testing.assert_array_equal(rec["Pressure"].raw(100, 200), arrays["Pressure"][100:200])


@pytest.mark.parametrize("compression", ["gzip", "lzf", "blosc"])
def test_optional_compression_round_trips(tmp_path, compression):
    arrays = make_npz(tmp_path / "rec.npz")
    ingest([tmp_path / "rec.npz"], tmp_path / "s.h5", compression=compression)
    with open_store(tmp_path / "s.h5") as s:
        np.testing.assert_array_equal(s.recording()["AE"].raw(), arrays["AE"])


def test_reingest_same_source_is_a_noop(tmp_path, run_cli, layout):
    make_npz(tmp_path / "rec.npz")
    store = tmp_path / "s.h5"
    assert run_cli("ingest", tmp_path / "rec.npz", "-o", store)[0] == 0
    before = store_digest(store)
    code, out, err = run_cli("ingest", tmp_path / "rec.npz", "-o", store, "--json")
    assert code == 0 and "nothing to do" in err
    assert json.loads(out)["unchanged"][0]["id"] == "rec"
    assert store_digest(store) == before
    # the same bytes under another name are recognised too
    (tmp_path / "copy.npz").write_bytes((tmp_path / "rec.npz").read_bytes())
    code, _, err = run_cli("ingest", tmp_path / "copy.npz", "-o", store)
    assert code == 0 and "already in" in err
    assert store_digest(store) == before


def test_other_source_under_existing_id_needs_force(tmp_path, run_cli, layout):
    make_npz(tmp_path / "a.npz", seed=1)
    make_npz(tmp_path / "b.npz", seed=2)
    store = tmp_path / "s.h5"
    run_cli("ingest", tmp_path / "a.npz", "-o", store, "--id", "run1")
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "b.npz", "-o", store, "--id", "run1")
    assert code == 2 and "run1" in err and "--force" in err and err.count("\n") == 1
    assert store_digest(store) == before
    assert run_cli("ingest", tmp_path / "b.npz", "-o", store, "--id", "run1", "--force")[0] == 0
    with open_store(store) as s:
        assert s.recording("run1").source_sha256 == file_digest(tmp_path / "b.npz")


@pytest.mark.parametrize("content", [b"not hdf5 at all", "hdf5"])
def test_refuses_a_file_that_is_not_an_aetool_store(tmp_path, run_cli, content):
    make_npz(tmp_path / "rec.npz")
    store = tmp_path / "other.h5"
    if content == "hdf5":
        with h5py.File(store, "w") as f:
            f["x"] = np.arange(3)
    else:
        store.write_bytes(content)
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "rec.npz", "-o", store)
    assert code == 2 and "not an aetool store" in err
    assert store_digest(store) == before


def test_failure_mid_ingest_leaves_store_unchanged(tmp_path, monkeypatch, run_cli, layout):
    make_npz(tmp_path / "a.npz", seed=1)
    make_npz(tmp_path / "b.npz", seed=2)
    store = tmp_path / "s.h5"
    run_cli("ingest", tmp_path / "a.npz", "-o", store)
    before = store_digest(store)
    monkeypatch.setenv("NPZ_FAIL_AFTER", "20000")
    code, _, err = run_cli("ingest", tmp_path / "b.npz", "-o", store)
    assert code == 2 and "simulated corruption" in err
    assert store_digest(store) == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")) == []


def test_disk_full_leaves_store_unchanged(tmp_path, monkeypatch, run_cli, layout):
    make_npz(tmp_path / "a.npz", seed=1)
    make_npz(tmp_path / "b.npz", seed=2)
    store = tmp_path / "s.h5"
    run_cli("ingest", tmp_path / "a.npz", "-o", store)
    before = store_digest(store)
    calls = {"n": 0}
    original = h5py.Dataset.__setitem__

    def full_after_one_block(self, key, value):
        calls["n"] += 1
        if calls["n"] > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return original(self, key, value)

    monkeypatch.setattr(h5py.Dataset, "__setitem__", full_after_one_block)
    code, _, err = run_cli("ingest", tmp_path / "b.npz", "-o", store)
    monkeypatch.undo()
    assert code == 2 and "No space left on device" in err and "unchanged" in err
    assert store_digest(store) == before
    assert not list(tmp_path.glob(".s.h5.*.tmp"))


def test_store_error_is_an_input_error():
    # the CLI maps InputError to exit code 2 with one line
    from aetool.errors import InputError

    assert issubclass(StoreError, InputError)


KILL_SCRIPT = """
import sys
sys.path.insert(0, {here!r})
import memreader
memreader.install()
from aetool.io import ingest
ingest([{src!r}], {store!r}, chunk_samples=1000)
"""


def test_killed_process_leaves_store_unchanged(tmp_path, layout):
    make_npz(tmp_path / "a.npz", seed=1)
    make_npz(tmp_path / "b.npz", seed=2, n=200_000)
    store = tmp_path / "s.h5"
    memreader.install()
    ingest([tmp_path / "a.npz"], store)
    before = store_digest(store)
    script = KILL_SCRIPT.format(
        here=str(Path(__file__).parent), src=str(tmp_path / "b.npz"), store=str(store)
    )
    env = {**os.environ, "NPZ_SLOW_S": "0.01"}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.time() + 60
    # wait until it is writing its temporary copy, then kill it without warning
    while time.time() < deadline and not list(tmp_path.glob(".s.h5.*.tmp")):
        time.sleep(0.02)
    assert list(tmp_path.glob(".s.h5.*.tmp")), "ingest never started writing"
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert store_digest(store) == before
    with open_store(store) as s:
        assert s.ids == ["a"]
    # the next write clears what the killed process left behind
    ingest([tmp_path / "b.npz"], store)
    assert not list(tmp_path.glob(".s.h5.*.tmp"))


def test_attribute_strings_with_nul_are_stored(tmp_path):
    """A damaged file's property text holding NUL (which HDF5 strings cannot) is stored with
    U+FFFD in its place instead of failing the write."""
    import h5py

    from aetool.store import write_attrs

    with h5py.File(tmp_path / "a.h5", "w") as f:
        write_attrs(f, {"unit": "V\x00olt", "descr\x00": "x"})
    with h5py.File(tmp_path / "a.h5") as f:
        assert f.attrs["unit"] == "V\ufffdolt"
        assert f.attrs["descr\ufffd"] == "x"
