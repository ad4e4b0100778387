"""The NumPy baseline step and the compiled kernels take the same steps."""

from __future__ import annotations

import math

import numpy as np

from aetool.lubrication import _baseline as B
from aetool.lubrication import _kernels as K
from aetool.lubrication import simulate as S


def test_baseline_matches_kernels(case):
    trace, _ = S.cylinder_pressure(case)
    st = S.setup(case, trace, 1.0, 101)
    c = st.consts
    num = case.numerics
    P, r, m_old = (np.zeros((1, 101)) for _ in range(3))
    K.init_state(
        num.initial_h,
        st.P0[0],
        st.PN[0],
        st.profile,
        st.deform[0],
        c["sigma"],
        c["vr"],
        P,
        r,
        m_old,
    )
    u = np.array([math.log(num.initial_h)] * 2 + [0.0])
    n = st.crank_deg.size
    out = np.full((n, K.N_OUT), np.nan)
    status = np.zeros(n, dtype=np.int64)

    def kernel(k0, k1, rec):
        S.run_steps(st, num, k0, k1, rec, out, status, P, r, m_old, u)

    kernel(0, 330, False)  # to 330°, then both march through firing TDC
    stb = {
        "P": P[0].copy(),
        "r": r[0].copy(),
        "m_old": m_old[0].copy(),
        "w": st.weights[0],
        "slope": u[2],
    }
    prm = B.Params(
        st.profile,
        c["dx"],
        c["p_cav"],
        c["sigma"],
        c["vr"],
        c["gt_k"],
        c["ln_eta0"],
        c["Z"],
        num.tol_pressure,
        num.max_newton,
        num.tol_film,
        num.tol_force,
        num.max_balance,
    )
    hb = B.run_steps(st, case, 330, 400, stb, prm, list(u))
    kernel(330, 400, True)
    np.testing.assert_allclose(hb, out[330:400, K.C_HMIN], rtol=1e-9)
