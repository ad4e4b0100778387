"""Wear bands in a liner panorama: an axial intensity profile and its peaks.

A panorama of the liner's inner surface is unrolled so that the bore axis runs along one image
axis (rows or columns). Wear bands run round the bore, so they are lines across the other axis;
scratches run along the bore axis (the direction of sliding) and lighting is uneven. Hence:

1. the axial profile is the *median* across the other axis (a scratch is a few columns of many,
   so it moves the median little, where it would move a mean);
2. uneven lighting is a slow multiplicative factor, removed by dividing by a baseline many
   band widths wide: a robust local quadratic regression that gives the bands no weight
   (see :func:`detrend`);
3. bands are peaks of that relative contrast, bright or dark, whose prominence exceeds a
   multiple of a robust noise level (the MAD of the first difference, which slow structure and
   the few bands hardly touch); their width is the full width at half prominence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from aetool.errors import InputError

# Gaussian noise: σ = 1.4826 MAD; the first difference of white noise has √2 σ
_MAD_TO_SIGMA = 1.4826
_NOISE_FLOOR = 1e-4  # relative contrast


@dataclass(frozen=True)
class PixelScale:
    """Image pixels ↔ liner position: ``liner_mm = (px − tdc_px) · mm_per_px``.

    ``liner_mm`` is measured below the top ring's TDC position; ``mm_per_px`` is negative when
    the image runs up the bore.
    """

    mm_per_px: float
    tdc_px: float

    @classmethod
    def from_refs(cls, refs: list[tuple[float, float]]) -> PixelScale:
        """Two reference marks ``(px, liner_mm)`` define scale and offset.

        Parameters
        ----------
        refs : list of (float, float)
            Exactly two marks: pixel position [px] and liner position [mm below the top
            ring's TDC position], differing in both.

        Returns
        -------
        PixelScale
            The scale [mm/px] and the pixel of the top ring's TDC position.

        Raises
        ------
        InputError
            Not two marks, or two marks at the same pixel or position.
        """
        if len(refs) != 2:
            raise InputError(f"--ref given {len(refs)} times; expected two reference marks")
        (p1, m1), (p2, m2) = refs
        if p1 == p2 or m1 == m2:
            raise InputError(
                f"--ref {p1:g} {m1:g} and --ref {p2:g} {m2:g}: the two marks must differ in "
                "pixel and in mm"
            )
        k = (m2 - m1) / (p2 - p1)
        return cls(mm_per_px=k, tdc_px=p1 - m1 / k)

    def to_mm(self, px: NDArray | float) -> NDArray | float:
        """Liner position of pixel positions.

        Parameters
        ----------
        px : float or ndarray
            Pixel position(s) along the bore axis [px].

        Returns
        -------
        float or ndarray
            ``(px − tdc_px) · mm_per_px`` [mm below the top ring's TDC position].
        """
        return (np.asarray(px, dtype=float) - self.tdc_px) * self.mm_per_px


@dataclass(frozen=True)
class Band:
    """One detected wear band."""

    px: float
    width_px: float
    liner_mm: float
    width_mm: float
    polarity: str  # "bright" or "dark"
    contrast: float  # peak relative contrast (band / local lighting − 1)
    snr: float  # prominence / noise σ


@dataclass(frozen=True)
class Profile:
    """An axial profile, its lighting baseline, relative contrast and noise level."""

    raw: NDArray
    baseline: NDArray
    contrast: NDArray
    noise: float


def load_panorama(path: str | Path) -> NDArray:
    """Read a PNG/JPEG (anything Pillow reads) as a 2-D grey image in [0, 1].

    Parameters
    ----------
    path : str or Path
        Image file.

    Returns
    -------
    ndarray, shape (rows, cols)
        Grey level [−], scaled by the image's maximum.

    Raises
    ------
    InputError
        Missing or unreadable file, or an image smaller than 3 × 3 pixels.
    """
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    try:
        with Image.open(p) as im:
            im.load()
            grey = im.convert("F") if im.mode not in ("I;16", "I") else im.convert("I")
            arr = np.asarray(grey, dtype=float)
    except FileNotFoundError:
        raise InputError(f"{p}: no such image file") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{p}: not a readable image ({exc})") from None
    if arr.ndim != 2 or min(arr.shape) < 3:
        raise InputError(f"{p}: image of shape {arr.shape} is too small for a profile")
    top = float(arr.max())
    return arr / top if top > 0 else arr


def axial_profile(image: NDArray, axis: str = "rows") -> NDArray:
    """Median intensity across the image for each position along the bore axis.

    Parameters
    ----------
    image : ndarray, shape (rows, cols)
        Grey image (:func:`load_panorama`).
    axis : {"rows", "cols"}
        ``"rows"``: the bore axis runs down the rows (one profile value per row);
        ``"cols"``: it runs along the columns.

    Returns
    -------
    ndarray
        Median grey level [−] per position along the bore axis [px].
    """
    if axis not in ("rows", "cols"):
        raise InputError(f"--axis {axis!r}: expected rows or cols")
    return np.median(image, axis=1 if axis == "rows" else 0)


def _odd(n: float) -> int:
    k = max(3, round(n))
    return k if k % 2 else k + 1


def _relative(raw: NDArray, base: NDArray) -> NDArray:
    if np.all(base > 1e-6):
        return raw / base - 1.0  # lighting multiplies the surface's reflectance
    return raw - base


def _local_quadratic(y: NDArray, w: NDArray, half: int) -> NDArray:
    """Weighted local quadratic fit of ``y`` at every sample (tricube kernel, ``half`` samples
    each side); zero weight beyond the ends makes the fit one-sided there."""
    from scipy.signal import fftconvolve

    u = np.arange(-half, half + 1, dtype=float)
    kern = (1.0 - np.abs(u / (half + 1)) ** 3) ** 3
    # S_k(i) = Σ_j w_j K(j − i)(j − i)^k is a convolution with K(m)(−m)^k
    S = [fftconvolve(w, kern * (-u) ** k, mode="same") for k in range(5)]
    T = [fftconvolve(w * y, (kern * (-u) ** k), mode="same") for k in range(3)]
    A = np.stack(
        [
            np.stack([S[0], S[1], S[2]], -1),
            np.stack([S[1], S[2], S[3]], -1),
            np.stack([S[2], S[3], S[4]], -1),
        ],
        -2,
    )
    b = np.stack(T, -1)
    A = A + np.eye(3) * 1e-12 * np.maximum(S[0], 1e-300)[:, None, None]
    return np.linalg.solve(A, b[..., None])[:, 0, 0]


def detrend(profile: NDArray, window_px: float, iterations: int = 4) -> Profile:
    """Relative contrast of a profile against its lighting baseline.

    The baseline is a robust local quadratic regression (LOESS with Tukey-biweight
    reweighting, Cleveland 1979) over ``window_px``: bands are residuals far beyond the noise,
    get zero weight and do not pull the lighting toward them, as they would pull a running
    median on a lighting slope (leaving false bands of the other sign between close bands).

    Parameters
    ----------
    profile : ndarray
        Axial intensity profile (:func:`axial_profile`).
    window_px : float
        Width of the local regression [px].
    iterations : int
        Reweighting passes.

    Returns
    -------
    Profile
        The raw profile, its baseline, the relative contrast ``raw/baseline − 1`` [−] and
        the contrast's robust noise σ [−].
    """
    raw = np.asarray(profile, dtype=float)
    n = len(raw)
    half = int(max(2, min(window_px, n) // 2))
    w = np.ones(n)
    base = raw
    for _ in range(iterations + 1):
        base = _local_quadratic(raw, w, half)
        e = raw - base
        s = float(np.median(np.abs(e))) or float(np.mean(np.abs(e)))  # noise-free: a plain image
        if s <= 0:
            break
        w = np.clip(1.0 - (e / (6.0 * s)) ** 2, 0.0, None) ** 2
    contrast = _relative(raw, base)
    d = np.diff(contrast)
    noise = _MAD_TO_SIGMA * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2.0)
    return Profile(raw=raw, baseline=base, contrast=contrast, noise=noise)


def find_bands(
    profile: NDArray,
    scale: PixelScale,
    *,
    baseline_mm: float = 15.0,
    min_snr: float = 8.0,
    min_width_mm: float = 0.1,
    min_contrast: float = 0.005,
    polarity: str = "both",
) -> tuple[list[Band], Profile]:
    """Wear bands of an axial profile, with position and width in mm.

    Parameters
    ----------
    profile : array
        Axial intensity profile (see :func:`axial_profile`).
    scale : PixelScale
        Pixel → liner position (mm below the top ring's TDC position).
    baseline_mm : float
        Width of the robust local-quadratic lighting baseline (:func:`detrend`), mm; should
        exceed about three times the widest band.
    min_snr : float
        Least band prominence in units of the profile's robust noise σ.
    min_width_mm : float
        Least band width (full width at half prominence), mm; narrower peaks are noise.
    min_contrast : float
        Least band prominence as a fraction of the local lighting (0.005: half a percent, about
        one grey level of an 8-bit image), so that a noise-free image does not turn rounding
        into bands.
    polarity : {"both", "bright", "dark"}
        Whether worn bands appear brighter, darker, or either, than the surrounding liner.

    Returns
    -------
    (list of Band, Profile)
        Bands sorted by liner position, and the detrended profile they were found in.
    """
    from scipy.signal import find_peaks, peak_widths

    if polarity not in ("both", "bright", "dark"):
        raise InputError(f"--polarity {polarity!r}: expected both, bright or dark")
    px_mm = abs(scale.mm_per_px)
    prof = detrend(profile, baseline_mm / px_mm)
    # a floor below the rounding of a 12-bit image at mid-grey: a noise-free (rendered) image
    # must not give bands an SNR of 10^12
    noise = max(prof.noise, _NOISE_FLOOR)
    bands: list[Band] = []
    # a light quadratic smoothing over about the narrowest band keeps noise spikes from
    # raising a peak's top, which would narrow its half-prominence width
    from scipy.signal import savgol_filter

    k = _odd(min_width_mm / px_mm * 2.5)
    smooth = savgol_filter(prof.contrast, k, 2) if k < len(prof.contrast) else prof.contrast
    signs = {"both": (1.0, -1.0), "bright": (1.0,), "dark": (-1.0,)}[polarity]
    for sign in signs:
        # clipped at the lighting level: otherwise the plain liner between two bright bands
        # would stand out of them as a "dark band" by their prominence
        sig = np.clip(sign * smooth, 0.0, None)
        peaks, props = find_peaks(
            sig,
            prominence=max(min_snr * noise, min_contrast),
            width=max(1.0, min_width_mm / px_mm),
            wlen=_odd(baseline_mm / px_mm),
        )
        if not len(peaks):
            continue
        widths, _, left, right = peak_widths(
            sig,
            peaks,
            rel_height=0.5,
            prominence_data=(props["prominences"], props["left_bases"], props["right_bases"]),
        )
        for k, pk in enumerate(peaks):
            centre = 0.5 * (left[k] + right[k])  # centre of the half-prominence span: sub-pixel
            bands.append(
                Band(
                    px=float(centre),
                    width_px=float(widths[k]),
                    liner_mm=float(scale.to_mm(centre)),
                    width_mm=float(widths[k] * px_mm),
                    polarity="bright" if sign > 0 else "dark",
                    contrast=float(prof.contrast[pk]),
                    snr=float(props["prominences"][k] / noise),
                )
            )
    bands.sort(key=lambda b: b.liner_mm)
    return bands, prof
