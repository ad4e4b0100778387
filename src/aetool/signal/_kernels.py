"""Numba kernels of the signal path (compiled through :func:`aetool._numba.jit`).

Imported lazily by :mod:`aetool.signal.crank` so that ``import aetool`` stays fast.
"""

from __future__ import annotations

import numpy as np

from aetool._numba import jit


@jit
def schmitt_edges(
    x, start, lo, hi, mid, state, prev_x, last_up, last_down, out_pos, out_pol
):  # pragma: no cover - compiled
    """Schmitt-trigger edge detection over one block, with state carried between blocks.

    A rising edge is declared when the signal, coming from below ``lo``, reaches ``hi``; its
    time is the most recent upward crossing of ``mid`` (linear interpolation between the two
    samples around it, so sub-sample). Falling edges mirror this. Hysteresis (``lo < mid < hi``)
    makes noise on a slow edge and contact bounce produce one edge, not many.

    Parameters
    ----------
    x : float64[:]
        Samples of this block.
    start : int
        Absolute index of ``x[0]``.
    lo, hi, mid : float
        Hysteresis thresholds and the timing level (channel units).
    state : int
        ``1`` high, ``0`` low, ``-1`` unknown (first block).
    prev_x : float
        Last sample of the previous block (NaN for the first block).
    last_up, last_down : float
        Absolute (fractional) sample positions of the latest mid-level crossings (NaN if none).
    out_pos : float64[:], out_pol : int8[:]
        Output buffers (length ≥ number of edges; ``len(x)`` always suffices).

    Returns
    -------
    n_edges, state, prev_x, last_up, last_down
        Edges written to ``out_pos[:n_edges]`` (absolute fractional sample positions) and
        ``out_pol`` (+1 rising, -1 falling), and the state to pass to the next block.
    """
    n = x.shape[0]
    k = 0
    for i in range(n):
        xi = x[i]
        if prev_x == prev_x:  # not NaN
            if prev_x < mid <= xi:
                last_up = start + i - 1 + (mid - prev_x) / (xi - prev_x)
            elif prev_x >= mid > xi:
                last_down = start + i - 1 + (prev_x - mid) / (prev_x - xi)
        if state == 0:
            if xi >= hi:
                state = 1
                if last_up == last_up:
                    out_pos[k] = last_up
                    out_pol[k] = 1
                    k += 1
        elif state == 1:
            if xi <= lo:
                state = 0
                if last_down == last_down:
                    out_pos[k] = last_down
                    out_pol[k] = -1
                    k += 1
        else:
            if xi >= hi:
                state = 1
            elif xi <= lo:
                state = 0
        prev_x = xi
    return k, state, prev_x, last_up, last_down


def detect_edges_block(
    x: np.ndarray, start: int, lo: float, hi: float, mid: float, carry: tuple
) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Python wrapper of :func:`schmitt_edges`: returns ``(positions, polarity, carry)``."""
    out_pos = np.empty(x.shape[0] + 1, dtype=np.float64)
    out_pol = np.empty(x.shape[0] + 1, dtype=np.int8)
    state, prev_x, last_up, last_down = carry
    k, state, prev_x, last_up, last_down = schmitt_edges(
        np.ascontiguousarray(x, dtype=np.float64),
        int(start),
        float(lo),
        float(hi),
        float(mid),
        int(state),
        float(prev_x),
        float(last_up),
        float(last_down),
        out_pos,
        out_pol,
    )
    return out_pos[:k].copy(), out_pol[:k].copy(), (state, prev_x, last_up, last_down)


#: carry-over state of a fresh edge detection
EDGE_CARRY0 = (-1, np.nan, np.nan, np.nan)


@jit
def schmitt_edges_tracking(
    x, start, lo, hi, mid, state, prev_d, last_up, last_down, out_pos, out_pol
):  # pragma: no cover - compiled
    """:func:`schmitt_edges` with thresholds that follow the signal: ``lo``, ``hi`` and ``mid``
    are arrays (one value per sample, from the local envelope). The timing point is the
    crossing of ``x − mid`` through zero, interpolated linearly between the two samples.

    ``prev_d`` carries ``x − mid`` of the previous block's last sample (NaN at the start).
    """
    n = x.shape[0]
    k = 0
    for i in range(n):
        xi = x[i]
        d = xi - mid[i]
        if prev_d == prev_d:
            if prev_d < 0.0 <= d:
                last_up = start + i - 1 + (-prev_d) / (d - prev_d)
            elif prev_d >= 0.0 > d:
                last_down = start + i - 1 + prev_d / (prev_d - d)
        if state == 0:
            if xi >= hi[i]:
                state = 1
                if last_up == last_up:
                    out_pos[k] = last_up
                    out_pol[k] = 1
                    k += 1
        elif state == 1:
            if xi <= lo[i]:
                state = 0
                if last_down == last_down:
                    out_pos[k] = last_down
                    out_pol[k] = -1
                    k += 1
        else:
            if xi >= hi[i]:
                state = 1
            elif xi <= lo[i]:
                state = 0
        prev_d = d
    return k, state, prev_d, last_up, last_down


def detect_edges_tracking(
    x: np.ndarray, start: int, lo: np.ndarray, hi: np.ndarray, mid: np.ndarray, carry: tuple
) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Python wrapper of :func:`schmitt_edges_tracking`: returns ``(positions, polarity, carry)``."""
    out_pos = np.empty(x.shape[0] + 1, dtype=np.float64)
    out_pol = np.empty(x.shape[0] + 1, dtype=np.int8)
    state, prev_d, last_up, last_down = carry
    f64 = np.float64
    k, state, prev_d, last_up, last_down = schmitt_edges_tracking(
        np.ascontiguousarray(x, dtype=f64),
        int(start),
        np.ascontiguousarray(lo, dtype=f64),
        np.ascontiguousarray(hi, dtype=f64),
        np.ascontiguousarray(mid, dtype=f64),
        int(state),
        float(prev_d),
        float(last_up),
        float(last_down),
        out_pos,
        out_pol,
    )
    return out_pos[:k].copy(), out_pol[:k].copy(), (state, prev_d, last_up, last_down)
