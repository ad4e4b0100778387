"""TDMS reader/writer against npTDMS's own reading of real NI files."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

nptdms = pytest.importorskip("nptdms")

from aetool.errors import FormatError  # noqa: E402
from aetool.formats.base import Signal  # noqa: E402
from aetool.formats.registry import detect  # noqa: E402
from aetool.formats.tdms import TdmsReader  # noqa: E402

REALDATA = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"
TDMS_DIR = REALDATA / "npTDMS" / "nptdms" / "test" / "data"
REAL_FILES = ["raw1.tdms", "big_endian.tdms", "Digital_Input.tdms", "raw_timestamps.tdms"]

realdata = pytest.mark.skipif(not TDMS_DIR.is_dir(), reason="../shared/realdata not present")


def _physical(reader: TdmsReader, header, name: str) -> np.ndarray:
    ch = header.channel(name)
    return reader.read_range(header, name, 0, ch.n_samples) * ch.scale + ch.offset


@pytest.fixture
def reader() -> TdmsReader:
    return TdmsReader()


# -- real files ------------------------------------------------------------------------------


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("fname", REAL_FILES)
def test_real_file_equals_nptdms(reader, fname):
    path = TDMS_DIR / fname
    assert reader.can_read(path)
    header = reader.read_header(path)
    ref = nptdms.TdmsFile.read(path)
    ref_names = [f"{g.name}/{c.name}" for g in ref.groups() for c in g.channels()]
    assert [c.name for c in header.channels] == ref_names
    for ch in header.channels:
        group, _, chan = ch.name.rpartition("/")
        expected = ref[group][chan][:]
        raw = reader.read_range(header, ch.name, 0, ch.n_samples)
        assert raw.dtype == np.dtype(ch.dtype)
        got = raw * ch.scale + ch.offset if ch.attrs["tdms_scaling"] == "linear" else raw
        np.testing.assert_array_equal(got, expected)
        assert ch.fs_hz == pytest.approx(1.0 / ref[group][chan].properties["wf_increment"])


@realdata
@pytest.mark.realdata
def test_raw1_keeps_daqmx_integers_with_linear_scale(reader):
    header = reader.read_header(TDMS_DIR / "raw1.tdms")
    assert len(header.channels) == 7
    raw_ref = nptdms.TdmsFile.read(TDMS_DIR / "raw1.tdms")
    for ch in header.channels:
        assert ch.dtype == "int16"
        assert ch.n_samples == 2000
        assert ch.fs_hz == pytest.approx(50_000.0)
        assert ch.unit == "Volts"
        assert ch.scale == pytest.approx(3.0518e-4, rel=1e-4)
        assert ch.offset == 0.0
        group, _, chan = ch.name.rpartition("/")
        raw = reader.read_range(header, ch.name, 0, 2000)
        np.testing.assert_array_equal(raw, raw_ref[group][chan].read_data(scaled=False)[0])
    assert header.start_time == datetime(2016, 12, 15, 22, 35, 21, tzinfo=UTC)


@realdata
@pytest.mark.realdata
def test_digital_input_uint8_2khz(reader):
    header = reader.read_header(TDMS_DIR / "Digital_Input.tdms")
    main = header.channels[0]
    assert main.dtype == "uint8"
    assert main.n_samples == 20_000
    assert main.fs_hz == pytest.approx(2000.0)
    assert header.start_time.tzinfo is not None
    assert header.start_time.replace(microsecond=0) == datetime(2012, 7, 9, 23, 58, 24, tzinfo=UTC)
    data = reader.read_range(header, main.name, 0, main.n_samples)
    assert set(np.unique(data)) <= {0, 1}


@realdata
@pytest.mark.realdata
def test_big_endian_relative_time_has_no_start_time(reader):
    header = reader.read_header(TDMS_DIR / "big_endian.tdms")
    assert header.start_time is None  # wf_start_time is the 1904 epoch: relative time
    assert [c.n_samples for c in header.channels] == [3500, 3500]
    assert all(c.t0_s == 0.0 and c.fs_hz == pytest.approx(1000.0) for c in header.channels)


@realdata
@pytest.mark.realdata
def test_sub_microsecond_start_time_is_kept_in_t0(reader):
    path = TDMS_DIR / "raw_timestamps.tdms"
    header = reader.read_header(path)
    with nptdms.TdmsFile.open(path, raw_timestamps=True) as f:
        exact = f["Untitled"]["Untitled"].properties["wf_start_time"].as_datetime64("ns")
    ch = header.channels[0]
    start = np.datetime64(header.start_time.replace(tzinfo=None), "ns")
    got = start + np.timedelta64(round(ch.t0_s * 1e9), "ns")
    # npTDMS's as_datetime64 truncates through a float: allow its 1 ns
    assert abs((got - exact).astype("int64")) <= 1
    assert 0.0 < ch.t0_s < 1e-6


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("fname", REAL_FILES)
def test_iter_chunks_small_blocks_reassemble(reader, fname):
    header = reader.read_header(TDMS_DIR / fname)
    pieces: dict[str, list] = {c.name: [] for c in header.channels}
    for chunk in reader.iter_chunks(header, chunk_samples=333):
        assert len(chunk.data) <= 333
        assert chunk.gaps == ()
        pieces[chunk.channel].append((chunk.start, chunk.data))
    for ch in header.channels:
        blocks = sorted(pieces[ch.name], key=lambda b: b[0])
        whole = np.concatenate([b for _, b in blocks])
        np.testing.assert_array_equal(whole, reader.read_range(header, ch.name, 0, ch.n_samples))


# -- writer round trip -----------------------------------------------------------------------


def test_write_detect_read_round_trip(tmp_path, reader):
    rng = np.random.default_rng(1)
    start = datetime(2024, 3, 1, 12, 0, 0, 250_000, tzinfo=UTC)
    signals = [
        Signal("AE", rng.integers(-32768, 32767, 5003, dtype=np.int16), 1e6, "V", 3.05e-4, 0.01),
        Signal("Pressure", rng.normal(50, 5, 501), 1e5, "bar"),
        Signal("Encoder", (rng.random(2000) > 0.5).astype(np.uint8), 2e5, ""),
    ]
    path = tmp_path / "bench.tdms"
    assert reader.write(path, signals, start_time=start) == [path]
    found = detect(path)
    assert found.name == "tdms"
    header = found.read_header(path)
    assert header.start_time == start
    ref = nptdms.TdmsFile.read(path)
    for sig in signals:
        ch = header.channel(f"aetool/{sig.name}")
        assert ch.dtype == sig.data.dtype.name
        assert ch.fs_hz == pytest.approx(sig.fs_hz, rel=1e-12)
        assert (ch.unit, ch.scale, ch.offset) == (sig.unit, sig.scale, sig.offset)
        got = [c for c in found.iter_chunks(header, [ch.name], chunk_samples=97)]
        np.testing.assert_array_equal(np.concatenate([c.data for c in got]), sig.data)
        # npTDMS applies the written NI scale exactly as raw*scale+offset
        np.testing.assert_array_equal(ref["aetool"][sig.name][:], sig.data * sig.scale + sig.offset)


def _write_plain(path: Path, data: np.ndarray, props: dict) -> None:
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(str(path)) as w:
        w.write_segment([ChannelObject("g", "c", data, props)])


def test_nonlinear_scaling_is_evaluated(tmp_path, reader):
    path = tmp_path / "poly.tdms"
    raw = np.arange(-50, 50, dtype=np.int16)
    props = {
        "wf_increment": 1e-3,
        "NI_Number_Of_Scales": 1,
        "NI_Scale[0]_Scale_Type": "Polynomial",
        "NI_Scale[0]_Polynomial_Coefficients_Size": 3,
        "NI_Scale[0]_Polynomial_Coefficients[0]": 1.0,
        "NI_Scale[0]_Polynomial_Coefficients[1]": 2.0,
        "NI_Scale[0]_Polynomial_Coefficients[2]": 0.5,
    }
    _write_plain(path, raw, props)
    header = reader.read_header(path)
    ch = header.channel("g/c")
    assert ch.attrs["tdms_scaling"] == "evaluated"
    assert (ch.dtype, ch.scale, ch.offset) == ("float64", 1.0, 0.0)
    np.testing.assert_array_equal(
        reader.read_range(header, "g/c", 0, 100), nptdms.TdmsFile.read(path)["g"]["c"][:]
    )


def test_chained_linear_scales_compose(tmp_path, reader):
    path = tmp_path / "chain.tdms"
    raw = np.arange(-1000, 1000, 7, dtype=np.int32)
    props = {
        "wf_increment": 1e-4,
        "NI_Number_Of_Scales": 2,
        "NI_Scale[0]_Scale_Type": "Linear",
        "NI_Scale[0]_Linear_Slope": 0.5,
        "NI_Scale[0]_Linear_Y_Intercept": 3.0,
        "NI_Scale[1]_Scale_Type": "Linear",
        "NI_Scale[1]_Linear_Slope": 4.0,
        "NI_Scale[1]_Linear_Y_Intercept": -1.0,
        "NI_Scale[1]_Linear_Input_Source": 0,
    }
    _write_plain(path, raw, props)
    header = reader.read_header(path)
    ch = header.channel("g/c")
    assert (ch.dtype, ch.scale, ch.offset) == ("int32", 2.0, 11.0)
    np.testing.assert_allclose(
        _physical(reader, header, "g/c"), nptdms.TdmsFile.read(path)["g"]["c"][:], rtol=1e-15
    )


def test_missing_wf_increment_needs_fs_option(tmp_path, reader):
    path = tmp_path / "nofs.tdms"
    _write_plain(path, np.arange(10.0), {"unit_string": "V"})
    with pytest.raises(FormatError, match=r"nofs\.tdms.*'g/c'.*fs_hz"):
        reader.read_header(path)
    header = reader.read_header(path, {"time": {"fs_hz": 250.0}})
    assert header.channel("g/c").fs_hz == 250.0


# -- bad input -------------------------------------------------------------------------------


def test_empty_and_wrong_magic(tmp_path, reader):
    empty = tmp_path / "empty.tdms"
    empty.write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.tdms: file is empty"):
        reader.read_header(empty)
    wrong = tmp_path / "wrong.tdms"
    wrong.write_bytes(b"RIFF" + bytes(100))
    assert not reader.can_read(wrong)
    with pytest.raises(FormatError, match=r"wrong\.tdms: not a TDMS file"):
        reader.read_header(wrong)
    with pytest.raises(FormatError, match=r"missing\.tdms: no such file"):
        reader.read_header(tmp_path / "missing.tdms")


def test_missing_channel_and_bad_range(tmp_path, reader):
    path = tmp_path / "x.tdms"
    reader.write(path, [Signal("a", np.arange(10, dtype=np.int16), 10.0)])
    header = reader.read_header(path)
    with pytest.raises(FormatError, match=r"x\.tdms: no channel 'aetool/b'"):
        reader.read_range(header, "aetool/b", 0, 1)
    with pytest.raises(FormatError, match=r"x\.tdms: no channel 'nope'"):
        list(reader.iter_chunks(header, ["nope"]))
    with pytest.raises(FormatError, match="outside"):
        reader.read_range(header, "aetool/a", 5, 11)


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("fname", REAL_FILES)
@pytest.mark.parametrize("fraction", [0.0, 0.01, 0.1, 0.5, 0.99])
def test_truncated_real_file_is_format_error(tmp_path, reader, fname, fraction):
    data = (TDMS_DIR / fname).read_bytes()
    cut = tmp_path / fname
    cut.write_bytes(data[: max(4, int(len(data) * fraction))])
    with pytest.raises(FormatError, match=fname.replace(".", r"\.")):
        reader.read_header(cut)


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("fname", REAL_FILES)
def test_flipped_bytes_never_leak_library_errors(tmp_path, reader, fname):
    data = (TDMS_DIR / fname).read_bytes()
    rng = np.random.default_rng(7)
    bad = tmp_path / fname
    failures = 0
    # byte 0 (the lead-in tag) plus random positions in the metadata-heavy start of the file
    for pos in [0, *rng.integers(0, min(len(data), 1500), 25)]:
        flipped = bytearray(data)
        flipped[pos] ^= 0xFF
        bad.write_bytes(bytes(flipped))
        try:
            header = reader.read_header(bad)
            for ch in header.channels:
                reader.read_range(header, ch.name, 0, ch.n_samples)
        except FormatError as exc:
            assert str(bad) in str(exc) and "\n" not in str(exc)
            failures += 1
    # TDMS has no checksum, so flips in sample data go unnoticed; a broken lead-in never does
    assert failures > 0


def test_multi_segment_file_streams_segment_by_segment(tmp_path, monkeypatch):
    """A file written in many segments reads back exactly, in blocks no larger than asked."""
    from aetool.formats import tdms as tdms_module

    monkeypatch.setattr(tdms_module, "SEGMENT_SAMPLES", 1000)
    rng = np.random.default_rng(7)
    ae = rng.integers(-30000, 30000, 10_501).astype(np.int16)
    slow = rng.normal(size=1_051)
    path = tmp_path / "multi.tdms"
    TdmsReader().write(
        path, [Signal("AE", ae, 1e6, unit="V", scale=1 / 32768), Signal("P", slow, 1e5, unit="bar")]
    )
    with nptdms.TdmsFile.open(path) as f:
        assert len(f._reader._segments) == 11
        np.testing.assert_array_equal(f["aetool"]["AE"][:], ae / 32768)
    reader = TdmsReader()
    header = reader.read_header(path)
    got = {c.name: [] for c in header.channels}
    for chunk in reader.iter_chunks(header, chunk_samples=700):
        assert len(chunk.data) <= 700
        assert chunk.start == sum(len(b) for b in got[chunk.channel])
        got[chunk.channel].append(chunk.data)
    np.testing.assert_array_equal(np.concatenate(got["aetool/AE"]), ae)
    np.testing.assert_array_equal(np.concatenate(got["aetool/P"]), slow)
