"""Ingest throughput and memory, as ratios against baselines run in the same process.

    python benchmarks/bench_ingest.py            # default sizes (≈ 1 minute)
    python benchmarks/bench_ingest.py --quick    # small sizes, for a smoke run

Ratios (higher is better for throughput):
- binary / WAV / TDMS ingest: t(bare h5py write of the same arrays, same chunking) / t(ingest)
  — target ≥ 0.5
- CSV, for an 82 MB scope export and a 605 MB recording-sized file:
  ingest against the same work done with the tools a user would otherwise combine
  (``pandas.read_csv`` + h5py write of the columns + fsync + sha256 of the source) — target
  ≥ 1.0; the reader alone (every block parsed, nothing written; header read first) against
  ``pandas.read_csv`` — target ≥ 1.3; and, for information, ingest against ``read_csv`` alone
- peak RSS (VmHWM) of a subprocess ingesting a ≥ 2 GB binary and a ≥ 2 GB WAV recording — target < 500 MB
- compression: write time and size of none / gzip / lzf / blosc on bench-like AE data
Each timing is the best of ``--repeat`` runs (noisy machines: the best run is the least
disturbed one).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np

os.environ.setdefault("AETOOL_PROGRESS", "0")

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import ingest
from aetool.store import chunk_length, compression_options

FS = 1_000_000.0



def remove_store(path: Path) -> None:
    """Delete a store: its index file and, for the linked layout, its parts folder."""
    path.unlink(missing_ok=True)
    shutil.rmtree(path.with_name(path.name + ".d"), ignore_errors=True)

def best_of(repeat: int, func: Callable[[], object], before: Callable[[], object] | None = None) -> float:
    times = []
    for _ in range(repeat):
        if before is not None:
            before()
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)


Job = tuple[Callable[[], object], Callable[[], object] | None]


def best_alternated(repeat: int, jobs: dict[str, Job]) -> dict[str, float]:
    """Best of ``repeat`` runs of each job, the jobs taking turns (a, b, c, a, b, c, ...).

    A ratio is only as good as the conditions its two sides ran under: on a shared machine a
    burst of other work during one job's runs (when each job's runs come in one stretch) moves
    the ratio by tens of per cent. Taking turns spreads such a burst over every job.
    """
    times: dict[str, list[float]] = {name: [] for name in jobs}
    for _ in range(repeat):
        for name, (func, before) in jobs.items():
            if before is not None:
                before()
            t0 = time.perf_counter()
            func()
            times[name].append(time.perf_counter() - t0)
    return {name: min(t) for name, t in times.items()}


def ae_like(n: int, rng: np.random.Generator) -> np.ndarray:
    """int16 AE-like samples: noise floor of ~150 LSB with bursts (compressibility as on a bench)."""
    x = rng.normal(0, 150, n)
    for start in rng.integers(0, max(1, n - 5000), n // 50_000 + 1):
        x[start : start + 5000] += rng.normal(0, 4000, 5000) * np.exp(-np.arange(5000) / 1500)
    return np.clip(x, -32768, 32767).astype(np.int16)


def make_signals(n: int, channels: int, rng: np.random.Generator) -> list[Signal]:
    sigs = [Signal("AE", ae_like(n, rng), FS, unit="V", scale=1 / 32768)]
    square = np.where((np.arange(n) // 280) % 2 == 0, -12000, 12000).astype(np.int16)
    for i in range(1, channels):
        sigs.append(Signal(f"ch{i}", square if i == 1 else ae_like(n, rng), FS))
    return sigs


def bare_h5py(path: Path, arrays: list[np.ndarray], durable: bool = True) -> None:
    """The baseline: h5py writes the arrays (already in memory) with the store's chunking.

    ``durable`` adds the fsync that the store's transaction does before its atomic rename: a
    store write that could vanish on power loss is not the same job, so the headline ratio
    compares like with like; the figure without it is printed too.
    """
    with h5py.File(path, "w") as f:
        for i, a in enumerate(arrays):
            f.create_dataset(f"c{i}", data=a, chunks=(chunk_length(a.dtype, a.shape[0]),))
    if durable:
        fd = os.open(path, os.O_RDONLY)
        os.fsync(fd)
        os.close(fd)


def bench_format(fmt: str, suffix: str, n: int, channels: int, repeat: int, tmp: Path) -> dict:
    rng = np.random.default_rng(1)
    sigs = make_signals(n, channels, rng)
    src = tmp / f"bench{suffix}"
    get_reader(fmt).write(src, sigs)
    arrays = [s.data for s in sigs]
    store = tmp / f"{fmt}.h5"
    base = tmp / "bare.h5"

    def clean() -> None:
        remove_store(store)
        base.unlink(missing_ok=True)

    best = best_alternated(repeat, {
        "base": (lambda: bare_h5py(base, arrays), clean),
        "nosync": (lambda: bare_h5py(base, arrays, durable=False), clean),
        "ingest": (lambda: ingest([src], store), clean),
    })
    t_base, t_nosync, t_ingest = best["base"], best["nosync"], best["ingest"]
    nbytes = sum(a.nbytes for a in arrays)
    clean()
    src.unlink()
    return {
        "format": fmt,
        "MB": nbytes / 1e6,
        "bare_h5py_MBps": nbytes / 1e6 / t_base,
        "ingest_MBps": nbytes / 1e6 / t_ingest,
        "ratio": t_base / t_ingest,
        "ratio_vs_no_fsync": t_nosync / t_ingest,
        "target": 0.5,
    }


def bench_csv(n: int, repeat: int, tmp: Path, copies: int = 10) -> list[dict]:
    """CSV ingest and reader against pandas, at two sizes.

    The small file is a scope export: ``n`` rows of a time column and three channels. The
    recording-sized one holds ``copies`` times its rows (the three channels repeated, the rate
    from a channel map's ``[time] fs_hz``, as for exports without a time column): the size of
    the binary, WAV and TDMS recordings, where pandas' whole-file read has to hold it all.
    """
    import pandas as pd

    rng = np.random.default_rng(2)
    fs = 100_000.0
    t = np.arange(n) / fs
    data = {"time_s": t, "AE": rng.normal(0, 0.01, n), "Encoder": (np.sin(2 * np.pi * 1000 * t) > 0) * 5.0,
            "Pressure": 1 + 60 * np.exp(-(((t * 30) % 1 - 0.5) ** 2) * 200)}
    small = tmp / "bench.csv"
    pd.DataFrame(data).to_csv(small, index=False, float_format="%.9g")
    # one untimed ingest of a small file first: the parser's compiled kernels load on first use
    warm = tmp / "warm.csv"
    pd.DataFrame({k: v[:20_000] for k, v in data.items()}).to_csv(warm, index=False, float_format="%.9g")
    ingest([warm], tmp / "warm.h5")
    warm.unlink()
    remove_store(tmp / "warm.h5")
    rows = [bench_csv_file(small, None, repeat, tmp, time_column="time_s")]
    if copies > 1:
        big = tmp / "recording.csv"
        lines = small.read_bytes().split(b"\n")
        body = b"\n".join(line.split(b",", 1)[-1] for line in lines[1:] if line) + b"\n"
        with open(big, "wb") as fh:
            fh.write(b"AE,Encoder,Pressure\n")
            for _ in range(copies):
                fh.write(body)
        cmap = tmp / "recording.toml"
        cmap.write_text(f"[time]\nfs_hz = {fs}\n")
        rows.append(bench_csv_file(big, cmap, repeat, tmp, time_column=None))
        big.unlink()
    small.unlink()
    return rows


def bench_csv_file(src: Path, cmap: Path | None, repeat: int, tmp: Path, time_column: str | None) -> dict:
    """One CSV file, three comparisons, all timed in this process (best of ``repeat``):

    - ingest against the same job done with the tools a user would otherwise combine:
      ``pandas.read_csv`` of the whole file, the channel columns written with h5py (the
      store's chunking) and fsync'ed, and the sha256 of the source (``hashlib.file_digest``)
      — the headline, target ≥ 1.0;
    - the reader alone (every block parsed, nothing written; the header read beforehand)
      against ``pandas.read_csv`` — target ≥ 1.3; the same with the header read in the timing
      (its sniffing and its row count, one pass over the file) is printed for information;
    - ingest against ``pandas.read_csv`` alone (for information: ingest does more).
    """
    import hashlib
    import resource

    import pandas as pd

    from aetool.channelmap import load_channel_map
    from aetool.formats.text import TextReader

    store = tmp / "csv.h5"
    base = tmp / "bare.h5"

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    c0, w0 = cpu(), time.perf_counter()
    pd.read_csv(src, engine="c")
    pandas_cores = (cpu() - c0) / (time.perf_counter() - w0)  # pandas 3 parses on more than one

    def same_work() -> None:
        frame = pd.read_csv(src, engine="c")
        bare_h5py(base, [frame[c].to_numpy() for c in frame.columns if c != time_column])
        with open(src, "rb") as fh:
            hashlib.file_digest(fh, "sha256")

    reader = TextReader()
    options = load_channel_map(cmap).reader_options if cmap else None
    header = reader.read_header(src, options)

    def parse_only() -> None:  # every row parsed, the header read beforehand
        for _ in reader.iter_chunks(header):
            pass

    def with_header() -> None:  # the header too: its sniffing and its count of the rows
        for _ in reader.iter_chunks(reader.read_header(src, options)):
            pass

    best = best_alternated(repeat, {
        "pandas": (lambda: pd.read_csv(src, engine="c"), None),
        "parse": (parse_only, None),
        "with_header": (with_header, None),
        "same": (same_work, lambda: base.unlink(missing_ok=True)),
        "ingest": (lambda: ingest([src], store, channel_map=cmap), lambda: remove_store(store)),
    })
    base.unlink(missing_ok=True)
    remove_store(store)
    t_pandas, t_parse, t_same, t_ingest = best["pandas"], best["parse"], best["same"], best["ingest"]
    size = src.stat().st_size
    return {"format": "csv", "MB": size / 1e6, "ingest_MBps": size / 1e6 / t_ingest,
            "pandas_read_csv_MBps": size / 1e6 / t_pandas, "same_work_MBps": size / 1e6 / t_same,
            "ratio_same_work": t_same / t_ingest, "target_same_work": 1.0,
            "ratio_parse_only": t_pandas / t_parse, "target_parse_only": 1.3,
            "ratio_with_header": t_pandas / best["with_header"],
            "ratio_read_csv": t_pandas / t_ingest, "pandas_cores": pandas_cores}


# VmHWM (peak RSS of this process image), not ru_maxrss: Linux carries ru_maxrss over from the
# forking parent across execve, so a child of a large benchmark process would report its parent's
PEAK_SCRIPT = """
import os, sys, json
os.environ["AETOOL_PROGRESS"] = "0"
from aetool.io import ingest
ingest([sys.argv[1]], sys.argv[2])
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0]
print(json.dumps({"maxrss_kB": int(hwm.split()[1])}))
"""


def write_large(fmt: str, path: Path, gigabytes: float, channels: int = 4) -> int:
    """Write a large recording block by block (never whole in memory)."""
    n_total = int(gigabytes * 1e9 / (2 * channels))
    if fmt == "binary":
        block = 1 << 22
        rng = np.random.default_rng(3)
        with open(path, "wb") as fh:
            for start in range(0, n_total, block):
                m = min(block, n_total - start)
                fh.write(rng.integers(-2000, 2000, (m, channels), dtype=np.int16).tobytes())
        path.with_name(path.name + ".toml").write_text(
            f'dtype = "int16"\nchannels = {channels}\nfs_hz = {FS}\nlayout = "interleaved"\n'
        )
    else:  # wav: canonical 44-byte header + interleaved int16 PCM
        import struct

        data_bytes = n_total * channels * 2
        with open(path, "wb") as fh:
            fh.write(b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVE")
            fh.write(b"fmt " + struct.pack("<IHHIIHH", 16, 1, channels, int(FS), int(FS) * channels * 2,
                                           channels * 2, 16))
            fh.write(b"data" + struct.pack("<I", data_bytes))
            rng = np.random.default_rng(3)
            block = 1 << 22
            for start in range(0, n_total, block):
                m = min(block, n_total - start)
                fh.write(rng.integers(-2000, 2000, (m, channels), dtype=np.int16).tobytes())
    return path.stat().st_size


def bench_memory(fmt: str, gigabytes: float, tmp: Path) -> dict:
    src = tmp / ("large.bin" if fmt == "binary" else "large.wav")
    size = write_large(fmt, src, gigabytes)
    store = tmp / "large.h5"
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", PEAK_SCRIPT, str(src), str(store)],
                         check=True, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    peak_mb = json.loads(out.stdout.strip().splitlines()[-1])["maxrss_kB"] / 1024
    src.unlink()
    src.with_name(src.name + ".toml").unlink(missing_ok=True)
    remove_store(store)
    return {"format": fmt, "GB": size / 1e9, "peak_rss_MB": peak_mb, "seconds": seconds, "target_MB": 500}


def bench_compression(n: int, repeat: int, tmp: Path) -> list[dict]:
    rng = np.random.default_rng(4)
    a = ae_like(n, rng)
    rows = []
    for name in ("none", "gzip", "lzf", "blosc"):
        path = tmp / f"c_{name}.h5"

        def write(name: str = name, path: Path = path) -> None:
            with h5py.File(path, "w") as f:
                f.create_dataset("ae", data=a, chunks=(chunk_length(a.dtype, a.shape[0]),),
                                 **compression_options(name, a.dtype))

        t = best_of(repeat, write)
        size = path.stat().st_size
        t_read = best_of(repeat, lambda path=path: h5py.File(path, "r")["ae"][()])
        rows.append({"compression": name, "write_MBps": a.nbytes / 1e6 / t, "read_MBps": a.nbytes / 1e6 / t_read,
                     "size_ratio": a.nbytes / size})
        path.unlink()
    return rows


def print_csv(r: dict) -> None:
    def verdict(ratio: float, target: float) -> str:
        return f"{ratio:.2f} (target ≥ {target}) {'ok' if ratio >= target else 'BELOW TARGET'}"

    print(f"  csv     {r['MB']:8.1f} MB  ingest {r['ingest_MBps']:8.1f} MB/s")
    print(f"          vs read_csv + h5py + fsync + sha256 ({r['same_work_MBps']:.1f} MB/s): "
          f"{verdict(r['ratio_same_work'], r['target_same_work'])}")
    print(f"          reader alone vs read_csv ({r['pandas_read_csv_MBps']:.1f} MB/s): "
          f"{verdict(r['ratio_parse_only'], r['target_parse_only'])}")
    print(f"          reader with its header (the row count, a pass over the file) vs read_csv: "
          f"{r['ratio_with_header']:.2f} (information)")
    print(f"          ingest vs read_csv alone: {r['ratio_read_csv']:.2f} (information; pandas kept "
          f"{r['pandas_cores']:.1f} cores busy)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--memory-gb", type=float, default=2.1)
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--formats", default="binary,wav,tdms,csv",
                        help="comma-separated formats to time (default: all four)")
    args = parser.parse_args()
    n = 2_000_000 if args.quick else 25_000_000  # samples per channel (4 channels int16: 200 MB)
    rows = []
    with tempfile.TemporaryDirectory(dir=os.environ.get("AETOOL_BENCH_DIR")) as d:
        tmp = Path(d)
        formats = args.formats.split(",")
        for fmt, suffix in (("binary", ".bin"), ("wav", ".wav"), ("tdms", ".tdms")):
            if fmt not in formats:
                continue
            try:
                rows.append(bench_format(fmt, suffix, n, 4, args.repeat, tmp))
            except Exception as exc:  # a format whose reader is missing is reported, not fatal
                rows.append({"format": fmt, "error": str(exc)})
        try:
            if "csv" in formats:
                small = n // 10 if not args.quick else 200_000
                rows.extend(bench_csv(small, args.repeat, tmp, copies=10 if not args.quick else 2))
        except Exception as exc:
            rows.append({"format": "csv", "error": str(exc)})
        print("ingest throughput (ratio = baseline time / ingest time)")
        for r in rows:
            if "error" in r:
                print(f"  {r['format']:<7} ERROR {r['error']}")
            elif r["format"] == "csv":
                print_csv(r)
            else:
                ok = "ok" if r["ratio"] >= r["target"] else "BELOW TARGET"
                print(f"  {r['format']:<7} {r['MB']:8.1f} MB  baseline {r['bare_h5py_MBps']:8.1f} MB/s  ingest "
                      f"{r['ingest_MBps']:8.1f} MB/s  ratio {r['ratio']:.2f} (target ≥ {r['target']})  {ok}"
                      f"  (vs h5py without fsync {r['ratio_vs_no_fsync']:.2f})")
        print("compression of AE-like int16 (1 MiB chunks)")
        for r in bench_compression(n, args.repeat, tmp):
            print(f"  {r['compression']:<6} write {r['write_MBps']:8.1f} MB/s  read {r['read_MBps']:8.1f} MB/s"
                  f"  size ratio {r['size_ratio']:.2f}")
        if not args.skip_memory:
            gb = 0.3 if args.quick else args.memory_gb
            print(f"peak memory ingesting a {gb:g} GB recording (subprocess VmHWM)")
            for fmt in ("binary", "wav"):
                r = bench_memory(fmt, gb, tmp)
                ok = "ok" if r["peak_rss_MB"] < r["target_MB"] else "ABOVE TARGET"
                print(f"  {fmt:<7} {r['GB']:.2f} GB  peak RSS {r['peak_rss_MB']:.0f} MB  in {r['seconds']:.1f} s"
                      f"  (target < {r['target_MB']} MB)  {ok}")


if __name__ == "__main__":
    main()
