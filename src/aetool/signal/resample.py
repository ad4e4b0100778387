"""Low-rate channels (pressure, speed, ...) onto the crank-angle grid, anti-aliased.

A crank-angle grid of Δθ degrees is, at speed n rpm, a sampling at ``6·n/Δθ`` samples per
second. Where a channel is sampled faster than that at the recording's highest speed, it is
first low-passed by a zero-phase FIR (``scipy.signal.firwin``, applied with
``scipy.signal.oaconvolve`` in overlapping blocks) at 0.4 × the grid's equivalent rate, then
interpolated linearly at the bin-centre times. Channels sampled slower than the grid need no
filter: linear interpolation does not alias.
"""

from __future__ import annotations

import numpy as np
from scipy import signal as sps

from aetool.recording import Channel
from aetool.signal._stream import channel_blocks, overlap_map
from aetool.signal.angle import CycleMatrix, bins_per_cycle


def antialias_taps(fs_hz: float, grid_rate_hz: float) -> np.ndarray | None:
    """FIR anti-alias low-pass for a channel going onto a coarser crank-angle grid.

    Parameters
    ----------
    fs_hz : float
        Sample rate of the channel [Hz].
    grid_rate_hz : float
        Rate of the grid in equivalent samples per second at the highest speed [Hz].

    Returns
    -------
    ndarray or None
        Linear-phase FIR taps (odd length, cutoff 0.4 × the grid rate), or ``None`` when the
        channel is not faster than the grid.
    """
    if fs_hz <= grid_rate_hz:
        return None
    cutoff = 0.4 * grid_rate_hz
    ratio = fs_hz / grid_rate_hz
    numtaps = int(8 * ratio) | 1  # odd: linear phase with an integer delay
    return sps.firwin(max(numtaps, 31), cutoff, fs=fs_hz)


def angle_grid(
    channel: Channel, crank, bin_deg: float = 1.0, chunk_samples: int = 1 << 22
) -> CycleMatrix:
    """Values of ``channel`` at the centres of the crank-angle bins of every complete cycle.

    Parameters
    ----------
    channel
        Channel to resample (its physical values).
    crank
        :class:`~aetool.signal.crank.CrankAngle`.
    bin_deg
        Bin width (deg).
    chunk_samples
        Block length.

    Returns
    -------
    CycleMatrix
        ``(cycles, bins)``, NaN where the channel does not cover a bin centre.
    """
    nb = bins_per_cycle(bin_deg)
    centres = (np.arange(nb) + 0.5) * bin_deg
    cyc = crank.cycle_indices
    t_target = crank.time_at(720.0 * cyc[:, None] + centres[None, :]).reshape(-1)
    out = np.full(t_target.size, np.nan)
    _, rpm = crank.revolution_rpm()
    grid_rate = 6.0 * float(np.max(rpm)) * 1.05 / bin_deg
    taps = antialias_taps(channel.fs_hz, grid_rate)
    stream = channel_blocks(channel, chunk_samples)
    if taps is not None:
        half = taps.size // 2

        def lowpass(window: np.ndarray, a: int, n: int) -> np.ndarray:
            # odd-symmetric edge extension keeps the level at the channel's ends
            pad_l = 2 * window[0] - window[half:0:-1] if a == 0 else np.empty(0)
            pad_r = (
                2 * window[-1] - window[-2 : -half - 2 : -1]
                if a + window.size == n
                else np.empty(0)
            )
            ext = np.concatenate((pad_l, window, pad_r))
            y = sps.oaconvolve(ext, taps, mode="same")
            return y[pad_l.size : pad_l.size + window.size]

        stream = overlap_map(
            stream, channel.n_samples, lowpass, core=chunk_samples, margin=taps.size
        )
    prev: tuple[float, float] | None = None  # (time, value) of the previous block's last sample
    for start, block in stream:
        tt = channel.t0_s + (start + np.arange(block.size)) / channel.fs_hz
        if prev is not None:  # one sample of overlap so targets between blocks are covered
            tt = np.concatenate(([prev[0]], tt))
            block = np.concatenate(([prev[1]], block))
        lo = np.searchsorted(t_target, tt[0], side="left")
        hi = np.searchsorted(t_target, tt[-1], side="right")
        if hi > lo:
            out[lo:hi] = np.interp(t_target[lo:hi], tt, block)
        prev = (float(tt[-1]), float(block[-1]))
    values = out.reshape(cyc.size, nb)
    attrs = {"antialias_taps": 0 if taps is None else int(taps.size), "grid_rate_hz": grid_rate}
    return CycleMatrix(
        values,
        centres,
        cyc,
        channel.role if channel.role != "other" else channel.name,
        channel.unit,
        float(bin_deg),
        attrs,
    )
