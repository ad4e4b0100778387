"""In-cylinder pressure over one four-stroke cycle: a measured trace or a single-zone model.

Both sources give **absolute** pressure in Pa as a periodic function of crank angle (degrees,
combustion TDC at 360°). The ring model uses gauge pressure ``p − ambient``.

Built-in model
--------------
A closed-cycle single-zone model between inlet-valve closing (IVC) and exhaust-valve opening
(EVO)::

    dp/dθ = −κ p/V dV/dθ + (κ − 1)/V dQ/dθ,   κ = n_c + (n_e − n_c) x_b(θ)

with polytropic indices n_c (compression) and n_e (expansion) blended by the Wiebe burned
fraction ``x_b = 1 − exp(−a ((θ − θ_soc)/Δθ)^(m+1))``. Combustion starts one ignition delay
(ms, converted with the engine speed) after the start of injection, 14° BTDC for the QCH1125
(Li et al. 2017, Table 2). Outside the closed cycle the model uses simple gas-exchange plateaus
(blow-down to the exhaust pressure, exhaust stroke, intake stroke) joined by cosine blends so
that the trace is continuous.

Calibration: the total heat release Q is solved for (Brent) so that the peak pressure equals the
case file's ``peak_bar``. The targets in ``simulations/`` follow from the operating point: the
bench engine has V_d = 1.41 L (125 × 115 mm), so 40 Nm is a BMEP of ≈ 3.6 bar (about 68 % of
the 58.5 Nm rated torque, 14.7 kW at 2400 rpm) and 10 Nm ≈ 0.9 bar. A naturally aspirated DI
diesel with CR 18 motors to ≈ 45–50 bar; light load adds ≈ 10–20 bar and part load ≈ 30–40
bar (Heywood, *Internal Combustion Engine Fundamentals*, 1988, ch. 10 pressure traces), hence
≈ 60–65 bar at 10 Nm and ≈ 80–86 bar at 40 Nm, within the typical ranges (``docs/model.md``, section 14)
(55–75 and 75–95 bar).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.engine.kinematics import displacement
from aetool.errors import InputError

CYCLE_DEG = 720.0


@dataclass(frozen=True)
class CylinderPressure:
    """Absolute cylinder pressure as a periodic function of crank angle.

    Parameters
    ----------
    crank_deg : ndarray
        Strictly increasing crank angles covering one cycle, first value in [0, step).
    p_Pa : ndarray
        Absolute pressure at those angles, Pa.
    ambient_Pa : float
        Crankcase / ambient pressure used as the gauge reference, Pa.
    source : str
        ``"trace"`` or ``"model"`` (stored in RUN.h5).
    """

    crank_deg: NDArray
    p_Pa: NDArray
    ambient_Pa: float = 101325.0
    source: str = "trace"

    def __call__(self, crank_deg: ArrayLike) -> NDArray:
        """Absolute pressure in Pa at ``crank_deg`` (any real angles, wrapped to one cycle)."""
        return np.interp(
            np.mod(np.asarray(crank_deg, dtype=float), CYCLE_DEG),
            self.crank_deg,
            self.p_Pa,
            period=CYCLE_DEG,
        )

    def gauge(self, crank_deg: ArrayLike) -> NDArray:
        """Gauge pressure ``p − ambient`` at given crank angles.

        Parameters
        ----------
        crank_deg : float or array_like
            Crank angle(s) [°], any real values (wrapped to the 720° cycle).

        Returns
        -------
        ndarray
            Pressure above ``ambient_Pa`` [Pa], shape of ``crank_deg``; negative during
            intake when the cylinder is below ambient.
        """
        return self(crank_deg) - self.ambient_Pa

    @property
    def peak_Pa(self) -> float:
        """Highest absolute pressure of the trace [Pa] (at its samples, not interpolated)."""
        return float(np.max(self.p_Pa))

    @property
    def peak_deg(self) -> float:
        """Crank angle of the highest sample [°] (0–720; a few degrees after 360 when firing)."""
        return float(self.crank_deg[int(np.argmax(self.p_Pa))])


def from_trace(
    crank_deg: ArrayLike, p_Pa: ArrayLike, ambient_Pa: float = 101325.0, name: str = "pressure"
) -> CylinderPressure:
    """A measured pressure trace over exactly one full cycle, interpolated periodically.

    Parameters
    ----------
    crank_deg : array_like
        Crank angles in degrees, strictly increasing, covering 0–720° (the 720° end point may be
        included; it must then repeat the 0° value).
    p_Pa : array_like
        Absolute pressure in Pa, finite and > 0.
    ambient_Pa : float
        Gauge reference in Pa.
    name : str
        What to call the trace in error messages (file name or key).

    Returns
    -------
    CylinderPressure
        The trace (without a repeated 720° end point), ``source="trace"``.

    Raises
    ------
    InputError
        If the trace is not one full cycle, not increasing, or holds non-physical pressures.
    """
    th = np.asarray(crank_deg, dtype=float).ravel()
    p = np.asarray(p_Pa, dtype=float).ravel()
    if th.size != p.size or th.size < 8:
        raise InputError(
            f"{name}: crank_deg and p_Pa must be equal-length arrays of >= 8 samples "
            f"(got {th.size} and {p.size})"
        )
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(p))):
        raise InputError(f"{name}: crank_deg and p_Pa must be finite")
    d = np.diff(th)
    if np.any(d <= 0):
        raise InputError(f"{name}: crank_deg must be strictly increasing")
    step = float(np.median(d))
    span = th[-1] - th[0]
    full = abs(span - CYCLE_DEG) <= 1e-6 * CYCLE_DEG or abs(span + step - CYCLE_DEG) <= 0.5 * step
    if not full or not (-1e-9 <= th[0] < step + 1e-9):
        raise InputError(
            f"{name}: crank_deg covers {th[0]:g}–{th[-1]:g}° (step {step:g}°); expected one full "
            f"cycle 0–720° starting at 0°"
        )
    if np.any(p <= 0):
        raise InputError(f"{name}: p_Pa must be absolute pressure > 0 Pa (min {p.min():g} Pa)")
    if abs(span - CYCLE_DEG) <= 1e-6 * CYCLE_DEG:  # 720° end point repeats 0°: drop it
        th, p = th[:-1], p[:-1]
    return CylinderPressure(th, p, float(ambient_Pa), "trace")


def _blend(w: NDArray) -> NDArray:
    """Smooth 0→1 step on w in [0, 1] (half cosine)."""
    w = np.clip(w, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * w)


@dataclass(frozen=True)
class SingleZoneModel:
    """Parameters of the built-in single-zone pressure model (SI units, angles in degrees).

    Attributes
    ----------
    bore_m, stroke_m, conrod_m : float
        Engine geometry, m.
    compression_ratio : float
        Geometric compression ratio, −.
    rpm : float
        Engine speed, rev/min (converts the ignition delay to crank degrees).
    peak_Pa : float
        Target peak absolute pressure, Pa (the heat release is calibrated to meet it).
    intake_Pa, exhaust_Pa, ambient_Pa : float
        Intake-stroke, exhaust-stroke and ambient absolute pressures, Pa.
    soi_deg_btdc : float
        Start of injection before combustion TDC, °CA.
    ignition_delay_ms : float
        Ignition delay, ms.
    duration_deg : float
        Wiebe combustion duration, °CA.
    wiebe_a, wiebe_m : float
        Wiebe efficiency and form parameters, −.
    n_compression, n_expansion : float
        Polytropic indices, −.
    ivc_deg, evo_deg : float
        Inlet-valve closing and exhaust-valve opening, °CA in the 0–720 cycle.
    """

    bore_m: float
    stroke_m: float
    conrod_m: float
    compression_ratio: float
    rpm: float
    peak_Pa: float
    intake_Pa: float = 1.0e5
    exhaust_Pa: float = 1.1e5
    ambient_Pa: float = 101325.0
    soi_deg_btdc: float = 14.0
    ignition_delay_ms: float = 0.8
    duration_deg: float = 45.0
    wiebe_a: float = 5.0
    wiebe_m: float = 0.5
    n_compression: float = 1.35
    n_expansion: float = 1.30
    ivc_deg: float = 215.0
    evo_deg: float = 495.0

    @property
    def soc_deg(self) -> float:
        """Start of combustion, °CA (SOI plus the ignition delay at this speed)."""
        return 360.0 - self.soi_deg_btdc + self.ignition_delay_ms * 1e-3 * 6.0 * self.rpm

    def volume(self, crank_deg: ArrayLike) -> NDArray:
        """Cylinder volume at given crank angles (clearance plus swept volume).

        Parameters
        ----------
        crank_deg : float or array_like
            Crank angle(s) [°] (0–720, combustion TDC at 360).

        Returns
        -------
        ndarray
            Volume [m³], shape of ``crank_deg``: ``V_d/(ε − 1)`` at TDC, ``ε V_d/(ε − 1)`` at
            BDC.
        """
        area = np.pi * self.bore_m**2 / 4.0
        vd = area * self.stroke_m
        vc = vd / (self.compression_ratio - 1.0)
        return vc + area * displacement(crank_deg, self.stroke_m / 2.0, self.conrod_m)

    def _closed_cycle(self, q_J: float, th: NDArray) -> NDArray:
        """RK4 integration of the single-zone equation on the grid ``th`` (IVC→EVO), Pa.

        Plain ``math`` floats: a few thousand scalar steps, faster than numpy scalars.
        """
        soc, dur = self.soc_deg, self.duration_deg
        a, m1 = self.wiebe_a, self.wiebe_m + 1.0
        nc, ne = self.n_compression, self.n_expansion
        area = math.pi * self.bore_m**2 / 4.0
        r, lam = self.stroke_m / 2.0, self.stroke_m / 2.0 / self.conrod_m
        vc = area * self.stroke_m / (self.compression_ratio - 1.0)
        d2r = math.pi / 180.0

        def rhs(t: float, p: float) -> float:
            s = t * d2r
            sn = math.sin(s)
            root = math.sqrt(1.0 - (lam * sn) ** 2)
            vol = vc + area * (r * (1.0 - math.cos(s)) + r / lam * (1.0 - root))
            dv = area * r * d2r * (sn + lam * math.sin(2.0 * s) / (2.0 * root))
            if t <= soc:
                xb, dq = 0.0, 0.0
            else:
                y = min((t - soc) / dur, 1.0)
                e = math.exp(-a * y**m1)
                xb = 1.0 - e
                dq = q_J * a * m1 / dur * y ** (m1 - 1.0) * e if y < 1.0 else 0.0
            k = nc + (ne - nc) * xb
            return -k * p / vol * dv + (k - 1.0) / vol * dq

        out = np.empty(th.size)
        p = self.intake_Pa
        out[0] = p
        t = float(th[0])
        for i in range(th.size - 1):
            h = float(th[i + 1]) - t
            k1 = rhs(t, p)
            k2 = rhs(t + h / 2, p + h / 2 * k1)
            k3 = rhs(t + h / 2, p + h / 2 * k2)
            k4 = rhs(t + h, p + h * k3)
            p += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t = float(th[i + 1])
            out[i + 1] = p
        return out

    def trace(self, q_J: float, step_deg: float = 0.1) -> CylinderPressure:
        """The full-cycle pressure for a given total heat release.

        The closed cycle (IVC → EVO) is integrated with a Wiebe heat release; blow-down, the
        exhaust stroke and the intake stroke are smooth blends between the set pressures.

        Parameters
        ----------
        q_J : float
            Total heat released into the gas by combustion [J]; 0 gives the motored trace.
        step_deg : float
            Crank-angle step of the trace [°]; must divide 720.

        Returns
        -------
        CylinderPressure
            Absolute pressure over 0–720° (``source="model"``, gauge reference ``ambient_Pa``).
        """
        th = np.arange(0.0, CYCLE_DEG, step_deg)
        closed = (th >= self.ivc_deg) & (th <= self.evo_deg)
        p = np.empty_like(th)
        p[closed] = self._closed_cycle(q_J, th[closed])
        p_evo = p[closed][-1]
        # gas exchange: blow-down from EVO to 20° after BDC, exhaust stroke, then a blend from
        # exhaust to intake pressure across gas-exchange TDC (valve overlap, 690–30°)
        bd_end = 560.0
        m = (th > self.evo_deg) & (th < bd_end)
        p[m] = self.exhaust_Pa + (p_evo - self.exhaust_Pa) * (
            1.0 - _blend((th[m] - self.evo_deg) / (bd_end - self.evo_deg))
        )
        m = th >= bd_end
        p[m] = self.exhaust_Pa + (self.intake_Pa - self.exhaust_Pa) * _blend((th[m] - 690.0) / 60.0)
        m = th < self.ivc_deg
        p[m] = self.exhaust_Pa + (self.intake_Pa - self.exhaust_Pa) * _blend((th[m] + 30.0) / 60.0)
        return CylinderPressure(th, p, self.ambient_Pa, "model")

    def calibrated(self) -> tuple[CylinderPressure, float]:
        """The trace whose peak equals ``peak_Pa``, and the heat release that gives it.

        Returns
        -------
        trace : CylinderPressure
            The calibrated full-cycle trace (``source="model"``).
        q_J : float
            Heat release [J] found by root search so that the trace peaks at ``peak_Pa``.

        Raises
        ------
        InputError
            If the target is below the motored peak or above what 20 kJ of heat can give.
        """
        motored = self.trace(0.0).peak_Pa
        if self.peak_Pa <= motored * 1.001:
            raise InputError(
                f"pressure.peak_bar = {self.peak_Pa / 1e5:g} bar is below the motored peak "
                f"{motored / 1e5:.1f} bar; expected a value above it"
            )
        lo, hi = 0.0, 2e4
        g_lo, g_hi = motored - self.peak_Pa, self.trace(hi).peak_Pa - self.peak_Pa
        if g_hi < 0:
            raise InputError(f"pressure.peak_bar = {self.peak_Pa / 1e5:g} bar is out of reach")
        # Illinois regula falsi (the peak rises smoothly and monotonically with Q); scipy's
        # brentq would cost its import at every start of the command line
        q = lo
        side = 0
        for _ in range(100):
            q = hi - g_hi * (hi - lo) / (g_hi - g_lo)
            g = self.trace(q).peak_Pa - self.peak_Pa
            if abs(g) <= 1e-7 * self.peak_Pa or hi - lo < 1e-6:
                break
            if (g > 0) == (g_hi > 0):
                hi, g_hi = q, g
                if side == 1:
                    g_lo *= 0.5
                side = 1
            else:
                lo, g_lo = q, g
                if side == -1:
                    g_hi *= 0.5
                side = -1
        return self.trace(q), float(q)
