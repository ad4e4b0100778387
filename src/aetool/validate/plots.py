"""Figures of a validation: the Fig.-19-style comparison, the recording's STFT, the model's friction.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
state, nothing shown), so that a notebook displays it once and a report saves it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aetool.signal.spectral import Spectrogram

#: crank-angle span of the comparison figure around the windows, deg
VIEW_MARGIN_DEG = 40.0


def _figure(ax: Any, size: tuple[float, float]) -> tuple[Any, Any]:
    if ax is not None:
        return ax.figure, ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.add_subplot()


def comparison_figure(result: Any, ax: Any = None, margin_deg: float | None = None) -> Any:
    """Measured AE (ensemble over cycles) versus crank angle with each event window shaded, the
    measured peak and its bootstrap interval, and the predicted asperity friction on a twin axis.

    Parameters
    ----------
    result : ValidationResult
        One recording against one model run.
    ax : matplotlib Axes, optional
        Draw into these axes; default a new figure.
    margin_deg : float, optional
        Range shown beyond the windows on each side [°]; default ``VIEW_MARGIN_DEG``.

    Returns
    -------
    matplotlib.figure.Figure
        AE RMS [the channel's unit] and |F_asperity| [N] over crank angle [°].
    """
    fig, ax = _figure(ax, (9.0, 4.2))
    m, run = result.measured, result.run
    wins = [w.window_deg for w in result.windows]
    lo = max(0.0, min(w[0] for w in wins) - (margin_deg or VIEW_MARGIN_DEG))
    hi = min(720.0, max(w[1] for w in wins) + (margin_deg or VIEW_MARGIN_DEG))
    a = m.ae.angle_deg
    sel = (a >= lo) & (a <= hi)
    unit = f" [{m.ae.unit}]" if m.ae.unit else ""
    handles = []
    handles += ax.plot(
        a[sel],
        result.ae_curve[sel],
        color="C0",
        lw=1.0,
        label=f"measured AE RMS, mean of {m.ae.n_cycles} cycles",
    )
    colors = ("C2", "C4", "C5", "C6", "C8")
    for k, w in enumerate(result.windows):
        c = colors[k % len(colors)]
        handles.append(
            ax.axvspan(
                *w.window_deg,
                color=c,
                alpha=0.18,
                label=f"window {w.window_deg[0]:g}–{w.window_deg[1]:g}° (score {w.score:.2f})",
            )
        )
        if w.present and w.measured_peak_deg is not None:
            ci = w.measured_peak_ci_deg or (w.measured_peak_deg, w.measured_peak_deg)
            handles.append(
                ax.errorbar(
                    [w.measured_peak_deg],
                    [w.measured_amplitude],
                    xerr=[[w.measured_peak_deg - ci[0]], [ci[1] - w.measured_peak_deg]],
                    fmt="v",
                    color="C0",
                    ms=7,
                    capsize=3,
                    label=f"measured peak {w.measured_peak_deg:.2f}° (95 % CI)",
                )
            )
    handles.append(ax.axvline(360.0, color="k", ls=":", lw=0.8, label="combustion TDC (360°)"))
    slaps = [a for a in run.slap_deg if lo <= a <= hi]
    for j, a in enumerate(slaps):
        line = ax.axvline(
            a,
            color="C7",
            ls="--",
            lw=0.9,
            label="piston slap impact (liner model)" if j == 0 else None,
        )
        if j == 0:
            handles.append(line)
    ax.set_xlim(lo, hi)
    ax.set_xlabel("crank angle [deg], combustion TDC at 360°")
    ax.set_ylabel(f"{m.ae.quantity}{unit}")
    ax.grid(alpha=0.3)
    tw = ax.twinx()
    th = run.crank_deg
    s2 = (th >= lo) & (th <= hi)
    handles += tw.plot(
        th[s2],
        run.friction_asperity_N[s2],
        color="C3",
        lw=1.4,
        label=f"predicted |asperity friction| ({run.model})",
    )
    for w in result.windows:
        handles += tw.plot(
            [w.predicted_peak_deg],
            [w.predicted_peak_N],
            "o",
            mfc="none",
            color="C3",
            ms=7,
            label=f"predicted peak {w.predicted_peak_deg:.1f}°",
        )
    where = "liner" if "liner" in run.dataset else "ring"
    tw.set_ylabel(f"asperity friction on the {where} |F| [N]")
    tw.set_ylim(bottom=0.0)
    ax.set_title(
        f"{m.recording_id} ({m.op.label()}) vs {run.case_name} / {run.model}: score {result.score:.2f}",
        fontsize=10,
    )
    ax.legend(handles=handles, loc="upper right", fontsize=7.5, framealpha=0.85)
    return fig


def stft_figure(measured: Any, ax: Any = None) -> Any | None:
    """The recording's mean STFT power per crank-angle bin (the signal path's product), drawn with
    :meth:`aetool.signal.spectral.Spectrogram.plot`.

    Parameters
    ----------
    measured : MeasuredAE
        The processed recording (its ``stft`` product).
    ax : matplotlib Axes, optional
        Draw into these axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure or None
        Power over crank angle [°] and frequency [Hz]; None if the store holds no STFT.
    """
    st = measured.stft
    if not st or "mean_psd" not in st:
        return None
    fig, ax = _figure(ax, (9.0, 3.8))
    angle, psd = _merge_empty_bins(
        np.asarray(st["angle_deg"], dtype=np.float64),
        np.asarray(st["mean_psd"], dtype=np.float64),
        np.asarray(st.get("segments_per_bin", np.ones(len(st["angle_deg"]))), dtype=np.float64),
    )
    rpm = (
        measured.rpm_mean
        if np.isfinite(measured.rpm_mean) and measured.rpm_mean > 0
        else (measured.op.rpm or 1.0)
    )
    spec = Spectrogram(
        power=psd.T,
        freqs_hz=np.asarray(st["freqs_hz"], dtype=np.float64),
        times_s=angle / (6.0 * rpm),
        fs_hz=measured.fs_hz,
        nperseg=int(st.get("nperseg", 0)),
        hop=int(st.get("hop", 0)),
        window=str(st.get("window", "")),
        unit=measured.ae.unit,
        angle_deg=angle,
    )
    spec.plot(axis="angle", ax=ax)
    ax.set_xlabel("crank angle [deg], combustion TDC at 360°")
    ax.set_xlim(0.0, 720.0)
    ax.set_title(
        f"{measured.recording_id}: mean STFT power over cycles per {angle[1] - angle[0]:g}° "
        f"({spec.window}, {spec.nperseg} samples, hop {spec.hop})",
        fontsize=10,
    )
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _merge_empty_bins(
    angle: np.ndarray, psd: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Merge neighbouring crank-angle bins (by the smallest factor dividing their number) until
    every bin holds at least one STFT segment; each merged bin is the segment-weighted mean.
    A short recording with a long hop leaves fine bins empty, which would draw as stripes."""
    n = angle.size
    for k in (f for f in range(1, n + 1) if n % f == 0):
        c = counts.reshape(-1, k).sum(axis=1)
        if (c > 0).all() or k == n:
            w = np.where(counts > 0, counts, 0.0)
            total = (np.nan_to_num(psd) * w[:, None]).reshape(-1, k, psd.shape[1]).sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                merged = total / c[:, None]
            return angle.reshape(-1, k).mean(axis=1), merged
    return angle, psd


