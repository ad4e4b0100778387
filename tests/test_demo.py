"""``aetool demo``: the bundled samples end to end (ingest, process, simulate, validate, report)."""

from __future__ import annotations

import json

import pytest

from support import SAMPLES


@pytest.mark.skipif(not any(SAMPLES.glob("qch1125_*.wav")), reason="bundled samples missing")
def test_demo_runs_the_chain_and_finds_the_events(tmp_path, run_cli):
    code, out, err = run_cli("demo", "--out", tmp_path, "--json")
    assert code == 0, err
    payload = json.loads(out)
    assert len(payload["recordings"]) == 4
    assert (tmp_path / "report.md").exists()
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(
        f"{r['id']}.png" for r in payload["recordings"]
    )
    for rec in payload["processed"]:
        truth = json.loads((SAMPLES / f"{rec['id']}.truth.json").read_text())
        nominal = {ev["name"]: ev for ev in truth["events"]}
        events = {tuple(ev["window_deg"]): ev for ev in rec["events"]}
        asperity = events[(375.0, 385.0)]
        assert asperity["peak_deg"] is not None
        expected = next(e for e in nominal.values() if 375 <= e["nominal_deg"] <= 385)
        true_angle = sum(expected["per_cycle_deg"]) / len(expected["per_cycle_deg"])
        assert abs(asperity["peak_deg"] - true_angle) <= 0.25
    assert {s["model"] for s in payload["simulated"]} == {"original", "improved1", "improved2"}
    assert all(s["failed_steps"] == 0 for s in payload["simulated"])
    # the chain ends in the validation: every recording paired with the run at its operating
    # point, scored, and the HTML report with the score in it
    validation = payload["validation"]
    assert payload["report"] == str(tmp_path / "report" / "index.html")
    page = (tmp_path / "report" / "index.html").read_text(encoding="utf-8")
    assert sorted(p["recording"]["id"] for p in validation["pairs"]) == sorted(
        r["id"] for r in payload["recordings"]
    )
    for pair in validation["pairs"]:
        assert (
            pair["run"]["rpm"] == pair["recording"]["rpm"]
            and pair["run"]["torque_Nm"] == pair["recording"]["torque_Nm"]
        )
        assert 0.0 <= pair["score"] <= 1.0
        assert f"{pair['score']:.3f}" in page
    assert 0.0 <= validation["score"] <= 1.0
    # the samples' asperity event (~380°) is seen; the rigid-liner model peaks near 366°, so
    # the offset is ~14° and the score stays below the default threshold
    for pair in validation["pairs"]:
        assert pair["windows"][0]["present"]
        assert 12.0 < pair["offset_deg"] < 17.0
        assert not pair["passed"]
    # the paper's load trend (higher load, larger peak) in both the AE and the model
    assert validation["trend"]["agrees"] is True
    # a second run finds the samples already in the store and gives the same answer
    code, out2, err = run_cli("demo", "--out", tmp_path, "--json")
    assert code == 0, err
    second = json.loads(out2)
    assert second["processed"] == payload["processed"]
    assert second["validation"]["score"] == payload["validation"]["score"]


@pytest.mark.slow  # the whole chain once more, for its text output (the test above checks the JSON)
@pytest.mark.skipif(not any(SAMPLES.glob("qch1125_*.wav")), reason="bundled samples missing")
def test_demo_prints_the_score_and_where_the_report_is(tmp_path, run_cli):
    code, out, err = run_cli("demo", "--out", tmp_path)
    assert code == 0, err
    assert "validation score " in out
    assert f"report: {tmp_path / 'report' / 'index.html'}" in out
