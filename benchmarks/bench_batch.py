"""Batch benchmark: ingest + process of simulated recordings in this process versus 2 workers.

Run: ``python benchmarks/bench_batch.py [--recordings 8] [--cycles 48] [--repeat 3]``.
Each repeat runs, one after the other (so that a change in the machine's load hits all):

- the serial batch as shipped: ``aetool.io.ingest`` then ``process_store``, in this process,
  kernels loaded beforehand;
- the same serial batch in a child process pinned to one core (``os.sched_setaffinity``, set
  before aetool is imported, so that every thread it starts shares that core): the work of
  one single-threaded worker;
- the machine's ceiling: the batch split in two halves (longest first), each half's serial
  batch in its own child pinned to its own core, both started at once: what two workers
  could do with no scheduler, no client and no staging;
- the batch on a local dask cluster of 2 single-threaded workers (``ingest_batch`` and
  ``process_store(client=...)``; the cluster started and warmed up beforehand).

It prints each repeat, then the speed-ups of the best (and the median) runs, whether the
stores are identical, the CPU time each side used, the cluster's start-up and warm-up time
and the scheduler's overhead per task.

Three speed-ups, because the as-shipped serial run is not single-core (the source's sha256
on a second thread, the CSV parser's two threads, the signal path's stage threads): it keeps
about 1.3 cores busy, so on 2 cores no scheduler can make 2 workers more than 2 / 1.3 times
faster than it. The like-for-like figure is against the pinned serial run (each worker
does its work on one core); the ceiling says how much of that the machine allows.

The recordings are ``aetool synth`` CSV files (1 MHz AE, 60-2 wheel with ±10 % tooth
modulation and a glitch pulse per revolution, 20 rpm/s ramp) at four operating points; at
the default 48 cycles each is 135 MB of CSV, 1.1 GB in all.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _common import scheduler_overhead

ROOT = Path(__file__).resolve().parents[1]


def _identity(x: int) -> int:
    return x


def _cpu_s() -> float:
    """CPU time (user + system) this process has used [s]."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _warm(store: str, source: str | None = None) -> float:
    """Import aetool and load the kernels in this process (a worker): ingest ``source`` into
    a throw-away store (the text parser's kernels), then process one recording of ``store``
    without writing [s]. Every process of a comparison is warmed alike, so that no side pays
    a one-off kernel load (≈ 0.5 s a process) inside its timing."""
    t = time.perf_counter()
    from aetool.signal.pipeline import PipelineConfig, run
    from aetool.store import open_store

    if source is not None:
        import tempfile

        from aetool.io import ingest

        with tempfile.TemporaryDirectory() as d:
            src = Path(source)
            ingest([src], Path(d) / "warm.h5", channel_map=src.with_suffix(".channels.toml"))
    with open_store(store) as s:
        run(s.recording(s.ids[0]), PipelineConfig(), progress=False)
    return time.perf_counter() - t


def _serial_batch(inputs: list[Path], store: Path, layout: str | None) -> None:
    """The in-process batch: every input ingested, then every recording processed."""
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    maps = [p.with_suffix(".channels.toml") for p in inputs]
    ingest(inputs, store, channel_map=maps, layout=layout)
    process_store(store, progress=False)


def _pinned_child(job: str) -> int:
    """Run the serial batch pinned to one core and print its wall and CPU time as JSON.

    The affinity is set before aetool (numba, BLAS, the hash and parser threads) is
    imported, so every thread the batch starts inherits the one core. With a ``go`` file
    named, the child says ``ready`` once warmed up and waits for that file to appear, so
    that two children start their batches together.
    """
    import json

    spec = json.loads(job)
    os.sched_setaffinity(0, {spec["core"]})
    _warm(spec["warm"], spec["warm_source"])  # kernels loaded, as in the parent's serial run
    if spec["go"]:
        print("ready", flush=True)
        while not os.path.exists(spec["go"]):
            time.sleep(0.002)
    c0, t = _cpu_s(), time.perf_counter()
    _serial_batch([Path(p) for p in spec["inputs"]], Path(spec["store"]), spec["layout"])
    print(json.dumps({"wall_s": time.perf_counter() - t, "cpu_s": _cpu_s() - c0}), flush=True)
    return 0


