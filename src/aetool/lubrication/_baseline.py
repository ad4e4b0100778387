"""Plain vectorised NumPy version of one solver step (the benchmark's baseline).

The same algorithm as the compiled kernels (JFO p–θ form, Fischer–Burmeister–Newton with the
per-node Schur elimination, secant/Illinois force balance on ln h_min), written with numpy
array operations and ``scipy.linalg.solve_banded``. One strip only. It exists to measure what
the compilation buys and to cross-check the kernels; the solver never uses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_banded
from scipy.special import erf

from aetool.lubrication.contact import f52_table

if TYPE_CHECKING:
    from aetool.lubrication.simulate import _Setup

SQRT2 = math.sqrt(2.0)


@dataclass
class Params:
    profile: NDArray
    dx: float
    p_cav: float
    sigma: float
    vr: float
    gt_k: float
    ln_eta0: float
    Z: float
    tol_p: float
    max_newton: int
    tol_h: float
    tol_f: float
    max_balance: int


def _phi_x(H: NDArray) -> NDArray:
    return 1.0 - 0.9 * np.exp(-0.56 * np.maximum(H, 0.5))


def _phi_s(H: NDArray) -> NDArray:
    Hp = np.maximum(H, 1e-300)
    return np.where(
        H <= 5.0, 1.899 * Hp**0.98 * np.exp(-0.92 * H + 0.05 * H * H), 1.126 * np.exp(-0.25 * H)
    )


def _f52(lam: NDArray) -> NDArray:
    x0, dx, lnf, dlnf = f52_table()
    u = (lam - x0) / dx
    i = np.clip(u.astype(int), 0, lnf.size - 2)
    t = np.clip(u - i, 0.0, 1.0)
    t2, t3 = t * t, t * t * t
    v = (
        (2 * t3 - 3 * t2 + 1) * lnf[i]
        + (t3 - 2 * t2 + t) * dx * dlnf[i]
        + (-2 * t3 + 3 * t2) * lnf[i + 1]
        + (t3 - t2) * dx * dlnf[i + 1]
    )
    return np.where(u >= lnf.size - 1, 0.0, np.exp(v))


def node_properties(h: NDArray, prm: Params) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    H = h / prm.sigma
    hT = 0.5 * h * (1.0 + erf(H / SQRT2)) + prm.sigma / math.sqrt(2 * math.pi) * np.exp(
        -0.5 * H * H
    )
    hc = hT + prm.vr * prm.sigma * _phi_s(H)
    kf0 = _phi_x(H) * h**3 / 12.0
    pa = prm.gt_k * _f52(H)
    return hT, hc, kf0, pa


def solve_jfo(
    P: NDArray,
    r: NDArray,
    hT: NDArray,
    hc: NDArray,
    kf0: NDArray,
    m_old: NDArray,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    tf: float,
    prm: Params,
) -> tuple[bool, int]:
    """FB-Newton for one strip, P and r updated in place."""
    dx = prm.dx
    P[0], P[-1], r[0], r[-1] = P0, PN, 0.0, 0.0
    ps = max(P0, PN, 1.0e4, float(P.max()))
    A = prm.ln_eta0 + 9.67
    up_left = U >= 0.0
    for it in range(1, prm.max_newton + 1):
        base = 1.0 + 5.1e-9 * np.maximum(P + prm.p_cav, 0.0)
        bz = base**prm.Z
        eta = np.exp(prm.ln_eta0 + A * (bz * tf - 1.0))
        dln = np.where(P + prm.p_cav > 0.0, A * prm.Z * 5.1e-9 * bz / base * tf, 0.0)
        k = kf0 / eta
        dk = -k * dln
        kf = 0.5 * (k[:-1] + k[1:])
        hcf = 0.5 * (hc[:-1] + hc[1:])
        dp = np.diff(P) / dx
        rup = r[:-1] if up_left else r[1:]
        q = -kf * dp + 0.5 * U * hcf * (1.0 - rup)
        dq_i = kf / dx - 0.5 * dk[:-1] * dp
        dq_j = -kf / dx - 0.5 * dk[1:] * dp
        dq_r = -0.5 * U * hcf
        # interior rows 1..n-2: R_i = q_{i+1/2} - q_{i-1/2} + squeeze
        R = q[1:] - q[:-1]
        dRm = -dq_i[:-1]
        dR0 = dq_i[1:] - dq_j[:-1]
        dRp = dq_j[1:]
        if up_left:  # face f's upwind node is f: q_{i+1/2} ← r_i, −q_{i−1/2} ← r_{i−1}
            dSm = -dq_r[:-1]
            dS0 = dq_r[1:].copy()
            dSp = np.zeros_like(R)
        else:  # upwind node f+1: q_{i+1/2} ← r_{i+1}, −q_{i−1/2} ← r_i
            dSm = np.zeros_like(R)
            dS0 = -dq_r[:-1]
            dSp = dq_r[1:].copy()
        if dt_inv > 0.0:
            R = R + dx * dt_inv * ((1.0 - r[1:-1]) * hT[1:-1] - m_old[1:-1])
            dS0 = dS0 - dx * dt_inv * hT[1:-1]
        a_ = P[1:-1] / ps
        b_ = r[1:-1]
        nr = np.sqrt(a_ * a_ + b_ * b_)
        phi = a_ + b_ - nr
        safe = nr > 1e-300
        da = np.where(safe, 1.0 - a_ / np.where(safe, nr, 1.0), 1.0 - 1.0 / SQRT2)
        db = np.where(safe, 1.0 - b_ / np.where(safe, nr, 1.0), 1.0 - 1.0 / SQRT2)
        keep_p = db >= da
        al = np.where(keep_p, 1.0, -ps * db / np.where(keep_p, 1.0, da))
        be = np.where(keep_p, 0.0, -ps * phi / np.where(keep_p, 1.0, da))
        ga = np.where(keep_p, -da / (ps * np.where(keep_p, db, 1.0)), 1.0)
        ep = np.where(keep_p, -phi / np.where(keep_p, db, 1.0), 0.0)
        m = R.size
        sub = np.zeros(m)
        sup = np.zeros(m)
        sub[1:] = dRm[1:] * al[:-1] + dSm[1:] * ga[:-1]
        sup[:-1] = dRp[:-1] * al[1:] + dSp[:-1] * ga[1:]
        diag = dR0 * al + dS0 * ga
        rhs = -R - dR0 * be - dS0 * ep
        rhs[1:] -= dRm[1:] * be[:-1] + dSm[1:] * ep[:-1]
        rhs[:-1] -= dRp[:-1] * be[1:] + dSp[:-1] * ep[1:]
        ab = np.zeros((3, m))
        ab[0, 1:] = sup[:-1]
        ab[1] = diag
        ab[2, :-1] = sub[1:]
        try:
            z = solve_banded((1, 1), ab, rhs, check_finite=False)
        except (np.linalg.LinAlgError, ValueError):
            return False, it
        dP = al * z + be
        dr = ga * z + ep
        P[1:-1] += dP
        r[1:-1] += dr
        sp, sr = np.abs(dP).max(), np.abs(dr).max()
        if not (np.isfinite(sp) and np.isfinite(sr)):
            return False, it
        if sp <= prm.tol_p * ps and sr <= prm.tol_p and np.abs(phi).max() <= 1e3 * prm.tol_p:
            return True, it
    return False, prm.max_newton


def _evaluate(
    u: float,
    st: dict,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    load: float,
    tf: float,
    prm: Params,
) -> tuple[float, bool, int]:
    h = math.exp(u) + prm.profile
    hT, hc, kf0, pa = node_properties(h, prm)
    ok, it = solve_jfo(st["P"], st["r"], hT, hc, kf0, st["m_old"], U, dt_inv, P0, PN, tf, prm)
    st.update(h=h, hT=hT, pa=pa)
    wh = prm.dx * (st["P"].sum() - 0.5 * (st["P"][0] + st["P"][-1])) + prm.p_cav * prm.dx * (
        h.size - 1
    )
    wa = prm.dx * (pa.sum() - 0.5 * (pa[0] + pa[-1]))
    return (wh * st["w"] + wa * st["w"] - load) / max(load, 1e-9), ok, it


def step(
    h_guess: float,
    st: dict,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    load: float,
    tf: float,
    prm: Params,
    h_lo: float = 1e-9,
    h_hi: float = 2e-4,
) -> tuple[float, bool]:
    """(uses and updates ``st["slope"]``, the last secant slope dg/du)"""
    """One step: force balance on ln h_min (secant, then Illinois), as ``_kernels.step``."""
    ulo, uhi = math.log(h_lo), math.log(h_hi)
    ua = math.log(min(max(h_guess, h_lo), h_hi))
    ga, ok, _ = _evaluate(ua, st, U, dt_inv, P0, PN, load, tf, prm)
    n = 1
    if abs(ga) <= prm.tol_f:
        return math.exp(ua), ok
    toward = 1.0 if ga > 0 else -1.0
    s0 = 0.01 * toward
    if st.get("slope", 0.0) < 0.0:
        s0 = -ga / st["slope"]
        if abs(s0) > 0.5:
            s0 = 0.5 * toward
        elif abs(s0) < 1e-7:
            s0 = 1e-7 * toward
    ub = min(max(ua + s0, ulo), uhi)
    gb, ok, _ = _evaluate(ub, st, U, dt_inv, P0, PN, load, tf, prm)
    n += 1
    while n < prm.max_balance and (gb > 0) == (ga > 0):
        if abs(gb) <= prm.tol_f:
            return math.exp(ub), ok
        d = ub - ua
        slope = (gb - ga) / d
        if slope < 0:
            st["slope"] = slope
        toward = 1.0 if gb > 0 else -1.0
        s = -gb / slope if slope < 0 else 2.0 * toward * abs(d)
        lim = max(4.0 * abs(d), 0.05)
        if abs(s) > lim:
            s = lim * toward
        if s * toward <= 0:
            s = 2.0 * toward * abs(d)
        ua, ga = ub, gb
        ub = min(max(ub + s, ulo), uhi)
        gb, ok, _ = _evaluate(ub, st, U, dt_inv, P0, PN, load, tf, prm)
        n += 1
    if abs(gb) <= prm.tol_f:
        return math.exp(ub), ok
    while n < prm.max_balance:
        uc = ub - gb * (ub - ua) / (gb - ga)
        gc, ok, _ = _evaluate(uc, st, U, dt_inv, P0, PN, load, tf, prm)
        n += 1
        if abs(gc) <= prm.tol_f or abs(uc - ub) <= prm.tol_h:
            return math.exp(uc), ok
        if uc != ub and (gc - gb) / (uc - ub) < 0:
            st["slope"] = (gc - gb) / (uc - ub)
        if (gc > 0) != (gb > 0):
            ua, ga = ub, gb
        else:
            ga *= 0.5
        ub, gb = uc, gc
    return math.exp(ub), False


def run_steps(
    setup: _Setup, case: object, k0: int, k1: int, st: dict, prm: Params, u_hist: list[float]
) -> NDArray:
    """March steps k0 … k1−1 (state in ``st``); returns h_min per step.

    ``setup`` gives the per-step schedule; ``case`` is not used (kept so that the benchmark and
    the test call both solvers alike)."""
    out = np.empty(k1 - k0)
    sc = setup.schedule
    dt_inv = 1.0 / sc.dt
    for k in range(k0, k1):
        g = 2 * u_hist[0] - u_hist[1]
        g = min(max(g, u_hist[0] - 0.2), u_hist[0] + 0.2)
        hm, _ = step(
            math.exp(g),
            st,
            sc.U[k],
            dt_inv,
            sc.P0[k],
            sc.PN[k],
            sc.load[k],
            sc.tf[k],
            prm,
        )
        u_hist[1], u_hist[0] = u_hist[0], math.log(hm)
        st["m_old"] = (1.0 - st["r"]) * st["hT"]
        out[k - k0] = hm
    return out
