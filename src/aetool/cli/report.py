"""``aetool report STORE RUN.h5... --out DIR``: the validation report as one HTML page.

The same comparison as ``aetool validate`` (default windows), written to ``DIR/index.html``
with the figures inlined; prints where it is.
"""

from __future__ import annotations

import argparse

from aetool.cli._common import add_json_flag, print_json
from aetool.cli.validate import add_force_arg, add_pairing_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool report`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "report",
        help="write the validation report (one HTML page)",
        description="Validate processed recordings against model runs and write a self-contained HTML "
        "report (figures inlined) to DIR/index.html.",
    )
    add_pairing_args(p)
    p.add_argument(
        "--out", required=True, metavar="DIR", help="report folder (created; DIR/index.html)"
    )
    add_force_arg(p)
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Validate the pairs and write the HTML report.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool report``.

    Returns
    -------
    int
        0 whatever the score (``aetool validate --fail-under`` is the check); bad input
        raises :class:`aetool.errors.InputError` (exit 2, nothing written).
    """
    from aetool.validate.compare import check_windows
    from aetool.validate.pairing import run_paths, validate_pairs
    from aetool.validate.report import check_report_dir, write_report

    windows = check_windows(args.window)
    check_report_dir(args.out, args.force)
    result = validate_pairs(
        args.store,
        run_paths(args.runs),
        rec_id=args.rec_id,
        model=args.model,
        windows=windows,
        force=args.force,
    )
    path = write_report(result, args.out, force=args.force)
    if args.json:
        print_json(
            {
                "report": str(path),
                "score": result.score,
                "passed": result.passed,
                "pairs": [
                    {"recording": p.measured.recording_id, "run": str(p.run.path), "score": p.score}
                    for p in result.pairs
                ],
            }
        )
    else:
        print(f"report: {path} (score {result.score:.3f})")
    return 0
