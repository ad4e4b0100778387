"""Numba kernels of the ring–liner solver (all compiled through :func:`aetool._numba.jit`).

Layout of the film: arrays of shape ``(n_strips, n_nodes)``. A strip is one axial line across
the ring face (x from the top edge, combustion side, x = 0, to the bottom edge x = B) at one
circumferential position; the 1D ring model is the one-strip case. All strips share the rigid
ring's ``h_min`` and one radial force balance, so the liner deformation of the 2D model enters
only through the ``deform`` array, ``h(x, strip, t) = h_min(t) + profile(x) + deform(strip, x, t)``.

Discretisation (finite volumes, one control volume of width dx per interior node):

    q_{i+1/2} = −k_{i+1/2} (P_{i+1} − P_i)/dx + (U/2) hc_{i+1/2} (1 − r_up)
    R_i       = q_{i+1/2} − q_{i−1/2} + dx ((1 − r_i) hT_i − m_old_i)/dt = 0

with k = φx h³/(12η), hc = hT + Vr σ φs (Couette-transported gap with the Patir–Cheng shear flow
factor), hT the average gap, r the void fraction (1 − r the fill fraction, Giacopini's
p–θ form), r_up the upwind node (first-order upwinding of the density only, so full-film regions
keep a second-order central Couette flux) and m_old the film content of the previous step
(backward Euler: the squeeze term is implicit). JFO: ``P ≥ 0, r ≥ 0, P·r = 0`` enforced by the
Fischer–Burmeister function ``φ(a, b) = a + b − sqrt(a² + b²)`` and solved by Newton with a per-node
Schur elimination (Woloszynski et al., Tribol. Lett. 58, 2015): at each node the unknown with the
larger FB derivative is kept, the other is eliminated, which leaves one tridiagonal system per
strip. Swift–Stieber (Reynolds) is the LCP ``P ≥ 0, R ≥ 0, P·R = 0`` with r ≡ 0, solved the same
way. P is the pressure above the cavitation pressure.
"""

from __future__ import annotations

import math

import numpy as np

from aetool._numba import jit

SQRT2 = math.sqrt(2.0)
INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)

# status codes of a step
OK = 0
INNER_FAILED = 1
BALANCE_FAILED = 2
BRACKET_FAILED = 3

# ---------------------------------------------------------------------------------------------
# Patir–Cheng factors (isotropic roughness, γ = 1); H = h/σ. Vr (the σ-ratio factor) is applied
# by the caller. The pressure-flow fits hold for H > 0.5: below it the value at 0.5 is used.


@jit
def phi_x(H: float) -> float:
    Hc = H if H > 0.5 else 0.5
    return 1.0 - 0.90 * math.exp(-0.56 * Hc)


@jit
def phi_s(H: float) -> float:
    if H <= 0.0:
        return 0.0
    if H <= 5.0:
        return 1.899 * H**0.98 * math.exp(-0.92 * H + 0.05 * H * H)
    return 1.126 * math.exp(-0.25 * H)


@jit
def _phi_f_exact(z: float) -> float:
    if z <= 1.0:
        poly = (
            -55.0 + z * (132.0 + z * (345.0 + z * (-160.0 + z * (-405.0 + z * (60.0 + 147.0 * z)))))
        ) / 60.0
        return 35.0 / 32.0 * z * ((1.0 - z * z) ** 3 * math.log(300.0 * (z + 1.0)) + poly)
    return (
        35.0
        / 32.0
        * z
        * (
            (1.0 - z * z) ** 3 * math.log((z + 1.0) / (z - 1.0))
            + z / 15.0 * (66.0 + z * z * (30.0 * z * z - 80.0))
        )
    )


@jit
def phi_f(H: float) -> float:
    z = H / 3.0
    if z <= 10.0:
        return _phi_f_exact(z)
    # the closed form cancels catastrophically for large z; it decays as 1 + c/z² (c ≈ 1/9)
    return 1.0 + (_phi_f_exact(10.0) - 1.0) * (10.0 / z) ** 2


@jit
def phi_fs(H: float) -> float:
    if H <= 0.0 or H >= 7.0:
        return 0.0
    return 11.1 * H**2.31 * math.exp(-2.38 * H + 0.11 * H * H)


@jit
def phi_fp(H: float) -> float:
    Hc = H if H > 0.5 else 0.5
    return 1.0 - 1.40 * math.exp(-0.66 * Hc)


@jit
def average_gap(h: float, sigma: float) -> float:
    """Expected local gap of a Gaussian surface pair with nominal separation h (m)."""
    H = h / sigma
    return 0.5 * h * (1.0 + math.erf(H / SQRT2)) + sigma * INV_SQRT_2PI * math.exp(-0.5 * H * H)


