"""Block streams: the common currency of the signal path.

A *block stream* is an iterator of ``(start, block)`` pairs: consecutive, non-overlapping 1-D
float arrays covering samples ``0..n`` of one channel in order. Every stage of the pipeline
(high-pass, denoising) takes a block stream and yields one, holding at most a block plus its
margins in memory; consumers (angle binning, STFT, clipping check) take one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TypeVar

import numpy as np

BlockStream = Iterator[tuple[int, np.ndarray]]
_Item = TypeVar("_Item")


def channel_blocks(channel, chunk_samples: int, dtype: np.dtype | type = np.float64) -> BlockStream:
    """Physical values of ``channel`` in blocks of ``chunk_samples``."""
    for start, block in channel.iter_values(chunk_samples):
        yield start, block.astype(dtype, copy=False)


def array_blocks(x: np.ndarray, chunk_samples: int) -> BlockStream:
    """Blocks of an in-memory (or memory-mapped) array."""
    for start in range(0, x.shape[0], chunk_samples):
        yield start, np.asarray(x[start : start + chunk_samples])


def collect(
    stream: BlockStream, n: int | None = None, dtype: np.dtype | type = np.float64
) -> np.ndarray:
    """Concatenate a block stream into one array (for small signals and tests)."""
    parts = [b for _, b in stream]
    out = np.concatenate(parts) if parts else np.empty(0, dtype=dtype)
    if n is not None and out.size != n:
        raise RuntimeError(f"block stream gave {out.size} samples, expected {n}")
    return out


def overlap_map(
    stream: BlockStream,
    n_total: int,
    func: Callable[[np.ndarray, int, int], np.ndarray],
    core: int,
    margin: int,
    align: int = 1,
    first: int = 0,
    emit: tuple[int, int] | None = None,
) -> BlockStream:
    """Apply ``func`` on overlapping windows and keep each window's core.

    Output block ``k`` covers ``[k·core, (k+1)·core)`` and equals
    ``func(x[a:b], a, n_total)[c0 - a : c1 - a]`` with ``a = max(0, c0 - margin)``,
    ``b = min(n_total, c1 + margin)``. ``core`` and ``margin`` are rounded up to multiples of
    ``align`` so that every window starts on the ``align`` grid (the DWT's decimation grid).
    A time block of a longer signal passes the stream's first sample index ``first`` and the
    range ``emit`` it needs: only the windows of the cores overlapping ``emit`` are computed
    (the same windows as the whole-signal run), their output cut to ``emit``; the stream must
    then cover ``[max(0, c0 - margin), min(n_total, c1 + margin))`` of those cores.
    """
    core = -(-core // align) * align
    margin = -(-margin // align) * align
    e0, e1 = emit if emit is not None else (0, n_total)
    buf = np.empty(0)
    buf0 = first  # absolute index of buf[0]
    c0 = (e0 // core) * core
    exhausted = False
    it = iter(stream)
    while c0 < e1:
        c1 = min(c0 + core, n_total)
        need = min(n_total, c1 + margin)
        while buf0 + buf.size < need and not exhausted:
            try:
                _, block = next(it)
            except StopIteration:
                exhausted = True
                break
            buf = np.concatenate((buf, block)) if buf.size else np.asarray(block)
        a = max(0, c0 - margin)
        if a < buf0:
            raise RuntimeError(f"overlap_map: window from {a} before the stream's start {buf0}")
        b = min(need, buf0 + buf.size)
        window = buf[a - buf0 : b - buf0]
        y = func(window, a, n_total)
        lo, hi = max(c0, e0), min(c1, e1)
        yield lo, y[lo - a : hi - a]
        c0 = c1
        keep_from = max(0, c0 - margin)
        if keep_from > buf0:
            buf = buf[keep_from - buf0 :]
            buf0 = keep_from


def clip_stream(stream: BlockStream, lo: int, hi: int) -> BlockStream:
    """The part of a block stream within samples ``[lo, hi)`` (blocks cut at the ends)."""
    for start, block in stream:
        end = start + block.size
        if end <= lo:
            continue
        if start >= hi:
            return
        a, b = max(lo - start, 0), min(hi - start, block.size)
        yield start + a, (block if a == 0 and b == block.size else block[a:b])
        if end >= hi:
            return


def threaded(stream: Iterator[_Item], maxsize: int = 2) -> Iterator[_Item]:
    """Run an upstream block stream (or any iterator) in a worker thread, ``maxsize`` blocks ahead.

    The heavy stages (``sosfilt``, PyWavelets, ``scipy.fft``) release the GIL, so stages in
    different threads overlap on a multi-core machine; the bounded queue keeps memory at
    ``maxsize`` blocks. An exception upstream is re-raised here.
    """
    import queue
    import threading

    q: queue.Queue = queue.Queue(maxsize=maxsize)
    done = object()
    stop = threading.Event()

    def offer(item: object) -> bool:
        """Queue ``item`` unless the consumer has stopped (then never block on a full queue)."""
        while not stop.is_set():
            try:
                q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in stream:
                if not offer(item):
                    break
            else:
                offer(done)
        except BaseException as exc:  # handed to the consumer
            offer(exc)
        finally:
            # a consumer that stopped early: the upstream's files close here, not at a later
            # garbage collection (the upstream runs on this thread, so it is closed on it)
            close = getattr(stream, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=work, name="aetool-stream", daemon=True)
    worker.start()
    try:
        while True:
            item = q.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        worker.join(timeout=5.0)
