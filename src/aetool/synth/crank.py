"""The true crank angle θ(t): exact, cheap to evaluate, and invertible.

With the in-cycle speed ratio ``g(θ) = ω(θ)/ω̄`` (periodic, :mod:`aetool.synth.engine`) and a
mean speed ramping linearly, ``ω̄(t) = ω0 + α t``, the motion is

    dθ/dt = ω̄(t) · g(θ)   ⇔   G(θ) − G(θ0) = ω0 t + ½ α t²,   G(θ) = ∫ dθ / g(θ)

(separable: the shape is taken as independent of the slowly ramping mean speed). ``1/g`` is a
periodic cubic spline, normalised so that ``G(θ + 720) = G(θ) + 720``; then ``θ = G⁻¹(y)`` with
``G⁻¹(y) = y + Q(y)`` and ``Q`` periodic — a second periodic spline fitted to the exact pairs
(G(θ_i), θ_i). Both directions cost one spline evaluation, whatever the recording length.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

CYCLE = 720.0


class CrankMotion:
    """Crank angle as a function of time and back.

    Parameters
    ----------
    shape_theta_deg, shape_ratio : ndarray
        One cycle 0…720° of ω/ω̄ (first and last value equal).
    rpm : float
        Mean speed at t = 0, rev/min.
    ramp_rpm_per_s : float
        Linear change of the mean speed, rpm/s.
    start_deg : float
        Crank angle at t = 0, °.
    """

    def __init__(
        self,
        shape_theta_deg: NDArray,
        shape_ratio: NDArray,
        rpm: float,
        ramp_rpm_per_s: float,
        start_deg: float,
    ) -> None:
        th = np.asarray(shape_theta_deg, dtype=float)
        inv = 1.0 / np.asarray(shape_ratio, dtype=float)
        inv[-1] = inv[0]
        h = CubicSpline(th, inv, bc_type="periodic")
        big_g = h.antiderivative()
        scale = CYCLE / float(big_g(CYCLE))  # exact normalisation of the spline itself
        self._g_pp = CubicSpline(th, inv * scale, bc_type="periodic").antiderivative()
        y = self._g_pp(th)
        y[0], y[-1] = 0.0, CYCLE
        q = th - y
        q[-1] = q[0]
        self._q = CubicSpline(y, q, bc_type="periodic")
        self._dq = self._q.derivative()
        self.omega0 = 6.0 * rpm  # deg/s
        self.alpha = 6.0 * ramp_rpm_per_s  # deg/s²
        self.start_deg = float(start_deg)
        self._y0 = self._big_g(self.start_deg)

    def _big_g(self, theta: NDArray | float) -> NDArray:
        theta = np.asarray(theta, dtype=float)
        k = np.floor(theta / CYCLE)
        return k * CYCLE + self._g_pp(theta - k * CYCLE)

    def _big_g_inv(self, y: NDArray) -> NDArray:
        return y + self._q(np.mod(y, CYCLE))

    def angle_deg(self, t_s: ArrayLike) -> NDArray:
        """Unwrapped crank angle θ(t) in degrees (0 = gas-exchange TDC of cycle 0).

        Parameters
        ----------
        t_s : array_like
            Times after the start of the motion, s.

        Returns
        -------
        ndarray
            Unwrapped crank angle, deg.
        """
        t = np.asarray(t_s, dtype=float)
        return self._big_g_inv(self._y0 + self.omega0 * t + 0.5 * self.alpha * t * t)

    def speed_deg_s(self, t_s: ArrayLike) -> NDArray:
        """Crank speed dθ/dt in °/s.

        Parameters
        ----------
        t_s : array_like
            Times at which dθ/dt is evaluated, s.

        Returns
        -------
        ndarray
            Crank speed, deg/s.
        """
        t = np.asarray(t_s, dtype=float)
        y = self._y0 + self.omega0 * t + 0.5 * self.alpha * t * t
        return (1.0 + self._dq(np.mod(y, CYCLE))) * (self.omega0 + self.alpha * t)

    def time_s(self, theta_deg: ArrayLike) -> NDArray:
        """Time in s at which the crank reaches ``theta_deg`` (exact inverse of
        :meth:`angle_deg`); NaN for angles a run-down never reaches.

        Parameters
        ----------
        theta_deg : array_like
            Unwrapped crank angles, deg.

        Returns
        -------
        ndarray
            Times, s (NaN where never reached).
        """
        x = self._big_g(np.asarray(theta_deg, dtype=float)) - self._y0
        disc = self.omega0**2 + 2.0 * self.alpha * x
        with np.errstate(invalid="ignore"):
            # the stable root of ½αt² + ω0 t − x = 0 (no cancellation when α → 0)
            return np.where(
                disc >= 0, 2.0 * x / (self.omega0 + np.sqrt(np.maximum(disc, 0))), math.nan
            )
