"""Bench simulator: the ground truth must agree with the signals it comes with."""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal as sps

from aetool.errors import InputError
from aetool.synth import EventSpec, SynthConfig, synthesize, write_recording
from aetool.synth.signals import burst_envelope, burst_envelope_peak

QUIET = dict(
    noise_white_V=0.0,
    noise_pink_V=0.0,
    mains_V=0.0,
    slap_V=0.0,
    friction_V=0.0,
    overrange_bursts=0,
    encoder_noise_V=0.0,
)


@pytest.fixture(scope="module")
def rec():
    return synthesize(cycles=3, seed=7)


@pytest.fixture(scope="module")
def quiet():
    return synthesize(cycles=4, seed=11, **QUIET)


def physical(sig) -> np.ndarray:
    return np.asarray(sig.data, dtype=float) * sig.scale + sig.offset


def rising_edges(sig, level: float) -> np.ndarray:
    """Times (s) where the channel crosses ``level`` upward, linearly interpolated."""
    v = physical(sig)
    i = np.nonzero((v[:-1] < level) & (v[1:] >= level))[0]
    return (i + (level - v[i]) / (v[i + 1] - v[i])) / sig.fs_hz


def wrapped(x: np.ndarray, period: float) -> np.ndarray:
    return (x + period / 2) % period - period / 2


# ---------------------------------------------------------------- crank angle and wheel
def test_encoder_edges_at_true_tooth_angles(rec):
    wheel = rec.truth["wheel"]
    t = rising_edges(rec.signal("Encoder"), wheel["edge_level_V"])
    theta = rec.true_angle_deg(t)
    err = wrapped(theta - wheel["first_tooth_edge_deg"], wheel["pitch_deg"])
    assert np.max(np.abs(err)) < 0.01  # noise 20 mV on a 5 µs edge: well under 0.01°
    tooth = np.rint(((theta - wheel["first_tooth_edge_deg"]) % 360) / wheel["pitch_deg"]) % 60
    assert set(tooth.astype(int)) == set(range(58))  # 60-2: teeth 58 and 59 missing
    # one gap per revolution: spacing of about 3 pitches
    gaps = np.diff(theta) > 2.5 * wheel["pitch_deg"]
    revs = (theta[-1] - theta[0]) / 360
    assert abs(gaps.sum() - revs) <= 1
    # TDC is tdc_offset_deg after the first tooth after the gap
    first = theta[1:][gaps]
    assert np.allclose(wrapped(first + rec.config.tdc_offset_deg, 360.0), 0.0, atol=0.01)


def test_nppr_wheel_has_tdc_marker():
    r = synthesize(cycles=1, wheel_teeth=360, wheel_missing=0, tdc_offset_deg=0.0, seed=2)
    names = [s.name for s in r.signals]
    assert "TDC" in names
    t = rising_edges(r.signal("TDC"), 2.5)
    theta = r.true_angle_deg(t)
    assert len(t) >= 2
    assert np.allclose(wrapped(theta, 360.0), 0.0, atol=0.01)
    teeth = r.true_angle_deg(rising_edges(r.signal("Encoder"), 2.5))
    assert np.allclose(np.diff(teeth), 1.0, atol=0.01)  # no gap


def test_cam_marker_once_per_cycle(rec):
    t = rising_edges(rec.signal("Cam"), 2.5)
    theta = rec.true_angle_deg(t)
    assert np.allclose(wrapped(theta - rec.config.cam_edge_deg, 720.0), 0.0, atol=0.01)
    assert np.allclose(np.diff(theta), 720.0, atol=0.01)