@jit
def factors_array(H: np.ndarray) -> np.ndarray:
    out = np.empty((H.size, 5))
    for i in range(H.size):
        out[i, 0] = phi_x(H[i])
        out[i, 1] = phi_s(H[i])
        out[i, 2] = phi_f(H[i])
        out[i, 3] = phi_fs(H[i])
        out[i, 4] = phi_fp(H[i])
    return out


# ---------------------------------------------------------------------------------------------
# Greenwood–Tripp F_5/2: cubic Hermite interpolation of ln F on a table built once by
# aetool.lubrication.contact from the exact closed form (parabolic cylinder functions).


@jit
def f52(
    lam: float,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
) -> float:
    if use_fit:
        if lam >= 4.0:
            return 0.0
        lc = lam if lam > 0.0 else 0.0
        return 4.4068e-5 * (4.0 - lc) ** 6.804
    n = tab_lnf.size
    u = (lam - tab_x0) / tab_dx
    if u <= 0.0:
        return math.exp(tab_lnf[0])
    if u >= n - 1:
        return 0.0
    i = int(u)
    t = u - i
    t2 = t * t
    t3 = t2 * t
    v = (
        (2 * t3 - 3 * t2 + 1) * tab_lnf[i]
        + (t3 - 2 * t2 + t) * tab_dx * tab_dlnf[i]
        + (-2 * t3 + 3 * t2) * tab_lnf[i + 1]
        + (t3 - t2) * tab_dx * tab_dlnf[i + 1]
    )
    return math.exp(v)


@jit
def f52_array(
    lam: np.ndarray,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
) -> np.ndarray:
    out = np.empty(lam.size)
    for i in range(lam.size):
        out[i] = f52(lam[i], tab_x0, tab_dx, tab_lnf, tab_dlnf, use_fit)
    return out


# ---------------------------------------------------------------------------------------------
# Roelands viscosity: ln η = ln η0 + A [(1 + c p)^Z tf − 1], A = ln η0 + 9.67, c = 5.1e-9 /Pa,
# tf = ((T − 138)/(T0 − 138))^(−S) precomputed per step (the film is isothermal across the ring).

ROELANDS_C = 5.1e-9


@jit
def roelands(p: float, ln_eta0: float, Z: float, tf: float) -> tuple[float, float]:
    """(η in Pa·s, d ln η / dp in 1/Pa) at gauge pressure p (Pa, negative values clipped)."""
    pc = p if p > 0.0 else 0.0
    A = ln_eta0 + 9.67
    base = 1.0 + ROELANDS_C * pc
    bz = base**Z
    eta = math.exp(ln_eta0 + A * (bz * tf - 1.0))
    dln = A * Z * ROELANDS_C * bz / base * tf if p > 0.0 else 0.0
    return eta, dln


# ---------------------------------------------------------------------------------------------
# film and node properties


@jit
def film(h_min: float, profile: np.ndarray, deform: np.ndarray, out: np.ndarray) -> None:
    """out[s, i] = h_min + profile[i] + deform[s, i]  (m)."""
    ns, n = out.shape
    for s in range(ns):
        for i in range(n):
            out[s, i] = h_min + profile[i] + deform[s, i]


@jit
def node_properties(
    h: np.ndarray,
    sigma: float,
    vr: float,
    gt_k: float,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    pa: np.ndarray,
) -> None:
    """Average gap, Couette gap, φx h³/12 and asperity pressure at every node."""
    ns, n = h.shape
    for s in range(ns):
        for i in range(n):
            hh = h[s, i]
            H = hh / sigma
            hT[s, i] = average_gap(hh, sigma)
            hc[s, i] = hT[s, i] + vr * sigma * phi_s(H)
            kf0[s, i] = phi_x(H) * hh * hh * hh / 12.0
            pa[s, i] = gt_k * f52(H, tab_x0, tab_dx, tab_lnf, tab_dlnf, use_fit)


@jit
def _thomas(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    n: int,
    cp: np.ndarray,
    x: np.ndarray,
) -> bool:
    """Tridiagonal solve (a sub, b diag, c super, d rhs) without pivoting; False on a zero pivot."""
    if b[0] == 0.0:
        return False
    cp[0] = c[0] / b[0]
    x[0] = d[0] / b[0]
    for i in range(1, n):
        m = b[i] - a[i] * cp[i - 1]
        if m == 0.0 or not math.isfinite(m):
            return False
        cp[i] = c[i] / m
        x[i] = (d[i] - a[i] * x[i - 1]) / m
    for i in range(n - 2, -1, -1):
        x[i] -= cp[i] * x[i + 1]
    return True


