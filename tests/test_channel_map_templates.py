"""The channel-map templates in acquisition_formats/: a recording laid out as each template
describes is ingested with it, and every mapped channel comes out with the right values, unit,
role and rate.

The files are written by third-party writers (``numpy.tofile``, ``scipy.io.wavfile``, pandas,
``scipy.io.savemat``, npTDMS, asammdf) wherever the layout allows, so a template whose source
names, scales or units disagree with what the format reader produces fails here.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from aetool import open_store
from aetool.io import ingest

TEMPLATES = Path(__file__).resolve().parents[1] / "acquisition_formats"
N = 4000


def _raw(seed: int, n: int = N) -> np.ndarray:
    """Distinct int16 codes per channel (a ramp plus noise), so a swapped source shows."""
    rng = np.random.default_rng(seed)
    return (np.arange(n) * (seed + 1) % 20000 - 10000 + rng.integers(-50, 50, n)).astype(np.int16)


def _binary(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    """Interleaved little-endian int16, 4 channels, no header: raw × map scale."""
    raws = [_raw(i) for i in range(4)]
    path = tmp / "run.bin"
    np.stack(raws, axis=1).astype("<i2").tofile(path)
    fs = cmap["binary"]["fs_hz"]
    return path, {
        key: (raws[ch["source"]] * ch["scale"], fs) for key, ch in cmap["channels"].items()
    }


def _wav(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    """16-bit PCM: the reader gives ±1 full scale (code / 32768), the map scales that."""
    from scipy.io import wavfile

    raws = [_raw(i) for i in range(4)]
    fs = 200_000
    path = tmp / "run.wav"
    wavfile.write(path, fs, np.stack(raws, axis=1))
    return path, {
        key: (raws[ch["source"]] / 32768.0 * ch["scale"], float(fs))
        for key, ch in cmap["channels"].items()
    }


def _csv(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    import pandas as pd

    fs = 100_000.0
    cols = {cmap["time"]["source"]: np.arange(N) / fs}
    for i, ch in enumerate(cmap["channels"].values()):
        cols[ch["source"]] = _raw(i) * 1e-3
    path = tmp / "run.csv"
    pd.DataFrame(cols).to_csv(path, index=False, float_format="%.9g")
    return path, {
        key: (cols[ch["source"]] * ch.get("scale", 1.0), fs) for key, ch in cmap["channels"].items()
    }


def _mat(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    """A MATLAB v5 file with one column per channel and ``fs_hz``, as a scope script saves it."""
    from scipy.io import savemat

    fs = 50_000.0
    values = {ch["source"]: _raw(i) * 1e-3 for i, ch in enumerate(cmap["channels"].values())}
    path = tmp / "run.mat"
    savemat(path, {**{k: v[:, None] for k, v in values.items()}, "fs_hz": fs})
    return path, {
        key: (values[ch["source"]] * ch.get("scale", 1.0), fs)
        for key, ch in cmap["channels"].items()
    }


def _tdms(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    """int16 DAQmx-style raw codes with an NI linear scale on the AE channel."""
    from nptdms import ChannelObject, RootObject, TdmsWriter

    fs = 1_000_000.0
    slope = 10.0 / 32768
    objects, expect = [RootObject()], {}
    for i, (key, ch) in enumerate(cmap["channels"].items()):
        group, name = ch["source"].split("/")
        raw = _raw(i)
        props = {
            "wf_increment": 1.0 / fs,
            "wf_start_offset": 0.0,
            "unit_string": ch.get("unit", ""),
        }
        if key == "ae":
            props |= {
                "NI_Number_Of_Scales": 1,
                "NI_Scale[0]_Scale_Type": "Linear",
                "NI_Scale[0]_Linear_Slope": slope,
                "NI_Scale[0]_Linear_Y_Intercept": 0.0,
            }
        objects.append(ChannelObject(group, name, raw, properties=props))
        expect[key] = (
            (raw * slope if key == "ae" else raw.astype(float)) * ch.get("scale", 1.0),
            fs,
        )
    path = tmp / "run.tdms"
    with TdmsWriter(path) as w:
        w.write_segment(objects)
    return path, expect


def _mdf(tmp: Path, cmap: dict) -> tuple[Path, dict]:
    """MDF 4: the fast channels in one group, the 100 Hz speed signal in a group of its own."""
    from asammdf import MDF, Signal

    fast, slow = 1_000_000.0, 100.0
    mdf = MDF(version="4.10")
    expect, fast_sigs = {}, []
    for i, (key, ch) in enumerate(cmap["channels"].items()):
        if key == "speed":
            rpm = 1800.0 + 10.0 * np.sin(np.arange(40) / 5.0)
            mdf.append([Signal(rpm, np.arange(40) / slow, name=ch["source"], unit="rpm")])
            expect[key] = (rpm, slow)
            continue
        raw = _raw(i)
        fast_sigs.append(
            Signal(raw, np.arange(N) / fast, name=ch["source"], unit=ch.get("unit", ""))
        )
        expect[key] = (raw * ch.get("scale", 1.0), fast)
    mdf.append(fast_sigs)
    path = tmp / "run.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    return path, expect


LAYOUTS = {"binary": _binary, "wav": _wav, "csv": _csv, "mat": _mat, "tdms": _tdms, "mdf": _mdf}


def test_every_template_is_checked():
    # vallen's template maps parametric inputs (PA0, PA1), which no writer we have can create
    names = {p.name.split(".")[0] for p in TEMPLATES.glob("*.channels.toml")}
    assert names - set(LAYOUTS) == {"vallen"}


@pytest.mark.parametrize("fmt", sorted(LAYOUTS))
def test_template_maps_a_recording_in_its_layout(fmt, tmp_path):
    template = TEMPLATES / f"{fmt}.channels.toml"
    cmap = tomllib.loads(template.read_text())
    src, expect = LAYOUTS[fmt](tmp_path, cmap)
    store = tmp_path / "s.h5"
    # raw binary has no signature to detect: the format is named, as `--format binary` does
    ingest([src], store, fmt="binary" if fmt == "binary" else None, channel_map=template)
    rec = open_store(store).recording("run")
    assert sorted(rec.channels) == sorted(cmap["channels"])
    for key, ch in cmap["channels"].items():
        got = rec[key]
        values, fs = expect[key]
        assert got.role == key, key
        assert got.unit == ch.get("unit", ""), key
        assert got.fs_hz == pytest.approx(fs), key
        np.testing.assert_allclose(got.values(), values, rtol=1e-6, atol=1e-9, err_msg=key)
    assert rec.rpm == cmap["engine"]["rpm"] and rec.torque_Nm == cmap["engine"]["torque_Nm"]
    assert dict(rec.crank) | cmap["crank"] == dict(rec.crank)
