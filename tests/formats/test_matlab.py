"""MAT-file reader/writer (v5 and v7.3): write → detect → header → chunks, against
scipy.io.loadmat and h5py."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io
from chunkcheck import collect
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import Signal
from aetool.formats.matlab import MatReader, mat_version


def make_signals(n: int = 3001) -> list[Signal]:
    rng = np.random.default_rng(3)
    return [
        Signal("AE", rng.integers(-32768, 32767, n, dtype=np.int16), 500_000.0, "V", 1 / 32768),
        Signal("Pressure", rng.normal(size=n).astype(np.float32), 500_000.0, "bar", 0.01, 1.0),
        Signal("TDC", rng.random(n), 500_000.0, "", 1.0, 0.0),
    ]


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_roundtrip(tmp_path: Path, version: str):
    signals = make_signals()
    path = tmp_path / "rec.mat"
    start = datetime(2024, 7, 1, 9, 30)
    MatReader().write(path, signals, start, version=version)
    assert mat_version(path) == version
    reader = registry.detect(path)
    assert isinstance(reader, MatReader)
    header = reader.read_header(path)
    assert header.start_time == start and header.attrs["mat_version"] == version
    assert [c.name for c in header.channels] == ["AE", "Pressure", "TDC"]
    for s, ch in zip(signals, header.channels):
        assert (ch.dtype, ch.n_samples, ch.fs_hz) == (s.data.dtype.name, 3001, 500_000.0)
        assert (ch.unit, ch.scale, ch.offset) == (s.unit, s.scale, s.offset)
    for chunk in (1, 100, 1 << 22):
        got = collect(reader, header, chunk)
        for s in signals:
            np.testing.assert_array_equal(got[s.name], s.data)
            assert got[s.name].dtype == s.data.dtype
    np.testing.assert_array_equal(reader.read_range(header, "TDC", 7, 19), signals[2].data[7:19])


def test_v73_against_h5py_and_userblock(tmp_path: Path):
    signals = make_signals(100)
    path = tmp_path / "v73.mat"
    MatReader().write(path, signals, version="7.3")
    head = path.read_bytes()[:128]
    assert head.startswith(b"MATLAB 7.3 MAT-file") and head[126:128] == b"IM"
    with h5py.File(path, "r") as f:
        assert f.userblock_size == 512
        assert f["AE"].shape == (1, 100)  # MATLAB's 100×1 column, transposed
        assert f["AE"].attrs["MATLAB_class"] == b"int16"
        np.testing.assert_array_equal(f["AE"][0], signals[0].data)


def test_v5_against_loadmat(tmp_path: Path):
    signals = make_signals(50)
    path = tmp_path / "v5.mat"
    MatReader().write(path, signals)
    ref = scipy.io.loadmat(path)
    assert ref["AE"].shape == (50, 1) and float(ref["fs_hz"][0, 0]) == 500_000.0
    header = MatReader().read_header(path)
    got = collect(MatReader(), header, 7)
    for s in signals:
        np.testing.assert_array_equal(got[s.name], ref[s.name].ravel())


@pytest.mark.parametrize("version", ["5", "7.3"])
@pytest.mark.parametrize("transposed", [False, True])
def test_matrix_with_channel_names(tmp_path: Path, version: str, transposed: bool):
    rng = np.random.default_rng(0)
    data = rng.normal(size=(400, 3))  # N × C
    path = tmp_path / "matrix.mat"
    stored = data.T if transposed else data
    names = np.array(["AE", "Encoder", "Pressure"], dtype=object)
    if version == "5":
        scipy.io.savemat(
            path,
            {
                "data": stored,
                "channel_names": names,
                "fs": 1e6,
                "units": np.array(["V", "V", "bar"], dtype=object),
            },
        )
    else:
        _h5_matrix(path, stored)
    header = MatReader().read_header(path)
    assert [c.name for c in header.channels] == ["AE", "Encoder", "Pressure"]
    assert header.channels[0].fs_hz == 1e6
    if version == "5":
        assert [c.unit for c in header.channels] == ["V", "V", "bar"]
    got = collect(MatReader(), header, 33)
    for j, name in enumerate(["AE", "Encoder", "Pressure"]):
        np.testing.assert_array_equal(got[name], data[:, j])


def _h5_matrix(path: Path, matlab_array: np.ndarray) -> None:
    """A v7.3 file as MATLAB writes ``save -v7.3`` of data, channel_names, fs."""
    from aetool.formats.matlab import _write_v73

    _write_v73(
        path,
        {},
        {
            "fs_hz": 1e6,
            "channel_names": ["AE", "Encoder", "Pressure"],
            "units": ["", "", ""],
            "scales": np.ones(3),
            "offsets": np.zeros(3),
        },
    )
    with h5py.File(path, "r+") as f:
        ds = f.create_dataset("data", data=matlab_array.T)  # MATLAB column-major
        ds.attrs["MATLAB_class"] = np.bytes_("double")
        del f["scales"], f["offsets"]


def test_time_vector_and_other_variables(tmp_path: Path):
    t = 2.0 + np.arange(1000) / 20_000.0
    path = tmp_path / "tvec.mat"
    scipy.io.savemat(
        path, {"t": t, "ae": np.sin(t), "note": "bench 3", "gain": 4.0, "cfg": {"a": 1}}
    )
    header = MatReader().read_header(path)
    assert [c.name for c in header.channels] == ["ae"]
    ch = header.channels[0]
    assert (ch.fs_hz, ch.t0_s, ch.n_samples) == (20_000.0, 2.0, 1000)
    assert set(header.attrs["ignored"]) >= {"note", "gain", "cfg"}
    np.testing.assert_array_equal(collect(MatReader(), header, 64)["ae"], np.sin(t))


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    version=st.sampled_from(["5", "7.3"]),
    dtype=st.sampled_from(["int8", "int16", "int32", "uint16", "float32", "float64"]),
    n_channels=st.integers(1, 4),
    n=st.integers(2, 200),
    chunk=st.integers(1, 64),
)
def test_roundtrip_hypothesis(tmp_path_factory, version, dtype, n_channels, n, chunk):
    rng = np.random.default_rng(n)
    signals = [
        Signal(f"c{j}", (rng.normal(size=n) * 100).astype(dtype), 1000.0) for j in range(n_channels)
    ]
    path = tmp_path_factory.mktemp("mat") / "h.mat"
    MatReader().write(path, signals, version=version)
    header = MatReader().read_header(path)
    got = collect(MatReader(), header, chunk)
    for s in signals:
        np.testing.assert_array_equal(got[s.name], s.data)


# ----------------------------------------------------------------------------- bad input


def _expect(path: Path, match: str) -> None:
    with pytest.raises(FormatError, match=match) as info:
        reader = registry.detect(path)
        header = reader.read_header(path)
        for _ in reader.iter_chunks(header):
            pass
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_unequal_lengths(tmp_path: Path):
    path = tmp_path / "uneq.mat"
    scipy.io.savemat(path, {"a": np.zeros(10), "b": np.zeros(11), "fs": 10.0})
    _expect(path, "unequal length")


def test_no_rate(tmp_path: Path):
    path = tmp_path / "norate.mat"
    scipy.io.savemat(path, {"a": np.zeros(10)})
    _expect(path, "no sample rate")
    assert MatReader().read_header(path, {"time": {"fs_hz": 5.0}}).channels[0].fs_hz == 5.0


@pytest.mark.parametrize(
    ("t", "match"),
    [
        (np.array([0, 1, 2, 1.5, 4.0]), "backwards"),
        (np.array([0, 1, 2, 3, 5.0, 6, 7]), "gap"),
        (np.array([0, 1, 2.05, 3, 4, 5.0]), "not uniform"),
    ],
)
def test_bad_time_vector(tmp_path: Path, t: np.ndarray, match: str):
    path = tmp_path / "badt.mat"
    scipy.io.savemat(path, {"time": t, "x": np.zeros(len(t))})
    _expect(path, match)


def test_no_channels_and_complex(tmp_path: Path):
    path = tmp_path / "nochan.mat"
    scipy.io.savemat(path, {"fs": 10.0, "s": "text"})
    _expect(path, "no channels")
    scipy.io.savemat(path, {"fs": 10.0, "z": np.arange(4) * (1 + 1j)})
    _expect(path, "complex")


def test_channel_names_mismatch(tmp_path: Path):
    path = tmp_path / "names.mat"
    scipy.io.savemat(
        path,
        {"fs": 10.0, "M": np.zeros((20, 3)), "channel_names": np.array(["a", "b"], dtype=object)},
    )
    _expect(path, "channel_names has 2 names")


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_truncated(tmp_path: Path, version: str):
    path = tmp_path / "cut.mat"
    MatReader().write(path, make_signals(5000), version=version)
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    _expect(path, "truncated")


def test_wrong_magic_and_empty(tmp_path: Path):
    path = tmp_path / "fake.mat"
    path.write_bytes(b"not a mat file at all" * 10)
    _expect(path, "not a MATLAB")
    path.write_bytes(b"")
    _expect(path, "empty")


def test_compressed_v5(tmp_path: Path):
    path = tmp_path / "z.mat"
    a = np.arange(2000, dtype=np.int32)
    scipy.io.savemat(path, {"a": a, "fs": 5.0}, do_compression=True)
    header = MatReader().read_header(path)
    np.testing.assert_array_equal(collect(MatReader(), header, 300)["a"], a)
    path.write_bytes(path.read_bytes()[:-50])
    _expect(path, "truncated")