@jit
def solve_strip(
    P: np.ndarray,
    r: np.ndarray,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    m_old: np.ndarray,
    dx: float,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    p_cav: float,
    ln_eta0: float,
    Z: float,
    tf: float,
    jfo: bool,
    tol: float,
    max_iter: int,
    work: np.ndarray,
) -> tuple[bool, int]:
    """FB-Newton solve of one strip; P (Pa above p_cav) and r are updated in place.

    ``work`` is a (16, n) scratch array. Returns (converged, iterations).
    """
    n = P.size
    m = n - 2  # interior unknowns
    P[0] = P0
    P[n - 1] = PN
    r[0] = 0.0
    r[n - 1] = 0.0  # flooded edges
    k = work[0]
    dk = work[1]
    dRm = work[2]
    dR0 = work[3]
    dRp = work[4]
    dSm = work[5]
    dS0 = work[6]
    dSp = work[7]
    Rr = work[8]
    al = work[9]
    be = work[10]
    ga = work[11]
    ep = work[12]
    ta = work[13]
    tb = work[14]
    tc = work[15]
    # Thomas scratch reuses the elimination rows after they are consumed
    ps = max(P0, PN, 1.0e4)
    for i in range(n):
        if P[i] > ps:
            ps = P[i]
    half_u = 0.5 * U
    up_left = U >= 0.0
    for it in range(1, max_iter + 1):
        for i in range(n):
            eta, dln = roelands(P[i] + p_cav, ln_eta0, Z, tf)
            k[i] = kf0[i] / eta
            dk[i] = -k[i] * dln
        for i in range(n):
            dRm[i] = 0.0
            dR0[i] = 0.0
            dRp[i] = 0.0
            dSm[i] = 0.0
            dS0[i] = 0.0
            dSp[i] = 0.0
            Rr[i] = 0.0
        # faces f between i and i+1, i = 0 .. n-2
        for i in range(n - 1):
            kf = 0.5 * (k[i] + k[i + 1])
            hcf = 0.5 * (hc[i] + hc[i + 1])
            dp = (P[i + 1] - P[i]) / dx
            rup = r[i] if up_left else r[i + 1]
            q = -kf * dp + half_u * hcf * (1.0 - rup)
            dq_dPi = kf / dx - 0.5 * dk[i] * dp
            dq_dPj = -kf / dx - 0.5 * dk[i + 1] * dp
            dq_dr = -half_u * hcf
            # node i (left of face): +q ; node i+1 (right of face): −q
            Rr[i] += q
            dR0[i] += dq_dPi
            dRp[i] += dq_dPj
            Rr[i + 1] -= q
            dRm[i + 1] -= dq_dPi
            dR0[i + 1] -= dq_dPj
            if up_left:
                dS0[i] += dq_dr
                dSm[i + 1] -= dq_dr
            else:
                dSp[i] += dq_dr
                dS0[i + 1] -= dq_dr
        if dt_inv > 0.0:
            for i in range(1, n - 1):
                Rr[i] += dx * dt_inv * ((1.0 - r[i]) * hT[i] - m_old[i])
                dS0[i] -= dx * dt_inv * hT[i]
        # per-node Schur elimination (interior nodes 1..n-2 -> reduced index i-1)
        fb_max = 0.0
        for i in range(1, n - 1):
            if jfo:
                a_ = P[i] / ps
                b_ = r[i]
                nr = math.sqrt(a_ * a_ + b_ * b_)
                phi = a_ + b_ - nr
                if nr > 1e-300:
                    da = 1.0 - a_ / nr
                    db = 1.0 - b_ / nr
                else:
                    da = 1.0 - 1.0 / SQRT2
                    db = da
                if db >= da:  # keep δP: δr = γ δP + ε
                    al[i] = 1.0
                    be[i] = 0.0
                    ga[i] = -da / (ps * db)
                    ep[i] = -phi / db
                else:  # keep δr: δP = α δr + β
                    al[i] = -ps * db / da
                    be[i] = -ps * phi / da
                    ga[i] = 1.0
                    ep[i] = 0.0
            else:
                # Swift–Stieber: the NCP min(P, w) with w = R/dR0 (Pa), i.e. a semismooth
                # Newton step in primal-dual active-set form (the FB function creeps here: the
                # rupture point moved one node per iteration from a cold start); δr ≡ 0
                d0 = dR0[i]
                w = Rr[i] / d0
                j = i - 1
                if P[i] <= w:  # constraint active: P_i → 0
                    phi = P[i] / ps
                    ta[j] = 0.0
                    tb[j] = 1.0
                    tc[j] = 0.0
                    work[12, j] = -P[i]
                else:  # Reynolds row, scaled by 1/d0
                    phi = w / ps
                    ta[j] = dRm[i] / d0 if i > 1 else 0.0
                    tb[j] = 1.0
                    tc[j] = dRp[i] / d0 if i < n - 2 else 0.0
                    work[12, j] = -w
            if abs(phi) > fb_max:
                fb_max = abs(phi)
        if jfo:
            for i in range(1, n - 1):
                j = i - 1
                rhs = -Rr[i] - dR0[i] * be[i] - dS0[i] * ep[i]
                if i > 1:
                    ta[j] = dRm[i] * al[i - 1] + dSm[i] * ga[i - 1]
                    rhs -= dRm[i] * be[i - 1] + dSm[i] * ep[i - 1]
                else:
                    ta[j] = 0.0
                if i < n - 2:
                    tc[j] = dRp[i] * al[i + 1] + dSp[i] * ga[i + 1]
                    rhs -= dRp[i] * be[i + 1] + dSp[i] * ep[i + 1]
                else:
                    tc[j] = 0.0
                tb[j] = dR0[i] * al[i] + dS0[i] * ga[i]
                dRm[j] = rhs  # dRm row j already consumed (row j+1 >= j read it)
            # dRm was overwritten in increasing order: row i read dRm[i] before j = i-1 was
            # written, so the rhs vector now sits in dRm[0:m]
            ok = _thomas(ta, tb, tc, dRm, m, dR0, dSm)
        else:
            ok = _thomas(ta, tb, tc, work[12], m, dR0, dSm)
        if not ok:
            return False, it
        step_p = 0.0
        step_r = 0.0
        for i in range(1, n - 1):
            z = dSm[i - 1]
            if jfo:
                dP = al[i] * z + be[i]
                dr = ga[i] * z + ep[i]
            else:
                dP = z
                dr = 0.0
            P[i] += dP
            r[i] += dr
            if abs(dP) > step_p:
                step_p = abs(dP)
            if abs(dr) > step_r:
                step_r = abs(dr)
        if not (math.isfinite(step_p) and math.isfinite(step_r)):
            return False, it
        if step_p <= tol * ps and step_r <= tol and fb_max <= 1e3 * tol:
            return True, it
    return False, max_iter


