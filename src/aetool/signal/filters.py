"""High-pass filtering of AE channels: Butterworth SOS, zero-phase or causal, streamed.

Default: **100 kHz, 4th order, zero-phase**. An AE sensor on a liner (resonant sensors such as
the SR800 of Li et al. 2017 sit at 100–800 kHz; wide-band ones cover 0.1–1 MHz) sees, below
its band, the structure-borne vibration of piston slap and combustion (liner modes at
0.9–3.1 kHz, ringing of the block up to ≈ 20 kHz), mains pick-up and its harmonics. A
4th-order Butterworth at 100 kHz attenuates 20 kHz by 4·20·log10(5) ≈ 56 dB (112 dB zero-phase)
while passing the friction band flat; zero-phase (forward-backward) keeps burst timing in crank
angle unbiased, which matters more offline than causality. The causal option (``zero_phase =
False``) is for on-line use; it delays the envelope by the filter's group delay (a few µs).

Streaming:

* causal: ``sosfilt`` block by block with the state ``zi`` carried over — identical to a
  one-shot ``sosfilt`` (same operations in the same order).
* zero-phase: the forward pass streams with carried state exactly, starting from
  ``sosfiltfilt``'s odd extension and initial conditions; the backward pass of each block
  starts ``lookahead`` samples beyond the block's end, from the steady-state initial condition.
  Its error at the block's end is the filter's homogeneous response after ``lookahead`` samples:
  ``lookahead`` is chosen from the impulse response so that its remaining ℓ¹ tail is below
  ``1e-12`` of its total, i.e. the chunked output equals ``scipy.signal.sosfiltfilt`` to about
  1e-12 relative (tested at 1e-6). The last blocks are exact: the backward pass there starts
  from the true end with ``sosfiltfilt``'s own end extension.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import signal as sps

from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal._stream import BlockStream, channel_blocks, collect

DEFAULT_CUTOFF_HZ = 100e3
DEFAULT_ORDER = 4


def design_highpass(cutoff_hz: float, fs_hz: float, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Butterworth high-pass as second-order sections.

    Parameters
    ----------
    cutoff_hz
        −3 dB frequency in Hz; must lie in (0, fs/2).
    fs_hz
        Sample rate in Hz.
    order
        Filter order (1–16).

    Returns
    -------
    ndarray
        Second-order sections, shape ``(sections, 6)`` (scipy's ``sos`` form).

    Raises
    ------
    InputError
        An order outside 1–16 or a cutoff outside (0, fs/2).
    """
    if not 1 <= int(order) <= 16:
        raise InputError(f"highpass order = {order!r}: expected an integer 1–16")
    if not 0 < cutoff_hz < fs_hz / 2:
        raise InputError(
            f"highpass cutoff_hz = {cutoff_hz:g} Hz: must lie between 0 and the Nyquist frequency {fs_hz / 2:g} Hz"
        )
    return sps.butter(int(order), cutoff_hz, btype="highpass", fs=fs_hz, output="sos")


def _padlen(sos: np.ndarray) -> int:
    # exactly sosfiltfilt's default
    ntaps = 2 * sos.shape[0] + 1
    ntaps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


@lru_cache(maxsize=64)
def _lookahead_cached(sos_bytes: bytes, n_sections: int, tol: float) -> int:
    sos = np.frombuffer(sos_bytes, dtype=np.float64).reshape(n_sections, 6).copy()
    length = 256
    while True:
        imp = np.zeros(length)
        imp[0] = 1.0
        h = np.abs(sps.sosfilt(sos, imp))
        tail = np.cumsum(h[::-1])[::-1]  # tail[k] = sum_{n >= k} |h[n]|
        below = np.flatnonzero(tail <= tol * tail[0])
        if below.size:
            return int(1.25 * below[0]) + 16
        if length > 1 << 26:
            raise InputError("highpass: filter impulse response does not decay (unstable design?)")
        length *= 4


