"""SimulationResult: DataFrame, plot, HTML, HDF5 (atomic) and the dict form of a case."""

from __future__ import annotations

import math
import tomllib

import h5py
import numpy as np
import pytest

import aetool
from aetool.errors import InputError
from aetool.lubrication.runfile import read_run, write_run


def test_dataframe(coarse_result):
    df = coarse_result.to_dataframe()
    assert df.index.name == "crank_deg" and len(df) == 720
    for col in (
        "hmin_m",
        "F_viscous_N",
        "F_asperity_N",
        "F_total_N",
        "friction_power_W",
        "converged",
    ):
        assert col in df


def _field_steps(result, angles):
    """Indices of ``angles`` in the per-step series and in the recorded fields."""
    k = np.searchsorted(result.crank_deg, angles)
    j = np.searchsorted(result.field_crank_deg, angles)
    assert np.array_equal(result.crank_deg[k], angles) and np.array_equal(
        result.field_crank_deg[j], angles
    )
    return k, j


def test_asperity_force_is_the_greenwood_tripp_integral(coarse_result, case):
    """F_asperity_N from the recorded h_min alone: h(x) = h_min + face profile, P_a = K F_5/2(h/σ)
    with F_5/2 by adaptive quadrature (not the kernels' table), integrated over the face by
    Simpson's rule, times the bore circumference and −μ_f sign(v)."""
    from lub_reference import gaussian_integral_quad
    from scipy.integrate import simpson

    from aetool.lubrication.contact import composite_modulus, gt_constant

    r = coarse_result
    ring, liner, contact = case.ring, case.liner, case.contact
    sigma_m = math.hypot(ring.roughness, liner.roughness)
    k_gt = gt_constant(
        contact.sigma_beta_mu,
        contact.sigma_over_beta,
        composite_modulus(
            liner.youngs_modulus, liner.poisson_ratio, ring.youngs_modulus, ring.poisson_ratio
        ),
    )
    angles = np.array([355.0, 370.0, 380.0])  # around firing TDC: h_min/σ = 0.5–0.9
    k, j = _field_steps(r, angles)
    x_m = r.x_m
    for kk, jj in zip(k, j):
        h_m = r.hmin[kk] + ring.face_profile(x_m)
        np.testing.assert_allclose(r.fields[jj, 1, 0], h_m, rtol=1e-12)  # the film the solver had
        p_a = k_gt * np.array([gaussian_integral_quad(2.5, v) for v in h_m / sigma_m])
        w_a = math.pi * case.engine.bore * simpson(p_a, x=x_m)
        v = r.piston_velocity[kk]
        assert v != 0.0
        assert r.series("W_asperity_N")[kk] == pytest.approx(w_a, rel=1e-4)
        assert r.series("F_asperity_N")[kk] == pytest.approx(
            -contact.boundary_friction * np.sign(v) * w_a, rel=1e-4
        )
    # with the film that far open there is no contact at all
    k_open, _ = _field_steps(r, np.array([90.0, 270.0]))
    assert np.abs(r.series("F_asperity_N")[k_open]).max() < 1e-9


