"""The linked layout: a small index linking one part file per recording and per product.

Checked here: what any HDF5 tool sees (h5py, h5dump) is the single-file tree; a write never
touches the parts already there; a process killed at each stage of a write, a full disk or a
failing write leave the store as it was (or, killed after the index is replaced, as the write
made it), and the next write clears what was left; two writers queue on the lock; the store
may be moved with its folder; readers keep a consistent view while a writer replaces parts;
old single-file stores still open and are written in their own layout; the converter keeps
every byte."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.errors import StoreError
from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import ingest
from aetool.store import is_linked, open_store, pack, transaction, upgrade

sys.path.insert(0, str(Path(__file__).parent))
from storetree import copy_store, parts_of, store_digest

HERE = Path(__file__).parent


@pytest.fixture(autouse=True)
def _new_stores_are_linked(monkeypatch):
    """Stores these tests create in-process are linked (subprocesses say --layout linked)."""
    from aetool import store as store_module

    monkeypatch.setattr(store_module, "NEW_STORE_LAYOUT", "linked")


def write_source(path: Path, n: int = 4000, seed: int = 0) -> np.ndarray:
    ae = np.random.default_rng(seed).normal(size=n).astype(np.float32)
    get_reader("binary").write(path, [Signal("AE", ae, 1e5, unit="V")])
    return ae


def make_npz(path: Path, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    np.savez(path, fs_hz=np.float64(1e5), AE=rng.integers(-3000, 3000, n).astype(np.int16))


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def referenced_parts(store: Path) -> set[str]:
    """Part file names the index links to (read from the links, not followed)."""
    names = set()
    with h5py.File(store, "r") as f:
        for rid in f["recordings"]:
            for what in ("channels", "processed"):
                link = f["recordings"][rid].get(what, getlink=True)
                if isinstance(link, h5py.ExternalLink):
                    names.add(link.filename.split("/", 1)[1])
    return names


# --------------------------------------------------------------------------- what tools see


def test_new_store_is_an_index_linking_one_part_per_recording(tmp_path):
    a = write_source(tmp_path / "a.bin", seed=1)
    b = write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    ingest([tmp_path / "b.bin"], store)
    assert is_linked(store)
    assert len(parts_of(store)) == 2
    with h5py.File(store, "r") as f:  # plain h5py, as any tool: the links are followed
        link = f["recordings/a"].get("channels", getlink=True)
        assert isinstance(link, h5py.ExternalLink)
        assert not Path(link.filename).is_absolute() and link.filename.startswith("s.h5.d/")
        np.testing.assert_array_equal(f["recordings/a/channels/AE"][()], a)
        np.testing.assert_array_equal(f["recordings/b/channels/AE"][()], b)
        assert f["recordings/b/channels/AE"].attrs["fs_hz"] == 1e5
        assert f["recordings/b"].attrs["source_sha256"]
    # the index holds metadata only: far smaller than the samples it links to
    assert store.stat().st_size < 0.5 * sum(p.stat().st_size for p in parts_of(store))


def test_a_write_never_touches_the_parts_already_there(tmp_path):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    (part_a,) = parts_of(store)
    before = (part_a.stat().st_ino, part_a.stat().st_mtime_ns, part_a.read_bytes())
    ingest([tmp_path / "b.bin"], store)
    with transaction(store) as writer:  # what `aetool process` writes, without the pipeline
        writer.write_processed("b", {"marker": np.arange(3)})
    assert (part_a.stat().st_ino, part_a.stat().st_mtime_ns, part_a.read_bytes()) == before
    assert {p.name for p in parts_of(store)} == referenced_parts(store)  # no orphan
    assert len(parts_of(store)) == 3  # a, b and b's products


def test_a_write_opens_no_part_it_does_not_change(tmp_path, monkeypatch):
    """What a write costs must not depend on what the store holds: the parts already there are
    not opened (they are checked by their size, mtime and inode as written), unless one was
    changed by something else since, which is then opened and checked for links."""
    for k in range(3):
        write_source(tmp_path / f"r{k}.bin", seed=k)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "r0.bin"], store)
    ingest([tmp_path / "r1.bin"], store)
    existing = {p.resolve() for p in parts_of(store)}
    opened: list[Path] = []
    real = h5py.File

    def recording_open(name, *args, **kwargs):
        opened.append(Path(name).resolve())
        return real(name, *args, **kwargs)

    monkeypatch.setattr(h5py, "File", recording_open)
    ingest([tmp_path / "r2.bin"], store)
    assert not existing & set(opened)
    monkeypatch.undo()
    # a part changed behind the store's back is opened again, and its link refused
    with h5py.File(store, "a") as f:
        f["recordings/r0/channels/extra"] = h5py.SoftLink("/recording/channels/AE")
    write_source(tmp_path / "r3.bin", seed=3)
    with pytest.raises(StoreError, match="/recordings/r0/channels/extra"):
        ingest([tmp_path / "r3.bin"], store)


def test_h5dump_reads_a_recording_through_the_index(tmp_path):
    h5dump = shutil.which("h5dump")
    if h5dump is None:
        pytest.skip("h5dump not installed (apt package hdf5-tools)")
    ae = write_source(tmp_path / "a.bin", n=8, seed=3)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()  # links resolve beside the index, not in the working folder
    proc = subprocess.run(
        [h5dump, "-d", "/recordings/a/channels/AE", "-m", "%.9g", str(store)],
        capture_output=True,
        text=True,
        cwd=elsewhere,
    )
    assert proc.returncode == 0, proc.stderr
    data = proc.stdout.split("DATA {", 1)[1].split("}", 1)[0]
    values = [float(v) for v in re.sub(r"\(\d+\):", "", data).split(",")]
    np.testing.assert_array_equal(np.float32(values), ae)


def test_moved_store_folder_still_resolves(tmp_path, monkeypatch):
    ae = write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    (tmp_path / "one").mkdir()
    store = tmp_path / "one" / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    (tmp_path / "two" / "deeper").mkdir(parents=True)
    moved = tmp_path / "two" / "deeper" / "s.h5"
    store.rename(moved)
    store.with_name("s.h5.d").rename(moved.with_name("s.h5.d"))
    monkeypatch.chdir(tmp_path / "one")  # neither the old place nor the new one
    with h5py.File(moved, "r") as f:
        np.testing.assert_array_equal(f["recordings/a/channels/AE"][()], ae)
    with open_store(moved) as s:
        np.testing.assert_array_equal(s.recording("a")["AE"].raw(), ae)
    ingest([tmp_path / "b.bin"], moved)  # and it is written in its new place
    with open_store(moved) as s:
        assert s.ids == ["a", "b"]


def test_index_link_outside_its_folder_is_refused(tmp_path, run_cli):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    (part,) = parts_of(store)
    with h5py.File(store, "a") as f:  # the same part, named by an absolute path
        del f["recordings/a/channels"]
        f["recordings/a/channels"] = h5py.ExternalLink(str(part), "/recording/channels")
    before = store_digest(store)
    for command in (("ingest", tmp_path / "b.bin", "-o", store), ("info", store)):
        code, _, err = run_cli(*command)
        assert code == 2 and "/recordings/a/channels" in err and err.count("\n") == 1, err
    assert store_digest(store) == before


def test_missing_part_is_a_one_line_error(tmp_path, run_cli):
    write_source(tmp_path / "a.bin", seed=1)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    parts_of(store)[0].unlink()
    code, _, err = run_cli("info", store)
    assert code == 2 and "part file s.h5.d/" in err and err.count("\n") == 1, err


def test_parts_folder_without_its_index_is_not_taken_over(tmp_path, run_cli):
    write_source(tmp_path / "a.bin", seed=1)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    store.unlink()  # the index lost; its parts must not be cleaned away as orphans
    parts = [p.read_bytes() for p in parts_of(store)]
    code, _, err = run_cli("ingest", tmp_path / "a.bin", "-o", store)
    assert code == 2 and "s.h5.d" in err and "index" in err, err
    assert [p.read_bytes() for p in parts_of(store)] == parts and not store.exists()


# --------------------------------------------------------------------------- reliability

KILL_AT = """
import os, signal, sys
from pathlib import Path
sys.path.insert(0, {here!r})
import memreader
memreader.install()
store = Path({store!r})
stage = {stage!r}
real_replace = os.replace

