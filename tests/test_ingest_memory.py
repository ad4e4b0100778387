"""Ingest streams: the peak memory of a process ingesting a recording larger than 1 GB stays
bounded, far below the file's size, and every sample arrives.

The recording is generated in tmp block by block (never whole in memory). Peak memory is the
child's VmHWM (the high-water mark of its own image): ``ru_maxrss`` of a child started from this
process would carry over the parent's peak across ``execve``.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

pytestmark = pytest.mark.slow

CHANNELS = 4
FS_HZ = 1_000_000
BLOCK_FRAMES = 1 << 20
#: the benchmarks measure ≈ 150 MB for any size (≈ 50 MB of it the imported libraries); a
#: reader that held the file, or a growing share of it, would pass 1 GB
PEAK_LIMIT_MB = 500

CHILD = """
import json, os, sys
os.environ["AETOOL_PROGRESS"] = "0"
from aetool.io import ingest
ingest([sys.argv[1]], sys.argv[2])
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0]
print(json.dumps({"peak_kB": int(hwm.split()[1])}))
"""


def _block(i: int) -> np.ndarray:
    """Frame block ``i``: its own pattern, so a block written twice or skipped is seen."""
    frames = np.arange(BLOCK_FRAMES, dtype=np.int64)[:, None]
    return ((frames * (np.arange(CHANNELS) + 1) + 977 * i) % 60001 - 30000).astype("<i2")


def _write_wav(path: Path, n_blocks: int) -> None:
    data_bytes = n_blocks * BLOCK_FRAMES * CHANNELS * 2
    with open(path, "wb") as fh:
        fh.write(b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVE")
        fh.write(
            b"fmt "
            + struct.pack(
                "<IHHIIHH", 16, 1, CHANNELS, FS_HZ, FS_HZ * CHANNELS * 2, CHANNELS * 2, 16
            )
        )
        fh.write(b"data" + struct.pack("<I", data_bytes))
        for i in range(n_blocks):
            fh.write(_block(i).tobytes())


def _write_binary(path: Path, n_blocks: int) -> None:
    with open(path, "wb") as fh:
        for i in range(n_blocks):
            fh.write(_block(i).tobytes())
    Path(f"{path}.toml").write_text(
        f'dtype = "int16"\nchannels = {CHANNELS}\nfs_hz = {FS_HZ:.1f}\nlayout = "interleaved"\n'
    )


@pytest.mark.parametrize(("suffix", "writer"), [(".wav", _write_wav), (".bin", _write_binary)])
def test_ingest_of_a_large_recording_stays_bounded(tmp_path, suffix, writer):
    n_blocks = 130  # 130 × 2^20 frames × 4 channels × 2 B = 1.09 GB
    src = tmp_path / f"large{suffix}"
    writer(src, n_blocks)
    size = src.stat().st_size
    assert size > 1e9
    store = tmp_path / "large.h5"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(src), str(store)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    peak_mb = json.loads(out.stdout.strip().splitlines()[-1])["peak_kB"] / 1024
    assert peak_mb < PEAK_LIMIT_MB, f"peak RSS {peak_mb:.0f} MB ingesting {size / 1e9:.2f} GB"
    src.unlink()
    with h5py.File(store) as f:
        chans = f["recordings/large/channels"]
        names = sorted(chans)
        assert len(names) == CHANNELS
        n = n_blocks * BLOCK_FRAMES
        for c, name in enumerate(names):
            ds = chans[name]
            assert ds.shape == (n,) and ds.dtype == np.int16
            # first, a middle and the last block, sample for sample
            for i in (0, n_blocks // 2, n_blocks - 1):
                got = ds[i * BLOCK_FRAMES : (i + 1) * BLOCK_FRAMES]
                np.testing.assert_array_equal(got, _block(i)[:, c])