@jit
def strip_flux(
    P: np.ndarray,
    r: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    dx: float,
    U: float,
    p_cav: float,
    ln_eta0: float,
    Z: float,
    tf: float,
    face: int,
) -> float:
    """Volume flux per unit circumference (m²/s, +x) across face ``face`` (between face, face+1)."""
    i = face
    e0, _ = roelands(P[i] + p_cav, ln_eta0, Z, tf)
    e1, _ = roelands(P[i + 1] + p_cav, ln_eta0, Z, tf)
    kf = 0.5 * (kf0[i] / e0 + kf0[i + 1] / e1)
    hcf = 0.5 * (hc[i] + hc[i + 1])
    rup = r[i] if U >= 0.0 else r[i + 1]
    return -kf * (P[i + 1] - P[i]) / dx + 0.5 * U * hcf * (1.0 - rup)


@jit
def _trapz(y: np.ndarray, dx: float) -> float:
    n = y.size
    s = 0.5 * (y[0] + y[n - 1])
    for i in range(1, n - 1):
        s += y[i]
    return s * dx


@jit
def loads(
    P: np.ndarray, pa: np.ndarray, weights: np.ndarray, dx: float, p_cav: float
) -> tuple[float, float]:
    """(hydrodynamic load, asperity load) in N summed over strips."""
    ns, n = P.shape
    wh = 0.0
    wa = 0.0
    for s in range(ns):
        sh = 0.5 * (P[s, 0] + P[s, n - 1])
        sa = 0.5 * (pa[s, 0] + pa[s, n - 1])
        for i in range(1, n - 1):
            sh += P[s, i]
            sa += pa[s, i]
        wh += weights[s] * (sh * dx + p_cav * dx * (n - 1))
        wa += weights[s] * sa * dx
    return wh, wa


@jit
def solve_all_strips(
    P: np.ndarray,
    r: np.ndarray,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    m_old: np.ndarray,
    dx: float,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    p_cav: float,
    ln_eta0: float,
    Z: float,
    tf: float,
    jfo: bool,
    tol: float,
    max_iter: int,
    work: np.ndarray,
) -> tuple[bool, int]:
    ns = P.shape[0]
    ok_all = True
    its = 0
    for s in range(ns):
        args = (hT[s], hc[s], kf0[s], m_old[s], dx, U, dt_inv, P0, PN, p_cav, ln_eta0, Z, tf)
        first = max_iter if jfo else min(max_iter, 25)
        ok, it = solve_strip(P[s], r[s], *args, jfo, tol, first, work)
        if not ok and not jfo:
            # Swift–Stieber from a poor start: the active set moves one node per iteration.
            # A JFO solve gives the same full-film region (no reformation in one solve) and a
            # start from which the active-set iteration finishes in a few steps.
            _, it_j = solve_strip(P[s], r[s], *args, True, tol, max_iter, work)
            r[s, :] = 0.0
            ok, it2 = solve_strip(P[s], r[s], *args, False, tol, max_iter, work)
            it += it_j + it2
        ok_all = ok_all and ok
        if it > its:
            its = it
    return ok_all, its


