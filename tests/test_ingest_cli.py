"""``aetool ingest`` / ``aetool info`` from the command line: contract fields and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from support import file_digest


def write_binary(path: Path, n: int = 10_000, nan_at: slice | None = None) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    ae = rng.normal(size=n).astype(np.float32)
    enc = np.where((np.arange(n) // 25) % 2 == 0, 0.0, 5.0).astype(np.float32)
    if nan_at is not None:
        ae[nan_at] = np.nan
    get_reader("binary").write(
        path, [Signal("AE", ae, 1e5, unit="V"), Signal("Encoder", enc, 1e5, unit="V")]
    )
    return {"AE": ae, "Encoder": enc}


@pytest.fixture
def store_with_one(tmp_path, run_cli):
    write_binary(tmp_path / "first.bin")
    store = tmp_path / "s.h5"
    assert run_cli("ingest", tmp_path / "first.bin", "-o", store)[0] == 0
    return store


def test_ingest_json_contract(tmp_path, run_cli):
    write_binary(tmp_path / "rec.bin")
    code, out, _ = run_cli("ingest", tmp_path / "rec.bin", "-o", tmp_path / "s.h5", "--json")
    assert code == 0
    payload = json.loads(out)
    assert payload["store"] == str(tmp_path / "s.h5")
    rec = payload["recordings"][0]
    assert {"id", "source", "format", "sha256", "channels"} <= set(rec)
    assert rec["id"] == "rec" and rec["format"] == "binary" and len(rec["sha256"]) == 64
    ch = {c["name"]: c for c in rec["channels"]}
    assert {"name", "role", "unit", "fs_hz", "samples"} <= set(ch["AE"])
    assert ch["AE"]["role"] == "ae" and ch["Encoder"]["role"] == "encoder"
    assert ch["AE"]["fs_hz"] == 1e5 and ch["AE"]["samples"] == 10_000
    code, out, _ = run_cli("info", tmp_path / "s.h5", "--json")
    assert code == 0 and json.loads(out)["recordings"][0]["channels"][0]["samples"] == 10_000
    code, out, _ = run_cli("info", tmp_path / "s.h5")
    assert code == 0 and "rec" in out and "Encoder" in out


def test_channel_map_roles_scales_and_operating_point(tmp_path, run_cli):
    data = write_binary(tmp_path / "rec.bin")
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        '[channels.ae]\nsource = "AE"\nunit = "mV"\nscale = 1000.0\n'
        "[channels.encoder]\nsource = 1\n"
        "[crank]\nteeth = 36\nmissing = 1\n[engine]\nrpm = 1800\ntorque_Nm = 40\n"
    )
    assert (
        run_cli("ingest", tmp_path / "rec.bin", "-o", tmp_path / "s.h5", "--channels", cmap)[0] == 0
    )
    from aetool.store import open_store

    with open_store(tmp_path / "s.h5") as s:
        rec = s.recording()
        assert rec.rpm == 1800 and rec.torque_Nm == 40 and rec.crank["teeth"] == 36
        assert rec["ae"].unit == "mV"
        np.testing.assert_allclose(
            rec["ae"].values(), data["AE"].astype(np.float64) * 1000, rtol=1e-6
        )
        assert rec["encoder"].role == "encoder"
        assert "teeth = 36" in rec.channel_map


def test_nan_runs_are_kept_masked_and_reported(tmp_path, run_cli):
    write_binary(tmp_path / "rec.bin", nan_at=slice(100, 140))
    code, _, err = run_cli("ingest", tmp_path / "rec.bin", "-o", tmp_path / "s.h5")
    assert code == 0 and "40 NaN/Inf samples" in err
    with h5py.File(tmp_path / "s.h5", "r") as f:
        assert json.loads(f["recordings/rec/channels/AE"].attrs["invalid"]) == [[100, 140]]


def test_map_naming_a_missing_channel(tmp_path, store_with_one, run_cli):
    write_binary(tmp_path / "rec.bin")
    cmap = tmp_path / "map.toml"
    cmap.write_text('[channels.pressure]\nsource = "Pcyl"\n')
    before = file_digest(store_with_one)
    code, _, err = run_cli("ingest", tmp_path / "rec.bin", "-o", store_with_one, "--channels", cmap)
    assert code == 2 and "Pcyl" in err and "[channels.pressure]" in err and err.count("\n") == 1
    assert file_digest(store_with_one) == before


@pytest.mark.parametrize(
    "bad_map, words",
    [
        ("[channels.ae]\nunit = 'V'\n", "missing key 'source'"),
        ("[crank]\nteeth = 60\nmissing = 70\n", "missing = 70"),
        ("[crank]\nedge = 'both'\n", "edge"),
        ("[chanels.ae]\nsource = 0\n", "unknown table [chanels]"),
        ("this is = not toml =", "not valid TOML"),
    ],
)
def test_bad_channel_map(tmp_path, store_with_one, run_cli, bad_map, words):
    write_binary(tmp_path / "rec.bin")
    cmap = tmp_path / "map.toml"
    cmap.write_text(bad_map)
    before = file_digest(store_with_one)
    code, _, err = run_cli("ingest", tmp_path / "rec.bin", "-o", store_with_one, "--channels", cmap)
    assert code == 2 and words in err and str(cmap) in err
    assert file_digest(store_with_one) == before


@pytest.mark.parametrize(
    "suffix", [".csv", ".wav", ".mat", ".tdms", ".mf4", ".pridb", ".bin", ".xyz"]
)
def test_empty_file(tmp_path, store_with_one, run_cli, suffix):
    empty = tmp_path / f"empty{suffix}"
    empty.write_bytes(b"")
    before = file_digest(store_with_one)
    code, _, err = run_cli("ingest", empty, "-o", store_with_one)
    assert code == 2 and str(empty) in err and "empty" in err
    assert file_digest(store_with_one) == before


def test_unknown_format_lists_what_was_tried(tmp_path, store_with_one, run_cli):
    odd = tmp_path / "capture.xyz"
    odd.write_bytes(b"\x00\x01garbage that no reader knows" * 10)
    before = file_digest(store_with_one)
    code, _, err = run_cli("ingest", odd, "-o", store_with_one)
    assert code == 2 and "not recognised" in err and "tried:" in err and "binary" in err
    code, _, err = run_cli("ingest", odd, "-o", store_with_one, "--format", "nosuch")
    assert code == 2 and "unknown format 'nosuch'" in err
    assert file_digest(store_with_one) == before


def test_missing_input_and_usage_errors(tmp_path, run_cli):
    code, _, err = run_cli("ingest", tmp_path / "nope.wav", "-o", tmp_path / "s.h5")
    assert code == 2 and "no such file" in err
    code, _, err = run_cli("ingest", tmp_path / "nope.wav")
    assert code == 2 and "-o" in err
    assert not (tmp_path / "s.h5").exists()
