"""Locally computed stress factors (eqs. 16–18) against closed forms, Patir–Cheng and the shipped table."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.stats import norm

from aetool.errors import InputError
from aetool.lubrication import stressfactors as sf
from aetool.lubrication.flowfactors import flow_factors


def _sinusoid(n: int, H: float, a: float):
    x = np.arange(n) / n
    d = np.repeat((a * np.cos(2 * np.pi * x))[:, None], 3, axis=1)
    got = np.array(sf.patch_factors(H, d))
    r = np.sqrt(H * H - a * a)
    ref = np.array(
        [
            H / r,  # mean of H/h
            3 * H * a * a / (r * (2 * H * H + a * a)),  # 3H (m1 − m2²/m3)
            2 * (H * H - a * a) / (2 * H * H + a * a),  # m2/(H m3)
        ]
    )
    return got, ref


def test_smooth_film_is_exact():
    for H, shape in ((0.7, (8, 5)), (3.0, (16, 16))):
        f = sf.patch_factors(H, np.zeros(shape))
        np.testing.assert_allclose(f, (1.0, 0.0, 1.0), atol=1e-12)


@pytest.mark.parametrize(("H", "a"), [(1.5, 0.9), (1.0, 0.5), (4.0, 3.0)])
def test_sinusoid_matches_closed_form_at_second_order(H, a):
    g1, ref = _sinusoid(128, H, a)
    g2, _ = _sinusoid(256, H, a)
    e1, e2 = np.abs(g1 - ref), np.abs(g2 - ref)
    assert np.all(e2 < 3e-4 * np.maximum(ref, 1.0))
    np.testing.assert_allclose(e1 / e2, 4.0, rtol=0.05)  # second order
    assert g2[1] > 0  # the rough (stationary) surface carries less shear than the smooth one


def test_sign_convention_from_the_velocity_profile():
    """1D wavy gap, rough wall at rest, smooth wall sliding at U: the wall shear stresses from
    the Couette–Poiseuille profile are (μU/H)(φf ∓ φfs) on the rough / smooth wall."""
    H, a, mu, U = 1.6, 0.7, 1.0, 1.0
    x = (np.arange(4096) + 0.5) / 4096
    h = H - a * np.cos(2 * np.pi * x)
    q = 0.5 * U * np.mean(h**-2) / np.mean(h**-3)  # periodic pressure: ∫p' = 0
    dpdx = 6 * mu * U / h**2 - 12 * mu * q / h**3
    tau_rough = np.mean(mu * U / h - 0.5 * h * dpdx)  # μ ∂u/∂z at the resting wall
    tau_smooth = np.mean(mu * U / h + 0.5 * h * dpdx)  # at the sliding wall
    d = np.repeat((a * np.cos(2 * np.pi * np.arange(512) / 512))[:, None], 3, axis=1)
    phi_f, phi_fs, _ = sf.patch_factors(H, d)
    assert tau_rough == pytest.approx(mu * U / H * (phi_f - phi_fs), rel=1e-4)
    assert tau_smooth == pytest.approx(mu * U / H * (phi_f + phi_fs), rel=1e-4)
    assert tau_rough < tau_smooth


def test_eps_reproduces_patir_cheng_log_term():
    """PC's φf for H ≤ 3 is H·E[1/h; h > ε] over their polynomial density with ε = 0.01σ."""

    def dens(d):
        return 35 / 96 * (1 - d * d / 9) ** 3

    for H in (0.5, 1.0, 2.0, 2.9):
        eps = 0.01
        val = quad(lambda d, H=H: H * dens(d) / (H - d), -3, H - eps, points=[H - 1], limit=200)[0]
        pc = flow_factors([H])["phi_f"][0]
        assert val == pytest.approx(pc, rel=3e-3), H
        # counting the contact spots at h = ε instead would not be Patir–Cheng's φf at all
        contact = quad(dens, H - eps, 3)[0]
        if H <= 1.0:
            assert val + H * contact / eps > 5 * pc
        # and the value of ε matters: twice as large is off by more than 2 % below H = 2
        if H <= 2.0:
            val2 = quad(lambda d, H=H: H * dens(d) / (H - d), -3, H - 2 * eps, limit=200)[0]
            assert abs(val2 / pc - 1) > 0.02


def _gaussian_phi_f(H: float, eps: float = 0.01) -> float:
    """H·E[1/h; h > ε] for unit Gaussian heights clipped at ±3 (atoms at the clip levels)."""
    v = quad(lambda d: H * norm.pdf(d) / (H - d), -3, min(H - eps, 3.0), limit=200)[0]
    v += H / (H + 3) * norm.cdf(-3)
    if H - 3 > eps:
        v += H / (H - 3) * norm.sf(3)
    return v


@pytest.mark.parametrize("H", [0.5, 1.0, 2.0, 3.0, 5.0, 8.0])
def test_patch_phi_f_is_the_gaussian_expectation(H):
    """Eq. 16 on the patch against quadrature over the clipped Gaussian density."""
    H0, dH, tab = sf.stress_factor_table()
    with np.load(sf.data_path()) as f:
        sem = f["table_sem"]
    j = round((H - H0) / dH)
    assert abs(tab[j, 0] - _gaussian_phi_f(H)) < 3 * sem[j, 0] + 1e-3