def test_viscous_force_is_the_shear_stress_integral(coarse_result, case):
    """F_viscous_liner_N against the Patir–Cheng wall shear on the liner computed from the
    recorded fields (p, h, fill) with Roelands viscosity at the step's temperature, dp/dx by
    finite differences and Simpson's rule across the face: −πD ∫ τ_liner dx with
    τ_liner = (η v/h)(φf − Vr φfs)(fill) − φfp (h/2) dp/dx."""
    from scipy.integrate import simpson

    from aetool.lubrication.flowfactors import flow_factors, sigma_ratio_factor
    from aetool.lubrication.viscosity import roelands

    r = coarse_result
    ring, liner, oil = case.ring, case.liner, case.oil
    sigma_m = math.hypot(ring.roughness, liner.roughness)
    vr = sigma_ratio_factor(liner.roughness, ring.roughness)
    angles = np.array([90.0, 270.0, 370.0, 450.0, 630.0])  # mid-strokes and the firing peak
    k, j = _field_steps(r, angles)
    x_m = r.x_m
    for kk, jj in zip(k, j):
        p_Pa, h_m, fill = r.fields[jj, 0, 0], r.fields[jj, 1, 0], r.fields[jj, 2, 0]
        eta = roelands(
            p_Pa,
            r.temperature[kk],
            oil.viscosity,
            oil.viscosity_temperature,
            oil.roelands_Z,
            oil.roelands_S,
        )
        phi = flow_factors(h_m / sigma_m)
        v = r.piston_velocity[kk]
        tau = eta * v / h_m * (phi["phi_f"] - vr * phi["phi_fs"]) * fill - phi[
            "phi_fp"
        ] * 0.5 * h_m * np.gradient(p_Pa, x_m)
        f_ref = -math.pi * case.engine.bore * simpson(tau, x=x_m)
        assert abs(f_ref) > 1.0  # a real shear force, not round-off
        assert r.series("F_viscous_liner_N")[kk] == pytest.approx(f_ref, rel=3e-3)
        # and the total is that force plus the contact part, on the liner side
        assert r.series("F_total_N")[kk] == pytest.approx(
            f_ref + r.series("F_asperity_N")[kk], rel=3e-3
        )


def test_plot_and_html(coarse_result, tmp_path):
    fig = coarse_result.plot()
    ax_h, ax_f = fig.axes[:2]
    assert (
        "µm" in ax_h.get_ylabel()
        and "(N)" in ax_f.get_ylabel()
        and "crank angle" in ax_f.get_xlabel()
    )
    assert ax_f.get_legend() is not None
    fig.savefig(tmp_path / "fig.png", dpi=80)
    html = coarse_result._repr_html_()
    assert "<table" in html and "h_min" in html


def test_hdf5_round_trip_and_no_overwrite(coarse_result, tmp_path):
    p = coarse_result.to_hdf5(tmp_path / "r.h5")
    data = read_run(p)
    np.testing.assert_array_equal(data["hmin_m"], coarse_result.hmin)
    with pytest.raises(InputError, match="--force"):
        coarse_result.to_hdf5(p)
    with h5py.File(p) as h5:
        case = tomllib.loads(h5.attrs["case_toml"])
        assert case["engine"]["bore_mm"] == 125.0


def test_failed_write_leaves_nothing(coarse_result, tmp_path, monkeypatch):
    from aetool.lubrication import runfile

    target = tmp_path / "r.h5"
    target.write_bytes(b"keep me")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(runfile, "_write_model", boom)
    with pytest.raises(RuntimeError):
        write_run(target, [coarse_result], force=True)
    assert target.read_bytes() == b"keep me"
    assert [q.name for q in tmp_path.iterdir()] == ["r.h5"]


def test_case_from_dict_round_trip(case_path):
    data = tomllib.loads(case_path.read_text())
    c1 = aetool.load_case(data)
    c2 = aetool.load_case(case_path)
    assert c1.to_dict() | {"base_dir": ""} == c2.to_dict() | {"base_dir": ""}
    assert tomllib.loads(c1.text) == data


def test_measured_trace_api(case):
    """A trace given to the API replaces the model pressure."""
    from aetool.lubrication.simulate import cylinder_pressure

    trace, _ = cylinder_pressure(case)
    a = aetool.simulate(case, step_deg=2.0, nodes=61)
    b = aetool.simulate(case, step_deg=2.0, nodes=61, pressure=(trace.crank_deg, trace.p_Pa))
    np.testing.assert_allclose(a.hmin, b.hmin, rtol=1e-6)
    with pytest.raises(InputError, match="one full cycle"):
        aetool.simulate(
            case, step_deg=2.0, nodes=61, pressure=(trace.crank_deg[:3600], trace.p_Pa[:3600])
        )