@jit
def _evaluate(
    u: float,
    profile: np.ndarray,
    deform: np.ndarray,
    weights: np.ndarray,
    dx: float,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    p_cav: float,
    load: float,
    wscale: float,
    sigma: float,
    vr: float,
    gt_k: float,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
    ln_eta0: float,
    Z: float,
    tf: float,
    jfo: bool,
    tol_p: float,
    max_newton: int,
    P: np.ndarray,
    r: np.ndarray,
    m_old: np.ndarray,
    h: np.ndarray,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    pa: np.ndarray,
    work: np.ndarray,
) -> tuple[float, bool, int]:
    """Force-balance residual (carried − applied)/scale at h_min = exp(u); state updated in place."""
    film(math.exp(u), profile, deform, h)
    node_properties(h, sigma, vr, gt_k, tab_x0, tab_dx, tab_lnf, tab_dlnf, use_fit, hT, hc, kf0, pa)
    ok, it = solve_all_strips(
        P,
        r,
        hT,
        hc,
        kf0,
        m_old,
        dx,
        U,
        dt_inv,
        P0,
        PN,
        p_cav,
        ln_eta0,
        Z,
        tf,
        jfo,
        tol_p,
        max_newton,
        work,
    )
    wh, wa = loads(P, pa, weights, dx, p_cav)
    return (wh + wa - load) / wscale, ok, it


