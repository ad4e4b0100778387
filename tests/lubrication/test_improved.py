"""The improved models: deformation in the film, local stress factors, strips against full 2D,
failed steps kept out of summaries, ring collapse named."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import h5py
import numpy as np
import pytest

import aetool
from aetool.lubrication import _kernels as K
from aetool.lubrication.flowfactors import flow_factors

FAST = {"strips": 8, "nodes": 31, "step_deg": 0.25}


@pytest.fixture(scope="module")
def improved1(case):
    return aetool.simulate(case, model="improved1", **FAST)


@pytest.fixture(scope="module")
def original(case):
    return aetool.simulate(case, model="original", nodes=31, step_deg=0.25)


def _pc_table(dH=0.002, H_max=14.0):
    H = np.arange(0.0, H_max, dH)
    ff = flow_factors(H)
    return 0.0, dH, np.column_stack([ff["phi_f"], ff["phi_fs"], ff["phi_fp"]])


def test_local_factors_equal_to_patir_cheng_reproduce_model_1(case, improved1):
    """Improved model 2 with a local-factor table holding the Patir–Cheng values is improved
    model 1: the table lookup in the kernel does what the fits do."""
    r2 = aetool.simulate(case, model="improved2", stress_table=_pc_table(), **FAST)
    np.testing.assert_allclose(r2.hmin, improved1.hmin, rtol=1e-12)
    np.testing.assert_allclose(
        r2.friction_viscous, improved1.friction_viscous, rtol=1e-3, atol=1e-3
    )
    assert r2.settings["stress_factors"].startswith("local")


def test_deformation_reaches_the_film(improved1, original):
    d = improved1.series("deform_max_m")
    assert 0.01e-6 < np.nanmax(d) < 0.3e-6
    assert (
        np.isnan(original.series("deform_max_m")).all()
        or np.nanmax(np.abs(original.series("deform_max_m"))) == 0.0
    )
    # the rigid ring still balances the same load
    np.testing.assert_allclose(
        improved1.series("W_hydro_N") + improved1.series("W_asperity_N"),
        improved1.series("W_applied_N"),
        rtol=1e-6,
    )
    # deformation changes the smallest gap under the ring by about its own size
    gap = improved1.series("gap_min_m") - improved1.hmin
    assert np.nanmin(gap) < -0.005e-6
    assert improved1.settings["liner_deformation"] == "modal"


def test_strips_agree_with_full_2d(case, improved1):
    r2d = aetool.simulate(case, model="improved1", film="2d", **FAST)
    assert r2d.converged.all()
    for a, b in ((r2d.hmin, improved1.hmin), (r2d.friction_total, improved1.friction_total)):
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 0.02 * scale
    assert r2d.settings["film"] == "2d"


def test_all_models_into_one_run_file(run_cli, tmp_path, case_path):
    out = tmp_path / "run.h5"
    code, stdout, err = run_cli(
        "simulate",
        case_path,
        "--model",
        "all",
        "--strips",
        "4",
        "--nodes",
        "21",
        "--step-deg",
        "0.25",
        "-o",
        out,
        "--json",
    )
    assert code == 0, err
    doc = json.loads(stdout)
    assert [m["model"] for m in doc["models"]] == ["original", "improved1", "improved2"]
    with h5py.File(out) as h5:
        assert json.loads(h5.attrs["models"]) == ["original", "improved1", "improved2"]
        for m in ("original", "improved1", "improved2"):
            g = h5[m]
            for name in (
                "crank_deg",
                "hmin_m",
                "F_viscous_N",
                "F_asperity_N",
                "F_total_N",
                "F_viscous_liner_N",
                "F_viscous_ring_N",
                "F_pressure_axial_N",
            ):
                assert g[name].shape == g["crank_deg"].shape
            assert "liner" in g.attrs["setting_F_viscous_N"]
        assert "liner" in h5["improved1"] and "radial_m" in h5["improved1/liner"]


def test_failed_steps_never_reach_a_summary(coarse_result):
    """A step flagged as failed, however large its numbers, is in no summary figure."""
    r = replace(coarse_result, status=coarse_result.status.copy(), out=coarse_result.out.copy())
    k = int(np.argmax(np.abs(r.friction_asperity)))
    true_peak = np.abs(r.friction_asperity).max()
    r.out[k, K.C_FA] = 1e6  # a wild value at a step that did not converge
    r.out[k, K.C_HMIN] = 1e-12
    r.status[k] = K.BALANCE_FAILED
    s = r.summary()
    ok = r.converged
    assert s["failed_steps"] == 1
    assert s["friction_N"]["asperity_peak"] == pytest.approx(np.abs(r.friction_asperity[ok]).max())
    assert s["friction_N"]["asperity_peak"] <= true_peak
    assert s["hmin_um"]["min"] == pytest.approx(r.hmin[ok].min() * 1e6)
    df = r.to_dataframe()
    assert df["status"].iloc[k] == "force balance failed" and not df["converged"].iloc[k]
    assert (df["status"] == "ok").sum() == r.crank_deg.size - 1


def test_nonconvergence_warns_and_the_cli_exits_1(case, run_cli, tmp_path, case_path):
    strict = case.with_numerics(max_balance=2, tol_force=1e-12)
    with pytest.warns(RuntimeWarning, match="did not converge"):
        r = aetool.simulate(strict, nodes=21, step_deg=5.0)
    assert not r.converged.all()
    text = (
        case_path.read_text()
        .replace("max_balance = 60", "max_balance = 2")
        .replace("tol_force = 1.0e-7", "tol_force = 1.0e-12")
    )
    p = tmp_path / "strict.toml"
    p.write_text(text)
    out = tmp_path / "run.h5"
    code, _, err = run_cli("simulate", p, "--step-deg", "5", "--nodes", "21", "-o", out)
    assert code == 1 and "did not converge" in err and out.exists()


def test_ring_collapse_is_named(case):
    weak = replace(case, ring=replace(case.ring, back_pressure_fraction=0.0, elastic_pressure=1e3))
    weak = weak.with_numerics(h_min_upper=2e-5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = aetool.simulate(weak, nodes=31, step_deg=2.0)
    collapsed = r.status == K.RING_COLLAPSE
    assert collapsed.any()
    assert r.summary()["collapsed_steps"] == int(collapsed.sum())
    assert any("ring collapse" in str(w.message) for w in caught)
    assert np.all(r.hmin[collapsed] >= 0.99 * 2e-5)
