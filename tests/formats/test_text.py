"""Delimited text reader/writer: write → detect → header → chunks, against pandas.read_csv."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from chunkcheck import collect
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import Signal
from aetool.formats.text import TextReader, sniff, time_unit


def bench_signals(n: int = 5003, fs: float = 100_000.0) -> list[Signal]:
    rng = np.random.default_rng(7)
    return [
        Signal("AE", rng.normal(0, 0.01, n), fs, unit="V"),
        Signal("Encoder", rng.integers(0, 2, n).astype(np.int16), fs, unit="V", scale=5.0),
        Signal("Pressure", 1 + 60 * rng.random(n), fs, unit="bar", scale=1.0, offset=1.0),
    ]


def test_roundtrip_against_pandas(tmp_path: Path):
    signals = bench_signals()
    path = tmp_path / "rec.csv"
    start = datetime(2024, 3, 1, 8, 0, 0)
    TextReader().write(path, signals, start_time=start)
    reader = registry.detect(path)
    assert isinstance(reader, TextReader)
    header = reader.read_header(path)
    assert header.start_time == start
    assert header.attrs["time_column"] == "time_s"
    assert [c.name for c in header.channels] == ["AE", "Encoder", "Pressure"]
    for s, ch in zip(signals, header.channels):
        assert (ch.n_samples, ch.fs_hz, ch.t0_s, ch.dtype) == (5003, 100_000.0, 0.0, "float64")
        assert (ch.unit, ch.scale, ch.offset) == (s.unit, s.scale, s.offset)
    ref = pd.read_csv(path, comment="#")
    for chunk in (1, 13, 4096, 1 << 22):
        got = collect(reader, header, chunk)
        for s in signals:
            np.testing.assert_array_equal(got[s.name], s.data)  # exact: repr round-trips
            np.testing.assert_array_equal(got[s.name], ref[s.name].to_numpy())
    np.testing.assert_array_equal(
        reader.read_range(header, "Pressure", 4000, 4010), signals[2].data[4000:4010]
    )


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    delimiter=st.sampled_from([",", "\t", ";", " "]),
    n_channels=st.integers(1, 5),
    n=st.integers(2, 300),
    fs=st.sampled_from([1.0, 1000.0, 2_000_000.0, 44_100.0]),
    header=st.booleans(),
    chunk=st.integers(1, 40),
    ints=st.booleans(),
)
def test_roundtrip_dialects(tmp_path_factory, delimiter, n_channels, n, fs, header, chunk, ints):
    rng = np.random.default_rng(n)
    data = [
        rng.integers(-1000, 1000, n)
        if ints
        else rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8)
        for _ in range(n_channels)
    ]
    signals = [Signal(f"ch{j}", d, fs) for j, d in enumerate(data)]
    path = tmp_path_factory.mktemp("csv") / "x.txt"
    TextReader().write(path, signals, delimiter=delimiter, header=header)
    reader = registry.detect(path)
    opts = None if header else {"time": {"source": 0}}
    hdr = reader.read_header(path, opts)
    assert hdr.channels[0].fs_hz == fs
    got = collect(reader, hdr, chunk)
    names = [s.name for s in signals] if header else [str(j + 1) for j in range(n_channels)]
    for name, d in zip(names, data):
        np.testing.assert_array_equal(got[name], d)


def test_headerless_with_fs_and_index_names(tmp_path: Path):
    path = tmp_path / "plain.dat"
    path.write_text("1 2.5 3\n4 5.5 6\n7 8.5 9\n")
    reader = registry.detect(path)
    assert reader.name == "csv"
    header = reader.read_header(path, {"time": {"fs_hz": 10}})
    assert [(c.name, c.index) for c in header.channels] == [("0", 0), ("1", 1), ("2", 2)]
    assert header.channels[0].fs_hz == 10.0 and header.attrs["delimiter"] == "whitespace"
    got = collect(reader, header, 2)
    np.testing.assert_array_equal(got["1"], [2.5, 5.5, 8.5])


def test_semicolon_decimal_comma_and_time_ms(tmp_path: Path):
    path = tmp_path / "eu.csv"
    path.write_text("Zeit [ms];Druck;AE\n0,0;1,5;0,1\n0,5;2,5;0,2\n1,0;3,5;0,3\n")
    info = sniff(path)
    assert (info["sep"], info["decimal"]) == (";", ",")
    header = TextReader().read_header(path)
    assert header.channels[0].fs_hz == 2000.0  # 0.5 ms step
    np.testing.assert_array_equal(collect(TextReader(), header, 2)["Druck"], [1.5, 2.5, 3.5])


def test_nan_inf_and_empty_fields_are_kept(tmp_path: Path):
    path = tmp_path / "nan.csv"
    path.write_text("t,a,b\n0,1,inf\n1,,-inf\n2,nan,3\n3,4,5\n")
    header = TextReader().read_header(path)
    got = collect(TextReader(), header, 3)
    np.testing.assert_array_equal(got["a"], [1, np.nan, np.nan, 4])
    np.testing.assert_array_equal(got["b"], [np.inf, -np.inf, 3, 5])


def test_time_column_by_map_and_t0(tmp_path: Path):
    path = tmp_path / "t0.csv"
    path.write_text("stamp,x\n10.0,1\n10.25,2\n10.5,3\n")
    with pytest.raises(FormatError, match="fs_hz"):
        TextReader().read_header(path)
    header = TextReader().read_header(path, {"time": {"source": "stamp"}})
    ch = header.channel("x")
    assert (ch.fs_hz, ch.t0_s, ch.index) == (4.0, 10.0, 1)
    with pytest.raises(FormatError, match="fs_hz = 100"):
        TextReader().read_header(path, {"time": {"source": 0, "fs_hz": 100}})


@pytest.mark.parametrize(
    ("name", "unit"),
    [
        ("time", 1.0),
        ("t", 1.0),
        ("Time [s]", 1.0),
        ("time_ms", 1e-3),
        ("Time (us)", 1e-6),
        ("AE", None),
    ],
)
def test_time_names(name, unit):
    assert time_unit(name) == unit


# ----------------------------------------------------------------------------- bad input


def _expect(path: Path, match: str, options=None) -> str:
    with pytest.raises(FormatError, match=match) as info:
        reader = TextReader()
        header = reader.read_header(path, options)
        for _ in reader.iter_chunks(header, chunk_samples=1000):
            pass
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg
    return msg


def _uniform(n: int, step: float = 0.001) -> np.ndarray:
    return np.arange(n) * step


def _write_times(path: Path, t: np.ndarray) -> None:
    path.write_text("time,x\n" + "".join(f"{float(v)!r},{i}\n" for i, v in enumerate(t)))


@pytest.mark.parametrize("where", [5, 2500])  # inside the header's check / only while streaming
def test_time_backwards(tmp_path: Path, where: int):
    t = _uniform(3000)
    t[where] = t[where - 2]
    path = tmp_path / "back.csv"
    _write_times(path, t)
    msg = _expect(path, "backwards")
    assert f"line {where + 2}" in msg and f"{t[where]:.9g}" in msg


@pytest.mark.parametrize("where", [7, 2700])
def test_time_gap(tmp_path: Path, where: int):
    t = _uniform(3000)
    t[where:] += 0.01
    path = tmp_path / "gap.csv"
    _write_times(path, t)
    msg = _expect(path, "gap")
    assert f"line {where + 2}" in msg


def test_time_jitter(tmp_path: Path):
    t = _uniform(3000)
    t[1500] += 0.0001  # 10 % of the step
    path = tmp_path / "jitter.csv"
    _write_times(path, t)
    assert "line 1502" in _expect(path, "non-uniform")


def test_time_not_a_number(tmp_path: Path):
    path = tmp_path / "tnan.csv"
    path.write_text("time,x\n0,1\n0.1,2\n,3\n0.3,4\n")
    assert "line 4" in _expect(path, "not a number")


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("", "empty"),
        ("# only a comment\n\n", "no data rows"),
        ("time,x\n", "no data rows"),
        ("time\n0\n1\n", "only a time column"),
        ("time,x\n0,1\n0.1,2\n0.2,abc\n", "cannot parse"),
        ("time,x\n0,1\n0.1,2,3,4\n0.2,3\n", "line 3 has 4 fields"),
        ("x,y\n1,2\n3,4\n", "fs_hz"),
        ("time,x\n0,1\n", "one data row"),
    ],
)
def test_bad_text(tmp_path: Path, content: str, match: str):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    _expect(path, match)


def test_binary_content_is_rejected(tmp_path: Path):
    path = tmp_path / "bin.csv"
    path.write_bytes(b"\x00\x01\x02" * 100)
    assert not TextReader().can_read(path)
    _expect(path, "not a text file")


def test_bad_time_source(tmp_path: Path):
    path = tmp_path / "src.csv"
    path.write_text("a,b\n1,2\n3,4\n")
    _expect(path, "no such column", {"time": {"source": "time_s"}})
    _expect(path, "no column at index 5", {"time": {"source": 5}})


def test_cli_ingest_with_time_from_channel_map(tmp_path: Path):
    from aetool.cli import main
    from aetool.store import open_store

    path = tmp_path / "bench.csv"
    path.write_text(
        "stamp;AE;P\n" + "".join(f"{i / 1000!r};{i % 7};{i * 0.5!r}\n" for i in range(500))
    )
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        '[time]\nsource = "stamp"\n\n[channels.ae]\nsource = "AE"\nunit = "V"\nscale = 2.0\n'
    )
    store = tmp_path / "s.h5"
    assert main(["ingest", str(path), "-o", str(store), "--channels", str(cmap)]) == 0
    with open_store(store) as s:
        rec = s.recording()
        ae = rec.channels["ae"]
        assert ae.fs_hz == 1000.0
        np.testing.assert_array_equal(ae.values(), (np.arange(500) % 7) * 2.0)
    bad = tmp_path / "gap.csv"
    bad.write_text("time,x\n0,1\n1,2\n2,3\n5,4\n6,5\n")
    assert main(["ingest", str(bad), "-o", str(tmp_path / "t.h5")]) == 2
