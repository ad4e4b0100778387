"""Crank-angle-domain products: per-cycle matrices (cycles × angle bins) and their statistics.

The AE envelope in crank-angle bins is computed from the **full-rate** signal: every sample
is assigned to the bin its crank angle falls in and the bin's RMS is sqrt(mean of x²) over
its samples, so no waveform is decimated (the energy is binned, not resampled; nothing
aliases). Bin boundaries are mapped to times through θ(t) (:meth:`CrankAngle.time_at`) and
to sample indices, and the sums are differences of a cumulative sum of x² over each block, so
the cost is one pass over the samples whatever the bin width.

Default bin: 0.1° (at 1800 rpm ≈ 9.3 µs ≈ 19 samples at 2 MS/s).
"""

from __future__ import annotations

import html
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal._stream import BlockStream, channel_blocks

DEFAULT_BIN_DEG = 0.1
PERCENTILES = (5, 25, 75, 95)
#: crank-angle windows marked on plots (deg): combustion TDC and the Li et al. 2017 window
MARK_TDC_DEG = 360.0
MARK_WINDOW_DEG = (375.0, 385.0)


def nan_percentiles(values: np.ndarray, q: Sequence[float]) -> np.ndarray:
    """Percentiles of each column, NaN left out: ``np.nanpercentile(values, q, axis=0)``.

    The same numbers as numpy's (its default "linear" method, the same interpolation
    formula), but vectorised: numpy runs a 1-D routine per column, ≈ 40–60 µs each, which for
    a 7200-bin cycle matrix (0.1° bins) is ≈ 0.3–0.5 s per call, most of the time it takes to
    process a short recording; this sorts the columns once.

    Parameters
    ----------
    values : ndarray, shape (n_rows, n_columns)
        The samples of each column (e.g. one row per cycle), NaN where there is none.
    q : sequence of float
        Percentiles [%], each in 0…100.

    Returns
    -------
    ndarray, shape (len(q), n_columns)
        Row ``k`` holds the ``q[k]``-th percentile of each column, in the unit of ``values``;
        NaN for a column without any value.
    """
    v = np.asarray(values, dtype=np.float64)
    fractions = np.asarray(q, dtype=np.float64) / 100.0
    out = np.full((fractions.size, v.shape[1]), np.nan)
    n = np.count_nonzero(~np.isnan(v), axis=0)
    cols = np.flatnonzero(n)
    if cols.size == 0:
        return out
    ordered = np.sort(v[:, cols], axis=0)  # NaN sorts last: a column's first n are its values
    last = n[cols] - 1
    at = np.arange(cols.size)
    for k, fraction in enumerate(fractions):
        h = last * fraction  # the "virtual index" between two order statistics
        below = np.floor(h)
        t = h - below
        i = below.astype(np.intp)
        a = ordered[i, at]
        b = ordered[np.minimum(i + 1, last), at]
        step = b - a
        # numpy's lerp: from the nearer end, so that t = 1 gives b exactly
        out[k, cols] = np.where(t >= 0.5, b - step * (1.0 - t), a + step * t)
    return out


def bins_per_cycle(bin_deg: float) -> int:
    """Number of crank-angle bins in one 720° cycle.

    Parameters
    ----------
    bin_deg : float
        Bin width [deg]; must divide 720° into a whole number of bins (to 1e-9).

    Returns
    -------
    int
        ``720 / bin_deg``.

    Raises
    ------
    InputError
        ``bin_deg`` not positive or not a divisor of 720°.
    """
    if not bin_deg > 0:
        raise InputError(f"bin_deg = {bin_deg!r}: expected > 0 deg")
    nb = round(720.0 / bin_deg)
    if nb < 1 or abs(nb * bin_deg - 720.0) > 1e-9 * 720.0:
        raise InputError(f"bin_deg = {bin_deg!r} deg: must divide 720° into a whole number of bins")
    return int(nb)


