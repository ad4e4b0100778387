"""High-pass (against scipy) and wavelet denoising (against scikit-image and brute force)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import pywt
from aesig_helpers import make_recording
from scipy import signal as sps

from aetool.errors import InputError
from aetool.signal.denoise import (
    DenoiseSettings,
    denoise_array,
    sure_risk,
    sure_threshold,
    universal_threshold,
    wavelet_denoise,
    wavelet_denoise_info,
    wavelet_mra,
)
from aetool.signal.filters import design_highpass, highpass_array, lookahead_samples

RNG = np.random.default_rng(42)


@pytest.fixture(scope="module")
def rec1800():
    """1800 rpm, 60-2 wheel, 1 MS/s, bursts at 361° and 380°."""
    return make_recording(rpm=1800.0, cycles=8.3, fs=1e6)


X = RNG.standard_normal(60001) + 3.0 * np.sin(2 * np.pi * 500.0 * np.arange(60001) / 2e6)


@pytest.mark.parametrize("cutoff,order", [(100e3, 4), (2e3, 4), (20e3, 8)])
@pytest.mark.parametrize("chunk", [1000, 4096, 25000, 100000])
def test_zero_phase_chunked_equals_sosfiltfilt(cutoff, order, chunk):
    sos = design_highpass(cutoff, 2e6, order)
    ref = sps.sosfiltfilt(sos, X)
    y = highpass_array(X, 2e6, cutoff, order, zero_phase=True, chunk_samples=chunk)
    assert np.max(np.abs(y - ref)) <= 1e-6 * np.max(np.abs(ref))


def test_lookahead_bounds_the_error():
    sos = design_highpass(2e3, 2e6, 4)
    look = lookahead_samples(sos)
    ref = sps.sosfiltfilt(sos, X)
    # a too-short lookahead makes a visible error: the bound is doing the work
    from aetool.signal._stream import array_blocks, collect
    from aetool.signal.filters import zero_phase_blocks

    short = collect(
        zero_phase_blocks(array_blocks(X, 3000), X.size, sos, core=3000, lookahead=look // 50)
    )
    assert np.max(np.abs(short - ref)) > 1e-6 * np.max(np.abs(ref))


@pytest.mark.parametrize("chunk", [777, 60001])
def test_causal_chunked_equals_sosfilt(chunk):
    sos = design_highpass(100e3, 2e6, 4)
    y = highpass_array(X, 2e6, zero_phase=False, chunk_samples=chunk)
    np.testing.assert_array_equal(y, sps.sosfilt(sos, X))


def test_highpass_removes_low_frequencies():
    y = highpass_array(X, 2e6, 100e3)
    # the 500 Hz sine (amplitude 3) is gone; the white noise above 100 kHz stays
    lo = np.abs(np.fft.rfft(y))[:20].max() / np.abs(np.fft.rfft(X))[:20].max()
    assert lo < 1e-4  # -80 dB (end effects of the finite record included)
    assert 0.8 < np.std(y) < 1.0


def test_bad_cutoff_names_key_and_unit():
    with pytest.raises(InputError, match=r"cutoff_hz = 2e\+06 Hz.*Nyquist"):
        design_highpass(2e6, 2e6)


def test_highpass_recording_history(rec1800):
    rec, _ = rec1800
    out = rec.highpass(cutoff_hz=150e3)
    assert out.history[-1]["step"] == "highpass"
    assert out.history[-1]["parameters"]["cutoff_hz"] == 150e3
    assert out.channel("ae").data is not rec.channel("ae").data
    sos = design_highpass(150e3, 1e6, 4)
    np.testing.assert_allclose(
        out.channel("ae").data,
        sps.sosfiltfilt(sos, rec.channel("ae").values()),
        atol=1e-9 * np.abs(out.channel("ae").data).max(),
    )


# ---------------------------------------------------------------------- denoising

skimage_restoration = pytest.importorskip("skimage.restoration")


def _noisy_bursts(n=2**14 + 37, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    clean = np.zeros(n)
    for c in (2000, 7000, 12000):
        clean += np.exp(-0.5 * ((t - c) / 80.0) ** 2) * np.sin(0.3 * t)
    return clean, clean + 0.2 * rng.standard_normal(n)


@pytest.mark.parametrize("method", ["VisuShrink", "BayesShrink"])
@pytest.mark.parametrize("mode", ["soft", "hard"])
@pytest.mark.parametrize("wavelet,level", [("db4", 4), ("sym8", None), ("haar", 6), ("coif3", 3)])
def test_equals_skimage(method, mode, wavelet, level):
    _, x = _noisy_bursts()
    ref = skimage_restoration.denoise_wavelet(
        x, wavelet=wavelet, method=method, mode=mode, wavelet_levels=level, rescale_sigma=True
    )
    y = wavelet_denoise(
        x, wavelet=wavelet, level=level, method=method, mode=mode, sigma_mode="finest"
    )
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-10)


def test_equals_skimage_with_given_sigma():
    _, x = _noisy_bursts(seed=3)
    ref = skimage_restoration.denoise_wavelet(
        x,
        sigma=0.25,
        wavelet="db2",
        method="BayesShrink",
        mode="soft",
        wavelet_levels=5,
        rescale_sigma=False,
    )
    y = wavelet_denoise(x, wavelet="db2", level=5, method="BayesShrink", sigma=0.25)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-10)


def test_sure_threshold_minimises_the_risk():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.standard_normal(900), 4.0 + rng.standard_normal(100)])
    t = sure_threshold(x, 1.0)
    ts = np.abs(x)
    risks = np.array([sure_risk(x, v) for v in ts])
    t_brute = ts[np.argmin(risks)]
    assert t == pytest.approx(min(t_brute, np.sqrt(2 * np.log(x.size))))
    assert sure_risk(x, t) <= risks.min() + 1e-9


def test_sure_sparse_level_falls_back_to_universal():
    rng = np.random.default_rng(2)
    x = 0.5 * rng.standard_normal(4096)
    assert sure_threshold(x, 0.5) == pytest.approx(universal_threshold(0.5, 4096))


@pytest.mark.parametrize(
    "method,mode", [("SureShrink", "soft"), ("BayesShrink", "garrote"), ("VisuShrink", "soft")]
)
def test_denoising_improves_snr(method, mode):
    clean, x = _noisy_bursts(seed=5)
    y = wavelet_denoise(x, wavelet="sym4", level=5, method=method, mode=mode)
    assert np.mean((y - clean) ** 2) < 0.5 * np.mean((x - clean) ** 2)


def test_level_sigma_differs_from_finest_on_coloured_noise():
    rng = np.random.default_rng(7)
    x = sps.lfilter([1.0], [1.0, -0.9], rng.standard_normal(8192))  # red noise
    _, per_level = wavelet_denoise_info(x, sigma_mode="level")
    _, finest = wavelet_denoise_info(x, sigma_mode="finest")
    assert len(set(np.round(per_level["sigmas"], 9))) > 1
    assert len(set(finest["sigmas"])) == 1
    assert per_level["sigmas"][0] > 3 * per_level["sigmas"][-1]


@pytest.mark.parametrize("chunk", [1024, 3001, 9000])
def test_chunked_with_fixed_threshold_equals_one_shot(chunk):
    _, x = _noisy_bursts()
    s = DenoiseSettings(wavelet="sym4", level=5, threshold=0.3)
    np.testing.assert_allclose(
        denoise_array(x, s, chunk_samples=chunk), wavelet_denoise(x, s), rtol=0, atol=1e-12
    )


def test_chunked_estimated_thresholds_close_to_one_shot():
    clean, x = _noisy_bursts(n=2**16)
    s = DenoiseSettings(wavelet="sym4", level=4, method="BayesShrink")
    y_chunk = denoise_array(x, s, chunk_samples=2**14)
    y_one = wavelet_denoise(x, s)
    # thresholds are per block: not identical, but equally good
    e_chunk = np.mean((y_chunk - clean) ** 2)
    e_one = np.mean((y_one - clean) ** 2)
    assert e_chunk < 1.2 * e_one


def test_bad_settings_named():
    with pytest.raises(InputError, match="denoise method = 'Bogus'"):
        DenoiseSettings(method="Bogus")
    with pytest.raises(InputError, match="orthogonal"):
        DenoiseSettings(wavelet="bior2.2")
    with pytest.raises(InputError, match="SureShrink"):
        DenoiseSettings(method="SureShrink", mode="hard")


def test_mra_components_sum_and_bands():
    _, x = _noisy_bursts()
    m = wavelet_mra(x, 2e6, "sym4", 4)
    np.testing.assert_allclose(m.components.sum(axis=0), x, atol=1e-10)
    assert m.labels == ("A4", "D4", "D3", "D2", "D1")
    assert m.bands_hz[-1] == (500e3, 1e6) and m.bands_hz[0] == (0.0, 2e6 / 32)
    # a 300 kHz tone lands in D2 (250–500 kHz)
    tone = np.sin(2 * np.pi * 300e3 * np.arange(8192) / 2e6)
    e = wavelet_mra(tone, 2e6, "sym8", 4).to_dataframe().set_index("component")["energy_fraction"]
    assert e["D2"] > 0.8
    assert m.plot().axes[-1].get_xlabel() == "time [ms]"


def _realdata() -> Path:
    return (
        Path(__file__).resolve().parents[2]
        / ".."
        / "shared"
        / "realdata"
        / "vallenae"
        / "examples"
        / "steel_plate"
    )


@pytest.mark.realdata
def test_real_ae_waveform_denoise_equals_skimage():
    tradb = _realdata() / "sample.tradb"
    if not tradb.exists():
        pytest.skip("realdata not available")
    vae = pytest.importorskip("vallenae")
    with vae.io.TraDatabase(str(tradb)) as db:
        y, _t = db.read_wave(1)
    y = np.asarray(y, dtype=np.float64)
    ref = skimage_restoration.denoise_wavelet(
        y, wavelet="db4", method="BayesShrink", mode="soft", wavelet_levels=4, rescale_sigma=True
    )
    np.testing.assert_allclose(
        wavelet_denoise(y, wavelet="db4", level=4, sigma_mode="finest"), ref, atol=1e-10
    )
    assert pywt.dwt_max_level(y.size, 8) >= 4


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(n=st.integers(200, 20000), chunk=st.integers(64, 9000), seed=st.integers(0, 10_000))
def test_chunking_never_changes_results(n, chunk, seed):
    x = np.random.default_rng(seed).standard_normal(n)
    sos = design_highpass(50e3, 1e6, 4)
    if n > 3 * (2 * sos.shape[0] + 1):
        ref = sps.sosfiltfilt(sos, x)
        y = highpass_array(x, 1e6, 50e3, 4, zero_phase=True, chunk_samples=chunk)
        assert np.max(np.abs(y - ref)) <= 1e-6 * np.max(np.abs(ref))
    s = DenoiseSettings(wavelet="db4", level=3, threshold=0.5)
    np.testing.assert_allclose(
        denoise_array(x, s, chunk_samples=chunk), wavelet_denoise(x, s), atol=1e-12
    )


def test_sure_is_an_unbiased_estimate_of_the_soft_threshold_risk():
    """Stein (1981): E[SURE(t)] = E‖η_t(x) − θ‖² for x = θ + N(0, 1); checked by Monte Carlo
    against the true risk, which needs θ (SURE itself does not)."""
    rng = np.random.default_rng(11)
    theta = np.concatenate([np.zeros(400), rng.uniform(-6, 6, 100)])
    for t in (0.5, 1.5, 3.0):
        sure, true = [], []
        for _ in range(400):
            x = theta + rng.standard_normal(theta.size)
            sure.append(sure_risk(x, t))
            soft = np.sign(x) * np.maximum(np.abs(x) - t, 0.0)
            true.append(np.sum((soft - theta) ** 2))
        # the two means agree within a few standard errors of the Monte Carlo
        se = np.std(np.array(sure) - np.array(true)) / np.sqrt(len(sure))
        assert abs(np.mean(sure) - np.mean(true)) < 4 * se + 1e-9
