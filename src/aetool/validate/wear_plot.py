"""Figure: every ring's position on the liner over a cycle, with wear marks and their crossings."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aetool._plotting import figure_for
from aetool.lubrication.case import Case
from aetool.validate.wear import STROKES, crank_to_position, ring_offsets_mm, stroke_mm

_MARKERS = ("o", "s", "D", "^", "v", "P", "X")


def _groups(crank: list[float], gap_deg: float = 12.0) -> list[list[float]]:
    """Crossings closer than ``gap_deg`` share one label (around TDC they would overprint)."""
    out: list[list[float]] = []
    for a in sorted(crank):
        if out and a - out[-1][-1] < gap_deg:
            out[-1].append(a)
        else:
            out.append([a])
    return out


def wear_figure(
    case: Case | str | Path, marks: Sequence[dict[str, Any]] = (), ax: Any = None
) -> Any:
    """Ring positions vs crank angle (0–720°) with wear marks as horizontal lines.

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack and engine geometry).
    marks : sequence of dict
        Marks as :func:`aetool.validate.wear_marks.marks_from_positions` or
        ``marks_from_image`` return them: ``liner_mm`` (mm below the top ring's TDC position),
        ``ring`` and ``crank_deg`` (the crank angles at which that ring passes the mark).
    ax : matplotlib Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = figure_for(ax, figsize=(10.0, 5.5))
    theta = np.linspace(0.0, 720.0, 1441)
    pos = crank_to_position(case, theta, datum="liner")
    colours = {}
    for name, y in pos.items():
        (line,) = ax.plot(theta, y, lw=1.6, label=f"{name} ring centre line")
        colours[name] = line.get_color()
    for k, mark in enumerate(marks, start=1):
        y = float(mark["liner_mm"])
        ring = mark.get("ring")
        width = mark.get("width_mm")
        text = f"mark {k}: {y:.2f} mm"
        if width is not None:
            text += f" (width {float(width):.2f} mm)"
        if ring:
            text += f" → {ring} ring"
            if mark.get("reversal"):
                text += f" {mark['reversal']} {float(mark['reversal_distance_mm']):+.1f} mm"
        ax.axhline(y, color="0.35", ls="--", lw=0.9)
        crank = list(mark.get("crank_deg", []))
        ax.plot(
            crank,
            [y] * len(crank),
            ls="none",
            marker=_MARKERS[(k - 1) % len(_MARKERS)],
            ms=6,
            mfc="none",
            mew=1.5,
            color=colours.get(ring, "k") if ring else "k",
            label=text,
        )
        for group in _groups(crank):
            ax.annotate(
                ", ".join(f"{a:.1f}°" for a in group),
                (float(np.mean(group)), y),
                textcoords="offset points",
                xytext=(4, -11),
                fontsize=7,
            )
    for b in (180.0, 360.0, 540.0):
        ax.axvline(b, color="0.8", lw=0.8, zorder=0)
    top = -0.04 * (stroke_mm(case) + max(ring_offsets_mm(case).values()))
    for j, name in enumerate(STROKES):
        ax.text(90.0 + 180.0 * j, top, name, ha="center", va="bottom", fontsize=8, color="0.3")
    ax.set_xlim(0.0, 720.0)
    ax.set_xticks(np.arange(0.0, 721.0, 90.0))
    ax.set_ylim(stroke_mm(case) + max(ring_offsets_mm(case).values()) + 5.0, 2.5 * top)
    ax.set_xlabel("crank angle θ (°, combustion TDC at 360°)")
    ax.set_ylabel("position below the top ring's TDC position (mm)")
    ax.set_title("Ring positions on the liner and wear marks")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return fig
