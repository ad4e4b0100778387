"""Crank-angle decoding against the analytic θ(t) of the test recordings."""

from __future__ import annotations

import numpy as np
import pytest
from aesig_helpers import make_recording, wheel_signal

from aetool.errors import InputError
from aetool.recording import Channel, Recording
from aetool.signal.crank import crank_angle
from aetool.signal.edges import find_edges


def _angle_error(ca, truth, n=20000):
    t = np.linspace(ca.t_start_s, ca.t_stop_s, n)
    return np.abs(ca.angle_at(t) - truth.theta(t)).max()


@pytest.mark.parametrize("rpm", [1000.0, 1800.0])
def test_wheel_60_2_angle_speed_phase(rpm):
    rec, truth = make_recording(rpm=rpm, cycles=4.5, ae=False, theta0=400.0)
    ca = rec.crank_angle()
    assert ca.source == "encoder" and ca.accuracy == "high" and ca.phase_method == "pressure"
    assert _angle_error(ca, truth) < 0.05
    assert ca.n_cycles >= 3
    _, rev_rpm = ca.revolution_rpm()
    k = np.arange(np.ceil(ca.knot_angles_deg[0] / 360), np.floor(ca.knot_angles_deg[-1] / 360) + 1)
    dense_t = np.linspace(0.0, ca.t_stop_s + 1e-3, 400001)
    t_rev_true = np.interp(360.0 * k, truth.theta(dense_t), dense_t)
    np.testing.assert_allclose(rev_rpm, 60.0 / np.diff(t_rev_true), rtol=2e-4)
    t = np.linspace(ca.t_start_s, ca.t_stop_s, 5000)
    assert np.max(np.abs(ca.speed_rpm(t) / truth.rpm_at(t) - 1)) < 0.01
    assert abs(ca.rpm_mean / rpm - 1) < 0.005
    # cycle starts are the 720° crossings
    wrapped = (truth.theta(ca.cycle_start_times_s) + 360.0) % 720.0 - 360.0
    np.testing.assert_allclose(wrapped, 0.0, atol=0.05)
    df = ca.to_dataframe()
    assert {"t_s", "theta_deg", "rpm", "cycle"} <= set(df.columns)
    assert "CrankAngle" in ca._repr_html_()
    fig = ca.plot()
    assert fig.axes[0].get_xlabel() == "time [s]"


def test_chunked_edges_equal_one_shot():
    rec, _ = make_recording(rpm=1800.0, cycles=2.5, ae=False)
    enc = rec.channel("encoder")
    a, _ = find_edges(enc, chunk_samples=enc.n_samples)
    b, _ = find_edges(enc, chunk_samples=1777)
    np.testing.assert_array_equal(a, b)


def test_run_up_and_mid_cycle_start():
    rec, truth = make_recording(rpm=1200.0, cycles=6.0, ramp=600.0, ae=False, theta0=517.0)
    ca = rec.crank_angle()
    assert _angle_error(ca, truth) < 0.05
    _, rev = ca.revolution_rpm()
    assert rev[-1] > rev[0] * 1.05


def test_36_1_wheel_with_missed_and_extra_tooth():
    rec, truth = make_recording(rpm=1500.0, cycles=4.2, teeth=36, missing=1, ae=False)
    enc = rec.channel("encoder")
    x = np.array(enc.data, copy=True)
    t = np.arange(x.size) / enc.fs_hz
    theta = truth.theta(t)
    # a missed tooth: blank tooth 17 in one revolution (θ in [1000°, 1360°))
    pitch = 10.0
    u = (
        np.mod(theta + 12.0, 360.0) / pitch
    )  # tooth coordinate: tooth k is high for u in [k, k + 0.5)
    x[(theta >= 1000) & (theta < 1360) & (u > 16.8) & (u < 17.7)] = 0.0
    # an extra tooth: a 1.5°-wide pulse in the low half of tooth 20 in another revolution
    x[(theta >= 1500) & (theta < 1860) & (u > 20.65) & (u < 20.8)] = 5.0
    rec2 = Recording("r", {**rec.channels, "Encoder": enc.with_data(x)}, crank=rec.crank)
    # by default the 1.5° pulse is narrower than min_pulse_deg (a fifth of the 10° pitch): a glitch
    ca = rec2.crank_angle()
    assert len(ca.diagnostics["repaired_missed_s"]) == 1
    assert ca.diagnostics["glitch_edges_removed"] == 2
    assert _angle_error(ca, truth) < 0.2
    # with the glitch filter off it is an extra tooth, repaired
    ca = rec2.crank_angle(min_pulse_deg=0.0)
    assert len(ca.diagnostics["repaired_missed_s"]) == 1
    assert len(ca.diagnostics["repaired_extra_s"]) == 1
    assert _angle_error(ca, truth) < 0.2
    # refuse when repairs exceed the limit, naming count and time
    with pytest.raises(InputError, match=r"too many tooth errors.*1 missed and 1 extra.* s"):
        rec2.crank_angle(max_repairs=1, min_pulse_deg=0.0)


def test_36_2_2_two_gap_wheel():
    rec, truth = make_recording(rpm=1800.0, cycles=4.2, teeth=36, missing=2, gaps=2, ae=False)
    ca = rec.crank_angle(gaps=2)
    assert _angle_error(ca, truth) < 0.05