def test_angle_function_is_consistent(rec):
    tr = rec.truth
    t = np.linspace(0, tr["duration_s"], 10001)
    theta = rec.true_angle_deg(t)
    assert theta[0] == pytest.approx(tr["start_angle_deg"], abs=1e-9)
    assert np.all(np.diff(theta) > 0)
    assert np.max(np.abs(rec.true_time_s(theta) - t)) < 1e-12
    for b in tr["cycle_boundaries"]:
        assert rec.true_angle_deg(b["t_s"]) == pytest.approx(b["theta_deg"], abs=1e-6)
    span = rec.true_angle_deg(tr["duration_s"]) - tr["start_angle_deg"]
    assert tr["rpm_mean"] == pytest.approx(span / tr["duration_s"] / 6.0, rel=1e-12)
    assert tr["rpm_mean"] == pytest.approx(1800.0, rel=0.01)
    assert len(tr["complete_cycles"]) == 3
    # the angle table alone gives the true angle to 0.01°
    table = tr["angle_table"]
    assert np.max(np.diff(table["theta_deg"])) <= 0.5 + 1e-9
    t_mid = np.random.default_rng(0).uniform(0, tr["duration_s"], 5000)
    est = np.interp(t_mid, table["t_s"], table["theta_deg"])
    assert np.max(np.abs(est - rec.true_angle_deg(t_mid))) < 0.01


def test_speed_fluctuation_from_firing(rec):
    t = np.linspace(0.001, rec.truth["duration_s"] - 0.001, 200001)
    theta = rec.true_angle_deg(t)
    w = np.gradient(theta, t) / 6.0  # rpm, independent of the model's own derivative
    half = 0.5 * (w.max() - w.min()) / w.mean()
    assert half == pytest.approx(rec.truth["speed"]["fluctuation"], rel=0.03)
    assert 0.005 < half < 0.03
    # slowest near combustion TDC (end of compression), fastest in the power stroke
    in_cycle = theta % 720
    assert 350 < in_cycle[np.argmin(w)] < 372
    assert 380 < in_cycle[np.argmax(w)] < 600
    # the analog speed channel reads the mean speed
    assert physical(rec.signal("Speed")).mean() == pytest.approx(1800, rel=0.005)


def test_fluctuation_grows_with_torque_and_can_be_set():
    lo = synthesize(cycles=1, torque_Nm=10.0).truth["speed"]["fluctuation"]
    hi = synthesize(cycles=1, torque_Nm=40.0).truth["speed"]["fluctuation"]
    assert hi > lo
    fixed = synthesize(cycles=1, speed_fluctuation=0.02).truth["speed"]["fluctuation"]
    assert fixed == pytest.approx(0.02, rel=0.02)


def test_ramp_changes_speed_linearly():
    r = synthesize(cycles=4, ramp_rpm_per_s=500.0, speed_fluctuation=0.0, rpm=1500.0)
    t = np.array([0.01, r.truth["duration_s"] - 0.01])
    rpm = r.motion.speed_deg_s(t) / 6.0
    assert rpm == pytest.approx(1500.0 + 500.0 * t, rel=1e-6)
    dt = 1e-6
    numeric = (r.true_angle_deg(t + dt) - r.true_angle_deg(t - dt)) / (2 * dt) / 6.0
    assert numeric == pytest.approx(rpm, rel=1e-6)


# ---------------------------------------------------------------- pressure
@pytest.mark.parametrize("rpm,torque", [(1000, 10), (1800, 40)])
def test_pressure_peak_after_firing_tdc(rpm, torque):
    r = synthesize(cycles=1, rpm=float(rpm), torque_Nm=float(torque), seed=1, start_angle_deg=0.0)
    p = r.signal("Pressure")
    bar = physical(p)
    theta = r.true_angle_deg(np.arange(bar.size) / p.fs_hz) % 720
    assert 361 < theta[np.argmax(bar)] < 375
    assert 40 < bar.max() < 100
    # near gas-exchange TDC the cylinder is at about intake/exhaust pressure
    assert np.all(np.abs(bar[(theta < 20) | (theta > 700)] - 1.05) < 0.5)


def test_torque_sets_heat_release_through_indicated_work():
    from aetool.synth import engine

    for rpm, torque in ((1000.0, 10.0), (1800.0, 40.0)):
        trace, _ = engine.cylinder_pressure(rpm, torque)
        # independent check of the calibration: ∮ p dV on a fine grid by scipy
        from scipy.integrate import trapezoid

        th = np.linspace(0, 720, 72001)
        vol = engine.PISTON_AREA_M2 * (
            engine.CRANK_RADIUS_M * (1 - np.cos(np.deg2rad(th)))
            + engine.CONROD_M
            * (
                1
                - np.sqrt(
                    1 - (engine.CRANK_RADIUS_M / engine.CONROD_M * np.sin(np.deg2rad(th))) ** 2
                )
            )
        )
        work = trapezoid(trace(th), vol)
        expected = 4 * math.pi * (torque + engine.friction_torque_Nm(rpm))
        assert work == pytest.approx(expected, rel=0.01)


