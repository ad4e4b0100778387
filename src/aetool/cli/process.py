"""``aetool process STORE.h5``: crank angle, filtering, angle-domain products and events.

Writes ``/recordings/<id>/processed/`` (one atomic store transaction for all recordings) and,
with ``--json``, prints ``{"recordings": [{"id", "rpm_mean", "cycles", "events": [...],
"revolution_rpm": [...], "combustion": {...}}]}``. A recording without AE gets the crank
angle, speed, pressure per cycle and the combustion metrics; its AE products are skipped
(``"skipped"`` says why). ``--print-default-config`` prints the shipped pipeline template
(``aetool/data/pipeline.toml``) instead, to copy and edit.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from aetool.campaign.options import add_cluster_arguments
from aetool.cli._common import add_json_flag, print_json
from aetool.cli.ingest import add_wait_flag
from aetool.errors import InputError
from aetool.store import DEFAULT_WAIT_S


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool process`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "process",
        help="crank angle, high-pass, denoise, angle-domain AE and events",
        description="Process the recordings of a store: crank angle from the encoder, high-pass and "
        "wavelet denoising of the AE, RMS per crank-angle bin, STFT versus crank angle and AE "
        "events in crank-angle windows. Results go to /recordings/<id>/processed.",
    )
    p.add_argument(
        "store", metavar="STORE.h5", nargs="?", help="the store (written in place, atomically)"
    )
    p.add_argument("--id", dest="rec_id", help="recording to process (default: every recording)")
    p.add_argument(
        "--config",
        metavar="PIPELINE.toml",
        help="pipeline settings; keys left out keep their defaults (default: the "
        "built-in settings, which --print-default-config prints)",
    )
    p.add_argument(
        "--print-default-config",
        action="store_true",
        help="print the pipeline template (every key, its default and unit) and exit; "
        "no STORE.h5 needed",
    )
    p.add_argument(
        "--window",
        nargs=2,
        type=float,
        action="append",
        metavar=("LO", "HI"),
        help="crank-angle window, deg 0-720 (repeatable; replaces the config's "
        "[events] windows; default 350 370 and 375 385)",
    )
    add_wait_flag(p, DEFAULT_WAIT_S)
    add_cluster_arguments(
        p, "process each recording in its own task (this process writes the products)"
    )
    from aetool.signal.pipeline import DEFAULT_BLOCK_S

    p.add_argument(
        "--block-s",
        type=float,
        default=DEFAULT_BLOCK_S,
        metavar="SECONDS",
        help="with --workers/--scheduler: a recording with more than SECONDS of AE signal is "
        "processed in time blocks of about SECONDS, one task each, with the same results as "
        f"in one task (default {DEFAULT_BLOCK_S:g} s; at least two chunk_samples per block)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def _print_text(records: list[dict]) -> None:
    for rec in records:
        print(
            f"{rec['id']}: {rec['cycles']} cycles at {rec['rpm_mean']:.1f} rpm ({rec['crank_source']})"
        )
        for line in rec.get("skipped", []):
            print(f"  {line}")
        revs = rec.get("revolution_rpm", [])
        if revs:
            print(
                "  speed per revolution [rpm]: "
                + " ".join(f"{x:.1f}" for x in revs[:12])
                + (" ..." if len(revs) > 12 else "")
            )
        c = rec.get("combustion")
        if c:

            def f(x: float | None, fmt: str) -> str:
                return "n/a" if x is None else format(x, fmt)

            print(
                f"  IMEP net {f(c['imep_net_bar'], '.3f')} bar, gross {f(c['imep_gross_bar'], '.3f')} bar, "
                f"COV {f(c['cov_imep_percent'], '.2f')} %; p_max {f(c['p_max_bar'], '.1f')} bar at "
                f"{f(c['p_max_deg'], '.1f')}°; CA10/50/90 {f(c['ca10_deg'], '.1f')}/{f(c['ca50_deg'], '.1f')}/"
                f"{f(c['ca90_deg'], '.1f')}°; {c['heat_release_model']}"
            )
        for ev in rec["events"]:
            lo, hi = ev["window_deg"]
            if ev["detected"]:
                ci = ev["peak_ci_deg"]
                print(
                    f"  [{lo:g}, {hi:g}]°: peak {ev['peak_deg']:.2f}° (95 % CI {ci[0]:.2f}–{ci[1]:.2f}°), "
                    f"amplitude {ev['amplitude']:.4g}, prominence {ev['prominence']:.4g}, SNR {ev['snr_db']:.1f} dB"
                )
            else:
                snr = "n/a" if ev["snr_db"] is None else f"{ev['snr_db']:.1f} dB"
                print(f"  [{lo:g}, {hi:g}]°: no event (SNR {snr})")


def run(args: argparse.Namespace) -> int:
    """Process the store's recordings, or print the pipeline template.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool process``.

    Returns
    -------
    int
        0 (bad input raises :class:`aetool.errors.InputError`, exit 2).
    """
    if args.print_default_config:
        from aetool.resources import pipeline_template, pipeline_template_path

        if args.json:
            print_json({"path": str(pipeline_template_path()), "toml": pipeline_template()})
        else:
            sys.stdout.write(pipeline_template())
        return 0
    if args.store is None:
        raise InputError("process: give STORE.h5 (or --print-default-config for the template)")

    from aetool.signal.pipeline import load_config, process_store

    config = load_config(args.config)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = process_store(
            args.store,
            [args.rec_id] if args.rec_id else None,
            config,
            progress=True,
            windows=args.window,
            wait_s=args.wait,
            workers=args.workers,
            scheduler=args.scheduler,
            block_s=args.block_s,
        )
    for w in caught:
        print(f"aetool: warning: {w.message}", file=sys.stderr)
    records = [r.summary() for r in results]
    if args.json:
        print_json({"recordings": records})
    else:
        _print_text(records)
    return 0
