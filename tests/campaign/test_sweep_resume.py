"""A sweep killed mid-run is completed by --resume without redoing or duplicating points; an
OUTDIR with results is never overwritten."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
from sweep_support import TINY_SWEEP, make_sweep

CLI = "import sys; from aetool.cli import main; sys.exit(main())"


def _parts(out):
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "points").glob("*.h5")}


def test_killed_command_is_completed_by_resume(serial_run, tmp_path, run_cli):
    _, serial = serial_run
    sweep = make_sweep(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "AETOOL_PROGRESS": "0"}
    proc = subprocess.Popen(
        [sys.executable, "-c", CLI, "simulate", "--sweep", str(sweep), "-o", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "points").is_dir() and len(list((out / "points").glob("p*.h5"))) >= 2:
            break
        time.sleep(0.01)
    assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _parts(out)
    assert 2 <= len(before) < 6
    # without --resume the half-done OUTDIR is refused, untouched
    code, _, err = run_cli("simulate", "--sweep", sweep, "-o", out)
    assert code == 2 and "--resume" in err and _parts(out) == before

    code, stdout, err = run_cli("simulate", "--sweep", sweep, "-o", out, "--resume", "--json")
    assert code == 0, err
    report = json.loads(stdout)
    assert sorted(report["kept"]) == sorted(n[:-3] for n in before)
    assert sorted(report["kept"] + report["ran"]) == [f"p{i:04d}" for i in range(6)]
    after = _parts(out)
    assert sorted(after) == [f"p{i:04d}.h5" for i in range(6)]
    assert all(after[name] == before[name] for name in before)  # finished points not redone
    assert sorted(p.name for p in (out / "points").iterdir()) == sorted(after)  # no tmp left
    df = pd.read_parquet(out / "summary.parquet")
    assert df["point_id"].is_unique and len(df) == 6
    pd.testing.assert_frame_equal(
        df.drop(columns="seconds"), serial.summary.drop(columns="seconds")
    )

    # a second resume keeps everything and runs nothing
    code, stdout, _ = run_cli("simulate", "--sweep", sweep, "-o", out, "--resume", "--json")
    assert code == 0 and json.loads(stdout)["ran"] == [] and _parts(out) == after


def test_resume_redoes_an_incomplete_or_foreign_part(serial_run, tmp_path, run_cli):
    import shutil

    import h5py

    _, serial = serial_run
    sweep = make_sweep(tmp_path)
    out = tmp_path / "out"
    shutil.copytree(serial.out_dir, out)
    with h5py.File(out / "points" / "p0001.h5", "a") as h5:
        h5.attrs["sweep_complete"] = False  # as if the attribute had never been written
    (out / "points" / "p0002.h5").write_bytes(b"truncated")
    shutil.copy(out / "points" / "p0005.h5", out / "points" / "p0003.h5")  # wrong parameters
    keep = _parts(out)
    code, stdout, err = run_cli("simulate", "--sweep", sweep, "-o", out, "--resume", "--json")
    assert code == 0, err
    report = json.loads(stdout)
    assert sorted(report["ran"]) == ["p0001", "p0002", "p0003"]
    after = _parts(out)
    assert all(after[n] == keep[n] for n in ("p0000.h5", "p0004.h5", "p0005.h5"))
    df = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(
        df.drop(columns="seconds"), serial.summary.drop(columns="seconds")
    )


def test_resume_refuses_a_changed_sweep_file(serial_run, tmp_path, run_cli):
    import shutil

    _, serial = serial_run
    out = tmp_path / "out"
    shutil.copytree(serial.out_dir, out)
    changed = make_sweep(tmp_path, TINY_SWEEP.replace("nodes = 41", "nodes = 61"))
    before = _parts(out)
    code, stdout, err = run_cli("simulate", "--sweep", changed, "-o", out, "--resume")
    assert code == 2 and "same sweep file" in err and stdout == ""
    assert _parts(out) == before


def test_a_failing_point_is_reported_and_resume_redoes_it(
    serial_run, tmp_path, run_cli, monkeypatch
):
    import aetool.campaign.point as point

    _, serial = serial_run
    sweep = make_sweep(tmp_path)
    out = tmp_path / "out"
    real = point._simulate

    def flaky(task):
        if task.point.point_id == "p0001":
            raise RuntimeError("solver blew up")
        return real(task)

    monkeypatch.setattr(point, "_simulate", flaky)
    code, stdout, err = run_cli("simulate", "--sweep", sweep, "-o", out, "--json")
    assert code == 1 and "p0001" in err and "solver blew up" in err
    report = json.loads(stdout)
    assert list(report["failed"]) == ["p0001"] and len(report["ran"]) == 5
    df = pd.read_parquet(out / "summary.parquet")
    row = df.set_index("point_id").loc["p0001"]
    assert row["status"] == "error" and "solver blew up" in row["error"]
    assert not (out / "points" / "p0001.h5").exists()
    assert json.loads((out / "sweep.json").read_text())["points"]["p0001"]["state"] == "error"

    monkeypatch.setattr(point, "_simulate", real)
    code, stdout, err = run_cli("simulate", "--sweep", sweep, "-o", out, "--resume", "--json")
    assert code == 0, err
    assert json.loads(stdout)["ran"] == ["p0001"]
    df = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(
        df.drop(columns="seconds"), serial.summary.drop(columns="seconds")
    )
