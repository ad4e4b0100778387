"""``aetool process STORE.h5``: crank angle, filtering, angle-domain products and events.

Writes ``/recordings/<id>/processed/`` (one atomic store transaction for all recordings) and,
with ``--json``, prints ``{"recordings": [{"id", "rpm_mean", "cycles", "events": [...]}]}``.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from aetool.cli._common import add_json_flag, print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "process", help="crank angle, high-pass, denoise, angle-domain AE and events",
        description="Process the recordings of a store: crank angle from the encoder, high-pass and "
                    "wavelet denoising of the AE, RMS per crank-angle bin, STFT versus crank angle and AE "
                    "events in crank-angle windows. Results go to /recordings/<id>/processed.",
    )
    p.add_argument("store", metavar="STORE.h5")
    p.add_argument("--id", dest="rec_id", help="recording to process (default: every recording)")
    p.add_argument("--config", metavar="PIPELINE.toml", help="pipeline settings (acquisition_formats/pipeline.toml)")
    p.add_argument("--window", nargs=2, type=float, action="append", metavar=("LO", "HI"),
                   help="crank-angle window in degrees (repeatable; default 350 370 and 375 385)")
    add_json_flag(p)
    p.set_defaults(run=run)


def _print_text(records: list[dict]) -> None:
    for rec in records:
        print(f"{rec['id']}: {rec['cycles']} cycles at {rec['rpm_mean']:.1f} rpm ({rec['crank_source']})")
        for ev in rec["events"]:
            lo, hi = ev["window_deg"]
            if ev["detected"]:
                ci = ev["peak_ci_deg"]
                print(f"  [{lo:g}, {hi:g}]°: peak {ev['peak_deg']:.2f}° (95 % CI {ci[0]:.2f}–{ci[1]:.2f}°), "
                      f"amplitude {ev['amplitude']:.4g}, prominence {ev['prominence']:.4g}, SNR {ev['snr_db']:.1f} dB")
            else:
                snr = "n/a" if ev["snr_db"] is None else f"{ev['snr_db']:.1f} dB"
                print(f"  [{lo:g}, {hi:g}]°: no event (SNR {snr})")


def run(args: argparse.Namespace) -> int:
    from aetool.errors import InputError
    from aetool.signal.pipeline import load_config
    from aetool.signal.pipeline import run as run_pipeline
    from aetool.store import open_store, transaction, write_tree

    config = load_config(args.config).with_windows(args.window)
    results = []
    with open_store(args.store) as store:
        ids = [args.rec_id] if args.rec_id else store.ids
        for rec_id in ids:
            recording = store.recording(rec_id)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    result = run_pipeline(recording, config, progress=True)
                except InputError as exc:
                    if f"'{rec_id}'" in str(exc):
                        raise
                    # name the recording: a store holds many, and nothing is written on error
                    raise InputError(f"{args.store}: recording {rec_id!r}: {exc}") from None
            for w in caught:
                print(f"aetool: warning: {rec_id}: {w.message}", file=sys.stderr)
            results.append(result)
    with transaction(args.store) as f:
        for result in results:
            group = f["recordings"][result.recording_id]
            write_tree(group, "processed", result.to_tree())
    records = [r.summary() for r in results]
    if args.json:
        print_json({"recordings": records})
    else:
        _print_text(records)
    return 0
