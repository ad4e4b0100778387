"""Short-time Fourier transforms (``scipy.signal.ShortTimeFFT``) on time and crank-angle axes.

One function serves measured AE (MHz, streamed in blocks) and model outputs (friction force
versus time or crank angle, in memory), so that e.g. the liner-mode band (≈ 1000–1600 Hz,
Li et al. 2017 §2) is read the same way from both.

Scaling: ``scale_to="psd"`` with a one-sided, doubled spectrum (``fft_mode="onesided2X"``), so
a column's ``Σ PSD·Δf`` is the mean power of the windowed segment (V² for a signal in V) and
:meth:`Spectrogram.band_energy` integrates PSD over a band.

Streaming: segments are computed from a buffer that holds at most one block plus one window;
segment *p* (centred at sample ``p·hop``) is computed once all its samples are buffered, so a
chunked run returns exactly the segments (and values) of a one-shot ``ShortTimeFFT.stft``,
including the zero-padded ones at both ends.

Crank-angle axis: each segment's centre time is mapped through θ(t); the angle spectrogram is
the per-bin mean over cycles of the segments whose centres fall in a bin (default 1°).
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal as sps

from aetool.errors import InputError
from aetool.recording import Recording
from aetool.signal._stream import BlockStream, array_blocks
from aetool.signal.angle import CycleMatrix, bins_per_cycle


def make_stft(
    fs_hz: float, nperseg: int = 1024, hop: int | None = None, window: str = "hann"
) -> sps.ShortTimeFFT:
    """A ``ShortTimeFFT`` with PSD scaling (one-sided, doubled).

    Parameters
    ----------
    fs_hz : float
        Sample rate [Hz].
    nperseg : int
        Segment (window) length [samples], ≥ 8.
    hop : int, optional
        Step between segments [samples], 1 … ``nperseg``; default ``nperseg`` (no overlap).
    window : str
        A ``scipy.signal.get_window`` name.

    Returns
    -------
    scipy.signal.ShortTimeFFT
        Transform whose ``|S|²`` is the PSD [unit²/Hz] of each windowed segment.

    Raises
    ------
    InputError
        A segment shorter than 8 samples, a hop outside 1 … ``nperseg`` or an unknown window.
    """
    if int(nperseg) < 8:
        raise InputError(f"stft nperseg = {nperseg!r}: expected ≥ 8 samples")
    hop = int(nperseg) if hop is None else int(hop)
    if not 1 <= hop <= nperseg:
        raise InputError(f"stft hop = {hop!r}: expected 1 ≤ hop ≤ nperseg = {nperseg} samples")
    try:
        win = sps.get_window(window, int(nperseg))
    except ValueError as exc:
        raise InputError(f"stft window = {window!r}: {exc}") from None
    # phase_shift=None: no per-segment np.roll (the phase is irrelevant to |S|², and the roll
    # dominated the cost)
    return sps.ShortTimeFFT(
        win, hop, float(fs_hz), fft_mode="onesided2X", scale_to="psd", phase_shift=None
    )


class StftStream:
    """Push-style STFT over consecutive blocks: :meth:`add` each block, then :meth:`finish`.

    Both return ``(p, power)`` for the segments completed so far (``p`` may be empty):
    segment indices (centre sample ``p·hop``) and ``|S|²`` as ``(n_freq, len(p))`` float32
    (PSD, unit²/Hz). The segments and values are those of one ``sft.stft`` over the whole
    signal of ``n_total`` samples.

    A time block of a longer signal asks for the segments ``p_range = (p0, p1)`` only and
    feeds the samples from ``first`` (at or before segment ``p0``'s first sample, or 0) up to
    segment ``p1 − 1``'s last one or the end: the segments and values are those of the
    whole-signal transform.
    """

    def __init__(
        self,
        sft: sps.ShortTimeFFT,
        n_total: int,
        p_range: tuple[int, int] | None = None,
        first: int = 0,
    ):
        self.sft = sft
        self.n_total = int(n_total)
        self.p_next = sft.p_min if p_range is None else int(p_range[0])
        self.p_end = sft.p_max(self.n_total) if p_range is None else int(p_range[1])
        self.buf = np.empty(0)
        self.b0 = int(first)

    def _compute(self, p0: int, p1: int) -> tuple[np.ndarray, np.ndarray]:
        sft, h, m = self.sft, self.sft.hop, self.sft.m_num
        first = (
            np.arange(p0, p1) * h - sft.m_num_mid - self.b0
        )  # buffer index of each segment's start
        inside = np.flatnonzero((first >= 0) & (first + m <= self.buf.size))
        if inside.size == 0:
            return np.arange(p0, p1), self._stft_power(p0, p1)
        i0, i1 = int(inside[0]), int(inside[-1]) + 1
        parts = []
        if i0 > 0:  # segments reaching before the signal: sft's own zero padding
            parts.append(self._stft_power(p0, p0 + i0))
        parts.append(self._frames_power(first[i0], i1 - i0))
        if i1 < p1 - p0:
            parts.append(self._stft_power(p0 + i1, p1))
        return np.arange(p0, p1), parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def _stft_power(self, p0: int, p1: int) -> np.ndarray:
        h = self.sft.hop
        buf, b0 = self.buf, self.b0
        if b0 % h:  # a time block's stream off the hop grid: zeros before it put it on
            buf, b0 = np.concatenate((np.zeros(b0 % h, dtype=buf.dtype), buf)), b0 - b0 % h
        s = self.sft.stft(buf, p0=p0 - b0 // h, p1=p1 - b0 // h)
        power = np.empty(s.shape, dtype=np.float32)
        np.square(s.real, out=power, casting="same_kind")
        power += np.square(s.imag).astype(np.float32)
        return power

    def _frames_power(self, start: int, count: int) -> np.ndarray:
        """|S|² of ``count`` whole segments from buffer index ``start``, all in one FFT call.

        ``ShortTimeFFT.stft`` transforms segment by segment in Python (≈ 20 µs each, which
        dominated the signal path); segments that lie wholly inside the buffer are the same
        windowed FFT done as one 2-D ``rfft``, with the window (already scaled to PSD by
        ``scale_to``) and the ``onesided2X`` doubling of ``sft``. Tests check it equals
        ``sft.stft``.
        """
        from scipy import fft

        sft, h, m = self.sft, self.sft.hop, self.sft.m_num
        frames = np.lib.stride_tricks.sliding_window_view(
            self.buf[start : start + (count - 1) * h + m], m
        )[::h]
        spec = fft.rfft(frames * sft.win.astype(frames.dtype, copy=False), n=sft.mfft, axis=-1)
        power = np.empty((spec.shape[1], spec.shape[0]), dtype=np.float32)
        np.square(spec.real.T, out=power, casting="same_kind")
        power += np.square(spec.imag.T).astype(np.float32)
        # onesided2X with PSD scaling: every bin but DC (and Nyquist for an even FFT) counts twice
        power[1 : (None if sft.mfft % 2 else -1)] *= 2.0
        return power

    def add(self, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take the next block and return the segments it completes.

        Parameters
        ----------
        block : ndarray
            The next consecutive samples of the signal (any length).

        Returns
        -------
        p : ndarray of int
            Indices of the completed segments (centre sample ``p·hop``); may be empty.
        power : ndarray of float32
            Their PSD, ``(n_freq, len(p))`` [unit²/Hz].
        """
        sft = self.sft
        h, m, mid = sft.hop, sft.m_num, sft.m_num_mid
        self.buf = np.concatenate((self.buf, block)) if self.buf.size else np.asarray(block)
        buf_end = self.b0 + self.buf.size
        out = (np.empty(0, dtype=np.int64), np.empty((sft.f.size, 0), dtype=np.float32))
        if buf_end >= self.n_total:
            return out  # the end: finish() computes the rest with sft's own zero padding
        p_hi = min((buf_end - (m - mid)) // h, self.p_end - 1)  # last segment fully buffered
        if p_hi >= self.p_next:
            out = self._compute(self.p_next, p_hi + 1)
            self.p_next = p_hi + 1
        new_b0 = max(0, self.p_next * h - mid)
        new_b0 -= new_b0 % h
        if new_b0 > self.b0:
            self.buf = self.buf[new_b0 - self.b0 :]
            self.b0 = new_b0
        return out

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The remaining segments, once all ``n_total`` samples have been added.

        Returns
        -------
        p : ndarray of int
            Indices of the last segments, up to those that reach past the end (zero-padded
            as ``ShortTimeFFT.stft`` pads them).
        power : ndarray of float32
            Their PSD, ``(n_freq, len(p))`` [unit²/Hz].

        Raises
        ------
        RuntimeError
            The blocks added do not sum to ``n_total`` samples.
        """
        end = self.b0 + self.buf.size
        sft = self.sft
        if end < self.n_total and (self.p_end - 1) * sft.hop - sft.m_num_mid + sft.m_num <= end:
            # a time block: its last segment lies wholly before the signal's end
            out = (np.empty(0, dtype=np.int64), np.empty((sft.f.size, 0), dtype=np.float32))
            if self.p_end > self.p_next:
                out = self._compute(self.p_next, self.p_end)
                self.p_next = self.p_end
            return out
        if end != self.n_total:
            raise RuntimeError(
                f"stft: stream gave {self.b0 + self.buf.size} samples, expected {self.n_total}"
            )
        if self.p_end > self.p_next:
            out = self._compute(self.p_next, self.p_end)
            self.p_next = self.p_end
            return out
        return np.empty(0, dtype=np.int64), np.empty((self.sft.f.size, 0), dtype=np.float32)


def stft_segments(
    stream: BlockStream, n_total: int, sft: sps.ShortTimeFFT
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Power spectra of every STFT segment of a block stream, in order (see :class:`StftStream`).

    Parameters
    ----------
    stream : iterable of (int, ndarray)
        ``(start sample, block)`` pairs covering the signal in order.
    n_total : int
        Samples in the whole signal.
    sft : scipy.signal.ShortTimeFFT
        The transform (see :func:`make_stft`).

    Yields
    ------
    p : ndarray of int
        Segment indices (centre sample ``p·hop``).
    power : ndarray of float32
        Their PSD, ``(n_freq, len(p))`` [unit²/Hz].
    """
    st = StftStream(sft, n_total)
    for _, block in stream:
        p, power = st.add(block)
        if p.size:
            yield p, power
    p, power = st.finish()
    if p.size:
        yield p, power


@dataclass(frozen=True)
class Spectrogram:
    """PSD over segments on a time axis, optionally mapped to crank angle.

    Attributes
    ----------
    power
        ``(n_freq, n_segments)`` PSD, unit²/Hz.
    freqs_hz, times_s
        Frequencies and segment-centre times.
    angle_deg
        Unwrapped crank angle at the segment centres (``None`` without a crank angle).
    unit
        Unit of the analysed signal.
    """

    power: np.ndarray
    freqs_hz: np.ndarray
    times_s: np.ndarray
    fs_hz: float
    nperseg: int
    hop: int
    window: str
    unit: str = ""
    angle_deg: np.ndarray | None = None
    attrs: dict[str, Any] = field(default_factory=dict)

    def band_energy(self, f_lo_hz: float, f_hi_hz: float) -> np.ndarray:
        """Power in a frequency band, segment by segment: ∫ PSD df over [f_lo, f_hi].

        Parameters
        ----------
        f_lo_hz : float
            Lower band edge [Hz], inclusive.
        f_hi_hz : float
            Upper band edge [Hz], inclusive.

        Returns
        -------
        ndarray
            Mean power of each segment in the band [unit²] (for a sine of amplitude A
            inside it: A²/2).

        Raises
        ------
        InputError
            No frequency bin lies in the band.
        """
        sel = (self.freqs_hz >= f_lo_hz) & (self.freqs_hz <= f_hi_hz)
        if not sel.any():
            raise InputError(
                f"band {f_lo_hz:g}–{f_hi_hz:g} Hz: no frequency bin of this spectrogram in it"
            )
        df = self.freqs_hz[1] - self.freqs_hz[0]
        return self.power[sel].sum(axis=0, dtype=np.float64) * df

    def to_dataframe(self) -> Any:
        """The spectrogram in long format.

        Returns
        -------
        pandas.DataFrame
            One row per (segment, frequency): ``time_s`` [s], ``freq_Hz`` [Hz], ``psd``
            [unit²/Hz] and, with a crank angle, ``angle_deg`` [deg, unwrapped].
        """
        import pandas as pd

        nf, ns = self.power.shape
        data = {
            "time_s": np.repeat(self.times_s, nf),
            "freq_Hz": np.tile(self.freqs_hz, ns),
            "psd": self.power.T.reshape(-1),
        }
        if self.angle_deg is not None:
            data["angle_deg"] = np.repeat(self.angle_deg, nf)
        return pd.DataFrame(data)

    def plot(self, axis: str = "time", ax: Any = None, db: bool = True) -> Any:
        """Spectrogram image versus time (``axis="time"``) or crank angle (``"angle"``).

        On the angle axis only the segments with a crank angle are drawn: segments before the
        first or after the last resolved tooth have none (NaN), and their times would give the
        image no edges.

        Parameters
        ----------
        axis : {"time", "angle"}
            Horizontal axis: time [s] or unwrapped crank angle [deg] (combustion TDCs marked).
        ax : matplotlib Axes, optional
            Axes to draw into; a new figure when ``None``.
        db : bool
            Colour scale in dB re 1 unit²/Hz rather than linear PSD.

        Returns
        -------
        matplotlib.figure.Figure
            The figure, with a labelled colour bar.
        """
        from aetool._plotting import figure_for

        if axis not in ("time", "angle"):
            raise InputError(f"spectrogram plot axis = {axis!r}: expected 'time' or 'angle'")
        power = self.power
        if axis == "angle":
            if self.angle_deg is None:
                raise InputError(
                    "spectrogram has no crank-angle axis (computed without a crank angle)"
                )
            ok = np.isfinite(self.angle_deg)
            if ok.sum() < 2:
                raise InputError(
                    f"spectrogram: {int(ok.sum())} of {ok.size} segments have a crank angle; "
                    "need 2 to plot on the angle axis"
                )
            x, power, xlabel = self.angle_deg[ok], power[:, ok], "crank angle [deg, unwrapped]"
        else:
            x, xlabel = self.times_s, "time [s]"
        fig, ax = figure_for(ax, figsize=(9, 4))
        z = 10 * np.log10(np.maximum(power, 1e-30)) if db else power
        mesh = ax.pcolormesh(x, self.freqs_hz / 1e3, z, shading="nearest")
        unit = self.unit or "unit"
        fig.colorbar(mesh, ax=ax, label=f"PSD [dB re 1 {unit}²/Hz]" if db else f"PSD [{unit}²/Hz]")
        if axis == "angle":
            tdcs = range(math.ceil((x[0] - 360) / 720), math.floor((x[-1] - 360) / 720) + 1)
            for j, k in enumerate(tdcs):
                ax.axvline(
                    360 + 720 * k,
                    color="w",
                    ls="--",
                    lw=0.7,
                    label="combustion TDC" if j == 0 else None,
                )
            if len(tdcs):
                ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("frequency [kHz]")
        ax.set_title(f"STFT {self.window} {self.nperseg}/{self.hop} @ {self.fs_hz:g} Hz")
        return fig

    def _repr_html_(self) -> str:
        rows = [
            ("segments", self.power.shape[1]),
            ("frequencies", f"{self.power.shape[0]} up to {self.freqs_hz[-1]:g} Hz"),
            ("window", f"{self.window}, {self.nperseg} samples, hop {self.hop}"),
            ("time span", f"{self.times_s[0]:.6f}–{self.times_s[-1]:.6f} s"),
        ]
        body = "".join(f"<tr><th>{k}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<b>Spectrogram</b><table>{body}</table>"


def stft_of_series(
    values: np.ndarray,
    fs_hz: float,
    nperseg: int = 256,
    hop: int | None = None,
    window: str = "hann",
    t0_s: float = 0.0,
    unit: str = "",
    chunk_samples: int = 1 << 22,
) -> Spectrogram:
    """Spectrogram of any uniformly sampled series (AE block, model friction force, ...).

    Parameters
    ----------
    values
        Samples.
    fs_hz
        Sample rate, Hz.
    nperseg
        Segment length [samples] (cut to the series' length).
    hop
        Step between segments [samples]; default ``nperseg // 4``.
    window
        A ``scipy.signal.get_window`` name.
    t0_s
        Time of the first sample [s].
    unit
        Unit of the samples (the PSD is in unit²/Hz).
    chunk_samples
        Block length [samples] of the streamed transform.

    Returns
    -------
    Spectrogram
        PSD per segment [unit²/Hz], with segment-centre times [s].
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size < 2:
        raise InputError(f"stft: expected a 1-D series of ≥ 2 samples, got shape {values.shape}")
    nperseg = min(int(nperseg), values.size)
    sft = make_stft(fs_hz, nperseg, max(1, nperseg // 4) if hop is None else hop, window)
    ps, pw = [], []
    for p, power in stft_segments(array_blocks(values, chunk_samples), values.size, sft):
        ps.append(p)
        pw.append(power)
    p = np.concatenate(ps)
    return Spectrogram(
        np.concatenate(pw, axis=1),
        sft.f,
        t0_s + p * sft.hop / fs_hz,
        float(fs_hz),
        sft.m_num,
        sft.hop,
        window,
        unit,
    )


def angle_series_to_time(
    angle_deg: np.ndarray, values: np.ndarray, rpm: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """A series sampled uniformly in crank angle at constant ``rpm`` as a time series.

    Parameters
    ----------
    angle_deg : ndarray
        Crank angles [deg], uniformly spaced and increasing.
    values : ndarray
        The series at those angles (any unit).
    rpm : float
        Engine speed [rpm], > 0.

    Returns
    -------
    t_s : ndarray
        Times [s], ``(θ − θ₀)/(6·rpm)``.
    values : ndarray
        The values (float64).
    fs_hz : float
        Equivalent sample rate [Hz], ``6·rpm/Δθ``.

    Raises
    ------
    InputError
        Unequal lengths, fewer than 2 samples, rpm ≤ 0 or non-uniform angle steps.
    """
    a = np.asarray(angle_deg, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if a.shape != v.shape or a.size < 2:
        raise InputError("angle_series_to_time: angle and values must be 1-D of equal length ≥ 2")
    if not rpm > 0:
        raise InputError(f"angle_series_to_time: rpm = {rpm!r}: expected > 0")
    step = np.diff(a)
    d = float(np.median(step))
    if not d > 0 or np.max(np.abs(step - d)) > 1e-6 * max(d, 1e-12) + 1e-9:
        raise InputError("angle_series_to_time: crank angles are not uniformly spaced")
    return (a - a[0]) / (6.0 * rpm), v, 6.0 * rpm / d


class AngleSpectrum:
    """Streaming consumer of STFT segments: mean PSD per crank-angle bin over cycles, and
    band energies per (cycle, bin).

    Parameters
    ----------
    crank
        :class:`~aetool.signal.crank.CrankAngle`.
    sft
        The ``ShortTimeFFT`` used.
    t0_s
        Time of sample 0 of the analysed channel.
    bin_deg
        Angle bin, deg.
    bands_hz
        ``[(f_lo, f_hi), ...]`` bands whose energy is kept per cycle.
    cycles
        Cycles ``[first, stop)`` whose band energies are kept (a time block's rows); default
        every complete cycle.
    """

    def __init__(
        self,
        crank: Any,
        sft: sps.ShortTimeFFT,
        t0_s: float = 0.0,
        bin_deg: float = 1.0,
        bands_hz: Sequence[Sequence[float]] = (),
        cycles: tuple[int, int] | None = None,
    ):
        self.crank = crank
        self.sft = sft
        self.t0 = float(t0_s)
        self.bin_deg = float(bin_deg)
        self.nb = bins_per_cycle(bin_deg)
        self.c0 = crank.first_cycle
        self.nc = crank.n_cycles
        if cycles is not None:  # a time block's: the rows of the cycles it reaches only
            end = min(self.c0 + self.nc, int(cycles[1]))
            self.c0 = max(self.c0, int(cycles[0]))
            self.nc = max(0, end - self.c0)
        nf = sft.f.size
        self.psd_sum = np.zeros((self.nb, nf))
        self.psd_count = np.zeros(self.nb, dtype=np.int64)
        self.bands = [(float(lo), float(hi)) for lo, hi in bands_hz]
        df = sft.delta_f
        self.band_sel = []
        for lo, hi in self.bands:
            sel = (sft.f >= lo) & (sft.f <= hi)
            if not sel.any():
                raise InputError(
                    f"stft band {lo:g}–{hi:g} Hz: no frequency bin in it (fs = {sft.fs:g} Hz)"
                )
            self.band_sel.append(sel)
        self.df = df
        self.band_sum = np.zeros((len(self.bands), self.nc, self.nb))
        self.band_count = np.zeros((self.nc, self.nb), dtype=np.int64)

    def add(self, p: np.ndarray, power: np.ndarray) -> None:
        """Assign segments to the (cycle, bin) their centre's crank angle falls in.

        Parameters
        ----------
        p : ndarray of int
            Segment indices in time order (centre sample ``p·hop`` after ``t0_s``).
        power : ndarray
            Their PSD, ``(n_freq, len(p))`` [unit²/Hz]; segments outside the complete cycles
            are ignored.
        """
        t = self.t0 + p * self.sft.hop / self.sft.fs
        theta = self.crank.angle_at(t)
        ok = np.isfinite(theta)
        cyc = np.floor(np.where(ok, theta, 0.0) / 720.0).astype(np.int64) - self.c0
        ok &= (cyc >= 0) & (cyc < self.nc)
        if not ok.any():
            return
        idx = np.flatnonzero(ok)
        th = theta[idx]
        cyc = cyc[idx]
        k = np.minimum(
            ((th - 720.0 * (cyc + self.c0)) / self.bin_deg).astype(np.int64), self.nb - 1
        )
        flat = cyc * self.nb + k  # non-decreasing: segments are in time order
        starts = np.flatnonzero(np.concatenate(([True], flat[1:] != flat[:-1])))
        ucell = flat[starts]
        counts = np.diff(np.concatenate((starts, [flat.size])))
        pw = power if idx.size == power.shape[1] else power[:, idx]
        sums = np.add.reduceat(pw, starts, axis=1).T.astype(np.float64)  # (cells, freqs)
        uk = ucell % self.nb
        uc = ucell // self.nb
        # the same bin recurs once per cycle in a block: sum per bin first (np.add.at on rows
        # of 513 frequencies is slow), then one fancy-indexed add over unique bins
        order = np.argsort(uk, kind="stable")
        uk_sorted = uk[order]
        first = np.flatnonzero(np.concatenate(([True], uk_sorted[1:] != uk_sorted[:-1])))
        bins = uk_sorted[first]
        self.psd_sum[bins] += np.add.reduceat(sums[order], first, axis=0)
        self.psd_count[bins] += np.add.reduceat(counts[order], first)
        for b, sel in enumerate(self.band_sel):
            e = sums[:, sel].sum(axis=1) * self.df
            self.band_sum[b, uc, uk] += e
        self.band_count[uc, uk] += counts

    def partial(self) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
        """The sums added so far (a time block's share, for :meth:`add_partial`).

        Returns
        -------
        tuple
            PSD sums per bin ``(bins, freqs)`` [unit²/Hz], segments per bin, the row of the
            first cycle kept (counted from the crank angle's first complete cycle),
            band-energy sums ``(bands, cycles, bins)`` [unit²] and segments per (cycle, bin).
        """
        row = self.c0 - self.crank.first_cycle
        return self.psd_sum, self.psd_count, row, self.band_sum, self.band_count

    def add_partial(
        self,
        psd_sum: np.ndarray,
        psd_count: np.ndarray,
        row: int,
        band_sum: np.ndarray,
        band_count: np.ndarray,
    ) -> None:
        """Add another consumer's :meth:`partial` (same crank angle, transform and bins).

        Parameters
        ----------
        psd_sum : ndarray
            PSD sums per bin ``(bins, freqs)`` [unit²/Hz].
        psd_count : ndarray of int64
            Segments per bin.
        row : int
            Row of its first cycle, counted from the crank angle's first complete cycle.
        band_sum : ndarray
            Band-energy sums ``(bands, cycles, bins)`` [unit²].
        band_count : ndarray of int64
            Segments per (cycle, bin).
        """
        self.psd_sum += psd_sum
        self.psd_count += psd_count
        r0 = row - (self.c0 - self.crank.first_cycle)
        rows = band_count.shape[0]
        self.band_sum[:, r0 : r0 + rows] += band_sum
        self.band_count[r0 : r0 + rows] += band_count

    def result(self, unit: str = "") -> dict[str, Any]:
        """The angle-domain spectrum of everything added so far.

        Parameters
        ----------
        unit : str
            Unit of the analysed signal.

        Returns
        -------
        dict of str to Any
            ``angle_deg`` (bin centres, deg), ``freqs_hz`` [Hz], ``mean_psd`` ``(bins, freqs)``
            [unit²/Hz] averaged over cycles, ``segments_per_bin`` and ``bands``: one
            :class:`CycleMatrix` of band energy [unit²] per requested band.
        """
        centres = (np.arange(self.nb) + 0.5) * self.bin_deg
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_psd = self.psd_sum / self.psd_count[:, None]
            bands = [
                CycleMatrix(
                    self.band_sum[b] / self.band_count,
                    centres,
                    np.arange(self.c0, self.c0 + self.nc),
                    f"band energy {lo / 1e3:g}–{hi / 1e3:g} kHz",
                    f"{unit}²" if unit else "",
                    self.bin_deg,
                    {"f_lo_Hz": lo, "f_hi_Hz": hi},
                )
                for b, (lo, hi) in enumerate(self.bands)
            ]
        return {
            "angle_deg": centres,
            "freqs_hz": self.sft.f,
            "mean_psd": mean_psd,
            "segments_per_bin": self.psd_count,
            "bands": bands,
        }


def stft_recording(
    recording: Recording,
    channel: str | None = None,
    crank: Any = None,
    start_s: float | None = None,
    stop_s: float | None = None,
    nperseg: int = 1024,
    hop: int | None = None,
    window: str = "hann",
    chunk_samples: int = 1 << 22,
    with_angle: bool = True,
) -> Spectrogram:
    """Spectrogram of a channel (default the AE channel) over ``[start_s, stop_s)``.

    The segment times are mapped to crank angle when ``crank`` is given, or, with
    ``with_angle``, computed from the recording (``None`` angle where that fails is not
    silent: the error is raised).

    Parameters
    ----------
    recording : Recording
        The recording.
    channel : str, optional
        Channel name; default the ``ae`` channel.
    crank : CrankAngle, optional
        Crank angle for the angle axis.
    start_s : float, optional
        Start of the analysed span [s after the recording start].
    stop_s : float, optional
        End of the span [s], exclusive.
    nperseg : int
        Segment length [samples].
    hop : int, optional
        Step between segments [samples]; default ``nperseg``.
    window : str
        A ``scipy.signal.get_window`` name.
    chunk_samples : int
        Block length [samples] read at a time.
    with_angle : bool
        Decode the crank angle from the recording's encoder when ``crank`` is not given.

    Returns
    -------
    Spectrogram
        PSD per segment [unit²/Hz] with times [s] and, when available, crank angles [deg].
    """
    ch = recording[channel] if channel is not None else recording.channel("ae")
    i0 = 0 if start_s is None else max(0, round((start_s - ch.t0_s) * ch.fs_hz))
    i1 = ch.n_samples if stop_s is None else min(ch.n_samples, round((stop_s - ch.t0_s) * ch.fs_hz))
    if i1 - i0 < 2:
        raise InputError(f"channel {ch.name!r}: no samples in {start_s}–{stop_s} s")
    sft = make_stft(ch.fs_hz, min(nperseg, i1 - i0), hop, window)
    n = i1 - i0

    def blocks() -> BlockStream:
        for s in range(i0, i1, chunk_samples):
            e = min(i1, s + chunk_samples)
            yield s - i0, ch.values(s, e)

    ps, pw = [], []
    for p, power in stft_segments(blocks(), n, sft):
        ps.append(p)
        pw.append(power)
    p = np.concatenate(ps)
    t = ch.t0_s + (i0 + p * sft.hop) / ch.fs_hz
    ca = crank
    if ca is None and with_angle and (recording.has_role("encoder") or recording.has_role("angle")):
        from aetool.signal.crank import crank_angle

        ca = crank_angle(recording)
    angle = None if ca is None else ca.angle_at(t)
    return Spectrogram(
        np.concatenate(pw, axis=1), sft.f, t, ch.fs_hz, sft.m_num, sft.hop, window, ch.unit, angle
    )
