"""Angle-domain binning, resampling, events and STFT on recordings with known content."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from aesig_helpers import make_recording

from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal._stream import array_blocks
from aetool.signal.angle import bin_energy
from aetool.signal.events import EventSettings, detect_events, parabolic_peak
from aetool.signal.spectral import angle_series_to_time, make_stft, stft_of_series, stft_segments


@pytest.fixture(scope="module")
def processed():
    rec, truth = make_recording(rpm=1800.0, cycles=10.3, fs=1e6, seed=4)
    ca = rec.crank_angle()
    clean = rec.highpass(cutoff_hz=100e3).denoise()
    return rec, truth, ca, clean.cycles(crank=ca)


def test_rms_of_a_sine_in_every_bin():
    rec, _ = make_recording(rpm=1500.0, cycles=3.3, fs=1e6, ae=False)
    ca = rec.crank_angle()
    n = rec.channel("encoder").n_samples
    x = 0.7 * np.sin(2 * np.pi * 123.4e3 * np.arange(n) / 1e6)
    m = bin_energy(array_blocks(x, 50000), ca, 1e6, 0.0, bin_deg=1.0)
    # ~ 111 samples per bin: the RMS of a sine is A/sqrt(2) up to one partial period
    np.testing.assert_allclose(m.values, 0.7 / np.sqrt(2), rtol=0.02)


def test_binning_conserves_energy_and_chunking_is_exact():
    rec, _ = make_recording(rpm=1800.0, cycles=3.3, fs=1e6, ae=False)
    ca = rec.crank_angle()
    x = np.random.default_rng(3).standard_normal(rec.channel("encoder").n_samples)
    a = bin_energy(array_blocks(x, x.size), ca, 1e6, 0.0, 0.1)
    b = bin_energy(array_blocks(x, 9999), ca, 1e6, 0.0, 0.1)
    np.testing.assert_allclose(a.values, b.values, rtol=1e-9)
    t0, t1 = ca.cycle_start_times_s[0], ca.time_at(720.0 * (ca.first_cycle + ca.n_cycles))
    i0, i1 = int(np.ceil(t0 * 1e6 - 1e-9)), int(np.ceil(t1 * 1e6 - 1e-9))
    # energy: sum over bins of count·rms² equals Σx² over the complete cycles
    binner_total = np.nansum(a.values**2 * _counts(ca, 0.1))
    assert binner_total == pytest.approx(np.sum(x[i0:i1] ** 2), rel=1e-9)


def _counts(ca, bin_deg):
    from aetool.signal.angle import EnergyBinner

    b = EnergyBinner(ca, 1e6, 0.0, bin_deg)
    n = int(np.ceil(ca.t_stop_s * 1e6)) + 10
    b.add(0, np.ones(n))
    return b.count


def test_events_found_at_known_angles(processed):
    _, _, _, cm = processed
    ev = detect_events(cm)
    tdc, late = ev.events
    assert tdc.detected and late.detected
    assert tdc.peak_deg == pytest.approx(361.0, abs=0.15)
    assert late.peak_deg == pytest.approx(380.0, abs=0.15)
    assert tdc.peak_ci_deg[0] <= 361.0 + 0.1 and tdc.peak_ci_deg[1] >= 361.0 - 0.1
    assert late.peak_ci_deg[0] < late.peak_deg < late.peak_ci_deg[1]
    assert tdc.prominence > 0 and tdc.snr_db > 30
    assert late.cycles_detected == cm.n_cycles
    per = late.per_cycle["peak_deg"]
    assert np.all(np.abs(per - 380.0) < 1.0)
    js = ev.to_json()
    assert set(js[0]) >= {
        "window_deg",
        "peak_deg",
        "peak_ci_deg",
        "amplitude",
        "prominence",
        "snr_db",
        "detected",
    }


def test_no_event_in_a_noise_only_window(processed):
    _, _, _, cm = processed
    for wins in ([(150.0, 170.0)], [(500.0, 520.0)], [(600.0, 610.0)]):
        e = detect_events(cm, windows=wins).events[0]
        assert not e.detected
        assert (
            e.peak_deg is None
            and e.peak_ci_deg is None
            and e.amplitude is None
            and e.prominence is None
        )
        assert e.snr_db < 16.0
        assert e.to_json()["detected"] is False


def test_no_false_event_across_seeds():
    # pure noise: the rule must stay silent in every window
    for seed in range(4):
        rec, _ = make_recording(rpm=1800.0, cycles=5.3, fs=1e6, events=(), seed=seed)
        cm = rec.cycles()
        ev = detect_events(cm, windows=[(350, 370), (375, 385), (100, 120), (640, 660)])
        assert not any(e.detected for e in ev.events)


def test_bootstrap_is_reproducible(processed):
    _, _, _, cm = processed
    a = detect_events(cm, EventSettings(seed=11)).events[1].peak_ci_deg
    b = detect_events(cm, EventSettings(seed=11)).events[1].peak_ci_deg
    assert a == b


def test_parabolic_peak_exact_on_a_parabola():
    x = np.arange(10.0)
    y = -((x - 4.3) ** 2) + 2.0
    d, h = parabolic_peak(y, 4)
    assert d == pytest.approx(0.3) and h == pytest.approx(2.0)


def test_bad_windows_named():
    with pytest.raises(InputError, match=r"events window = \[380, 375\]"):
        EventSettings(windows=((380, 375),))


def test_cycle_matrix_outputs(processed):
    _, _, _, cm = processed
    df = cm.to_dataframe()
    assert {"mean", "median", "p5", "p95"} <= set(df.columns)
    assert df.index.name == "angle_deg" and len(df) == 7200
    fig = cm.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "crank angle [deg]" and "[V]" in ax.get_ylabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("360" in lab for lab in labels) and any("375–385" in lab for lab in labels)
    assert "CycleMatrix" in cm._repr_html_()
    assert cm.cycles_dataframe().shape == cm.values.shape


def test_pressure_on_angle_grid(processed):
    rec, _, ca, _ = processed
    p = rec.cycles(channel="Pressure", crank=ca, bin_deg=0.5)
    ens = p.ensemble()
    assert p.angle_deg[np.nanargmax(ens)] == pytest.approx(365.0, abs=0.5)
    # 60 bar Gaussian + 1 bar: the peak value survives anti-aliasing
    assert np.nanmax(ens) == pytest.approx(61.0, rel=0.01)


def test_fast_channel_is_antialiased_before_interpolation():
    rec, truth = make_recording(rpm=1800.0, cycles=3.3, fs=1e6, ae=False)
    ca = rec.crank_angle()
    n = rec.channel("encoder").n_samples
    t = np.arange(n) / 1e6
    # a slow pressure-like curve plus a 200 kHz tone that must not alias into the 1° grid
    slow = np.sin(2 * np.pi * np.mod(truth.theta(t), 720.0) / 720.0)
    ch = Channel("X", "other", slow + 0.5 * np.sin(2 * np.pi * 200e3 * t), 1e6, "V")
    m = Recording("x", {"X": ch, **rec.channels}, crank=rec.crank).cycles(
        channel="X", crank=ca, bin_deg=1.0
    )
    assert m.attrs["antialias_taps"] > 0
    expect = np.sin(2 * np.pi * m.angle_deg / 720.0)
    assert np.nanmax(np.abs(m.values - expect)) < 0.02


# ---------------------------------------------------------------------- STFT


@pytest.mark.parametrize(
    "nperseg,hop,chunk", [(256, 64, 5000), (1024, 1024, 7777), (255, 100, 100000)]
)
def test_chunked_stft_equals_one_shot(nperseg, hop, chunk):
    x = np.random.default_rng(0).standard_normal(60001)
    sft = make_stft(1e6, nperseg, hop)
    ref = np.abs(sft.stft(x)) ** 2
    parts = list(stft_segments(array_blocks(x, chunk), x.size, sft))
    p = np.concatenate([a for a, _ in parts])
    power = np.concatenate([b for _, b in parts], axis=1)
    np.testing.assert_array_equal(p, np.arange(sft.p_min, sft.p_max(x.size)))
    np.testing.assert_allclose(power, ref, rtol=1e-5, atol=1e-6 * ref.max())


def test_psd_scaling_parseval():
    x = 0.3 * np.random.default_rng(1).standard_normal(200000)
    sp = stft_of_series(x, 1e6, 512, 256)
    assert sp.band_energy(0, 5e5).mean() == pytest.approx(0.09, rel=0.02)


@pytest.mark.parametrize(("f0_hz", "amp"), [(123_456.7, 0.25), (250_000.0, 1.5), (17_890.0, 3.0)])
def test_sine_psd_peak_and_band_power(f0_hz, amp):
    """A sine of known frequency and amplitude: the PSD peaks in the bin holding f0 and the band
    power around it is A²/2 (Parseval), whatever the tone's position between bins."""
    fs = 1e6
    t = np.arange(400_000) / fs
    x = amp * np.sin(2 * np.pi * f0_hz * t + 0.3) + 0.2  # a DC offset must stay out of the band
    sp = stft_of_series(x, fs, 1024, 256)
    df = sp.freqs_hz[1] - sp.freqs_hz[0]
    assert df == pytest.approx(fs / 1024)
    inner = slice(4, -4)  # frames whose window lies wholly inside the signal
    mean_psd = sp.power[:, inner].mean(axis=1)
    above_dc = sp.freqs_hz > 3 * df
    assert abs(sp.freqs_hz[above_dc][np.argmax(mean_psd[above_dc])] - f0_hz) <= 0.5 * df
    # the Hann window spreads the tone over ±2 bins; ±5 bins hold all of it
    band = sp.band_energy(f0_hz - 5 * df, f0_hz + 5 * df)[inner]
    np.testing.assert_allclose(band, amp**2 / 2, rtol=2e-3)
    # nothing between the DC and the tone, and the DC term is the offset squared
    assert sp.band_energy(3 * df, f0_hz - 6 * df)[inner].max() < 1e-6 * amp**2
    np.testing.assert_allclose(sp.band_energy(0.0, 2 * df)[inner], 0.2**2, rtol=2e-3)


