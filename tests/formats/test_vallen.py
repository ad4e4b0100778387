"""Vallen pridb/tradb reader/writer against vallenae's own reading of real acquisitions."""

from __future__ import annotations

import json
import shutil
import sqlite3
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

vallenae = pytest.importorskip("vallenae")
from vallenae.io import PriDatabase, TraDatabase, TraRecord  # noqa: E402

from aetool.errors import FormatError  # noqa: E402
from aetool.formats.base import Signal  # noqa: E402
from aetool.formats.registry import detect  # noqa: E402
from aetool.formats.vallen import VallenReader  # noqa: E402

REALDATA = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"
VAE = REALDATA / "vallenae"
BEARING = VAE / "examples" / "bearing"
STEEL = VAE / "examples" / "steel_plate"
TESTDATA = VAE / "tests" / "data"

realdata = pytest.mark.skipif(not VAE.is_dir(), reason="../shared/realdata not present")


@pytest.fixture
def reader() -> VallenReader:
    return VallenReader()


def _whole(reader, header, name, chunk_samples):
    chunks = sorted(
        reader.iter_chunks(header, [name], chunk_samples=chunk_samples), key=lambda c: c.start
    )
    assert all(len(c.data) <= chunk_samples for c in chunks)
    data = np.concatenate([c.data for c in chunks])
    gaps = [g for c in chunks for g in c.gaps]
    return data, gaps


def _reference(tradb: Path, channel: int, raw: bool):
    db = TraDatabase(str(tradb))
    try:
        return db.read_continuous_wave(channel, raw=raw, time_axis=True, show_progress=False)
    finally:
        db.close()


# -- real files ------------------------------------------------------------------------------


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("given", ["bearing.pridb", "bearing.tradb"])
def test_bearing_continuous_wave_equals_vallenae(reader, given):
    header = reader.read_header(BEARING / given)
    assert header.attrs["files"] == [str(BEARING / "bearing.pridb"), str(BEARING / "bearing.tradb")]
    ch = header.channel("ch1")
    assert (ch.dtype, ch.n_samples, ch.fs_hz, ch.unit) == ("int16", 2_450_000, 500_000.0, "V")
    assert ch.attrs["records"] == 490 and ch.attrs["gaps"] == 0
    data, gaps = _whole(reader, header, "ch1", 100_000)
    assert gaps == []
    raw_ref, t_ref = _reference(BEARING / "bearing.tradb", 1, raw=True)
    np.testing.assert_array_equal(data, raw_ref)
    assert ch.t0_s == t_ref[0]
    np.testing.assert_allclose(
        ch.t0_s + np.arange(ch.n_samples) / ch.fs_hz, t_ref, rtol=0, atol=1e-12
    )
    volts_ref, _ = _reference(BEARING / "bearing.tradb", 1, raw=False)
    # vallenae scales in float32 (np.multiply(raw, TR_mV*1e-3, dtype=float32)): the same
    # computation on our raw codes and scale gives its volts bit for bit
    np.testing.assert_array_equal(np.multiply(data, ch.scale, dtype=np.float32), volts_ref)
    np.testing.assert_allclose(data * ch.scale, volts_ref, rtol=1e-6)


@realdata
@pytest.mark.realdata
def test_bearing_parametric_and_start_time(reader):
    header = reader.read_header(BEARING / "bearing.pridb")
    pa = header.channel("PA0")
    assert pa.timebase == "parametric" and pa.unit == "V"
    assert pa.fs_hz == pytest.approx(100.0) and pa.n_samples == 490
    pri = PriDatabase(str(BEARING / "bearing.pridb"))
    ref = pri.read_parametric(show_progress=False)
    pri.close()
    volts = reader.read_range(header, "PA0", 0, pa.n_samples) * pa.scale
    np.testing.assert_allclose(volts * 1e3, ref["pa0"].to_numpy(), rtol=1e-14)
    assert pa.t0_s == ref["time"].iloc[0]
    # marker "2022-11-17 18:45:03" with "TimeZone: +01:00"
    assert header.start_time == datetime(2022, 11, 17, 17, 45, 3, tzinfo=UTC)


@realdata
@pytest.mark.realdata
def test_steel_plate_flac_and_plain_identical_and_equal_vallenae(reader):
    flac = reader.read_header(STEEL / "sample.tradb")
    plain = reader.read_header(STEEL / "sample_plain.tradb")
    assert [c.name for c in flac.channels if c.timebase == ""] == ["ch1", "ch2", "ch3", "ch4"]
    assert flac.start_time == datetime(2019, 9, 20, 8, 54, 52, tzinfo=UTC)
    for k in (1, 2, 3, 4):
        a = flac.channel(f"ch{k}")
        b = plain.channel(f"ch{k}")
        assert (a.n_samples, a.fs_hz, a.t0_s, a.scale) == (b.n_samples, b.fs_hz, b.t0_s, b.scale)
        assert a.fs_hz == 5e6
        da, _ = _whole(reader, flac, a.name, 10_000)
        db, _ = _whole(reader, plain, b.name, 7_777)
        np.testing.assert_array_equal(da, db)
        ref, t = _reference(STEEL / "sample.tradb", k, raw=True)
        np.testing.assert_array_equal(da, ref)
        assert a.t0_s == t[0]


