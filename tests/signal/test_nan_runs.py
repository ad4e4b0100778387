"""A dropout (a run of NaN samples) in the AE is left out of the angle-domain products and
reported; it does not turn every product into NaN."""

from __future__ import annotations

import json

import numpy as np


def _csv_with_dropout(run_cli, path, dropout_s=0.049):
    code, _, err = run_cli(
        "synth", "-o", path, "--format", "csv", "--rpm", "1800", "--cycles", "4", "--seed", "3"
    )
    assert code == 0, err
    lines = path.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    rows = body[1:]
    i0 = len(rows) // 3
    k = int(dropout_s * 1e6)  # the simulator's default 1 MS/s
    for i in range(i0, i0 + k):
        f = rows[i].split(",")
        f[1] = "nan"
        rows[i] = ",".join(f)
    path.write_text("\n".join([*head, body[0], *rows]) + "\n")
    return k


def test_nan_run_is_masked_not_spread(run_cli, tmp_path):
    import h5py

    src = tmp_path / "r.csv"
    k = _csv_with_dropout(run_cli, src)
    store = tmp_path / "s.h5"
    assert run_cli("ingest", src, "-o", store, "--channels", tmp_path / "r.channels.toml")[0] == 0
    code, out, err = run_cli("process", store, "--json")
    assert code == 0, err
    rec = json.loads(out)["recordings"][0]
    assert any(f"{k} non-finite samples" in w for w in rec["warnings"])
    assert "bins masked" in err
    truth = json.loads((tmp_path / "r.truth.json").read_text())
    events = {tuple(e["window_deg"]): e for e in rec["events"]}
    assert events[(375.0, 385.0)]["detected"]
    true_deg = next(e["mean_deg"] for e in truth["events"] if e["name"] == "asperity")
    assert abs(events[(375.0, 385.0)]["peak_deg"] - true_deg) < 1.0
    with h5py.File(store) as f:
        rms = f["recordings/r/processed/ae_rms/values"][()]
    masked = np.isnan(rms)
    # the dropout's 49 ms is 530° at 1800 rpm: that much of one or two cycles, no more
    assert 0 < masked.sum() <= 1.1 * 5400 + 200
    assert np.isfinite(rms[~masked]).all()
