"""``aetool simulate --sweep SWEEP.toml -o OUTDIR``: the command-line side of a sweep."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from aetool.errors import InputError

# options of a single ``aetool simulate`` run that a sweep takes from its [run] table instead:
# (attribute, its default, the option's name)
_SINGLE_RUN_OPTIONS: tuple[tuple[str, Any, str], ...] = (
    ("model", "original", "--model"),
    ("step_deg", None, "--step-deg"),
    ("nodes", None, "--nodes"),
    ("strips", None, "--strips"),
    ("film", "strips", "--film"),
    ("threads", 1, "--threads"),
    ("deformation", None, "--deformation"),
    ("cavitation", None, "--cavitation"),
    ("pressure_from", None, "--pressure-from"),
    ("rec_id", None, "--id"),
    ("force", False, "--force"),
)


def add_sweep_arguments(parser: Any) -> None:
    """Add the sweep options to the ``simulate`` parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``aetool simulate`` parser.
    """
    g = parser.add_argument_group("parameter sweeps (-o is then the output directory)")
    g.add_argument(
        "--sweep",
        metavar="SWEEP.toml",
        help="run every point of a sweep file into OUTDIR/points/<point-id>.h5 and "
        "OUTDIR/summary.parquet (see README: Running a campaign on a cluster; default: none, "
        "one run of CASE.toml)",
    )
    g.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="sweep on a local dask cluster of N single-threaded worker processes "
        "(default: in this process)",
    )
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="sweep on an existing dask.distributed scheduler, e.g. tcp://host:8786 "
        "(default: none)",
    )
    g.add_argument(
        "--resume",
        action="store_true",
        help="complete an interrupted sweep in OUTDIR: verified finished points are kept",
    )


def reject_sweep_options(args: argparse.Namespace) -> None:
    """Refuse the sweep-only options on a single-case run (they would be silently ignored).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``simulate`` arguments (no ``--sweep``).

    Raises
    ------
    InputError
        ``--workers``, ``--scheduler`` or ``--resume`` given without ``--sweep``.
    """
    for attr, option in (
        ("workers", "--workers"),
        ("scheduler", "--scheduler"),
        ("resume", "--resume"),
    ):
        if getattr(args, attr, None):
            raise InputError(f"{option} applies to sweeps only; add --sweep SWEEP.toml")


def run(args: argparse.Namespace) -> int:
    """Run ``aetool simulate --sweep``; returns the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``simulate`` arguments.

    Returns
    -------
    int
        0 all points ok, 1 a point failed or did not converge (0 for non-convergence with
        ``--allow-nonconverged``), 2 bad input (raised as :class:`InputError`).
    """
    from aetool.campaign.sweep import run_sweep
    from aetool.cli._common import print_json

    if getattr(args, "case", None):
        raise InputError(
            f"simulate: give a case file or --sweep {args.sweep}, not both (the sweep names its case)"
        )
    for attr, default, option in _SINGLE_RUN_OPTIONS:
        if getattr(args, attr, default) != default:
            raise InputError(
                f"{option} cannot be combined with --sweep; set it in the [run] table of "
                f"{args.sweep}" + (" or remove OUTDIR" if attr == "force" else "")
            )
    try:
        result = run_sweep(
            args.sweep,
            args.output,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
        )
    except KeyboardInterrupt:
        from pathlib import Path

        done = len(list((Path(args.output) / "points").glob("*.h5")))
        print(
            f"aetool: interrupted; {done} finished point(s) are kept in {args.output}/points "
            "(complete the sweep with --resume)",
            file=sys.stderr,
        )
        return 130
    if args.json:
        print_json(result.to_json())
    else:
        cols = [
            "point_id",
            "model",
            *result.sweep.keys,
            "F_asperity_peak_N",
            "asperity_peak_deg",
            "friction_power_mean_W",
            "hmin_min_m",
            "status",
        ]
        print(result.summary[cols].to_string(index=False))
        print(
            f"{result.out_dir}: {len(result.sweep.points)} points ({len(result.ran)} run, "
            f"{len(result.kept)} kept from an earlier run, {len(result.failed)} failed) on "
            f"{result.scheduler} in {result.seconds:.1f} s; summary in "
            f"{result.out_dir / 'summary.parquet'}"
        )
    for pid, message in result.failed.items():
        print(f"aetool: warning: sweep point {pid} failed: {message}", file=sys.stderr)
    bad = result.nonconverged
    if bad:
        print(
            f"aetool: warning: {len(bad)} sweep point(s) have non-converged steps "
            f"({', '.join(bad[:8])}{', ...' if len(bad) > 8 else ''}); flagged in "
            "summary.parquet:status",
            file=sys.stderr,
        )
    if result.failed or (bad and not args.allow_nonconverged):
        return 1
    return 0


__all__ = ["add_sweep_arguments", "reject_sweep_options", "run"]
