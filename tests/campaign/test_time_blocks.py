"""A long recording processed in time blocks gives the one-process results.

The recording is the bench simulator's (encoder with glitches, a weak tooth and ±10 % tooth
amplitude modulation, a speed ramp), with real-sensor impairments put into its AE channel: an
amplitude drift, a NaN dropout straddling a block edge and a clipped flat top straddling
another edge (4 samples, 2 each side: with ``min_run = 3`` only the joined run counts).

Tolerances: the blocks compute the same arithmetic on the same sample blocks as the
one-process run (block edges on the denoising grid, the high-pass backward passes from the
same points, the forward pass warmed up to 1e-24), so the RMS matrix comes out equal to the
last bit in these runs; it is checked at rtol 1e-12 (what is not guaranteed: another
summation order of a bin straddling a block edge). The STFT sums over cycles are added block
by block, and a power spectrum is float32 per segment: checked at rtol 1e-6 (float32
rounding of one segment's PSD when an FFT batch of another size rounds it differently).
"""

from __future__ import annotations

import io
import itertools
import json
import warnings

import h5py
import numpy as np
import pytest
from batch_support import TIMES, _no_time, cli

BLOCK_S = 0.03  # 30 ms of 1 MHz AE: about 6 blocks of the denoising grid per block
CONFIG = """
[pipeline]
chunk_samples = 5000   # not a multiple of the DWT's 2**5 grid: blocks lie on 5024
[stft]
nperseg = 1000
hop = 600              # the blocks (multiples of 5024 samples) are not multiples of it
"""


def _impair(path, edges, fs_hz):
    """Rewrite the AE column of a simulated CSV: drift, a NaN run and a clipped run across
    block edges, a flat bottom. Returns (n samples, clipped samples put in)."""
    lines = path.read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    data = np.loadtxt(io.StringIO("".join(lines[k + 1 :])), delimiter=",")
    ae = data[:, 1]
    n = ae.size
    ae = ae * (1.0 + 0.5 * np.arange(n) / n)  # the sensor's gain drifting by 50 %
    e3, e5 = edges[3][0], edges[5][0]
    # a dropout across the edge of blocks 4 and 5, longer than the filter's warm-up before it
    ae[e5 - 3000 : e5 + 300] = np.nan
    top = 1.1 * np.nanmax(np.abs(ae))
    ae[e3 - 2 : e3 + 2] = top  # a flat top across the edge of blocks 2 and 3
    ae[e3 + 5000 : e3 + 5010] = -top  # a flat bottom inside block 3
    buf = io.StringIO()
    np.savetxt(
        buf,
        np.column_stack([data[:, 0], ae, data[:, 2:]]),
        delimiter=",",
        fmt=["%.9g", "%.17g"] + ["%d"] * (data.shape[1] - 2),
    )
    path.write_text("".join(lines[: k + 1]) + buf.getvalue())
    return n, 14


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """The impaired recording ingested, and processed in this process:
    (store, config path, config, in-process result, n samples, clipped samples)."""
    from aetool.io import ingest, read
    from aetool.signal.blocks import plan_blocks
    from aetool.signal.pipeline import load_config, process_store

    root = tmp_path_factory.mktemp("blocks")
    csv = root / "long.csv"
    code, _, err = cli(
        "synth", "-o", csv, "--cycles", 4, "--fs", "1e6", "--seed", 3,
        "--tooth-modulation", "0.1", "--glitches-per-rev", "1", "--weak-tooth", "5",
        "--ramp", "20",
    )  # fmt: skip
    assert code == 0, err
    cfg_path = root / "pipeline.toml"
    cfg_path.write_text(CONFIG)
    cfg = load_config(cfg_path)
    n_raw = read(csv, csv.with_suffix(".channels.toml")).channel("ae").n_samples
    edges = plan_blocks(n_raw, 1e6, cfg, BLOCK_S)
    n, clipped = _impair(csv, edges, 1e6)
    store = root / "serial.h5"
    ingest([csv], store, channel_map=[csv.with_suffix(".channels.toml")])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (result,) = process_store(store, config=cfg, progress=False)
    return store, cfg_path, cfg, result, n, clipped


def _fresh(store, target):
    """The recording of the fixture's store ingested again into ``target``, unprocessed."""
    from aetool.io import ingest

    csv = store.with_name("long.csv")
    ingest([csv], target, channel_map=[csv.with_suffix(".channels.toml")])
    return target


