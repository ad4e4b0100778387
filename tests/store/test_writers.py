"""Writers of one store: every decision taken under the lock, lock waits that say who holds
the lock and give up, writes that go to the store itself (through a symlink, keeping its mode
and owner, never past an HDF5 link) and temporaries that belong to one store only."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.errors import InputError, StoreError
from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import ingest
from aetool.store import locked, open_store
from support import file_digest, store_digest

HERE = Path(__file__).parent

CLI = """
import sys
sys.path.insert(0, {here!r})
import memreader
memreader.install()
from aetool.cli import main
sys.exit(main(sys.argv[1:]))
"""


def make_npz(path: Path, n: int = 20_000, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    np.savez(path, fs_hz=np.float64(1e5), AE=rng.integers(-3000, 3000, n).astype(np.int16))


def write_source(path: Path, seed: int = 0) -> None:
    ae = np.random.default_rng(seed).normal(size=2000).astype(np.float32)
    get_reader("binary").write(path, [Signal("AE", ae, 1e5, unit="V")])


def cli(*argv, env=None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CLI.format(here=str(HERE)), *map(str, argv)],
        env={**os.environ, **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_temp(folder: Path, store_name: str, proc: subprocess.Popen) -> None:
    deadline = time.time() + 60
    while time.time() < deadline and not list(folder.glob(f".{store_name}.*.tmp")):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    assert list(folder.glob(f".{store_name}.*.tmp")), "the first writer never started"


def test_two_ingests_of_one_id_at_once_the_second_refuses(tmp_path):
    make_npz(tmp_path / "a.npz", n=60_000, seed=1)
    make_npz(tmp_path / "b.npz", seed=2)
    store = tmp_path / "s.h5"
    first = cli("ingest", tmp_path / "a.npz", "-o", store, "--id", "x", env={"NPZ_SLOW_S": "2"})
    wait_for_temp(tmp_path, "s.h5", first)  # the first one holds the lock and is writing
    second = cli("ingest", tmp_path / "b.npz", "-o", store, "--id", "x")
    _, err1 = first.communicate(timeout=120)
    _, err2 = second.communicate(timeout=120)
    assert first.returncode == 0, err1
    assert second.returncode == 2, err2
    last = err2.strip().splitlines()[-1]
    assert "'x'" in last and "already holds another source" in last
    assert "is locked by pid" in err2  # it said why it waited
    with open_store(store) as s:
        assert s.ids == ["x"] and s.recording("x").source_sha256 == file_digest(tmp_path / "a.npz")


def test_lock_wait_names_the_holder_and_gives_up(tmp_path, run_cli):
    write_source(tmp_path / "a.bin")
    store = tmp_path / "s.h5"
    assert run_cli("ingest", tmp_path / "a.bin", "-o", store)[0] == 0
    before = store_digest(store)
    write_source(tmp_path / "b.bin", seed=2)
    with locked(store):
        t0 = time.monotonic()
        proc = cli("ingest", tmp_path / "b.bin", "-o", store, "--wait", "0.5")
        _, err = proc.communicate(timeout=60)
        elapsed = time.monotonic() - t0
    assert proc.returncode == 2
    lines = err.strip().splitlines()
    assert f"pid {os.getpid()}" in lines[0] and "waiting up to 0.5 s" in lines[0]
    assert lines[-1].startswith("aetool: ") and f"locked by pid {os.getpid()}" in lines[-1]
    assert "--wait" in lines[-1] and 0.5 <= elapsed < 30
    assert store_digest(store) == before


def test_wait_flag_rejects_nonsense(tmp_path, run_cli):
    write_source(tmp_path / "a.bin")
    code, _, err = run_cli("ingest", tmp_path / "a.bin", "-o", tmp_path / "s.h5", "--wait", "-1")
    assert code == 2 and "--wait" in err


def test_process_refuses_products_of_a_recording_ingested_again(tmp_path, monkeypatch, layout):
    from aetool.signal import pipeline

    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store, rec_id="r")
    with open_store(store) as s:
        sha_a = s.recording("r").source_sha256

    class Products:
        recording_id = "r"

        def to_tree(self):
            return {"marker": np.arange(3)}

    def run_while_someone_reingests(recording, cfg, progress=True):
        # what `ingest --force` in another shell does while this one computes
        ingest([tmp_path / "b.bin"], store, rec_id="r", force=True)
        return Products()

    monkeypatch.setattr(pipeline, "run", run_while_someone_reingests)
    after_reingest = None
    with pytest.raises(StoreError, match="'r' was ingested again while it was processed"):
        try:
            pipeline.process_store(store, progress=False)
        finally:
            after_reingest = store_digest(store)
    assert store_digest(store) == after_reingest
    with open_store(store) as s:
        assert s.processed("r") == {}
        assert s.recording("r").source_sha256 not in ("", sha_a)  # b's recording, untouched
    # nothing changed underneath: the products are written
    monkeypatch.setattr(pipeline, "run", lambda recording, cfg, progress=True: Products())
    pipeline.process_store(store, progress=False)
    with open_store(store) as s:
        np.testing.assert_array_equal(s.processed("r")["marker"], np.arange(3))


def test_generation_changes_on_every_ingest(tmp_path):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store, rec_id="r")
    with open_store(store) as s:
        g1 = s.generation("r")
    ingest([tmp_path / "b.bin"], store, rec_id="r", force=True)
    with open_store(store) as s:
        assert s.generation("r") > g1 >= 1


# --------------------------------------------------------------------------- where writes go


def test_symlinked_store_is_written_through_to_its_target(tmp_path, layout):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    (tmp_path / "data").mkdir()
    target = tmp_path / "data" / "real.h5"
    ingest([tmp_path / "a.bin"], target)
    link = tmp_path / "link.h5"
    link.symlink_to(target)
    ingest([tmp_path / "b.bin"], link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    with open_store(target) as s:
        assert s.ids == ["a", "b"]
    assert not list(tmp_path.glob(".link.h5*"))  # temp and lock beside the target, not the link
    assert not list((tmp_path / "data").glob("*.tmp"))


def test_mode_owner_and_group_are_kept(tmp_path, layout):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    os.chmod(store, 0o640)
    if os.geteuid() == 0:
        os.chown(store, 1234, 4321)
    before = os.stat(store)
    ingest([tmp_path / "b.bin"], store)
    after = os.stat(store)
    assert after.st_ino != before.st_ino  # replaced, as a transaction does
    assert (after.st_mode, after.st_uid, after.st_gid) == (
        before.st_mode,
        before.st_uid,
        before.st_gid,
    )


def test_hard_linked_store_is_refused(tmp_path, run_cli, layout):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    os.link(store, tmp_path / "other-name.h5")
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "b.bin", "-o", store)
    assert code == 2 and "2 hard links" in err and err.count("\n") == 1
    assert store_digest(store) == before
    assert file_digest(store) == file_digest(tmp_path / "other-name.h5")  # the other name too


@pytest.mark.parametrize("kind", ["external", "soft", "dangling"])
def test_store_with_hdf5_links_is_refused_for_writing(tmp_path, run_cli, kind, layout):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    store = tmp_path / "s.h5"
    ingest([tmp_path / "a.bin"], store)
    with h5py.File(tmp_path / "elsewhere.h5", "w") as f:
        f["secret"] = np.arange(4)
    with h5py.File(store, "a") as f:
        g = f["recordings/a/channels"]
        if kind == "external":
            g["extra"] = h5py.ExternalLink(str(tmp_path / "elsewhere.h5"), "/secret")
        elif kind == "soft":
            g["extra"] = h5py.SoftLink("/recordings/a/channels/AE")
        else:
            g["extra"] = h5py.SoftLink("/nowhere")
        del g  # in a linked store g holds the part file open (and unflushed) past the with
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "b.bin", "-o", store)
    assert code == 2 and "/recordings/a/channels/extra" in err and err.count("\n") == 1, err
    assert store_digest(store) == before
    for command in (("info", store), ("process", store)):
        code, _, err = run_cli(*command)
        assert code == 2 and "/recordings/a/channels/extra" in err and err.count("\n") == 1, err


def test_cleanup_never_takes_another_stores_live_temporary(tmp_path, layout):
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    ingest([tmp_path / "a.bin"], tmp_path / "bench.h5")
    ingest([tmp_path / "a.bin"], tmp_path / "bench.h5.old.h5")
    live = (
        tmp_path / ".bench.h5.old.h5.0123456789ab.tmp"
    )  # what a running writer of the other store has
    live.write_bytes(b"in progress")
    stale = tmp_path / ".bench.h5.0123456789ab.tmp"  # left by a killed writer of this store
    stale.write_bytes(b"left behind")
    ingest([tmp_path / "b.bin"], tmp_path / "bench.h5")
    assert live.read_bytes() == b"in progress"
    assert not stale.exists()


def test_simulate_and_ingest_never_replace_each_others_files(tmp_path, run_cli):
    from aetool.lubrication.runfile import check_target

    write_source(tmp_path / "a.bin")
    store = tmp_path / "bench.h5"
    ingest([tmp_path / "a.bin"], store)
    digest = store_digest(store)
    with pytest.raises(InputError, match="is an aetool recording store"):
        check_target(store, force=True)
    case = Path(__file__).parents[2] / "simulations" / "qch1125_1800rpm_40Nm.toml"
    code, _, err = run_cli("simulate", case, "-o", store, "--force")
    assert code == 2 and "is an aetool recording store" in err and store_digest(store) == digest
    run = tmp_path / "run.h5"
    with h5py.File(run, "w") as f:
        f.attrs["format"] = "aetool-run"
    before = file_digest(run)
    code, _, err = run_cli("ingest", tmp_path / "a.bin", "-o", run)
    assert code == 2 and "not an aetool store" in err
    assert file_digest(run) == before
    assert check_target(run, force=True) == run  # a run file may be replaced by a run file


def test_read_only_folder_is_a_one_line_error(tmp_path, run_cli):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True
    ).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        write_source(tmp_path / "a.bin", seed=1)
        write_source(tmp_path / "b.bin", seed=2)
        ingest([tmp_path / "a.bin"], mnt / "s.h5")
        (mnt / ".s.h5.lock").unlink()
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        before = file_digest(mnt / "s.h5")
        code, _, err = run_cli("ingest", tmp_path / "b.bin", "-o", mnt / "s.h5")
        assert (
            code == 2
            and "lock file" in err
            and "Read-only file system" in err
            and err.count("\n") == 1
        ), err
        assert file_digest(mnt / "s.h5") == before
        assert json.loads(run_cli("info", mnt / "s.h5", "--json")[1])["recordings"][0]["id"] == "a"
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
