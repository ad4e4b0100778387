"""JFO mass conservation over a cycle: flow in = flow out + change of film content."""

from __future__ import annotations

import numpy as np


def _balance(res):
    dt = res.settings["dt_s"]
    q_in = res.series("flow_top_m3_s")  # + down: into the domain at the top face
    q_out = res.series("flow_bottom_m3_s")
    vol = res.series("film_volume_m3")
    # backward Euler: V_k − V_{k−1} = dt (q_in,k − q_out,k); the recorded cycle is periodic so
    # step 0 follows step n−1
    dv = vol - np.roll(vol, 1)
    net = dt * (q_in - q_out)
    scale = dt * (np.abs(q_in) + np.abs(q_out)).mean()
    return dv, net, scale


def test_jfo_conserves_mass_every_step_and_over_the_cycle(coarse_result):
    dv, net, scale = _balance(coarse_result)
    assert np.max(np.abs(dv - net)) <= 1e-6 * scale
    # over the whole cycle: inflow − outflow = film change (≈ 0 for a periodic state)
    assert abs(net.sum() - dv.sum()) <= 1e-6 * scale * dv.size


def test_reynolds_option_does_not_conserve_mass(case):
    import aetool

    res = aetool.simulate(case, step_deg=1.0, nodes=101, cavitation="reynolds")
    dv, net, scale = _balance(res)
    assert np.max(np.abs(dv - net)) > 1e-2 * scale  # the check can fail: Swift–Stieber loses oil


def test_jfo_and_reynolds_agree_in_full_film_mid_stroke(case, coarse_result):
    import aetool

    res = aetool.simulate(case, step_deg=1.0, nodes=101, cavitation="reynolds")
    # away from the reversals the films differ only through the cavitated zone: within 5 %
    mid = np.abs(coarse_result.piston_velocity) > 8.0
    ratio = res.hmin[mid] / coarse_result.hmin[mid]
    assert np.all(np.abs(ratio - 1) < 0.05)