def replace(src, dst):
    if Path(dst) == store and stage == "before index":
        os.kill(os.getpid(), signal.SIGKILL)  # the new parts are in place, the index is not
    real_replace(src, dst)
    if Path(dst) == store and stage == "after index":
        os.kill(os.getpid(), signal.SIGKILL)  # the index is replaced, the old parts not removed

os.replace = replace
from aetool.io import ingest
ingest([{src!r}], store, rec_id="r", force=True, chunk_samples=1000)
"""


@pytest.mark.parametrize("stage", ["part file", "before index", "after index"])
def test_kill_9_at_each_stage_of_a_write(tmp_path, stage):
    import memreader

    make_npz(tmp_path / "old.npz", 20_000, seed=1)
    make_npz(tmp_path / "new.npz", 200_000, seed=2)
    store = tmp_path / "s.h5"
    memreader.install()
    ingest([tmp_path / "old.npz"], store, rec_id="r")
    old_ae = np.load(tmp_path / "old.npz")["AE"]
    new_ae = np.load(tmp_path / "new.npz")["AE"]
    index_before, parts_before = store.read_bytes(), {p.name for p in parts_of(store)}
    script = KILL_AT.format(
        here=str(HERE), store=str(store), stage=stage, src=str(tmp_path / "new.npz")
    )
    env = {**os.environ, "NPZ_SLOW_S": "0.005" if stage == "part file" else "0"}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, stderr=subprocess.PIPE)
    if stage == "part file":  # kill it while it writes the new recording's part
        deadline = time.time() + 60
        while time.time() < deadline and not leftovers(tmp_path) and proc.poll() is None:
            time.sleep(0.02)
        assert leftovers(tmp_path), "the write never started"
        time.sleep(0.3)
        proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL, err
    if stage == "after index":
        expected = new_ae
        assert parts_before - referenced_parts(store)  # the old part is left, unreferenced
    else:
        expected = old_ae
        assert store.read_bytes() == index_before  # the index byte for byte the old one
        assert parts_before <= {p.name for p in parts_of(store)}
    with open_store(store) as s:  # readable, with either the old content or the new, whole
        assert s.ids == ["r"]
        np.testing.assert_array_equal(s.recording("r")["AE"].raw(), expected)
    # the kill left something behind: a temporary, or a part no index refers to
    assert leftovers(tmp_path) or {p.name for p in parts_of(store)} - referenced_parts(store)
    # the next write clears it
    make_npz(tmp_path / "other.npz", 1000, seed=3)
    ingest([tmp_path / "other.npz"], store)
    assert leftovers(tmp_path) == []
    assert {p.name for p in parts_of(store)} == referenced_parts(store)
    with open_store(store) as s:
        assert s.ids == ["other", "r"]
        np.testing.assert_array_equal(s.recording("r")["AE"].raw(), expected)


def test_failed_write_at_the_index_stage_leaves_the_store_as_it_was(tmp_path, monkeypatch, run_cli):
    from aetool import store as store_module

    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    before = store_digest(store)
    real = store_module._fsync_path

    def full_at_index(path):
        if path.name.startswith(".s.h5.") and path.name.endswith(".tmp") and h5py.is_hdf5(path):
            with h5py.File(path, "r") as f:
                if "recordings" in f:  # the new index, after the parts were made durable
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path)

    monkeypatch.setattr(store_module, "_fsync_path", full_at_index)
    code, _, err = run_cli("ingest", tmp_path / "b.bin", "-o", store)
    monkeypatch.undo()
    assert (
        code == 2
        and "No space left on device" in err
        and "unchanged" in err
        and err.count("\n") == 1
    )
    assert store_digest(store) == before  # parts renamed into place were removed again
    assert leftovers(tmp_path) == []


CLI = """
import sys
sys.path.insert(0, {here!r})
import memreader
memreader.install()
from aetool.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_two_writers_at_once_both_land(tmp_path):
    make_npz(tmp_path / "a.npz", 60_000, seed=1)
    make_npz(tmp_path / "b.npz", 20_000, seed=2)
    store = tmp_path / "s.h5"

    def cli(*argv, env=None):
        return subprocess.Popen(
            [sys.executable, "-c", CLI.format(here=str(HERE)), *map(str, argv)],
            env={**os.environ, **(env or {})},
            stderr=subprocess.PIPE,
            text=True,
        )

    first = cli(
        "ingest", tmp_path / "a.npz", "-o", store, "--layout", "linked", env={"NPZ_SLOW_S": "3"}
    )
    deadline = time.time() + 60
    while time.time() < deadline and not leftovers(tmp_path):
        assert first.poll() is None, first.communicate()
        time.sleep(0.02)
    second = cli(
        "ingest", tmp_path / "b.npz", "-o", store, "--layout", "single-file"
    )  # exists: keeps its own
    _, err1 = first.communicate(timeout=120)
    _, err2 = second.communicate(timeout=120)
    assert first.returncode == 0 and second.returncode == 0, (err1, err2)
    assert "is locked by pid" in err2  # the second waited for the first
    with open_store(store) as s:
        assert s.ids == ["a", "b"]
        for rid, name in (("a", "a.npz"), ("b", "b.npz")):
            np.testing.assert_array_equal(
                s.recording(rid)["AE"].raw(), np.load(tmp_path / name)["AE"]
            )
        assert s.generation("b") > s.generation("a")
    assert {p.name for p in parts_of(store)} == referenced_parts(store) and is_linked(store)


