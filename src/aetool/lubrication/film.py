"""Film thickness across the ring face: ``h(x, strip, t) = h_min(t) + profile(x) + Δ(x, strip, t)``.

x runs from the ring's top edge (combustion side, x = 0) to its bottom edge (x = B). The profile
is zero at its lowest point, so h_min is the smallest film of the rigid ring. Δ is the liner's
radial deformation under the ring (positive = liner moves away from the ring); it is zero in the
original model and is an array of shape (n_d, n_strips, n_nodes) in the deformation models.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.errors import InputError


def nodes(width_m: float, n: int) -> NDArray:
    """Uniform node coordinates across the ring face.

    Parameters
    ----------
    width_m : float
        Axial height B of the ring face [m].
    n : int
        Number of nodes, both edges included.

    Returns
    -------
    ndarray, shape (n,)
        x = 0 … B [m] from the face's top edge.
    """
    return np.linspace(0.0, width_m, n)


def parabolic_profile(
    x: ArrayLike, width_m: float, crown_m: float, offset_m: float = 0.0
) -> NDArray:
    """Barrel face ``δ ((x − x_c)/(B/2))²`` with the crown point at ``x_c = B/2 + offset`` (m).

    δ is the drop from the crown point to a point B/2 away from it (the edge height of a
    symmetric ring). R = B²/(8δ) is the face radius.

    Parameters
    ----------
    x : array_like
        Positions across the face [m from its top edge].
    width_m : float
        Axial face height B [m].
    crown_m : float
        Crown height δ [m], > 0.
    offset_m : float
        Offset of the crown point from the face centre [m], toward the bottom edge if > 0;
        |offset| < B/2.

    Returns
    -------
    ndarray
        Face height above the crown point [m], shape of ``x`` (the film is h_min plus this).

    Raises
    ------
    InputError
        δ ≤ 0 or the crown point off the face.
    """
    if not crown_m > 0:
        raise InputError(
            f"ring.crown_height_um = {crown_m * 1e6:g} µm makes the film negative; expected > 0 µm"
        )
    if not abs(offset_m) < width_m / 2:
        raise InputError(
            f"ring.crown_offset_mm = {offset_m * 1e3:g} mm puts the crown off the ring face; "
            f"expected |offset| < {width_m * 500:g} mm"
        )
    xc = width_m / 2 + offset_m
    return crown_m * ((np.asarray(x, dtype=float) - xc) / (width_m / 2)) ** 2


def table_profile(x: ArrayLike, x_m: ArrayLike, h_m: ArrayLike, width_m: float) -> NDArray:
    """A measured face profile interpolated at the solver's nodes.

    Parameters
    ----------
    x : array_like
        Positions at which to evaluate the profile [m from the face's top edge].
    x_m : array_like
        Measured positions [m], strictly increasing, spanning 0 … ``width_m``.
    h_m : array_like
        Measured heights at ``x_m`` [m], ≥ 0 relative to the lowest point.
    width_m : float
        Axial face height B [m].

    Returns
    -------
    ndarray
        Face height above its lowest point [m], shape of ``x`` (shifted so its minimum is 0).

    Raises
    ------
    InputError
        The table does not span the face, is not increasing in x, or holds negative heights
        (a film below h_min).
    """
    xm = np.asarray(x_m, dtype=float)
    hm = np.asarray(h_m, dtype=float)
    if xm.ndim != 1 or xm.size != hm.size or xm.size < 3:
        raise InputError(
            "ring.profile_x_mm and ring.profile_h_um must be equal-length lists of >= 3 values"
        )
    if np.any(np.diff(xm) <= 0):
        raise InputError("ring.profile_x_mm must be strictly increasing")
    if xm[0] > 1e-12 or xm[-1] < width_m - 1e-12:
        raise InputError(
            f"ring.profile_x_mm spans {xm[0] * 1e3:g}–{xm[-1] * 1e3:g} mm; expected 0–{width_m * 1e3:g} mm "
            "(the ring face)"
        )
    if np.any(hm < 0):
        raise InputError(
            f"ring.profile_h_um has a value {hm.min() * 1e6:g} µm that makes the film negative; "
            "expected heights >= 0 µm above the lowest point"
        )
    prof = np.interp(np.asarray(x, dtype=float), xm, hm)
    return prof - prof.min()