def friction_figure(run: Any, ax: Any = None) -> Any:
    """The model's friction components and minimum film thickness over the whole cycle.

    Parameters
    ----------
    run : ModelRun
        One model group of a RUN.h5.
    ax : matplotlib Axes, optional
        Draw into these axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        |asperity|, |viscous| and |total| friction [N] over 0–720°, h_min on a twin axis.
    """
    fig, ax = _figure(ax, (9.0, 3.8))
    th = run.crank_deg
    handles = []
    handles += ax.plot(
        th,
        run.friction_asperity_N,
        color="C3",
        lw=1.3,
        label=f"|asperity friction| ({run.dataset})",
    )
    if "F_viscous_N" in run.series:
        handles += ax.plot(
            th, np.abs(run.series["F_viscous_N"]), color="C1", lw=1.0, label="|viscous friction|"
        )
    if "F_total_N" in run.series:
        handles += ax.plot(
            th,
            np.abs(run.series["F_total_N"]),
            color="k",
            lw=0.8,
            ls="--",
            label="|total friction|",
        )
    ax.set_xlabel("crank angle [deg], combustion TDC at 360°")
    ax.set_ylabel("friction on the ring |F| [N]")
    ax.set_xlim(0.0, 720.0)
    ax.set_xticks(np.arange(0, 721, 90))
    ax.grid(alpha=0.3)
    if "hmin_m" in run.series:
        tw = ax.twinx()
        handles += tw.plot(
            th, run.series["hmin_m"] * 1e6, color="C0", lw=0.9, ls=":", label="$h_{min}$"
        )
        tw.set_ylabel("minimum film $h_{min}$ [µm]")
        tw.set_ylim(bottom=0.0)
    ax.set_title(
        f"predicted: {run.case_name}, {run.model} model ({run.op.label()}, step {run.step_deg:g}°)",
        fontsize=10,
    )
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    return fig
