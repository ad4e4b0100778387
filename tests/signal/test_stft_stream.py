"""The streamed STFT equals ``scipy.signal.ShortTimeFFT.stft`` of the whole signal."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.signal.spectral import StftStream, make_stft


@pytest.mark.parametrize(
    "nperseg, hop, window", [(1024, 1024, "hann"), (256, 64, "hann"), (255, 100, "hamming")]
)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("block", [7777, 100_003])
def test_streamed_power_equals_shorttimefft(nperseg, hop, window, dtype, block):
    sft = make_stft(1e6, nperseg, hop, window)
    x = np.random.default_rng(0).normal(size=100_003).astype(dtype)
    reference = np.abs(sft.stft(x.astype(np.float64))) ** 2
    stream = StftStream(sft, x.size)
    parts, indices = [], []
    for a in range(0, x.size, block):
        p, power = stream.add(x[a : a + block])
        parts.append(power)
        indices.append(p)
    p, power = stream.finish()
    parts.append(power)
    indices.append(p)
    got = np.concatenate(parts, axis=1)
    assert got.shape == reference.shape
    np.testing.assert_array_equal(np.concatenate(indices), np.arange(sft.p_min, sft.p_max(x.size)))
    # float32 power: agreement to single precision of the largest value
    np.testing.assert_allclose(got, reference, rtol=0, atol=1e-6 * reference.max())
