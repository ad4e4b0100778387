"""The sample loop every reader shares (FormatReader): hooks in, checked chunks out."""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from chunkcheck import collect

from aetool.errors import FormatError
from aetool.formats.base import FormatReader, SourceChannel, SourceHeader
from aetool.formats.registry import guard
from aetool.formats.wav import WavReader


class _NpyReader(FormatReader, name="npy-test", extensions=(".npy",)):
    """One channel per ``.npy`` file, read through a memory map (random access)."""

    def _probe(self, path: Path) -> bool:
        with open(path, "rb") as fh:
            return fh.read(6) == b"\x93NUMPY"

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        data = np.load(path, mmap_mode="r")
        ch = SourceChannel("x", data.dtype.name, int(data.shape[0]), 1000.0, index=0)
        return self._source_header(path, [ch], None, {}, None)

    def _open(self, header: SourceHeader) -> Any:
        from contextlib import nullcontext

        return nullcontext(np.load(header.path, mmap_mode="r"))

    def _read(self, state: Any, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        return state[start:stop]


class _ShortStream(_NpyReader, name="short-test"):
    """Streams one sample fewer than its header declares (a file cut after the header)."""

    def _blocks(
        self, state: Any, channel: SourceChannel, chunk_samples: int
    ) -> Iterator[tuple[int, np.ndarray]]:
        yield 0, state[: channel.n_samples - 1]


class _Hostile(_NpyReader, name="hostile-test"):
    """Its library fails while reading samples, the way third-party code does."""

    def _read(self, state: Any, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        raise struct.error("unpack requires a buffer of 4 bytes\nat offset 12")


class _OldStyle(FormatReader, name="old-test"):
    """A plugin written against the first contract: read_header and read_range only."""

    def read_header(self, path: Path, options: Mapping[str, Any] | None = None) -> SourceHeader:
        n = int(np.load(path, mmap_mode="r").shape[0])
        return SourceHeader(Path(path), "old-test", (SourceChannel("x", "int64", n, 10.0),))

    def read_range(self, header: SourceHeader, name: str, start: int, stop: int) -> np.ndarray:
        return np.load(header.path, mmap_mode="r")[start:stop]


@pytest.fixture
def npy(tmp_path: Path) -> tuple[Path, np.ndarray]:
    data = np.arange(1000, dtype=np.int64) * 7 - 3000
    path = tmp_path / "x.npy"
    np.save(path, data)
    return path, data


@pytest.mark.parametrize("chunk", [1, 7, 999, 1000, 5000])
def test_chunks_cover_every_sample_once_in_bounded_fresh_blocks(npy, chunk):
    path, data = npy
    reader = _NpyReader()
    header = reader.read_header(path)
    got = collect(reader, header, chunk)["x"]
    np.testing.assert_array_equal(got, data)
    for c in reader.iter_chunks(header, chunk_samples=chunk):
        assert c.data.flags.c_contiguous and c.data.dtype == np.int64
        assert type(c.data) is np.ndarray  # a plain array, whatever the library hands out


def test_range_checked_before_any_read(npy):
    path, data = npy
    reader = _NpyReader()
    header = reader.read_header(path)
    np.testing.assert_array_equal(reader.read_range(header, "x", 10, 20), data[10:20])
    assert reader.read_range(header, "x", 5, 5).shape == (0,)
    for start, stop in [(-1, 3), (0, 1001), (20, 10)]:
        with pytest.raises(FormatError, match=r"x\.npy: channel 'x': range .* outside 0:1000"):
            reader.read_range(header, "x", start, stop)
    with pytest.raises(FormatError, match=r"x\.npy: no channel 'y' \(channels: x\)"):
        list(reader.iter_chunks(header, ["y"]))
    with pytest.raises(ValueError, match="chunk_samples"):
        list(reader.iter_chunks(header, chunk_samples=0))


def test_a_stream_that_ends_early_is_one_line_naming_file_and_channel(npy):
    path, _ = npy
    reader = _ShortStream()
    header = reader.read_header(path)
    with pytest.raises(
        FormatError, match=r"x\.npy: channel 'x': 999 of 1000 samples in the file"
    ) as info:
        list(reader.iter_chunks(header))
    assert "\n" not in str(info.value)


def test_library_errors_while_reading_become_one_line(npy):
    path, _ = npy
    reader = _Hostile()
    header = reader.read_header(path)
    for read in (
        lambda: reader.read_range(header, "x", 0, 10),
        lambda: list(reader.iter_chunks(header)),
    ):
        with pytest.raises(FormatError) as info:
            read()
        message = str(info.value)
        assert message.startswith(f"{path}: cannot read channel 'x' (error: unpack requires")
        assert "\n" not in message


def test_a_plugin_with_only_read_range_still_streams(npy):
    path, data = npy
    reader = guard(_OldStyle())
    header = reader.read_header(path)
    np.testing.assert_array_equal(collect(reader, header, 300)["x"], data)


def test_unknown_class_keyword_is_refused():
    with pytest.raises(TypeError, match="unknown reader setting 'extension'"):
        type("Bad", (FormatReader,), {}, extension=(".x",))


def test_range_past_the_data_chunk_is_refused_before_reading(tmp_path):
    """A WAVE file with a chunk after ``data``: reading past the samples would read that chunk."""
    from aetool.formats.base import Signal

    path = tmp_path / "w.wav"
    WavReader().write(path, [Signal("a", np.arange(10, dtype=np.int16), 8000.0)])
    with open(path, "ab") as fh:
        fh.write(b"LIST" + struct.pack("<I", 8) + b"INFOjunk")
    reader = WavReader()
    header = reader.read_header(path)
    np.testing.assert_array_equal(reader.read_range(header, "a", 0, 10), np.arange(10))
    with pytest.raises(FormatError, match="outside 0:10"):
        reader.read_range(header, "a", 0, 12)