def _pinned_children(
    parts: list[list[Path]], stores: list[Path], warm: Path, layout: str | None, go: Path | None
) -> list[tuple[float, float]]:
    """Wall and CPU time [s] of each part's serial batch, each in a child process pinned to a
    core of its own; with ``go``, the children are warmed up first and started together."""
    import json
    import subprocess

    cores = sorted(os.sched_getaffinity(0))
    children = []
    for k, (part, store) in enumerate(zip(parts, stores, strict=True)):
        job = {
            "inputs": [str(p) for p in part],
            "store": str(store),
            "warm": str(warm),
            "warm_source": str(part[0]),
            "layout": layout,
            "core": cores[k % len(cores)],
            "go": None if go is None else str(go),
        }
        children.append(
            subprocess.Popen(
                [sys.executable, __file__, "--pinned-child", json.dumps(job)],
                stdout=subprocess.PIPE,
                text=True,
                env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
            )
        )
    if go is not None:
        for child in children:
            if child.stdout is None or child.stdout.readline().strip() != "ready":
                raise RuntimeError(f"pinned serial batch failed to warm up (exit {child.wait()})")
        go.touch()
    figures = []
    for child in children:
        out, _ = child.communicate()
        if child.returncode != 0:
            raise RuntimeError(f"pinned serial batch failed (exit {child.returncode})")
        f = json.loads(out.strip().splitlines()[-1])
        figures.append((f["wall_s"], f["cpu_s"]))
    if go is not None:
        go.unlink()
    return figures


