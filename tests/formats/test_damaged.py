"""Damaged and hostile inputs end in one line naming the file and what is wrong (exit 2), with
nothing written, and fast: declared sizes are checked against what the file can hold before
anything is allocated, what is not a regular file is refused at once, and whatever a reader
library raises on damaged input goes through one guard."""

from __future__ import annotations

import os
import sqlite3
import struct
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import FormatReader, Signal
from aetool.formats.registry import detect, get_reader


def signals(n: int = 4000, channels: int = 2, dtype=np.int16) -> list[Signal]:
    rng = np.random.default_rng(0)
    return [
        Signal(f"ch{i}", rng.integers(-1000, 1000, n).astype(dtype), 100_000.0)
        for i in range(channels)
    ]


def refused(run_cli, path: Path, *extra, store: Path | None = None, within_s: float = 20.0) -> str:
    store = store or path.with_name("store.h5")
    t0 = time.monotonic()
    code, out, err = run_cli("ingest", path, "-o", store, *extra)
    assert time.monotonic() - t0 < within_s
    assert code == 2 and err.startswith("aetool: ") and err.count("\n") == 1, (code, err)
    assert str(path) in err or path.name in err, err
    assert not store.exists() and out == ""
    return err


def _riff_chunks(raw: bytes) -> dict[bytes, int]:
    pos, found = 12, {}
    while pos + 8 <= len(raw):
        cid, size = bytes(raw[pos : pos + 4]), struct.unpack("<I", raw[pos + 4 : pos + 8])[0]
        found[cid] = pos
        pos += 8 + size + (size & 1)
    return found


def test_wav_extensible_with_impossible_valid_bits(tmp_path, run_cli):
    path = tmp_path / "x.wav"
    get_reader("wav").write(path, signals(channels=3))  # 3 channels: WAVE_FORMAT_EXTENSIBLE
    raw = bytearray(path.read_bytes())
    fmt = _riff_chunks(raw)[b"fmt "]
    assert struct.unpack("<H", raw[fmt + 8 : fmt + 10])[0] == 0xFFFE
    raw[fmt + 8 + 18 : fmt + 8 + 20] = struct.pack("<H", 65535)  # wValidBitsPerSample
    path.write_bytes(raw)
    assert "65535 valid bits" in refused(run_cli, path)


def test_wav_metadata_chunk_of_the_wrong_type(tmp_path, run_cli):
    path = tmp_path / "x.wav"
    get_reader("wav").write(path, signals())
    raw = bytearray(path.read_bytes())
    pos = _riff_chunks(raw)[b"aetl"]
    size = struct.unpack("<I", raw[pos + 4 : pos + 8])[0]
    body = b"[1, 2, 3]".ljust(size, b" ")
    raw[pos + 8 : pos + 8 + size] = body
    path.write_bytes(raw)
    assert "not an object" in refused(run_cli, path)


def test_wav_declaring_65535_channels(tmp_path, run_cli):
    # 8-bit PCM: one byte per sample, so 65535 channels fit a legal block align; 4 frames = 262 KB
    channels, frames = 65535, 4
    fmt = struct.pack("<HHIIHH", 1, channels, 8000, 8000 * channels, channels, 8)
    data = bytes(channels * frames)
    body = (
        b"WAVE"
        + b"fmt "
        + struct.pack("<I", len(fmt))
        + fmt
        + b"data"
        + struct.pack("<I", len(data))
        + data
    )
    path = tmp_path / "x.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    assert "65535 channels" in refused(run_cli, path, within_s=10)


def test_binary_descriptor_with_a_million_channels(tmp_path, run_cli):
    path = tmp_path / "x.bin"
    get_reader("binary").write(path, signals(n=1_000_000, channels=1))
    desc = path.with_name("x.bin.toml")
    text = "\n".join(
        line
        for line in desc.read_text().splitlines()
        if not line.startswith(("names", "units", "scales", "offsets"))
    )
    desc.write_text(text.replace("channels = 1", "channels = 1000000"))
    err = refused(run_cli, path, within_s=10)
    assert "'channels' = 1000000" in err and "at most 1024" in err


