"""``aetool info STORE.h5``: what a store holds and what has been processed."""

from __future__ import annotations

import argparse

from aetool.cli._common import add_json_flag, print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool info`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser("info", help="summarise a store", description="List a store's recordings and products.")
    p.add_argument("store", metavar="STORE.h5", help="the store (read only)")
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
            op = f", {rec['rpm']:g} rpm" + (f" / {rec['torque_Nm']:g} N·m" if rec.get("torque_Nm") is not None else "")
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


def run(args: argparse.Namespace) -> int:
    """Print the store's summary.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool info``.

    Returns
    -------
    int
        0 (a missing or damaged store raises :class:`aetool.errors.InputError`, exit 2).
    """
    from aetool.store import open_store

    with open_store(args.store) as store:
        summary = store.summary()
    if args.json:
        print_json(summary)
    else:
        print(format_summary(summary))
    return 0