def _halves(inputs: list[Path]) -> list[list[Path]]:
    """The inputs in two parts of about equal bytes: longest first, each to the lighter part."""
    parts: list[list[Path]] = [[], []]
    size = [0, 0]
    for p in sorted(inputs, key=lambda p: -p.stat().st_size):
        k = size.index(min(size))
        parts[k].append(p)
        size[k] += p.stat().st_size
    return parts


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--recordings", type=int, default=8)
    ap.add_argument("--cycles", type=int, default=48)
    ap.add_argument("--repeat", type=int, default=3, help="alternated serial/parallel runs")
    ap.add_argument("--tasks", type=int, default=400, help="trivial tasks for the overhead")
    ap.add_argument(
        "--layout",
        choices=("single-file", "linked"),
        default=None,
        help="layout of the stores written (default: a new store's default)",
    )
    ap.add_argument("--pinned-child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("AETOOL_PROGRESS", "0")
    if args.pinned_child is not None:
        return _pinned_child(args.pinned_child)
    sys.path.insert(0, str(ROOT / "tests" / "campaign"))

    from batch_support import make_recordings, same_stores

    from aetool.campaign import client_for
    from aetool.campaign.batch import ingest_batch
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    print(
        f"{args.recordings} recordings of {args.cycles} cycles at 1 MHz, layout "
        f"{args.layout or 'default'}; load average before: "
        f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        # the impaired recordings the cluster tests use (tooth modulation, glitches, a ramp)
        inputs = make_recordings(root, args.recordings, args.cycles)
        maps = [p.with_suffix(".channels.toml") for p in inputs]
        mb = sum(p.stat().st_size for p in inputs) / 1e6
        print(f"inputs: {mb:.1f} MB of CSV")
        warm = root / "warm.h5"
        ingest(inputs[:1], warm, channel_map=maps[:1])
        _warm(str(warm))

        t = time.perf_counter()
        with client_for(workers=2) as client:
            client.wait_for_workers(2)
            t_up = time.perf_counter() - t
            client.run(_warm, str(warm), str(inputs[0]))
            t_ready = time.perf_counter() - t

            serial_s, par_s, serial_cpu, worker_cpu, client_cpu = [], [], [], [], []
            pinned_s, pinned_cpu, ceiling_s = [], [], []
            halves = _halves(inputs)
            same = True
            for i in range(args.repeat):
                s_store, p_store = root / f"serial{i}.h5", root / f"par{i}.h5"
                c0, t = _cpu_s(), time.perf_counter()
                _serial_batch(inputs, s_store, args.layout)
                serial_s.append(time.perf_counter() - t)
                serial_cpu.append(_cpu_s() - c0)

                ((one_s, one_cpu),) = _pinned_children(
                    [inputs], [root / f"one{i}.h5"], warm, args.layout, None
                )
                pinned_s.append(one_s)
                pinned_cpu.append(one_cpu)
                same &= same_stores(s_store, root / f"one{i}.h5") is None
                halves_run = _pinned_children(
                    halves,
                    [root / f"half{i}a.h5", root / f"half{i}b.h5"],
                    warm,
                    args.layout,
                    root / "go",
                )
                ceiling_s.append(max(w for w, _ in halves_run))

                before = client.run(_cpu_s)
                c0, t = _cpu_s(), time.perf_counter()
                ingest_batch(
                    inputs,
                    p_store,
                    channel_map=maps,
                    client=client,
                    show_progress=False,
                    layout=args.layout,
                )
                process_store(p_store, progress=False, client=client)
                par_s.append(time.perf_counter() - t)
                client_cpu.append(_cpu_s() - c0)
                after = client.run(_cpu_s)
                worker_cpu.append([after[w] - before[w] for w in sorted(before)])
                same &= same_stores(s_store, p_store) is None
                print(
                    f"run {i + 1}: serial {serial_s[-1]:6.2f} s (CPU {serial_cpu[-1]:.2f} s), "
                    f"serial on one core {pinned_s[-1]:6.2f} s (CPU {pinned_cpu[-1]:.2f} s), "
                    f"halves on two cores {ceiling_s[-1]:6.2f} s, "
                    f"2 workers {par_s[-1]:6.2f} s (CPU workers "
                    f"{', '.join(f'{c:.2f}' for c in worker_cpu[-1])} s, client "
                    f"{client_cpu[-1]:.2f} s) -> {serial_s[-1] / par_s[-1]:.2f}x, "
                    f"{pinned_s[-1] / par_s[-1]:.2f}x on one core; "
                    f"load {os.getloadavg()[0]:.2f}"
                )

            overhead = scheduler_overhead(client, _identity, args.tasks)

    def ratios(base: list[float], runs: list[float]) -> str:
        best = min(base) / min(runs)
        median = statistics.median(base) / statistics.median(runs)
        return f"{best:.2f}x (medians: {median:.2f}x)"

    cpu_limit = min(
        s / (max(w) + c) for s, w, c in zip(serial_cpu, worker_cpu, client_cpu, strict=True)
    )
    # the in-process run is not one thread: the hash thread of the ingest, the text parser's
    # and the signal path's stage threads; this is how many cores it kept busy on average
    cores = [c / s for c, s in zip(serial_cpu, serial_s, strict=True)]
    print(
        f"best serial {min(serial_s):.2f} s, best 2 workers {min(par_s):.2f} s -> speed-up "
        f"{ratios(serial_s, par_s)} (target >= 1.7x); stores identical: {same}"
    )
    print(
        f"  the serial run kept {min(cores):.2f}-{max(cores):.2f} cores busy (its CPU / wall), "
        f"so 2 workers on 2 cores can be at most about {2 / max(cores):.2f}x faster than the "
        "same run (best and best above may come from different runs)"
    )
    print(
        f"like-for-like: against the serial run pinned to one core (best {min(pinned_s):.2f} s) "
        f"-> {ratios(pinned_s, par_s)} (target >= 1.7x)"
    )
    print(
        f"the machine's ceiling: the two halves pinned to a core each (best "
        f"{min(ceiling_s):.2f} s) -> {ratios(pinned_s, ceiling_s)} against one core; "
        f"2 workers reach {min(ceiling_s) / min(par_s):.0%} of the ceiling's speed"
    )
    print(
        "speed-up the CPU time allows (serial CPU / (busiest worker CPU + client CPU)): "
        f"{cpu_limit:.2f}x"
    )
    print(
        f"cluster start {t_up:.2f} s + worker warm-up (import, cached JIT) "
        f"{t_ready - t_up:.2f} s; speed-up including them "
        f"{min(serial_s) / (min(par_s) + t_ready):.2f}x"
    )
    print(overhead)
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