@realdata
@pytest.mark.realdata
def test_signal_flac_raw_and_text_reference(reader):
    flac = reader.read_header(TESTDATA / "signal-flac.tradb")
    raw = reader.read_header(TESTDATA / "signal-raw.tradb")
    a = reader.read_range(flac, "ch1", 0, 1024)
    b = reader.read_range(raw, "ch1", 0, 1024)
    np.testing.assert_array_equal(a, b)
    text = np.loadtxt(TESTDATA / "signal.txt")
    assert int(text[1]) == 1024
    # signal.txt holds the signal before it was quantised to the int16 codes (V, 6 decimals):
    # every sample within half an LSB (plus the printing precision)
    lsb = flac.channel("ch1").scale
    np.testing.assert_allclose(a * lsb, text[2:], rtol=0, atol=0.5 * lsb + 5e-7)
    assert np.max(np.abs(a * lsb - text[2:])) > 0.25 * lsb  # and the text is not the codes
    assert "no sibling" in flac.attrs["warning"] and flac.start_time is None


# -- files made here: gaps, overlaps, round trip -----------------------------------------------


def _make_tradb(
    path: Path, records: list[tuple[float, int, np.ndarray]], fs: int = 1000, tr_mv: float = 0.01
) -> None:
    with TraDatabase(str(path), mode="rwc") as db:
        with db.connection() as con:
            con.execute(
                'INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) VALUES (1, 1, 1, ?, ?)',
                (tr_mv * 1e3, tr_mv),
            )
        db._parameter_table_cached = None
        for trai, (t, chan, data) in enumerate(records, start=1):
            db.write(
                TraRecord(
                    time=t,
                    channel=chan,
                    param_id=1,
                    pretrigger=0,
                    threshold=0.0,
                    samplerate=fs,
                    samples=len(data),
                    data=data * tr_mv * 1e-3,
                    trai=trai,
                )
            )


def test_gaps_zero_filled_and_flagged(tmp_path, reader):
    rng = np.random.default_rng(0)
    recs = [rng.integers(-3000, 3000, n).astype(np.int16) for n in (100, 50, 80)]
    path = tmp_path / "gaps.tradb"
    # records at 1.0 s, 1.2 s (100-sample gap), 1.25 s (gap-free), 1 kHz
    _make_tradb(path, [(1.0, 1, recs[0]), (1.2, 1, recs[1]), (1.25, 1, recs[2])])
    header = reader.read_header(path)
    ch = header.channel("ch1")
    assert (ch.n_samples, ch.t0_s, ch.attrs["gaps"], ch.attrs["gap_samples"]) == (330, 1.0, 1, 100)
    data, gaps = _whole(reader, header, "ch1", 64)
    assert sorted(gaps) == [(100, 128), (128, 192), (192, 200)]  # absolute, split by chunk
    np.testing.assert_array_equal(data[:100], recs[0])
    np.testing.assert_array_equal(data[100:200], 0)
    np.testing.assert_array_equal(data[200:], np.concatenate(recs[1:]))
    ref, _ = _reference(path, 1, raw=True)
    np.testing.assert_array_equal(data, ref)


def test_overlap_is_trimmed_earlier_record_wins(tmp_path, reader):
    first = np.arange(100, dtype=np.int16)
    second = np.full(100, 7, dtype=np.int16)
    path = tmp_path / "overlap.tradb"
    _make_tradb(path, [(0.0, 1, first), (0.09, 1, second)])  # 10 samples of overlap
    header = reader.read_header(path)
    ch = header.channel("ch1")
    assert (ch.n_samples, ch.attrs["overlap_samples"]) == (190, 10)
    data = reader.read_range(header, "ch1", 0, 190)
    np.testing.assert_array_equal(data[:100], first)
    np.testing.assert_array_equal(data[100:], 7)


def test_write_detect_read_round_trip(tmp_path, reader):
    rng = np.random.default_rng(5)
    start = datetime(2024, 3, 1, 12, 0, 0, 250_000, tzinfo=UTC)
    signals = [
        Signal(
            "AE1", rng.integers(-32768, 32767, 150_001, dtype=np.int16), 2_000_000, "V", 3.05e-6
        ),
        Signal("AE2", rng.integers(-500, 500, 70_000, dtype=np.int16), 1_000_000, "V", 1.5e-6),
    ]
    written = reader.write(tmp_path / "bench.pridb", signals, start_time=start)
    assert written == [tmp_path / "bench.pridb", tmp_path / "bench.tradb"]
    for given in written:
        found = detect(given)
        assert found.name == "vallen"
        header = found.read_header(given)
        assert header.start_time == datetime(2024, 3, 1, 12, 0, 0, tzinfo=UTC)
        for k, sig in enumerate(signals, start=1):
            ch = header.channel(f"ch{k}")
            assert ch.fs_hz == sig.fs_hz and ch.n_samples == len(sig.data)
            assert ch.scale == pytest.approx(sig.scale, rel=1e-15) and ch.unit == "V"
            assert ch.t0_s == pytest.approx(0.25, abs=0.5 / sig.fs_hz)  # sub-second start
            data, gaps = _whole(found, header, ch.name, 40_000)
            assert gaps == []
            np.testing.assert_array_equal(data, sig.data)
            ref, _ = _reference(written[1], k, raw=True)
            np.testing.assert_array_equal(ref, sig.data)


