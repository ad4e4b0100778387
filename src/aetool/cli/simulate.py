"""``aetool simulate CASE.toml -o RUN.h5``: run the ring–liner lubrication model.

Writes one group per model into RUN.h5 (``docs/files.md``, "RUN.h5") and, with ``--json``,
prints ``{"run", "models": [{"model", "seconds", "steps", "hmin_um", "friction_N",
"asperity_peak_deg", ...}]}``. Steps that do not converge are flagged in the file and give
exit 1 unless ``--allow-nonconverged``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from aetool.cli._common import add_json_flag, print_json
from aetool.errors import InputError


def add_parser(subparsers: Any) -> None:
    """Register ``aetool simulate`` and its options.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = subparsers.add_parser(
        "simulate",
        help="simulate the ring-liner film over one engine cycle",
        description="Simulate the top ring's mixed lubrication over one 720° cycle (average "
        "Reynolds equation with flow factors, Greenwood-Tripp asperity contact, mass-conserving "
        "cavitation) and write h_min, the friction forces and the case to RUN.h5.",
    )
    p.add_argument(
        "case",
        metavar="CASE.toml",
        nargs="?",
        help="case file: engine, ring, oil, surfaces, operating point, numerics "
        "(e.g. simulations/qch1125_1800rpm_40Nm.toml); omitted with --sweep",
    )
    p.add_argument(
        "--model",
        default="original",
        choices=("original", "improved1", "improved2", "all"),
        help="original: rigid liner; improved1: the liner's dynamic deformation in the film; "
        "improved2: deformation and locally computed stress factors; all: the three in one "
        "RUN.h5 (default original)",
    )
    p.add_argument(
        "--step-deg",
        type=float,
        default=None,
        metavar="DEG",
        help="crank step, deg; must divide 720 (default: the case's [numerics] step_deg, 0.5 "
        "in the bundled cases; the improved models refine it to 12 steps per period of the "
        "highest liner mode, 0.25 at 1800 rpm, and refuse a coarser --step-deg)",
    )
    p.add_argument(
        "--nodes",
        type=int,
        default=None,
        metavar="N",
        help="grid nodes across the ring face (axial, over its height B; 11-100001; default: "
        "the case's [numerics] nodes, 201 in the bundled cases)",
    )
    p.add_argument(
        "--strips",
        type=int,
        default=None,
        metavar="N",
        help="improved models: circumferential strips around the bore, even (default: the "
        "case's [liner_dynamics] strips, 64 in the bundled cases)",
    )
    p.add_argument(
        "--film",
        choices=("strips", "2d"),
        default="strips",
        help="improved models: independent axial strips sharing one radial force balance "
        "(fast) or the full 2D average Reynolds equation (the reference) (default strips)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        metavar="N",
        help="improved models: threads solving the strips in parallel; 0 = all cores; faster "
        "only on an otherwise idle machine, see benchmarks/README.md (default 1)",
    )
    p.add_argument(
        "--deformation",
        metavar="FE_FILE",
        help="improved models: an FE deformation export (ANSYS text folder, VTK/XDMF, CSV or "
        "HDF5; acquisition_formats/fe_deformation.md) instead of the modal liner model "
        "(default: the modal model of the case's [liner_dynamics])",
    )
    p.add_argument(
        "--cavitation",
        choices=("jfo", "reynolds"),
        default=None,
        help="jfo: mass-conserving (Jakobsson-Floberg-Olsson); reynolds: Swift-Stieber, for "
        "comparison (default: the case's [numerics] cavitation, jfo in the bundled cases)",
    )
    p.add_argument(
        "--pressure-from",
        metavar="STORE.h5",
        help="cylinder pressure measured on the bench: the store's pressure channel, "
        "cycle-averaged on the crank-angle grid (default: the case's [pressure] "
        "source)",
    )
    p.add_argument(
        "--id",
        dest="rec_id",
        help="recording in --pressure-from (default: the store's only recording)",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="RUN.h5",
        help="run file to write (HDF5, atomically)",
    )
    p.add_argument(
        "--force", action="store_true", help="replace an existing run file (never a store)"
    )
    p.add_argument(
        "--allow-nonconverged",
        action="store_true",
        help="exit 0 even if some steps did not converge (they are flagged in RUN.h5)",
    )
    from aetool.campaign.command import add_sweep_arguments

    add_sweep_arguments(p)
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the chosen model(s) over one cycle and write RUN.h5.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool simulate``.

    Returns
    -------
    int
        0 when every step converged (or ``--allow-nonconverged``), 1 when some did not (they
        are flagged in RUN.h5); bad input raises :class:`aetool.errors.InputError` (exit 2).
    """
    from aetool.campaign import command

    if args.sweep:
        return command.run(args)
    command.reject_sweep_options(args)
    if args.case is None:
        raise InputError("simulate: a case file (or --sweep SWEEP.toml) is required")
    from aetool.lubrication.case import load_case
    from aetool.lubrication.comparison import ModelComparison
    from aetool.lubrication.runfile import check_target, write_run
    from aetool.lubrication.simulate import simulate

    case = load_case(args.case)
    check_target(args.output, args.force)  # fail before the run, not after it
    pressure, pressure_info = None, None
    if args.pressure_from:
        from aetool.lubrication.measured import pressure_from_store

        crank_deg, p_pa, info = pressure_from_store(args.pressure_from, args.rec_id)
        pressure = (crank_deg, p_pa)
        pressure_info = {"source": "store", "store": str(args.pressure_from), **info}
        print(
            f"aetool: cylinder pressure from {args.pressure_from} recording {info['recording']!r} "
            f"({info['cycles']} cycles, peak {info['peak_bar']:.1f} bar at {info['peak_deg']:.1f} deg)",
            file=sys.stderr,
        )
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(
            case,
            pressure=pressure,
            pressure_info=pressure_info,
            model=args.model,
            step_deg=args.step_deg,
            nodes=args.nodes,
            cavitation=args.cavitation,
            show_progress=True,
            strips=args.strips,
            film=args.film,
            deformation=args.deformation,
            threads=args.threads,
        )
    results = list(result) if isinstance(result, ModelComparison) else [result]
    for r in results:
        if r.settings.get("step_note"):
            print(f"aetool: {r.settings['step_note']}", file=sys.stderr)
            break
    path = write_run(args.output, results, force=args.force)
    summaries = [r.summary() for r in results]
    if args.json:
        print_json({"run": str(path), "models": summaries})
    else:
        for summary in summaries:
            h, f = summary["hmin_um"], summary["friction_N"]
            print(
                f"{path}: {summary['model']} {summary['steps']} steps in "
                f"{summary['seconds']:.2f} s; h_min {h['min']:.3f}-{h['max']:.3f} um (mean "
                f"{h['mean']:.3f}); friction peaks viscous {f['viscous_peak']:.1f} N, asperity "
                f"{f['asperity_peak']:.1f} N at {summary['asperity_peak_deg']:g} deg; total RMS "
                f"{f['total_rms']:.1f} N"
            )
    failed = False
    for w in caught:
        if issubclass(w.category, RuntimeWarning):
            print(
                f"aetool: warning: {w.message}; flagged in {path}:/<model>/converged",
                file=sys.stderr,
            )
            failed = True
        else:
            print(f"aetool: warning: {w.message}", file=sys.stderr)
    if failed and not args.allow_nonconverged:
        return 1
    return 0
