"""Physical sense of the 1800 rpm / 40 Nm cycle and the ordering across operating points."""

from __future__ import annotations

import numpy as np
import pytest

import aetool


def _near(th, centres, width):
    d = np.min([np.abs((th - c + 360) % 720 - 360) for c in centres], axis=0)
    return d <= width


def test_all_steps_converged(result):
    assert result.converged.all()


def test_film_lowest_near_firing_tdc_and_thick_at_mid_stroke(result):
    th, h = result.crank_deg, result.hmin
    assert 350.0 <= th[np.argmin(h)] <= 390.0
    assert h.min() < 1e-6  # sub-micron
    mid = _near(th, [90, 270, 450, 630], 5)
    assert h[mid].min() > 2e-6  # several microns
    assert h[mid].mean() > 4e-6


def test_asperity_friction_at_dead_centres(result):
    th, fa = result.crank_deg, np.abs(result.friction_asperity)
    dead = _near(th, [0, 180, 360, 540], 40)
    assert fa[dead].sum() >= 0.99 * fa.sum()
    assert _near(np.array([th[np.argmax(fa)]]), [360], 20)[0]


def test_friction_opposes_sliding(result):
    v = result.piston_velocity
    moving = np.abs(v) > 0.5
    assert np.all(result.friction_total[moving] * v[moving] < 0)
    assert np.all(result.friction_viscous[moving] * v[moving] < 0)
    assert np.all(result.friction_power >= -1e-9)


def test_magnitudes_are_plausible(result):
    ring = result.series("F_viscous_ring_N")
    assert (
        5.0 < np.abs(ring).max() < 40.0
    )  # N, typical 10–30 N (docs/model.md) (shear on the ring face)
    # the liner side adds the pressure-driven shear twice over; near firing TDC it is larger
    assert 5.0 < np.abs(result.friction_viscous).max() < 60.0
    w = result.series("W_applied_N")
    np.testing.assert_allclose(
        result.series("W_hydro_N") + result.series("W_asperity_N"), w, rtol=1e-6
    )


@pytest.fixture(scope="module")
def four_points(case_path):
    out = {}
    for rpm in (1000, 1800):
        for tq in (10, 40):
            p = case_path.parent / f"qch1125_{rpm}rpm_{tq}Nm.toml"
            out[rpm, tq] = aetool.simulate(p, step_deg=1.0, nodes=101)
    return out


def test_operating_points_ordered(four_points):
    s = {k: r.summary() for k, r in four_points.items()}
    for rpm in (1000, 1800):  # more load: thinner film at firing TDC, more asperity friction
        assert s[rpm, 40]["hmin_um"]["min"] < s[rpm, 10]["hmin_um"]["min"]
        assert s[rpm, 40]["friction_N"]["asperity_peak"] > s[rpm, 10]["friction_N"]["asperity_peak"]
    for tq in (10, 40):  # more speed: thicker mean film, more friction power
        assert s[1800, tq]["hmin_um"]["mean"] > s[1000, tq]["hmin_um"]["mean"]
        assert s[1800, tq]["friction_power_mean_W"] > s[1000, tq]["friction_power_mean_W"]
