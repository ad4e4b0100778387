"""``aetool info STORE.h5|FOLDER``: what a store (or every store under a folder) holds and what
has been processed, with the campaign index as JSON or Parquet (:mod:`aetool.inventory`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from aetool.cli._common import add_json_flag, print_json
from aetool.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool info`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "info",
        help="summarise a store, or index every store under a folder",
        description="List a store's recordings and products; given a folder, index every store under it "
        "(recursively) and every sweep output folder (summary.parquet): one row per recording with store, "
        "id, operating point, duration, sample rate, channels and processing state.",
    )
    p.add_argument(
        "store", metavar="STORE.h5|FOLDER", help="a store, or a folder to search (read only)"
    )
    p.add_argument(
        "--parquet",
        metavar="OUT.parquet",
        default=None,
        help="also write the index (one row per recording) as Parquet, atomically (default: none)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing --parquet file")
    add_json_flag(p)
    p.set_defaults(run=run)


def format_summary(summary: dict) -> str:
    """Human-readable store summary (one block per recording).

    Parameters
    ----------
    summary : dict
        :meth:`aetool.store.Store.summary` (the ``info --json`` object).

    Returns
    -------
    str
        One header line, then per recording its id, format, operating point [rpm, N·m],
        source, sha256, one line per channel (role, unit, rate [Hz], samples, duration [s],
        dtype) and the processed products.
    """
    lines = [f"store {summary['store']}: {len(summary['recordings'])} recording(s)"]
    for rec in summary["recordings"]:
        op = ""
        if rec.get("rpm") is not None:
            op = f", {rec['rpm']:g} rpm" + (
                f" / {rec['torque_Nm']:g} N·m" if rec.get("torque_Nm") is not None else ""
            )
        lines.append(f"  {rec['id']}  ({rec['format']}{op})  {rec['source']}")
        lines.append(f"    sha256 {rec['sha256']}")
        for ch in rec["channels"]:
            duration = ch["samples"] / ch["fs_hz"] if ch["fs_hz"] else float("nan")
            lines.append(
                f"    {ch['name']:<16} {ch['role']:<9} {ch['unit'] or '-':<6} {ch['fs_hz']:>12g} Hz "
                f"{ch['samples']:>11d} samples ({duration:.3f} s, {ch['dtype']})"
            )
        if rec.get("processed"):
            lines.append(f"    processed: {', '.join(rec['processed'])}")
    return "\n".join(lines)


def format_index(frame: Any, path: str) -> str:
    """Human-readable campaign index of a folder (one line per recording).

    Parameters
    ----------
    frame : pandas.DataFrame
        :func:`aetool.inventory.campaign_index` of the folder.
    path : str
        The folder, for the header line.

    Returns
    -------
    str
        A header line, then a table: store, id, speed [rpm], torque [N·m], duration [s],
        AE sample rate [Hz], number of channels and processing state.
    """
    recs = frame[frame["kind"] == "recording"]
    sims = frame[frame["kind"] == "simulation"]
    lines = [
        f"{path}: {recs['store'].nunique()} store(s), {len(recs)} recording(s)"
        + (
            f", {len(sims)} simulated point(s) x model in {sims['store'].nunique()} sweep(s)"
            if len(sims)
            else ""
        )
    ]
    if len(recs):
        shown = recs[
            ["store", "id", "rpm", "torque_Nm", "duration_s", "fs_hz", "n_channels"]
        ].copy()
        shown["state"] = [
            ("processed" if cur else "processed (stale)") if done else "raw"
            for done, cur in zip(recs["processed"], recs["processed_current"], strict=True)
        ]
        shown.columns = [
            "store",
            "id",
            "rpm",
            "N·m",
            "duration [s]",
            "fs [Hz]",
            "channels",
            "state",
        ]
        lines.append(shown.to_string(index=False, na_rep="-"))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the store's summary, or the index of every store under a folder.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool info``.

    Returns
    -------
    int
        0 (a missing path or damaged store raises :class:`aetool.errors.InputError`, exit 2).
    """
    from pathlib import Path

    from aetool.inventory import (
        campaign_index,
        check_parquet_target,
        find_stores,
        records,
        write_parquet,
    )
    from aetool.store import is_linked, open_store

    path = Path(args.store)
    if not path.exists():
        raise InputError(f"{path}: no such store or folder")
    if args.parquet is not None:
        check_parquet_target(args.parquet, args.force)  # before any reading
    if path.is_dir():
        skipped: list[dict[str, str]] = []
        frame = campaign_index(path, skipped=skipped)
        stores, sweeps = find_stores(path)
        if not stores and not sweeps:
            print(
                f"aetool: {path}: no aetool store or sweep summary found under it", file=sys.stderr
            )
        written = write_parquet(frame, args.parquet, force=args.force) if args.parquet else None
        if args.json:
            print_json(
                {
                    "path": str(path),
                    "stores": [str(s) for s in stores],
                    "sweeps": [str(s) for s in sweeps],
                    "skipped": skipped,
                    "columns": list(frame.columns),
                    "rows": records(frame),
                    "parquet": None if written is None else str(written),
                }
            )
        else:
            print(format_index(frame, str(path)))
            if written is not None:
                print(f"index written to {written}")
        return 0
    with open_store(path) as store:
        summary = store.summary()
    frame = campaign_index(path)
    written = write_parquet(frame, args.parquet, force=args.force) if args.parquet else None
    if args.json:
        summary["layout"] = "linked" if is_linked(path) else "single-file"
        summary["columns"] = list(frame.columns)
        summary["rows"] = records(frame)
        summary["parquet"] = None if written is None else str(written)
        print_json(summary)
    else:
        print(format_summary(summary))
        if written is not None:
            print(f"index written to {written}")
    return 0