def _same_results(a, b):
    """The products a user reads, compared at the module's tolerances."""
    va, vb = a.ae.values, b.ae.values
    assert np.array_equal(np.isnan(va), np.isnan(vb))  # the same masked / empty bins
    np.testing.assert_allclose(vb, va, rtol=1e-12, atol=0)
    assert a.ae.attrs == b.ae.attrs  # masked bins, fewest samples per bin
    np.testing.assert_array_equal(a.ae.cycles, b.ae.cycles)
    np.testing.assert_array_equal(a.stft["segments_per_bin"], b.stft["segments_per_bin"])
    np.testing.assert_allclose(b.stft["mean_psd"], a.stft["mean_psd"], rtol=1e-6)
    for ba, bb in zip(a.stft["bands"], b.stft["bands"], strict=True):
        np.testing.assert_allclose(bb.values, ba.values, rtol=1e-6)
    assert b.events.to_json() == a.events.to_json()
    assert b.clipped_fraction == a.clipped_fraction
    assert b.warnings == a.warnings
    assert [h["step"] for h in b.history] == [h["step"] for h in a.history]
    assert b.crank.n_cycles == a.crank.n_cycles
    np.testing.assert_allclose(b.pressure.values, a.pressure.values, rtol=1e-12)
    assert b.summary() == a.summary()


def test_plan_blocks_on_the_grid():
    from aetool.errors import InputError
    from aetool.signal.blocks import block_grid_samples, plan_blocks
    from aetool.signal.pipeline import parse_config

    cfg = parse_config(CONFIG)
    n = 276_345
    grid = block_grid_samples(n, cfg)
    assert grid == 5024  # 5000 rounded up to the 2**5 grid of a level-5 DWT
    edges = plan_blocks(n, 1e6, cfg, BLOCK_S)
    assert edges[0][0] == 0 and edges[-1][1] == n
    assert all(a[1] == b[0] for a, b in itertools.pairwise(edges))
    assert all(b0 % grid == 0 for b0, _ in edges)
    assert {b1 - b0 for b0, b1 in edges[:-1]} == {6 * grid}  # 30 ms rounded up to the grid
    assert 0 < edges[-1][1] - edges[-1][0] < 6 * grid  # n is not a multiple of the block
    # never fewer than two chunks per block; a recording shorter than a block stays whole
    assert {b1 - b0 for b0, b1 in plan_blocks(n, 1e6, cfg, 1e-6)[:-1]} == {2 * grid}
    assert plan_blocks(n, 1e6, cfg, 1.0) == [(0, n)]
    with pytest.raises(InputError, match="--block-s"):
        plan_blocks(n, 1e6, cfg, 0.0)


def test_clip_runs_joined_across_blocks():
    """A flat top cut by block edges counts as one run, as in one piece (numpy reference)."""
    from aetool.signal.pipeline import ClipMeter

    rng = np.random.default_rng(1)
    x = rng.standard_normal(5000)
    for a, length in ((100, 2), (700, 5), (2000, 3), (4990, 10)):
        x[a : a + length] = 4.0 if length % 2 else -4.0
    x[3000:3003] = np.nan
    x[4000:4001] = 4.0  # a single sample at the extreme: not a flat top

    def reference(min_run):
        total = 0
        for value in (4.0, -4.0):
            padded = np.concatenate(([False], x == value, [False]))
            e = np.flatnonzero(np.diff(padded.astype(np.int8)))
            lengths = e[1::2] - e[::2]
            total += int(lengths[lengths >= min_run].sum())
        return total / x.size

    for min_run in (1, 3, 6):
        whole = ClipMeter(np.dtype(np.float64), min_run)
        whole.add(x)
        assert whole.fraction == reference(min_run)
        for cuts in ([101, 702, 2001, 3001], sorted(rng.choice(5000, 40, replace=False))):
            pieces = np.split(x, cuts)
            streamed = ClipMeter(np.dtype(np.float64), min_run)
            for p in pieces:
                streamed.add(p)
            merged = ClipMeter(np.dtype(np.float64), min_run)
            for p in pieces:
                block = ClipMeter(np.dtype(np.float64), min_run)
                block.add(p)
                merged.merge(block)
            assert streamed.fraction == merged.fraction == reference(min_run)


