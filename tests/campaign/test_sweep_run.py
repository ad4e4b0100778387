"""Sweeps run in this process and on a local dask cluster give the same results, also when a
worker is killed in the middle."""

from __future__ import annotations

import json
import os
import signal

import h5py
import numpy as np
import pandas as pd
import pytest

from aetool.campaign import client_for, run_sweep

pytest.importorskip("distributed")


def _datasets(path):
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(
            lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None
        )
    return out


def _same_run_data(a, b):
    da, db = _datasets(a), _datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        assert np.array_equal(da[name], db[name], equal_nan=da[name].dtype.kind == "f"), name


def _no_timing(df):
    return df.drop(columns=["seconds"]).reset_index(drop=True)


def test_serial_sweep_writes_one_complete_part_per_point(serial_run):
    _, res = serial_run
    out = res.out_dir
    parts = sorted(p.name for p in (out / "points").iterdir())
    assert parts == [f"p{i:04d}.h5" for i in range(6)]  # no temporary file left
    df = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(df, res.summary.reset_index(drop=True), check_dtype=False)
    assert list(df["point_id"]) == [f"p{i:04d}" for i in range(6)]
    assert (df["status"] == "ok").all() and (df["failed_steps"] == 0).all()
    assert res.ran == list(df["point_id"]) and res.kept == [] and res.failed == {}
    with h5py.File(out / "points" / "p0004.h5", "r") as h5:
        assert h5.attrs["format"] == "aetool-run" and bool(h5.attrs["sweep_complete"])
        assert json.loads(h5.attrs["sweep_params"]) == {
            "engine.rpm": 1800,
            "oil.viscosity_Pas": 0.08,
        }
        assert h5.attrs["sweep_sha256"] == res.sweep.sha256
        assert (
            "rpm = 1800" in h5.attrs["case_toml"]
            and "viscosity_Pas = 0.08" in h5.attrs["case_toml"]
        )
    ledger = json.loads((out / "sweep.json").read_text())
    assert {v["state"] for v in ledger["points"].values()} == {"done"}


def test_summary_matches_a_plain_simulate_of_the_edited_case(serial_run, tmp_path, run_cli):
    # independent path: the point's case written by editing the case file's text, run through
    # `aetool simulate CASE`, and the summary computed from its --json figures
    sweep, res = serial_run
    text = (sweep.parent.parent / "case" / "base.toml").read_text()
    text = text.replace("rpm = 1800 ", "rpm = 1000 ").replace(
        "viscosity_Pas = 0.095 ", "viscosity_Pas = 0.1 "
    )
    case = tmp_path / "edited.toml"
    case.write_text(text)
    code, out, err = run_cli(
        "simulate", case, "-o", tmp_path / "run.h5", "--step-deg", "2", "--nodes", "41", "--json"
    )
    assert code == 0, err
    ref = json.loads(out)["models"][0]
    row = res.summary.set_index("point_id").loc["p0002"]
    assert row["engine.rpm"] == 1000 and row["oil.viscosity_Pas"] == 0.1
    assert row["F_asperity_peak_N"] == pytest.approx(ref["friction_N"]["asperity_peak"], rel=1e-12)
    assert row["asperity_peak_deg"] == ref["asperity_peak_deg"]
    assert row["hmin_min_m"] == pytest.approx(ref["hmin_um"]["min"] * 1e-6, rel=1e-12)
    assert row["hmin_min_deg"] == ref["hmin_min_deg"]
    assert row["friction_power_mean_W"] == pytest.approx(ref["friction_power_mean_W"], rel=1e-12)
    _same_run_data(tmp_path / "run.h5", res.out_dir / "points" / "p0002.h5")


def test_local_cluster_gives_identical_summary_and_run_data(serial_run, tmp_path, run_cli):
    sweep, serial = serial_run
    code, out, err = run_cli(
        "simulate", "--sweep", sweep, "-o", tmp_path / "out", "--workers", "2", "--json"
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["scheduler"] == "local:2" and report["points"] == 6 and len(report["ran"]) == 6
    df = pd.read_parquet(tmp_path / "out" / "summary.parquet")
    pd.testing.assert_frame_equal(
        _no_timing(df), _no_timing(pd.read_parquet(serial.out_dir / "summary.parquet"))
    )
    for pid in df["point_id"]:
        _same_run_data(
            serial.out_dir / "points" / f"{pid}.h5", tmp_path / "out" / "points" / f"{pid}.h5"
        )
    assert report["rows"][3]["F_asperity_peak_N"] == df["F_asperity_peak_N"][3]


def test_a_killed_worker_s_points_are_rerun_once(serial_run, tmp_path):
    sweep, serial = serial_run
    killed: list[int] = []

    def kill_a_busy_worker(point_id, rows, client):
        if killed:
            return
        busy = [addr for addr, keys in client.processing().items() if keys]
        pids = client.run(os.getpid)
        if busy:
            killed.append(pids[busy[0]])
            os.kill(pids[busy[0]], signal.SIGKILL)

    with client_for(workers=2) as client:
        before = set(client.run(os.getpid).values())
        res = run_sweep(
            sweep, tmp_path / "out", client=client, show_progress=False, on_point=kill_a_busy_worker
        )
        client.wait_for_workers(2, timeout=60)
        after = set(client.run(os.getpid).values())
    assert killed and killed[0] in before and killed[0] not in after  # the nanny restarted it
    assert res.failed == {} and sorted(res.ran) == [f"p{i:04d}" for i in range(6)]
    parts = sorted(p.name for p in (tmp_path / "out" / "points").iterdir())
    assert parts == [f"p{i:04d}.h5" for i in range(6)]  # each point once, nothing half-written
    df = pd.read_parquet(tmp_path / "out" / "summary.parquet")
    assert df["point_id"].is_unique and len(df) == 6
    pd.testing.assert_frame_equal(_no_timing(df), _no_timing(serial.summary))


@pytest.fixture
def threaded_scheduler():
    """A scheduler with one worker thread in this process (so a monkeypatch reaches the task)."""
    import logging

    from distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        dashboard_address=None,
        silence_logs=logging.WARNING,
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_scheduler_address_and_retries_of_a_failing_task(
    serial_run, tmp_path, run_cli, monkeypatch, threaded_scheduler
):
    import threading

    import aetool.campaign.point as point

    sweep, serial = serial_run
    real = point._simulate
    attempts: dict[str, int] = {}
    lock = threading.Lock()

    def fails_once(task):
        pid = task.point.point_id
        with lock:
            attempts[pid] = attempts.get(pid, 0) + 1
            first = attempts[pid] == 1
        if pid in ("p0002", "p0005") and first:
            raise RuntimeError("transient failure")
        return real(task)

    monkeypatch.setattr(point, "_simulate", fails_once)
    code, out, err = run_cli(
        "simulate",
        "--sweep",
        sweep,
        "-o",
        tmp_path / "out",
        "--scheduler",
        threaded_scheduler,
        "--json",
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["scheduler"] == threaded_scheduler and report["failed"] == {}
    assert attempts == {f"p{i:04d}": (2 if i in (2, 5) else 1) for i in range(6)}
    df = pd.read_parquet(tmp_path / "out" / "summary.parquet")
    pd.testing.assert_frame_equal(_no_timing(df), _no_timing(serial.summary))
