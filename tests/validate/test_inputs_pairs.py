"""``aetool validate``: bad input (exit 2, one line naming file and key, nothing written), model
selection in RUN.h5, several operating points matched by (rpm, torque) and the load trend."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
from valdata import make_recording, simulate_run

from support import copy_store, store_digest


@pytest.fixture(scope="module")
def two_points(tmp_path_factory, run_1800_40):
    """One store with recordings at 1800 rpm / 10 and 40 N·m (the simulator's default events:
    contact at 361°, asperity at 380°, amplitude ∝ pressure × speed), and the two runs."""
    folder = tmp_path_factory.mktemp("points")
    store = folder / "bench.h5"
    truths = {}
    for torque in (10, 40):
        truths[torque] = make_recording(
            folder, f"p{torque}", 1800, torque, None, store=store, default_events=True, seed=11
        )
    runs = folder / "runs"
    runs.mkdir()
    shutil.copy(run_1800_40, runs / "run_1800_40.h5")
    simulate_run(runs, 1800, 10)
    return store, runs, truths


def _bad(run_cli, *argv):
    code, out, err = run_cli(*argv)
    assert code == 2, (out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aetool: ")
    return lines[0]


def test_operating_point_mismatch_is_refused_unless_forced(two_points, run_cli, tmp_path):
    store, runs, _ = two_points
    report = tmp_path / "rep"
    msg = _bad(
        run_cli, "validate", store, runs / "run_1800_40.h5", "--id", "p10", "--report", report
    )
    assert (
        "run_1800_40.h5" in msg
        and "'p10'" in msg
        and "1800 rpm / 40 N·m" in msg
        and "10 N·m" in msg
    )
    assert not report.exists()
    code, out, err = run_cli(
        "validate", store, runs / "run_1800_40.h5", "--id", "p10", "--force", "--json"
    )
    assert code == 0, err
    assert json.loads(out)["recording"]["id"] == "p10"


def test_run_without_asperity_output(run_1800_40, recordings, run_cli, tmp_path):
    bad = tmp_path / "noasp.h5"
    shutil.copy(run_1800_40, bad)
    with h5py.File(bad, "r+") as f:
        del f["original/F_asperity_N"]
    msg = _bad(run_cli, "validate", recordings["true"][0], bad, "--report", tmp_path / "rep")
    assert str(bad) in msg and "F_asperity_N" in msg and "/original" in msg
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize(
    "window,word",
    [
        (("385", "375"), "empty"),
        (("380", "380"), "empty"),
        (("700", "730"), "outside 0–720"),
        (("-5", "10"), "outside 0–720"),
    ],
)
def test_bad_window(run_1800_40, recordings, run_cli, window, word, tmp_path):
    msg = _bad(
        run_cli,
        "validate",
        recordings["true"][0],
        run_1800_40,
        "--window",
        *window,
        "--report",
        tmp_path / "r",
    )
    assert "--window" in msg and word in msg
    assert not (tmp_path / "r").exists()


def test_run_file_from_another_tool(recordings, run_cli, tmp_path):
    foreign = tmp_path / "other.h5"
    with h5py.File(foreign, "w") as f:
        f["original/crank_deg"] = np.arange(720.0)
        f["original/F_asperity_N"] = np.zeros(720)
    msg = _bad(run_cli, "validate", recordings["true"][0], foreign)
    assert str(foreign) in msg and "'format'" in msg and "aetool-run" in msg
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    assert "not an HDF5 file" in _bad(run_cli, "validate", recordings["true"][0], text)


def test_recording_not_processed(run_1800_40, run_cli, tmp_path):
    from aetool.io import ingest
    from aetool.synth import synthesize, write_recording

    files = write_recording(synthesize(cycles=2, seed=1), tmp_path / "raw.wav", "wav")
    store = tmp_path / "raw.h5"
    ingest([files[0]], store, channel_map=files[1], rec_id="raw")
    before = store_digest(store)  # the index and its part files
    msg = _bad(run_cli, "validate", store, run_1800_40, "--report", tmp_path / "rep")
    assert "'raw'" in msg and "aetool process" in msg and str(store) in msg
    assert store_digest(store) == before and not (tmp_path / "rep").exists()


def test_unknown_model_group(run_1800_40, recordings, run_cli):
    msg = _bad(run_cli, "validate", recordings["true"][0], run_1800_40, "--model", "improved1")
    assert "/improved1" in msg and "original" in msg


def test_model_preference_and_liner_side_asperity_force(
    run_1800_40, recordings, predicted_deg, tmp_path, run_cli
):
    # a run with a deformation-model group as the liner models write it: same datasets plus the
    # liner-side asperity force. The comparator takes /improved2 by default and prefers
    # F_asperity_liner_N; here it is the original force moved by +15°, which the "moved"
    # recording matches and the "true" one no longer does.
    run = tmp_path / "run_models.h5"
    shutil.copy(run_1800_40, run)
    with h5py.File(run, "r+") as f:
        g = f.create_group("improved2")
        for name in ("crank_deg", "F_asperity_N", "F_viscous_N", "F_total_N", "hmin_m"):
            g[name] = f["original"][name][()]
        g.attrs["case_toml"] = f["original"].attrs["case_toml"]
        g["F_asperity_liner_N"] = np.roll(f["original/F_asperity_N"][()], 15)  # 1° steps
        f.attrs["models"] = json.dumps(["original", "improved2"])
    win = ["--window", f"{predicted_deg - 8:.1f}", f"{predicted_deg + 22:.1f}"]
    code, out, err = run_cli("validate", recordings["moved"][0], run, *win, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["run"]["model"] == "improved2" and res["run"]["dataset"] == "F_asperity_liner_N"
    assert res["predicted_peak_deg"] == pytest.approx(predicted_deg + 15.0, abs=0.05)
    assert res["score"] > 0.75
    code, out, _ = run_cli("validate", recordings["true"][0], run, *win, "--json")
    assert json.loads(out)["score"] < 0.5
    code, out, _ = run_cli(
        "validate", recordings["true"][0], run, *win, "--model", "original", "--json"
    )
    res = json.loads(out)
    assert (
        res["run"]["model"] == "original"
        and res["run"]["dataset"] == "F_asperity_N"
        and res["score"] > 0.75
    )


def test_several_operating_points_and_the_load_trend(two_points, run_cli):
    store, runs, truths = two_points
    files = sorted(runs.glob("*.h5"))
    # a folder of runs may hold other HDF5 files too: a store (index and parts folder)
    copy_store(store, runs)
    for argv in ([*files], [runs]):  # the runs repeated, or their folder
        code, out, err = run_cli("validate", store, *argv, "--json")
        assert code == 0, err
        res = json.loads(out)
        pairs = {p["recording"]["id"]: p for p in res["pairs"]}
        assert set(pairs) == {"p10", "p40"}
        for rid, torque in (("p10", 10), ("p40", 40)):
            assert (
                pairs[rid]["run"]["torque_Nm"] == torque
                and pairs[rid]["recording"]["torque_Nm"] == torque
            )
        assert res["score"] == pytest.approx(np.mean([p["score"] for p in res["pairs"]]))
    trend = res["trend"]
    (group,) = trend["by_rpm"]
    assert group["rpm"] == 1800 and group["torque_Nm"] == [10, 40]
    # the ground truth: the simulator's asperity burst is larger at 40 N·m (∝ pressure × speed)
    amp = {
        t: np.mean(
            next(e for e in truths[t]["events"] if e["name"] == "asperity")["per_cycle_amplitude_V"]
        )
        for t in (10, 40)
    }
    assert amp[40] > amp[10]
    assert group["measured_peak"][1] > group["measured_peak"][0]
    assert group["predicted_peak_N"][1] > group["predicted_peak_N"][0]
    assert (
        group["tau_measured"] == 1.0 and group["tau_predicted"] == 1.0 and trend["agrees"] is True
    )
    from scipy.stats import kendalltau

    assert (
        group["tau_predicted"]
        == kendalltau(group["torque_Nm"], group["predicted_peak_N"]).statistic
    )


def test_run_matching_no_recording_is_refused_or_skipped(two_points, run_cli, tmp_path):
    store, runs, _ = two_points
    other = simulate_run(tmp_path, 1000, 40)
    msg = _bad(run_cli, "validate", store, runs, other)
    assert str(other) in msg and "1000 rpm / 40 N·m" in msg and "'p10'" in msg
    code, out, err = run_cli("validate", store, runs, other, "--force", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["skipped"] == [str(other)] and len(res["pairs"]) == 2


def test_only_the_paired_recordings_must_be_processed(two_points, run_1800_40, run_cli, tmp_path):
    from aetool.io import ingest
    from aetool.synth import synthesize, write_recording

    store = copy_store(two_points[0], tmp_path)  # the index with its parts folder
    files = write_recording(
        synthesize(rpm=1000, torque_Nm=40, cycles=2, seed=2), tmp_path / "raw.wav", "wav"
    )
    ingest([files[0]], store, channel_map=files[1], rec_id="raw1000")
    code, out, err = run_cli("validate", store, run_1800_40, "--json")
    assert code == 0, err
    assert [p["recording"]["id"] for p in json.loads(out)["pairs"]] == ["p40"]
    other = simulate_run(tmp_path, 1000, 40)
    msg = _bad(run_cli, "validate", store, other)
    assert "'raw1000'" in msg and "aetool process" in msg