@dataclass(frozen=True)
class CycleMatrix:
    """A quantity per cycle and crank-angle bin.

    Attributes
    ----------
    values
        ``(n_cycles, n_bins)``; NaN where a bin got no sample.
    angle_deg
        Bin centres, deg (0–720).
    cycles
        Cycle numbers (cycle c spans θ ∈ [720c, 720(c+1))).
    quantity, unit
        What ``values`` holds (``"AE RMS"``, ``"pressure"``, ...) and its unit.
    bin_deg
        Bin width, deg.
    """

    values: np.ndarray
    angle_deg: np.ndarray
    cycles: np.ndarray
    quantity: str
    unit: str
    bin_deg: float
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def n_cycles(self) -> int:
        """Number of cycles (rows of ``values``)."""
        return int(self.values.shape[0])

    def ensemble(self, stat: str = "mean") -> np.ndarray:
        """A statistic over the cycles, bin by bin.

        Parameters
        ----------
        stat : str
            ``"mean"``, ``"median"``, ``"std"`` (sample, ddof 1; 0 for a single cycle) or
            ``"p<q>"`` for the q-th percentile (``"p95"``).

        Returns
        -------
        ndarray
            One value per bin, in the matrix's unit; NaN where no cycle has a value.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN bins stay NaN
            return self._ensemble(stat)

    def _ensemble(self, stat: str) -> np.ndarray:
        v = self.values
        if v.shape[0] == 0:
            return np.full(v.shape[1], np.nan)
        if stat == "mean":
            return np.nanmean(v, axis=0)
        if stat == "median":
            return nan_percentiles(v, (50.0,))[0]
        if stat == "std":
            return np.nanstd(v, axis=0, ddof=1) if v.shape[0] > 1 else np.zeros(v.shape[1])
        if stat.startswith("p"):
            try:
                q = float(stat[1:])
            except ValueError:
                q = math.nan
            if not 0.0 <= q <= 100.0:
                raise InputError(f"ensemble statistic {stat!r}: expected p<q> with q in 0…100")
            return nan_percentiles(v, (q,))[0]
        raise InputError(f"ensemble statistic {stat!r}: expected mean, median, std or p<q>")

    def stats(self) -> dict[str, np.ndarray]:
        """Mean, median, std and the percentiles in :data:`PERCENTILES`, per bin.

        Returns
        -------
        dict of str to ndarray
            ``"mean"``, ``"median"``, ``"std"`` and ``"p5"`` … ``"p95"`` (percentiles only when
            there is at least one cycle), each one value per bin in the matrix's unit.
        """
        out = {
            "mean": self.ensemble("mean"),
            "median": self.ensemble("median"),
            "std": self.ensemble("std"),
        }
        if self.n_cycles:
            pct = nan_percentiles(self.values, PERCENTILES)
            out.update({f"p{q}": row for q, row in zip(PERCENTILES, pct)})
        return out

    def window(self, lo_deg: float, hi_deg: float) -> slice:
        """The bins whose centres lie in a crank-angle window.

        Parameters
        ----------
        lo_deg : float
            Window start [deg], inclusive.
        hi_deg : float
            Window end [deg], inclusive.

        Returns
        -------
        slice
            Column slice of ``values`` (and index slice of ``angle_deg``).
        """
        i0 = int(np.searchsorted(self.angle_deg, lo_deg, side="left"))
        i1 = int(np.searchsorted(self.angle_deg, hi_deg, side="right"))
        return slice(i0, i1)

    def to_dataframe(self) -> Any:
        """Ensemble statistics per bin.

        Returns
        -------
        pandas.DataFrame
            Index ``angle_deg`` (bin centres, deg), one column per statistic of :meth:`stats`;
            ``attrs`` holds quantity, unit and the number of cycles.
        """
        import pandas as pd

        df = pd.DataFrame(self.stats(), index=pd.Index(self.angle_deg, name="angle_deg"))
        df.attrs.update({"quantity": self.quantity, "unit": self.unit, "cycles": self.n_cycles})
        return df

    def cycles_dataframe(self) -> Any:
        """The matrix itself.

        Returns
        -------
        pandas.DataFrame
            Rows indexed by cycle number, columns by bin centre (``angle_deg``, deg), values in
            the matrix's unit.
        """
        import pandas as pd

        return pd.DataFrame(
            self.values,
            index=pd.Index(self.cycles, name="cycle"),
            columns=pd.Index(np.round(self.angle_deg, 6), name="angle_deg"),
        )

    def to_tree(self) -> dict[str, Any]:
        """The matrix as a flat mapping for the store or JSON.

        Returns
        -------
        dict of str to Any
            ``values`` (float32), ``angle_deg``, ``cycles``, ``quantity``, ``unit``,
            ``bin_deg``, ``ensemble_<stat>`` arrays and the scalar attributes.
        """
        tree: dict[str, Any] = {
            "values": self.values.astype(np.float32),
            "angle_deg": self.angle_deg,
            "cycles": self.cycles,
            "quantity": self.quantity,
            "unit": self.unit,
            "bin_deg": self.bin_deg,
        }
        tree.update({f"ensemble_{k}": v for k, v in self.stats().items()})
        tree.update({k: v for k, v in self.attrs.items() if not isinstance(v, np.ndarray)})
        return tree

    def plot(
        self, ax: Any = None, xlim: tuple[float, float] | None = None, show_cycles: int = 5
    ) -> Any:
        """Ensemble mean, median and 5–95 % band versus crank angle, with 360° and the
        375–385° window marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Axes to draw into; a new figure when ``None``.
        xlim : tuple of float, optional
            Crank-angle range shown [deg]; default 0–720°.
        show_cycles : int
            Number of single cycles drawn in grey behind the statistics.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the plot.
        """
        from aetool._plotting import figure_for

        fig, ax = figure_for(ax, figsize=(9, 4))
        st = self.stats()
        a = self.angle_deg
        for i in range(min(show_cycles, self.n_cycles)):
            ax.plot(
                a, self.values[i], color="0.75", lw=0.4, label="single cycles" if i == 0 else None
            )
        if "p5" in st:
            ax.fill_between(
                a, st["p5"], st["p95"], color="C0", alpha=0.2, lw=0, label="5–95 % of cycles"
            )
        ax.plot(a, st["mean"], color="C0", lw=1.0, label=f"mean of {self.n_cycles} cycles")
        ax.plot(a, st["median"], color="C1", lw=0.8, label="median")
        ax.axvline(MARK_TDC_DEG, color="k", ls="--", lw=0.8, label="combustion TDC (360°)")
        ax.axvspan(*MARK_WINDOW_DEG, color="C3", alpha=0.15, label="375–385° window")
        ax.set_xlabel("crank angle [deg]")
        ax.set_ylabel(f"{self.quantity} [{self.unit}]" if self.unit else self.quantity)
        ax.set_xlim(*(xlim or (0.0, 720.0)))
        ax.set_title(f"{self.quantity} per {self.bin_deg:g}° bin")
        ax.legend(loc="upper right", fontsize=8)
        return fig

    def _repr_html_(self) -> str:
        m = self.ensemble("mean")
        peak = int(np.nanargmax(m)) if np.isfinite(m).any() else 0
        rows = [
            ("quantity", f"{self.quantity} [{self.unit}]"),
            ("cycles", self.n_cycles),
            ("bins", f"{self.values.shape[1]} × {self.bin_deg:g}°"),
            ("ensemble-mean peak", f"{m[peak]:.4g} at {self.angle_deg[peak]:.2f}°"),
        ]
        body = "".join(f"<tr><th>{k}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<b>CycleMatrix</b><table>{body}</table>"


class EnergyBinner:
    """Streaming consumer: sums of x² and sample counts per (cycle, angle bin).

    Feed ``(start, block)`` of a channel sampled at ``fs_hz`` from ``t0_s``; only complete
    cycles of ``crank`` are kept, or those of them in ``cycles = (first, stop)`` (a time
    block's rows).
    """

    def __init__(
        self,
        crank: Any,
        fs_hz: float,
        t0_s: float = 0.0,
        bin_deg: float = DEFAULT_BIN_DEG,
        cycles: tuple[int, int] | None = None,
    ):
        self.crank = crank
        self.fs = float(fs_hz)
        self.t0 = float(t0_s)
        self.bin_deg = float(bin_deg)
        self.nb = bins_per_cycle(bin_deg)
        self.c0 = crank.first_cycle
        self.nc = crank.n_cycles
        if cycles is not None:
            # a time block's binner: only the rows of the cycles its samples reach (an hour of
            # cycles × 7200 bins would be gigabytes per block otherwise)
            end = min(self.c0 + self.nc, int(cycles[1]))
            self.c0 = max(self.c0, int(cycles[0]))
            self.nc = max(0, end - self.c0)
        self.sum = np.zeros((self.nc, self.nb))
        self.count = np.zeros((self.nc, self.nb), dtype=np.int64)
        self.masked = np.zeros((self.nc, self.nb), dtype=bool)
        self.theta_lo = 720.0 * self.c0
        self.theta_hi = 720.0 * (self.c0 + self.nc)
        # flat (cycle, bin) range that add() has touched: a time block returns only that
        self.f_lo = self.sum.size
        self.f_hi = 0

    def partial(self) -> tuple[int, np.ndarray, np.ndarray]:
        """The sums and counts added so far, over the bins they touch (a time block's share).

        Returns
        -------
        f0 : int
            Flat index (row-major cycle × bin, from the crank angle's first complete cycle)
            of the first bin touched.
        sums : ndarray
            Sums of x² of the bins ``f0 …`` [unit²].
        counts : ndarray of int64
            Their sample counts.
        """
        lo, hi = (self.f_lo, self.f_hi) if self.f_hi > self.f_lo else (0, 0)
        shift = (self.c0 - self.crank.first_cycle) * self.nb
        sums, counts = self.sum.reshape(-1)[lo:hi].copy(), self.count.reshape(-1)[lo:hi].copy()
        return lo + shift, sums, counts

    def add_partial(self, f0: int, sums: np.ndarray, counts: np.ndarray) -> None:
        """Add another binner's :meth:`partial` (the same crank angle, channel and bins).

        Parameters
        ----------
        f0 : int
            Flat index of the first bin.
        sums : ndarray
            Sums of x² [unit²].
        counts : ndarray of int64
            Sample counts.
        """
        if sums.size:
            f0 -= (self.c0 - self.crank.first_cycle) * self.nb
            self.sum.reshape(-1)[f0 : f0 + sums.size] += sums
            self.count.reshape(-1)[f0 : f0 + counts.size] += counts
            self.f_lo = min(self.f_lo, f0)
            self.f_hi = max(self.f_hi, f0 + sums.size)

    def mask_samples(self, s0: int, s1: int) -> int:
        """Leave the bins that a run of samples falls in out of the result (NaN).

        Used for a run of missing samples, widened by the filters' reach.

        Parameters
        ----------
        s0 : int
            First sample of the run (channel sample index).
        s1 : int
            One past the last sample of the run.

        Returns
        -------
        int
            Number of bins newly masked by this call.
        """
        if self.nc == 0 or s1 <= s0:
            return 0
        ca = self.crank
        t = self.t0 + np.array([s0, s1 - 1]) / self.fs
        t = np.clip(t, ca.t_start_s, ca.t_stop_s)
        th = ca.angle_at(t)
        lo = max(float(th[0]), self.theta_lo)
        hi = min(float(th[1]), self.theta_hi)
        if hi < lo:
            return 0
        f0 = math.floor(lo / self.bin_deg) - self.c0 * self.nb
        f1 = min(math.floor(hi / self.bin_deg) - self.c0 * self.nb + 1, self.masked.size)
        flat = self.masked.reshape(-1)
        before = int(flat[f0:f1].sum())
        flat[f0:f1] = True
        return (f1 - f0) - before

    def add(self, start: int, block: np.ndarray) -> None:
        """Add one block's squared samples to the sums of the bins they fall in.

        Parameters
        ----------
        start : int
            Channel sample index of the block's first sample.
        block : ndarray
            Samples (physical unit of the channel); blocks may come in any order but must not
            overlap.
        """
        n = block.size
        if n == 0 or self.nc == 0:
            return
        ta = self.t0 + start / self.fs
        tb = self.t0 + (start + n - 1) / self.fs
        ca = self.crank
        ta_c = min(max(ta, ca.t_start_s), ca.t_stop_s)
        tb_c = min(max(tb, ca.t_start_s), ca.t_stop_s)
        th = ca.angle_at(np.array([ta_c, tb_c]))
        lo = max(float(th[0]), self.theta_lo)
        hi = min(float(th[1]), self.theta_hi)
        if not hi > lo:
            return
        g0 = math.floor(lo / self.bin_deg + 1e-9)
        g1 = min(math.ceil(hi / self.bin_deg - 1e-9), round(self.theta_hi / self.bin_deg))
        g0 = max(g0, round(self.theta_lo / self.bin_deg))
        if g1 <= g0:
            return
        edges_t = ca.time_at(np.arange(g0, g1 + 1) * self.bin_deg)
        # sample i belongs to bin b when T_b <= t_i < T_{b+1}
        s = np.ceil((edges_t - self.t0) * self.fs - 1e-9) - start
        s = np.clip(np.nan_to_num(s, nan=0.0), 0, n).astype(np.int64)
        x2 = np.square(block, dtype=np.float64)
        cs = np.empty(n + 1)
        cs[0] = 0.0
        np.cumsum(x2, out=cs[1:])
        sums = cs[s[1:]] - cs[s[:-1]]
        counts = s[1:] - s[:-1]
        # bins g0..g1-1 are contiguous in the row-major (cycle, bin) layout
        f0 = g0 - self.c0 * self.nb
        self.sum.reshape(-1)[f0 : f0 + sums.size] += sums
        self.count.reshape(-1)[f0 : f0 + counts.size] += counts
        self.f_lo = min(self.f_lo, f0)
        self.f_hi = max(self.f_hi, f0 + sums.size)

    def result(self, quantity: str = "AE RMS", unit: str = "") -> CycleMatrix:
        """RMS per (cycle, bin) of everything added so far.

        Parameters
        ----------
        quantity : str
            Name of the quantity, for labels.
        unit : str
            Unit of the samples (the RMS has the same unit).

        Returns
        -------
        CycleMatrix
            sqrt(mean x²) per complete cycle and bin; NaN for masked bins and bins without a
            sample.
        """
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(self.sum / self.count)
        rms[self.masked] = np.nan  # bins of missing samples: left out, never made up
        centres = (np.arange(self.nb) + 0.5) * self.bin_deg
        return CycleMatrix(
            rms,
            centres,
            np.arange(self.c0, self.c0 + self.nc),
            quantity,
            unit,
            self.bin_deg,
            attrs={
                "samples_per_bin_min": int(self.count.min()) if self.count.size else 0,
                "masked_bins": int(self.masked.sum()),
            },
        )


def bin_energy(
    stream: BlockStream,
    crank: Any,
    fs_hz: float,
    t0_s: float = 0.0,
    bin_deg: float = DEFAULT_BIN_DEG,
    unit: str = "",
) -> CycleMatrix:
    """AE RMS per cycle and crank-angle bin from a block stream.

    Parameters
    ----------
    stream : iterable of (int, ndarray)
        ``(start sample, block)`` pairs covering the channel.
    crank : CrankAngle
        Crank angle versus time; only its complete cycles are kept.
    fs_hz : float
        Sample rate of the channel [Hz].
    t0_s : float
        Time of sample 0 on the crank angle's time axis [s].
    bin_deg : float
        Bin width [deg]; must divide 720.
    unit : str
        Unit of the samples.

    Returns
    -------
    CycleMatrix
        RMS of the full-rate samples per (cycle, bin), in ``unit``.
    """
    binner = EnergyBinner(crank, fs_hz, t0_s, bin_deg)
    for start, block in stream:
        binner.add(start, block)
    return binner.result(unit=unit)


def speed_matrix(crank: Any, bin_deg: float = 1.0) -> CycleMatrix:
    """Instantaneous engine speed at the bin centres, per complete cycle.

    Parameters
    ----------
    crank : CrankAngle
        Crank angle versus time.
    bin_deg : float
        Bin width [deg]; must divide 720.

    Returns
    -------
    CycleMatrix
        Speed [rpm] per (cycle, bin).
    """
    nb = bins_per_cycle(bin_deg)
    centres = (np.arange(nb) + 0.5) * bin_deg
    cyc = crank.cycle_indices
    theta = 720.0 * cyc[:, None] + centres[None, :]
    rpm = crank.speed_rpm(crank.time_at(theta))
    return CycleMatrix(rpm, centres, cyc, "speed", "rpm", bin_deg)


def cycles(
    recording: Recording,
    channel: str | None = None,
    bin_deg: float | None = None,
    crank: Any = None,
    chunk_samples: int = 1 << 22,
    **crank_settings: Any,
) -> CycleMatrix:
    """Per-cycle crank-angle matrix of a channel.

    For an ``ae`` channel (the default) the RMS of the full-rate signal in each bin (default
    0.1°); for any other channel (pressure, speed, ...) its value at the bin centres after
    anti-alias low-pass filtering (default 1°; :func:`aetool.signal.resample.angle_grid`).

    Parameters
    ----------
    recording
        The recording (filter it first with :meth:`Recording.highpass` / ``.denoise``).
    channel
        Channel name; default the first ``ae`` channel.
    bin_deg
        Bin width in degrees (must divide 720).
    crank
        A :class:`~aetool.signal.crank.CrankAngle`; computed from the recording if ``None``.
    chunk_samples
        Block length when streaming.
    **crank_settings
        Passed to :func:`aetool.signal.crank.crank_angle` when ``crank`` is ``None``.

    Returns
    -------
    CycleMatrix
        AE RMS per (cycle, bin) in the channel's unit, or the channel's value at the bin
        centres.
    """
    from aetool.signal.crank import crank_angle

    ch: Channel = recording[channel] if channel is not None else recording.channel("ae")
    ca = crank if crank is not None else crank_angle(recording, **crank_settings)
    if ch.role == "ae":
        m = bin_energy(
            channel_blocks(ch, chunk_samples),
            ca,
            ch.fs_hz,
            ch.t0_s,
            DEFAULT_BIN_DEG if bin_deg is None else bin_deg,
            unit=ch.unit,
        )
        return CycleMatrix(
            m.values, m.angle_deg, m.cycles, f"AE RMS ({ch.name})", ch.unit, m.bin_deg, m.attrs
        )
    from aetool.signal.resample import angle_grid

    return angle_grid(ch, ca, 1.0 if bin_deg is None else bin_deg, chunk_samples)
