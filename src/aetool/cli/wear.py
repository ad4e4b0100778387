"""``aetool wear``: wear marks on a liner ↔ the crank angles at which the rings are there."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from aetool.cli._common import add_json_flag, print_json
from aetool.errors import InputError


def add_parser(subparsers: Any) -> None:
    """Register ``aetool wear`` and its options.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = subparsers.add_parser(
        "wear",
        help="map wear marks on a liner to crank angles and rings",
        description=(
            "Map wear marks on a cylinder liner to the crank angles at which a ring passes them "
            "and to the ring whose reversal explains them. --position-mm values are mm below "
            "the ring's own TDC position (--ring, default the top ring); image positions are mm "
            "below the top ring's TDC position."
        ),
    )
    p.add_argument(
        "--case", required=True, metavar="CASE.toml", help="case file with a [ring_pack] table"
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--position-mm",
        type=float,
        nargs="+",
        metavar="P",
        help="mark position(s), mm below the --ring's TDC (top reversal) position",
    )
    src.add_argument(
        "--image", metavar="IMG", help="liner panorama (PNG/JPEG) whose wear bands are found"
    )
    p.add_argument("--ring", help="ring the --position-mm values refer to (default: the top ring)")
    p.add_argument(
        "--axis",
        choices=("rows", "cols"),
        default="rows",
        help="image axis along which the bore axis runs (default rows: top of the liner up)",
    )
    p.add_argument(
        "--mm-per-px",
        type=float,
        metavar="S",
        help="image scale, mm/px (or two --ref marks; no default)",
    )
    p.add_argument(
        "--tdc-px",
        type=float,
        default=None,
        metavar="PX",
        help="pixel (along --axis) of the top ring's TDC position (with --mm-per-px; default 0)",
    )
    p.add_argument(
        "--ref",
        nargs=2,
        type=float,
        action="append",
        metavar=("PX", "MM"),
        help="reference mark: its pixel and its mm below the top ring's TDC position; give two, "
        "instead of --mm-per-px and --tdc-px (default: none)",
    )
    p.add_argument(
        "--polarity",
        choices=("both", "bright", "dark"),
        default="both",
        help="wear bands brighter, darker, or either than the liner (default both)",
    )
    p.add_argument(
        "--min-snr",
        type=float,
        default=8.0,
        metavar="SIGMA",
        help="least band prominence, in noise standard deviations (default 8)",
    )
    p.add_argument(
        "--baseline-mm",
        type=float,
        default=15.0,
        metavar="MM",
        help="width of the lighting baseline, mm (> 3 × the widest band; default 15)",
    )
    p.add_argument(
        "--paper-check",
        action="store_true",
        help="also read the paper's fourth mark (4 mm below the scraper ring's) with this case",
    )
    p.add_argument(
        "--plot", metavar="OUT.png", help="write the ring-position figure, PNG (default: no figure)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    add_json_flag(p)
    p.set_defaults(run=run)


def _scale(args: argparse.Namespace) -> Any:
    from aetool.validate.wear_image import PixelScale

    if args.ref and args.mm_per_px is not None:
        raise InputError("give either --mm-per-px (with --tdc-px) or two --ref marks, not both")
    if args.ref:
        if args.tdc_px is not None:
            raise InputError("--tdc-px is implied by the two --ref marks; give one or the other")
        return PixelScale.from_refs([tuple(r) for r in args.ref])
    if args.mm_per_px is None:
        raise InputError(f"--image {args.image}: give its scale, --mm-per-px S or two --ref PX MM")
    if not args.mm_per_px > 0:
        raise InputError(f"--mm-per-px {args.mm_per_px:g}: expected > 0 mm per pixel")
    return PixelScale(mm_per_px=args.mm_per_px, tdc_px=args.tdc_px or 0.0)


def _check_plot_target(path: str | None, force: bool) -> None:
    if path is None:
        return
    p = Path(path)
    if p.exists() and not force:
        raise InputError(f"{p}: exists; give --force to overwrite it")
    if not p.parent.resolve().is_dir():
        raise InputError(f"{p}: directory {p.parent} does not exist")


def _save_atomic(fig: Any, path: str) -> None:
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=p.suffix or ".png", dir=p.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=130)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _text(marks: list[dict[str, Any]], notes: list[str]) -> str:
    lines = []
    for k, m in enumerate(marks, start=1):
        head = f"mark {k}: {m['liner_mm']:.2f} mm below the top ring's TDC position"
        if "width_mm" in m:
            head += (
                f", width {m['width_mm']:.2f} mm ({m['polarity']}, SNR {m['snr']:.0f}); "
                f"nearest reversal: {m['ring']} ring {m['reversal']} "
                f"({m['reversal_distance_mm']:+.2f} mm)"
            )
        elif abs(m["position_mm"] - m["liner_mm"]) > 1e-9:
            head += f" ({m['position_mm']:.2f} mm below the {m['ring']} ring's TDC position)"
        lines.append(head)
        passes = ", ".join(f"{a:.1f}° {s}" for a, s in zip(m["crank_deg"], m["stroke"]))
        lines.append(f"  {m['ring']} ring there at: {passes or '(outside its travel)'}")
    lines.extend(f"note: {n}" for n in notes)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Map the marks to crank angles and rings and print them (and write the figure).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool wear``.

    Returns
    -------
    int
        0; bad input raises :class:`aetool.errors.InputError` (exit 2, nothing written).
    """
    from aetool.validate.wear import _case, _ring, paper_check
    from aetool.validate.wear_marks import marks_from_image, marks_from_positions

    case = _case(args.case)
    if args.ring is not None:
        _ring(case, args.ring)  # unknown names fail before any work, listing the known ones
    _check_plot_target(args.plot, args.force)
    info: dict[str, Any] = {}
    if args.position_mm is not None:
        for opt in ("mm_per_px", "ref", "tdc_px"):
            if getattr(args, opt) not in (None, []):
                raise InputError(f"--{opt.replace('_', '-')} applies to --image only")
        marks = marks_from_positions(case, args.position_mm, args.ring)
    else:
        if args.ring is not None:
            raise InputError("--ring applies to --position-mm; image bands are matched to rings")
        marks, info = marks_from_image(
            case,
            args.image,
            _scale(args),
            axis=args.axis,
            baseline_mm=args.baseline_mm,
            min_snr=args.min_snr,
            polarity=args.polarity,
        )
    notes: list[str] = []
    paper = None
    if args.paper_check:
        paper = paper_check(case)
        notes = paper["notes"]
    if args.plot:
        from aetool.validate.wear_plot import wear_figure

        _save_atomic(wear_figure(case, marks), args.plot)
    if args.json:
        payload: dict[str, Any] = {"case": case.name, "marks": marks}
        if info:
            payload["image"] = info
        if paper is not None:
            payload["paper_check"] = {k: v for k, v in paper.items() if k != "notes"}
            payload["notes"] = notes
        if args.plot:
            payload["plot"] = args.plot
        print_json(payload)
    else:
        sys.stdout.write(_text(marks, notes) + "\n")
    return 0
