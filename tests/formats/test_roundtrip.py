"""The one check every format goes through: write → detect → ingest → compare.

(The idea of MNE's ``_test_raw_reader`` and ObsPy's waveform-plugin tests.) Each writable format
writes the same signals; the store must then hold the same raw samples, scaling, rates and
units, and reading the file lazily with ``aetool.read`` must agree with the store.
"""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from aetool.formats.base import Signal
from aetool.formats.registry import BUILTIN, detect, get_reader
from aetool.io import ingest, read
from aetool.store import open_store

FS_AE = 200_000.0


def signals(single_rate: bool) -> list[Signal]:
    rng = np.random.default_rng(42)
    n = 30_011  # not a multiple of any chunk size
    ae = rng.integers(-32768, 32767, n, dtype=np.int16)
    encoder = np.where((np.arange(n) // 50) % 2 == 0, 0, 20000).astype(np.int16)
    fs_p = FS_AE if single_rate else FS_AE / 10
    n_p = n if single_rate else n // 10
    pressure = (rng.normal(size=n_p) * 1000).astype(np.int16)
    return [
        Signal("AE", ae, FS_AE, unit="V", scale=1.0 / 32768),
        Signal("Encoder", encoder, FS_AE, unit="V", scale=5.0 / 32768),
        Signal("Pressure", pressure, fs_p, unit="bar", scale=0.01, offset=1.0),
    ]


def writable_formats() -> list[str]:
    names = []
    for name in BUILTIN:
        try:
            reader = get_reader(name)
        except Exception:
            continue  # module not installed
        if reader.writable:
            names.append(name)
    return names


EXT = {
    "csv": ".csv",
    "binary": ".bin",
    "wav": ".wav",
    "mat": ".mat",
    "tdms": ".tdms",
    "mdf": ".mf4",
    "vallen": ".pridb",
}


@pytest.mark.parametrize("fmt", writable_formats())
def test_write_detect_ingest_compare(tmp_path, fmt):
    reader = get_reader(fmt)
    sigs = signals(reader.single_rate)
    if fmt == "vallen":
        # an AE system records numbered AE channels
        sigs = [Signal("ch1", sigs[0].data, sigs[0].fs_hz, unit="V", scale=sigs[0].scale)]
    if fmt == "wav":
        # WAV carries full-scale fractions, not units or offsets: the channel map supplies those
        sigs = [Signal(s.name, s.data, s.fs_hz) for s in sigs]
    path = tmp_path / f"rec{EXT[fmt]}"
    start = datetime(2026, 5, 4, 12, 30, 0, tzinfo=UTC)
    written = reader.write(path, sigs, start_time=start)
    assert path in written
    assert detect(path).name == fmt
    store = tmp_path / "s.h5"
    ingest([path], store, chunk_samples=4099)
    with open_store(store) as s:
        rec = s.recording("rec")
        stored = list(rec.channels.values())
        assert len(stored) >= len(sigs)
        for sig in sigs:
            match = [
                c
                for c in stored
                if c.source_name.rsplit("/", 1)[-1].startswith(sig.name)
                or c.name.startswith(sig.name)
            ]
            assert match, f"{fmt}: channel {sig.name} missing from {[c.name for c in stored]}"
            ch = match[0]
            expected = sig.data.astype(np.float64) * sig.scale + sig.offset
            if fmt == "wav":
                bits = sig.data.dtype.itemsize * 8
                expected = sig.data.astype(np.float64) / 2 ** (bits - 1)
            np.testing.assert_allclose(
                ch.values(), expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max()
            )
            assert ch.fs_hz == pytest.approx(sig.fs_hz, rel=1e-9)
            if sig.unit and fmt != "wav":
                assert ch.unit == sig.unit
        lazy = read(path)
        for name, ch in rec.channels.items():
            np.testing.assert_allclose(lazy[name].values(10, 2000), ch.values(10, 2000))
