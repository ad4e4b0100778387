"""Bench simulator: every channel's sample count follows from one computation, so that the
channels of a single-rate recording share one count whatever the seed, rate and length."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from aetool.synth import SynthConfig, synthesize, write_recording
from aetool.synth.core import _Synth, sample_count

RATES_HZ = (2e5, 3e5, 4.4e5, 1e6, 1.5e6, 2e6, 2.5e6)


def test_sample_count_is_exact_against_integer_arithmetic():
    rng = np.random.default_rng(1)
    for _ in range(20000):
        n = int(rng.integers(1, 10**9))
        fs_main = int(rng.choice([200_000, 300_000, 440_000, 1_000_000, 2_000_000, 2_500_000]))
        fs = int(rng.choice([100, 10_000, 100_000, fs_main]))
        fs = min(fs, fs_main)
        want = (n - 1) * fs // fs_main + 1  # integer rates: exact floor division
        assert sample_count(n, float(fs_main), float(fs)) == want
        assert sample_count(n, float(fs_main), float(fs_main)) == n


def test_float_rounding_of_the_duration_would_lose_a_sample():
    # the counts below are ones where (n − 1)/fs · fs rounds below n − 1: the old per-signal
    # computation floor(duration · fs) + 1 gave n − 1 for them
    lost = [n for n in range(16_000_000, 16_020_000) if math.floor((n - 1) / 2e6 * 2e6) + 1 != n]
    assert lost, "pick another range: no count with a rounding loss"
    assert all(sample_count(n, 2e6, 2e6) == n for n in lost)


@pytest.mark.parametrize("fs_hz", RATES_HZ)
def test_all_channels_of_a_single_rate_run_share_the_count(fs_hz):
    for seed in range(25):
        for cycles in (1, 2, 7, 120):
            s = _Synth(SynthConfig(cycles=cycles, fs_hz=fs_hz, seed=seed), True, None, False)
            assert sample_count(s.n, fs_hz, fs_hz) == s.n
            assert s.duration_s == (s.n - 1) / fs_hz
            # a slower channel never runs past the last main sample
            for slow in (100e3, 10e3):
                m = sample_count(s.n, fs_hz, slow)
                assert (m - 1) / slow <= s.duration_s < m / slow


#: a short run at 200 kHz, 4000 rpm whose duration (n − 1)/fs rounds below n − 1 in floats
SHORT = dict(cycles=1, fs_hz=2e5, rpm=4000.0, seed=0, overrange_bursts=0)


def _writable() -> list[str]:
    from aetool.formats.registry import format_names, get_reader

    return [name for name in format_names() if get_reader(name).writable]


@pytest.mark.parametrize("fmt", _writable())
def test_every_format_writes_a_run_whose_duration_rounds_down(tmp_path, fmt):
    from aetool.formats.registry import get_reader

    reader = get_reader(fmt)
    n_wanted = _Synth(SynthConfig(**SHORT), True, None, False).n
    assert math.floor((n_wanted - 1) / 2e5 * 2e5) + 1 != n_wanted  # the case that failed
    result = synthesize(SynthConfig(**SHORT), single_rate=reader.single_rate)
    files = write_recording(result, tmp_path / "rec", fmt)
    truth = json.loads(next(f for f in files if f.name.endswith(".truth.json")).read_text())
    channels = truth["recording"]["channels"]
    assert truth["samples"] == n_wanted
    for ch in channels:
        assert ch["samples"] == sample_count(n_wanted, 2e5, ch["fs_hz"]), ch
    if reader.single_rate:
        assert {ch["samples"] for ch in channels} == {n_wanted}