@jit
def step(
    h_guess: float,
    h_lo: float,
    h_hi: float,
    profile: np.ndarray,
    deform: np.ndarray,
    weights: np.ndarray,
    dx: float,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    p_cav: float,
    load: float,
    sigma: float,
    vr: float,
    gt_k: float,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
    ln_eta0: float,
    Z: float,
    tf: float,
    jfo: bool,
    tol_p: float,
    max_newton: int,
    tol_h: float,
    tol_f: float,
    max_balance: int,
    P: np.ndarray,
    r: np.ndarray,
    m_old: np.ndarray,
    h: np.ndarray,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    pa: np.ndarray,
    work: np.ndarray,
    slope_io: np.ndarray,
) -> tuple[float, int, int, int, float]:
    """One time step: find h_min such that hydrodynamic + asperity load = applied load (N).

    Secant iteration on u = ln h_min until the root is bracketed, then Illinois regula falsi;
    every evaluation is a warm-started FB-Newton solve of all strips (the implicit squeeze term
    makes dh/dt = (h − h_prev)/Δt part of each evaluation). The carried load falls with h, so
    g > 0 means the film is too thin. On return P, r, h, hT, hc, kf0, pa hold the state at the
    returned h_min.

    Returns (h_min, status, balance evaluations, Newton iterations, relative force residual).
    """
    wscale = load if load > 1e-9 else 1e-9
    ulo = math.log(h_lo)
    uhi = math.log(h_hi)
    n_eval = 0
    n_newton = 0
    u_a = math.log(min(max(h_guess, h_lo), h_hi))
    g_a, ok, it = _evaluate(
        u_a,
        profile,
        deform,
        weights,
        dx,
        U,
        dt_inv,
        P0,
        PN,
        p_cav,
        load,
        wscale,
        sigma,
        vr,
        gt_k,
        tab_x0,
        tab_dx,
        tab_lnf,
        tab_dlnf,
        use_fit,
        ln_eta0,
        Z,
        tf,
        jfo,
        tol_p,
        max_newton,
        P,
        r,
        m_old,
        h,
        hT,
        hc,
        kf0,
        pa,
        work,
    )
    n_eval += 1
    n_newton += it
    if abs(g_a) <= tol_f:
        return math.exp(u_a), OK if ok else INNER_FAILED, n_eval, n_newton, g_a
    best_u = u_a
    best_g = g_a
    # first move: a Newton step with the previous step's secant slope (g falls with u), else a
    # 1 % probe in the direction of the root
    toward = 1.0 if g_a > 0.0 else -1.0
    s0 = 0.01 * toward
    if slope_io[0] < 0.0:
        s0 = -g_a / slope_io[0]
        if abs(s0) > 0.5:
            s0 = 0.5 * toward
        elif abs(s0) < 1e-7:
            s0 = 1e-7 * toward
    u_b = min(max(u_a + s0, ulo), uhi)
    if u_b == u_a:
        return math.exp(u_a), BRACKET_FAILED, n_eval, n_newton, g_a
    g_b, ok, it = _evaluate(
        u_b,
        profile,
        deform,
        weights,
        dx,
        U,
        dt_inv,
        P0,
        PN,
        p_cav,
        load,
        wscale,
        sigma,
        vr,
        gt_k,
        tab_x0,
        tab_dx,
        tab_lnf,
        tab_dlnf,
        use_fit,
        ln_eta0,
        Z,
        tf,
        jfo,
        tol_p,
        max_newton,
        P,
        r,
        m_old,
        h,
        hT,
        hc,
        kf0,
        pa,
        work,
    )
    n_eval += 1
    n_newton += it
    status = BALANCE_FAILED
    # phase 1: secant steps until a sign change (or the residual is already small)
    while n_eval < max_balance:
        if abs(g_b) < abs(best_g):
            best_u = u_b
            best_g = g_b
        if abs(g_b) <= tol_f:
            return math.exp(u_b), OK if ok else INNER_FAILED, n_eval, n_newton, g_b
        if (g_b > 0.0) != (g_a > 0.0):
            break
        d = u_b - u_a
        slope = (g_b - g_a) / d
        if slope < 0.0:
            slope_io[0] = slope
        toward = 1.0 if g_b > 0.0 else -1.0
        if slope < 0.0:
            s = -g_b / slope
        else:
            s = 2.0 * toward * abs(d)
        lim = max(4.0 * abs(d), 0.05)
        if abs(s) > lim:
            s = lim * toward
        if s * toward <= 0.0:
            s = 2.0 * toward * abs(d)
        u_a = u_b
        g_a = g_b
        u_b = min(max(u_b + s, ulo), uhi)
        if u_b == u_a:
            status = BRACKET_FAILED
            break
        g_b, ok, it = _evaluate(
            u_b,
            profile,
            deform,
            weights,
            dx,
            U,
            dt_inv,
            P0,
            PN,
            p_cav,
            load,
            wscale,
            sigma,
            vr,
            gt_k,
            tab_x0,
            tab_dx,
            tab_lnf,
            tab_dlnf,
            use_fit,
            ln_eta0,
            Z,
            tf,
            jfo,
            tol_p,
            max_newton,
            P,
            r,
            m_old,
            h,
            hT,
            hc,
            kf0,
            pa,
            work,
        )
        n_eval += 1
        n_newton += it
    # phase 2: Illinois regula falsi inside the bracket [a, b]
    if status != BRACKET_FAILED and (g_b > 0.0) != (g_a > 0.0):
        while n_eval < max_balance:
            u_c = u_b - g_b * (u_b - u_a) / (g_b - g_a)
            g_c, ok, it = _evaluate(
                u_c,
                profile,
                deform,
                weights,
                dx,
                U,
                dt_inv,
                P0,
                PN,
                p_cav,
                load,
                wscale,
                sigma,
                vr,
                gt_k,
                tab_x0,
                tab_dx,
                tab_lnf,
                tab_dlnf,
                use_fit,
                ln_eta0,
                Z,
                tf,
                jfo,
                tol_p,
                max_newton,
                P,
                r,
                m_old,
                h,
                hT,
                hc,
                kf0,
                pa,
                work,
            )
            n_eval += 1
            n_newton += it
            if abs(g_c) < abs(best_g):
                best_u = u_c
                best_g = g_c
            if abs(g_c) <= tol_f or abs(u_c - u_b) <= tol_h:
                return math.exp(u_c), OK if ok else INNER_FAILED, n_eval, n_newton, g_c
            if u_c != u_b and (g_c - g_b) / (u_c - u_b) < 0.0:
                slope_io[0] = (g_c - g_b) / (u_c - u_b)
            if (g_c > 0.0) != (g_b > 0.0):
                u_a = u_b
                g_a = g_b
            else:
                g_a *= 0.5
            u_b = u_c
            g_b = g_c
    # failure: leave the state at the best iterate and flag the step
    g_best, ok, it = _evaluate(
        best_u,
        profile,
        deform,
        weights,
        dx,
        U,
        dt_inv,
        P0,
        PN,
        p_cav,
        load,
        wscale,
        sigma,
        vr,
        gt_k,
        tab_x0,
        tab_dx,
        tab_lnf,
        tab_dlnf,
        use_fit,
        ln_eta0,
        Z,
        tf,
        jfo,
        tol_p,
        max_newton,
        P,
        r,
        m_old,
        h,
        hT,
        hc,
        kf0,
        pa,
        work,
    )
    n_newton += it
    return math.exp(best_u), status, n_eval + 1, n_newton, g_best


# ---------------------------------------------------------------------------------------------
# friction and per-step diagnostics


