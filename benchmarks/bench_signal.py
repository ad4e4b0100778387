"""Signal-path throughput and memory: ``python benchmarks/bench_signal.py [--seconds S] [--big-seconds B]``.

1. Throughput. A 2 MS/s int16 AE channel with a 60-2 encoder (2 MS/s) at 1800 rpm, ``S``
   seconds (default 8), in memory. Measured in one run: the whole path (``aetool.signal.pipeline
   .run``: crank decoding, zero-phase high-pass, wavelet denoising, 0.1° angle-binned RMS, STFT at
   the default settings, events) and the sum of its bare library calls on the same data
   (``sosfiltfilt``, ``wavedec``/``waverec``, ``np.interp`` + ``np.bincount`` binning,
   ``ShortTimeFFT.stft``). Prints the real-time factor and the ratio of the two.
2. Memory. A recording of ``B`` seconds (default 300 s: 1.2 GB of int16 AE, as much encoder) as
   files read block by block (as a store channel is), processed in a subprocess with
   ``chunk_samples = 2**20``; peak RSS by psutil.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FS = 2e6
RPM = 1800.0


def theta_of(t: np.ndarray) -> np.ndarray:
    w = 6.0 * RPM
    return 137.0 + w * t + 1.5 * np.sin(2 * np.pi * w * t / 720.0)


def wheel(theta: np.ndarray) -> np.ndarray:
    w = np.mod(theta + 12.0, 360.0) / 6.0
    idx = np.floor(w + 0.25)
    s = w - idx
    present = np.mod(idx, 60) < 58
    level = np.clip(0.5 + np.minimum(s, 0.5 - s) / 0.3, 0.0, 1.0)
    return np.where(present, level, 0.0) * 5.0


def make_block(start: int, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = (start + np.arange(n)) / FS
    th = theta_of(t)
    phi = np.mod(th, 720.0)
    ae = 0.01 * rng.standard_normal(n)
    for a, amp in ((361.0, 0.4), (380.0, 0.15)):
        ae += amp * np.exp(-0.5 * ((phi - a) / 0.8) ** 2) * np.sin(2 * np.pi * 250e3 * t)
    ae_raw = np.clip(np.round(ae / (1.0 / 32767)), -32768, 32767).astype(np.int16)
    enc_raw = np.round(wheel(th) / (10.0 / 32767)).astype(np.int16)
    p = 1.0 + 60.0 * np.exp(-(((phi - 365.0) / 25.0) ** 2))
    return ae_raw, enc_raw, p


def recording(ae, enc, p, fs_p):
    from aetool.recording import Channel, Recording

    chans = {
        "AE": Channel("AE", "ae", ae, FS, "V", scale=1.0 / 32767),
        "Encoder": Channel("Encoder", "encoder", enc, FS, "V", scale=10.0 / 32767),
        "Pressure": Channel("Pressure", "pressure", p, fs_p, "bar"),
    }
    crank = {"teeth": 60, "missing": 2, "tdc_offset_deg": 12.0, "phase": "pressure"}
    return Recording("bench", chans, crank=crank, rpm=RPM)


REPEAT = 3


def best_of(func: Any, repeat: int = REPEAT) -> tuple[float, Any]:
    """Fastest wall time of ``repeat`` calls and the last call's result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out


def throughput(seconds: float) -> dict:
    import pywt
    from scipy import signal as sps

    from aetool.signal.pipeline import PipelineConfig, run

    n = int(seconds * FS)
    ae, enc, _ = make_block(0, n, np.random.default_rng(0))
    tp = np.arange(int(seconds * 50e3)) / 50e3
    p = 1.0 + 60.0 * np.exp(-(((np.mod(theta_of(tp), 720.0) - 365.0) / 25.0) ** 2))
    rec = recording(ae, enc, p, 50e3)
    cfg = PipelineConfig()
    run(rec, cfg, progress=False)  # warm-up: numba kernel load, FFT plans
    # best of REPEAT runs, for the path and for each bare call alike: on a shared machine the
    # fastest run is the one least disturbed by other work
    t_path, res = best_of(lambda: run(rec, cfg, progress=False))

    x = ae.astype(np.float64) / 32767
    bare = {}
    sos = sps.butter(cfg.highpass.order, cfg.highpass.cutoff_hz, "highpass", fs=FS, output="sos")
    bare["sosfiltfilt"], y = best_of(lambda: sps.sosfiltfilt(sos, x))

    def wavelets() -> np.ndarray:
        c = pywt.wavedec(y, cfg.denoise.wavelet, level=cfg.denoise.level)
        return pywt.waverec(c, cfg.denoise.wavelet)[:n]

    bare["wavedec+waverec"], y = best_of(wavelets)
    ca = res.crank

    def binning() -> None:
        theta = np.interp(np.arange(n) / FS, ca.knot_times_s, ca.knot_angles_deg)
        b = np.floor(theta / cfg.angle.bin_deg).astype(np.int64)
        b -= b[0]
        np.bincount(b, weights=y * y)
        np.bincount(b)

    bare["np.interp+bincount"], _ = best_of(binning)
    sft = sps.ShortTimeFFT(sps.get_window(cfg.stft.window, cfg.stft.nperseg), cfg.stft.hop, FS)
    bare["ShortTimeFFT.stft"], _ = best_of(lambda: sft.stft(y))
    t_bare = sum(bare.values())
    return {"seconds_of_signal": seconds, "samples": n, "path_s": t_path, "realtime_factor": seconds / t_path,
            "bare_s": t_bare, "bare": bare, "path_over_bare": t_path / t_bare,
            "bare_realtime_factor": seconds / t_bare, "cycles": res.crank.n_cycles}