# ---------------------------------------------------------------- AE
def test_burst_envelope_peak_is_where_the_formula_says():
    tau = np.linspace(0, 1e-3, 1_000_001)
    env = burst_envelope(tau, 30e-6, 200e-6)
    assert tau[np.argmax(env)] == pytest.approx(burst_envelope_peak(30e-6, 200e-6), abs=2e-9)
    assert env.max() == pytest.approx(1.0, abs=1e-9)


def test_event_envelope_peaks_at_true_angles(quiet):
    ae = quiet.signal("AE")
    x = physical(ae)
    env = sps.hilbert(
        sps.sosfiltfilt(sps.butter(4, [90e3, 450e3], "bandpass", fs=ae.fs_hz, output="sos"), x)
    )
    env = np.convolve(np.abs(env), np.ones(11) / 11, mode="same")  # removes the tone beat
    t = np.arange(x.size) / ae.fs_hz
    for ev in quiet.truth["events"]:
        assert len(ev["per_cycle_deg"]) >= 4
        errs = []
        for tp in ev["per_cycle_t_s"]:
            i0, i1 = int((tp - 4e-4) * ae.fs_hz), int((tp + 4e-4) * ae.fs_hz)
            j = i0 + int(np.argmax(env[i0:i1]))
            errs.append(quiet.true_angle_deg(t[j]) - quiet.true_angle_deg(tp))
        errs = np.array(errs)
        assert np.max(np.abs(errs)) < 0.35, ev["name"]
        assert abs(errs.mean()) < 0.2, ev["name"]
        # the per-cycle truth scatters around the nominal angle by the configured jitter
        assert abs(ev["mean_deg"] - ev["nominal_deg"]) < 1.0
        assert np.all(
            np.abs(np.array(ev["per_cycle_deg"]) - ev["nominal_deg"]) < 5 * ev["jitter_deg"]
        )
        # envelope height is the truth amplitude (within the carrier's 10 % noise)
        for tp, amp in zip(ev["per_cycle_t_s"], ev["per_cycle_amplitude_V"]):
            i = round(tp * ae.fs_hz)
            assert env[i - 20 : i + 20].max() == pytest.approx(amp, rel=0.25)


def test_asperity_amplitude_follows_load_and_speed():
    def amp(rpm, torque):
        r = synthesize(cycles=1, rpm=rpm, torque_Nm=torque, overrange_bursts=0)
        return {e["name"]: e["amplitude_V"] for e in r.truth["events"]}["asperity"]

    a = {(n, t): amp(n, t) for n in (1000.0, 1800.0) for t in (10.0, 40.0)}
    assert a[(1800.0, 40.0)] > a[(1800.0, 10.0)]
    assert a[(1000.0, 40.0)] > a[(1000.0, 10.0)]
    assert a[(1800.0, 40.0)] > a[(1000.0, 40.0)]
    assert a[(1800.0, 40.0)] == pytest.approx(0.15)  # the reference operating point


def test_noise_floor_hum_slap_and_friction(rec):
    ae = rec.signal("AE")
    x = physical(ae)
    fs = ae.fs_hz
    t = np.arange(x.size) / fs
    # mains: least-squares fit of the 50 Hz fundamental
    basis = np.column_stack(
        [np.sin(2 * np.pi * 50 * t), np.cos(2 * np.pi * 50 * t), np.ones_like(t)]
    )
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    assert math.hypot(coef[0], coef[1]) == pytest.approx(rec.config.mains_V, rel=0.3)
    # slap ringing: the low band's spectrum peaks at the liner modes (929–3129 Hz)
    low = sps.decimate(sps.decimate(x, 10), 10)  # 10 kHz
    f, pxx = sps.welch(low - low.mean(), fs=fs / 100, nperseg=1024)
    band = (f > 600) & (f < 5000)
    peak = f[band][np.argmax(pxx[band])]
    assert 900 < peak < 3200
    # friction AE ∝ |piston speed|: mid-stroke is louder than around TDC in 100–400 kHz
    hp = sps.sosfilt(sps.butter(4, [100e3, 400e3], "bandpass", fs=fs, output="sos"), x)
    theta = rec.true_angle_deg(t) % 360
    mid = (theta > 60) & (theta < 110)
    tdc_side = (theta > 300) & (theta < 340)
    assert np.std(hp[mid]) > 1.5 * np.std(hp[tdc_side])