def lookahead_samples(sos: np.ndarray, tol: float = 1e-12) -> int:
    """Length after which the filter's impulse response has died out.

    Parameters
    ----------
    sos : ndarray
        Second-order sections.
    tol : float
        Relative ℓ¹ tail: the sum of |h[n]| beyond the returned length is below ``tol`` times
        the whole sum.

    Returns
    -------
    int
        Samples (with a 25 % + 16 margin); how far beyond a block the zero-phase filter's
        backward pass must start.
    """
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    return _lookahead_cached(sos.tobytes(), sos.shape[0], tol)


def causal_blocks(
    stream: BlockStream, sos: np.ndarray, first: int = 0, emit: tuple[int, int] | None = None
) -> BlockStream:
    """``sosfilt`` over a block stream with carried state (zero initial state, as ``sosfilt``).

    Parameters
    ----------
    stream : iterable of (int, ndarray)
        ``(start sample, block)`` pairs in order.
    sos : ndarray
        Second-order sections.
    first : int
        Sample index of the stream's first sample. Above 0 (a time block of a longer
        signal, read from a warm-up margin before what it must give), the filter starts from
        the steady state of that first sample, and the margin must be long enough
        (:func:`warmup_samples`) for the start to be forgotten.
    emit : (int, int) or None
        Only the output within ``[emit[0], emit[1])`` is yielded (default all).

    Returns
    -------
    iterator of (int, ndarray)
        The filtered blocks, same starts and lengths as the input (cut to ``emit``).
    """
    zi = None if first > 0 else np.zeros((sos.shape[0], 2))
    lo, hi = emit if emit is not None else (0, None)
    for start, block in stream:
        if zi is None:
            zi = sps.sosfilt_zi(sos) * block[0]
        y, zi = sps.sosfilt(sos, block, zi=zi)
        a = max(lo - start, 0)
        b = y.size if hi is None else min(hi - start, y.size)
        if b > a:
            yield start + a, (y if a == 0 and b == y.size else y[a:b])
        if hi is not None and start + y.size >= hi:
            return


def warmup_samples(sos: np.ndarray) -> int:
    """Samples before a time block after which the filter has forgotten how it started.

    A time block of a long recording runs the forward (causal) pass from the steady state of
    its first read sample instead of the state the whole-signal pass reaches there; the
    difference decays as the filter's homogeneous response. At the ℓ¹ tail 1e-24 of the
    impulse response it is far below the float64 rounding of the output, so the block's output
    equals the whole-signal pass to rounding (the 1e-12 of the backward lookahead would give
    differences of 1e-12 that a float32 cast can turn into one-ulp steps).

    Parameters
    ----------
    sos : ndarray
        Second-order sections.

    Returns
    -------
    int
        Warm-up length, samples.
    """
    return lookahead_samples(sos, tol=1e-24)


