"""``aetool demo [--out DIR]``: the main job on the bundled data, end to end.

Ingests the four bundled bench samples (1000/1800 rpm × 10/40 N·m) into one store, processes
them (crank angle, high-pass, denoising, AE per crank-angle bin, events), runs the solver at
each operating point, validates the predicted friction events against the measured AE and
writes the HTML report (``DIR/report/index.html``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aetool.cli._common import add_json_flag, print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool demo`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "demo",
        help="run the main job on the bundled samples",
        description="Ingest the four bundled bench samples (1000/1800 rpm × 10/40 N·m) into "
        "DIR/demo.h5, process them, simulate the three lubrication models at each "
        "operating point, validate the predicted friction events against the "
        "measured AE and write the report (DIR/report/index.html).",
    )
    p.add_argument(
        "--out",
        default="aetool-demo",
        metavar="DIR",
        help="output folder, created if absent (default ./aetool-demo)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def bundled_samples() -> list[tuple[Path, Path | None]]:
    """The bundled bench samples with their channel maps.

    Returns
    -------
    list of (pathlib.Path, pathlib.Path or None)
        ``(recording, channel map)`` per sample in :func:`aetool.resources.samples_dir`,
        sorted by name; the map is ``None`` where a recording has none beside it.
    """
    from aetool.resources import samples_dir

    folder = samples_dir()
    pairs = []
    for path in sorted(folder.glob("qch1125_*")):
        if path.name.endswith((".toml", ".json", ".py", ".md")):
            continue
        cmap = path.with_name(f"{path.stem}.channels.toml")
        pairs.append((path, cmap if cmap.exists() else None))
    return pairs


def run(args: argparse.Namespace) -> int:
    """Run the whole chain on the bundled samples and print the report's summary.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool demo``.

    Returns
    -------
    int
        0 (the demo's validation score is reported, not enforced).
    """
    from aetool.cli.info import format_summary
    from aetool.io import ingest
    from aetool.store import open_store

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "demo.h5"
    for path, cmap in bundled_samples():
        ingest([path], store, channel_map=cmap)
    with open_store(store) as s:
        summary = s.summary()
    import sys
    import warnings

    from aetool.demo_chain import run_chain

    # the chain's warnings (clipping, ...) as the other commands print them: one line each
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chain = run_chain(store, out)
    for w in caught:
        print(f"aetool: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
    payload = {"store": str(store), "recordings": summary["recordings"], **chain}
    if args.json:
        print_json(payload)
    else:
        print(format_summary(summary))
        print()
        print(Path(payload["report_md"]).read_text(encoding="utf-8").split("\n\n![")[0])
        if "validation" in payload:
            v = payload["validation"]
            print(
                f"\nvalidation score {v['score']:.3f} (mean over {len(v['pairs'])} operating points, "
                f"{'passed' if v['passed'] else 'failed'} at {v['fail_under']:g})"
            )
            for pair in v["pairs"]:
                print(f"  {pair['recording']['id']}: {pair['score']:.3f}")
        print(f"\nreport: {payload['report']}")
    return 0
