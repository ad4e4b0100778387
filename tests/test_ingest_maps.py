"""Channel maps at ingest: the map beside each input, and a re-ingest with a changed map."""

from __future__ import annotations

import json

import h5py


def _synth(run_cli, path, rpm):
    code, _, err = run_cli(
        "synth",
        "-o",
        path,
        "--format",
        "wav",
        "--rpm",
        rpm,
        "--cycles",
        "2",
        "--fs",
        "200000",
        "--seed",
        "1",
    )
    assert code == 0, err


def test_each_input_takes_the_map_beside_it(run_cli, tmp_path):
    a, b = tmp_path / "a.wav", tmp_path / "b.wav"
    _synth(run_cli, a, "1800")
    _synth(run_cli, b, "1000")
    store = tmp_path / "s.h5"
    code, out, err = run_cli("ingest", a, b, "-o", store, "--json")
    assert code == 0, err
    with h5py.File(store) as f:
        assert f["recordings/a"].attrs["rpm"] == 1800.0
        assert f["recordings/b"].attrs["rpm"] == 1000.0
    assert {r["id"] for r in json.loads(out)["recordings"]} == {"a", "b"}


def test_reingest_with_another_map_says_so(run_cli, tmp_path):
    a = tmp_path / "a.wav"
    _synth(run_cli, a, "1800")
    store = tmp_path / "s.h5"
    assert run_cli("ingest", a, "-o", store)[0] == 0
    before = store.read_bytes()
    # the same file again with its own map: nothing to do
    code, _, err = run_cli("ingest", a, "-o", store)
    assert code == 0 and store.read_bytes() == before
    changed = tmp_path / "other.channels.toml"
    changed.write_text(
        (tmp_path / "a.channels.toml").read_text().replace("rpm = 1800", "rpm = 1790")
    )
    code, _, err = run_cli("ingest", a, "-o", store, "--channels", changed)
    assert code == 2 and "another channel map" in err and "--force" in err
    assert err.count("\n") == 1 and store.read_bytes() == before
    code, _, err = run_cli("ingest", a, "-o", store, "--channels", changed, "--force")
    assert code == 0, err
    with h5py.File(store) as f:
        assert f["recordings/a"].attrs["rpm"] == 1790.0


def test_raw_binary_described_only_by_the_maps_binary_table(run_cli, tmp_path):
    """A .bin file with no descriptor beside it is read as the channel map's [binary] table
    says (without --format); an incomplete table is named as the thing that is wrong."""
    import numpy as np

    from aetool.store import open_store

    samples = np.arange(-3000, 3000, dtype="<i2").reshape(-1, 2)  # 3000 frames × 2 channels
    raw = tmp_path / "scope.bin"
    raw.write_bytes(samples.tobytes())
    full = tmp_path / "full.toml"
    full.write_text(
        '[binary]\ndtype = "int16"\nchannels = 2\nfs_hz = 5000.0\nnames = ["AE", "Encoder"]\n'
    )
    store = tmp_path / "s.h5"
    code, out, err = run_cli("ingest", raw, "-o", store, "--channels", full, "--json")
    assert code == 0, err
    assert json.loads(out)["recordings"][0]["format"] == "binary"
    with open_store(store) as st:
        rec = st.recording("scope")
        np.testing.assert_array_equal(rec["AE"].raw(0, 3000), samples[:, 0])
        np.testing.assert_array_equal(rec["Encoder"].raw(0, 3000), samples[:, 1])
        assert rec["AE"].fs_hz == 5000.0
    partial = tmp_path / "partial.toml"
    partial.write_text('[binary]\ndtype = "int16"\n')
    code, _, err = run_cli("ingest", raw, "-o", tmp_path / "t.h5", "--channels", partial)
    assert code == 2 and err.count("\n") == 1
    assert "[binary] table" in err and "'channels' missing" in err
    assert not (tmp_path / "t.h5").exists()
