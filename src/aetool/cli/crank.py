"""``aetool crank STORE.h5``: check a crank wheel from its encoder and suggest ``[crank]`` settings.

From the encoder alone: teeth and missing teeth (gap-to-tooth period ratio, edges per
revolution), mean and per-revolution speed, edge polarity, the weakest tooth, the suggested
``[crank]`` table, and whether the recording decodes with it. ``--tdc`` estimates
``tdc_offset_deg`` from the cylinder pressure (``--motored`` for motored or ignition-cut runs).
"""

from __future__ import annotations

import argparse
import sys

from aetool.cli._common import add_json_flag, print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool crank`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "crank",
        help="check a crank wheel from its encoder; estimate TDC from pressure",
        description="Check the crank wheel of each recording from its encoder channel alone (teeth, missing "
        "teeth, speed, polarity, weakest tooth), suggest the [crank] settings and try them. With "
        "--tdc, estimate tdc_offset_deg from the cylinder pressure.",
    )
    p.add_argument("store", metavar="STORE.h5", help="the store (read only)")
    p.add_argument("--id", dest="rec_id", help="recording (default: every recording)")
    p.add_argument(
        "--tdc", action="store_true", help="estimate tdc_offset_deg from the cylinder pressure"
    )
    p.add_argument(
        "--motored",
        action="store_true",
        help="the run is motored / ignition-cut: use the peak pressure too",
    )
    p.add_argument(
        "--loss-angle",
        type=float,
        default=0.0,
        metavar="DEG",
        help="thermodynamic loss angle of the motored peak before TDC, deg (with --motored; "
        "default 0)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def _check(rec, args) -> dict:
    from aetool.errors import InputError
    from aetool.signal.crank import CrankSettings, crank_angle, wheel_check

    out = {"id": rec.id, **wheel_check(rec)}
    settings = {**dict(rec.crank or {}), **out["suggested"]}
    known = set(CrankSettings.__dataclass_fields__)
    settings = {k: v for k, v in settings.items() if k in known and v is not None}
    try:
        ca = crank_angle(rec, **settings)
        out["decode"] = {
            "ok": True,
            "cycles": ca.n_cycles,
            "rpm_mean": ca.rpm_mean,
            "recovered_weak_teeth": len(ca.diagnostics.get("recovered_weak_teeth_s", [])),
            "warnings": list(ca.diagnostics.get("warnings", [])),
        }
    except InputError as exc:
        out["decode"] = {"ok": False, "error": str(exc)}
        return out
    if args.tdc:
        from aetool.engine.combustion import tdc_from_pressure
        from aetool.signal.resample import angle_grid

        if not rec.has_role("pressure"):
            raise InputError(f"recording {rec.id!r}: --tdc needs a 'pressure' channel")
        p = angle_grid(rec.channel("pressure"), ca, 1.0)
        est = tdc_from_pressure(
            p.angle_deg,
            p.values,
            p.unit,
            motored=args.motored,
            loss_angle_deg=args.loss_angle,
            name=rec.channel("pressure").name,
        )
        current = settings.get("tdc_offset_deg")
        out["tdc"] = est.to_json(0.0 if current is None else float(current))
    return out


def run(args: argparse.Namespace) -> int:
    """Check each recording's crank wheel and print what was found.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool crank``.

    Returns
    -------
    int
        0 when every recording decodes with the suggested settings, 1 when one does not
        (bad input raises :class:`aetool.errors.InputError`, exit 2).
    """
    from aetool.store import open_store

    results = []
    with open_store(args.store) as store:
        for rec_id in [args.rec_id] if args.rec_id else store.ids:
            results.append(_check(store.recording(rec_id), args))
    if args.json:
        print_json({"recordings": results})
    else:
        for r in results:
            w = r["weakest_tooth"]
            print(
                f"{r['id']}: channel {r['channel']!r}: {r['teeth']}-{r['missing']} wheel (gap {r['gap_ratio']:.2f}× "
                f"the tooth period, {r['edges_per_revolution']} teeth per revolution), {r['polarity']} polarity, "
                f"{r['rpm_mean'] or 0:.1f} rpm over {r['revolutions']} revolutions"
            )
            if w:
                print(
                    f"  weakest tooth: {w['tooth']} after the gap, {w['height']:.3g} {w['unit']} "
                    f"({100 * w['relative']:.0f} % of the median)"
                )
            print(
                "  suggested [crank]: "
                + ", ".join(f"{k} = {v!r}" for k, v in r["suggested"].items())
            )
            for note in r["notes"]:
                print(f"  note: {note}")
            d = r["decode"]
            print(
                f"  decodes: {d['cycles']} cycles at {d['rpm_mean']:.1f} rpm"
                if d["ok"]
                else f"  decode fails: {d['error']}"
            )
            if "tdc" in r:
                t = r["tdc"]
                print(
                    f"  TDC from pressure: tdc_offset_deg = {t['tdc_offset_deg']:.2f}° ± {t['uncertainty_deg']:.2f}° "
                    f"({t['method']})"
                )
    ok = all(r["decode"]["ok"] for r in results)
    if not ok:
        print(
            "aetool: crank decoding fails with the suggested settings (see 'decode')",
            file=sys.stderr,
        )
    return 0 if ok else 1
