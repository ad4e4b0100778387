"""``aetool process`` and the pipeline configuration, on stores written from test recordings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from aesig_helpers import make_recording, write_store

from aetool.cli import main
from aetool.errors import InputError
from aetool.recording import Recording
from aetool.resources import pipeline_template_path
from aetool.signal.pipeline import PipelineConfig, load_config, parse_config
from aetool.store import open_store

PIPELINE_TOML = pipeline_template_path()  # the shipped template (aetool/data/pipeline.toml)


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_shipped_config_is_the_defaults():
    cfg = load_config(PIPELINE_TOML)
    d = PipelineConfig()
    for section in ("highpass", "denoise", "angle", "stft", "events", "clipping", "chunk_samples"):
        assert getattr(cfg, section) == getattr(d, section), section


@pytest.mark.parametrize(
    "text,match",
    [
        ("[highpass]\ncutoff_hz = -5.0", r"\[highpass\] cutoff_hz = -5.0: expected > 0 Hz"),
        ("[highpass]\ncutof_hz = 5.0", r"\[highpass\]: unknown key 'cutof_hz'"),
        ("[angle]\nbin_deg = 0.7", r"\[angle\] bin_deg = 0.7: .*deg"),
        (
            "[events]\nwindows = [[380, 370]]",
            r"\[events\] windows = \[\[380, 370\]\]: \[380, 370\] deg: expected lo < hi",
        ),
        ("[denoise]\nmethod = 'Fancy'", r"\[denoise\] method = 'Fancy'"),
        ("[stft]\nhop = 5000", r"\[stft\] hop = 5000: .*samples"),
        ("[crank]\nrpm_max = 50.0", r"\[crank\] rpm_min = 100.0"),
        ("[crank]\nteeth_count = 5", r"\[crank\]: unknown key 'teeth_count'"),
        ("[pipeline]\nchunk_samples = 10", r"chunk_samples = 10: expected 4096"),
        ("[bogus]\nx = 1", r"unknown table \[bogus\]"),
        ("[highpass]\nenabled = 1", r"enabled = 1: expected true or false"),
    ],
)
def test_bad_config_values_are_named(text, match):
    with pytest.raises(InputError, match=match):
        parse_config(text, Path("p.toml"))


@pytest.fixture(scope="module")
def good_store(tmp_path_factory):
    rec, _ = make_recording(rpm=1800.0, cycles=6.3, fs=1e6, ae_int16=True)
    rec2, _ = make_recording(rpm=1000.0, cycles=4.3, fs=1e6, seed=5)
    rec2 = Recording("second", rec2.channels, crank=rec2.crank, rpm=1000.0)
    path = tmp_path_factory.mktemp("s") / "store.h5"
    return write_store(path, [Recording("first", rec.channels, crank=rec.crank, rpm=1800.0), rec2])


def test_process_all_recordings_json(good_store, capsys):
    code, out, err = _run(["process", str(good_store), "--json"], capsys)
    assert code == 0, err
    js = json.loads(out)
    assert [r["id"] for r in js["recordings"]] == ["first", "second"]
    first = js["recordings"][0]
    assert first["rpm_mean"] == pytest.approx(1800.0, rel=0.005)
    assert first["cycles"] >= 5
    ev = first["events"]
    assert [e["window_deg"] for e in ev] == [[350.0, 370.0], [375.0, 385.0]]
    assert ev[0]["peak_deg"] == pytest.approx(361.0, abs=0.25)
    assert ev[1]["peak_deg"] == pytest.approx(380.0, abs=0.25)
    assert ev[1]["peak_ci_deg"][0] < ev[1]["peak_deg"] < ev[1]["peak_ci_deg"][1]
    with open_store(good_store) as store:
        proc = store.processed("first")
        assert {"crank", "ae_rms", "events", "stft", "pressure", "speed", "history"} <= set(proc)
        steps = [h["step"] for h in proc["history"]]
        assert steps[:5] == ["crank_angle", "highpass", "denoise", "angle_bins", "stft"]
        assert all("aetool_version" in h for h in proc["history"])
        assert proc["ae_rms"]["values"].shape[1] == 7200
        assert np.isfinite(proc["stft"]["mean_psd"]).any()


def test_process_one_id_with_windows(good_store, tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[stft]\nenabled = false\n[denoise]\nmethod = 'SureShrink'\n")
    code, out, err = _run(
        [
            "process",
            str(good_store),
            "--id",
            "second",
            "--config",
            str(cfg),
            "--window",
            "355",
            "368",
            "--window",
            "150",
            "170",
            "--json",
        ],
        capsys,
    )
    assert code == 0, err
    rec = json.loads(out)["recordings"]
    assert len(rec) == 1 and rec[0]["id"] == "second"
    e1, e2 = rec[0]["events"]
    assert e1["window_deg"] == [355.0, 368.0] and e1["detected"]
    assert e2["window_deg"] == [150.0, 170.0] and e2["detected"] is False and e2["peak_deg"] is None
    code, out, _ = _run(["process", str(good_store), "--id", "second"], capsys)
    assert code == 0 and "second:" in out and "peak" in out


def _bad_store(tmp_path, rec):
    return write_store(tmp_path / "bad.h5", [rec])


def _one_line_error(code, err, pattern):
    import re

    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("aetool:")]
    assert len(lines) == 1, err
    assert re.search(pattern, lines[0]), lines[0]


def test_bad_no_encoder(tmp_path, capsys):
    rec, _ = make_recording(cycles=3.2, encoder=False)
    path = _bad_store(tmp_path, rec)
    before = path.read_bytes()
    code, _, err = _run(["process", str(path)], capsys)
    _one_line_error(code, err, "no 'encoder' or 'angle' channel")
    assert path.read_bytes() == before  # nothing written


def test_bad_no_gap(tmp_path, capsys):
    rec, _ = make_recording(cycles=3.2, missing=0, crank_extra={"missing": 2})
    code, _, err = _run(["process", str(_bad_store(tmp_path, rec))], capsys)
    _one_line_error(code, err, "no gap of 2 missing teeth")


def test_bad_too_many_tooth_errors(tmp_path, capsys):
    rec, _ = make_recording(cycles=3.2, rpm=1800.0)
    enc = rec.channel("encoder")
    x = np.array(enc.data, copy=True)
    # blank a stretch of three teeth twice a revolution: not repairable
    for start in range(30000, x.size - 20000, 60000):
        x[start : start + 1500] = 0.0
    bad = Recording("bad", {**rec.channels, "Encoder": enc.with_data(x)}, crank=rec.crank)
    code, _, err = _run(["process", str(_bad_store(tmp_path, bad))], capsys)
    _one_line_error(code, err, r"too many tooth errors: \d+ unrepairable.* at \d+\.\d+ s")


def test_bad_fewer_than_two_cycles(tmp_path, capsys):
    rec, _ = make_recording(cycles=1.5)
    code, _, err = _run(["process", str(_bad_store(tmp_path, rec))], capsys)
    _one_line_error(code, err, r"complete 720° cycle\(s\).*needs at least 2")


def test_bad_speed_out_of_range(tmp_path, capsys):
    rec, _ = make_recording(cycles=3.2, rpm=1800.0)
    cfg = tmp_path / "p.toml"
    cfg.write_text("[crank]\nrpm_max = 1200.0\n")
    code, _, err = _run(["process", str(_bad_store(tmp_path, rec)), "--config", str(cfg)], capsys)
    _one_line_error(
        code, err, r"speed 1[78]\d\d\.\d rpm .* outside the plausible range 100–1200 rpm"
    )


def test_clipped_ae_warns_and_keeps_going(tmp_path, capsys):
    rec, _ = make_recording(cycles=3.3, ae_int16=True, events=((361.0, 2.0), (380.0, 0.15)))
    code, out, err = _run(["process", str(_bad_store(tmp_path, rec)), "--json"], capsys)
    assert code == 0
    assert "warning" in err and "clipped" in err
    r = json.loads(out)["recordings"][0]
    assert r["clipped_fraction"] > 0
    assert any("clipped" in w for w in r["warnings"])


@pytest.mark.filterwarnings("ignore:AE channel")
def test_threads_and_precision_do_not_change_results():
    from aetool.signal.pipeline import run

    rec, _ = make_recording(rpm=1800.0, cycles=4.3, fs=1e6, ae_int16=True)
    base = PipelineConfig(chunk_samples=50000)
    a = run(
        rec,
        PipelineConfig(**{**base.__dict__, "threads": False, "dtype": "float64"}),
        progress=False,
    )
    b = run(
        rec,
        PipelineConfig(**{**base.__dict__, "threads": True, "dtype": "float64"}),
        progress=False,
    )
    c = run(
        rec,
        PipelineConfig(**{**base.__dict__, "threads": True, "dtype": "float32"}),
        progress=False,
    )
    np.testing.assert_array_equal(a.ae.values, b.ae.values)
    np.testing.assert_allclose(
        c.ae.values, a.ae.values, rtol=1e-3, atol=1e-5 * np.nanmax(a.ae.values)
    )
    assert a.events.to_json()[1]["peak_deg"] == pytest.approx(
        c.events.to_json()[1]["peak_deg"], abs=0.01
    )
    # chunked equals one block (denoising thresholds are estimated per block, so compare the
    # high-pass → binning → STFT path; the denoiser's own chunking is tested on fixed thresholds)
    from aetool.signal.pipeline import DenoiseConfig

    off = {
        **base.__dict__,
        "threads": False,
        "dtype": "float64",
        "denoise": DenoiseConfig(enabled=False),
    }
    e = run(rec, PipelineConfig(**off), progress=False)
    d = run(
        rec, PipelineConfig(**{**off, "chunk_samples": rec.channel("ae").n_samples}), progress=False
    )
    np.testing.assert_allclose(d.ae.values, e.ae.values, rtol=1e-6)
    np.testing.assert_allclose(d.stft["mean_psd"], e.stft["mean_psd"], rtol=1e-4)