def zero_phase_blocks(
    stream: BlockStream,
    n_total: int,
    sos: np.ndarray,
    core: int = 1 << 22,
    lookahead: int | None = None,
    first: int = 0,
    emit: tuple[int, int] | None = None,
) -> BlockStream:
    """``sosfiltfilt`` over a block stream (see the module notes for the error bound).

    Parameters
    ----------
    stream
        Input blocks (any sizes) covering ``n_total`` samples (from ``first``).
    n_total
        Samples in the whole signal.
    sos
        Second-order sections.
    core
        Output block length; the blocks lie on the grid ``k·core`` of the whole signal.
    lookahead
        Samples the backward pass starts beyond each block (default :func:`lookahead_samples`).
    first
        Sample index of the stream's first sample (a time block of a longer signal, read from
        a :func:`warmup_samples` margin before ``emit``): the forward pass starts from that
        sample's steady state instead of ``sosfiltfilt``'s left extension. The stream need
        only reach the lookahead beyond ``emit[1]`` (or the end).
    emit
        Only the output within ``[emit[0], emit[1])`` is computed and yielded (default all);
        each piece is the one the whole-signal run gives there (same backward passes).

    Returns
    -------
    iterator of (int, ndarray)
        ``(start sample, block)`` of the zero-phase output in blocks of ``core`` samples (cut
        to ``emit``), equal to ``sosfiltfilt`` of the whole signal within the module's error
        bound.

    Raises
    ------
    InputError
        A signal not longer than ``sosfiltfilt``'s edge padding.
    """
    padlen = _padlen(sos)
    if n_total <= padlen:
        raise InputError(
            f"highpass: {n_total} samples; zero-phase filtering needs more than {padlen}"
        )
    look = lookahead_samples(sos) if lookahead is None else int(lookahead)
    e0, e1 = emit if emit is not None else (0, n_total)
    zi0 = sps.sosfilt_zi(sos)
    it = iter(stream)
    x_buf: list[np.ndarray] = []
    got = 0
    exhausted = False

    def pull() -> bool:
        nonlocal got, exhausted
        try:
            _, block = next(it)
        except StopIteration:
            exhausted = True
            return False
        x_buf.append(np.asarray(block, dtype=np.float64))
        got += block.size
        return True

    while got < padlen + 1 and pull():
        pass
    head = np.concatenate(x_buf)
    x_buf = [head]
    if first == 0:
        left = 2.0 * head[0] - head[padlen:0:-1]
        yl, zf = sps.sosfilt(sos, left, zi=zi0 * left[0])
        # forward output buffer: yf[i] is at absolute position yf0 + i (start pad is negative)
        yf = [yl]
        yf0 = -padlen
    else:
        # a time block: the steady state of its first sample; the warm-up margin before
        # ``emit`` lets the difference to the whole-signal state die out
        zf = zi0 * head[0]
        yf = []
        yf0 = first
    tail = np.empty(0)  # last padlen+1 raw samples (for the end extension)
    c0 = (e0 // core) * core
    fed = first  # raw samples pushed through the forward pass (absolute end)

    def forward_all_buffered() -> None:
        nonlocal zf, tail, fed
        for block in x_buf:
            y, zf = sps.sosfilt(sos, block, zi=zf)
            yf.append(y)
            fed += block.size
            # only the last padlen+1 raw samples are needed (for the end extension)
            tail = np.concatenate((tail, block[-(padlen + 1) :]))[-(padlen + 1) :]
        x_buf.clear()

    def piece(yb: np.ndarray, ya: int, c0: int, c1: int) -> tuple[int, np.ndarray] | None:
        # the part of core [c0, c1) inside emit, from a backward pass whose yb[0] is at ya
        a, b = max(c0, e0), min(c1, e1)
        return (a, yb[a - ya : b - ya]) if b > a else None

    forward_all_buffered()
    while c0 < e1:
        c1 = min(c0 + core, n_total)
        if c1 + look < n_total:
            while fed < c1 + look and (x_buf or not exhausted):
                if not x_buf and not pull():
                    break
                forward_all_buffered()
        if c1 + look < n_total and fed >= c1 + look:
            buf = np.concatenate(yf)
            stop = c1 + look - yf0
            seg = buf[:stop][::-1]
            yb, _ = sps.sosfilt(sos, seg, zi=zi0 * seg[0])
            yb = yb[::-1]
            out = piece(yb, yf0, c0, c1)
            if out is not None:
                yield out
            keep = c1 - yf0
            yf[:] = [buf[keep:]]
            yf0 = c1
            c0 = c1
            continue
        # the end: everything left, then sosfiltfilt's right extension, one exact backward pass
        while pull():
            forward_all_buffered()
        forward_all_buffered()
        if fed != n_total:
            raise RuntimeError(f"highpass: stream gave {fed} samples, expected {n_total}")
        right = 2.0 * tail[-1] - tail[-2::-1][:padlen]
        yr, zf = sps.sosfilt(sos, right, zi=zf)
        buf = np.concatenate([*yf, yr])
        seg = buf[::-1]
        yb, _ = sps.sosfilt(sos, seg, zi=zi0 * seg[0])
        yb = yb[::-1]
        while c0 < e1:
            c1 = min(c0 + core, n_total)
            out = piece(yb, yf0, c0, c1)
            if out is not None:
                yield out
            c0 = c1
        return


def highpass_blocks(
    stream: BlockStream,
    n_total: int,
    fs_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
    zero_phase: bool = True,
    core: int = 1 << 22,
    first: int = 0,
    emit: tuple[int, int] | None = None,
) -> BlockStream:
    """High-pass a block stream (zero-phase by default).

    Parameters
    ----------
    stream : iterable of (int, ndarray)
        ``(start sample, block)`` pairs covering the signal in order.
    n_total : int
        Samples in the whole signal.
    fs_hz : float
        Sample rate [Hz].
    cutoff_hz : float
        −3 dB frequency [Hz] of one pass (the zero-phase response is its square).
    order : int
        Butterworth order.
    zero_phase : bool
        Forward-backward (no delay) rather than causal filtering.
    core : int
        Output block length (zero-phase only).
    first : int
        Sample index of the stream's first sample (a time block read from a warm-up margin
        of :func:`warmup_samples` before ``emit``; see :func:`zero_phase_blocks`).
    emit : (int, int) or None
        Only the output within ``[emit[0], emit[1])`` is yielded (default all).

    Returns
    -------
    iterator of (int, ndarray)
        The filtered ``(start sample, block)`` pairs, unit of the input.
    """
    sos = design_highpass(cutoff_hz, fs_hz, order)
    if zero_phase:
        return zero_phase_blocks(stream, n_total, sos, core=core, first=first, emit=emit)
    return causal_blocks(stream, sos, first=first, emit=emit)


def highpass_array(
    x: np.ndarray,
    fs_hz: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
    zero_phase: bool = True,
    chunk_samples: int = 1 << 22,
) -> np.ndarray:
    """High-pass a 1-D array, processed in blocks as a long recording is streamed.

    Parameters
    ----------
    x : ndarray
        Signal (any unit).
    fs_hz : float
        Sample rate [Hz].
    cutoff_hz : float
        −3 dB frequency [Hz] of one pass.
    order : int
        Butterworth order.
    zero_phase : bool
        Forward-backward (no delay) rather than causal filtering.
    chunk_samples : int
        Block length (samples).

    Returns
    -------
    ndarray
        Filtered signal (float64), same length and unit as ``x``.
    """
    from aetool.signal._stream import array_blocks

    x = np.asarray(x, dtype=np.float64)
    stream = highpass_blocks(
        array_blocks(x, chunk_samples),
        x.size,
        fs_hz,
        cutoff_hz,
        order,
        zero_phase,
        core=chunk_samples,
    )
    return collect(stream, x.size)


def highpass_recording(
    recording: Recording,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
    zero_phase: bool = True,
    channels: Sequence[str] | None = None,
    chunk_samples: int = 1 << 22,
    out: Mapping[str, Any] | None = None,
) -> Recording:
    """High-pass the AE channel(s) of a recording; returns a new recording.

    Parameters
    ----------
    recording
        Source recording (not modified).
    cutoff_hz
        −3 dB frequency [Hz] of one pass (default: the module notes).
    order
        Butterworth order.
    zero_phase
        Forward-backward (no delay) rather than causal filtering.
    channels
        Channel names; default every ``ae`` channel.
    chunk_samples
        Block length when streaming.
    out
        Optional ``{name: writable array}`` (``numpy.memmap``, ``h5py.Dataset``) receiving the
        filtered samples for recordings larger than memory; default new in-memory arrays.

    Returns
    -------
    Recording
        With the filtered channels (float64, unit unchanged, scale 1, offset 0) and a
        ``highpass`` history entry.
    """
    names = list(channels) if channels is not None else [c.name for c in recording.by_role("ae")]
    if not names:
        recording.channel("ae")  # raises, naming the missing role
    new = dict(recording.channels)
    for name in names:
        ch: Channel = recording[name]
        target = None if out is None else out.get(name)
        data = np.empty(ch.n_samples) if target is None else target
        stream = highpass_blocks(
            channel_blocks(ch, chunk_samples),
            ch.n_samples,
            ch.fs_hz,
            cutoff_hz,
            order,
            zero_phase,
            core=chunk_samples,
        )
        for start, block in stream:
            data[start : start + block.size] = block
        new[name] = ch.with_data(data, scale=1.0, offset=0.0)
    params = {
        "cutoff_hz": cutoff_hz,
        "order": order,
        "zero_phase": zero_phase,
        "channels": names,
        "design": "butterworth sos",
        "scipy": _scipy_version(),
    }
    return recording.with_channels(new, step="highpass", parameters=params)


def _scipy_version() -> str:
    import scipy

    return scipy.__version__
