"""The campaign index (``aetool info FOLDER --json / --parquet``, ``aetool.inventory``): one row
per recording over a folder of stores in both layouts and a sweep output folder, checked
against the bundled recordings' own headers, channel maps and ground truth."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.io import wavfile

from aetool.inventory import campaign_index, records
from aetool.store import is_linked
from support import SAMPLES, file_digest

REPO = Path(__file__).resolve().parents[1]
SAMPLE = {
    name: SAMPLES / f"qch1125_{name}.wav"
    for name in ("1000rpm_10Nm", "1800rpm_40Nm", "1000rpm_40Nm")
}

TINY_SWEEP = """\
[sweep]
case = "base.toml"
name = "tiny"

[run]
model = "original"
step_deg = 2.0
nodes = 41

[parameters]
engine.rpm = [1000, 1800]
"""


def _cmap(wav: Path) -> Path:
    return wav.with_name(wav.stem + ".channels.toml")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A campaign folder: bench/linked.h5 (linked, two recordings, one processed),
    bench/old/single.h5 (single file, one processed recording) and sims/ (a two-point sweep)."""
    if not all(p.exists() for p in SAMPLE.values()):
        pytest.skip("bundled samples not generated yet")
    from aetool.campaign import run_sweep
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    root = tmp_path_factory.mktemp("campaign")
    (root / "bench" / "old").mkdir(parents=True)
    linked = root / "bench" / "linked.h5"
    single = root / "bench" / "old" / "single.h5"
    for rec_id in ("1000rpm_10Nm", "1800rpm_40Nm"):
        ingest([SAMPLE[rec_id]], linked, channel_map=_cmap(SAMPLE[rec_id]), rec_id=rec_id)
    ingest(
        [SAMPLE["1000rpm_40Nm"]],
        single,
        channel_map=_cmap(SAMPLE["1000rpm_40Nm"]),
        rec_id="1000rpm_40Nm",
        layout="single-file",
    )
    process_store(linked, rec_ids=["1800rpm_40Nm"], progress=False)
    process_store(single, progress=False)
    (root / "sims").mkdir()
    shutil.copy(REPO / "simulations" / "qch1125_1800rpm_40Nm.toml", root / "sims" / "base.toml")
    (root / "sims" / "tiny.toml").write_text(TINY_SWEEP, encoding="utf-8")
    run_sweep(root / "sims" / "tiny.toml", root / "sims" / "out", show_progress=False)
    return root, linked, single


def test_index_over_a_folder_of_both_layouts_and_a_sweep(campaign):
    root, linked, single = campaign
    assert is_linked(linked) and not is_linked(single)
    frame = campaign_index(root)
    recs = frame[frame["kind"] == "recording"].set_index("id")
    assert sorted(recs.index) == [
        "1000rpm_10Nm",
        "1000rpm_40Nm",
        "1800rpm_40Nm",
    ]  # parts not taken as stores
    assert recs.loc["1800rpm_40Nm", "store"] == str(linked) and recs.loc[
        "1000rpm_40Nm", "store"
    ] == str(single)
    assert (
        recs.loc["1000rpm_10Nm", "layout"] == "linked"
        and recs.loc["1000rpm_40Nm", "layout"] == "single-file"
    )
    for rec_id, wav in SAMPLE.items():
        row = recs.loc[rec_id]
        rate, data = wavfile.read(wav, mmap=True)  # the file's own header, read by scipy
        assert row["fs_hz"] == rate and row["duration_s"] == pytest.approx(
            data.shape[0] / rate, rel=1e-12
        )
        assert row["n_channels"] == data.shape[1] == len(row["channels"].split(", "))
        engine = tomllib.loads(_cmap(wav).read_text())["engine"]
        assert (row["rpm"], row["torque_Nm"]) == (engine["rpm"], engine["torque_Nm"])
        assert row["format"] == "wav" and row["source"] == str(wav.resolve())
    # processing state: what `process` wrote, for the generation the recording has
    assert not recs.loc["1000rpm_10Nm", "processed"] and pd.isna(recs.loc["1000rpm_10Nm", "cycles"])
    for rec_id in ("1800rpm_40Nm", "1000rpm_40Nm"):
        row = recs.loc[rec_id]
        truth = json.loads(SAMPLE[rec_id].with_suffix(".truth.json").read_text())
        assert row["processed"] and row["processed_current"]
        assert row["cycles"] == len(truth["complete_cycles"])
        assert row["rpm_measured"] == pytest.approx(truth["rpm_mean"], rel=2e-3)
        contact = next(e for e in truth["events"] if 350 <= e["mean_deg"] <= 370)
        assert row["event_350_370_detected"]
        assert row["event_350_370_peak_deg"] == pytest.approx(contact["mean_deg"], abs=1.0)
    assert (
        recs.loc["1800rpm_40Nm", "processed_generation"] == recs.loc["1800rpm_40Nm", "generation"]
    )
    assert pd.isna(
        recs.loc["1000rpm_40Nm", "processed_generation"]
    )  # a single file does not record it
    # the sweep: one row per point and model, its summary's columns kept
    sims = frame[frame["kind"] == "simulation"]
    summary = pd.read_parquet(root / "sims" / "out" / "summary.parquet")
    assert list(sims["id"]) == list(summary["point_id"]) and list(sims["rpm"]) == [1000.0, 1800.0]
    np.testing.assert_allclose(sims["F_asperity_peak_N"], summary["F_asperity_peak_N"])
    assert set(sims["store"]) == {str(root / "sims" / "out")}