def test_a_reader_keeps_its_view_while_a_writer_replaces_the_recording(tmp_path):
    a = write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store, rec_id="r")
    (old_part,) = parts_of(store)
    with open_store(store) as reader:
        ingest([tmp_path / "b.bin"], store, rec_id="r", force=True)
        assert not old_part.exists()  # removed once the new index was durable
        np.testing.assert_array_equal(reader.recording("r")["AE"].raw(), a)  # still the old data
    with open_store(store) as s:
        assert not np.array_equal(s.recording("r")["AE"].raw(), a)


# --------------------------------------------------------------------------- single-file stores


def legacy_store(path: Path, ae: np.ndarray) -> None:
    """A store as the single-file layout writes it (schema 1), products included."""
    with h5py.File(path, "w") as f:
        f.attrs["aetool_store_schema"] = 1
        f.attrs["last_generation"] = 1
        g = f.create_group("recordings").create_group("old")
        g.attrs.update(
            {"generation": 1, "source_sha256": "ab" * 32, "format": "binary", "history": "[]"}
        )
        ch = g.create_group("channels", track_order=True)
        for name in ("Pressure", "AE"):  # not alphabetical: the order must survive
            ds = ch.create_dataset(name, data=ae, chunks=(1000,), compression="gzip")
            ds.attrs.update(
                {
                    "fs_hz": 1e5,
                    "role": "ae" if name == "AE" else "pressure",
                    "scale": 0.5,
                    "gaps": "[]",
                    "invalid": "[[3, 5]]",
                }
            )
        p = g.create_group("processed")
        p.attrs["history"] = json.dumps([{"step": "rms"}])
        p.create_group("ae_rms").create_dataset("rms", data=np.linspace(0, 1, 720))
        p["ae_rms"].attrs["unit"] = "V"