def test_mat_v73_declaring_2_to_the_40_samples(tmp_path, run_cli):
    path = tmp_path / "x.mat"
    get_reader("mat").write(path, signals(n=100, channels=1), version="7.3")
    with h5py.File(path, "r+") as f:
        del f["ch0"]
        ds = f.create_dataset(
            "ch0", shape=(1, 2**40), dtype="int16", chunks=(1, 4096), maxshape=(1, None)
        )
        ds.attrs["MATLAB_class"] = np.bytes_("int16")
    assert path.stat().st_size < 100_000
    assert "can hold" in refused(run_cli, path, within_s=10)


def test_mat_rate_of_inf_is_refused_before_writing(tmp_path, run_cli):
    import scipy.io

    path = tmp_path / "x.mat"
    scipy.io.savemat(path, {"AE": np.arange(100, dtype=np.float64), "fs_hz": np.inf})
    err = refused(run_cli, path)
    assert "rate" in err or "fs" in err


def test_vallen_record_a_million_seconds_late(tmp_path, run_cli):
    reader = get_reader("vallen")
    paths = reader.write(tmp_path / "x.pridb", signals(n=200_000, channels=1))
    tradb = next(p for p in paths if p.suffix == ".tradb")
    with sqlite3.connect(tradb) as db:
        last = db.execute("SELECT MAX(TRAI) FROM tr_data").fetchone()[0]
        # Time counts 1e-7 s: the last record placed 10**6 s late
        db.execute("UPDATE tr_data SET Time = Time + 10000000 * 1000000 WHERE TRAI = ?", (last,))
    err = refused(run_cli, tradb, within_s=20)
    assert "gaps" in err and "ch" in err


@pytest.mark.parametrize("kind", ["fifo", "directory", "device"])
def test_what_is_not_a_regular_file_is_refused_at_once(tmp_path, kind):
    if kind == "fifo":
        path = tmp_path / "x.csv"
        os.mkfifo(path)
        word = "FIFO"
    elif kind == "directory":
        path = tmp_path / "x.wav"
        path.mkdir()
        word = "directory"
    else:
        path = Path("/dev/zero")
        word = "device"
    script = "import sys; from aetool.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", script, "ingest", str(path), "-o", str(tmp_path / "s.h5")],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert proc.returncode == 2 and word in proc.stderr and proc.stderr.count("\n") == 1, (
        proc.stderr
    )
    assert not (tmp_path / "s.h5").exists()


class _Hostile(FormatReader):
    """A plugin reader whose library fails the way third-party code does."""

    name = "hostile"
    extensions = (".hst",)

    def can_read(self, path):
        raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")

    def read_header(self, path, options=None):
        raise struct.error("unpack requires a buffer of 16 bytes")


@pytest.fixture
def hostile(monkeypatch):
    monkeypatch.setitem(registry.BUILTIN, "hostile", f"{__name__}:_Hostile")
    registry._targets.cache_clear()
    registry.get_reader.cache_clear()
    yield
    registry._targets.cache_clear()
    registry.get_reader.cache_clear()


def test_a_probe_that_raises_means_not_this_format(tmp_path, hostile):
    path = tmp_path / "x.wav"
    get_reader("wav").write(path, signals())
    assert detect(path).name == "wav"  # the hostile probe ran (every probe does) and was skipped
    other = tmp_path / "x.hst"
    other.write_bytes(b"\x00" * 64)
    with pytest.raises(
        FormatError, match=r"x\.hst: is damaged or not a valid hostile file \(error: unpack"
    ):
        detect(other)


def test_a_library_exception_is_one_line_naming_the_file(tmp_path, hostile, run_cli):
    path = tmp_path / "x.dat"
    path.write_bytes(b"\x01" * 64)
    err = refused(run_cli, path, "--format", "hostile")
    assert "is damaged or not a valid hostile file" in err and "struct" not in err.split(":")[0]