def test_model_series_liner_mode_band():
    # friction force versus crank angle at 1800 rpm with a 1229 Hz liner-mode oscillation
    rpm = 1800.0
    angle = np.arange(0.0, 720.0 * 4, 0.1)
    t_s = angle / (6 * rpm)
    force = 20.0 * np.sin(np.deg2rad(angle)) + 2.0 * np.sin(2 * np.pi * 1229.0 * t_s)
    _t, v, fs = angle_series_to_time(angle, force, rpm)
    assert fs == pytest.approx(6 * rpm / 0.1)
    sp = stft_of_series(v, fs, nperseg=1024)
    f_peak = sp.freqs_hz[
        np.argmax(sp.power[sp.freqs_hz > 500].mean(axis=1)) + np.sum(sp.freqs_hz <= 500)
    ]
    assert f_peak == pytest.approx(1229.0, abs=sp.freqs_hz[1])
    liner = sp.band_energy(1000, 1600).mean()
    assert liner == pytest.approx(2.0**2 / 2, rel=0.15)
    with pytest.raises(InputError, match="not uniformly spaced"):
        angle_series_to_time(np.array([0, 1, 3.0]), np.zeros(3), rpm)


def test_stft_recording_angle_axis(processed):
    rec, _truth, ca, _ = processed
    sp = rec.stft(crank=ca, nperseg=256, hop=128, start_s=0.02, stop_s=0.06)
    np.testing.assert_allclose(sp.angle_deg, ca.angle_at(sp.times_s))
    assert abs(sp.times_s[0] - 0.02) < 2e-4
    fig = sp.plot(axis="angle")
    assert "crank angle" in fig.axes[0].get_xlabel()
    assert sp.plot().axes[0].get_ylabel() == "frequency [kHz]"
    # the bursts carry 250 kHz: the band energy there peaks near 361°
    e = sp.band_energy(200e3, 300e3)
    assert np.mod(sp.angle_deg[np.argmax(e)], 720.0) == pytest.approx(361.0, abs=3.0)