def test_old_single_file_store_opens_and_is_written_in_its_own_layout(tmp_path, run_cli):
    ae = np.random.default_rng(5).normal(size=5000)
    ae[3:5] = np.nan
    store = tmp_path / "old.h5"
    legacy_store(store, ae)
    with open_store(store) as s:
        assert not s.linked and s.ids == ["old"]
        assert list(s.recording("old").channels) == ["Pressure", "AE"]
        np.testing.assert_array_equal(s.recording("old")["AE"].raw(), ae)
        np.testing.assert_array_equal(s.processed("old")["ae_rms"]["rms"], np.linspace(0, 1, 720))
    inode = store.stat().st_ino
    write_source(tmp_path / "b.bin", seed=2)
    assert run_cli("ingest", tmp_path / "b.bin", "-o", store)[0] == 0
    assert not is_linked(store) and not store.with_name("old.h5.d").exists()  # still one file
    assert store.stat().st_ino != inode  # replaced whole: the single-file copy-on-write
    with h5py.File(store, "r") as f:
        assert not [n for n, link in f["recordings"].items() if isinstance(link, h5py.ExternalLink)]
        assert f.attrs["aetool_store_schema"] == 1
    with open_store(store) as s:
        assert s.ids == ["b", "old"] and s.generation("b") == 2


