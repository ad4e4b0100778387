"""A long recording's AE path in time blocks: the split, one block's products, and the merge.

A recording longer than a block (``aetool process --block-s``) is processed on a cluster as
one task per time block plus one crank-angle task, and the products are merged into what the
one-process run (:func:`aetool.signal.pipeline.run`) gives. Each block runs the same stage
code (:func:`aetool.signal.pipeline.ae_pass`) over a :class:`~aetool.signal.pipeline.Span`:

* its **core** ``[b0, b1)`` lies on the grid of the denoising blocks (``chunk_samples``
  rounded up to the DWT's 2^level), so the wavelet windows, and the high-pass's backward
  passes (on the ``chunk_samples`` grid), are those of the whole run;
* it reads a **warm-up** before them, :func:`aetool.signal.filters.warmup_samples` (the
  forward IIR pass started from the first sample's steady state forgets its start to 1e-24,
  below float64 rounding) plus the denoising margin, and a **lookahead** after them (the
  STFT segments starting in the core, the denoising margin and the backward pass's lookahead);
* it returns *partial* products of its core only: the angle bins' sums of x² and counts
  (not the RMS), the STFT sums of the segments whose first sample lies in the core, the
  clipping runs with those touching its edges kept apart, and its non-finite runs.

The client side adds the sums, joins the clipping runs and the non-finite runs at the block
edges, and finishes as the one-process run does (masked gaps, RMS, events, warnings,
pressure, speed, combustion, history: :func:`aetool.signal.pipeline.finish_run`).

Equality with the one-process run: the per-sample path is the same arithmetic on the same
blocks, apart from the forward filter state at a block's start, which agrees to rounding
after the warm-up; the RMS matrix then matches to ~1e-15 relative (often bitwise). The STFT
sums over cycles are added in another order (per block, then blocks), ~1e-15 relative.

The crank angle is decoded once for the whole recording (its own task) and given to every
block: the encoder decoding is a small part of the work and its tooth bookkeeping (gap
search, glitch and weak-tooth repair) looks across the whole revolution sequence.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal.angle import EnergyBinner
from aetool.signal.crank import CrankAngle, crank_angle
from aetool.signal.denoise import block_grid
from aetool.signal.filters import design_highpass, lookahead_samples, warmup_samples
from aetool.signal.pipeline import (
    DEFAULT_BLOCK_S,
    AeProducts,
    ClipMeter,
    PipelineConfig,
    ProcessResult,
    Span,
    _versions,
    ae_channel,
    ae_pass,
    crank_entry,
    finish_run,
)
from aetool.signal.spectral import AngleSpectrum, make_stft


def block_grid_samples(n: int, cfg: PipelineConfig) -> int:
    """The grid block edges lie on: the denoising block length (or ``chunk_samples``).

    Parameters
    ----------
    n : int
        Samples of the AE channel.
    cfg : PipelineConfig
        The settings.

    Returns
    -------
    int
        Grid step, samples.
    """
    chunk = int(cfg.chunk_samples)
    if cfg.denoise.enabled:
        return block_grid(n, cfg.denoise.settings(), chunk)[0]
    return chunk


def plan_blocks(n: int, fs_hz: float, cfg: PipelineConfig, block_s: float) -> list[tuple[int, int]]:
    """Split an AE channel into time blocks on the stage grid.

    Parameters
    ----------
    n : int
        Samples of the AE channel.
    fs_hz : float
        Its sample rate [Hz].
    cfg : PipelineConfig
        The settings (``chunk_samples`` and the denoising level set the grid).
    block_s : float
        Block length [s of signal], rounded up to the grid and to at least two
        ``chunk_samples``.

    Returns
    -------
    list of (int, int)
        ``(b0, b1)`` sample ranges covering ``0 … n`` in order; one range when the channel
        is not longer than a block. A last remainder shorter than a grid step joins the block
        before it.

    Raises
    ------
    InputError
        ``block_s`` not a positive finite number.
    """
    if not (isinstance(block_s, int | float) and math.isfinite(block_s) and block_s > 0):
        raise InputError(f"--block-s {block_s!r}: expected a block length > 0 s")
    grid = block_grid_samples(n, cfg)
    want = max(math.ceil(block_s * fs_hz), 2 * int(cfg.chunk_samples))
    length = -(-want // grid) * grid
    edges = [*range(0, n, length), n]
    if len(edges) > 2 and edges[-1] - edges[-2] < grid:
        del edges[-2]
    return list(itertools.pairwise(edges))


def block_span(n: int, fs_hz: float, cfg: PipelineConfig, b0: int, b1: int) -> Span:
    """The sample ranges a time block reads and gives (see the module notes).

    Parameters
    ----------
    n : int
        Samples of the AE channel.
    fs_hz : float
        Its sample rate [Hz].
    cfg : PipelineConfig
        The settings.
    b0 : int
        First sample of the block's core (on :func:`block_grid_samples`).
    b1 : int
        One past its last sample (on the grid, or the channel's end).

    Returns
    -------
    Span
        Core, output, high-pass output and read ranges, and the STFT segments of the block.
    """
    chunk = int(cfg.chunk_samples)
    out1 = b1
    stft = None
    if cfg.stft.enabled:
        sft = make_stft(fs_hz, cfg.stft.nperseg, cfg.stft.hop, cfg.stft.window)
        h, mid, m = sft.hop, sft.m_num_mid, sft.m_num
        # segments whose first sample lies in the core (the first and last blocks take the
        # zero-padded ones reaching before 0 and past the end): no sample before b0 needed
        p0 = sft.p_min if b0 == 0 else -(-(b0 + mid) // h)
        p1 = sft.p_max(n) if b1 == n else -(-(b1 + mid) // h)
        if p1 > p0:
            out1 = max(b1, min(n, (p1 - 1) * h - mid + m))
        stft = (p0, p1, b0)
    out = (b0, out1)
    dn = out
    if cfg.denoise.enabled:
        core, margin = block_grid(n, cfg.denoise.settings(), chunk)
        c0 = (out[0] // core) * core
        c1 = min(n, -(-out[1] // core) * core)
        dn = (max(0, c0 - margin), min(n, c1 + margin))
    read = dn
    if cfg.highpass.enabled:
        sos = design_highpass(cfg.highpass.cutoff_hz, fs_hz, cfg.highpass.order)
        r1 = dn[1]
        if cfg.highpass.zero_phase:
            # the backward pass of the high-pass block holding dn[1] − 1 starts a lookahead
            # beyond that block's end (or at the true end, with sosfiltfilt's extension)
            c1 = min(n, ((dn[1] - 1) // chunk + 1) * chunk)
            look = lookahead_samples(sos)
            r1 = c1 + look if c1 + look < n else n
        read = (max(0, dn[0] - warmup_samples(sos)), r1)
    return Span((b0, b1), out, dn, read, stft)


@dataclass(frozen=True)
class BlockProducts:
    """A time block's partial products (what a block task returns).

    Attributes
    ----------
    core : (int, int)
        The block's samples.
    bins : (int, ndarray, ndarray)
        :meth:`EnergyBinner.partial`: first flat bin, sums of x² [unit²], counts.
    spectrum : tuple of ndarray or None
        :meth:`AngleSpectrum.partial` (``None``: STFT disabled).
    clip : ClipMeter
        The clipping of the block's raw samples.
    gaps : list of (int, int)
        Its non-finite runs (channel sample indices).
    """

    core: tuple[int, int]
    bins: tuple[int, np.ndarray, np.ndarray]
    spectrum: tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray] | None
    clip: ClipMeter
    gaps: list[tuple[int, int]]


def decode_crank(recording: Recording, cfg: PipelineConfig) -> CrankAngle:
    """The crank angle of the whole recording, as the one-process run decodes it.

    Parameters
    ----------
    recording : Recording
        The recording.
    cfg : PipelineConfig
        The settings (``[crank]`` overrides, ``chunk_samples``).

    Returns
    -------
    CrankAngle
        θ(t) over the recording.
    """
    return crank_angle(recording, **{**cfg.crank, "chunk_samples": int(cfg.chunk_samples)})


def warm_start(ae: Channel, start: int, warmup: int, chunk: int) -> int:
    """Where a block's forward filter starts: ``warmup`` before the run of equal values that
    holds sample ``start`` (or before ``start`` itself).

    Inside a run of equal input values (digital silence, a zeroed non-finite run, a flat top)
    the high-pass output is only the decaying tail of what came before; a block's forward
    pass started within ``warmup`` of the run's beginning would give that tail with another
    relative error than the whole-signal pass, and the wavelet thresholds (noise σ by the
    median of the non-zero coefficients) react to the difference. Started ``warmup`` before
    the run, the tails agree to the filter's 1e-24 decay.

    Parameters
    ----------
    ae : Channel
        The AE channel.
    start : int
        First sample the high-pass must give.
    warmup : int
        Warm-up length, samples (:func:`aetool.signal.filters.warmup_samples`).
    chunk : int
        Samples read at a time while looking back.

    Returns
    -------
    int
        First sample to read (0 at the latest at the channel's start).
    """
    if start <= 0:
        return 0

    def value(raw: np.ndarray) -> np.ndarray:
        x = np.multiply(raw, ae.scale, dtype=np.float64) + ae.offset
        x[~np.isfinite(x)] = 0.0  # as the AE path zeroes a non-finite run
        return x

    ref = value(ae.raw(start, start + 1))[0]
    run0 = start
    while run0 > 0:
        a = max(0, run0 - chunk)
        x = value(ae.raw(a, run0))
        differ = np.flatnonzero(x != ref)
        if differ.size:
            run0 = a + int(differ[-1]) + 1
            break
        run0 = a
    return max(0, run0 - warmup)


def process_block(
    recording: Recording, cfg: PipelineConfig, crank: CrankAngle, b0: int, b1: int
) -> BlockProducts:
    """Run the AE path over one time block and return its partial products.

    Parameters
    ----------
    recording : Recording
        The recording (its AE channel is read over the block's span).
    cfg : PipelineConfig
        The settings.
    crank : CrankAngle
        The whole recording's crank angle.
    b0 : int
        First sample of the block (from :func:`plan_blocks`).
    b1 : int
        One past its last sample.

    Returns
    -------
    BlockProducts
        Its sums, STFT sums, clipping and non-finite runs.
    """
    ae = ae_channel(recording, cfg)
    span = block_span(ae.n_samples, ae.fs_hz, cfg, b0, b1)
    if cfg.highpass.enabled and span.read[0] > 0:
        sos = design_highpass(cfg.highpass.cutoff_hz, ae.fs_hz, cfg.highpass.order)
        r0 = warm_start(ae, span.denoise[0], warmup_samples(sos), int(cfg.chunk_samples))
        span = replace(span, read=(r0, span.read[1]))
    got = ae_pass(ae, cfg, span, lambda: crank)
    spec = got.spectrum.partial() if got.spectrum is not None else None
    return BlockProducts((b0, b1), got.binner.partial(), spec, got.clip, got.gaps)


def merge_blocks(
    recording: Recording, cfg: PipelineConfig, crank: CrankAngle, parts: Sequence[BlockProducts]
) -> AeProducts:
    """The whole recording's AE products from its blocks' partial products.

    Parameters
    ----------
    recording : Recording
        The recording.
    cfg : PipelineConfig
        The settings.
    crank : CrankAngle
        The crank angle the blocks used.
    parts : sequence of BlockProducts
        Every block's products (any order).

    Returns
    -------
    AeProducts
        As one pass over the whole recording accumulates them.

    Raises
    ------
    RuntimeError
        The blocks do not cover the channel exactly once.
    """
    ae = ae_channel(recording, cfg)
    n, fs = ae.n_samples, ae.fs_hz
    ordered = sorted(parts, key=lambda p: p.core)
    edge = 0
    for part in ordered:
        if part.core[0] != edge:
            raise RuntimeError(f"time blocks: a block starts at {part.core[0]}, expected {edge}")
        edge = part.core[1]
    if edge != n:
        raise RuntimeError(f"time blocks end at sample {edge}, the channel at {n}")
    binner = EnergyBinner(crank, fs, ae.t0_s, cfg.angle.bin_deg)
    spectrum = None
    if cfg.stft.enabled:
        sft = make_stft(fs, cfg.stft.nperseg, cfg.stft.hop, cfg.stft.window)
        spectrum = AngleSpectrum(crank, sft, ae.t0_s, cfg.stft.bin_deg, cfg.stft.bands_hz)
    clip = ClipMeter(ae.raw_dtype, cfg.clipping.min_run)
    gaps: list[tuple[int, int]] = []
    for part in ordered:
        binner.add_partial(*part.bins)
        if spectrum is not None and part.spectrum is not None:
            spectrum.add_partial(*part.spectrum)
        clip.merge(part.clip)
        for a, b in part.gaps:
            if gaps and gaps[-1][1] == a:  # a run across the block edge: one run
                gaps[-1] = (gaps[-1][0], b)
            else:
                gaps.append((a, b))
    return AeProducts(binner, spectrum, clip, gaps)


def finish_blocks(
    recording: Recording, cfg: PipelineConfig, crank: CrankAngle, parts: Sequence[BlockProducts]
) -> ProcessResult:
    """Merge the blocks' products and finish the run as the one-process run does.

    Parameters
    ----------
    recording : Recording
        The recording (its pressure is read here).
    cfg : PipelineConfig
        The settings (event windows applied).
    crank : CrankAngle
        The crank angle.
    parts : sequence of BlockProducts
        Every block's products.

    Returns
    -------
    ProcessResult
        The result :func:`aetool.signal.pipeline.run` gives.
    """
    versions = _versions()
    history: list[dict[str, Any]] = []
    warn: list[str] = []
    crank_entry(crank, versions, history, warn)
    products = merge_blocks(recording, cfg, crank, parts)
    return finish_run(recording, cfg, crank, products, versions, history, warn)


def needs_blocks(recording: Recording, cfg: PipelineConfig, block_s: float | None) -> bool:
    """Whether a recording is split into time blocks.

    Parameters
    ----------
    recording : Recording
        The recording.
    cfg : PipelineConfig
        The settings.
    block_s : float or None
        Block length [s]; ``None``: never split.

    Returns
    -------
    bool
        True for a recording with an AE channel longer than one block.
    """
    if block_s is None or (not cfg.channel and not recording.has_role("ae")):
        return False
    ae = ae_channel(recording, cfg)
    return len(plan_blocks(ae.n_samples, ae.fs_hz, cfg, block_s)) > 1


def run_in_blocks(
    recording: Recording,
    config: PipelineConfig | None = None,
    block_s: float = DEFAULT_BLOCK_S,
    windows: Sequence[Sequence[float]] | None = None,
) -> ProcessResult:
    """The pipeline in time blocks, one after the other in this process.

    What a cluster run does with one task per block, without the cluster (for checks and
    for a client that wants the blocks' products itself).

    Parameters
    ----------
    recording : Recording
        The recording.
    config : PipelineConfig or None
        Configuration (defaults if ``None``).
    block_s : float
        Block length [s of signal].
    windows : sequence of (float, float) or None
        Event windows overriding the configuration's, deg.

    Returns
    -------
    ProcessResult
        As :func:`aetool.signal.pipeline.run` gives it.
    """
    from aetool.signal.pipeline import run

    cfg = (config or PipelineConfig()).with_windows(windows)
    if not needs_blocks(recording, cfg, block_s):
        return run(recording, cfg, progress=False)
    ae = ae_channel(recording, cfg)
    crank = decode_crank(recording, cfg)
    parts = [
        process_block(recording, cfg, crank, b0, b1)
        for b0, b1 in plan_blocks(ae.n_samples, ae.fs_hz, cfg, block_s)
    ]
    return finish_blocks(recording, cfg, crank, parts)
