"""WAVE files: multichannel PCM and IEEE float, plain RIFF and RF64 (> 4 GiB).

The chunk headers are parsed here (they are small) and the ``data`` chunk is read in bounded
blocks, so a multi-gigabyte AE capture is never read whole. Supported sample formats: PCM 8 (unsigned),
16, 24 and 32 bit, IEEE float 32 and 64 bit, in ``WAVE_FORMAT_PCM`` / ``WAVE_FORMAT_IEEE_FLOAT``
or ``WAVE_FORMAT_EXTENSIBLE`` form. RF64 (EBU Tech 3306) and BW64 files carry the real sizes in
a ``ds64`` chunk, which is honoured for the RIFF and ``data`` sizes.

Raw samples are kept as stored: integer PCM stays integer (24-bit samples are sign-extended to
int32) and the header's ``scale = 1/2**(bits-1)`` turns them into a full-scale fraction in
[-1, 1) with unit ``"FS"``; the channel map's scale then gives volts. Files written by aetool
carry an ``aetl`` chunk (unknown chunks are skipped by every RIFF reader) with the channel
names and the start time; units and the input range belong in the channel map.

Damaged files: a chunk running past the end of the file, a truncated ``data`` chunk, a data
size that is not a whole number of frames, a missing ``fmt`` or ``data`` chunk each raise
:class:`FormatError`. A truncated ``data`` chunk is *not* read as far as it goes: a recording
that silently ends early would shift nothing but would misreport its length, and a recorder
that crashed usually left a header that cannot be trusted either; fix the size or re-export.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

WAVE_FORMAT_PCM = 0x0001
WAVE_FORMAT_IEEE_FLOAT = 0x0003
WAVE_FORMAT_EXTENSIBLE = 0xFFFE
#: the GUID tail shared by the KSDATAFORMAT_SUBTYPE_* GUIDs (after the 2-byte format code)
_GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
_U32_MAX = 0xFFFFFFFF
#: bytes read per block when streaming; 8 MiB rather than 32: ingest reads ahead on a thread,
#: and smaller blocks let that overlap the writes sooner and more evenly (200 MB of 4 × int16:
#: 0.24 s against 0.29 s). All channels of a frame block are read together.
BLOCK_BYTES = 8 << 20
#: private chunk with the channel names and start time of the file aetool wrote
META_CHUNK = b"aetl"


def _fail(path: Path, message: str) -> FormatError:
    return FormatError(f"{path}: {message}")


def parse_wav(path: Path) -> dict[str, Any]:
    """Walk the RIFF/RF64 chunk list of ``path`` (chunk headers only, never the samples).

    Parameters
    ----------
    path : Path
        The WAVE file.

    Returns
    -------
    dict
        The ``fmt `` fields (``channels``, ``fs_hz`` [Hz], ``bits``, ``width`` [bytes per
        sample], ``block_align`` [bytes per frame], ``disk`` dtype, ``float``), the ``data``
        chunk's byte ``offset`` and ``nbytes``, ``frames``, ``rf64`` and the ``aetl`` ``meta``.

    Raises
    ------
    FormatError
        For anything that is not a well-formed WAVE file, naming the file and the chunk.
    """
    size = path.stat().st_size
    if size == 0:
        raise _fail(path, "file is empty")
    with open(path, "rb") as fh:
        head = fh.read(12)
        if len(head) < 12:
            raise _fail(path, f"truncated: {len(head)} bytes, a WAVE header needs 12")
        magic, _riff_size, wave = struct.unpack("<4sI4s", head)
        if magic not in (b"RIFF", b"RF64", b"BW64") or wave != b"WAVE":
            raise _fail(
                path,
                f"not a WAVE file (starts with {head[:4]!r}…{head[8:12]!r}, expected 'RIFF'/'RF64' … 'WAVE')",
            )
        rf64 = magic != b"RIFF"
        ds64: dict[str, int] = {}
        fmt: dict[str, Any] | None = None
        data: tuple[int, int] | None = None
        meta: dict[str, Any] | None = None
        pos = 12
        while pos + 8 <= size:
            fh.seek(pos)
            cid, csize = struct.unpack("<4sI", fh.read(8))
            body = pos + 8
            if cid == b"ds64":
                if csize < 24 or body + 24 > size:
                    raise _fail(path, f"ds64 chunk of {csize} bytes is too short (needs 24)")
                riff64, data64, _frames = struct.unpack("<QQQ", fh.read(24))
                ds64 = {"riff": riff64, "data": data64}
            elif cid == b"data" and rf64 and csize == _U32_MAX:
                if "data" not in ds64:
                    raise _fail(path, "RF64 file without a ds64 chunk before its data chunk")
                csize = ds64["data"]
            if cid == b"data":
                if body + csize > size:
                    raise _fail(
                        path,
                        f"truncated: data chunk declares {csize} bytes but only {size - body} follow "
                        f"at offset {body} (file cut short?)",
                    )
                data = (body, csize)
            elif body + csize > size:
                raise _fail(
                    path,
                    f"truncated: chunk {cid!r} of {csize} bytes at offset {pos} runs past the end ({size} bytes)",
                )
            elif cid == b"fmt ":
                fmt = _parse_fmt(path, fh.read(csize))
            elif cid == META_CHUNK:
                try:
                    meta = json.loads(fh.read(csize).rstrip(b"\0").decode("utf-8"))
                except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                    raise _fail(path, f"corrupt aetool metadata chunk ({exc})") from exc
                if not isinstance(meta, dict):
                    raise _fail(
                        path,
                        f"aetool metadata chunk holds a JSON {type(meta).__name__}, not an object",
                    )
            pos = body + csize + (csize & 1)  # chunks are padded to even size
        # fewer than 8 trailing bytes cannot hold a chunk: padding or junk, ignored
    if fmt is None:
        raise _fail(path, "no 'fmt ' chunk (not a valid WAVE file)")
    if data is None:
        raise _fail(path, "no 'data' chunk (no samples)")
    offset, nbytes = data
    if nbytes % fmt["block_align"]:
        raise _fail(
            path,
            f"data chunk of {nbytes} bytes is not a whole number of {fmt['block_align']}-byte frames "
            "(truncated?)",
        )
    return {
        **fmt,
        "offset": offset,
        "nbytes": nbytes,
        "frames": nbytes // fmt["block_align"],
        "rf64": rf64,
        "meta": meta,
    }


def _parse_fmt(path: Path, body: bytes) -> dict[str, Any]:
    if len(body) < 16:
        raise _fail(path, f"'fmt ' chunk of {len(body)} bytes is too short (needs 16)")
    tag, channels, rate, _byte_rate, block_align, bits = struct.unpack("<HHIIHH", body[:16])
    container = bits
    if tag == WAVE_FORMAT_EXTENSIBLE:
        if len(body) < 40:
            raise _fail(
                path, f"WAVE_FORMAT_EXTENSIBLE 'fmt ' chunk of {len(body)} bytes (needs 40)"
            )
        _cb, valid_bits, _mask = struct.unpack("<HHI", body[16:24])
        guid = body[24:40]
        if guid[2:] != _GUID_TAIL:
            raise _fail(path, f"unsupported WAVE_FORMAT_EXTENSIBLE sub-format {guid.hex()}")
        tag = struct.unpack("<H", guid[:2])[0]
        if valid_bits > container:
            raise _fail(
                path,
                f"WAVE_FORMAT_EXTENSIBLE declares {valid_bits} valid bits in a {container}-bit sample",
            )
        bits = valid_bits or container
    if tag not in (WAVE_FORMAT_PCM, WAVE_FORMAT_IEEE_FLOAT):
        raise _fail(
            path,
            f"unsupported WAVE format tag 0x{tag:04x} (PCM and IEEE float only; compressed WAVE cannot be read)",
        )
    if channels == 0:
        raise _fail(path, "'fmt ' chunk declares 0 channels")
    if rate == 0:
        raise _fail(path, "'fmt ' chunk declares a sample rate of 0 Hz")
    if tag == WAVE_FORMAT_PCM and container not in (8, 16, 24, 32):
        raise _fail(
            path, f"PCM with {container} bits per sample is not supported (8, 16, 24 or 32)"
        )
    if tag == WAVE_FORMAT_IEEE_FLOAT and container not in (32, 64):
        raise _fail(
            path, f"IEEE float with {container} bits per sample is not supported (32 or 64)"
        )
    width = container // 8
    if block_align != channels * width:
        raise _fail(path, f"'fmt ' block align {block_align} ≠ {channels} channels × {width} bytes")
    if tag == WAVE_FORMAT_IEEE_FLOAT:
        disk = np.dtype(f"<f{width}")
    elif width == 1:
        disk = np.dtype("u1")
    elif width == 3:
        disk = np.dtype("u1")  # unpacked to int32 block by block
    else:
        disk = np.dtype(f"<i{width}")
    return {
        "tag": tag,
        "channels": channels,
        "fs_hz": float(rate),
        "block_align": block_align,
        "bits": bits,
        "width": width,
        "disk": disk,
        "float": tag == WAVE_FORMAT_IEEE_FLOAT,
    }


def _raw_dtype(info: Mapping[str, Any]) -> np.dtype:
    if info["float"]:
        return np.dtype(f"f{info['width']}")
    return np.dtype({1: "u1", 2: "i2", 3: "i4", 4: "i4"}[info["width"]])


def _int24(frames: np.ndarray) -> np.ndarray:
    """(n, c, 3) little-endian bytes → (n, c) int32, sign-extended."""
    out = frames[..., 0].astype(np.int32)
    out |= frames[..., 1].astype(np.int32) << 8
    out |= frames[..., 2].astype(np.int32) << 16
    # sign-extend bit 23: shift it to bit 31 and back (arithmetic shift)
    out <<= 8
    out >>= 8
    return out


@dataclass(frozen=True)
class _Data:
    """Where the ``data`` chunk is and how its frames are stored: byte offset, frame count,
    channels, bytes per sample (3 for packed 24-bit) and on-disk dtype."""

    offset: int
    frames: int
    channels: int
    width: int
    disk: np.dtype


class WavReader(
    FormatReader,
    name="wav",
    extensions=(".wav",),
    description="WAVE PCM/float, RIFF and RF64",
    writable=True,
    single_rate=True,
    reuses_buffer=True,
):
    """WAVE (``.wav``), RIFF or RF64, integer PCM or IEEE float, any channel count."""

    def _probe(self, path: Path) -> bool:
        with open(path, "rb") as fh:
            head = fh.read(12)
        return head[:4] in (b"RIFF", b"RF64", b"BW64") and head[8:12] == b"WAVE"

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        if not path.is_file():
            raise FormatError(f"{path}: no such file")
        try:
            info = parse_wav(path)
        except (OSError, struct.error) as exc:
            raise FormatError(f"{path}: cannot read WAVE header ({exc})") from exc
        n_ch, bits = info["channels"], info["bits"]
        if info["float"]:
            scale, offset = 1.0, 0.0
        elif info["width"] == 1:
            scale, offset = 1.0 / 128, -1.0  # 8-bit PCM is unsigned, 128 = zero
        else:
            scale, offset = 1.0 / 2 ** (bits - 1), 0.0
        names = [str(i) for i in range(n_ch)]
        meta = info["meta"]
        if meta and isinstance(meta.get("names"), list) and len(meta["names"]) == n_ch:
            names = [str(x) for x in meta["names"]]
            if len(set(names)) != n_ch:
                raise FormatError(f"{path}: aetool metadata chunk repeats a channel name ({names})")
        raw = _raw_dtype(info)
        channels = tuple(
            SourceChannel(
                name=names[i],
                dtype=raw.name,
                n_samples=info["frames"],
                fs_hz=info["fs_hz"],
                unit="FS",
                scale=scale,
                offset=offset,
                index=i,
                attrs={"wav_bits": bits},
            )
            for i in range(n_ch)
        )
        start_time = None
        if meta and meta.get("start_time"):
            try:
                start_time = datetime.fromisoformat(meta["start_time"])
            except (TypeError, ValueError) as exc:
                raise FormatError(f"{path}: corrupt start_time in aetool metadata ({exc})") from exc
        attrs = {
            "wav_container": "RF64" if info["rf64"] else "RIFF",
            "wav_format": "float" if info["float"] else "pcm",
            "wav_bits": bits,
        }
        return self._source_header(
            path,
            channels,
            start_time,
            attrs,
            _Data(info["offset"], info["frames"], n_ch, info["width"], np.dtype(info["disk"])),
        )

    def _open(self, header: SourceHeader) -> AbstractContextManager[base.Opened]:
        return base.opened(header, base.open_binary(header.path))

    def _interleaved(self, header: SourceHeader) -> bool:
        return True

    def _block(
        self, state: base.Opened, start: int, stop: int, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Frames ``start:stop`` as an (n, channels) array of the raw dtype.

        Plain block reads rather than a memory map, so resident memory stays bounded by the
        block size however large the file (see :func:`aetool.formats.base.read_block`).
        """
        d: _Data = state.layout
        offset = d.offset + start * d.channels * d.width
        if d.width == 3:
            raw = base.read_block(
                state.handle,
                state.path,
                offset,
                np.dtype(np.uint8),
                (stop - start) * d.channels * 3,
                out,
            )
            return _int24(raw.reshape(-1, d.channels, 3))
        frames = base.read_block(
            state.handle, state.path, offset, d.disk, (stop - start) * d.channels, out
        )
        return frames.reshape(-1, d.channels)

    def _read(
        self, state: base.Opened, channel: SourceChannel, start: int, stop: int
    ) -> np.ndarray:
        return self._block(state, start, stop)[:, int(channel.index or 0)]

    def _frames(
        self, state: base.Opened, columns: Sequence[int], chunk_samples: int
    ) -> Iterator[tuple[int, Mapping[int, np.ndarray]]]:
        d: _Data = state.layout
        step = max(1, min(chunk_samples, BLOCK_BYTES // (d.channels * d.width)))
        # one sequential read of all channels per block, into one reused buffer
        buffer = np.empty(
            step * d.channels * (3 if d.width == 3 else 1),
            dtype=np.uint8 if d.width == 3 else d.disk,
        )
        for start in range(0, d.frames, step):
            block = self._block(state, start, min(start + step, d.frames), buffer)
            yield start, {c: block[:, c] for c in columns}

    def write(
        self,
        path: Path,
        signals: Sequence[Signal],
        start_time: datetime | None = None,
        *,
        bits: int | None = None,
        rf64: bool = False,
    ) -> list[Path]:
        """Write ``signals`` (one rate, one length) as a WAVE file.

        Parameters
        ----------
        path : Path
            The ``.wav`` file to write.
        signals : sequence of Signal
            Sharing one whole-number sample rate [Hz] and length; names go to the ``aetl`` chunk.
        start_time : datetime or None
            Kept in the ``aetl`` chunk as ISO 8601 text.
        bits : int or None
            Sample format: 16/24/32 for integer PCM, taken from the data's dtype when ``None``
            (int16 → 16, int32 → 32, float32 → 32-bit float, float64 → 64-bit float). ``24``
            stores int32 data that fits in 24 bits as packed 3-byte samples.
        rf64 : bool
            Write an RF64 file (``ds64`` chunk) even when the data is below 4 GiB; RF64 is
            chosen anyway when it is needed.

        Returns
        -------
        list of Path
            ``[path]``.

        Raises
        ------
        ValueError
            Unequal lengths or rates, a non-integer rate, an unsupported dtype, 24-bit data
            out of range.
        """
        path = Path(path)
        n, fs = base.single_rate_shape("wav", signals)
        if fs != int(fs) or not 0 < fs <= _U32_MAX:
            raise ValueError(
                f"wav: sample rate {fs} Hz must be a whole number of Hz (WAVE stores an integer)"
            )
        dtype = np.result_type(*[np.asarray(s.data).dtype for s in signals])
        if bits is None:
            bits = {"int16": 16, "int32": 32, "float32": 32, "float64": 64}.get(dtype.name)
            if bits is None:
                raise ValueError(
                    f"wav: cannot store dtype {dtype.name} (int16, int32, float32, float64; or bits=24)"
                )
        is_float = dtype.kind == "f"
        if (is_float and bits not in (32, 64)) or (not is_float and bits not in (16, 24, 32)):
            raise ValueError(f"wav: {bits}-bit {'float' if is_float else 'PCM'} is not supported")
        if not is_float and dtype.kind not in "iu":
            raise ValueError(f"wav: cannot store dtype {dtype.name}")
        width = bits // 8
        n_ch = len(signals)
        block_align = n_ch * width
        data_bytes = n * block_align
        tag = WAVE_FORMAT_IEEE_FLOAT if is_float else WAVE_FORMAT_PCM
        extensible = n_ch > 2 or bits > 16  # Microsoft: required beyond stereo or 16 bits
        fmt = struct.pack(
            "<HHIIHH",
            WAVE_FORMAT_EXTENSIBLE if extensible else tag,
            n_ch,
            int(fs),
            int(fs) * block_align,
            block_align,
            bits,
        )
        if extensible:
            fmt += struct.pack("<HHI", 22, bits, 0) + struct.pack("<H", tag) + _GUID_TAIL
        elif is_float:
            fmt += struct.pack("<H", 0)  # cbSize: non-PCM formats carry it
        # names and start time only: WAVE's physical meaning is a full-scale fraction, the
        # channel map carries units and the DAQ's input range
        meta = {
            "names": [s.name for s in signals],
            "start_time": start_time.isoformat() if start_time else None,
        }
        meta_body = json.dumps(meta).encode("utf-8")
        chunks = _chunk(b"fmt ", fmt) + _chunk(META_CHUNK, meta_body)
        riff_size = 4 + len(chunks) + 8 + data_bytes + (data_bytes & 1)
        # 0xFFFFFFFF is RF64's "see ds64" marker, so it is not a valid plain-RIFF size either
        use_rf64 = rf64 or riff_size >= _U32_MAX
        if use_rf64:
            riff_size += 8 + 28  # the ds64 chunk
        lo = -(1 << 23)
        with open(path, "wb") as fh:
            if use_rf64:
                fh.write(b"RF64" + struct.pack("<I", _U32_MAX) + b"WAVE")
                fh.write(_chunk(b"ds64", struct.pack("<QQQI", riff_size, data_bytes, n, 0)))
            else:
                fh.write(b"RIFF" + struct.pack("<I", riff_size) + b"WAVE")
            fh.write(chunks)
            fh.write(b"data" + struct.pack("<I", _U32_MAX if use_rf64 else data_bytes))
            step = max(1, BLOCK_BYTES // (n_ch * 8))
            for start in range(0, n, step):
                block = np.column_stack([np.asarray(s.data[start : start + step]) for s in signals])
                if width == 3:
                    if block.size and (block.min() < lo or block.max() > -lo - 1):
                        raise ValueError("wav: 24-bit data out of range [-8388608, 8388607]")
                    packed = block.astype("<i4").view(np.uint8).reshape(*block.shape, 4)[..., :3]
                    fh.write(np.ascontiguousarray(packed).tobytes())
                else:
                    kind = "f" if is_float else "i"
                    target = np.dtype(f"<{kind}{width}")
                    if not is_float and not np.can_cast(block.dtype, target):
                        info = np.iinfo(target)
                        if block.size and (block.min() < info.min or block.max() > info.max):
                            raise ValueError(f"wav: data out of range for {bits}-bit PCM")
                    fh.write(block.astype(target).tobytes())
            if data_bytes & 1:
                fh.write(b"\0")
        return [path]


def _chunk(cid: bytes, body: bytes) -> bytes:
    return cid + struct.pack("<I", len(body)) + body + (b"\0" if len(body) & 1 else b"")
