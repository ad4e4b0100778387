"""``aetool simulate CASE.toml -o RUN.h5``: run the ring–liner lubrication model."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from aetool.cli._common import add_json_flag, print_json


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate the ring-liner film over one engine cycle",
        description="Simulate the top ring's mixed lubrication over one cycle and write RUN.h5.",
    )
    p.add_argument("case", help="case file (TOML), e.g. simulations/qch1125_1800rpm_40Nm.toml")
    p.add_argument(
        "--model",
        default="original",
        help="original (default); improved1|improved2|all are not available yet",
    )
    p.add_argument(
        "--step-deg", type=float, default=None, help="crank step in degrees (divides 720)"
    )
    p.add_argument("--nodes", type=int, default=None, help="nodes across the ring face")
    p.add_argument(
        "--cavitation",
        choices=("jfo", "reynolds"),
        default=None,
        help="cavitation model (default from the case: jfo)",
    )
    p.add_argument("--pressure-from", metavar="STORE.h5",
                   help="cylinder pressure measured on the bench: the store's pressure channel, "
                        "cycle-averaged on the crank-angle grid (default: the case's own source)")
    p.add_argument("--id", dest="rec_id", help="recording in --pressure-from (default: the only one)")
    p.add_argument("-o", "--output", required=True, metavar="RUN.h5", help="output HDF5 file")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument(
        "--allow-nonconverged",
        action="store_true",
        help="exit 0 even if some steps did not converge (they are flagged in RUN.h5)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from aetool.lubrication.case import load_case
    from aetool.lubrication.runfile import check_target, write_run
    from aetool.lubrication.simulate import check_model, simulate

    check_model(args.model)
    case = load_case(args.case)
    check_target(args.output, args.force)  # fail before the run, not after it
    pressure, pressure_info = None, None
    if args.pressure_from:
        from aetool.lubrication.measured import pressure_from_store

        crank_deg, p_pa, info = pressure_from_store(args.pressure_from, args.rec_id)
        pressure = (crank_deg, p_pa)
        pressure_info = {"source": "store", "store": str(args.pressure_from), **info}
        print(f"aetool: cylinder pressure from {args.pressure_from} recording {info['recording']!r} "
              f"({info['cycles']} cycles, peak {info['peak_bar']:.1f} bar at {info['peak_deg']:.1f} deg)",
              file=sys.stderr)
    result = simulate(
        case,
        pressure=pressure,
        pressure_info=pressure_info,
        model=args.model,
        step_deg=args.step_deg,
        nodes=args.nodes,
        cavitation=args.cavitation,
        show_progress=True,
    )
    path = write_run(args.output, [result], force=args.force)
    summary = result.summary()
    if args.json:
        print_json({"run": str(path), "models": [summary]})
    else:
        h, f = summary["hmin_um"], summary["friction_N"]
        print(
            f"{path}: {summary['model']} {summary['steps']} steps in {summary['seconds']:.2f} s; "
            f"h_min {h['min']:.3f}-{h['max']:.3f} um (mean {h['mean']:.3f}); friction peaks "
            f"viscous {f['viscous_peak']:.1f} N, asperity {f['asperity_peak']:.1f} N at "
            f"{summary['asperity_peak_deg']:g} deg; total RMS {f['total_rms']:.1f} N"
        )
    failed = result.failed_deg
    if failed.size:
        shown = ", ".join(f"{a:g}" for a in failed[:10]) + (" ..." if failed.size > 10 else "")
        print(
            f"aetool: {failed.size} of {result.crank_deg.size} steps did not converge "
            f"(crank deg {shown}); flagged in {path}:/{result.model}/converged",
            file=sys.stderr,
        )
        if not args.allow_nonconverged:
            return 1
    return 0