@pytest.mark.parametrize(
    "text",
    [
        CONFIG,
        # causal high-pass, float64 after it, a segment of odd length and its own hop
        "[pipeline]\nchunk_samples = 5000\ndtype = 'float64'\n[highpass]\nzero_phase = false\n"
        "[stft]\nnperseg = 777\nhop = 333\n",
    ],
    ids=["zero-phase", "causal"],
)
def test_blocks_in_this_process_equal_one_run(bench, text):
    from aetool.signal.blocks import plan_blocks, process_block, run_in_blocks
    from aetool.signal.pipeline import parse_config, run
    from aetool.store import open_store

    store, _, _, _, n, clipped = bench
    cfg = parse_config(text)
    with open_store(store) as s, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = s.recording("long")
        assert len(plan_blocks(n, 1e6, cfg, BLOCK_S)) >= 6
        one = run(rec, cfg, progress=False)
        blocks = run_in_blocks(rec, cfg, block_s=BLOCK_S)
    _same_results(one, blocks)
    # a block returns the rows of the cycles it reaches, not the whole matrix: 30 ms of a
    # 67 ms cycle at 1800 rpm reach two cycles at most
    with open_store(store) as s, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        part = process_block(
            s.recording("long"), cfg, one.crank, *plan_blocks(n, 1e6, cfg, BLOCK_S)[2]
        )
    nb = one.ae.values.shape[1]
    assert 0 < part.bins[1].size <= 2 * nb < one.ae.values.size
    assert 0 < part.spectrum[3].shape[1] <= 2 < one.crank.n_cycles
    # the impairments are seen once each: one NaN run across the edge, one clipped run across
    # the other (counted with min_run = 3 only when its two halves are joined)
    assert blocks.clipped_fraction == pytest.approx(clipped / n, rel=1e-12)
    assert "3300 non-finite samples in 1 run(s)" in " ".join(blocks.warnings)
    assert blocks.ae.attrs["masked_bins"] > 0
    # and the crank angle decodes the simulated speed despite the glitches and weak tooth
    truth = json.loads(store.with_name("long.truth.json").read_text())
    assert blocks.crank.rpm_mean == pytest.approx(truth["rpm_mean"], rel=0.01)


def _same_processed(a: h5py.Group, b: h5py.Group, where: str) -> None:
    """Datasets allclose (float32 ones to their rounding), attributes equal but times."""
    assert sorted(a) == sorted(b), where
    assert sorted(a.attrs) == sorted(b.attrs), where
    for key in a.attrs:
        if key not in TIMES:
            assert str(_no_time(a.attrs[key])) == str(_no_time(b.attrs[key])), f"{where}@{key}"
    for name in a:
        x, y = a[name], b[name]
        if isinstance(x, h5py.Group):
            _same_processed(x, y, f"{where}/{name}")
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, f"{where}/{name}"
        if x.dtype.kind == "f":
            rtol = 1e-6 if x.dtype == np.float32 else 1e-9
            np.testing.assert_allclose(y[()], x[()], rtol=rtol, err_msg=f"{where}/{name}")
        else:
            assert x[()].tobytes() == y[()].tobytes(), f"{where}/{name}"


def test_cluster_time_blocks_equal_one_process_run(bench, client, tmp_path):
    from distributed import get_task_stream

    from aetool.signal.pipeline import process_store

    store, _, cfg, serial, _, _ = bench
    copy = _fresh(store, tmp_path / "cluster.h5")
    with get_task_stream(client) as ts, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (result,) = process_store(copy, config=cfg, progress=False, client=client, block_s=BLOCK_S)
    keys = [str(t["key"]) for t in ts.data]
    assert sum("-block" in k for k in keys) >= 6  # it did run in time blocks
    assert sum("-crank-" in k for k in keys) == 1 and sum("-finish-" in k for k in keys) == 1
    _same_results(serial, result)
    with h5py.File(store, "r") as fa, h5py.File(copy, "r") as fb:
        _same_processed(
            fa["recordings/long/processed"], fb["recordings/long/processed"], "processed"
        )


def test_cli_workers_block_s_writes_the_in_process_store(bench, tmp_path):
    """``aetool process --workers 2 --block-s`` (its own cluster) against ``aetool process``."""
    pytest.importorskip("distributed")
    store, cfg_path, _, _, _, _ = bench
    here, there = _fresh(store, tmp_path / "here.h5"), _fresh(store, tmp_path / "there.h5")
    code, out_here, err = cli("process", here, "--config", cfg_path, "--json")
    assert code == 0, err
    code, out_there, err = cli(
        "process", there, "--config", cfg_path, "--workers", 2, "--block-s", BLOCK_S, "--json"
    )
    assert code == 0, err
    assert json.loads(out_there) == json.loads(out_here)
    with h5py.File(here, "r") as fa, h5py.File(there, "r") as fb:
        _same_processed(
            fa["recordings/long/processed"], fb["recordings/long/processed"], "processed"
        )
    for argv in (("--workers", 2, "--block-s", "0"), ("--block-s", "nan")):
        code, out, err = cli("process", there, *argv, "--json")
        assert code == 2 and "--block-s" in err and out == ""