_CHILD = r"""
import json, sys, numpy as np
sys.path.insert(0, {bench!r})
from bench_signal import recording
from aetool.signal.pipeline import PipelineConfig, AngleConfig, StftConfig, run
folder = {folder!r}


class FileArray:
    # a channel read by explicit file reads (as a store channel is): no memory map, so the
    # process's RSS is its own memory and not cached pages of the file
    def __init__(self, path):
        m = np.load(path, mmap_mode="r")
        self.shape, self.dtype, self.offset, self.path = m.shape, m.dtype, m.offset, path
        del m

    def __getitem__(self, key):
        start, stop, _ = key.indices(self.shape[0])
        with open(self.path, "rb") as f:
            f.seek(self.offset + start * self.dtype.itemsize)
            return np.fromfile(f, dtype=self.dtype, count=max(0, stop - start))


ae = FileArray(folder + "/ae.npy")
enc = FileArray(folder + "/enc.npy")
p = FileArray(folder + "/p.npy")
cfg = PipelineConfig(chunk_samples={chunk}, angle=AngleConfig(bin_deg=1.0), stft=StftConfig(bin_deg=5.0))
res = run(recording(ae, enc, p, 50e3), cfg, progress=False)
print(json.dumps({{"cycles": res.crank.n_cycles, "rpm": res.crank.rpm_mean,
                   "events": [e["peak_deg"] for e in res.events.to_json()]}}))
"""


def memory(seconds: float, chunk: int) -> dict:
    import psutil

    with tempfile.TemporaryDirectory(dir=Path(__file__).parent) as folder:
        n = int(seconds * FS)
        ae = np.lib.format.open_memmap(f"{folder}/ae.npy", "w+", np.int16, (n,))
        enc = np.lib.format.open_memmap(f"{folder}/enc.npy", "w+", np.int16, (n,))
        npres = int(seconds * 50e3)
        p = np.lib.format.open_memmap(f"{folder}/p.npy", "w+", np.float64, (npres,))
        rng = np.random.default_rng(1)
        step = 1 << 22
        for s in range(0, n, step):
            a, e, _ = make_block(s, min(step, n - s), rng)
            ae[s : s + a.size] = a
            enc[s : s + e.size] = e
        tp = np.arange(npres) / 50e3
        p[:] = 1.0 + 60.0 * np.exp(-(((np.mod(theta_of(tp), 720.0) - 365.0) / 25.0) ** 2))
        ae.flush()
        enc.flush()
        p.flush()
        del ae, enc, p
        size = sum(Path(folder, f).stat().st_size for f in ("ae.npy", "enc.npy", "p.npy"))
        code = _CHILD.format(bench=str(Path(__file__).parent), folder=folder, chunk=chunk)
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        ps = psutil.Process(proc.pid)
        peak = 0
        while proc.poll() is None:
            try:
                peak = max(peak, ps.memory_info().rss)
            except psutil.Error:
                pass
            time.sleep(0.2)
        out = proc.stdout.read()
        elapsed = time.perf_counter() - t0
        return {"recording_bytes": size, "seconds_of_signal": seconds, "chunk_samples": chunk,
                "peak_rss_bytes": peak, "elapsed_s": elapsed,
                "result": json.loads(out) if out.strip() else None, "returncode": proc.returncode}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--big-seconds", type=float, default=300.0)
    ap.add_argument("--chunk", type=int, default=1 << 20)
    ap.add_argument("--skip-memory", action="store_true")
    args = ap.parse_args()
    t = throughput(args.seconds)
    print(f"signal path on {t['seconds_of_signal']:g} s of 2 MS/s AE ({t['samples']} samples, {t['cycles']} cycles)")
    print(f"  whole path        {t['path_s']:.2f} s  -> {t['realtime_factor']:.1f}x real time")
    for k, v in t["bare"].items():
        print(f"  bare {k:<18} {v:.2f} s")
    print(f"  bare sum          {t['bare_s']:.2f} s  -> {t['bare_realtime_factor']:.1f}x real time")
    print(f"  ratio path / bare {t['path_over_bare']:.2f}")
    if not args.skip_memory:
        m = memory(args.big_seconds, args.chunk)
        print(f"memory: {m['recording_bytes'] / 1e9:.2f} GB recording ({m['seconds_of_signal']:g} s), chunk "
              f"{m['chunk_samples']} samples: peak RSS {m['peak_rss_bytes'] / 1e6:.0f} MB, {m['elapsed_s']:.0f} s, result {m['result']}")


if __name__ == "__main__":
    main()
