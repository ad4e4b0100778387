"""MDF reader/writer against asammdf's own reading of real INCA files."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

asammdf = pytest.importorskip("asammdf")

from aetool.errors import FormatError  # noqa: E402
from aetool.formats.base import Signal, rate_from_step  # noqa: E402
from aetool.formats.mdf import MdfReader  # noqa: E402
from aetool.formats.registry import detect  # noqa: E402

REALDATA = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"
MDF_DIR = REALDATA / "asammdf" / "test" / "asammdf" / "gui" / "resources"
DEMO = MDF_DIR / "ASAP2_Demo_V171.mf4"
META = MDF_DIR / "test_metadata.mf4"
REAL_FILES = [DEMO, META]

realdata = pytest.mark.skipif(not MDF_DIR.is_dir(), reason="../shared/realdata not present")


@pytest.fixture
def reader() -> MdfReader:
    return MdfReader()


def _check_against_asammdf(reader: MdfReader, path: Path) -> None:
    header = reader.read_header(path)
    ref = asammdf.MDF(path)
    try:
        for ch in header.channels:
            src = header.private[ch.name]
            mode, gi, ci = src.mode, src.group, src.index
            assert ch.timebase == f"group{gi}"
            raw = reader.read_range(header, ch.name, 0, ch.n_samples)
            assert raw.dtype == np.dtype(ch.dtype)
            if mode == "master":
                np.testing.assert_array_equal(raw, ref.get_master(gi))
                continue
            phys = ref.get(group=gi, index=ci)
            assert ch.unit == phys.unit
            if mode == "table":
                # value → text: raw codes kept; asammdf's physical values are the texts
                np.testing.assert_array_equal(raw, ref.get(group=gi, index=ci, raw=True).samples)
                table = json.loads(ch.attrs["value_table"])
                texts = {t.encode() for t in table["texts"]} | {table.get("default", "").encode()}
                assert set(np.unique(phys.samples)) <= texts
            else:
                np.testing.assert_array_equal(raw * ch.scale + ch.offset, phys.samples)
    finally:
        ref.close()


# -- real files ------------------------------------------------------------------------------


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("path", REAL_FILES, ids=lambda p: p.name)
def test_values_equal_asammdf_physical(reader, path):
    assert reader.can_read(path)
    _check_against_asammdf(reader, path)


@realdata
@pytest.mark.realdata
def test_demo_multirate_time_bases(reader):
    header = reader.read_header(DEMO)
    ref = asammdf.MDF(DEMO)
    by_group: dict[str, list] = {}
    for ch in header.channels:
        by_group.setdefault(ch.timebase, []).append(ch)
    rates = {tb: chans[0].fs_hz for tb, chans in by_group.items()}
    assert rates["group0"] == pytest.approx(10.0, rel=1e-9)
    assert rates["group1"] == pytest.approx(100.0, rel=1e-9)
    for g in ("group2", "group3", "group4", "group5"):
        assert rates[g] == pytest.approx(1000.0, rel=1e-9)
    for tb, chans in by_group.items():
        gi = int(tb.removeprefix("group"))
        t = ref.get_master(gi)
        for ch in chans:  # channels of one group share one time base
            assert (ch.fs_hz, ch.t0_s, ch.n_samples) == (chans[0].fs_hz, t[0], len(t))
            assert ch.fs_hz == rate_from_step(np.median(np.diff(t)))
            assert "warning" not in ch.attrs
        # the uniform grid is asammdf's time stamps up to the recorder's clock drift
        # (15 µs over the 12.4 s), which the reader measures and records
        grid = chans[0].t0_s + np.arange(len(t)) / chans[0].fs_hz
        deviation = np.max(np.abs(grid - t))
        assert chans[0].attrs["time_grid_max_dev_s"] == pytest.approx(deviation, rel=1e-6)
        assert deviation < 2e-5
        assert chans[0].attrs["time_jitter_max_s"] < 0.01 / chans[0].fs_hz
        channel = ref.get(group=gi, index=1)
        np.testing.assert_array_equal(channel.timestamps, t)
    assert header.start_time == datetime(2018, 11, 22, 14, 26, 35, 439737, tzinfo=UTC)
    ref.close()


@realdata
@pytest.mark.realdata
def test_demo_conversions_and_tables(reader):
    header = reader.read_header(DEMO)
    lin = header.channel("ASAM.M.SCALAR.SBYTE.LINEAR_MUL_2")
    assert (lin.dtype, lin.scale, lin.offset, lin.unit) == ("int8", 2.0, 0.0, "m/s")
    plus4 = header.channel("ASAM.M.SCALAR.UBYTE.FORM_X_PLUS_4")  # rational reducing to x + 4
    assert (plus4.dtype, plus4.scale, plus4.offset) == ("uint8", 1.0, 4.0)
    tab = header.channel("ASAM.M.SCALAR.UBYTE.TAB_INTP_DEFAULT_VALUE")
    assert (tab.dtype, tab.attrs["mdf_conversion"]) == ("float64", "physical")
    hyper = header.channel("ASAM.M.SCALAR.UBYTE.HYPERBOLIC")
    assert hyper.attrs["mdf_conversion"] == "physical"
    vtab = header.channel("ASAM.M.SCALAR.UBYTE.TAB_VERB_NO_DEFAULT_VALUE")
    table = json.loads(vtab.attrs["value_table"])
    assert table["type"] == "value_to_text"
    assert table["values"] == [2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert table["texts"] == ["red", "orange", "yellow", "green", "blue", "violet"]
    rtab = json.loads(
        header.channel("ASAM.M.SCALAR.UBYTE.VTAB_RANGE_NO_DEFAULT_VALUE").attrs["value_table"]
    )
    assert rtab["type"] == "range_to_text" and rtab["lower"][:2] == [0.0, 2.0]
    assert "$CalibrationLog" in header.attrs["skipped_channels"]  # a text channel


@realdata
@pytest.mark.realdata
def test_metadata_file_local_time_and_comment(reader):
    header = reader.read_header(META)
    assert header.start_time == datetime(2018, 11, 22, 16, 26, 35, 453006, tzinfo=UTC)
    assert "local time" in header.attrs["start_time_zone"]
    assert "common_properties" in header.attrs["mdf_comment"]
    assert {c.timebase for c in header.channels} == {"group0", "group1"}
    assert all(c.n_samples == 2 for c in header.channels)


@realdata
@pytest.mark.realdata
def test_ranges_and_small_chunks(reader):
    header = reader.read_header(DEMO)
    ref = asammdf.MDF(DEMO)
    name = "ASAM.M.SCALAR.SWORD.IDENTICAL"
    full = ref.get(name).samples
    np.testing.assert_array_equal(reader.read_range(header, name, 5000, 5123), full[5000:5123])
    names = [name, "ASAM.M.SCALAR.UBYTE.FORM_X_PLUS_4", "ASAM.M.SCALAR.UBYTE.HYPERBOLIC"]
    parts: dict[str, list] = {n: [] for n in names}
    for chunk in reader.iter_chunks(header, names, chunk_samples=1000):
        assert len(chunk.data) <= 1000
        parts[chunk.channel].append((chunk.start, chunk.data))
    for n in names:
        got = np.concatenate([d for _, d in sorted(parts[n], key=lambda p: p[0])])
        np.testing.assert_array_equal(
            got, reader.read_range(header, n, 0, header.channel(n).n_samples)
        )
    ref.close()


# -- files made here -------------------------------------------------------------------------


def test_write_detect_read_round_trip(tmp_path, reader):
    rng = np.random.default_rng(3)
    start = datetime(2024, 3, 1, 12, 0, 0, 250_000, tzinfo=UTC)
    signals = [
        Signal("AE", rng.integers(-2000, 2000, 20_000).astype(np.int16), 1e6, "V", 3.05e-4, 0.01),
        Signal("Encoder", (rng.random(20_000) > 0.5).astype(np.uint8), 1e6),
        Signal("Pressure", rng.normal(50, 5, 2000), 1e5, "bar"),
        Signal("Speed", rng.normal(1800, 1, 200).astype(np.float32), 1e4, "rpm"),
    ]
    path = tmp_path / "bench.mf4"
    assert reader.write(path, signals, start_time=start) == [path]
    found = detect(path)
    assert found.name == "mdf"
    header = found.read_header(path)
    assert header.start_time == start
    assert len({c.timebase for c in header.channels}) == 3  # one group per rate
    ref = asammdf.MDF(path)
    for sig in signals:
        ch = header.channel(sig.name)
        assert ch.dtype == sig.data.dtype.name
        assert ch.fs_hz == pytest.approx(sig.fs_hz, rel=1e-9)
        assert ch.t0_s == 0.0
        assert (ch.unit, ch.scale, ch.offset) == (sig.unit, sig.scale, sig.offset)
        chunks = list(found.iter_chunks(header, [sig.name], chunk_samples=333))
        np.testing.assert_array_equal(np.concatenate([c.data for c in chunks]), sig.data)
        np.testing.assert_array_equal(ref.get(sig.name).samples, sig.data * sig.scale + sig.offset)
    ref.close()


def test_irregular_group_is_flagged_not_resampled(tmp_path, reader):
    steps = np.full(99, 0.01)
    steps[40:60] *= 1.5  # a stretch of slower sampling
    t = np.concatenate(([0.5], 0.5 + np.cumsum(steps)))
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(np.arange(100.0), t, name="Slow", unit="V")])
    path = tmp_path / "jitter.mf4"
    mdf.save(path, overwrite=True)
    header = reader.read_header(path)
    ch = header.channel("Slow")
    assert ch.fs_hz == pytest.approx(100.0) and ch.t0_s == 0.5
    assert ch.attrs["time_jitter_max_s"] == pytest.approx(0.005)
    assert "not uniform" in ch.attrs["warning"]
    np.testing.assert_array_equal(reader.read_range(header, "time@group0", 0, 100), t)
    np.testing.assert_array_equal(reader.read_range(header, "Slow", 0, 100), np.arange(100.0))


def test_array_channel_is_flattened(tmp_path, reader):
    arr = np.arange(300, dtype=np.int16).reshape(50, 3, 2)
    rec = np.rec.fromarrays([arr], dtype=[("Arr", "<i2", (3, 2))])
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(rec, np.arange(50) * 0.01, name="Arr", unit="V")])
    path = tmp_path / "array.mf4"
    mdf.save(path, overwrite=True)
    header = reader.read_header(path)
    names = [c.name for c in header.channels]
    assert names == [f"Arr[{i}][{j}]" for i in range(3) for j in range(2)]
    for i in range(3):
        for j in range(2):
            got = reader.read_range(header, f"Arr[{i}][{j}]", 10, 20)
            np.testing.assert_array_equal(got, arr[10:20, i, j])


@pytest.mark.parametrize("byte_offset", [12, 9, 100_000])
def test_array_channel_outside_its_record_is_refused_before_reading(tmp_path, reader, byte_offset):
    """A corrupt offset on an array channel is caught from the array's declared extent (its
    element size times its dimensions), before asammdf reads a sample: its C code would read
    past the record."""
    import struct

    arr = np.arange(300, dtype=np.int16).reshape(50, 3, 2)
    rec = np.rec.fromarrays([arr], dtype=[("Arr", "<i2", (3, 2))])
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(rec, np.arange(50) * 0.01, name="Arr")])
    good = tmp_path / "array.mf4"
    mdf.save(good, overwrite=True)
    address = next(ch.address for ch in asammdf.MDF(good).groups[0].channels if ch.name == "Arr")
    data = bytearray(good.read_bytes())
    links = struct.unpack_from("<Q", data, address + 16)[0]
    struct.pack_into("<I", data, address + 24 + 8 * links + 4, byte_offset)  # cn_byte_offset
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(bytes(data))
    with pytest.raises(
        FormatError, match=r"bad\.mf4: group0 channel 'Arr' lies outside its record"
    ):
        reader.read_header(bad)


def test_mdf3_linear_conversion(tmp_path, reader):
    mdf = asammdf.MDF(version="3.30")
    raw = np.arange(-10, 10, dtype=np.int16)
    mdf.append(
        [
            asammdf.Signal(
                raw, np.arange(20) * 0.5, name="L", unit="bar", conversion={"a": 2.5, "b": -1.0}
            )
        ]
    )
    path = Path(mdf.save(tmp_path / "v3.mdf", overwrite=True))
    header = reader.read_header(path)
    ch = header.channel("L")
    assert (ch.dtype, ch.scale, ch.offset, ch.fs_hz) == ("int16", 2.5, -1.0, 2.0)
    np.testing.assert_array_equal(
        reader.read_range(header, "L", 0, 20) * ch.scale + ch.offset,
        asammdf.MDF(path).get("L").samples,
    )


# -- bad input -------------------------------------------------------------------------------


def test_empty_wrong_magic_missing(tmp_path, reader):
    empty = tmp_path / "empty.mf4"
    empty.write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.mf4: file is empty"):
        reader.read_header(empty)
    wrong = tmp_path / "wrong.mf4"
    wrong.write_bytes(b"TDSm" + bytes(200))
    assert not reader.can_read(wrong)
    with pytest.raises(FormatError, match=r"wrong\.mf4: not an MDF file"):
        reader.read_header(wrong)
    with pytest.raises(FormatError, match=r"nothere\.mf4: no such file"):
        reader.read_header(tmp_path / "nothere.mf4")


def test_missing_channel(tmp_path, reader):
    path = tmp_path / "x.mf4"
    reader.write(path, [Signal("a", np.arange(10, dtype=np.int16), 10.0)])
    header = reader.read_header(path)
    with pytest.raises(FormatError, match=r"x\.mf4: no channel 'b'"):
        reader.read_range(header, "b", 0, 1)
    with pytest.raises(FormatError, match="outside"):
        reader.read_range(header, "a", 0, 11)


@realdata
@pytest.mark.realdata
@pytest.mark.parametrize("path", REAL_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.05, 0.5, 0.9, 0.999])
def test_truncated_real_file_is_format_error(tmp_path, reader, path, fraction):
    data = path.read_bytes()
    cut = tmp_path / path.name
    cut.write_bytes(data[: max(8, int(len(data) * fraction))])
    with pytest.raises(FormatError, match=path.name.replace(".", r"\.")) as info:
        reader.read_header(cut)
    assert "\n" not in str(info.value)


@realdata
@pytest.mark.realdata
def test_flipped_bytes_never_leak_library_errors(tmp_path, reader):
    data = META.read_bytes()
    rng = np.random.default_rng(11)
    bad = tmp_path / META.name
    caught = 0
    # byte 0 (the "MDF" identification) and random positions over the whole file
    for pos in [0, *rng.integers(0, len(data), 30)]:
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
