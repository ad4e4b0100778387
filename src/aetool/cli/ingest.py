"""``aetool ingest INPUT... -o STORE.h5``: acquisition files into the HDF5 store."""

from __future__ import annotations

import argparse
import math
import sys
import warnings

from aetool.campaign.options import add_cluster_arguments
from aetool.cli._common import add_json_flag, print_json
from aetool.store import (
    COMPRESSIONS,
    DEFAULT_COMPRESSION,
    DEFAULT_WAIT_S,
    LAYOUTS,
    NEW_STORE_LAYOUT,
)


def add_wait_flag(parser: argparse.ArgumentParser, default_s: float) -> None:
    """Add ``--wait SECONDS``: how long a writer waits for another writer's lock on the store.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    default_s : float
        Default wait [s], shown in the help.
    """

    def seconds(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
        if not (math.isfinite(value) and value >= 0):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number of seconds >= 0")
        return value

    parser.add_argument(
        "--wait",
        type=seconds,
        default=default_s,
        metavar="SECONDS",
        help=f"wait this long for another writer's lock on the store (default {default_s:g} s)",
    )


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool ingest`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "ingest",
        help="ingest acquisition files into an HDF5 store",
        description="Ingest acquisition files into an HDF5 store (atomically: all or nothing).",
    )
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="acquisition files: CSV/text, raw binary (+ descriptor), WAV, MATLAB .mat, "
        "TDMS, MDF4, Vallen .pridb/.tradb",
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="STORE.h5", help="the store (created if absent)"
    )
    p.add_argument(
        "--format",
        metavar="NAME",
        help="csv, binary, wav, mat, tdms, mdf or vallen, or a plugin's name (default: "
        "detect by extension, then content)",
    )
    p.add_argument(
        "--channels",
        metavar="MAP.toml",
        help="channel map: roles, units, scales, crank wheel, operating point (default: "
        "<stem>.channels.toml beside each input, if there is one)",
    )
    p.add_argument(
        "--id", dest="rec_id", help="recording id (one input only; default: the file's stem)"
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a recording of the same id from another source",
    )
    p.add_argument(
        "--compression",
        choices=COMPRESSIONS,
        default=DEFAULT_COMPRESSION,
        help="dataset compression (default none: opens in any HDF5 tool without plugins)",
    )
    p.add_argument(
        "--layout",
        choices=LAYOUTS,
        default=None,
        help=f"layout of a new store (default {NEW_STORE_LAYOUT}; linked: an index plus one file per "
        "recording, so a write costs the same however much the store holds; an existing store keeps its own)",
    )
    add_wait_flag(p, DEFAULT_WAIT_S)
    add_cluster_arguments(
        p,
        "read and convert each input in its own task (this process alone writes the store, in "
        "batches)",
        resume_help="complete an interrupted ingest: inputs already in the store under the same "
        "id with the same sha256 are kept, not read again (default: off; they are then reported "
        "as unchanged)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Ingest the inputs into the store (one atomic write) and print what was stored.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool ingest``.

    Returns
    -------
    int
        0; 2 when inputs of a batch failed (the others are committed); other bad input
        raises :class:`aetool.errors.InputError` (exit 2, nothing written).
    """
    from aetool.channelmap import beside
    from aetool.io import ingest

    # without --channels, each input takes the map beside it (<stem>.channels.toml), if any
    channel_map = args.channels or [beside(p) for p in args.inputs]
    batch = args.resume or args.scheduler is not None or (args.workers or 1) > 1
    with warnings.catch_warnings(record=True) as caught:  # readers' warnings: one line each
        warnings.simplefilter("always", UserWarning)
        options = dict(
            fmt=args.format,
            channel_map=channel_map,
            rec_id=args.rec_id,
            force=args.force,
            compression=args.compression,
            wait_s=args.wait,
            layout=args.layout,
        )
        if batch:
            from aetool.campaign.batch import ingest_batch

            result = ingest_batch(
                args.inputs,
                args.output,
                **options,
                workers=args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
            )
        else:
            result = ingest(args.inputs, args.output, **options)
    for w in caught:
        print(f"aetool: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
    for rec in result["recordings"]:
        for warning in rec.pop("warnings", []):
            print(f"aetool: warning: {warning}", file=sys.stderr)
    for item in result["unchanged"]:
        print(
            f"aetool: {item['source']} is already in {args.output} as {item['id']!r} "
            "(same sha256): nothing to do",
            file=sys.stderr,
        )
    for item in result.get("kept", []):
        print(
            f"aetool: {item['source']} kept: already ingested as {item['id']!r} (same sha256)",
            file=sys.stderr,
        )
    if args.json:
        print_json(result)
    else:
        for rec in result["recordings"]:
            chans = ", ".join(f"{c['name']}({c['role']})" for c in rec["channels"])
            print(f"{rec['id']}: {rec['format']} {rec['source']} -> {args.output} [{chans}]")
    failed = result.get("failed", {})
    for source, message in failed.items():
        print(f"aetool: {source}: {message}", file=sys.stderr)
    if failed:
        print(
            f"aetool: {len(failed)} input(s) not ingested; the others are in {args.output} "
            "(run again with --resume once fixed)",
            file=sys.stderr,
        )
        return 2
    return 0
