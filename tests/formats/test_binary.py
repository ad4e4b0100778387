"""Raw binary + TOML descriptor: write → detect → header → chunks, against numpy.fromfile."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from chunkcheck import collect
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import Signal
from aetool.formats.binary import DTYPES, BinaryReader


def make_signals(dtype: str, n_channels: int, n: int, fs: float = 50_000.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    dt = np.dtype(dtype)
    if dt.kind == "f":
        arrays = [rng.standard_normal(n).astype(dt) for _ in range(n_channels)]
    else:
        info = np.iinfo(dt)
        arrays = [
            rng.integers(info.min, info.max, n, endpoint=True, dtype=dt) for _ in range(n_channels)
        ]
    return [
        Signal(f"ch{i}", a, fs, unit="V", scale=0.5 + i, offset=-float(i))
        for i, a in enumerate(arrays)
    ]


def test_roundtrip_detect_and_chunks(tmp_path: Path):
    signals = make_signals("int16", 3, 10_007)
    path = tmp_path / "rec.bin"
    start = datetime(2024, 5, 1, 10, 0, 0)
    written = BinaryReader().write(path, signals, start_time=start)
    assert written == [path, tmp_path / "rec.bin.toml"]
    reader = registry.detect(path)
    assert isinstance(reader, BinaryReader)
    header = reader.read_header(path)
    assert header.start_time == start
    assert [c.name for c in header.channels] == ["ch0", "ch1", "ch2"]
    for s, ch in zip(signals, header.channels):
        assert (ch.dtype, ch.n_samples, ch.fs_hz, ch.unit) == ("int16", 10_007, 50_000.0, "V")
        assert (ch.scale, ch.offset) == (s.scale, s.offset)
    for chunk in (1, 7, 4096, 1 << 22):
        got = collect(reader, header, chunk)
        for s in signals:
            np.testing.assert_array_equal(got[s.name], s.data)
            assert got[s.name].dtype == np.int16
    # independent reference: numpy.fromfile of the interleaved frames
    ref = np.fromfile(path, dtype="<i2").reshape(-1, 3)
    for j, s in enumerate(signals):
        np.testing.assert_array_equal(ref[:, j], s.data)
    np.testing.assert_array_equal(
        reader.read_range(header, "ch1", 100, 250), signals[1].data[100:250]
    )


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    dtype=st.sampled_from(DTYPES),
    n_channels=st.integers(1, 5),
    n=st.integers(1, 300),
    layout=st.sampled_from(["interleaved", "blocked"]),
    order=st.sampled_from(["little", "big"]),
    header_bytes=st.sampled_from([0, 1, 512]),
    chunk=st.integers(1, 64),
)
def test_roundtrip_any_layout(
    tmp_path_factory, dtype, n_channels, n, layout, order, header_bytes, chunk
):
    path = tmp_path_factory.mktemp("bin") / "x.raw"
    signals = make_signals(dtype, n_channels, n, seed=n)
    BinaryReader().write(path, signals, layout=layout, byte_order=order, header_bytes=header_bytes)
    reader = registry.detect(path)
    header = reader.read_header(path)
    got = collect(reader, header, chunk)
    disk = np.dtype(dtype).newbyteorder("<" if order == "little" else ">")
    ref = np.fromfile(path, dtype=disk, offset=header_bytes)
    ref = ref.reshape(n, n_channels).T if layout == "interleaved" else ref.reshape(n_channels, n)
    for j, s in enumerate(signals):
        np.testing.assert_array_equal(got[s.name], s.data)
        np.testing.assert_array_equal(got[s.name], ref[j])
        assert got[s.name].dtype == np.dtype(dtype) and got[s.name].dtype.isnative


def test_stem_descriptor_and_default_names(tmp_path: Path):
    data = np.arange(24, dtype="<f4")
    (tmp_path / "rec.dat").write_bytes(b"HDR!" + data.tobytes())
    (tmp_path / "rec.toml").write_text(
        'dtype = "float32"\nchannels = 2\nheader_bytes = 4\nfs_hz = 1e6\n'
    )
    reader = registry.detect(tmp_path / "rec.dat")
    assert reader.name == "binary"
    header = reader.read_header(tmp_path / "rec.dat")
    assert [(c.name, c.index) for c in header.channels] == [("0", 0), ("1", 1)]
    got = collect(reader, header, 5)
    np.testing.assert_array_equal(got["0"], data[0::2])
    np.testing.assert_array_equal(got["1"], data[1::2])


def test_descriptor_from_channel_map_options(tmp_path: Path):
    path = tmp_path / "capture.bin"
    np.arange(12, dtype=">u2").tofile(path)
    reader = BinaryReader()
    assert not reader.can_read(path)  # no descriptor beside it
    opts = {
        "binary": {
            "dtype": "uint16",
            "byte_order": "big",
            "layout": "blocked",
            "channels": 3,
            "fs_hz": 10,
        }
    }
    header = reader.read_header(path, opts)
    assert header.channels[2].n_samples == 4
    np.testing.assert_array_equal(reader.read_range(header, "2", 0, 4), [8, 9, 10, 11])


def _bad(tmp_path: Path, desc: str, payload: bytes = bytes(16)) -> tuple[Path, str]:
    path = tmp_path / "bad.bin"
    path.write_bytes(payload)
    (tmp_path / "bad.bin.toml").write_text(desc)
    with pytest.raises(FormatError) as info:
        BinaryReader().read_header(path)
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg
    return path, msg


BASE = 'dtype = "int16"\nchannels = 2\nfs_hz = 1000\n'


@pytest.mark.parametrize(
    ("desc", "payload", "expect"),
    [
        ('dtype = "int16"\nchannels = 3\nfs_hz = 1000\n', bytes(16), "not a multiple"),
        (BASE + "header_bytes = 100\n", bytes(16), "header_bytes"),
        (BASE + "header_bytes = 16\n", bytes(16), "no samples"),
        ('dtype = "int12"\nchannels = 2\nfs_hz = 1000\n', bytes(16), "'dtype'"),
        ("channels = 2\nfs_hz = 1000\n", bytes(16), "'dtype' missing"),
        ('dtype = "int16"\nfs_hz = 1000\n', bytes(16), "'channels' missing"),
        ('dtype = "int16"\nchannels = 2\n', bytes(16), "'fs_hz' missing"),
        (BASE + 'byte_order = "middle"\n', bytes(16), "'little' or 'big'"),
        (BASE + 'layout = "planar"\n', bytes(16), "'interleaved' or 'blocked'"),
        (BASE + "gain = 3\n", bytes(16), "unknown descriptor key 'gain'"),
        (BASE + 'names = ["a"]\n', bytes(16), "'names'"),
        (BASE + 'scales = [1, "x"]\n', bytes(16), "'scales'"),
        (BASE + 'start_time = "yesterday"\n', bytes(16), "'start_time'"),
        ('dtype = "int16"\nchannels = 0\nfs_hz = 1000\n', bytes(16), "'channels'"),
        ('dtype = "int16"\nchannels = 2\nfs_hz = -5\n', bytes(16), "'fs_hz'"),
        ("dtype = [", bytes(16), "not valid TOML"),
    ],
)
def test_bad_descriptors(tmp_path: Path, desc: str, payload: bytes, expect: str):
    _, msg = _bad(tmp_path, desc, payload)
    assert expect in msg


def test_size_mismatch_names_sizes(tmp_path: Path):
    _, msg = _bad(tmp_path, 'dtype = "int32"\nchannels = 3\nfs_hz = 1000\n', bytes(25))
    assert "25" in msg and "12" in msg and "'channels'" in msg


def test_missing_descriptor(tmp_path: Path):
    path = tmp_path / "lonely.bin"
    path.write_bytes(bytes(8))
    with pytest.raises(FormatError, match="descriptor") as info:
        registry.detect(path)
    assert str(path) in str(info.value)


def test_writer_rejects_unequal_signals(tmp_path: Path):
    with pytest.raises(ValueError, match="share"):
        BinaryReader().write(
            tmp_path / "x.bin", [Signal("a", np.zeros(3), 10.0), Signal("b", np.zeros(4), 10.0)]
        )


@pytest.mark.parametrize("fmt", ["binary", "wav"])
@pytest.mark.parametrize("byte_order", ["little", "big"])
def test_scratch_ring_keeps_each_block_intact_until_its_turn(tmp_path: Path, fmt, byte_order):
    """With ``scratch=k`` an interleaved file's blocks are de-interleaved into a ring of k
    arrays per channel: the values are the file's (byte order converted), and a block a
    consumer still holds is not overwritten before k more blocks of its channel were read."""
    if fmt == "wav" and byte_order == "big":
        pytest.skip("WAV is little-endian by definition")
    rng = np.random.default_rng(3)
    data = [rng.integers(-30000, 30000, 10_007).astype(np.int16) for _ in range(3)]
    path = tmp_path / ("x.bin" if fmt == "binary" else "x.wav")
    reader = registry.get_reader(fmt)
    extra = {"byte_order": byte_order} if fmt == "binary" else {}
    reader.write(path, [Signal(f"c{i}", d, 1000.0) for i, d in enumerate(data)], **extra)
    header = reader.read_header(path)
    names = [c.name for c in header.channels]
    ring = 3
    held: list = []  # (channel, start, array, copy at the time it was handed out)
    for chunk in reader.iter_chunks(header, chunk_samples=1000, scratch=ring):
        assert chunk.data.dtype.isnative
        held.append((chunk.channel, chunk.start, chunk.data, chunk.data.copy()))
        mine = [h for h in held if h[0] == chunk.channel][-ring:]
        for _, _, array, seen in mine:  # the last `ring` blocks of this channel are unchanged
            np.testing.assert_array_equal(array, seen)
    for name, d in zip(names, data, strict=True):
        parts = sorted((s, c) for ch, s, _, c in held if ch == name)
        np.testing.assert_array_equal(np.concatenate([c for _, c in parts]), d)
