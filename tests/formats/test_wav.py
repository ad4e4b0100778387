"""WAVE reader/writer: write → detect → header → chunks, against scipy.io.wavfile."""

from __future__ import annotations

import struct
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from chunkcheck import collect
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.io import wavfile

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import Signal
from aetool.formats.wav import WavReader


def random_data(dtype: str, n: int, c: int, seed: int = 0, bits: int | None = None) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dtype.startswith("float"):
        return rng.uniform(-1, 1, (n, c)).astype(dtype)
    b = bits or np.dtype(dtype).itemsize * 8
    return rng.integers(-(1 << (b - 1)), (1 << (b - 1)) - 1, (n, c), endpoint=True).astype(dtype)


def by_index(got: dict[str, np.ndarray], header) -> np.ndarray:
    return np.column_stack([got[c.name] for c in sorted(header.channels, key=lambda c: c.index)])


@pytest.mark.parametrize("dtype", ["int16", "int32", "float32", "float64"])
@pytest.mark.parametrize("channels", [1, 2, 5])
def test_scipy_written_files(tmp_path: Path, dtype: str, channels: int):
    """Files written by scipy (plain fmt chunk, no aetool metadata) read like scipy reads them."""
    data = random_data(dtype, 1001, channels)
    path = tmp_path / "scipy.wav"
    wavfile.write(path, 48_000, data if channels > 1 else data[:, 0])
    reader = registry.detect(path)
    assert isinstance(reader, WavReader)
    header = reader.read_header(path)
    assert [c.name for c in header.channels] == [str(i) for i in range(channels)]
    bits = np.dtype(dtype).itemsize * 8
    for ch in header.channels:
        assert ch.fs_hz == 48_000.0 and ch.n_samples == 1001 and ch.dtype == dtype
        if dtype.startswith("int"):
            assert (ch.unit, ch.scale, ch.offset) == ("FS", 2.0 ** -(bits - 1), 0.0)
    got = by_index(collect(reader, header, 97), header)
    _, ref = wavfile.read(path)
    np.testing.assert_array_equal(got, ref.reshape(1001, channels))
    np.testing.assert_array_equal(got, data)


@pytest.mark.parametrize("rf64", [False, True])
@pytest.mark.parametrize(
    ("dtype", "bits"),
    [("int16", 16), ("int32", 24), ("int32", 32), ("float32", 32), ("float64", 64)],
)
@pytest.mark.filterwarnings("ignore::scipy.io.wavfile.WavFileWarning")
def test_roundtrip_against_scipy(tmp_path: Path, dtype: str, bits: int, rf64: bool):
    data = random_data(dtype, 2047, 3, seed=bits, bits=bits)
    signals = [
        Signal(
            name, data[:, j], 1_000_000.0, unit="V", scale=10.0 / 2 ** (bits - 1), offset=0.1 * j
        )
        for j, name in enumerate(["AE", "Encoder", "TDC"])
    ]
    path = tmp_path / "rec.wav"
    start = datetime(2024, 1, 2, 3, 4, 5)
    WavReader().write(path, signals, start, bits=bits, rf64=rf64)
    assert path.read_bytes()[:4] == (b"RF64" if rf64 else b"RIFF")
    reader = registry.detect(path)
    header = reader.read_header(path)
    assert header.start_time == start
    assert header.attrs["wav_container"] == ("RF64" if rf64 else "RIFF")
    for s, ch in zip(signals, header.channels):
        if dtype.startswith("int"):
            assert (ch.name, ch.unit, ch.scale, ch.offset) == (s.name, "FS", 2.0 ** -(bits - 1), 0)
        else:
            assert (ch.name, ch.unit, ch.scale, ch.offset) == (s.name, "FS", 1.0, 0.0)
        assert ch.n_samples == 2047 and ch.fs_hz == 1e6
    for chunk in (1, 100, 1 << 22):
        got = collect(reader, header, chunk)
        for s in signals:
            np.testing.assert_array_equal(got[s.name], s.data)
            assert got[s.name].dtype == np.dtype(dtype)
    fs, ref = wavfile.read(path)  # scipy ≥ 1.12 reads RF64 too
    assert fs == 1_000_000
    if bits == 24:
        ref = ref >> 8  # scipy left-justifies 24-bit samples in int32
    np.testing.assert_array_equal(by_index(got, header), ref)
    np.testing.assert_array_equal(reader.read_range(header, "TDC", 5, 9), data[5:9, 2])


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    kind=st.sampled_from([("int16", 16), ("int32", 24), ("int32", 32), ("float32", 32)]),
    channels=st.integers(1, 8),
    n=st.integers(1, 500),
    chunk=st.integers(1, 50),
)
def test_roundtrip_hypothesis(tmp_path_factory, kind, channels, n, chunk):
    dtype, bits = kind
    data = random_data(dtype, n, channels, seed=n, bits=bits)
    path = tmp_path_factory.mktemp("wav") / "h.wav"
    WavReader().write(
        path, [Signal(f"c{j}", data[:, j], 8000.0) for j in range(channels)], bits=bits
    )
    reader = WavReader()
    header = reader.read_header(path)
    np.testing.assert_array_equal(by_index(collect(reader, header, chunk), header), data)


def test_int24_sign_extension(tmp_path: Path):
    values = np.array([-(1 << 23), -1, 0, 1, (1 << 23) - 1], dtype=np.int32)
    path = tmp_path / "s24.wav"
    WavReader().write(path, [Signal("x", values, 44_100.0)], bits=24)
    header = WavReader().read_header(path)
    np.testing.assert_array_equal(WavReader().read_range(header, "x", 0, 5), values)
    with pytest.raises(ValueError, match="24-bit"):
        WavReader().write(path, [Signal("x", values * 2, 44_100.0)], bits=24)