def test_clipping_is_counted(rec):
    ae = rec.signal("AE")
    codes = np.asarray(ae.data)
    at_limit = np.count_nonzero((codes == 32767) | (codes == -32768))
    assert rec.truth["clipping_fraction"] > 0
    # a clipped sample is at a limit; a few unclipped ones may land there exactly
    assert at_limit >= rec.truth["clipping_fraction"] * codes.size
    assert at_limit <= rec.truth["clipping_fraction"] * codes.size + 20
    clean = synthesize(cycles=1, overrange_bursts=0)
    assert clean.truth["clipping_fraction"] == 0.0


# ---------------------------------------------------------------- determinism, memory
def test_deterministic_by_seed():
    a = synthesize(cycles=1, seed=5)
    b = synthesize(cycles=1, seed=5)
    c = synthesize(cycles=1, seed=6)
    for sa, sb in zip(a.signals, b.signals):
        assert np.array_equal(sa.data, sb.data), sa.name
    assert a.truth == b.truth
    assert a.truth["start_angle_deg"] != c.truth["start_angle_deg"]
    assert not np.array_equal(a.signal("AE").data[:1000], c.signal("AE").data[:1000])


def test_single_rate_and_memmap_give_the_same_ae(tmp_path):
    a = synthesize(cycles=1, seed=9)
    b = synthesize(cycles=1, seed=9, single_rate=True, scratch_dir=tmp_path)
    assert isinstance(b.signal("AE").data, np.memmap)
    assert np.array_equal(a.signal("AE").data, b.signal("AE").data)
    assert np.array_equal(a.signal("Encoder").data, b.signal("Encoder").data)
    assert len({(s.fs_hz, len(s.data)) for s in b.signals}) == 1
    assert a.signal("Pressure").fs_hz == a.config.pressure_fs_hz


