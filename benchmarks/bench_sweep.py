"""Sweep benchmark: a 16-point solver sweep in this process versus a local 2-worker cluster.

Run: ``python benchmarks/bench_sweep.py [--step-deg 0.25] [--nodes 201] [--tasks 400]``.
Prints

- the serial sweep (in this process, JIT loaded beforehand) and the same sweep on a local
  dask cluster of 2 single-threaded workers (started and warmed up beforehand: each worker has
  imported aetool and loaded the cached kernels), wall-clock, and the speed-up;
- the cluster's start-up and warm-up time, and the speed-up with it included;
- the scheduler's overhead per task: N trivial tasks mapped and gathered (throughput), and
  sequential submit-and-wait round trips (latency).

Every point is a full cycle of the original model on the 1800 rpm / 40 N·m case with
``engine.rpm`` × ``oil.viscosity_Pas`` varied (4 × 4), written to a temporary OUTDIR.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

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


def _warm() -> float:
    """Import aetool and load the kernels in this process (a worker): a tiny cycle."""
    t = time.perf_counter()
    from aetool.lubrication.case import load_case
    from aetool.lubrication.simulate import simulate

    simulate(load_case(CASE), step_deg=10.0, nodes=21)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-deg", type=float, default=0.25)
    ap.add_argument("--nodes", type=int, default=201)
    ap.add_argument("--tasks", type=int, default=400, help="trivial tasks for the overhead")
    args = ap.parse_args()
    os.environ.setdefault("AETOOL_PROGRESS", "0")

    from aetool.campaign import client_for, run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "bench16.toml"
        sweep.write_text(SWEEP.format(case=CASE, step=args.step_deg, nodes=args.nodes))
        _warm()

        t = time.perf_counter()
        serial = run_sweep(sweep, Path(tmp) / "serial", show_progress=False)
        t_serial = time.perf_counter() - t
        per_point = serial.summary["seconds"]
        print(f"16 points, original model, {args.step_deg}° steps, {args.nodes} nodes")
        print(f"serial (in-process):   {t_serial:6.2f} s  ({per_point.mean():.2f} s solver per "
              f"point, {per_point.min():.2f}-{per_point.max():.2f})")

        t = time.perf_counter()
        with client_for(workers=2) as client:
            client.wait_for_workers(2)
            t_up = time.perf_counter() - t
            warm = client.run(_warm)
            t_ready = time.perf_counter() - t
            t = time.perf_counter()
            par = run_sweep(sweep, Path(tmp) / "parallel", client=client, show_progress=False)
            t_par = time.perf_counter() - t

            # scheduler overhead: many trivial tasks at once, then one at a time
            client.gather(client.map(_identity, range(20), pure=False))  # warm the path
            t = time.perf_counter()
            client.gather(client.map(_identity, range(args.tasks), pure=False))
            t_map = time.perf_counter() - t
            n_rt = 50
            t = time.perf_counter()
            for i in range(n_rt):
                client.submit(_identity, i, pure=False).result()
            t_rt = time.perf_counter() - t

        same = serial.summary.drop(columns="seconds").equals(par.summary.drop(columns="seconds"))
        print(f"2 workers (LocalCluster, 1 thread each): {t_par:6.2f} s  -> speed-up "
              f"{t_serial / t_par:.2f}x (target >= 1.7x); summaries identical: {same}")
        print(f"cluster start {t_up:.2f} s + worker warm-up (import, cached JIT) "
              f"{t_ready - t_up:.2f} s (per worker {', '.join(f'{v:.2f}' for v in warm.values())} s)"
              f"; speed-up including them {t_serial / (t_par + t_ready):.2f}x")
        print(f"scheduler overhead: {args.tasks} trivial tasks mapped+gathered in {t_map:.3f} s "
              f"= {t_map / args.tasks * 1e3:.2f} ms/task; submit-and-wait round trip "
              f"{t_rt / n_rt * 1e3:.2f} ms/task")
        print(f"load average during the run: {', '.join(f'{v:.2f}' for v in os.getloadavg())} "
              f"on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
