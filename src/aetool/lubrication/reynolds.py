"""Solve the average Reynolds equation for a given film (no force balance).

This is the solver's inner problem on its own, for analytic benchmarks and notebooks: the same
compiled kernels as :func:`aetool.lubrication.simulate.simulate`, with the film, speed and
edge pressures given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.errors import ConvergenceError
from aetool.lubrication import _kernels as K
from aetool.lubrication.contact import f52_table


@dataclass(frozen=True)
class FilmSolution:
    """Pressure (gauge, Pa), fill fraction, average gap (m) and boundary flows of one solve.

    ``flow_top`` / ``flow_bottom`` are volume flows per unit circumference (m²/s, + along x)
    across the first and last faces of the solved domain; ``content`` is the oil volume per unit
    circumference (m²) in the interior control volumes (``(1 − r) hT dx`` summed).
    """

    x: NDArray
    p: NDArray
    fill: NDArray
    hT: NDArray
    flow_top: float
    flow_bottom: float
    content: float
    iterations: int
    cavitation: str = "jfo"
    p_cav: float = 0.0

    @property
    def load(self) -> float:
        """∫ p dx in N/m (trapezoid)."""
        dx = self.x[1] - self.x[0]
        return float(dx * (self.p.sum() - 0.5 * (self.p[0] + self.p[-1])))

    def rupture_x(self, threshold: float = 1e-6) -> float:
        """First x downstream of the pressure peak where the film is cavitated.

        JFO: the first node with a void fraction above ``threshold``; Reynolds: the first node
        at the cavitation pressure; the point itself is extrapolated from the full-film side.

        Parameters
        ----------
        threshold : float
            JFO: void fraction 1 − fill [−] above which a node is cavitated; Reynolds:
            pressure above p_cav, relative to the peak pressure [−], below which it is.

        Returns
        -------
        float
            Rupture position [m from the face's top edge], NaN if the film does not rupture.
        """
        i0 = int(np.argmax(self.p))
        if self.cavitation == "jfo":
            cav = (1.0 - self.fill[i0:]) > threshold
        else:
            cav = (self.p[i0:] - self.p_cav) <= threshold * max(float(self.p.max()), 1.0)
        idx = np.nonzero(cav[:-1])[0]  # the last node is the (flooded) edge
        if idx.size == 0:
            return float("nan")
        j = i0 + int(idx[0])
        # p = dp/dx = 0 at rupture, so p ~ (x_c − x)² just upstream: extrapolate sqrt(p) linearly
        # from the last two full-film nodes to zero
        if j - 2 >= i0:
            a = math.sqrt(max(self.p[j - 2] - self.p_cav, 0.0))
            b = math.sqrt(max(self.p[j - 1] - self.p_cav, 0.0))
            if a > b > 0.0:
                xc = self.x[j - 1] + b * (self.x[j - 1] - self.x[j - 2]) / (a - b)
                return float(min(xc, 2 * self.x[j] - self.x[j - 1]))
        return float(0.5 * (self.x[j - 1] + self.x[j]))


def solve_film(
    x: ArrayLike,
    h: ArrayLike,
    U: float,
    eta: float,
    *,
    p_top: float = 0.0,
    p_bottom: float = 0.0,
    p_cav: float = 0.0,
    sigma: float = 1e-12,
    vr: float = 0.0,
    dt: float | None = None,
    content_old: ArrayLike | None = None,
    cavitation: str = "jfo",
    ln_eta_args: tuple[float, float] | None = None,
    tol: float = 1e-12,
    max_iter: int = 500,
) -> FilmSolution:
    """Film pressure for a given gap.

    Parameters
    ----------
    x : array_like
        Uniform nodes across the face, m.
    h : array_like
        Nominal gap at the nodes, m.
    U : float
        Liner velocity in the ring frame along +x, m/s (the sliding speed; Couette flux U h/2).
    eta : float
        Viscosity, Pa·s (constant unless ``ln_eta_args = (Z, tf)`` switches Roelands on).
    p_top : float
        Pressure at the top edge (x = 0) [Pa gauge].
    p_bottom : float
        Pressure at the bottom edge (x = B) [Pa gauge].
    p_cav : float
        Cavitation pressure [Pa gauge].
    sigma : float
        Composite roughness [m]; the default makes the surfaces smooth (flow factors 1).
    vr : float
        Roughness variance ratio Vr [−] of the shear-flow factor (0: no shear-flow term).
    dt : float, optional
        Time step [s]; with ``content_old`` the squeeze term is included, without it the
        problem is steady.
    content_old : array_like, optional
        Film content ``(1 − r) hT`` per node at the previous step [m].
    cavitation : {"jfo", "reynolds"}
        Mass-conserving JFO (Elrod–Adams) or the Reynolds (Swift–Stieber) condition.
    ln_eta_args : (float, float), optional
        ``(Z, tf)``: Roelands pressure index [−] and temperature factor [−], switching the
        pressure-dependent viscosity on; default constant ``eta``.
    tol : float
        Convergence tolerance of the FB-Newton iteration (relative residual) [−].
    max_iter : int
        Largest number of Newton iterations.

    Returns
    -------
    FilmSolution
        Pressure [Pa gauge], fill fraction [−] and average gap hT [m] per node, the edge flows
        [m²/s] and content [m²] per unit circumference, and the iteration count.
    """
    x = np.ascontiguousarray(x, dtype=float)
    h2 = np.ascontiguousarray(np.atleast_2d(np.asarray(h, dtype=float)))
    n = x.size
    dx = float(x[1] - x[0])
    x0, tdx, lnf, dlnf = f52_table()
    if ln_eta_args is None:
        Z, tf, ln_eta0 = 0.0, 1.0, math.log(eta)
    else:
        Z, tf = ln_eta_args
        ln_eta0 = math.log(eta)
    ph = K.Physics(
        dx=dx,
        p_cav=float(p_cav),
        sigma=float(sigma),
        vr=float(vr),
        gt_k=0.0,
        tab_x0=float(x0),
        tab_dx=float(tdx),
        tab_lnf=lnf,
        tab_dlnf=dlnf,
        use_fit=False,
        ln_eta0=float(ln_eta0),
        Z=float(Z),
        jfo=cavitation == "jfo",
        mu_f=0.0,
        profile=np.zeros(n),
        dprofile=np.zeros(n),
        weights=np.ones(h2.shape[0]),
        coupled=False,
        dy=1.0,
        local_stress=False,
        sf_H0=0.0,
        sf_dH=1.0,
        sf_table=np.zeros((2, 3)),
        parallel=False,
    )
    tol_k = K.Tolerances(
        tol_p=float(tol),
        max_newton=int(max_iter),
        tol_h=0.0,
        tol_f=0.0,
        max_balance=2,
        h_lo=1e-12,
        h_hi=1.0,
        tol_coupling=0.0,
        max_coupling=1,
    )
    ws = K.workspace(h2.shape[0], n)
    ws.h[:] = h2
    K.node_properties(h2, ph, ws)
    P0 = max(p_top, p_cav) - p_cav
    PN = max(p_bottom, p_cav) - p_cav
    P = np.linspace(P0, PN, n)[None, :].copy()
    r = np.zeros_like(P)
    if dt is None or content_old is None:
        dt_inv = 0.0
        m_old = np.zeros_like(P)
    else:
        dt_inv = 1.0 / dt
        m_old = np.ascontiguousarray(np.atleast_2d(np.asarray(content_old, dtype=float)))
    state = K.State(P, r, m_old, np.zeros(3))
    ok, it = K.solve_film(state, ws, ph, tol_k, float(U), dt_inv, float(P0), float(PN), float(tf))
    if not ok:
        raise ConvergenceError(f"film pressure did not converge in {it} FB-Newton iterations")
    _, qt, qb, vol = K.diagnostics(state, ws, ph, float(U), float(tf))
    hT = ws.hT
    return FilmSolution(x, P[0] + p_cav, 1.0 - r[0], hT[0], qt, qb, vol, it, cavitation, p_cav)
