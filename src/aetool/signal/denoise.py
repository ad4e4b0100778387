"""Wavelet denoising (PyWavelets) and multi-resolution analysis of AE signals.

Shrinkage of the detail coefficients of a discrete wavelet transform (``pywt.wavedec``), the
approximation left as it is, then ``pywt.waverec``:

* thresholds: ``"VisuShrink"`` (universal, σ·sqrt(2 ln n), Donoho & Johnstone 1994),
  ``"BayesShrink"`` (σ² / σ_x per level, Chang, Yu & Vetterli 2000) and ``"SureShrink"``
  (Donoho & Johnstone 1995, hybrid: the threshold minimising Stein's unbiased risk estimate per
  level, falling back to the universal threshold where the level is sparse);
* rules: ``"soft"``, ``"hard"``, ``"garrote"`` (``pywt.threshold``);
* noise σ by the median absolute deviation of the detail coefficients / 0.6745, either per
  level (``sigma_mode = "level"``, the default: AE noise after a high-pass is not white, so
  each band gets its own σ) or from the finest level only (``"finest"``, the convention of
  ``skimage.restoration.denoise_wavelet``, which this module then reproduces to rounding for
  VisuShrink and BayesShrink, soft and hard).

Long signals are denoised in overlapping blocks (:func:`denoise_blocks`): blocks start on the
``2**level`` grid (the DWT is shift-variant only off that grid) and carry margins of
``2·(filter length − 1)·2**level`` samples each side, beyond the reach of the boundary
extension at every level. With a fixed threshold the chunked result therefore equals the
one-shot transform to rounding; with estimated thresholds σ and the thresholds are estimated
per block (a block is ``chunk_samples`` long, seconds of signal), which follows slow changes of
the noise floor — a deliberate, documented difference from one global estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pywt

from aetool.errors import InputError
from aetool.recording import Recording
from aetool.signal._stream import BlockStream, array_blocks, channel_blocks, collect, overlap_map

METHODS = ("VisuShrink", "BayesShrink", "SureShrink")
MODES = ("soft", "hard", "garrote")
SIGMA_MODES = ("level", "finest")
#: Φ⁻¹(0.75): MAD of a standard normal
_MAD_NORMAL = 0.6744897501960817


@dataclass(frozen=True)
class DenoiseSettings:
    """Wavelet denoising settings (see the module notes).

    Parameters
    ----------
    wavelet
        PyWavelets name of an orthogonal wavelet (``"sym4"``, ``"db4"``, ...).
    level
        Decomposition levels; ``None``: as many as the signal allows, less 3 (skimage's default).
    method, mode, sigma_mode
        Threshold rule, shrinkage, and how the noise σ is estimated.
    sigma
        Known noise σ (signal unit), overriding the estimate.
    threshold
        A fixed threshold for every level (signal unit), overriding ``method``.
    """

    wavelet: str = "sym4"
    level: int | None = 5
    method: str = "BayesShrink"
    mode: str = "soft"
    sigma_mode: str = "level"
    sigma: float | None = None
    threshold: float | None = None

    def __post_init__(self) -> None:
        if self.wavelet not in pywt.wavelist(kind="discrete"):
            raise InputError(
                f"denoise wavelet = {self.wavelet!r}: not a discrete PyWavelets wavelet"
            )
        if not pywt.Wavelet(self.wavelet).orthogonal:
            raise InputError(
                f"denoise wavelet = {self.wavelet!r}: thresholding needs an orthogonal wavelet"
            )
        if self.level is not None and not 1 <= int(self.level) <= 20:
            raise InputError(f"denoise level = {self.level!r}: expected 1–20")
        if self.method not in METHODS:
            raise InputError(
                f"denoise method = {self.method!r}: expected one of {', '.join(METHODS)}"
            )
        if self.mode not in MODES:
            raise InputError(f"denoise mode = {self.mode!r}: expected one of {', '.join(MODES)}")
        if self.sigma_mode not in SIGMA_MODES:
            raise InputError(
                f"denoise sigma_mode = {self.sigma_mode!r}: expected 'level' or 'finest'"
            )
        if self.sigma is not None and not self.sigma > 0:
            raise InputError(f"denoise sigma = {self.sigma!r}: expected > 0 (signal unit)")
        if self.threshold is not None and not self.threshold >= 0:
            raise InputError(f"denoise threshold = {self.threshold!r}: expected ≥ 0 (signal unit)")
        if self.method == "SureShrink" and self.mode != "soft":
            raise InputError(
                f"denoise mode = {self.mode!r}: SureShrink's risk estimate is for soft thresholding"
            )


# ---------------------------------------------------------------------- noise and thresholds


def mad_sigma(coeffs: np.ndarray) -> float:
    """Noise σ from detail coefficients: median(|d|) / 0.6745, zeros excluded (as skimage).

    Parameters
    ----------
    coeffs : ndarray
        Detail coefficients of one DWT level (signal unit).

    Returns
    -------
    float
        Robust estimate of the noise standard deviation (signal unit); 0 when every
        coefficient is 0.
    """
    d = np.abs(coeffs)  # our own copy: partitioned in place below (np.median would copy again)
    nonzero = np.count_nonzero(d)
    if nonzero == 0:
        return 0.0
    if nonzero != d.size:
        d = d[d != 0]
    k = d.size // 2
    if d.size % 2:
        d.partition(k)
        median = d[k]
    else:
        d.partition((k - 1, k))
        median = (d[k - 1] + d[k]) / 2
    return float(median / _MAD_NORMAL)


def universal_threshold(sigma: float, n: int) -> float:
    """VisuShrink (universal) threshold σ·sqrt(2 ln n).

    Parameters
    ----------
    sigma : float
        Noise standard deviation (signal unit).
    n : int
        Length of the signal (samples).

    Returns
    -------
    float
        Threshold (signal unit).
    """
    return float(sigma * math.sqrt(2.0 * math.log(n)))


def bayes_threshold(coeffs: np.ndarray, sigma: float) -> float:
    """BayesShrink threshold σ² / sqrt(max(mean(d²) − σ², eps)) (skimage's form).

    Parameters
    ----------
    coeffs : ndarray
        Detail coefficients of one level (signal unit).
    sigma : float
        Noise standard deviation at that level (signal unit).

    Returns
    -------
    float
        Threshold (signal unit); large when the level holds little beyond the noise.
    """
    var = sigma * sigma
    dvar = float(np.mean(coeffs * coeffs))
    return float(var / math.sqrt(max(dvar - var, np.finfo(np.float64).eps)))


def sure_threshold(coeffs: np.ndarray, sigma: float) -> float:
    """SureShrink hybrid threshold (Donoho & Johnstone 1995), in the coefficients' unit.

    On ``x = d/σ`` (n values): SURE(t) = n − 2·#{|x_i| ≤ t} + Σ min(x_i², t²), minimised over
    t ∈ {|x_i|} by one sort and cumulative sums (O(n log n)), capped at the universal
    threshold sqrt(2 ln n). Sparsity test: if (Σx² − n)/n ≤ (log₂ n)^{3/2}/sqrt(n), the level
    is too sparse for SURE to be reliable and the universal threshold is used.

    Parameters
    ----------
    coeffs : ndarray
        Detail coefficients of one level (signal unit).
    sigma : float
        Noise standard deviation at that level (signal unit).

    Returns
    -------
    float
        Threshold (signal unit); 0 for an empty level or σ ≤ 0.
    """
    n = coeffs.size
    if n == 0 or sigma <= 0:
        return 0.0
    x = coeffs / sigma
    t_univ = math.sqrt(2.0 * math.log(max(n, 2)))
    s2 = (float(np.dot(x, x)) - n) / n
    gamma = math.log2(max(n, 2)) ** 1.5 / math.sqrt(n)
    if s2 <= gamma:
        return float(sigma * t_univ)
    a = np.sort(np.abs(x))
    a2 = a * a
    k = np.arange(1, n + 1)
    # threshold t = a[k-1]: k values are ≤ t, their squares sum to cumsum; the rest contribute t²
    risk = n - 2.0 * k + np.cumsum(a2) + (n - k) * a2
    best = int(np.argmin(risk))
    t_sure = float(a[best])
    return float(sigma * min(t_sure, t_univ))


def sure_risk(x: np.ndarray, t: float) -> float:
    """Stein's unbiased risk estimate of soft thresholding unit-σ data at a threshold.

    Parameters
    ----------
    x : ndarray
        Coefficients divided by the noise σ (dimensionless).
    t : float
        Threshold, in units of σ.

    Returns
    -------
    float
        SURE(t) = n − 2·#{|x_i| ≤ t} + Σ min(x_i², t²) (dimensionless, summed over ``x``).
    """
    return float(x.size - 2.0 * np.count_nonzero(np.abs(x) <= t) + np.sum(np.minimum(x * x, t * t)))


def _levels(n: int, wavelet: pywt.Wavelet, level: int | None) -> int:
    max_level = pywt.dwt_max_level(n, wavelet.dec_len)
    if level is None:
        return max(max_level - 3, 1)
    return max(1, min(int(level), max(max_level, 1)))


def level_thresholds(
    details: Sequence[np.ndarray], n: int, settings: DenoiseSettings
) -> tuple[list[float], list[float]]:
    """Per-level thresholds and noise σ.

    Parameters
    ----------
    details : sequence of ndarray
        Detail coefficients ordered coarsest → finest (as ``wavedec`` returns them after the
        approximation), signal unit.
    n : int
        Length of the transformed signal (samples), for the universal threshold.
    settings : DenoiseSettings
        Threshold rule, σ estimate and overrides.

    Returns
    -------
    thresholds : list of float
        One threshold per level (signal unit), coarsest → finest.
    sigmas : list of float
        The noise σ used at each level (signal unit).
    """
    if settings.sigma is not None:
        sigmas = [float(settings.sigma)] * len(details)
    elif settings.sigma_mode == "finest":
        sigmas = [mad_sigma(details[-1])] * len(details)
    else:
        sigmas = [mad_sigma(d) for d in details]
    if settings.threshold is not None:
        return [float(settings.threshold)] * len(details), sigmas
    if settings.method == "VisuShrink":
        th = [universal_threshold(s, n) for s in sigmas]
    elif settings.method == "BayesShrink":
        th = [bayes_threshold(d, s) for d, s in zip(details, sigmas)]
    else:
        th = [sure_threshold(d, s) for d, s in zip(details, sigmas)]
    return th, sigmas


# ---------------------------------------------------------------------- one-shot


def wavelet_denoise(
    x: np.ndarray, settings: DenoiseSettings | None = None, **kwargs: Any
) -> np.ndarray:
    """Denoise a 1-D signal in one transform.

    Parameters
    ----------
    x : ndarray
        Signal (any unit; integers are converted to float64).
    settings : DenoiseSettings, optional
        Settings; built from ``kwargs`` when ``None``.
    **kwargs
        :class:`DenoiseSettings` fields.

    Returns
    -------
    ndarray
        Denoised signal, same length, unit and (floating) dtype as ``x``.
    """
    y, _ = wavelet_denoise_info(x, settings, **kwargs)
    return y


def wavelet_denoise_info(
    x: np.ndarray, settings: DenoiseSettings | None = None, **kwargs: Any
) -> tuple[np.ndarray, dict[str, Any]]:
    """:func:`wavelet_denoise`, also returning what it used.

    Parameters
    ----------
    x : ndarray
        Signal (any unit; integers are converted to float64).
    settings : DenoiseSettings, optional
        Settings; built from ``kwargs`` when ``None``.
    **kwargs
        :class:`DenoiseSettings` fields.

    Returns
    -------
    y : ndarray
        Denoised signal, same length and unit as ``x``.
    info : dict
        ``"level"`` (levels used), ``"thresholds"`` and ``"sigmas"`` per level, coarsest →
        finest, in the signal's unit.
    """
    s = settings if settings is not None else DenoiseSettings(**kwargs)
    x = np.asarray(x)
    if x.ndim != 1:
        raise InputError(f"denoise: expected a 1-D signal, got shape {x.shape}")
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    w = pywt.Wavelet(s.wavelet)
    level = _levels(x.size, w, s.level)
    coeffs = pywt.wavedec(x, w, level=level)
    th, sig = level_thresholds(coeffs[1:], x.size, s)
    # pywt divides by |coefficient|: exact zeros (digital silence, a masked dropout) are fine
    # for the result but would print a division warning
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        out = [coeffs[0]] + [
            pywt.threshold(d, value=t, mode=s.mode) for d, t in zip(coeffs[1:], th)
        ]
    y = pywt.waverec(out, w)[: x.size]
    return y.astype(x.dtype, copy=False), {"level": level, "thresholds": th, "sigmas": sig}


# ---------------------------------------------------------------------- streamed


def block_margin(wavelet: str, level: int) -> int:
    """Overlap each side of a block beyond which a DWT's boundary effects do not reach.

    Parameters
    ----------
    wavelet : str
        PyWavelets wavelet name.
    level : int
        Decomposition depth.

    Returns
    -------
    int
        Margin in samples, 2·(filter length − 1)·2^level.
    """
    return 2 * (pywt.Wavelet(wavelet).dec_len - 1) * (1 << level)


def block_grid(n_total: int, settings: DenoiseSettings, core: int) -> tuple[int, int]:
    """The block length and margin :func:`denoise_blocks` uses (both on the DWT's grid).

    Parameters
    ----------
    n_total : int
        Length of the whole signal, samples.
    settings : DenoiseSettings
        The settings (wavelet and level).
    core : int
        Requested block length, samples.

    Returns
    -------
    core : int
        Samples per block (``core`` rounded up to a multiple of 2^level).
    margin : int
        Overlap each side, samples (:func:`block_margin`, rounded up the same way).
    """
    w = pywt.Wavelet(settings.wavelet)
    level = _levels(min(n_total, core), w, settings.level)
    align = 1 << level
    margin = block_margin(settings.wavelet, level)
    return -(-core // align) * align, -(-margin // align) * align


def denoise_blocks(
    stream: BlockStream,
    n_total: int,
    settings: DenoiseSettings | None = None,
    core: int = 1 << 22,
    first: int = 0,
    emit: tuple[int, int] | None = None,
) -> BlockStream:
    """Denoise a block stream in overlapping blocks (see the module notes).

    Parameters
    ----------
    stream : iterable of (int, ndarray)
        ``(start sample, block)`` pairs covering the signal in order.
    n_total : int
        Length of the whole signal (samples).
    settings : DenoiseSettings, optional
        Settings (default :class:`DenoiseSettings`); the level is fixed once for all blocks.
    core : int
        Samples produced per block; each is transformed with :func:`block_margin` either side.
    first : int
        Sample index of the stream's first sample (a time block of a longer signal).
    emit : (int, int) or None
        Only the output within ``[emit[0], emit[1])`` is computed (default all): the blocks
        the whole-signal run transforms there, from the same windows (see
        :func:`aetool.signal._stream.overlap_map` for the samples the stream must cover).

    Returns
    -------
    iterator of (int, ndarray)
        Denoised ``(start sample, block)`` pairs, same unit as the input.
    """
    s = settings if settings is not None else DenoiseSettings()
    w = pywt.Wavelet(s.wavelet)
    level = _levels(min(n_total, core), w, s.level)
    fixed = DenoiseSettings(**{**s.__dict__, "level": level})
    margin = block_margin(s.wavelet, level)

    def func(window: np.ndarray, a: int, n: int) -> np.ndarray:
        return wavelet_denoise(window, fixed)

    return overlap_map(
        stream, n_total, func, core=core, margin=margin, align=1 << level, first=first, emit=emit
    )


def denoise_array(
    x: np.ndarray,
    settings: DenoiseSettings | None = None,
    chunk_samples: int = 1 << 22,
    **kwargs: Any,
) -> np.ndarray:
    """Denoise an array in overlapping blocks, as a long recording is streamed.

    Parameters
    ----------
    x : ndarray
        Signal (any unit).
    settings : DenoiseSettings, optional
        Settings; built from ``kwargs`` when ``None``.
    chunk_samples : int
        Block length (samples).
    **kwargs
        :class:`DenoiseSettings` fields.

    Returns
    -------
    ndarray
        Denoised signal (float64), same length and unit as ``x``.
    """
    s = settings if settings is not None else DenoiseSettings(**kwargs)
    x = np.asarray(x)
    return collect(
        denoise_blocks(array_blocks(x, chunk_samples), x.shape[0], s, core=chunk_samples),
        x.shape[0],
    )


def denoise_recording(
    recording: Recording,
    channels: Sequence[str] | None = None,
    chunk_samples: int = 1 << 22,
    out: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> Recording:
    """Wavelet-denoise the AE channel(s); returns a new recording.

    Parameters
    ----------
    recording
        Source recording (not modified).
    channels
        Channel names; default every ``ae`` channel.
    chunk_samples
        Block length (samples); blocks overlap by :func:`block_margin`.
    out
        Optional ``{name: writable array}`` for results larger than memory.
    **kwargs
        :class:`DenoiseSettings` fields (``wavelet``, ``level``, ``method``, ``mode``,
        ``sigma_mode``, ``sigma``, ``threshold``).

    Returns
    -------
    Recording
        A new recording whose denoised channels hold physical values (scale 1, offset 0), with
        the step and its parameters added to the history.
    """
    s = DenoiseSettings(**kwargs)
    names = list(channels) if channels is not None else [c.name for c in recording.by_role("ae")]
    if not names:
        recording.channel("ae")
    new = dict(recording.channels)
    for name in names:
        ch = recording[name]
        target = None if out is None else out.get(name)
        data = np.empty(ch.n_samples) if target is None else target
        for start, block in denoise_blocks(
            channel_blocks(ch, chunk_samples), ch.n_samples, s, core=chunk_samples
        ):
            data[start : start + block.size] = block
        new[name] = ch.with_data(data, scale=1.0, offset=0.0)
    params = {
        **s.__dict__,
        "channels": names,
        "chunk_samples": chunk_samples,
        "pywavelets": pywt.__version__,
    }
    return recording.with_channels(new, step="denoise", parameters=params)


# ---------------------------------------------------------------------- multi-resolution analysis


@dataclass(frozen=True)
class MultiResolution:
    """Band-limited components of a signal (each DWT level reconstructed alone).

    ``components[0]`` is the approximation A_L, ``components[i]`` (i ≥ 1) the detail
    D_{L−i+1}; they sum to the signal. ``bands_hz[i]`` is the nominal (ideal-filter) band of
    component i: D_j covers fs/2^(j+1)–fs/2^j, A_L covers 0–fs/2^(L+1).
    """

    components: np.ndarray
    bands_hz: tuple[tuple[float, float], ...]
    labels: tuple[str, ...]
    fs_hz: float
    wavelet: str

    def energy(self) -> np.ndarray:
        """Energy (sum of squares) of each component.

        Returns
        -------
        ndarray
            One value per component, in the signal's unit squared × samples.
        """
        return np.einsum("ij,ij->i", self.components, self.components)

    def to_dataframe(self) -> Any:
        """One row per component: its label, nominal band and energy.

        Returns
        -------
        pandas.DataFrame
            Columns ``component``, ``f_lo_Hz``, ``f_hi_Hz`` (nominal band, Hz), ``energy``
            (see :meth:`energy`) and ``energy_fraction`` (of the total).
        """
        import pandas as pd

        e = self.energy()
        return pd.DataFrame(
            {
                "component": self.labels,
                "f_lo_Hz": [b[0] for b in self.bands_hz],
                "f_hi_Hz": [b[1] for b in self.bands_hz],
                "energy": e,
                "energy_fraction": e / max(e.sum(), 1e-300),
            }
        )

    def plot(self, max_samples: int = 20000) -> Any:
        """Each component in its own panel, versus time in ms.

        Parameters
        ----------
        max_samples : int
            Samples shown from the start (long signals are cut for readability).

        Returns
        -------
        matplotlib.figure.Figure
            One panel per component, labelled with its band.
        """
        from aetool._plotting import new_figure

        k = self.components.shape[0]
        fig, axes = new_figure(k, 1, figsize=(8, 1.4 * k + 0.6), sharex=True, squeeze=False)
        n = min(self.components.shape[1], max_samples)
        t_ms = np.arange(n) / self.fs_hz * 1e3
        for ax, comp, lab, (lo, hi) in zip(axes[:, 0], self.components, self.labels, self.bands_hz):
            ax.plot(t_ms, comp[:n], lw=0.6, label=f"{lab}: {lo / 1e3:.0f}–{hi / 1e3:.0f} kHz")
            ax.legend(loc="upper right", fontsize=7)
            ax.set_ylabel("amplitude")
        axes[-1, 0].set_xlabel("time [ms]")
        fig.suptitle(f"wavelet multi-resolution analysis ({self.wavelet})")
        return fig

    def _repr_html_(self) -> str:
        return "<b>MultiResolution</b>" + self.to_dataframe().to_html(index=False)


def wavelet_mra(
    x: np.ndarray, fs_hz: float, wavelet: str = "sym4", level: int = 5
) -> MultiResolution:
    """Multi-resolution decomposition (``pywt.mra``, DWT) with the frequency band of each part.

    Parameters
    ----------
    x : ndarray
        Signal (any unit).
    fs_hz : float
        Sample rate [Hz], for the bands.
    wavelet : str
        PyWavelets wavelet name.
    level : int
        Decomposition depth (reduced to what the length allows).

    Returns
    -------
    MultiResolution
        The components (summing to ``x``), their nominal bands [Hz] and labels.
    """
    x = np.asarray(x, dtype=np.float64)
    w = pywt.Wavelet(wavelet)
    level = _levels(x.size, w, level)
    comps = pywt.mra(x, w, level=level, transform="dwt")
    bands = [(0.0, fs_hz / 2 ** (level + 1))]
    labels = [f"A{level}"]
    for j in range(level, 0, -1):
        bands.append((fs_hz / 2 ** (j + 1), fs_hz / 2**j))
        labels.append(f"D{j}")
    return MultiResolution(np.asarray(comps), tuple(bands), tuple(labels), float(fs_hz), wavelet)