def test_odd_sized_chunk_before_data(tmp_path: Path):
    """A LIST chunk of odd size is padded; the data chunk after it is still found."""
    data = random_data("int16", 10, 1)
    fmt = struct.pack("<HHIIHH", 1, 1, 8000, 16000, 2, 16)
    info = b"INFOabc"  # 7 bytes: odd
    body = b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt
    body += b"LIST" + struct.pack("<I", len(info)) + info + b"\0"
    body += b"data" + struct.pack("<I", data.nbytes) + data.tobytes()
    path = tmp_path / "odd.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    header = WavReader().read_header(path)
    np.testing.assert_array_equal(WavReader().read_range(header, "0", 0, 10), data[:, 0])
    np.testing.assert_array_equal(wavfile.read(path)[1], data[:, 0])


# ----------------------------------------------------------------------------- bad input


def _good_bytes(tmp_path: Path) -> bytes:
    path = tmp_path / "good.wav"
    WavReader().write(path, [Signal("a", np.arange(100, dtype=np.int16), 8000.0)])
    return path.read_bytes()


def _expect_error(path: Path, match: str) -> None:
    with pytest.raises(FormatError, match=match) as info:
        registry.detect(path).read_header(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_truncated_data(tmp_path: Path):
    path = tmp_path / "cut.wav"
    path.write_bytes(_good_bytes(tmp_path)[:-11])
    _expect_error(path, "truncated")


def test_partial_frame(tmp_path: Path):
    raw = bytearray(_good_bytes(tmp_path))
    i = raw.index(b"data")
    raw[i + 4 : i + 8] = struct.pack("<I", 199)
    path = tmp_path / "frame.wav"
    path.write_bytes(bytes(raw[: i + 8 + 199]))
    _expect_error(path, "whole number")


def test_wrong_magic(tmp_path: Path):
    path = tmp_path / "fake.wav"
    path.write_bytes(b"RIFX" + bytes(40))
    _expect_error(path, "not a WAVE file")


def test_empty_and_tiny(tmp_path: Path):
    path = tmp_path / "empty.wav"
    path.write_bytes(b"")
    with pytest.raises(FormatError, match="empty") as info:
        registry.detect(path)
    assert str(path) in str(info.value)
    with pytest.raises(FormatError, match="empty"):
        WavReader().read_header(path)
    path.write_bytes(b"RIFF")
    _expect_error(path, "truncated")


def test_missing_fmt_and_data(tmp_path: Path):
    path = tmp_path / "nofmt.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", 12) + b"WAVE" + b"data" + struct.pack("<I", 0))
    _expect_error(path, "no 'fmt ' chunk")
    fmt = struct.pack("<HHIIHH", 1, 1, 8000, 16000, 2, 16)
    path.write_bytes(
        b"RIFF" + struct.pack("<I", 28) + b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt
    )
    _expect_error(path, "no 'data' chunk")


@pytest.mark.parametrize(
    ("fmt", "match"),
    [
        (struct.pack("<HHIIHH", 2, 1, 8000, 16000, 2, 4), "format tag 0x0002"),  # ADPCM
        (struct.pack("<HHIIHH", 1, 0, 8000, 16000, 2, 16), "0 channels"),
        (struct.pack("<HHIIHH", 1, 1, 0, 0, 2, 16), "0 Hz"),
        (struct.pack("<HHIIHH", 1, 1, 8000, 16000, 2, 12), "12 bits"),
        (struct.pack("<HHIIHH", 1, 2, 8000, 16000, 2, 16), "block align"),
        (struct.pack("<HHIIH", 1, 1, 8000, 16000, 2), "too short"),
    ],
)
def test_bad_fmt_chunk(tmp_path: Path, fmt: bytes, match: str):
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + (b"\0" if len(fmt) & 1 else b"")
    body += b"data" + struct.pack("<I", 4) + bytes(4)
    path = tmp_path / "badfmt.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    _expect_error(path, match)


def test_rf64_without_ds64(tmp_path: Path):
    raw = bytearray(_good_bytes(tmp_path))
    raw[:4] = b"RF64"
    i = raw.index(b"data")
    raw[i + 4 : i + 8] = struct.pack("<I", 0xFFFFFFFF)
    path = tmp_path / "nods64.wav"
    path.write_bytes(bytes(raw))
    _expect_error(path, "ds64")


def test_chunk_past_end(tmp_path: Path):
    body = b"WAVE" + b"fmt " + struct.pack("<I", 1000) + bytes(16)
    path = tmp_path / "long.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    _expect_error(path, "runs past the end")


def test_writer_rejects(tmp_path: Path):
    w = WavReader()
    with pytest.raises(ValueError, match="share"):
        w.write(
            tmp_path / "x.wav",
            [
                Signal("a", np.zeros(3, np.int16), 8000.0),
                Signal("b", np.zeros(4, np.int16), 8000.0),
            ],
        )
    with pytest.raises(ValueError, match="whole number"):
        w.write(tmp_path / "x.wav", [Signal("a", np.zeros(3, np.int16), 8000.5)])
    with pytest.raises(ValueError, match="dtype"):
        w.write(tmp_path / "x.wav", [Signal("a", np.zeros(3, np.int64), 8000.0)])
