"""Sweep benchmark: a 16-point solver sweep in this process versus a local 2-worker cluster.

Run: ``python benchmarks/bench_sweep.py [--step-deg 0.25] [--nodes 201] [--repeat 2]``.
Prints

- the serial sweep (in this process, JIT loaded beforehand) and the same sweep on a local
  dask cluster of 2 single-threaded workers (started and warmed up beforehand: each worker has
  imported aetool and loaded the cached kernels), wall-clock, alternated ``--repeat`` times so
  that a change in the machine's load hits both, and the speed-up of the best runs;
- the CPU time each side used (this process; each worker) and the speed-up that CPU time
  allows, serial CPU / busiest worker's CPU: what an otherwise idle machine would show, less
  the scheduling overhead;
- the cluster's start-up and warm-up time, and the speed-up with it included;
- the scheduler's overhead per task: N trivial tasks mapped and gathered (throughput), and
  sequential submit-and-wait round trips (latency).

Every point is a full cycle of the original model on the 1800 rpm / 40 N·m case with
``engine.rpm`` × ``oil.viscosity_Pas`` varied (4 × 4), written to a temporary OUTDIR.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from _common import scheduler_overhead

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "simulations" / "qch1125_1800rpm_40Nm.toml"

SWEEP = """\
[sweep]
case = "{case}"
name = "bench16"

[run]
model = "original"
step_deg = {step}
nodes = {nodes}

[parameters]
engine.rpm = [1000, 1400, 1800, 2200]
"oil.viscosity_Pas" = {{start = 0.06, stop = 0.12, num = 4}}
"""


def _identity(x: int) -> int:
    return x


def _cpu_s() -> float:
    """CPU time (user + system) this process has used [s]."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _warm() -> float:
    """Import aetool and load the kernels in this process (a worker): a tiny cycle [s]."""
    t = time.perf_counter()
    from aetool.lubrication.case import load_case
    from aetool.lubrication.simulate import simulate

    simulate(load_case(CASE), step_deg=10.0, nodes=21)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--step-deg", type=float, default=0.25)
    ap.add_argument("--nodes", type=int, default=201)
    ap.add_argument("--repeat", type=int, default=2, help="alternated serial/parallel runs")
    ap.add_argument("--tasks", type=int, default=400, help="trivial tasks for the overhead")
    args = ap.parse_args()
    os.environ.setdefault("AETOOL_PROGRESS", "0")

    from aetool.campaign import client_for, run_sweep

    print(
        f"16 points, original model, {args.step_deg}° steps, {args.nodes} nodes; "
        f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "bench16.toml"
        sweep.write_text(SWEEP.format(case=CASE, step=args.step_deg, nodes=args.nodes))
        _warm()
        t = time.perf_counter()
        with client_for(workers=2) as client:
            client.wait_for_workers(2)
            t_up = time.perf_counter() - t
            client.run(_warm)
            t_ready = time.perf_counter() - t

            serial_s, par_s, serial_cpu, worker_cpu = [], [], [], []
            same = True
            for i in range(args.repeat):
                c0, t = _cpu_s(), time.perf_counter()
                serial = run_sweep(sweep, Path(tmp) / f"serial{i}", show_progress=False)
                serial_s.append(time.perf_counter() - t)
                serial_cpu.append(_cpu_s() - c0)

                before = client.run(_cpu_s)
                t = time.perf_counter()
                par = run_sweep(sweep, Path(tmp) / f"par{i}", client=client, show_progress=False)
                par_s.append(time.perf_counter() - t)
                after = client.run(_cpu_s)
                worker_cpu.append([after[w] - before[w] for w in sorted(before)])
                same &= serial.summary.drop(columns="seconds").equals(
                    par.summary.drop(columns="seconds")
                )
                print(
                    f"run {i + 1}: serial {serial_s[-1]:6.2f} s (CPU {serial_cpu[-1]:.2f} s), "
                    f"2 workers {par_s[-1]:6.2f} s (CPU "
                    f"{', '.join(f'{c:.2f}' for c in worker_cpu[-1])} s) -> "
                    f"{serial_s[-1] / par_s[-1]:.2f}x; load {os.getloadavg()[0]:.2f}"
                )

            overhead = scheduler_overhead(client, _identity, args.tasks)

    best_serial, best_par = min(serial_s), min(par_s)
    cpu_limit = min(s / max(w) for s, w in zip(serial_cpu, worker_cpu, strict=True))
    print(
        f"best serial {best_serial:.2f} s, best 2 workers {best_par:.2f} s -> speed-up "
        f"{best_serial / best_par:.2f}x (target >= 1.7x); summaries identical: {same}"
    )
    print(f"speed-up the CPU time allows (serial CPU / busiest worker CPU): {cpu_limit:.2f}x")
    print(
        f"cluster start {t_up:.2f} s + worker warm-up (import, cached JIT) "
        f"{t_ready - t_up:.2f} s; speed-up including them {best_serial / (best_par + t_ready):.2f}x"
    )
    print(overhead)
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