@pytest.mark.parametrize("rows", [1, 2, 3, 8, 119])
def test_percentiles_per_bin_are_numpys(rows):
    """The cycle statistics per bin equal numpy's nanpercentile / nanmedian (the reference),
    with NaN bins (masked cycles) left out and all-NaN bins NaN, for odd and even counts."""
    import warnings

    from aetool.signal.angle import PERCENTILES, CycleMatrix, nan_percentiles

    rng = np.random.default_rng(rows)
    v = rng.gamma(2.0, 1.5, (rows, 720))
    v[rng.random(v.shape) < 0.25] = np.nan
    v[:, 7] = np.nan
    v[:, 9] = 4.25  # ties
    qs = (*PERCENTILES, 0.0, 50.0, 100.0, 12.5, 99.9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        expected = np.nanpercentile(v, qs, axis=0)
        median = np.nanmedian(v, axis=0)
    got = nan_percentiles(v, qs)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=0)
    m = CycleMatrix(v, np.arange(720) + 0.5, np.arange(rows), "AE RMS", "V", 1.0)
    stats = m.stats()
    np.testing.assert_allclose(stats["median"], median, rtol=1e-15, atol=0)
    for q in PERCENTILES:
        np.testing.assert_allclose(stats[f"p{q}"], expected[qs.index(q)], rtol=1e-15, atol=0)
    with pytest.raises(InputError, match="p<q>"):
        m.ensemble("p150")
