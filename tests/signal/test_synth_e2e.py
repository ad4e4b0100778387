"""End to end on the bench simulator: synth → file → ingest → process, against ground truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aetool.cli import main

synth = pytest.importorskip("aetool.synth")


def _process(tmp_path, capsys, rpm, torque, fmt="tdms", cycles=8, seed=7, **overrides):
    from aetool.io import ingest

    res = synth.synthesize(rpm=rpm, torque_Nm=torque, cycles=cycles, seed=seed, **overrides)
    files = synth.write_recording(res, tmp_path / f"r{rpm:g}_{torque:g}", fmt)
    store = tmp_path / "store.h5"
    ingest([files[0]], store, channel_map=files[1], rec_id="r")
    capsys.readouterr()
    code = main(["process", str(store), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return res, store, json.loads(out.out)["recordings"][0]


@pytest.mark.parametrize(
    "rpm,torque", [(1000.0, 10.0), (1000.0, 40.0), (1800.0, 10.0), (1800.0, 40.0)]
)
def test_operating_points_against_truth(tmp_path, capsys, rpm, torque):
    res, store, rec = _process(tmp_path, capsys, rpm, torque)
    truth = res.truth
    assert rec["rpm_mean"] == pytest.approx(truth["rpm_mean"], rel=0.005)
    assert rec["cycles"] == len(truth["complete_cycles"])
    by_window = {tuple(e["window_deg"]): e for e in rec["events"]}
    for ev in truth["events"]:
        window = (350.0, 370.0) if ev["name"] == "contact" else (375.0, 385.0)
        got = by_window[window]
        assert got["detected"], (ev["name"], got)
        assert got["peak_deg"] == pytest.approx(ev["mean_deg"], abs=0.25), ev["name"]
        assert got["peak_ci_deg"][0] - 0.25 <= ev["mean_deg"] <= got["peak_ci_deg"][1] + 0.25
    # the crank angle itself, against the simulator's true angle
    from aetool.store import open_store

    with open_store(store) as s:
        crank = s.processed("r")["crank"]
    t = np.asarray(crank["knot_times_s"])
    a = np.asarray(crank["knot_angles_deg"])
    err = a - res.true_angle_deg(t)
    assert np.max(np.abs(err)) < 0.1
    # a mid-tooth check through the interpolant as well
    from aetool.signal.crank import CrankAngle

    ca = CrankAngle(t, a, "encoder", "high", "pressure")
    tt = np.linspace(t[0], t[-1], 20000)
    assert np.max(np.abs(ca.angle_at(tt) - res.true_angle_deg(tt))) < 0.1
    # clipping of the simulated over-range bursts is reported
    if truth["clipping_fraction"] > 0:
        assert rec["clipped_fraction"] == pytest.approx(truth["clipping_fraction"], rel=0.2)


def test_no_event_window_on_synth(tmp_path, capsys):
    _res, store, _ = _process(tmp_path, capsys, 1800.0, 40.0, cycles=6)
    capsys.readouterr()
    assert (
        main(["process", str(store), "--window", "200", "220", "--window", "560", "580", "--json"])
        == 0
    )
    events = json.loads(capsys.readouterr().out)["recordings"][0]["events"]
    assert [e["detected"] for e in events] == [False, False]
    assert all(e["peak_deg"] is None for e in events)


def test_run_up_with_encoder_spikes(tmp_path, capsys):
    res, _, rec = _process(
        tmp_path, capsys, 1500.0, 40.0, cycles=8, ramp_rpm_per_s=300.0, encoder_spikes_per_s=50.0
    )
    assert rec["rpm_mean"] == pytest.approx(res.truth["rpm_mean"], rel=0.005)
    late = next(e for e in rec["events"] if e["window_deg"] == [375.0, 385.0])
    asperity = next(e for e in res.truth["events"] if e["name"] == "asperity")
    assert late["peak_deg"] == pytest.approx(asperity["mean_deg"], abs=0.25)
