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
from typing import Any, NamedTuple

import numpy as np

from aetool._numba import jit, prange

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
    coupled: bool,
    c_src: np.ndarray,
    c_diag: np.ndarray,
) -> tuple[bool, int]:
    """FB-Newton solve of one strip; P (Pa above p_cav) and r are updated in place.

    ``work`` is a (16, n) scratch array. With ``coupled``, ``c_src`` and ``c_diag`` (n,) add the
    circumferential flow of the full 2D equation with the neighbouring strips' pressures
    lagged, ``R_i += c_src_i + c_diag_i P_i``. Returns (converged, iterations).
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
        if coupled:
            for i in range(1, n - 1):
                Rr[i] += c_src[i] + c_diag[i] * P[i]
                dR0[i] += c_diag[i]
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


# ---------------------------------------------------------------------------------------------
# Typed bundles of what the kernels need. Numba compiles NamedTuples as records with named,
# typed fields, so a swapped tolerance or a missing constant is a compile-time type error or a
# wrong name, never a silently shifted positional argument.


class Physics(NamedTuple):
    """Constants of the film model for one run (SI).

    ``profile``/``dprofile`` are the ring face height above its lowest point and its slope at
    the nodes; ``weights`` the circumferential length (m) each strip stands for. ``coupled``
    solves the full 2D average Reynolds equation (circumferential flow between neighbouring
    strips, uniform spacing ``dy``) instead of independent strips. ``local_stress`` replaces the
    Patir–Cheng stress-factor fits by the table ``sf_table[:, (φf, φfs, φfp)]`` on the uniform
    grid ``H = sf_H0 + j·sf_dH`` (improved model 2). ``parallel`` solves the strips on numba's
    threads (from ``PARALLEL_MIN_STRIPS`` strips on).
    """

    dx: float
    p_cav: float
    sigma: float
    vr: float
    gt_k: float
    tab_x0: float
    tab_dx: float
    tab_lnf: np.ndarray
    tab_dlnf: np.ndarray
    use_fit: bool
    ln_eta0: float
    Z: float
    jfo: bool
    mu_f: float
    profile: np.ndarray
    dprofile: np.ndarray
    weights: np.ndarray
    coupled: bool
    dy: float
    local_stress: bool
    sf_H0: float
    sf_dH: float
    sf_table: np.ndarray
    parallel: bool


class Tolerances(NamedTuple):
    """Convergence settings: pressure (relative Newton step), film (on ln h_min), force balance
    (relative residual), iteration limits, the h_min bracket (m) and the 2D coupling loop."""

    tol_p: float
    max_newton: int
    tol_h: float
    tol_f: float
    max_balance: int
    h_lo: float
    h_hi: float
    tol_coupling: float
    max_coupling: int


class Schedule(NamedTuple):
    """Per-step conditions over the cycle: time step (s), sliding speed U = −v of the liner
    relative to the ring and piston velocity v (m/s), edge pressures above p_cav (Pa), applied
    radial load (N) and the viscosity temperature factor."""

    dt: float
    U: np.ndarray
    vp: np.ndarray
    P0: np.ndarray
    PN: np.ndarray
    load: np.ndarray
    tf: np.ndarray


class State(NamedTuple):
    """What one step hands to the next: pressure above p_cav and void fraction (strips × nodes),
    the film content of the last step, and ``u_hist`` = [ln h_min of the last step, of the one
    before, the last force-balance slope dg/d ln h]."""

    P: np.ndarray
    r: np.ndarray
    m_old: np.ndarray
    u_hist: np.ndarray


class Workspace(NamedTuple):
    """Scratch arrays (strips × nodes, and per strip 16 × nodes for the Newton solve)."""

    h: np.ndarray
    hT: np.ndarray
    hc: np.ndarray
    kf0: np.ndarray
    pa: np.ndarray
    work: np.ndarray
    c_src: np.ndarray
    c_diag: np.ndarray
    P_outer: np.ndarray


def workspace(n_strips: int, n_nodes: int) -> Workspace:
    """Fresh scratch arrays for ``n_strips`` × ``n_nodes``."""
    shape = (n_strips, n_nodes)
    return Workspace(
        np.empty(shape),
        np.empty(shape),
        np.empty(shape),
        np.empty(shape),
        np.empty(shape),
        np.empty((n_strips, 16, n_nodes)),
        np.zeros(shape),
        np.zeros(shape),
        np.empty(shape),
    )


# status codes of a step (see also RING_COLLAPSE below)
PARALLEL_MIN_STRIPS = 16  # strips solved in parallel from here on (measured: benchmarks/)
RING_COLLAPSE = 4  # h_min at its upper bound: the ring has left the liner


@jit
def node_properties(h: np.ndarray, ph: Physics, ws: Workspace) -> None:
    """Average gap, Couette gap, φx h³/12 and asperity pressure at every node."""
    ns, n = h.shape
    # fields into locals once: the loop then sees plain arrays and scalars
    sigma = ph.sigma
    vr = ph.vr
    gt_k = ph.gt_k
    x0, tdx, lnf, dlnf, use_fit = ph.tab_x0, ph.tab_dx, ph.tab_lnf, ph.tab_dlnf, ph.use_fit
    hT = ws.hT
    hc = ws.hc
    kf0 = ws.kf0
    pa = ws.pa
    for s in range(ns):
        for i in range(n):
            hh = h[s, i]
            H = hh / sigma
            t = average_gap(hh, sigma)
            hT[s, i] = t
            hc[s, i] = t + vr * sigma * phi_s(H)
            kf0[s, i] = phi_x(H) * hh * hh * hh / 12.0
            pa[s, i] = gt_k * f52(H, x0, tdx, lnf, dlnf, use_fit)


@jit
def loads(P: np.ndarray, pa: np.ndarray, ph: Physics) -> tuple[float, float]:
    """(hydrodynamic load, asperity load) in N summed over strips."""
    ns, n = P.shape
    dx = ph.dx
    wh = 0.0
    wa = 0.0
    for s in range(ns):
        sh = 0.5 * (P[s, 0] + P[s, n - 1])
        sa = 0.5 * (pa[s, 0] + pa[s, n - 1])
        for i in range(1, n - 1):
            sh += P[s, i]
            sa += pa[s, i]
        wh += ph.weights[s] * (sh * dx + ph.p_cav * dx * (n - 1))
        wa += ph.weights[s] * sa * dx
    return wh, wa


@jit
def _solve_one(s: int, *a: Any) -> tuple[bool, int]:
    """Solve strip ``s`` (JFO, or Swift–Stieber with a JFO restart when it stalls).

    ``a`` is the strip solvers' shared argument tuple (built once, in :func:`_solve_strips`):
    plain arrays and scalars, not the records, because this runs once per strip and
    evaluation and every array taken out of a record costs a reference-count update.
    """
    (
        P,
        r,
        hT,
        hc,
        kf0,
        m_old,
        work,
        c_src,
        c_diag,
        coupled,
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
    ) = a
    args = (hT[s], hc[s], kf0[s], m_old[s], dx, U, dt_inv, P0, PN, p_cav, ln_eta0, Z, tf)
    Ps = P[s]
    rs = r[s]
    ws_ = work[s]
    cs = c_src[s]
    cd = c_diag[s]
    first = max_newton if jfo else min(max_newton, 25)
    ok, it = solve_strip(Ps, rs, *args, jfo, tol_p, first, ws_, coupled, cs, cd)
    if not ok and not jfo:
        # Swift–Stieber from a poor start: the active set moves one node per iteration.
        # A JFO solve gives the same full-film region (no reformation in one solve) and a
        # start from which the active-set iteration finishes in a few steps.
        _, it_j = solve_strip(Ps, rs, *args, True, tol_p, max_newton, ws_, coupled, cs, cd)
        rs[:] = 0.0
        ok, it2 = solve_strip(Ps, rs, *args, False, tol_p, max_newton, ws_, coupled, cs, cd)
        it += it_j + it2
    return ok, it


# The strip solvers below pass ``_solve_one``'s argument tuple through unchanged.


@jit
def _solve_strips_serial(*a: Any) -> tuple[bool, int]:
    ok_all = True
    its = 0
    for s in range(a[0].shape[0]):
        ok, it = _solve_one(s, *a)
        ok_all = ok_all and ok
        if it > its:
            its = it
    return ok_all, its


@jit(parallel=True)
def _solve_strips_parallel(*a: Any) -> tuple[bool, int]:
    ns = a[0].shape[0]
    oks = np.empty(ns, dtype=np.bool_)
    its = np.empty(ns, dtype=np.int64)
    for s in prange(ns):
        oks[s], its[s] = _solve_one(s, *a)
    return bool(oks.all()), int(its.max())


@jit
def _solve_strips(
    st: State,
    ws: Workspace,
    ph: Physics,
    tol: Tolerances,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    tf: float,
) -> tuple[bool, int]:
    # few strips stay serial (one for the rigid ring): a parallel region per solve costs more
    # than a few strip solves, and far more when another process holds the second core
    args = (
        st.P,
        st.r,
        ws.hT,
        ws.hc,
        ws.kf0,
        st.m_old,
        ws.work,
        ws.c_src,
        ws.c_diag,
        ph.coupled,
        ph.dx,
        U,
        dt_inv,
        P0,
        PN,
        ph.p_cav,
        ph.ln_eta0,
        ph.Z,
        tf,
        ph.jfo,
        tol.tol_p,
        tol.max_newton,
    )
    if ph.parallel and st.P.shape[0] >= PARALLEL_MIN_STRIPS:
        return _solve_strips_parallel(*args)
    return _solve_strips_serial(*args)


@jit
def _coupling_terms(P: np.ndarray, ws: Workspace, ph: Physics, tf: float) -> None:
    """Circumferential flow of the 2D average Reynolds equation with the neighbours lagged.

    Per control volume dx·dy, divided by dy: (dx/dy²)[k₊(P_s − P_{s+1}) + k₋(P_s − P_{s−1})]
    with k = φy h³/(12η) averaged over the two strips (φy = φx, isotropic roughness);
    periodic around the circumference.
    """
    ns, n = P.shape
    c = ph.dx / (ph.dy * ph.dy)
    for s in range(ns):
        sp = (s + 1) % ns
        sm = (s - 1 + ns) % ns
        for i in range(1, n - 1):
            e0, _ = roelands(P[s, i] + ph.p_cav, ph.ln_eta0, ph.Z, tf)
            ep, _ = roelands(P[sp, i] + ph.p_cav, ph.ln_eta0, ph.Z, tf)
            em, _ = roelands(P[sm, i] + ph.p_cav, ph.ln_eta0, ph.Z, tf)
            k0 = ws.kf0[s, i] / e0
            kp = 0.5 * (k0 + ws.kf0[sp, i] / ep)
            km = 0.5 * (k0 + ws.kf0[sm, i] / em)
            ws.c_diag[s, i] = c * (kp + km)
            ws.c_src[s, i] = -c * (kp * P[sp, i] + km * P[sm, i])


@jit
def solve_film(
    st: State,
    ws: Workspace,
    ph: Physics,
    tol: Tolerances,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    tf: float,
) -> tuple[bool, int]:
    """Pressure and void fraction of every strip at the current gaps (in ``ws``).

    Independent strips: one FB-Newton solve each. Full 2D (``ph.coupled``): block Jacobi over
    the strips — each strip is solved with its neighbours' pressures lagged in the
    circumferential flow term, repeated until the pressures stop changing (``tol_coupling``
    relative to the pressure scale); the converged iterate solves the 2D equations.
    """
    if not ph.coupled:
        return _solve_strips(st, ws, ph, tol, U, dt_inv, P0, PN, tf)
    ns, n = st.P.shape
    ps = max(P0, PN, 1.0e4)
    total = 0
    for _ in range(tol.max_coupling):
        _coupling_terms(st.P, ws, ph, tf)
        ws.P_outer[:, :] = st.P
        ok, it = _solve_strips(st, ws, ph, tol, U, dt_inv, P0, PN, tf)
        total += it
        change = 0.0
        for s in range(ns):
            for i in range(n):
                d = abs(st.P[s, i] - ws.P_outer[s, i])
                if d > change:
                    change = d
                if st.P[s, i] > ps:
                    ps = st.P[s, i]
        if ok and change <= tol.tol_coupling * ps:
            return True, total
        if not ok:
            return False, total
    return False, total


@jit
def _evaluate(
    u: float,
    deform: np.ndarray,
    st: State,
    ws: Workspace,
    ph: Physics,
    tol: Tolerances,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    load: float,
    wscale: float,
    tf: float,
) -> tuple[float, bool, int]:
    """Force-balance residual (carried − applied)/scale at h_min = exp(u); state updated in place."""
    film(math.exp(u), ph.profile, deform, ws.h)
    node_properties(ws.h, ph, ws)
    ok, it = solve_film(st, ws, ph, tol, U, dt_inv, P0, PN, tf)
    wh, wa = loads(st.P, ws.pa, ph)
    return (wh + wa - load) / wscale, ok, it


@jit
def step(
    h_guess: float,
    deform: np.ndarray,
    st: State,
    ws: Workspace,
    ph: Physics,
    tol: Tolerances,
    U: float,
    dt_inv: float,
    P0: float,
    PN: float,
    load: float,
    tf: float,
) -> tuple[float, int, int, int, float]:
    """One time step: find h_min such that hydrodynamic + asperity load = applied load (N).

    Secant iteration on u = ln h_min until the root is bracketed, then Illinois regula falsi;
    every evaluation is a warm-started FB-Newton solve of all strips (the implicit squeeze term
    makes dh/dt = (h − h_prev)/Δt part of each evaluation). The carried load falls with h, so
    g > 0 means the film is too thin. On return ``st.P``, ``st.r`` and the workspace hold the
    state at the returned h_min; ``st.u_hist[2]`` the last useful secant slope.

    Returns (h_min, status, balance evaluations, Newton iterations, relative force residual).
    """
    wscale = load if load > 1e-9 else 1e-9
    ulo = math.log(tol.h_lo)
    uhi = math.log(tol.h_hi)
    tol_f = tol.tol_f
    slope_io = st.u_hist[2:3]
    n_eval = 0
    n_newton = 0
    u_a = math.log(min(max(h_guess, tol.h_lo), tol.h_hi))
    g_a, ok, it = _evaluate(u_a, deform, st, ws, ph, tol, U, dt_inv, P0, PN, load, wscale, tf)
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
    g_b, ok, it = _evaluate(u_b, deform, st, ws, ph, tol, U, dt_inv, P0, PN, load, wscale, tf)
    n_eval += 1
    n_newton += it
    status = BALANCE_FAILED
    # phase 1: secant steps until a sign change (or the residual is already small)
    while n_eval < tol.max_balance:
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
        g_b, ok, it = _evaluate(u_b, deform, st, ws, ph, tol, U, dt_inv, P0, PN, load, wscale, tf)
        n_eval += 1
        n_newton += it
    # phase 2: Illinois regula falsi inside the bracket [a, b]
    if status != BRACKET_FAILED and (g_b > 0.0) != (g_a > 0.0):
        while n_eval < tol.max_balance:
            u_c = u_b - g_b * (u_b - u_a) / (g_b - g_a)
            g_c, ok, it = _evaluate(
                u_c, deform, st, ws, ph, tol, U, dt_inv, P0, PN, load, wscale, tf
            )
            n_eval += 1
            n_newton += it
            if abs(g_c) < abs(best_g):
                best_u = u_c
                best_g = g_c
            if abs(g_c) <= tol_f or abs(u_c - u_b) <= tol.tol_h:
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
    g_best, ok, it = _evaluate(best_u, deform, st, ws, ph, tol, U, dt_inv, P0, PN, load, wscale, tf)
    n_newton += it
    if status == BRACKET_FAILED and best_u >= uhi - 1e-12:
        # the film carries less than the applied load even at the widest gap allowed: the
        # ring has lifted off (collapsed in its groove); its "friction" would be meaningless
        status = RING_COLLAPSE
    return math.exp(best_u), status, n_eval + 1, n_newton, g_best


# ---------------------------------------------------------------------------------------------
# friction and per-step diagnostics


@jit
def stress_factors(H: float, ph: Physics) -> tuple[float, float, float]:
    """(φf, φfs, φfp) at H = h/σ: Patir–Cheng fits, or the local table (improved model 2)."""
    if not ph.local_stress:
        return phi_f(H), phi_fs(H), phi_fp(H)
    tab = ph.sf_table
    m = tab.shape[0]
    u = (H - ph.sf_H0) / ph.sf_dH
    if u <= 0.0:
        return tab[0, 0], tab[0, 1], tab[0, 2]
    if u >= m - 1:
        # beyond the table the film is smooth for the factors' purpose
        return tab[m - 1, 0], tab[m - 1, 1], tab[m - 1, 2]
    j = int(u)
    w = u - j
    return (
        (1.0 - w) * tab[j, 0] + w * tab[j + 1, 0],
        (1.0 - w) * tab[j, 1] + w * tab[j + 1, 1],
        (1.0 - w) * tab[j, 2] + w * tab[j + 1, 2],
    )


@jit
def friction(
    st: State, ws: Workspace, ph: Physics, vp: float, tf: float
) -> tuple[float, float, float, float]:
    """Axial forces in N, positive toward the crankshaft (+x), all in the ring's convention:
    (viscous on the ring, viscous seen by the liner, axial pressure force on the ring face,
    asperity).

    Shear of the oil on the ring face (moving at v) and on the liner (fixed), Patir–Cheng form
    with the Couette part on the filled fraction only:

        τ_ring  = (η v/h)(φf + Vr φfs)(1 − r) + φfp (h/2) ∂p/∂x     (force on ring −∫τ_ring dA)
        τ_liner = (η v/h)(φf − Vr φfs)(1 − r) − φfp (h/2) ∂p/∂x     (force on liner +∫τ_liner dA)

    with Vr = (σ_liner² − σ_ring²)/σ². The sliding-induced pressure term φfs lowers the shear on
    the surface whose roughness causes it and raises it on the counterface by the same amount
    (wall shear of the local velocity profile; :mod:`aetool.lubrication.stressfactors`), and
    Patir & Cheng combine the two surfaces' parts by σk²/σ²: the rougher liner sees
    φf − Vr φfs, the smoother ring φf + Vr φfs. The liner-side value is reported as the
    reaction, −(force on the liner), so that both viscous forces oppose the sliding with the
    same sign; they differ by ∫(φfp h ∂p/∂x + 2 (η v/h) Vr φfs (1 − r)) dA. The axial pressure
    force on the ring's barrel face is −∫ p dprofile/dx dA. Asperity friction is
    −μ_f sign(v) W_a (equal on both surfaces).
    """
    P = st.P
    r = st.r
    h = ws.h
    pa = ws.pa
    ns, n = P.shape
    dx = ph.dx
    sigma = ph.sigma
    vr = ph.vr
    fv_ring = 0.0
    fv_liner = 0.0
    fp = 0.0
    wa = 0.0
    for s in range(ns):
        acc_r = 0.0
        acc_l = 0.0
        acc_p = 0.0
        sa = 0.0
        for i in range(n):
            hh = h[s, i]
            H = hh / sigma
            eta, _ = roelands(P[s, i] + ph.p_cav, ph.ln_eta0, ph.Z, tf)
            if i == 0:
                dpdx = (P[s, 1] - P[s, 0]) / dx
            elif i == n - 1:
                dpdx = (P[s, n - 1] - P[s, n - 2]) / dx
            else:
                dpdx = (P[s, i + 1] - P[s, i - 1]) / (2.0 * dx)
            pf, pfs, pfp = stress_factors(H, ph)
            couette = eta * vp / hh * (1.0 - r[s, i])
            poiseuille = pfp * 0.5 * hh * dpdx
            tau_r = couette * (pf + vr * pfs) + poiseuille
            tau_l = couette * (pf - vr * pfs) - poiseuille
            wgt = 0.5 if (i == 0 or i == n - 1) else 1.0
            acc_r += wgt * tau_r
            acc_l += wgt * tau_l
            acc_p += wgt * (P[s, i] + ph.p_cav) * ph.dprofile[i]
            sa += wgt * pa[s, i]
        fv_ring -= ph.weights[s] * acc_r * dx
        fv_liner -= ph.weights[s] * acc_l * dx
        fp -= ph.weights[s] * acc_p * dx
        wa += ph.weights[s] * sa * dx
    sgn = 1.0 if vp > 0.0 else (-1.0 if vp < 0.0 else 0.0)
    return fv_ring, fv_liner, fp, -ph.mu_f * sgn * wa


@jit
def diagnostics(
    st: State, ws: Workspace, ph: Physics, U: float, tf: float
) -> tuple[float, float, float, float]:
    """(cavitated length fraction, flow in at the top face, flow out at the bottom face, film
    content). Flows are volume flows in m³/s along +x summed over strips; the content is the
    oil volume (m³) in the interior control volumes, consistent with the discrete balance."""
    P = st.P
    r = st.r
    ns, n = P.shape
    dx = ph.dx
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
            v += (1.0 - r[s, i]) * ws.hT[s, i]
        w = ph.weights[s]
        cav += w * c / (n - 2)
        wsum += w
        vol += w * v * dx
        args = (ws.hc[s], ws.kf0[s], dx, U, ph.p_cav, ph.ln_eta0, ph.Z, tf)
        q_top += w * strip_flux(P[s], r[s], *args, 0)
        q_bot += w * strip_flux(P[s], r[s], *args, n - 2)
    return cav / wsum, q_top, q_bot, vol


# output columns of run_steps
N_OUT = 20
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
    C_FV_LINER,
    C_FP_AXIAL,
    C_DEFORM_MIN,
    C_DEFORM_MAX,
) = range(20)


@jit
def init_state(
    h_init: float, P0: float, PN: float, deform: np.ndarray, ph: Physics, st: State
) -> None:
    """A steady-looking start: linear pressure between the edges, full film at h_init."""
    ns, n = st.P.shape
    for s in range(ns):
        for i in range(n):
            st.P[s, i] = P0 + (PN - P0) * i / (n - 1)
            st.r[s, i] = 0.0
            st.m_old[s, i] = average_gap(h_init + ph.profile[i] + deform[s, i], ph.sigma)


@jit
def run_steps(
    k0: int,
    k1: int,
    record: bool,
    deform: np.ndarray,
    sched: Schedule,
    ph: Physics,
    tol: Tolerances,
    st: State,
    ws: Workspace,
    field_idx: np.ndarray,
    out: np.ndarray,
    status_out: np.ndarray,
    fields: np.ndarray,
) -> None:
    """March steps k0 … k1−1 of the cycle, carrying the state ``st`` in place.

    ``deform`` is the liner deformation under the ring (m) for these steps, shape
    (k1 − k0, strips, nodes), or (1, strips, nodes) for a film that does not change with time.
    With ``record`` the per-step results go to ``out`` (columns C_*), ``status_out`` and, at the
    steps listed in ``field_idx``, ``fields`` (field, quantity [p, h, fill, p_asperity], strip,
    node). Warm start: linear extrapolation of ln h_min, limited to ±0.2.
    """
    ns, n = st.P.shape
    nd = deform.shape[0]
    dt_inv = 1.0 / sched.dt
    nf = field_idx.size
    u_hist = st.u_hist
    for k in range(k0, k1):
        d_k = deform[0] if nd == 1 else deform[k - k0]
        u_prev = u_hist[0]
        guess = 2.0 * u_prev - u_hist[1]
        if guess > u_prev + 0.2:
            guess = u_prev + 0.2
        elif guess < u_prev - 0.2:
            guess = u_prev - 0.2
        tf = sched.tf[k]
        hm, status, ne, nn, res = step(
            math.exp(guess),
            d_k,
            st,
            ws,
            ph,
            tol,
            sched.U[k],
            dt_inv,
            sched.P0[k],
            sched.PN[k],
            sched.load[k],
            tf,
        )
        u_hist[1] = u_prev
        u_hist[0] = math.log(hm)
        if record:
            wh, wa = loads(st.P, ws.pa, ph)
            fv_ring, fv_liner, fp, fa = friction(st, ws, ph, sched.vp[k], tf)
            cav, qt, qb, vol = diagnostics(st, ws, ph, sched.U[k], tf)
            out[k, C_HMIN] = hm
            out[k, C_WH] = wh
            out[k, C_WA] = wa
            out[k, C_FV] = fv_ring
            out[k, C_FV_LINER] = fv_liner
            out[k, C_FP_AXIAL] = fp
            out[k, C_FA] = fa
            out[k, C_FT] = fv_liner + fa
            out[k, C_CAV] = cav
            out[k, C_QTOP] = qt
            out[k, C_QBOT] = qb
            out[k, C_VOL] = vol
            out[k, C_NEVAL] = ne
            out[k, C_NNEWTON] = nn
            out[k, C_RES] = res
            gmin = ws.h[0, 0]
            pmax = st.P[0, 0]
            dmin = d_k[0, 0]
            dmax = d_k[0, 0]
            for s in range(ns):
                for i in range(n):
                    if ws.h[s, i] < gmin:
                        gmin = ws.h[s, i]
                    if st.P[s, i] > pmax:
                        pmax = st.P[s, i]
                    if d_k[s, i] < dmin:
                        dmin = d_k[s, i]
                    if d_k[s, i] > dmax:
                        dmax = d_k[s, i]
            out[k, C_GAPMIN] = gmin
            out[k, C_LOAD] = sched.load[k]
            out[k, C_PMAX] = pmax + ph.p_cav
            out[k, C_DEFORM_MIN] = dmin
            out[k, C_DEFORM_MAX] = dmax
            status_out[k] = status
            for f in range(nf):
                if field_idx[f] == k:
                    for s in range(ns):
                        for i in range(n):
                            fields[f, 0, s, i] = st.P[s, i] + ph.p_cav
                            fields[f, 1, s, i] = ws.h[s, i]
                            fields[f, 2, s, i] = 1.0 - st.r[s, i]
                            fields[f, 3, s, i] = ws.pa[s, i]
        # the converged film content is the next step's "old" content
        for s in range(ns):
            for i in range(n):
                st.m_old[s, i] = (1.0 - st.r[s, i]) * ws.hT[s, i]