def test_upgrade_converts_every_byte_and_pack_brings_it_back(tmp_path, run_cli):
    ae = np.random.default_rng(5).normal(size=5000)
    ae[3:5] = np.nan
    store = tmp_path / "old.h5"
    legacy_store(store, ae)
    original = tmp_path / "original.h5"
    shutil.copyfile(store, original)
    os.chmod(store, 0o640)
    code, out, err = run_cli("store", "upgrade", store, "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["converted"] and result["recordings"] == 1
    assert is_linked(store) and len(parts_of(store)) == 2  # the recording and its products
    assert all(os.stat(p).st_mode & 0o777 == 0o640 for p in [store, *parts_of(store)])
    # checked independently of the converter's own comparison: h5py against the original
    with h5py.File(original, "r") as a, h5py.File(store, "r") as b:
        for name in ("Pressure", "AE"):
            x, y = a[f"recordings/old/channels/{name}"], b[f"recordings/old/channels/{name}"]
            assert x[()].tobytes() == y[()].tobytes()
            assert (x.dtype, x.chunks, x.compression) == (y.dtype, y.chunks, y.compression)
            assert dict(x.attrs) == dict(y.attrs)
        assert list(b["recordings/old/channels"]) == ["Pressure", "AE"]
        assert dict(a["recordings/old"].attrs) == dict(b["recordings/old"].attrs)
        assert (
            a["recordings/old/processed/ae_rms/rms"][()].tobytes()
            == b["recordings/old/processed/ae_rms/rms"][()].tobytes()
        )
        assert (
            a["recordings/old/processed"].attrs["history"]
            == b["recordings/old/processed"].attrs["history"]
        )
        assert a.attrs["last_generation"] == b.attrs["last_generation"]
    code, out, err = run_cli("store", "upgrade", store, "--json")
    assert code == 0 and json.loads(out)["converted"] is False
    # and back to one file: the same content as the original
    code, out, err = run_cli("store", "pack", store, tmp_path / "packed.h5", "--json")
    assert code == 0, err
    with open_store(tmp_path / "packed.h5") as p, open_store(original) as o:
        assert not p.linked
        assert p.summary()["recordings"] == o.summary()["recordings"]
        assert p.recording("old")["AE"].raw().tobytes() == o.recording("old")["AE"].raw().tobytes()
    code, _, err = run_cli("store", "pack", store, tmp_path / "packed.h5")
    assert code == 2 and "never replaces" in err  # an existing file is never replaced


def test_failed_upgrade_leaves_the_old_file(tmp_path, monkeypatch):
    from aetool import store as store_module

    store = tmp_path / "old.h5"
    legacy_store(store, np.arange(5000.0))
    before = store.read_bytes()
    monkeypatch.setattr(
        store_module, "compare_stores", lambda a, b: "/recordings/old: simulated difference"
    )
    with pytest.raises(StoreError, match="differs at /recordings/old"):
        upgrade(store)
    assert store.read_bytes() == before and not is_linked(store)
    assert parts_of(store) == [] and leftovers(tmp_path) == []


def test_pack_then_upgrade_of_an_ingested_store_round_trips(tmp_path):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin", tmp_path / "b.bin"], store)
    (tmp_path / "copy").mkdir()
    single = tmp_path / "copy" / "s.h5"
    pack(store, single)
    assert not is_linked(single)
    upgrade(single)
    with open_store(store) as x, open_store(single) as y:
        assert x.summary()["recordings"] == y.summary()["recordings"]
        for rid in x.ids:
            assert x.recording(rid)["AE"].raw().tobytes() == y.recording(rid)["AE"].raw().tobytes()
    (tmp_path / "moved").mkdir()
    moved = copy_store(single, tmp_path / "moved")  # the pair copied together still reads
    with open_store(moved) as s:
        assert s.ids == ["a", "b"]


# --------------------------------------------------------------------------- the default layout


def test_a_new_store_is_linked_by_default(tmp_path, monkeypatch, run_cli):
    from aetool import store as store_module

    monkeypatch.undo()  # the module's own default, not this file's fixture
    assert store_module.NEW_STORE_LAYOUT == "linked"
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    code, _, err = run_cli("ingest", tmp_path / "a.bin", "-o", tmp_path / "cli.h5")  # no --layout
    assert code == 0, err
    ingest([tmp_path / "a.bin"], tmp_path / "api.h5")
    for store in (tmp_path / "cli.h5", tmp_path / "api.h5"):
        assert is_linked(store) and len(parts_of(store)) == 1
        with h5py.File(store, "r") as f:
            assert f.attrs["aetool_store_schema"] == 2
    # a write costs the same however much the store holds: it never opens for writing, changes or
    # replaces a part already there (same inode, mtime and bytes), and adds only its own part
    store = tmp_path / "api.h5"
    (old,) = parts_of(store)
    before = (old.stat().st_ino, old.stat().st_mtime_ns, old.read_bytes())
    opened_for_writing: list[Path] = []
    real = h5py.File

    def watching_open(name, mode="r", *args, **kwargs):
        if mode != "r":
            opened_for_writing.append(Path(name).resolve())
        return real(name, mode, *args, **kwargs)

    monkeypatch.setattr(h5py, "File", watching_open)
    ingest([tmp_path / "b.bin"], store)
    monkeypatch.undo()
    assert old.resolve() not in opened_for_writing and opened_for_writing  # the new files were
    assert (old.stat().st_ino, old.stat().st_mtime_ns, old.read_bytes()) == before
    assert [p for p in parts_of(store) if p != old] and len(parts_of(store)) == 2


def test_single_file_layout_on_request_and_old_stores_keep_theirs(tmp_path, monkeypatch, run_cli):
    monkeypatch.undo()
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "one.h5"
    code, _, err = run_cli("ingest", tmp_path / "a.bin", "-o", store, "--layout", "single-file")
    assert code == 0, err
    assert not is_linked(store) and not parts_of(store)
    ingest([tmp_path / "b.bin"], store)  # the default names a NEW store's layout only
    assert not is_linked(store) and not parts_of(store)
    with open_store(store) as s:
        assert s.ids == ["a", "b"]


def test_an_index_copied_without_its_folder_is_a_one_line_error(tmp_path, monkeypatch, run_cli):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    alone = elsewhere / "s.h5"
    shutil.copyfile(store, alone)  # what `cp s.h5 elsewhere/` does
    before = alone.read_bytes()
    # also from the original's folder: HDF5 would find s.h5.d/ relative to the working folder
    # there and silently read the original's parts
    for cwd in (elsewhere, tmp_path):
        monkeypatch.chdir(cwd)
        for command in (
            ("info", alone),
            ("process", alone),
            ("ingest", tmp_path / "b.bin", "-o", alone),
        ):
            code, out, err = run_cli(*command)
            assert code == 2 and out == "" and err.count("\n") == 1, (command, err)
            assert err.startswith(
                f"aetool: {alone}: its parts folder s.h5.d/ is missing beside it"
            ), err
            assert "aetool store pack" in err
    assert alone.read_bytes() == before
    assert sorted(p.name for p in elsewhere.iterdir()) == [".s.h5.lock", "s.h5"]  # no folder made
    # its folder present but one part missing: the message names the part
    (elsewhere / "s.h5.d").mkdir()
    code, _, err = run_cli("info", alone)
    assert (
        code == 2
        and f"part file s.h5.d/{parts_of(store)[0].name} of recording 'a' is missing" in err
    ), err
    # copied with its folder, it reads and takes writes
    (tmp_path / "whole").mkdir()
    copy = copy_store(store, tmp_path / "whole")
    ingest([tmp_path / "b.bin"], copy)
    with open_store(copy) as s:
        assert s.ids == ["a", "b"]
        assert Path(s._channels["a"].file.filename).parent == (tmp_path / "whole" / "s.h5.d")


def test_a_renamed_index_is_one_line_naming_the_name_its_links_expect(tmp_path, run_cli):
    write_source(tmp_path / "a.bin", seed=1)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    renamed = store.rename(tmp_path / "t.h5")
    before = (store_digest(renamed), [p.read_bytes() for p in parts_of(store)])  # s.h5.d/ beside it
    for command in (("info", renamed), ("ingest", tmp_path / "a.bin", "-o", renamed, "--id", "b")):
        code, _, err = run_cli(*command)
        assert (
            code == 2 and err.count("\n") == 1 and "store named 's.h5'" in err and "renamed" in err
        ), err
    assert (store_digest(renamed), [p.read_bytes() for p in parts_of(store)]) == before
    # packed under the new name and upgraded, it is a store of its own
    renamed.rename(store)
    assert pack(store, tmp_path / "u.h5")["recordings"] == 1
    upgrade(tmp_path / "u.h5")
    with open_store(tmp_path / "u.h5") as s:
        assert s.ids == ["a"] and s.linked