@jit
def friction(
    P: np.ndarray,
    r: np.ndarray,
    h: np.ndarray,
    pa: np.ndarray,
    weights: np.ndarray,
    dx: float,
    vp: float,
    p_cav: float,
    ln_eta0: float,
    Z: float,
    tf: float,
    sigma: float,
    vr: float,
    mu_f: float,
) -> tuple[float, float]:
    """(viscous, asperity) friction on the ring in N, positive toward the crankshaft (+x).

    τ = (η v/h)(φf − Vr φfs)(1 − r) + φfp (h/2) ∂p/∂x with v the piston speed; the force on the
    ring is −∫τ dA (it opposes the piston's sliding). Couette shear acts on the filled fraction
    only. Asperity friction is −μ_f sign(v) W_a.
    """
    ns, n = P.shape
    fv = 0.0
    wa = 0.0
    for s in range(ns):
        acc = 0.0
        sa = 0.0
        for i in range(n):
            hh = h[s, i]
            H = hh / sigma
            eta, _ = roelands(P[s, i] + p_cav, ln_eta0, Z, tf)
            if i == 0:
                dpdx = (P[s, 1] - P[s, 0]) / dx
            elif i == n - 1:
                dpdx = (P[s, n - 1] - P[s, n - 2]) / dx
            else:
                dpdx = (P[s, i + 1] - P[s, i - 1]) / (2.0 * dx)
            tau = (
                eta * vp / hh * (phi_f(H) - vr * phi_fs(H)) * (1.0 - r[s, i])
                + phi_fp(H) * 0.5 * hh * dpdx
            )
            wgt = 0.5 if (i == 0 or i == n - 1) else 1.0
            acc += wgt * tau
            sa += wgt * pa[s, i]
        fv -= weights[s] * acc * dx
        wa += weights[s] * sa * dx
    sgn = 1.0 if vp > 0.0 else (-1.0 if vp < 0.0 else 0.0)
    return fv, -mu_f * sgn * wa


@jit
def diagnostics(
    P: np.ndarray,
    r: np.ndarray,
    hT: np.ndarray,
    hc: np.ndarray,
    kf0: np.ndarray,
    weights: np.ndarray,
    dx: float,
    U: float,
    p_cav: float,
    ln_eta0: float,
    Z: float,
    tf: float,
) -> tuple[float, float, float, float]:
    """(cavitated length fraction, flow in at the top face, flow out at the bottom face, film
    content). Flows are volume flows in m³/s along +x summed over strips; the content is the
    oil volume (m³) in the interior control volumes, consistent with the discrete balance."""
    ns, n = P.shape
    cav = 0.0
    q_top = 0.0
    q_bot = 0.0
    vol = 0.0
    wsum = 0.0
    for s in range(ns):
        c = 0.0
        v = 0.0
        for i in range(1, n - 1):
            if r[s, i] > 1e-6:
                c += 1.0
            v += (1.0 - r[s, i]) * hT[s, i]
        cav += weights[s] * c / (n - 2)
        wsum += weights[s]
        vol += weights[s] * v * dx
        q_top += weights[s] * strip_flux(P[s], r[s], hc[s], kf0[s], dx, U, p_cav, ln_eta0, Z, tf, 0)
        q_bot += weights[s] * strip_flux(
            P[s], r[s], hc[s], kf0[s], dx, U, p_cav, ln_eta0, Z, tf, n - 2
        )
    return cav / wsum, q_top, q_bot, vol


# output columns of run_cycle
N_OUT = 16
(
    C_HMIN,
    C_WH,
    C_WA,
    C_FV,
    C_FA,
    C_FT,
    C_CAV,
    C_QTOP,
    C_QBOT,
    C_VOL,
    C_NEVAL,
    C_NNEWTON,
    C_RES,
    C_GAPMIN,
    C_LOAD,
    C_PMAX,
) = range(16)


@jit
def init_state(
    h_init: float,
    P0: float,
    PN: float,
    profile: np.ndarray,
    deform: np.ndarray,
    sigma: float,
    vr: float,
    P: np.ndarray,
    r: np.ndarray,
    m_old: np.ndarray,
) -> None:
    """A steady-looking start: linear pressure between the edges, full film at h_init."""
    ns, n = P.shape
    for s in range(ns):
        for i in range(n):
            P[s, i] = P0 + (PN - P0) * i / (n - 1)
            r[s, i] = 0.0
            m_old[s, i] = average_gap(h_init + profile[i] + deform[s, i], sigma)


