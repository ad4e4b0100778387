"""An ``aetool ingest --workers 2`` killed mid-batch is completed by ``--resume``: what it
committed is kept (not read again), the rest is ingested, nothing twice."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest
from batch_support import cli, make_recordings, same_stores

pytest.importorskip("distributed")

CLI = "import sys; from aetool.cli import main; sys.exit(main())"
N = 6


def _held(store):
    """Recording id -> (generation, ingested_at) of a store, or None while it cannot be read."""
    try:
        with h5py.File(store, "r") as f:
            return {
                rid: (int(g.attrs["generation"]), str(g.attrs["ingested_at"]))
                for rid, g in f["recordings"].items()
            }
    except (OSError, KeyError):
        return None


def test_killed_batch_ingest_is_completed_by_resume(tmp_path):
    inputs = make_recordings(tmp_path, N)
    serial = tmp_path / "serial.h5"
    code, _, err = cli("ingest", *inputs, "-o", serial)
    assert code == 0, err

    store = tmp_path / "store.h5"
    env = {**os.environ, "AETOOL_PROGRESS": "0"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            CLI,
            "ingest",
            *map(str, inputs),
            "-o",
            str(store),
            "--workers",
            "2",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: the command and its workers
    )
    before = None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        held = _held(store) if store.exists() else None
        if held and len(held) < N:
            os.killpg(proc.pid, signal.SIGKILL)  # the whole command, its cluster too
            break
        time.sleep(0.005)
    assert proc.poll() is None or proc.returncode == -signal.SIGKILL, (
        proc.stderr.read().decode() if proc.stderr else ""
    )
    proc.wait()
    before = _held(store)
    assert before and 1 <= len(before) < N, before

    code, out, err = cli("ingest", *inputs, "-o", store, "--workers", "2", "--resume", "--json")
    assert code == 0, err
    res = json.loads(out)
    kept = [item["id"] for item in res["kept"]]
    done = [rec["id"] for rec in res["recordings"]]
    # what the killed run committed is kept, not read again; the rest is ingested once
    assert sorted(kept) == sorted(before)
    assert sorted(done) == sorted(set(p.stem for p in inputs) - set(before))
    after = _held(store)
    assert after is not None and sorted(after) == sorted(p.stem for p in inputs)
    assert {rid: after[rid] for rid in before} == before  # kept recordings untouched
    # and the store is the one an uninterrupted in-process ingest gives (write times aside)
    assert same_stores(serial, store) is None
    assert not (tmp_path / ".store.h5.staging").exists()  # the killed run's staging removed

    # a further --resume has nothing to do, and writes nothing
    stamp = store.stat().st_mtime_ns
    code, out, err = cli("ingest", *inputs, "-o", store, "--resume", "--json")
    assert code == 0, err
    again = json.loads(out)
    assert again["recordings"] == [] and len(again["kept"]) == N
    assert store.stat().st_mtime_ns == stamp