def test_reingest_drops_the_processed_state(campaign, tmp_path):
    from aetool.io import ingest
    from support import copy_store

    _, linked, _ = campaign
    store = copy_store(linked, tmp_path)
    before = campaign_index(store).set_index("id")
    assert before.loc["1800rpm_40Nm", "processed"]
    ingest(
        [SAMPLE["1000rpm_40Nm"]],
        store,
        channel_map=_cmap(SAMPLE["1000rpm_40Nm"]),
        rec_id="1800rpm_40Nm",
        force=True,
    )
    after = campaign_index(store).set_index("id")
    row = after.loc["1800rpm_40Nm"]
    assert (
        not row["processed"]
        and not row["processed_current"]
        and pd.isna(row["processed_generation"])
    )
    assert row["generation"] > before.loc["1800rpm_40Nm", "generation"] and row["torque_Nm"] == 40.0


def test_info_json_and_parquet_of_a_folder(campaign, run_cli, tmp_path):
    root, _, _ = campaign
    out = tmp_path / "index.parquet"
    code, stdout, err = run_cli("info", root, "--json", "--parquet", out)
    assert code == 0, err
    payload = json.loads(stdout)
    expected = campaign_index(root)
    assert payload["rows"] == records(expected) and payload["columns"] == list(expected.columns)
    assert payload["parquet"] == str(out) and payload["skipped"] == []
    assert len(payload["stores"]) == 2 and payload["sweeps"] == [str(root / "sims" / "out")]
    pd.testing.assert_frame_equal(pd.read_parquet(out), expected)
    # an existing index is not replaced without --force; with it, atomically (no temporary left)
    before = file_digest(out)
    code, stdout, err = run_cli("info", root, "--parquet", out)
    assert (
        code == 2 and stdout == "" and err.count("\n") == 1 and str(out) in err and "--force" in err
    )
    assert file_digest(out) == before
    code, _, err = run_cli(
        "info", root / "bench" / "old" / "single.h5", "--parquet", out, "--force"
    )
    assert code == 0, err
    assert list(pd.read_parquet(out)["id"]) == ["1000rpm_40Nm"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.parquet"]
    code, stdout, _ = run_cli("info", root)  # the text table
    assert code == 0 and "2 store(s), 3 recording(s), 2 simulated point(s)" in stdout
    assert "1000rpm_10Nm" in stdout and "raw" in stdout and "processed" in stdout


def test_info_of_one_store_keeps_its_keys_and_adds_the_rows(campaign, run_cli):
    _, linked, _ = campaign
    from aetool.store import open_store

    code, stdout, err = run_cli("info", linked, "--json")
    assert code == 0, err
    payload = json.loads(stdout)
    with open_store(linked) as s:
        summary = s.summary()
    assert {k: payload[k] for k in summary} == json.loads(
        json.dumps(summary)
    )  # the existing contract
    assert payload["layout"] == "linked" and [r["id"] for r in payload["rows"]] == s.ids


def test_bad_paths_are_one_line_exit_2(tmp_path, run_cli, campaign):
    root, linked, _ = campaign
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    for argv, word in (
        (("info", tmp_path / "nowhere"), "no such store or folder"),
        (("info", text), "not an HDF5 file"),
        (("info", root, "--parquet", tmp_path / "missing" / "i.parquet"), "does not exist"),
        (("info", root, "--parquet", tmp_path), "is a folder"),
    ):
        code, out, err = run_cli(*argv, "--json")
        assert (
            code == 2
            and out == ""
            and err.count("\n") == 1
            and err.startswith("aetool: ")
            and word in err
        ), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.h5"]
    # under a folder, a store that cannot be read is reported and skipped, the others indexed
    (tmp_path / "copy").mkdir()
    shutil.copyfile(linked, tmp_path / "copy" / linked.name)  # an index without its parts folder
    from support import copy_store

    copy_store(root / "bench" / "old" / "single.h5", tmp_path / "copy")
    code, out, err = run_cli("info", tmp_path / "copy", "--json")
    assert code == 0 and "linked.h5.d/ is missing" in err
    payload = json.loads(out)
    assert [r["id"] for r in payload["rows"]] == ["1000rpm_40Nm"]
    assert payload["skipped"][0]["path"] == str(tmp_path / "copy" / linked.name)
