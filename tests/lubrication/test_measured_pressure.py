"""The solver driven by a pressure trace measured on the (simulated) bench."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from aetool.io import ingest
from aetool.lubrication.measured import pressure_from_store
from aetool.synth import SynthConfig, synthesize, write_recording


@pytest.fixture(scope="module")
def bench_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    result = synthesize(
        SynthConfig(rpm=1800.0, torque_Nm=40.0, cycles=4, seed=3, fs_hz=500e3), single_rate=True
    )
    files = write_recording(result, folder / "run.wav", "wav")
    store = folder / "bench.h5"
    ingest([files[0]], store, channel_map=folder / "run.channels.toml")
    return store, result


def test_cycle_averaged_trace_matches_the_simulated_pressure(bench_store):
    store, result = bench_store
    crank_deg, p_pa, info = pressure_from_store(store)
    assert info["cycles"] == 4 and crank_deg[0] == pytest.approx(0.5) and crank_deg.size == 720
    truth = result.truth["pressure"]
    assert info["peak_bar"] == pytest.approx(truth["peak_bar"], rel=0.01)
    assert info["peak_deg"] == pytest.approx(truth["peak_deg"], abs=1.0)
    assert np.all(p_pa > 0)


def test_simulate_from_store_records_where_the_pressure_came_from(bench_store, tmp_path, run_cli):
    store, _ = bench_store
    run = tmp_path / "run.h5"
    code, out, err = run_cli(
        "simulate",
        "simulations/qch1125_1800rpm_40Nm.toml",
        "--pressure-from",
        store,
        "--step-deg",
        "1",
        "--nodes",
        "101",
        "-o",
        run,
        "--json",
    )
    assert code == 0, err
    model = json.loads(out)["models"][0]
    assert model["failed_steps"] == 0 and 0.2 < model["hmin_um"]["min"] < 1.0
    with h5py.File(run, "r") as f:
        attrs = dict(f["original"].attrs)
    assert "pressure_recording" in json.dumps({k: str(v) for k, v in attrs.items()})


def test_store_without_pressure_channel_is_refused(tmp_path, run_cli):
    result = synthesize(
        SynthConfig(rpm=1800.0, torque_Nm=40.0, cycles=3, seed=1, fs_hz=200e3), single_rate=True
    )
    files = write_recording(result, tmp_path / "r.wav", "wav")
    cmap = (
        (tmp_path / "r.channels.toml")
        .read_text()
        .replace("[channels.pressure]", "[channels.p_other]")
    )
    (tmp_path / "r.channels.toml").write_text(
        cmap.replace("[channels.p_other]\nsource", '[channels.p_other]\nrole = "other"\nsource')
    )
    store = tmp_path / "s.h5"
    ingest([files[0]], store, channel_map=tmp_path / "r.channels.toml")
    code, _, err = run_cli(
        "simulate",
        "simulations/qch1125_1800rpm_40Nm.toml",
        "--pressure-from",
        store,
        "-o",
        tmp_path / "run.h5",
    )
    assert code == 2 and "no 'pressure' channel" in err
