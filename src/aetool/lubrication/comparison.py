"""The three lubrication models side by side (``aetool simulate CASE --model all``).

:class:`ModelComparison` holds one :class:`SimulationResult` per model and draws the paper's
comparison figures: h_min and friction over the cycle (Figs. 9–12), enlarged views near
combustion TDC (Fig. 13) and the STFT of the friction force (Fig. 15). :func:`band_energy`
measures Fig. 15's reading: the energy of the friction in a frequency band over part of the
cycle.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from aetool.lubrication.result import SimulationResult

COLORS = {"original": "0.25", "improved1": "C0", "improved2": "C3"}
LABELS = {
    "original": "original (rigid liner)",
    "improved1": "improved 1 (deformation)",
    "improved2": "improved 2 (deformation + local stress factors)",
}


def friction_stft(
    res: SimulationResult,
    series: str = "F_total_N",
    window_s: float = 4e-3,
    hop_s: float = 2.5e-4,
    highpass_hz: float | None = 500.0,
    values: NDArray | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """STFT power of a friction series over one cycle.

    The cycle is periodic, so the series is extended by one cycle either side before the
    transform: frames near 0° and 720° see real neighbours, not zero padding. The slow
    part of the friction (the stroke's own shape, tens of N) is removed first by a zero-phase
    4th-order Butterworth high-pass at ``highpass_hz``: otherwise its leakage through the
    window's sidelobes, not oscillations, fills a band a kilohertz up. Hann window of
    ``window_s``, hop ``hop_s`` (scipy's ShortTimeFFT, power spectral density scaling).
    ``values`` replaces the series (e.g. the difference of two models on the same grid).

    Parameters
    ----------
    res : SimulationResult
        One model's cycle (its crank grid and engine speed set the sampling rate).
    series : str
        RUN.h5 name of the force series [N] (default the total friction on the liner side).
    window_s : float
        Length of the Hann window [s].
    hop_s : float
        Hop between frames [s].
    highpass_hz : float or None
        Corner of the high-pass applied first [Hz]; None or 0 for none.
    values : ndarray, shape (n_steps,), optional
        Force values [N] to use instead of ``series``.

    Returns
    -------
    crank_deg : ndarray, shape (n_frames,)
        Crank angle of each frame centre [°], 0–720.
    f_hz : ndarray, shape (n_freq,)
        Frequency of each bin [Hz].
    power : ndarray, shape (n_freq, n_frames)
        Power spectral density [N²/Hz].
    """
    from scipy.signal import ShortTimeFFT, butter, sosfiltfilt
    from scipy.signal.windows import hann

    y = np.nan_to_num(res.series(series) if values is None else values, nan=0.0)
    step = float(res.crank_deg[1] - res.crank_deg[0])
    rpm = res.case.engine.rpm
    fs = 6.0 * rpm / step  # samples per second
    n = y.size
    ext = np.concatenate([y, y, y])
    if highpass_hz:
        ext = sosfiltfilt(butter(4, highpass_hz, "highpass", fs=fs, output="sos"), ext)
    nper = max(8, round(window_s * fs))
    hop = max(1, round(hop_s * fs))
    sft = ShortTimeFFT(hann(nper, sym=False), hop=hop, fs=fs, scale_to="psd")
    S = sft.spectrogram(ext - ext.mean())
    t_idx = sft.t(ext.size) * fs  # frame centres in samples of ext
    keep = (t_idx >= n) & (t_idx < 2 * n)
    crank = (t_idx[keep] - n) * step
    return crank, sft.f, S[:, keep]


def band_energy(
    res: SimulationResult,
    band_hz: tuple[float, float] = (1000.0, 1600.0),
    window_deg: tuple[float, float] = (380.0, 520.0),
    series: str = "F_total_N",
    values: NDArray | None = None,
) -> float:
    """Energy of a friction series in a frequency band over a crank window (N²·s).

    The STFT power (:func:`friction_stft`, high-passed at 500 Hz) summed over the band's bins
    and the frames centred in the window, times the bin width and the hop. The default is
    Fig. 15's reading: the 1000–1600 Hz band at mid power stroke.

    Parameters
    ----------
    res : SimulationResult
        One model's cycle.
    band_hz : (float, float)
        Frequency band, low and high edge [Hz].
    window_deg : (float, float)
        Crank window of the frame centres [°] (0–720, combustion TDC at 360).
    series : str
        RUN.h5 name of the force series [N].
    values : ndarray, optional
        Force values [N] to use instead of ``series``.

    Returns
    -------
    float
        Band energy [N²·s]; NaN when no bin or frame falls inside.
    """
    crank, f, S = friction_stft(res, series, values=values)
    fb = (f >= band_hz[0]) & (f <= band_hz[1])
    tw = (crank >= window_deg[0]) & (crank <= window_deg[1])
    if not fb.any() or not tw.any():
        return float("nan")
    df = float(f[1] - f[0])
    hop_s = float(np.median(np.diff(crank))) / (6.0 * res.case.engine.rpm)
    return float(S[np.ix_(fb, tw)].sum() * df * hop_s)


@dataclass
class ModelComparison:
    """Several models of one case (usually original, improved1, improved2)."""

    results: Sequence[SimulationResult]

    def __iter__(self) -> Iterator[SimulationResult]:
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)

    def __getitem__(self, model: str) -> SimulationResult:
        for r in self.results:
            if r.model == model:
                return r
        raise KeyError(f"no model {model!r} (has {', '.join(self.models)})")

    @property
    def models(self) -> list[str]:
        """Model names in run order (``original``, ``improved1``, ``improved2``)."""
        return [r.model for r in self.results]

    @property
    def case(self) -> Any:
        """The :class:`~aetool.lubrication.case.Case` all models ran (that of the first)."""
        return self.results[0].case

    def summary(self) -> list[dict[str, Any]]:
        """One ``models[i]`` entry of ``aetool simulate --json`` per model.

        Returns
        -------
        list of dict
            :meth:`SimulationResult.summary` of each model, in run order.
        """
        return [r.summary() for r in self.results]

    def to_dataframe(self) -> Any:
        """Tidy per-step results of all models: one row per (model, crank_deg).

        Returns
        -------
        pandas.DataFrame
            A ``model`` column, ``crank_deg`` [°] and the columns of
            :meth:`SimulationResult.to_dataframe` (units in the names).
        """
        import pandas as pd

        frames = []
        for r in self.results:
            df = r.to_dataframe().reset_index()
            df.insert(0, "model", r.model)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)

    def to_hdf5(self, path: str | Path, force: bool = False) -> Path:
        """Write all models into one RUN.h5 (``/original``, ``/improved1``, ``/improved2``).

        Parameters
        ----------
        path : str or Path
            Output file, written atomically.
        force : bool
            Replace an existing RUN.h5.

        Returns
        -------
        Path
            The written file.
        """
        from aetool.lubrication.runfile import write_run

        return write_run(path, list(self.results), force=force)

    # ---- figures ----------------------------------------------------------------------------
    def plot(self, tdc_window: tuple[float, float] = (330.0, 430.0)) -> Any:
        """The paper's comparison (Figs. 12–13): h_min and total friction of every model over
        the cycle, and an enlarged view of the viscous and asperity friction near combustion
        TDC.

        Parameters
        ----------
        tdc_window : (float, float)
            Crank range of the enlarged views [°].

        Returns
        -------
        matplotlib.figure.Figure
            h_min [µm] and total friction [N] over 0–720°, asperity and viscous friction [N]
            in ``tdc_window`` (converged steps only).
        """
        fig = _figure(figsize=(11, 10))
        gs = fig.add_gridspec(3, 2)
        ax_h = fig.add_subplot(gs[0, :])
        ax_f = fig.add_subplot(gs[1, :], sharex=ax_h)
        ax_a = fig.add_subplot(gs[2, 0])
        ax_v = fig.add_subplot(gs[2, 1], sharex=ax_a)
        for r in self.results:
            c = COLORS.get(r.model, None)
            lab = LABELS.get(r.model, r.model)
            ok = r.converged
            th = r.crank_deg
            h = np.where(ok, r.hmin * 1e6, np.nan)
            ax_h.plot(th, h, color=c, lw=1.0, label=lab)
            ax_f.plot(th, np.where(ok, r.friction_total, np.nan), color=c, lw=0.9, label=lab)
            m = (th >= tdc_window[0]) & (th <= tdc_window[1])
            ax_a.plot(
                th[m], np.where(ok, r.friction_asperity, np.nan)[m], color=c, lw=1.1, label=lab
            )
            ax_v.plot(
                th[m], np.where(ok, r.friction_viscous, np.nan)[m], color=c, lw=1.1, label=lab
            )
        ax_h.set_ylabel("minimum film $h_{min}$ (µm)")
        ax_h.set_ylim(0, None)
        ax_f.set_ylabel("total friction (N)\nliner side, + toward crank")
        ax_f.set_xlabel("crank angle (°), combustion TDC at 360°")
        for a in (ax_h, ax_f):
            a.set_xlim(0, 720)
            a.set_xticks(np.arange(0, 721, 90))
            for tdc in (0, 360, 720):
                a.axvline(tdc, color="0.5", lw=0.7, ls=":")
            a.grid(True, alpha=0.3)
        for a, what in ((ax_a, "asperity"), (ax_v, "viscous (liner side)")):
            a.axvspan(375, 385, color="C1", alpha=0.15, label="375–385° window")
            a.axvline(360, color="0.5", lw=0.7, ls=":")
            a.set_xlim(*tdc_window)
            a.set_xlabel("crank angle (°)")
            a.set_ylabel(f"{what} friction (N)")
            a.grid(True, alpha=0.3)
        ax_h.legend(loc="upper right", fontsize=8)
        ax_a.legend(loc="lower left", fontsize=7)
        eng = self.case.engine
        fig.suptitle(
            f"{self.case.name}: three ring–liner models, {eng.rpm:g} rpm / {eng.torque:g} N·m "
            "(enlarged near combustion TDC below)",
            fontsize=11,
        )
        return fig

    def plot_stft(self, model: str = "improved2", fmax_hz: float = 4000.0) -> Any:
        """STFT of a model's total friction over the cycle (Fig. 15), the 1000–1600 Hz band at
        mid power stroke outlined; the friction itself underneath.

        Parameters
        ----------
        model : str
            Which model's friction (``original``, ``improved1``, ``improved2``).
        fmax_hz : float
            Highest frequency shown [Hz].

        Returns
        -------
        matplotlib.figure.Figure
            The spectrogram [dB re 1 N²/Hz] over crank angle and frequency, the total
            friction [N] below.
        """
        r = self[model]
        crank, f, S = friction_stft(r)
        fig = _figure(figsize=(10, 7))
        ax_s, ax_f = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
        keep = f <= fmax_hz
        db = 10 * np.log10(np.maximum(S[keep], 1e-12))
        im = ax_s.pcolormesh(
            crank,
            f[keep],
            db,
            shading="nearest",
            cmap="viridis",
            vmin=np.percentile(db, 5),
            vmax=db.max(),
        )
        fig.colorbar(im, ax=ax_s, label="power (dB re 1 N²/Hz), friction high-passed at 500 Hz")
        ax_s.add_patch(_rect(380, 1000, 140, 600))
        ax_s.text(382, 1650, "1000–1600 Hz, mid power stroke", color="w", fontsize=8)
        ax_s.set_ylabel("frequency (Hz)")
        ax_f.plot(
            r.crank_deg,
            r.friction_total,
            color=COLORS.get(model, "C0"),
            lw=0.8,
            label=LABELS.get(model, model),
        )
        ax_f.set_xlabel("crank angle (°), combustion TDC at 360°")
        ax_f.set_ylabel("total friction (N)")
        ax_f.set_xlim(0, 720)
        ax_f.set_xticks(np.arange(0, 721, 90))
        ax_f.grid(True, alpha=0.3)
        ax_f.legend(loc="lower right", fontsize=8)
        eng = self.case.engine
        fig.suptitle(
            f"STFT of the friction force, {LABELS.get(model, model)}, "
            f"{eng.rpm:g} rpm / {eng.torque:g} N·m",
            fontsize=11,
        )
        return fig

    def _repr_html_(self) -> str:
        import html

        head = (
            "<tr><th>model</th><th>h_min min (µm)</th><th>viscous peak (N)</th>"
            "<th>asperity peak (N) at °</th><th>friction power (W)</th><th>failed steps</th>"
            "<th>run time (s)</th></tr>"
        )
        rows = []
        for s in self.summary():
            rows.append(
                f"<tr><td>{html.escape(s['model'])}</td><td>{s['hmin_um']['min']:.3f}</td>"
                f"<td>{s['friction_N']['viscous_peak']:.2f}</td>"
                f"<td>{s['friction_N']['asperity_peak']:.2f} at {s['asperity_peak_deg']:g}</td>"
                f"<td>{s['friction_power_mean_W']:.1f}</td><td>{s['failed_steps']}</td>"
                f"<td>{s['seconds']:.1f}</td></tr>"
            )
        cap = html.escape(f"ModelComparison: {self.case.name}")
        return f"<table><caption>{cap}</caption>{head}{''.join(rows)}</table>"


def _rect(x: float, y: float, w: float, h: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, edgecolor="w", lw=1.2, ls="--")


def _figure(figsize: tuple[float, float]) -> Any:
    # an empty figure laid out by the caller, shown once in a notebook (aetool._plotting)
    from matplotlib.figure import Figure

    from aetool._plotting import register_figure

    return register_figure(Figure(figsize=figsize, layout="constrained"))