def test_damaged_pridb_probe(tmp_path, run_cli):
    reader = get_reader("vallen")
    paths = reader.write(tmp_path / "x.pridb", signals(n=10_000, channels=1))
    pridb = next(p for p in paths if p.suffix == ".pridb")
    raw = bytearray(pridb.read_bytes())
    for i in range(100, 4096, 7):  # scramble the SQLite page header and schema text
        raw[i] = 0xFF
    pridb.write_bytes(raw)
    code, _, err = run_cli("ingest", pridb, "-o", tmp_path / "s.h5")
    assert code == 2 and err.count("\n") == 1, err


def test_csv_cut_mid_row_drops_the_partial_row_with_a_warning(tmp_path, run_cli):
    path = tmp_path / "x.csv"
    rows = "".join(f"{i * 1e-5:.5f},{14494 + i}\n" for i in range(100))
    path.write_text("time_s,AE\n" + rows)
    cut = tmp_path / "cut.csv"
    cut.write_bytes(path.read_bytes()[:-3])  # the last row "0.00099,14593" loses "93\n"
    code, _, err = run_cli("ingest", cut, "-o", tmp_path / "s.h5", "--json")
    assert code == 0 and "partial row" in err and "line 101" in err and err.count("\n") == 1, err
    from aetool.store import open_store

    with open_store(tmp_path / "s.h5") as s:
        ae = s.recording("cut")["AE"].raw()
    np.testing.assert_array_equal(ae, 14494 + np.arange(99))
    # a complete file keeps every row, without a warning
    code, _, err = run_cli("ingest", path, "-o", tmp_path / "s.h5")
    assert code == 0 and "warning" not in err
    with open_store(tmp_path / "s.h5") as s:
        assert s.recording("x")["AE"].raw().shape == (100,)


def test_mat_v5_flipped_element_tag_is_refused_not_a_crash(tmp_path):
    """One flipped byte in a data element's type used to crash scipy's compiled reader (SIGBUS
    or SIGSEGV, found by fuzzing); the structure is now checked before scipy sees the file."""
    import scipy.io

    path = tmp_path / "x.mat"
    scipy.io.savemat(path, {"AE": np.arange(3000, dtype=np.float32)[None, :], "fs_hz": 1e5})
    raw = bytearray(path.read_bytes())
    # first variable at 128: matrix tag (8), array flags (16), dimensions (16), name "AE" (8),
    # then the tag of its real part: miSINGLE = 7
    real_tag = 128 + 8 + 16 + 16 + 8
    assert raw[real_tag] == 7
    raw[real_tag + 1] ^= 0xB8  # type 7 -> 47111
    path.write_bytes(raw)
    script = "import sys; from aetool.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", script, "ingest", str(path), "-o", str(tmp_path / "s.h5")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-500:])
    assert "unknown type 47111" in proc.stderr and proc.stderr.count("\n") == 1


def test_mat_v5_files_scipy_writes_still_read(tmp_path, run_cli):
    """The structure check accepts what scipy and MATLAB write: compressed, cells, structs, text."""
    import scipy.io

    path = tmp_path / "x.mat"
    scipy.io.savemat(
        path,
        {
            "AE": np.arange(3000, dtype=np.int16)[:, None],
            "fs_hz": 1e5,
            "channel_names": np.array(["AE"], dtype=object),
            "note": "bench 3",
            "meta": {"operator": "x", "gain": 2.0},
        },
        do_compression=True,
    )
    code, _, err = run_cli("ingest", path, "-o", tmp_path / "s.h5")
    assert code == 0, err
    from aetool.store import open_store

    with open_store(tmp_path / "s.h5") as s:
        np.testing.assert_array_equal(s.recording("x")["AE"].raw(), np.arange(3000, dtype=np.int16))