# ---------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "field,value",
    [
        ("rpm", 20.0),
        ("torque_Nm", -1.0),
        ("cycles", 0),
        ("fs_hz", 1e3),
        ("wheel_missing", 58),
        ("tdc_offset_deg", 360.0),
        ("start_angle_deg", 800.0),
        ("seed", -1),
        ("ramp_rpm_per_s", -6000.0),
        ("flywheel_inertia_kgm2", 0.0),
        ("rpm", float("nan")),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(InputError, match=field):
        SynthConfig(**{field: value})


def test_bad_event_is_rejected():
    with pytest.raises(InputError, match="decay_s"):
        EventSpec("x", 380.0, 0.1, rise_s=1e-4, decay_s=5e-5)
    with pytest.raises(InputError, match="unique"):
        SynthConfig(events=(EventSpec("a", 1.0, 0.1), EventSpec("a", 2.0, 0.1)))
    with pytest.raises(InputError):
        synthesize(no_such_field=1)


def test_custom_events_land_where_configured():
    r = synthesize(cycles=2, events=(EventSpec("probe", 100.0, 0.3, jitter_deg=0.0),), **QUIET)
    (ev,) = r.truth["events"]
    assert ev["per_cycle_deg"] == [100.0] * len(ev["per_cycle_deg"])
    for tp in ev["per_cycle_t_s"]:
        assert r.true_angle_deg(tp) % 720 == pytest.approx(100.0, abs=1e-5)  # t_s kept to 0.1 ns


# ---------------------------------------------------------------- writing and CLI
def _writable() -> list[str]:
    from aetool.errors import FormatError
    from aetool.formats.registry import format_names, get_reader

    out = []
    for name in format_names():
        try:
            if get_reader(name).writable:
                out.append(name)
        except FormatError:
            continue
    return out


@pytest.mark.parametrize("fmt", _writable())
def test_write_recording_round_trips_through_the_channel_map(tmp_path, fmt):
    from aetool.channelmap import load_channel_map, resolve
    from aetool.formats.registry import get_reader

    r = synthesize(cycles=1, seed=3)
    files = write_recording(r, tmp_path / "rec", fmt)
    stem = tmp_path / "rec"
    cmap_path = tmp_path / "rec.channels.toml"
    truth_path = tmp_path / "rec.truth.json"
    assert cmap_path in files and truth_path in files
    assert all(f.exists() for f in files)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp leftovers
    truth = json.loads(truth_path.read_text())
    assert truth["recording"]["format"] == fmt
    assert truth["events"] == r.truth["events"]
    cmap = load_channel_map(cmap_path)
    assert cmap.crank.teeth == 60 and cmap.crank.tdc_offset_deg == r.config.tdc_offset_deg
    assert cmap.rpm == 1800.0
    reader = get_reader(fmt)
    recording = files[0]
    header = reader.read_header(recording, cmap.reader_options)
    by_role = {rc.role: rc for rc in resolve(header, cmap)}
    rc = by_role["ae"]
    chunk = next(
        c for c in reader.iter_chunks(header, [rc.source.name], chunk_samples=5000) if c.start == 0
    )
    got = np.asarray(chunk.data, dtype=float) * rc.scale + rc.offset
    want = physical(r.signal("AE"))[: got.size]
    assert np.max(np.abs(got - want)) <= r.signal("AE").scale
    assert rc.unit == "V"
    assert stem.with_suffix(".channels.toml").exists()


def test_cli_writes_recording_map_and_truth(tmp_path, run_cli):
    out = tmp_path / "bench.wav"
    code, stdout, _ = run_cli(
        "synth",
        "-o",
        out,
        "--format",
        "wav",
        "--rpm",
        "1000",
        "--torque",
        "10",
        "--cycles",
        "1",
        "--seed",
        "4",
        "--json",
    )
    assert code == 0
    payload = json.loads(stdout)
    assert payload["files"] == [str(out)]
    truth = json.loads(Path(payload["truth"]).read_text())
    assert truth["torque_Nm"] == 10.0 and truth["config"]["seed"] == 4
    cmap = tomllib.loads(Path(payload["channel_map"]).read_text())
    assert cmap["engine"] == {"rpm": 1000.0, "torque_Nm": 10.0}
    assert cmap["channels"]["ae"]["source"] == "AE"


@pytest.mark.parametrize(
    "argv",
    [
        ["--rpm", "-5"],
        ["--cycles", "0"],
        ["--missing", "58"],
        ["--fs", "10"],
        ["--teeth", "x"],
        ["--format", "nosuch"],
    ],
)
def test_cli_bad_input_exit_2_and_nothing_written(tmp_path, run_cli, argv):
    code, _stdout, stderr = run_cli("synth", "-o", tmp_path / "x.wav", *argv)
    assert code == 2
    assert stderr.startswith("aetool:") and len(stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_missing_folder(tmp_path, run_cli):
    code, _, stderr = run_cli("synth", "-o", tmp_path / "nope" / "x.wav")
    assert code == 2 and "does not exist" in stderr


# ---------------------------------------------------------------- bundled samples
def test_bundled_samples(samples_dir):
    from aetool.channelmap import load_channel_map

    files = sorted(samples_dir.glob("qch1125_*rpm_*Nm.wav"))
    assert {f.name for f in files} == {
        f"qch1125_{n}rpm_{t}Nm.wav" for n in (1000, 1800) for t in (10, 40)
    }
    total = sum(p.stat().st_size for p in samples_dir.glob("qch1125_*"))
    assert total < 20e6
    for f in files:
        stem = f.name[: -len(".wav")]
        truth = json.loads((samples_dir / f"{stem}.truth.json").read_text())
        assert len(truth["complete_cycles"]) >= 4
        cmap = load_channel_map(samples_dir / f"{stem}.channels.toml")
        rpm = float(stem.split("_")[1].removesuffix("rpm"))
        torque = float(stem.split("_")[2].removesuffix("Nm"))
        assert cmap.rpm == rpm and cmap.torque_Nm == torque
        assert truth["rpm_mean"] == pytest.approx(rpm, rel=0.01)


def test_samples_script_reproduces_a_sample(samples_dir, tmp_path):
    """The committed script's settings regenerate the committed bytes."""
    import hashlib

    def file_digest(path: Path) -> str:
        return hashlib.sha256(path.read_bytes()).hexdigest()

    cfg = SynthConfig(
        rpm=1800.0, torque_Nm=40.0, cycles=4, seed=1128, start_angle_deg=600.0, tail_deg=30.0
    )
    files = write_recording(
        synthesize(cfg, single_rate=True), tmp_path / "qch1125_1800rpm_40Nm.wav", "wav"
    )
    assert file_digest(files[0]) == file_digest(samples_dir / "qch1125_1800rpm_40Nm.wav")


def test_replace_keeps_validation():
    with pytest.raises(InputError, match="cycles"):
        replace(SynthConfig(), cycles=-3)


@pytest.mark.parametrize("fs_hz", [200e3, 500e3, 2e6])
def test_low_sample_rates_keep_the_ae_band_under_nyquist(fs_hz):
    """Below 1 MS/s the 100–400 kHz AE content cannot be represented: it moves under Nyquist.

    The bursts' tones lie in [lo, hi] with hi = min(390 kHz, 0.45 fs) and lo = min(130 kHz,
    0.45 hi): the Welch spectrum must peak there and hold > 90 % of the power above 20 kHz in
    that band (an aliased or mis-scaled carrier puts it elsewhere)."""
    from scipy import signal as sps

    result = synthesize(
        SynthConfig(rpm=1800.0, torque_Nm=40.0, cycles=2, seed=5, fs_hz=fs_hz), single_rate=True
    )
    ae = result.signal("AE").data.astype(float)
    f, pxx = sps.welch(ae, fs=fs_hz, nperseg=4096)
    hi = min(390e3, 0.45 * fs_hz)
    lo = min(130e3, 0.45 * hi)
    above = f > 20e3
    f_peak = f[above][np.argmax(pxx[above])]
    assert 0.9 * lo <= f_peak <= 1.02 * hi
    in_band = pxx[(f >= 0.9 * lo) & (f <= 1.02 * hi)].sum() / pxx[above].sum()
    assert in_band > 0.9
    assert np.isfinite(ae).all()


# ---------------------------------------------------------------- bench impairments
IMPAIRED = dict(cycles=2, fs_hz=2e5, ae=False, seed=5, encoder_noise_V=0.0, encoder_rise_s=20e-6)


def _tooth_heights(res, sig, times: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Peak value of the encoder over each tooth's high half, and the tooth index after the gap."""
    wheel = res.truth["wheel"]
    v = physical(sig)
    theta = res.true_angle_deg(np.arange(v.size) / sig.fs_hz)
    u = np.mod(theta - wheel["first_tooth_edge_deg"], 360.0) / wheel["pitch_deg"]
    k = np.floor(u).astype(int)
    rev = np.floor((theta - wheel["first_tooth_edge_deg"]) / 360.0).astype(int)
    mid = (u - k > 0.15) & (u - k < 0.35) & (k < res.config.wheel_teeth - res.config.wheel_missing)
    key = rev * 100 + k
    peaks = {}
    when = {}
    for kk in np.unique(key[mid]):
        sel = mid & (key == kk)
        peaks[kk] = v[sel].max()
        when[kk] = np.flatnonzero(sel).mean() / sig.fs_hz
    keys = np.array(sorted(peaks))
    second = np.array([when[x] for x in keys]) if times else keys % 100
    return np.array([peaks[x] for x in keys]), second


def test_no_ae_and_pressure_in_volts():
    res = synthesize(**IMPAIRED, pressure_V_per_bar=0.05, pressure_offset_V=0.4)
    assert [s.name for s in res.signals] == ["Encoder", "Cam", "Pressure", "Speed"]
    p = res.signal("Pressure")
    assert p.unit == "V"
    clean = synthesize(**IMPAIRED)
    np.testing.assert_allclose(
        physical(p), 0.4 + 0.05 * physical(clean.signal("Pressure")), atol=1e-3
    )
    assert res.truth["ae"] is False and res.truth["events"] == []
    cmap = tomllib.loads(res.channel_map_text)
    assert cmap["channels"]["pressure"]["unit"] == "bar"
    assert cmap["channels"]["pressure"]["scale"] == pytest.approx(
        1.0 / 0.05
    )  # V → bar by the gain alone


def test_weak_tooth_and_amplitude_modulation():
    res = synthesize(
        **IMPAIRED,
        encoder_high_V=3.7,
        tooth_amplitude_modulation=0.1,
        weak_tooth=0,
        weak_tooth_amplitude=0.3,
    )
    h, k = _tooth_heights(res, res.signal("Encoder"))
    strong = h[k != 0]
    assert strong.min() == pytest.approx(3.7 * 0.9, abs=0.05)
    assert strong.max() == pytest.approx(3.7 * 1.1, abs=0.05)
    assert np.all(h[k == 0] < 0.35 * 3.7 * 1.1)
    assert res.truth["encoder"]["weak_tooth_edge_deg"] == pytest.approx(
        res.truth["wheel"]["first_tooth_edge_deg"]
    )


def test_vr_pickup_amplitude_grows_with_speed_and_crosses_zero():
    res = synthesize(
        **{**IMPAIRED, "cycles": 6},
        encoder_sensor="vr",
        rpm=1000.0,
        ramp_rpm_per_s=3000.0,
        speed_fluctuation=0.0,
        encoder_high_V=2.0,
    )  # stays inside the ±10 V input
    sig = res.signal("Encoder")
    v = physical(sig)
    assert v.min() < 0 < v.max()
    h, t = _tooth_heights(res, sig, times=True)
    speed = res.motion.speed_deg_s(t) / 6.0
    assert speed[-1] > 2.0 * speed[0]
    # the EMF is ∝ speed: height / speed stays what it is at the start (2 V at 1000 rpm)
    np.testing.assert_allclose(h / speed, 2.0 / 1000.0, rtol=0.03)
    # the zero crossings are the tooth edges
    t = rising_edges(sig, 0.0)
    wheel = res.truth["wheel"]
    err = wrapped(res.true_angle_deg(t) - wheel["first_tooth_edge_deg"], wheel["pitch_deg"])
    assert np.max(np.abs(err)) < 0.02


def test_glitches_hum_and_reversed_polarity():
    res = synthesize(**IMPAIRED, encoder_glitches_per_rev=4.0, encoder_hum_V=0.3, mains_hz=50.0)
    glitches = np.array(res.truth["encoder"]["glitch_times_s"])
    revs = res.truth["rpm_mean"] / 60.0 * res.truth["duration_s"]
    assert 0.4 * 4 * revs < glitches.size < 2.0 * 4 * revs
    v = physical(res.signal("Encoder"))
    i = np.rint(glitches * 2e5).astype(int)
    base = synthesize(**IMPAIRED, encoder_hum_V=0.3, mains_hz=50.0)
    jump = v[i + 1] - physical(base.signal("Encoder"))[i + 1]
    assert np.all(jump == pytest.approx(0.9 * 5.0, abs=0.01))
    hum = physical(base.signal("Encoder")) - physical(synthesize(**IMPAIRED).signal("Encoder"))
    assert np.ptp(hum) == pytest.approx(0.6, abs=0.01)
    inv = synthesize(**IMPAIRED, encoder_inverted=True)
    np.testing.assert_allclose(
        physical(inv.signal("Encoder")),
        5.0 - physical(synthesize(**IMPAIRED).signal("Encoder")),
        atol=1e-3,
    )


@pytest.mark.parametrize(
    "key,value",
    [
        ("encoder_sensor", "magnetic"),
        ("weak_tooth", 58),
        ("tooth_amplitude_modulation", 0.7),
        ("pressure_V_per_bar", 0.0),
        ("ae", "no"),
    ],
)
def test_impairment_settings_are_checked(key, value):
    with pytest.raises(InputError, match=rf"\[synth\] {key} = "):
        SynthConfig(**{key: value})
