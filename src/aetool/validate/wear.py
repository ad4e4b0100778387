"""Wear marks on a liner ↔ crank angle, from the case file's ring pack and the slider-crank.

Two datums are used, and every name says which:

* ``position_mm`` (of a ring): mm below *that ring's* TDC position on the liner, i.e. below the
  top reversal point of the ring's axial centre line; it runs from 0 (TDC) to the stroke (BDC).
* ``liner_mm``: mm below the *top ring's* TDC position (the first ring of ``[ring_pack]``, the one
  nearest the crown). A ring whose centre line sits ``d`` below the crown has its TDC position at
  ``liner_mm = d − d_top`` and its BDC position a stroke further down.

A ring moves with the piston, so its position below its own TDC position is the piston
displacement ``s(θ)`` of :mod:`aetool.engine.kinematics`. The inverse ``s(θ) = p`` has a closed
form: the gudgeon pin is then ``x = r + l − p`` above the crank centre, and the law of cosines in
the crank–rod triangle gives ``cos θ = (x² + r² − l²) / (2 x r)``; over a four-stroke cycle that
gives four crank angles (two at TDC or BDC, where the roots meet).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.engine.kinematics import displacement
from aetool.errors import InputError
from aetool.lubrication.case import Case, PackRing, load_case

STROKES = ("intake", "compression", "power", "exhaust")

# the paper's Section 4.3: mark d lies 4 mm below the scraper ring's mark and is said to be the
# top ring at 380° crank angle
PAPER_MARK_BELOW_SCRAPER_MM = 4.0
PAPER_CRANK_DEG = 380.0

# roots closer than this (degrees) are one root: TDC and BDC, where the two strokes meet
_SAME_ROOT_DEG = 1e-7


@dataclass(frozen=True)
class RingCrossing:
    """The crank angles at which one ring's centre line is at one position on the liner.

    Attributes
    ----------
    ring : str
        Ring name from ``[[ring_pack.rings]]``.
    position_mm : float
        Position below that ring's own TDC position, mm (0 … stroke).
    liner_mm : float
        The same position below the top ring's TDC position, mm.
    crank_deg : tuple of float
        Every crank angle in [0, 720) at which the ring is there, ascending, degrees.
    stroke : tuple of str
        The stroke of each crank angle: intake (0–180°), compression (180–360°), power
        (360–540°), exhaust (540–720°).
    direction : tuple of str
        ``"down"`` (toward the crankshaft), ``"up"``, or ``"reversal"`` at TDC/BDC.
    """

    ring: str
    position_mm: float
    liner_mm: float
    crank_deg: tuple[float, ...]
    stroke: tuple[str, ...]
    direction: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """The crossing as a JSON-ready mark (the ``wear --json`` entry).

        Returns
        -------
        dict
            ``position_mm`` and ``liner_mm`` [mm], ``ring``, ``crank_deg`` [°], ``stroke``
            and ``direction`` (lists, one entry per crossing).
        """
        return {
            "position_mm": self.position_mm,
            "liner_mm": self.liner_mm,
            "ring": self.ring,
            "crank_deg": list(self.crank_deg),
            "stroke": list(self.stroke),
            "direction": list(self.direction),
        }


def _case(case: Case | str | Path) -> Case:
    c = load_case(case)
    if not c.ring_pack:
        raise InputError(f"case {c.name}: [ring_pack] lists no rings")
    return c


def _ring(case: Case, ring: str | None) -> PackRing:
    if ring is None:
        return case.ring_pack[0]
    for r in case.ring_pack:
        if r.name == ring:
            return r
    known = ", ".join(r.name for r in case.ring_pack)
    raise InputError(f"unknown ring {ring!r} in case {case.name}; known rings: {known}")


def stroke_name(crank_deg: float) -> str:
    """The stroke a crank angle lies in.

    Parameters
    ----------
    crank_deg : float
        Crank angle [°] (0–720, combustion TDC at 360; taken modulo 720).

    Returns
    -------
    str
        ``"intake"`` (0–180°), ``"compression"`` (180–360°), ``"power"`` (360–540°) or
        ``"exhaust"`` (540–720°).
    """
    return STROKES[math.floor((crank_deg % 720.0) / 180.0) % 4]


def ring_offsets_mm(case: Case | str | Path) -> dict[str, float]:
    """Each ring's TDC position below the top ring's TDC position.

    Parameters
    ----------
    case : Case or path
        Lubrication case with a ``[ring_pack]``.

    Returns
    -------
    dict of str to float
        Ring name → offset [mm] (the top ring: 0), in ring-pack order.
    """
    c = _case(case)
    top = c.ring_pack[0].distance_from_crown
    return {r.name: (r.distance_from_crown - top) * 1e3 for r in c.ring_pack}


def stroke_mm(case: Case | str | Path) -> float:
    """Piston stroke: every ring travels this far between its TDC and BDC positions.

    Parameters
    ----------
    case : Case or path
        Lubrication case.

    Returns
    -------
    float
        Stroke [mm].
    """
    return _case(case).engine.stroke * 1e3


def _direction(crank_deg: float, reversal: bool) -> str:
    if reversal:
        return "reversal"
    return "down" if (crank_deg % 360.0) < 180.0 else "up"


def position_to_crank(
    case: Case | str | Path, ring: str | None, position_mm: float
) -> RingCrossing:
    """Crank angles at which a ring's centre line is ``position_mm`` below its TDC position.

    Parameters
    ----------
    case : Case or path
        Lubrication case; its ``[engine]`` gives stroke and con-rod, ``[ring_pack]`` the rings.
    ring : str or None
        Ring name; None is the top ring (first in ``[ring_pack]``).
    position_mm : float
        Position below that ring's own TDC position, mm, within 0 … stroke.

    Returns
    -------
    RingCrossing
        Every root of ``s(θ) = position`` in [0, 720): four inside the stroke, two at its ends.

    Raises
    ------
    InputError
        Unknown ring (the message lists the known ones) or a position outside 0 … stroke.
    """
    c = _case(case)
    pr = _ring(c, ring)
    r_m, l_m = c.engine.crank_radius, c.engine.conrod
    stroke = c.engine.stroke * 1e3
    p = float(position_mm)
    tol = 1e-9 * stroke
    if not (math.isfinite(p) and -tol <= p <= stroke + tol):
        raise InputError(
            f"position {position_mm!r} mm is outside the stroke of ring {pr.name!r} "
            f"(0 … {stroke:g} mm below its TDC position)"
        )
    p_m = min(max(p, 0.0), stroke) * 1e-3
    x = r_m + l_m - p_m  # pin height above the crank centre, m
    # 1 ∓ cos θ factored so that TDC (p = 0) and BDC (p = 2r) come out exact: acos(1 − ε) would
    # put them ~1e-6° off
    one_minus_cos = p_m * (2.0 * l_m - p_m) / (2.0 * x * r_m)
    one_plus_cos = (2.0 * r_m - p_m) * (2.0 * r_m + 2.0 * l_m - p_m) / (2.0 * x * r_m)
    th1 = math.degrees(2.0 * math.atan2(math.sqrt(one_minus_cos), math.sqrt(one_plus_cos)))
    roots = sorted({round(a % 720.0, 12) for a in (th1, 360.0 - th1, 360.0 + th1, 720.0 - th1)})
    merged: list[float] = []
    for a in roots:
        if merged and abs(a - merged[-1]) < _SAME_ROOT_DEG:
            continue
        merged.append(a)
    if len(merged) > 1 and abs(merged[-1] - 720.0 - merged[0]) < _SAME_ROOT_DEG:
        merged.pop()
    reversal = th1 < _SAME_ROOT_DEG or th1 > 180.0 - _SAME_ROOT_DEG
    offset = ring_offsets_mm(c)[pr.name]
    return RingCrossing(
        ring=pr.name,
        position_mm=p,
        liner_mm=p + offset,
        crank_deg=tuple(merged),
        stroke=tuple(stroke_name(a) for a in merged),
        direction=tuple(_direction(a, reversal) for a in merged),
    )


@overload
def crank_to_position(
    case: Case | str | Path, crank_deg: ArrayLike, ring: None = None, datum: str = "liner"
) -> dict[str, NDArray | float]: ...


@overload
def crank_to_position(
    case: Case | str | Path, crank_deg: ArrayLike, ring: str, datum: str = "liner"
) -> NDArray | float: ...


def crank_to_position(
    case: Case | str | Path,
    crank_deg: ArrayLike,
    ring: str | None = None,
    datum: str = "liner",
) -> NDArray | float | dict[str, NDArray | float]:
    """Position of the rings on the liner at given crank angles.

    Parameters
    ----------
    case : Case or path
        Lubrication case.
    crank_deg : float or array
        Crank angle(s), degrees (0–720, combustion TDC at 360°).
    ring : str or None
        One ring's name, or None for every ring of the pack.
    datum : {"liner", "ring"}
        ``"liner"``: mm below the top ring's TDC position (the same scale for every ring);
        ``"ring"``: mm below each ring's own TDC position (= piston displacement).

    Returns
    -------
    float, array or dict
        Positions in mm (shape of ``crank_deg``); for ``ring=None`` a dict ring name → positions.
    """
    if datum not in ("liner", "ring"):
        raise InputError(f"datum {datum!r}: expected 'liner' or 'ring'")
    c = _case(case)
    th = np.asarray(crank_deg, dtype=float)
    if not np.all(np.isfinite(th)):
        raise InputError("crank_deg holds non-finite values")
    s_mm = displacement(th, c.engine.crank_radius, c.engine.conrod) * 1e3
    offsets = ring_offsets_mm(c)
    names = [r.name for r in c.ring_pack] if ring is None else [_ring(c, ring).name]
    out: dict[str, NDArray | float] = {}
    for name in names:
        v = s_mm + (offsets[name] if datum == "liner" else 0.0)
        out[name] = float(v) if v.ndim == 0 else v
    return out if ring is None else out[names[0]]


def explain_liner_position(
    case: Case | str | Path, liner_mm: float, tolerance_mm: float = 0.0
) -> dict[str, Any]:
    """Which ring best explains a wear mark at ``liner_mm`` below the top ring's TDC position.

    Wear concentrates where a ring reverses (sliding speed → 0, film thinnest), so of the rings
    whose travel holds the mark, the one whose TDC or BDC position is nearest explains it best. For every ring the result
    also gives the crank angles at which that ring passes the mark (empty if the mark is
    outside that ring's travel by more than ``tolerance_mm``; a mark just beyond a reversal
    — a band's centre measured a little above TDC, say — is taken at the reversal).

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack, engine geometry).
    liner_mm : float
        Mark position [mm below the top ring's TDC position].
    tolerance_mm : float
        How far beyond a ring's travel [mm] a mark is still taken at that ring's reversal.

    Returns
    -------
    dict
        ``ring`` (best), ``reversal`` ("TDC"/"BDC"), ``reversal_distance_mm`` (mark minus
        reversal position, mm), ``crank_deg`` and ``stroke`` of the best ring's passes, and
        ``rings``: per ring ``nearest_reversal``, ``reversal_liner_mm``,
        ``reversal_distance_mm``, ``position_mm`` (below that ring's TDC), ``crank_deg``,
        ``stroke``.
    """
    c = _case(case)
    stroke = c.engine.stroke * 1e3
    per: dict[str, dict[str, Any]] = {}
    for name, off in ring_offsets_mm(c).items():
        tdc, bdc = off, off + stroke
        which, rev = ("TDC", tdc) if abs(liner_mm - tdc) <= abs(liner_mm - bdc) else ("BDC", bdc)
        pos = liner_mm - off
        if -tolerance_mm - 1e-9 * stroke <= pos <= stroke * (1 + 1e-9) + tolerance_mm:
            x = position_to_crank(c, name, min(max(pos, 0.0), stroke))
            crank, strokes = list(x.crank_deg), list(x.stroke)
        else:
            crank, strokes = [], []
        per[name] = {
            "nearest_reversal": which,
            "reversal_liner_mm": rev,
            "reversal_distance_mm": liner_mm - rev,
            "position_mm": pos,
            "crank_deg": crank,
            "stroke": strokes,
        }
    # a ring wears only where it slides: candidates are the rings whose travel holds the mark
    # (all rings, if the mark lies outside every ring's travel)
    reach = [n for n in per if per[n]["crank_deg"]] or list(per)
    best = min(reach, key=lambda n: abs(per[n]["reversal_distance_mm"]))
    b = per[best]
    return {
        "ring": best,
        "reversal": b["nearest_reversal"],
        "reversal_distance_mm": b["reversal_distance_mm"],
        "crank_deg": b["crank_deg"],
        "stroke": b["stroke"],
        "rings": per,
    }


def _scraper(c: Case) -> PackRing:
    for r in c.ring_pack:
        if r.name.lower() in ("oil", "scraper", "oil_scraper"):
            return r
    return c.ring_pack[-1]  # the oil control ring is the lowest of the pack


def paper_check(case: Case | str | Path) -> dict[str, Any]:
    """The paper's fourth wear mark (Section 4.3) read with this case's ring pack.

    The paper places mark *d* 4 mm below the scraper ring's mark and states that it is where
    the top ring is at 380°. Both readings are computed here; they agree only if the ring
    spacing allows it, and the notes say whether it does.

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack with a scraper/oil ring, engine geometry).

    Returns
    -------
    dict
        ``mark_liner_mm`` (4 mm below the scraper ring's TDC position, in mm below the top
        ring's), ``top_ring_at_380_mm`` [mm], ``top_ring_crank_deg_at_mark`` [°],
        ``agree`` (the two readings within 0.5 mm) and ``notes`` (sentences saying why).
    """
    c = _case(case)
    top, scraper = c.ring_pack[0], _scraper(c)
    offsets = ring_offsets_mm(c)
    mark_liner_mm = offsets[scraper.name] + PAPER_MARK_BELOW_SCRAPER_MM
    top_380_mm = float(crank_to_position(c, PAPER_CRANK_DEG, ring=top.name, datum="ring"))
    stroke = c.engine.stroke * 1e3
    crossing = position_to_crank(c, top.name, mark_liner_mm) if mark_liner_mm <= stroke else None
    spacing_needed = top_380_mm - PAPER_MARK_BELOW_SCRAPER_MM
    agree = abs(mark_liner_mm - top_380_mm) < 0.5
    notes = [
        f"paper: mark d lies {PAPER_MARK_BELOW_SCRAPER_MM:g} mm below the {scraper.name} ring's "
        f"mark, i.e. {mark_liner_mm:.2f} mm below the {top.name} ring's TDC position with this "
        f"case's ring pack ({scraper.name} ring {offsets[scraper.name]:.2f} mm below the "
        f"{top.name} ring)",
        f"the {top.name} ring at {PAPER_CRANK_DEG:g}° is {top_380_mm:.2f} mm below its TDC "
        "position",
    ]
    if crossing is not None:
        notes.append(
            f"the {top.name} ring passes {mark_liner_mm:.2f} mm at "
            + ", ".join(f"{a:.1f}° ({s})" for a, s in zip(crossing.crank_deg, crossing.stroke))
        )
    notes.append(
        "the two readings agree"
        if agree
        else (
            f"the two readings do NOT agree: with this ring pack mark d is not where the "
            f"{top.name} ring is at {PAPER_CRANK_DEG:g}°; they would agree only if the "
            f"{scraper.name} ring sat {spacing_needed:.2f} mm below the {top.name} ring"
        )
    )
    return {
        "mark_liner_mm": mark_liner_mm,
        "top_ring_at_380_mm": top_380_mm,
        "top_ring_crank_deg_at_mark": list(crossing.crank_deg) if crossing else [],
        "agree": agree,
        "notes": notes,
    }


def figure(case: Case | str | Path, marks: Any = (), ax: Any = None) -> Any:
    """Ring positions vs crank angle with wear marks (see
    :func:`aetool.validate.wear_plot.wear_figure`).

    Parameters
    ----------
    case : Case or path
        Lubrication case.
    marks : sequence of dict
        Marks as :func:`aetool.validate.wear_marks.marks_from_positions` or
        :func:`marks_from_image` return them.
    ax : matplotlib Axes, optional
        Draw into these axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Each ring's position [mm below the top ring's TDC position] over 0–720°, the marks as
        lines with their crank angles.
    """
    from aetool.validate.wear_plot import wear_figure

    return wear_figure(case, marks, ax=ax)


def marks_from_image(case: Case | str | Path, image: str | Path, **kwargs: Any) -> Any:
    """Wear bands of a liner panorama as marks (see
    :func:`aetool.validate.wear_marks.marks_from_image`).

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack, engine geometry).
    image : str or Path
        PNG/JPEG panorama of the liner.
    **kwargs
        The scale: ``mm_per_px`` [mm/px] and ``tdc_px`` [px] (the top ring's TDC position),
        or ``refs=[(px, mm), (px, mm)]``; the rest (``axis``, ``baseline_mm``, ``min_snr``,
        ``polarity``) go to the detection.

    Returns
    -------
    (list of dict, dict)
        The marks and a summary of the profile.

    Raises
    ------
    InputError
        No scale given, an unreadable image, or no band found.
    """
    from aetool.validate.wear_image import PixelScale
    from aetool.validate.wear_marks import marks_from_image as _from_image

    refs = kwargs.pop("refs", None)
    if refs is not None:
        scale = PixelScale.from_refs(list(refs))
    else:
        try:
            scale = PixelScale(float(kwargs.pop("mm_per_px")), float(kwargs.pop("tdc_px", 0.0)))
        except KeyError:
            raise InputError(f"{image}: give mm_per_px (and tdc_px) or refs") from None
    return _from_image(case, image, scale, **kwargs)


#: this module, so that ``aetool.wear`` (see ``aetool._PUBLIC``) resolves to it
module = sys.modules[__name__]

__all__ = [
    "STROKES",
    "RingCrossing",
    "crank_to_position",
    "explain_liner_position",
    "figure",
    "marks_from_image",
    "paper_check",
    "position_to_crank",
    "ring_offsets_mm",
    "stroke_mm",
    "stroke_name",
]