def test_ppr_encoder_with_tdc_marker():
    rpm, fs = 1500.0, 1e6
    rec, truth = make_recording(
        rpm=rpm, cycles=4.2, teeth=360, missing=0, ae=False, tdc_offset_deg=20.3, encoder_noise=0.0
    )
    t = np.arange(rec.channel("encoder").n_samples) / fs
    marker = wheel_signal(truth.theta(t), teeth=1, missing=0, tdc_offset_deg=20.3, rise_frac=0.002)
    marker = np.where(np.mod(truth.theta(t) + 20.3, 360.0) < 5.0, 5.0, 0.0)
    rec2 = Recording(
        "p", {**rec.channels, "TDC": Channel("TDC", "tdc", marker, fs, "V")}, crank=rec.crank
    )
    ca = rec2.crank_angle()
    assert _angle_error(ca, truth) < 0.1
    bare = Recording("p", dict(rec.channels), crank=rec.crank)
    with pytest.raises(InputError, match="'tdc' marker"):
        bare.crank_angle()


def test_cam_phase():
    rec, truth = make_recording(rpm=1800.0, cycles=4.2, ae=False, phase="cam")
    fs = 1e6
    t = np.arange(rec.channel("encoder").n_samples) / fs
    cam = np.where(
        (np.mod(truth.theta(t), 720.0) > 330.0) & (np.mod(truth.theta(t), 720.0) < 350.0), 5.0, 0.0
    )
    rec2 = Recording(
        "c", {**rec.channels, "Cam": Channel("Cam", "cam", cam, fs, "V")}, crank=rec.crank
    )
    ca = rec2.crank_angle()
    assert ca.phase_method == "cam"
    assert _angle_error(ca, truth) < 0.05


def test_phase_none_warns():
    rec, _ = make_recording(rpm=1800.0, cycles=3.2, ae=False, phase="none")
    ca = rec.crank_angle()
    assert any("phase" in w for w in ca.diagnostics["warnings"])


@pytest.mark.parametrize("period", [720.0, 360.0])
def test_angle_channel(period):
    rec, truth = make_recording(rpm=1800.0, cycles=4.2, ae=False, encoder=False)
    fs = 200e3
    t = np.arange(int(4.2 * 120 / 1800 * fs)) / fs
    ang = np.mod(truth.theta(t), period)
    rec2 = Recording(
        "a", {**rec.channels, "Angle": Channel("Angle", "angle", ang, fs, "deg")}, crank=rec.crank
    )
    ca = crank_angle(rec2, chunk_samples=5000)
    assert ca.source == "angle"
    assert _angle_error(ca, truth) < 0.01


def test_speed_channel_with_tdc_marker_is_low_accuracy():
    rec, truth = make_recording(rpm=1800.0, cycles=4.2, ae=False, encoder=False)
    fs = 100e3
    t = np.arange(int(4.2 * 120 / 1800 * fs)) / fs
    theta = truth.theta(t)
    marker = np.where(np.mod(theta + 12.0, 360.0) < 5.0, 5.0, 0.0)
    chans = {
        **rec.channels,
        "Speed": Channel("Speed", "speed", truth.rpm_at(t), fs, "rpm"),
        "TDC": Channel("TDC", "tdc", marker, fs, "V"),
    }
    ca = crank_angle(Recording("s", chans, crank=rec.crank))
    assert ca.source == "speed" and ca.accuracy == "low"
    assert _angle_error(ca, truth) < 0.5


def test_no_encoder_names_the_role():
    rec, _ = make_recording(ae=True, encoder=False, cycles=2.5)
    with pytest.raises(InputError, match="no 'encoder' or 'angle' channel"):
        rec.crank_angle()


def test_no_gap_where_one_is_configured():
    rec, _ = make_recording(rpm=1800.0, cycles=3.2, missing=0, ae=False, crank_extra={"missing": 2})
    with pytest.raises(InputError, match="no gap of 2 missing teeth"):
        rec.crank_angle()


def test_fewer_than_two_cycles():
    rec, _ = make_recording(rpm=1800.0, cycles=1.6, ae=False)
    with pytest.raises(InputError, match=r"[01] complete 720° cycle\(s\).*at least 2"):
        rec.crank_angle()


def test_speed_outside_plausible_range():
    rec, _ = make_recording(rpm=1800.0, cycles=3.2, ae=False)
    with pytest.raises(InputError, match="outside the plausible range 100–1500 rpm"):
        rec.crank_angle(rpm_max=1500.0)


def test_bad_setting_is_named():
    rec, _ = make_recording(rpm=1800.0, cycles=2.5, ae=False)
    with pytest.raises(InputError, match=r"\[crank\] gaps = 3: expected 1 or 2"):
        rec.crank_angle(gaps=3)
    with pytest.raises(InputError, match="unknown setting 'bogus'"):
        rec.crank_angle(bogus=1)


def test_speed_channel_without_marker_uses_the_pressure_peak():
    rec, truth = make_recording(rpm=1800.0, cycles=4.2, ae=False, encoder=False)
    fs = 100e3
    t = np.arange(int(4.2 * 120 / 1800 * fs)) / fs
    chans = {**rec.channels, "Speed": Channel("Speed", "speed", truth.rpm_at(t) / 60.0, fs, "Hz")}
    ca = crank_angle(Recording("s", chans, crank=rec.crank))
    assert ca.accuracy == "low"
    # the test pressure peaks 5° after firing TDC, which this method takes as TDC
    err = ca.angle_at(t[1000:-1000]) - truth.theta(t[1000:-1000])
    assert np.median(err) == pytest.approx(-5.0, abs=0.5)
    assert any("pressure peak" in w for w in ca.diagnostics["warnings"])
