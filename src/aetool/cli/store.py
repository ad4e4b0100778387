"""``aetool store upgrade STORE.h5`` and ``aetool store pack STORE.h5 OUT.h5``: convert a store
between the single-file layout and the linked layout (an index plus part files)."""

from __future__ import annotations

import argparse
import sys

from aetool.cli._common import add_json_flag, print_json
from aetool.cli.ingest import add_wait_flag
from aetool.store import DEFAULT_WAIT_S


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "store",
        help="convert a store between the single-file and the linked layout",
        description="Convert a store between the single-file layout and the linked layout "
        "(acquisition_formats/HDF5_LAYOUT.md).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=type(p))
    up = actions.add_parser(
        "upgrade",
        help="convert a single-file store to the linked layout (in place, atomically, verified)",
        description="Convert a single-file store to the linked layout, whose writes cost the same however "
        "much the store holds. The new store is compared with the old one byte for byte before it "
        "replaces it; until then the old file is the store.",
    )
    up.add_argument("store", metavar="STORE.h5")
    add_wait_flag(up, DEFAULT_WAIT_S)
    add_json_flag(up)
    up.set_defaults(run=run_upgrade)
    pk = actions.add_parser(
        "pack",
        help="write a store's content as one single-file store (for handing on as one file)",
        description="Write a store's content, links resolved, as a new single-file store; verified "
        "against the store, never replacing an existing file.",
    )
    pk.add_argument("store", metavar="STORE.h5")
    pk.add_argument(
        "output", metavar="OUT.h5", help="the single-file store to create (must not exist)"
    )
    add_json_flag(pk)
    pk.set_defaults(run=run_pack)


def run_upgrade(args: argparse.Namespace) -> int:
    from aetool.store import upgrade

    result = upgrade(args.store, wait_s=args.wait)
    if args.json:
        print_json(result)
    elif result["converted"]:
        print(
            f"{args.store}: {result['recordings']} recording(s), {result['bytes'] / 1e6:.1f} MB, now in the "
            f"linked layout (parts in {args.store}.d/)"
        )
    else:
        print(f"{args.store}: already in the linked layout; nothing to do", file=sys.stderr)
    return 0


def run_pack(args: argparse.Namespace) -> int:
    from aetool.store import pack

    result = pack(args.store, args.output)
    if args.json:
        print_json(result)
    else:
        print(
            f"{args.output}: {result['recordings']} recording(s) of {args.store} in one file "
            f"({result['bytes'] / 1e6:.1f} MB)"
        )
    return 0