def test_surface_statistics():
    z = np.array([sf.gaussian_surface(256, 6.0, s) for s in (1, 2, 3, 4)])
    assert np.abs(z).max() <= 3.0
    # unit RMS before clipping; clipping at ±3 leaves var = 1 − 2 ∫₃^∞ (z² − 9) φ(z) dz
    clipped_var = 1 - 2 * (3 * norm.pdf(3) + norm.sf(3) - 9 * norm.sf(3))
    assert z.std() == pytest.approx(np.sqrt(clipped_var), abs=1e-3)
    # autocorrelation exp(-r²/λ²): exp(-1) at one λ (6 cells), exp(-4) at 2λ, along both axes;
    # the estimate scatters by ≈ 0.02 per 256² patch and axis, 8 estimates
    for lag, ref in ((6, np.exp(-1.0)), (12, np.exp(-4.0))):
        acf = np.mean([np.mean(s * np.roll(s, lag, axis=ax)) for s in z for ax in (0, 1)])
        assert acf == pytest.approx(ref, abs=0.025), lag
    up = sf.gaussian_surface(48, 6.0, 7, upsample=2)
    np.testing.assert_allclose(up[::2, ::2], sf.gaussian_surface(48, 6.0, 7), atol=1e-12)


def test_shipped_table_recomputes():
    H0, dH, tab = sf.stress_factor_table()
    meta = sf.table_metadata()
    assert (meta["n"], meta["corr_cells"], meta["eps_sigma"], meta["seeds"]) == (
        sf.PATCH.n,
        sf.PATCH.corr_cells,
        sf.PATCH.eps_sigma,
        sf.PATCH.seeds,
    )
    assert meta["aetool_version"]
    assert not tab.flags.writeable
    for H in (1.0, 2.5, 6.0):
        j = round((H - H0) / dH)
        got, _ = sf.mean_patch_factors(H0 + j * dH)
        np.testing.assert_allclose(tab[j], got, rtol=1e-9, atol=1e-12)


# shipped patch vs Patir–Cheng (docs/model.md, section 6): bounds on |patch − PC| per factor and H,
# the differences the patch gives (module docstring) plus two standard errors over the seeds.
# φfs is well above the fit at H ≤ 2 (+0.70 at H = 1, +0.27 at H = 2): asserted as a finding.
PC_BOUNDS = {  # H: (φf, φfs, φfp) absolute
    1.0: (0.10, 0.82, 0.08),
    2.0: (0.16, 0.38, 0.05),
    3.0: (0.13, 0.06, 0.03),
    5.0: (0.005, 0.025, 0.012),
}


@pytest.mark.parametrize("H", sorted(PC_BOUNDS))
def test_undeformed_patch_near_patir_cheng(H):
    pc = flow_factors([H])
    ref = np.array([pc[k][0] for k in sf.NAMES])
    got = np.array([sf.stress_factors([H])[k][0] for k in sf.NAMES])
    assert np.all(np.abs(got - ref) <= PC_BOUNDS[H]), (H, got, ref)
    if H <= 2.0:
        assert got[1] > 1.2 * ref[1]


def test_table_thick_film_asymptotes():
    """Small roughness on an isotropic Gaussian patch (perturbation of the two Reynolds
    problems to second order in σ/H): φf − 1 ≈ σ²/H², φfs ≈ (3/2) σ²/H², 1 − φfp ≈ (3/2) σ²/H²
    (each 1D value times ⟨kx²/k²⟩ = 1/2 where the flow goes around)."""
    H0, dH, tab = sf.stress_factor_table()
    H = H0 + dH * np.arange(tab.shape[0])
    assert H0 == 0.5 and H[-1] == pytest.approx(10.0)
    sel = H >= 8.0
    H2 = H[sel] ** 2
    np.testing.assert_allclose((tab[sel, 0] - 1) * H2, 1.0, rtol=0.05)
    np.testing.assert_allclose(tab[sel, 1] * H2, 1.5, rtol=0.05)
    np.testing.assert_allclose((1 - tab[sel, 2]) * H2, 1.5, rtol=0.02)
    assert np.all(np.diff(tab[H >= 2.0, 2]) > 0)  # φfp rises towards 1
    assert np.all(tab[:, 1] > 0)


def test_physical_deformation_leaves_factors_unchanged():
    d = sf.deformation_sensitivity(2.0, scale=1.0, n_seeds=1)
    for case in ("slope", "curvature", "slope+curvature"):
        # far below the seed scatter of the table at H = 2 (0.01–0.05) and the level effect
        assert max(abs(v) for v in d[case].values()) < 3e-3, (case, d[case])
    assert abs(d["level"]["d_phi_fs"]) > 0.05
    big = sf.deformation_sensitivity(2.0, scale=100.0, n_seeds=1)
    assert big["inputs"]["slope_sigma_per_cell"] == pytest.approx(
        100 * d["inputs"]["slope_sigma_per_cell"]
    )


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(InputError, match="H must be"):
        sf.patch_factors(0.0, np.zeros((4, 4)))
    with pytest.raises(InputError, match="2D array"):
        sf.patch_factors(1.0, np.zeros(8))
    with pytest.raises(InputError, match="deformation shape"):
        sf.patch_factors(1.0, np.zeros((4, 4)), deformation=np.zeros((4, 5)))


def test_bad_table_file_is_one_line_error(tmp_path, monkeypatch):
    bad = tmp_path / "stress_factors.npz"
    bad.write_bytes(b"not a zip")
    monkeypatch.setattr(sf, "data_path", lambda: bad)
    sf._load.cache_clear()
    try:
        with pytest.raises(InputError, match=r"stress_factors\.npz") as exc:
            sf.stress_factor_table()
        assert "\n" not in str(exc.value)
        monkeypatch.setattr(sf, "data_path", lambda: tmp_path / "missing.npz")
        with pytest.raises(InputError, match="missing"):
            sf.stress_factor_table()
    finally:
        sf._load.cache_clear()