def test_writer_rejects_what_vallen_cannot_hold(tmp_path, reader):
    with pytest.raises(ValueError, match="int16"):
        reader.write(tmp_path / "x.tradb", [Signal("a", np.zeros(10), 1000.0)])
    with pytest.raises(ValueError, match="offset 0"):
        reader.write(
            tmp_path / "x.tradb", [Signal("a", np.zeros(10, np.int16), 1000.0, "V", 1.0, 2.0)]
        )


# -- bad input -------------------------------------------------------------------------------


def test_missing_sibling_empty_wrong_magic(tmp_path, reader):
    pridb = tmp_path / "lonely.pridb"
    PriDatabase.create(str(pridb))
    with pytest.raises(FormatError, match=r"lonely\.pridb: missing sibling lonely\.tradb"):
        reader.read_header(pridb)
    empty = tmp_path / "empty.tradb"
    empty.write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.tradb: file is empty"):
        reader.read_header(empty)
    wrong = tmp_path / "wrong.tradb"
    wrong.write_bytes(b"TDSm" + bytes(500))
    assert not reader.can_read(wrong)
    with pytest.raises(FormatError, match=r"wrong\.tradb: not a Vallen database"):
        reader.read_header(wrong)
    with pytest.raises(FormatError, match=r"gone\.tradb: no such file"):
        reader.read_header(tmp_path / "gone.tradb")


def test_missing_channel(tmp_path, reader):
    path = tmp_path / "one.tradb"
    _make_tradb(path, [(0.0, 1, np.arange(10, dtype=np.int16))])
    header = reader.read_header(path)
    with pytest.raises(FormatError, match=r"one\.tradb: no channel 'ch2'"):
        reader.read_range(header, "ch2", 0, 1)
    with pytest.raises(FormatError, match="outside"):
        reader.read_range(header, "ch1", 0, 11)


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("fraction", [0.01, 0.1, 0.5, 0.9, 0.999])
@pytest.mark.parametrize("which", ["tradb", "pridb"])
def test_truncated_real_file_is_format_error(tmp_path, reader, fraction, which):
    for src in STEEL.glob("sample.*db"):
        shutil.copy(src, tmp_path / src.name)
    victim = tmp_path / f"sample.{which}"
    data = victim.read_bytes()
    victim.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(FormatError, match=r"sample\.(tradb|pridb)") as info:
        header = reader.read_header(tmp_path / "sample.tradb")
        for ch in header.channels:
            reader.read_range(header, ch.name, 0, ch.n_samples)
    assert "\n" not in str(info.value)


@realdata
@pytest.mark.realdata
def test_flipped_bytes_never_leak_library_errors(tmp_path, reader):
    src = STEEL / "sample_plain.tradb"
    data = src.read_bytes()
    rng = np.random.default_rng(2)
    bad = tmp_path / "sample_plain.tradb"
    caught = 0
    for pos in [0, *rng.integers(0, 8192, 20), *rng.integers(0, len(data), 10)]:
        flipped = bytearray(data)
        flipped[pos] ^= 0xFF
        bad.write_bytes(bytes(flipped))
        try:
            header = reader.read_header(bad)
            for ch in header.channels:
                reader.read_range(header, ch.name, 0, ch.n_samples)
        except FormatError as exc:
            assert str(bad) in str(exc) and "\n" not in str(exc)
            caught += 1
    assert caught > 0


def test_not_a_vallen_sqlite(tmp_path, reader):
    path = tmp_path / "other.tradb"
    with sqlite3.connect(path) as con:
        con.execute("CREATE TABLE x (a INT)")
    assert not reader.can_read(path)
    with pytest.raises(FormatError, match=r"other\.tradb"):
        reader.read_header(path)


@realdata
def test_ingest_without_map_gives_ae_role_to_transient_channels(tmp_path, run_cli):
    """An AE system's waveform channels are AE without a channel map; parametric inputs are not."""
    code, out, err = run_cli("ingest", BEARING / "bearing.pridb", "-o", tmp_path / "s.h5", "--json")
    assert code == 0, err
    roles = {c["name"]: c["role"] for c in json.loads(out)["recordings"][0]["channels"]}
    assert roles == {"ch1": "ae", "PA0": "other"}