@jit
def run_steps(
    k0: int,
    k1: int,
    record: bool,
    dt: float,
    h_lo: float,
    h_hi: float,
    U_arr: np.ndarray,
    vp_arr: np.ndarray,
    P0_arr: np.ndarray,
    PN_arr: np.ndarray,
    load_arr: np.ndarray,
    tf_arr: np.ndarray,
    deform: np.ndarray,
    profile: np.ndarray,
    weights: np.ndarray,
    dx: float,
    p_cav: float,
    sigma: float,
    vr: float,
    gt_k: float,
    tab_x0: float,
    tab_dx: float,
    tab_lnf: np.ndarray,
    tab_dlnf: np.ndarray,
    use_fit: bool,
    ln_eta0: float,
    Z: float,
    jfo: bool,
    mu_f: float,
    tol_p: float,
    max_newton: int,
    tol_h: float,
    tol_f: float,
    max_balance: int,
    field_idx: np.ndarray,
    out: np.ndarray,
    status_out: np.ndarray,
    fields: np.ndarray,
    P: np.ndarray,
    r: np.ndarray,
    m_old: np.ndarray,
    u_hist: np.ndarray,
) -> None:
    """March steps k0 … k1−1 of the cycle, carrying the state (P, r, m_old, u_hist) in place.

    ``u_hist`` = [ln h_min of the last step, of the one before, the last force-balance slope
    dg/d ln h] (warm start by linear extrapolation and a first Newton move). ``deform`` has shape (n_d, n_strips, n_nodes) and is indexed at
    step % n_d (n_d = 1 for a static film). With ``record`` the per-step results go to ``out``
    (columns C_*), ``status_out`` and, at the steps listed in ``field_idx``, ``fields``
    (field, quantity [p, h, fill, p_asperity], strip, node).
    """
    ns, n = P.shape
    h = np.empty((ns, n))
    hT = np.empty((ns, n))
    hc = np.empty((ns, n))
    kf0 = np.empty((ns, n))
    pa = np.empty((ns, n))
    work = np.empty((16, n))
    nd = deform.shape[0]
    dt_inv = 1.0 / dt
    nf = field_idx.size
    for k in range(k0, k1):
        u_prev = u_hist[0]
        guess = 2.0 * u_prev - u_hist[1]
        if guess > u_prev + 0.2:
            guess = u_prev + 0.2
        elif guess < u_prev - 0.2:
            guess = u_prev - 0.2
        hm, st, ne, nn, res = step(
            math.exp(guess),
            h_lo,
            h_hi,
            profile,
            deform[k % nd],
            weights,
            dx,
            U_arr[k],
            dt_inv,
            P0_arr[k],
            PN_arr[k],
            p_cav,
            load_arr[k],
            sigma,
            vr,
            gt_k,
            tab_x0,
            tab_dx,
            tab_lnf,
            tab_dlnf,
            use_fit,
            ln_eta0,
            Z,
            tf_arr[k],
            jfo,
            tol_p,
            max_newton,
            tol_h,
            tol_f,
            max_balance,
            P,
            r,
            m_old,
            h,
            hT,
            hc,
            kf0,
            pa,
            work,
            u_hist[2:3],
        )
        u_hist[1] = u_prev
        u_hist[0] = math.log(hm)
        if record:
            wh, wa = loads(P, pa, weights, dx, p_cav)
            fv, fa = friction(
                P, r, h, pa, weights, dx, vp_arr[k], p_cav, ln_eta0, Z, tf_arr[k], sigma, vr, mu_f
            )
            cav, qt, qb, vol = diagnostics(
                P, r, hT, hc, kf0, weights, dx, U_arr[k], p_cav, ln_eta0, Z, tf_arr[k]
            )
            out[k, C_HMIN] = hm
            out[k, C_WH] = wh
            out[k, C_WA] = wa
            out[k, C_FV] = fv
            out[k, C_FA] = fa
            out[k, C_FT] = fv + fa
            out[k, C_CAV] = cav
            out[k, C_QTOP] = qt
            out[k, C_QBOT] = qb
            out[k, C_VOL] = vol
            out[k, C_NEVAL] = ne
            out[k, C_NNEWTON] = nn
            out[k, C_RES] = res
            gmin = h[0, 0]
            pmax = P[0, 0]
            for s in range(ns):
                for i in range(n):
                    if h[s, i] < gmin:
                        gmin = h[s, i]
                    if P[s, i] > pmax:
                        pmax = P[s, i]
            out[k, C_GAPMIN] = gmin
            out[k, C_LOAD] = load_arr[k]
            out[k, C_PMAX] = pmax + p_cav
            status_out[k] = st
            for f in range(nf):
                if field_idx[f] == k:
                    for s in range(ns):
                        for i in range(n):
                            fields[f, 0, s, i] = P[s, i] + p_cav
                            fields[f, 1, s, i] = h[s, i]
                            fields[f, 2, s, i] = 1.0 - r[s, i]
                            fields[f, 3, s, i] = pa[s, i]
        # the converged film content is the next step's "old" content
        for s in range(ns):
            for i in range(n):
                m_old[s, i] = (1.0 - r[s, i]) * hT[s, i]
