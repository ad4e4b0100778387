"""``aetool demo``: the bundled samples end to end (ingest, process, simulate, report)."""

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
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(f"{r['id']}.png" for r in payload["recordings"])
    for rec in payload["processed"]:
        truth = json.loads((SAMPLES / f"{rec['id']}.truth.json").read_text())
        nominal = {ev["name"]: ev for ev in truth["events"]}
        events = {tuple(ev["window_deg"]): ev for ev in rec["events"]}
        asperity = events[(375.0, 385.0)]
        assert asperity["peak_deg"] is not None
        expected = next(e for e in nominal.values() if 375 <= e["nominal_deg"] <= 385)
        true_angle = sum(expected["per_cycle_deg"]) / len(expected["per_cycle_deg"])
        assert abs(asperity["peak_deg"] - true_angle) <= 0.25
    assert {s["model"] for s in payload["simulated"]} == {"original"}
    assert all(s["failed_steps"] == 0 for s in payload["simulated"])
    # a second run finds the samples already in the store and gives the same answer
    code, out2, err = run_cli("demo", "--out", tmp_path, "--json")
    assert code == 0, err
    assert json.loads(out2)["processed"] == payload["processed"]
