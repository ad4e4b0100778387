"""``aetool validate STORE RUN.h5...``: predicted friction events against the measured AE.

Scores each (recording, run) pair — runs matched to recordings by operating point — and checks
the load trend across points. Exit 0 when every pair scores ≥ ``--fail-under`` (or when no
threshold is given), 1 when a pair scores below it, 2 on bad input (nothing written).
"""

from __future__ import annotations

import argparse
from typing import Any

from aetool.campaign.options import add_cluster_arguments
from aetool.cli._common import add_json_flag, print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool validate`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "validate",
        help="score predicted friction events against measured AE",
        description="Compare the AE of processed recordings with the asperity friction of model runs "
        "(RUN.h5 from aetool simulate) in crank-angle windows: peak angles and their offset, "
        "event presence, shape and prominence, combined into a score in [0, 1].",
    )
    add_pairing_args(p)
    p.add_argument(
        "--margin",
        type=float,
        default=None,
        metavar="DEG",
        help="margin each side of a window for the shape and the nearest model peak, deg "
        "(default 20)",
    )
    p.add_argument(
        "--fail-under",
        type=float,
        default=None,
        metavar="S",
        help="exit 1 when a pair's score is below S, 0–1 (default: none, exit 0 whatever the "
        "score; 'passed' then uses 0.5)",
    )
    p.add_argument(
        "--report",
        metavar="DIR",
        help="also write the HTML report to DIR/index.html (default: no report)",
    )
    add_force_arg(p)
    add_cluster_arguments(p, "score each (recording, run) pair in its own task")
    add_json_flag(p)
    p.set_defaults(run=run)


def add_pairing_args(p: Any) -> None:
    """Add the arguments ``validate`` and ``report`` share: the store, the runs, what to pair.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("store", metavar="STORE.h5", help="store with processed recordings (read only)")
    p.add_argument(
        "runs",
        nargs="+",
        metavar="RUN.h5",
        help="run file(s) from aetool simulate, or folder(s) of run files",
    )
    p.add_argument(
        "--id", dest="rec_id", help="recording to compare (default: matched by operating point)"
    )
    p.add_argument(
        "--model",
        help="model group in RUN.h5: original, improved1 or improved2 (default improved2 if "
        "present, else original)",
    )
    p.add_argument(
        "--window",
        nargs=2,
        type=float,
        action="append",
        metavar=("LO", "HI"),
        help="event window, crank deg 0–720 (repeatable; default 375 385)",
    )


def add_force_arg(p: Any) -> None:
    """Add ``--force`` (other operating points; replace an existing report).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument(
        "--force",
        action="store_true",
        help="compare runs and recordings at different operating points; replace an existing report",
    )


def _print_text(payload: dict) -> None:
    for pair in payload["pairs"]:
        rec, run = pair["recording"], pair["run"]
        verdict = f"{'≥' if pair['passed'] else 'below'} {pair['fail_under']:g}"
        print(
            f"{rec['id']} vs {run['path']} ({run['model']}): score {pair['score']:.3f} ({verdict})"
        )
        for w in pair["windows"]:
            lo, hi = w["window_deg"]
            meas = "no event" if not w["present"] else f"AE peak {w['measured_peak_deg']:.2f}°"
            off = "" if w["offset_deg"] is None else f", offset {w['offset_deg']:+.2f}°"
            print(
                f"  [{lo:g}, {hi:g}]°: {meas}, model peak {w['predicted_peak_deg']:.2f}°{off}, "
                f"shape r {w['shape_r']:.2f}, score {w['score']:.3f}"
            )
    trend = payload["trend"]
    if trend["agrees"] is not None:
        print(
            f"load trend (higher load, larger peak): {'agrees' if trend['agrees'] else 'does not agree'}"
        )
    if payload.get("report"):
        print(f"report: {payload['report']}")


def run(args: argparse.Namespace) -> int:
    """Score every (recording, run) pair and print the scores (and write the report).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool validate``.

    Returns
    -------
    int
        1 when ``--fail-under`` is given and a pair scores below it, else 0; bad input raises
        :class:`aetool.errors.InputError` (exit 2, nothing written).
    """
    from aetool.validate.compare import DEFAULT_FAIL_UNDER, DEFAULT_MARGIN_DEG, check_windows
    from aetool.validate.pairing import run_paths, validate_pairs
    from aetool.validate.report import check_report_dir, write_report

    windows = check_windows(args.window)
    threshold = DEFAULT_FAIL_UNDER if args.fail_under is None else args.fail_under
    if args.report:
        check_report_dir(args.report, args.force)
    margin_deg = DEFAULT_MARGIN_DEG if args.margin is None else args.margin
    workers, scheduler = args.workers, args.scheduler
    options = dict(
        rec_id=args.rec_id,
        model=args.model,
        windows=windows,
        margin_deg=margin_deg,
        fail_under=threshold,
        force=args.force,
    )
    if scheduler is not None or (workers or 1) > 1:
        from aetool.campaign.batch import validate_batch

        result = validate_batch(
            args.store, run_paths(args.runs), **options, workers=workers, scheduler=scheduler
        )
    else:
        result = validate_pairs(args.store, run_paths(args.runs), **options)
    payload = result.to_json()
    if args.report:
        payload["report"] = str(write_report(result, args.report, force=args.force))
    if args.json:
        print_json(payload)
    else:
        _print_text(payload)
    return 1 if args.fail_under is not None and not result.passed else 0
