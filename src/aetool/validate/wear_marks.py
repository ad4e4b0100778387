"""Wear marks as records: from given positions, or from the bands of a liner panorama."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aetool.errors import InputError
from aetool.lubrication.case import Case
from aetool.validate.wear import _case, explain_liner_position, position_to_crank
from aetool.validate.wear_image import (
    PixelScale,
    axial_profile,
    find_bands,
    load_panorama,
)


def marks_from_positions(
    case: Case | str | Path, positions_mm: Sequence[float], ring: str | None = None
) -> list[dict[str, Any]]:
    """One mark per position, mapped to the crank angles at which the ring is there.

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack, engine geometry).
    positions_mm : sequence of float
        Mark positions [mm below ``ring``'s TDC position], 0 … stroke.
    ring : str, optional
        Ring name from ``[[ring_pack.rings]]``; default the top ring.

    Returns
    -------
    list of dict
        Each mark: ``position_mm``, ``liner_mm`` (below the top ring's TDC position) [mm],
        ``ring``, ``crank_deg`` [°], ``stroke``, ``direction``.
    """
    c = _case(case)
    return [position_to_crank(c, ring, p).to_dict() for p in positions_mm]


def marks_from_image(
    case: Case | str | Path,
    image: str | Path,
    scale: PixelScale,
    *,
    axis: str = "rows",
    baseline_mm: float = 15.0,
    min_snr: float = 8.0,
    polarity: str = "both",
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Wear bands of a liner panorama, each mapped to crank angles and the ring explaining it.

    Parameters
    ----------
    case : Case or path
        Lubrication case (ring pack, engine geometry).
    image : path
        PNG/JPEG panorama, bore axis along ``axis``.
    scale : PixelScale
        Pixel → mm below the top ring's TDC position.
    axis : {"rows", "cols"}
        The image axis the bore axis runs along.
    baseline_mm : float
        Width of the lighting baseline [mm] (see :func:`aetool.validate.wear_image.find_bands`).
    min_snr : float
        Least band prominence in units of the profile's noise σ [−].
    polarity : {"both", "bright", "dark"}
        Whether worn bands appear brighter, darker, or either.

    Returns
    -------
    (list of dict, dict)
        Marks — ``liner_mm``, ``position_mm`` (below the best ring's TDC position),
        ``width_mm``, ``px``, ``polarity``, ``snr``, ``ring`` (the ring whose TDC or BDC
        position is nearest), ``reversal``, ``reversal_distance_mm``, ``crank_deg`` and
        ``stroke`` (that ring's passes), ``rings`` (the same for every ring) — and a summary
        of the profile (noise, image size).

    Raises
    ------
    InputError
        Unreadable image, or no band stands out of the noise.
    """
    c = _case(case)
    img = load_panorama(image)
    profile = axial_profile(img, axis)
    bands, prof = find_bands(
        profile, scale, baseline_mm=baseline_mm, min_snr=min_snr, polarity=polarity
    )
    info = {
        "image": str(image),
        "shape_px": list(img.shape),
        "axis": axis,
        "mm_per_px": scale.mm_per_px,
        "tdc_px": scale.tdc_px,
        "noise_rel": prof.noise,
        "min_snr": min_snr,
    }
    if not bands:
        raise InputError(
            f"no wear bands found in {image} (axial profile of {len(profile)} px along {axis}, "
            f"noise {prof.noise:.2g} relative, none stands {min_snr:g} σ and 0.5 % out of the "
            "lighting)"
        )
    marks = []
    for b in bands:
        ex = explain_liner_position(c, b.liner_mm, tolerance_mm=0.5 * b.width_mm)
        marks.append(
            {
                "liner_mm": b.liner_mm,
                "position_mm": ex["rings"][ex["ring"]]["position_mm"],
                "width_mm": b.width_mm,
                "px": b.px,
                "polarity": b.polarity,
                "snr": b.snr,
                "ring": ex["ring"],
                "reversal": ex["reversal"],
                "reversal_distance_mm": ex["reversal_distance_mm"],
                "crank_deg": ex["crank_deg"],
                "stroke": ex["stroke"],
                "rings": ex["rings"],
            }
        )
    return marks, info
