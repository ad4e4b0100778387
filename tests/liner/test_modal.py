"""The liner's modal model: the oscillator recursion, the slap load and the deformation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import ShortTimeFFT, lsim
from scipy.signal.windows import hann

import aetool
from aetool.errors import InputError
from aetool.liner import deformation as D
from aetool.liner.modal import axial_shape, oscillator_response
from aetool.lubrication.simulate import cylinder_pressure

SIM = Path(__file__).resolve().parents[2] / "simulations"


@pytest.fixture(scope="module")
def case():
    return aetool.load_case(SIM / "qch1125_1800rpm_40Nm.toml")


@pytest.fixture(scope="module")
def modal(case):
    trace, _ = cylinder_pressure(case)
    return D.modal_deformation(case, trace)


def test_oscillator_matches_scipy_lsim():
    """The exact recursion equals scipy's continuous-time simulation of the same oscillator
    under a periodic piecewise-linear force (first-order hold) once both are periodic."""
    f0, zeta, m = 1229.0, 0.02, 1.3
    n, dt = 4000, 2e-6
    rng = np.random.default_rng(3)
    force = np.convolve(rng.normal(size=n), np.ones(20) / 20, mode="same") * 500.0
    q = oscillator_response(force, dt, f0, zeta, m, cycles=6)
    w = 2 * math.pi * f0
    sys = ([1.0 / m], [1.0, 2 * zeta * w, w * w])
    reps = 6
    tt = np.arange(n * reps) * dt
    _, y, _ = lsim(sys, np.tile(force, reps), tt, interp=True)
    np.testing.assert_allclose(q, y[-n:], rtol=0, atol=1e-6 * np.abs(y[-n:]).max())


def test_axial_shapes_are_clamped_at_the_flange():
    xi = np.linspace(0, 1, 1001)
    for k in (1, 2):
        z = axial_shape(k, xi)
        assert abs(z[0]) < 1e-12 and abs(z[-1]) < 1e-6  # clamped top, pinned bottom
        assert math.isclose(np.abs(z).max(), 1.0, rel_tol=1e-6)
        slope0 = (z[1] - z[0]) / (xi[1] - xi[0])
        assert abs(slope0) < 0.02 * np.abs(np.gradient(z, xi)).max()  # zero slope at the clamp


def test_six_slap_impacts_at_side_thrust_reversals(case):
    trace, _ = cylinder_pressure(case)
    load = D.slap(case, trace)
    fy = load.side_thrust_N
    reversals = np.nonzero(np.sign(fy) != np.roll(np.sign(fy), 1))[0]
    assert len(load.impacts) == 6
    # each impact follows a sign change of the side thrust, within the flight time (< 45°)
    rev_deg = load.crank_deg[reversals]
    for imp in load.impacts:
        lag = (imp["crank_deg"] - rev_deg) % 720.0
        assert lag.min() < 45.0
        assert imp["impulse_Ns"] > 0
    # the combustion-TDC slap is the hardest
    hardest = max(load.impacts, key=lambda i: i["impulse_Ns"])
    assert 360.0 < hardest["crank_deg"] < 400.0


def test_deformation_amplitude_is_the_papers(case, modal):
    z0 = D.ring_top_edge_tdc(case)
    peak = modal.peak_m(z0, z0 + case.engine.stroke + case.ring.axial_height)
    assert 0.1e-6 <= peak <= 0.2e-6  # the paper: ≈ 0.15 µm at 1800 rpm / 40 N·m
    # no static part: every mode coordinate has zero cycle mean
    np.testing.assert_allclose(modal.q_m.mean(axis=1), 0.0, atol=1e-6 * np.abs(modal.q_m).max())


def test_liner_response_stft_shows_the_impacts(case, modal):
    """Fig. 5: the STFT of the liner's response shows the slap impacts as bursts in
    900–3200 Hz, at the impact times."""
    z = D.ring_top_edge_tdc(case) + 0.5 * case.engine.stroke
    y = modal.at(z, math.pi)
    step = modal.crank_deg[1] - modal.crank_deg[0]
    fs = 6.0 * case.engine.rpm / step
    nper = int(1e-3 * fs)
    sft = ShortTimeFFT(hann(nper, sym=False), hop=nper // 8, fs=fs, scale_to="psd")
    ext = np.concatenate([y, y, y])
    S = sft.spectrogram(ext)
    t = sft.t(ext.size) * fs
    keep = (t >= y.size) & (t < 2 * y.size)
    crank = (t[keep] - y.size) * step
    band = (sft.f >= 900) & (sft.f <= 3200)
    e = S[band][:, keep].sum(axis=0)
    trace, _ = cylinder_pressure(case)
    impacts = [i["crank_deg"] for i in D.slap(case, trace).impacts]
    # band energy within 15° after each impact is ≥ 10x the quietest tenth of the cycle (the
    # weakest, at 212°, is 20x; the combustion slap 800x)
    quiet = np.percentile(e, 10)
    for a in impacts:
        near = ((crank - a) % 720.0) < 15.0
        assert e[near].max() > 10 * quiet, a


def test_ring_travel_must_lie_on_the_liner(case):
    from dataclasses import replace

    short = replace(case, liner_dynamics=replace(case.liner_dynamics, length=0.1))
    with pytest.raises(InputError, match=r"liner_dynamics\.length_mm"):
        aetool.simulate(short, model="improved1", strips=2, nodes=21, step_deg=0.25)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("mode_frequencies_Hz", [0.0, 1229.0, 2630.0, 3128.7], "mode_frequencies_Hz"),
        ("modal_masses_kg", [1.0, -1.0, 1.0, 1.0], "modal_masses_kg"),
        ("damping_ratios", [0.02, 1.0, 0.02, 0.02], "damping_ratios"),
        ("damping_ratios", [0.02, 0.0, 0.02, 0.02], "damping_ratios"),
        ("mode_orders", [2, 2, 3], "mode_orders"),
        ("strips", 63, "strips"),
        ("scael", 1.0, "scael"),
    ],
)
def test_bad_modal_data_is_refused(run_cli, tmp_path, key, value, match):
    import tomllib

    from aetool.lubrication.tomlwrite import dumps

    data = tomllib.loads((SIM / "qch1125_1800rpm_40Nm.toml").read_text())
    data["liner_dynamics"][key] = value
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps(data))
    out = tmp_path / "run.h5"
    code, _, err = run_cli("simulate", bad, "--model", "improved1", "-o", out)
    assert code == 2
    assert match in err and err.count("\n") == 1
    assert not out.exists()


def test_step_too_coarse_for_the_modes(run_cli, tmp_path):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        "simulate",
        SIM / "qch1125_1800rpm_40Nm.toml",
        "--model",
        "improved1",
        "--step-deg",
        "0.5",
        "-o",
        out,
    )
    assert code == 2 and "--step-deg 0.5 is too coarse" in err and "3128.7 Hz" in err
    assert not out.exists()


def test_step_is_refined_for_the_modes(case):
    from aetool.lubrication.simulate import choose_step, max_step_deg

    step, note = choose_step(case, None)
    assert step <= max_step_deg(3128.7, 1800.0)
    assert (720.0 / step) == round(720.0 / step)
    assert "3128.7 Hz" in note
