"""Combustion analysis of a measured cylinder pressure: pegging, IMEP, heat release, CA50, TDC.

Crank angle in degrees, 0–720 per cycle with combustion TDC at 360°; pressure in Pa inside.

- **Pegging** (a piezo sensor gives pressure up to an unknown offset): ``"intake"`` sets the
  mean pressure around intake BDC (180° ± 5°) to the intake pressure; ``"polytropic"`` fits
  ``(p + Δ) V^n = C`` on the compression stroke (250–320°, after inlet-valve closing and
  before combustion) by linear least squares in ``(C, Δ)``.
- **IMEP**: ``W/V_d`` with ``W = ∫ p dV`` (trapezoid in V); gross over compression and
  expansion (180–540°), net over the whole cycle.
- **Apparent heat release** (single zone, the same model as
  :class:`aetool.engine.pressure.SingleZoneModel` inverted):
  ``dQ/dθ = γ/(γ−1) p dV/dθ + 1/(γ−1) V dp/dθ`` with a constant γ or γ(T) from Brunt's
  correlation ``γ = 1.338 − 6.0e−5 T + 1.0e−8 T²`` (T of the trapped mass from the ideal-gas
  law, 330 K at inlet-valve closing) — which one is stated in the result. CA10/50/90 are the
  angles where the cumulative heat release, normalised between its minimum before and its
  maximum after the peak, reaches 10/50/90 %.
- **TDC from pressure**: the compression stroke of a single-zone cylinder is a straight line
  in log p – log V only when V(θ) is taken about the right TDC; the shift that straightens it
  (300–350°, before combustion) is the TDC error, and on motored cycles the peak pressure
  corrected by the thermodynamic loss angle is a second estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.config import OMIT, Key, Table, check_keys
from aetool.engine.kinematics import displacement
from aetool.errors import InputError

#: pressure units understood, factor to Pa
PRESSURE_UNITS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "bar": 1e5, "mbar": 1e2, "psi": 6894.757293168}
#: a peak pressure outside this window after TDC (°) on fired cycles points at a wrong TDC
PLAUSIBLE_PEAK_DEG = (-3.0, 25.0)


def _geometry_keys() -> tuple[Key, ...]:
    """The case file's ``[engine]`` geometry keys, filling this module's ``*_m`` fields;
    left-out keys keep the QCH1125 defaults."""
    from aetool.lubrication.case import ENGINE_GEOMETRY_KEYS

    return tuple(
        replace(k, attr=f"{k.field}_m" if k.label == "mm" else k.field, default=OMIT)
        for k in ENGINE_GEOMETRY_KEYS
        if k.name != "rpm"
    )


@dataclass(frozen=True)
class EngineGeometry:
    """Cylinder geometry (SI). Defaults: the QCH1125 bench engine (125 × 115 mm, l = 190 mm, ε = 18)."""

    bore_m: float = 0.125
    stroke_m: float = 0.115
    conrod_m: float = 0.190
    compression_ratio: float = 18.0

    def __post_init__(self) -> None:
        # the same keys, ranges and messages as the [engine] table of case files and channel maps
        check_keys(self, "engine", _geometry_keys())
        if not self.conrod_m > self.stroke_m / 2:
            raise InputError(
                f"[engine] conrod_mm = {self.conrod_m * 1e3:g}: expected > the crank radius "
                f"{self.stroke_m / 2 * 1e3:g} mm"
            )

    @classmethod
    def from_table(cls, table: Mapping[str, Any] | None) -> EngineGeometry:
        """The geometry of an ``[engine]`` table; missing keys keep the QCH1125 values.

        Parameters
        ----------
        table : mapping or None
            ``bore_mm``, ``stroke_mm``, ``conrod_mm`` [mm] and ``compression_ratio`` [−],
            checked as in a case file; other keys are ignored. None gives the defaults.

        Returns
        -------
        EngineGeometry
            Lengths converted to m, checked (> 0, con-rod longer than the crank radius).
        """
        # read with the shared loader; the table's other keys (rpm, torque, ...) are not ours
        return cls(**Table(dict(table or {}), "engine").read(_geometry_keys()))

    @property
    def displacement_m3(self) -> float:
        """Swept volume V_d = π/4 · bore² · stroke [m³] of the cylinder."""
        return math.pi * self.bore_m**2 / 4.0 * self.stroke_m

    @property
    def clearance_m3(self) -> float:
        """Clearance volume V_c = V_d/(ε − 1) [m³], the cylinder volume at TDC."""
        return self.displacement_m3 / (self.compression_ratio - 1.0)

    def volume_m3(self, crank_deg: ArrayLike) -> NDArray:
        """Cylinder volume at given crank angles.

        Parameters
        ----------
        crank_deg : float or array_like
            Crank angle(s) [°]; TDC at 0 and 360 (and 720).

        Returns
        -------
        ndarray
            V_c plus the swept part [m³], shape of ``crank_deg``.
        """
        area = math.pi * self.bore_m**2 / 4.0
        return self.clearance_m3 + area * displacement(
            crank_deg, self.stroke_m / 2.0, self.conrod_m
        )


def to_pascal(values: ArrayLike, unit: str, name: str = "pressure") -> NDArray:
    """Pressure values in Pa from a channel unit (bar, Pa, kPa, MPa, psi).

    Parameters
    ----------
    values : array_like
        Pressure samples in ``unit``.
    unit : str
        The channel's unit, case-insensitive: ``bar``, ``Pa``, ``kPa``, ``MPa`` or ``psi``.
    name : str
        Channel name, for the error message.

    Returns
    -------
    ndarray
        The values in Pa (float64), shape of ``values``.

    Raises
    ------
    InputError
        For a voltage or an unknown unit, naming the channel and the setting that converts it.
    """
    u = (unit or "").strip().lower()
    if u not in PRESSURE_UNITS:
        hint = (
            f'give [channels.{name}] scale (bar per V, from the sensor\'s calibration) and unit = "bar"'
            if u in ("v", "mv")
            else "expected bar, Pa, kPa, MPa or psi"
        )
        raise InputError(f"pressure channel {name!r}: unit {unit!r} is not a pressure; {hint}")
    return np.asarray(values, dtype=float) * PRESSURE_UNITS[u]


# ---------------------------------------------------------------------- settings


@dataclass(frozen=True)
class CombustionSettings:
    """How a pressure trace is analysed.

    Attributes
    ----------
    peg : str
        ``"intake"`` (mean at intake BDC 180 ± 5° = ``intake_Pa``), ``"polytropic"`` (fit of
        ``(p + Δ)V^n`` on 250–320°) or ``"none"`` (the sensor is absolute).
    intake_Pa : float
        Intake pressure for ``"intake"`` pegging, Pa.
    polytropic_n : float
        Compression polytropic index for ``"polytropic"`` pegging, −.
    gamma : str
        ``"constant"`` or ``"temperature"`` (Brunt's γ(T)).
    gamma_value : float
        γ for ``"constant"``, −; default 1.32, between the compression (≈ 1.35) and the
        burned-gas expansion (≈ 1.30) polytropes of a diesel (Heywood 1988, §10.4).
    T_ivc_K : float
        Charge temperature at inlet-valve closing (γ(T) only), K.
    ivc_deg : float
        Inlet-valve closing, ° (start of the closed cycle for γ(T)).
    heat_window_deg : tuple
        Crank-angle window of the heat-release integration, °.
    """

    peg: str = "intake"
    intake_Pa: float = 1.0e5
    polytropic_n: float = 1.35
    gamma: str = "constant"
    gamma_value: float = 1.32
    T_ivc_K: float = 330.0
    ivc_deg: float = 215.0
    heat_window_deg: tuple[float, float] = (320.0, 480.0)

    def __post_init__(self) -> None:
        if self.peg not in ("intake", "polytropic", "none"):
            raise InputError(
                f"combustion peg = {self.peg!r}: expected 'intake', 'polytropic' or 'none'"
            )
        if self.gamma not in ("constant", "temperature"):
            raise InputError(
                f"combustion gamma = {self.gamma!r}: expected 'constant' or 'temperature'"
            )
        if not 1.0 < self.gamma_value < 1.7:
            raise InputError(f"combustion gamma_value = {self.gamma_value!r}: expected 1 < γ < 1.7")
        if not 1.0 < self.polytropic_n < 1.7:
            raise InputError(
                f"combustion polytropic_n = {self.polytropic_n!r}: expected 1 < n < 1.7"
            )
        lo, hi = self.heat_window_deg
        if not 180.0 <= lo < 360.0 < hi <= 540.0:
            raise InputError(
                f"combustion heat_window_deg = {self.heat_window_deg!r}: expected [lo, hi] "
                "around 360° within 180–540°"
            )


# ---------------------------------------------------------------------- single cycle


def peg(
    crank_deg: NDArray,
    p_Pa: NDArray,
    geometry: EngineGeometry,
    settings: CombustionSettings,
    name: str = "pressure",
) -> tuple[NDArray, float]:
    """Pressure pegged to absolute, by the method of ``settings.peg``.

    A piezoelectric sensor measures pressure changes only; pegging adds the constant offset
    that puts the trace on absolute pressure: the intake-BDC mean set to ``intake_Pa``, or a
    least-squares polytrope ``p + Δ = C V^−n`` fitted over 250–320°.

    Parameters
    ----------
    crank_deg : ndarray
        Crank angle of each sample [°] (0–720, combustion TDC at 360).
    p_Pa : ndarray
        Pressure samples [Pa], relative or absolute.
    geometry : EngineGeometry
        Cylinder geometry (volumes for the polytropic fit).
    settings : CombustionSettings
        ``peg`` method and its parameters.
    name : str
        Channel name, for error messages.

    Returns
    -------
    p_Pa : ndarray
        The pegged absolute pressure [Pa].
    offset_Pa : float
        The offset added [Pa] (0 for ``peg="none"``).
    """
    th = np.mod(np.asarray(crank_deg, dtype=float), 720.0)
    p = np.asarray(p_Pa, dtype=float)
    if settings.peg == "none":
        return p, 0.0
    if settings.peg == "intake":
        near = np.abs(th - 180.0) <= 5.0
        if near.sum() < 2:
            raise InputError(
                f"pressure channel {name!r}: no samples at intake BDC (175–185°) to peg to"
            )
        offset = settings.intake_Pa - float(np.nanmean(p[near]))
        return p + offset, offset
    win = (th >= 250.0) & (th <= 320.0) & np.isfinite(p)
    if win.sum() < 8:
        raise InputError(
            f"pressure channel {name!r}: fewer than 8 samples in 250–320° for polytropic pegging"
        )
    vn = geometry.volume_m3(th[win]) ** (-settings.polytropic_n)
    # p = C V^−n − Δ: linear least squares in (C, Δ)
    a = np.column_stack([vn, -np.ones(vn.size)])
    (_, delta), *_ = np.linalg.lstsq(a, p[win], rcond=None)
    return p + float(delta), float(delta)


def _gamma(settings: CombustionSettings, p: NDArray, v: NDArray, th: NDArray) -> NDArray:
    if settings.gamma == "constant":
        return np.full(p.shape, settings.gamma_value)
    i = int(np.argmin(np.abs(th - settings.ivc_deg)))
    m_r = p[i] * v[i] / settings.T_ivc_K  # trapped mass × gas constant, J/K
    temp = p * v / m_r
    return 1.338 - 6.0e-5 * temp + 1.0e-8 * temp**2


def _crossing(x: NDArray, y: NDArray, level: float) -> float:
    above = np.flatnonzero(y >= level)
    if above.size == 0 or above[0] == 0:
        return math.nan
    j = above[0]
    return float(x[j - 1] + (level - y[j - 1]) * (x[j] - x[j - 1]) / (y[j] - y[j - 1]))


def analyse_cycle(
    crank_deg: ArrayLike,
    p_Pa: ArrayLike,
    geometry: EngineGeometry | None = None,
    settings: CombustionSettings | None = None,
    name: str = "pressure",
) -> dict[str, Any]:
    """Combustion metrics of one cycle: IMEP, peak pressure, apparent heat release, CA10/50/90.

    Parameters
    ----------
    crank_deg : array_like
        Crank-angle grid [°], 0–720 with combustion TDC at 360.
    p_Pa : array_like
        Cylinder pressure on that grid [Pa] (pegged here according to ``settings``).
    geometry : EngineGeometry, optional
        Cylinder geometry; default the QCH1125.
    settings : CombustionSettings, optional
        Pegging, γ and heat-release window; default :class:`CombustionSettings()`.
    name : str
        Channel name, for error messages.

    Returns
    -------
    dict
        ``imep_gross_Pa``, ``imep_net_Pa``, ``p_max_Pa``, ``p_max_deg``, ``ca10_deg``,
        ``ca50_deg``, ``ca90_deg``, ``heat_J`` (apparent, window total), ``peg_offset_Pa``, and
        the arrays ``crank_deg``, ``p_Pa``, ``dq_J_per_deg``, ``q_J`` (cumulative).
    """
    geom = geometry or EngineGeometry()
    cfg = settings or CombustionSettings()
    th = np.asarray(crank_deg, dtype=float)
    p = np.asarray(p_Pa, dtype=float)
    ok = np.isfinite(p)
    if ok.sum() < 16 or th.size != p.size:
        raise InputError(
            f"pressure channel {name!r}: a cycle with {int(ok.sum())} valid samples; too few to analyse"
        )
    th, p = th[ok], p[ok]
    if not (th.min() <= 185.0 and th.max() >= 535.0):
        raise InputError(
            f"pressure channel {name!r}: the cycle covers {th.min():.0f}–{th.max():.0f}°; "
            "combustion analysis needs at least 180–540°"
        )
    p, offset = peg(th, p, geom, cfg, name)
    lo_p = float(np.percentile(p, 5))
    if not p.max() > 3.0 * max(lo_p, 1.0):
        raise InputError(
            f"pressure channel {name!r}: no compression peak (maximum {p.max() / 1e5:.3g} bar, "
            f"{p.max() / max(lo_p, 1.0):.2g}× the low level); is it a cylinder pressure, in the unit declared?"
        )
    v = geom.volume_m3(th)
    gross = (th >= 180.0) & (th <= 540.0)
    w_gross = float(np.trapezoid(p[gross], v[gross]))
    w_net = float(np.trapezoid(p, v)) + 0.5 * (p[-1] + p[0]) * (v[0] - v[-1])  # closes the loop
    i_max = int(np.argmax(p))
    # parabola through the three samples around the maximum: sub-grid peak angle
    if 0 < i_max < p.size - 1:
        y0, y1, y2 = p[i_max - 1 : i_max + 2]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        p_max_deg = float(th[i_max] + frac * (th[i_max + 1] - th[i_max - 1]) / 2.0)
    else:
        p_max_deg = float(th[i_max])
    lo, hi = cfg.heat_window_deg
    win = (th >= lo) & (th <= hi)
    tw, pw, vw = th[win], p[win], v[win]
    gam = _gamma(cfg, p, v, th)[win]
    dv = np.gradient(vw, tw)
    dp = np.gradient(pw, tw)
    dq = gam / (gam - 1.0) * pw * dv + 1.0 / (gam - 1.0) * vw * dp
    q = np.concatenate([[0.0], np.cumsum(0.5 * (dq[1:] + dq[:-1]) * np.diff(tw))])
    j_max = int(np.argmax(q))
    q_min = float(np.min(q[: j_max + 1]))
    q_max = float(q[j_max])
    ca = {}
    if q_max - q_min > 0:
        j0 = int(np.argmin(q[: j_max + 1]))
        norm = (q[j0 : j_max + 1] - q_min) / (q_max - q_min)
        for frac_ in (10, 50, 90):
            ca[f"ca{frac_}_deg"] = _crossing(tw[j0 : j_max + 1], norm, frac_ / 100.0)
    else:
        ca = {"ca10_deg": math.nan, "ca50_deg": math.nan, "ca90_deg": math.nan}
    return {
        "imep_gross_Pa": w_gross / geom.displacement_m3,
        "imep_net_Pa": w_net / geom.displacement_m3,
        "p_max_Pa": float(p[i_max]),
        "p_max_deg": p_max_deg,
        **ca,
        "heat_J": q_max - q_min,
        "peg_offset_Pa": offset,
        "crank_deg": tw,
        "dq_J_per_deg": dq,
        "q_J": q,
        "p_Pa": p,
        "p_crank_deg": th,
    }


# ---------------------------------------------------------------------- many cycles

_SCALARS = (
    "imep_gross_Pa",
    "imep_net_Pa",
    "p_max_Pa",
    "p_max_deg",
    "ca10_deg",
    "ca50_deg",
    "ca90_deg",
    "heat_J",
    "peg_offset_Pa",
)


@dataclass(frozen=True)
class CombustionResult:
    """Combustion metrics per cycle (arrays over cycles) and the mean heat-release curve."""

    cycles: NDArray
    metrics: Mapping[str, NDArray]
    crank_deg: NDArray
    mean_p_Pa: NDArray
    p_crank_deg: NDArray
    mean_dq_J_per_deg: NDArray
    mean_q_J: NDArray
    settings: CombustionSettings
    geometry: EngineGeometry
    warnings: tuple[str, ...] = ()
    method: str = ""
    attrs: Mapping[str, Any] = field(default_factory=dict)

    @property
    def cov_imep(self) -> float:
        """Coefficient of variation of the net IMEP over cycles, % (NaN for one cycle)."""
        x = np.asarray(self.metrics["imep_net_Pa"])
        if x.size < 2 or np.mean(x) == 0:
            return math.nan
        return float(100.0 * np.std(x, ddof=1) / abs(np.mean(x)))

    def summary(self) -> dict[str, Any]:
        """JSON-able means over the cycles and the COV of IMEP.

        Returns
        -------
        dict
            ``cycles``, ``imep_gross_bar``, ``imep_net_bar`` [bar], ``cov_imep_percent`` [%],
            ``p_max_bar`` [bar], ``p_max_deg``, ``ca10_deg``, ``ca50_deg``, ``ca90_deg`` [°],
            ``heat_release_J`` [J], ``peg``, ``peg_offset_bar`` [bar], ``heat_release_model``
            and ``warnings``; a mean with no finite cycle is None.
        """

        def mean(key: str, scale: float = 1.0) -> float | None:
            x = np.asarray(self.metrics[key], dtype=float) * scale
            x = x[np.isfinite(x)]
            return float(np.mean(x)) if x.size else None

        return {
            "cycles": len(self.cycles),
            "imep_gross_bar": mean("imep_gross_Pa", 1e-5),
            "imep_net_bar": mean("imep_net_Pa", 1e-5),
            "cov_imep_percent": None if math.isnan(self.cov_imep) else self.cov_imep,
            "p_max_bar": mean("p_max_Pa", 1e-5),
            "p_max_deg": mean("p_max_deg"),
            "ca10_deg": mean("ca10_deg"),
            "ca50_deg": mean("ca50_deg"),
            "ca90_deg": mean("ca90_deg"),
            "heat_release_J": mean("heat_J"),
            "peg": self.settings.peg,
            "peg_offset_bar": mean("peg_offset_Pa", 1e-5),
            "heat_release_model": self.method,
            "warnings": list(self.warnings),
        }

    def to_tree(self) -> dict[str, Any]:
        """What the store keeps under ``processed/combustion``.

        Returns
        -------
        dict
            Arrays per cycle (``cycles`` and every metric, SI: Pa, °, J), the mean curves
            (``heat_crank_deg``, ``mean_dq_J_per_deg`` [J/°], ``mean_q_J`` [J],
            ``p_crank_deg``, ``mean_p_Pa`` [Pa]), ``settings``, ``geometry``, ``summary``
            (the non-None entries of :meth:`summary`) and ``warnings``.
        """
        return {
            "cycles": np.asarray(self.cycles),
            **{k: np.asarray(v, dtype=float) for k, v in self.metrics.items()},
            "heat_crank_deg": self.crank_deg,
            "mean_dq_J_per_deg": self.mean_dq_J_per_deg,
            "mean_q_J": self.mean_q_J,
            "p_crank_deg": self.p_crank_deg,
            "mean_p_Pa": self.mean_p_Pa,
            "settings": {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in asdict(self.settings).items()
            },
            "geometry": asdict(self.geometry),
            "summary": {
                k: v for k, v in self.summary().items() if v is not None and k != "warnings"
            },
            "warnings": list(self.warnings),
        }

    def plot(self) -> Any:
        """Mean pressure and apparent heat release versus crank angle.

        Returns
        -------
        matplotlib.figure.Figure
            Top: the mean cylinder pressure [bar] with its peak; bottom: the heat-release
            rate [J/°] and cumulative heat release [J] with CA10/50/90 marked.
        """
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        s = self.summary()
        ax1.plot(
            self.p_crank_deg, self.mean_p_Pa / 1e5, lw=1.0, label=f"mean of {s['cycles']} cycles"
        )
        if s["p_max_deg"] is not None:
            ax1.axvline(
                s["p_max_deg"],
                color="C3",
                lw=0.8,
                ls="--",
                label=f"p_max {s['p_max_bar']:.1f} bar at {s['p_max_deg']:.1f}°",
            )
        ax1.set_ylabel("cylinder pressure [bar]")
        ax1.set_title(
            f"IMEP net {s['imep_net_bar']:.2f} bar (COV {s['cov_imep_percent'] or 0:.1f} %), "
            f"CA50 {s['ca50_deg'] or math.nan:.1f}°"
        )
        ax1.legend(loc="upper right")
        ax1.set_xlim(300, 480)
        ax2.plot(self.crank_deg, self.mean_dq_J_per_deg, lw=1.0, label="heat-release rate [J/°]")
        ax2.set_ylabel("heat-release rate [J/°]")
        ax3 = ax2.twinx()
        ax3.plot(self.crank_deg, self.mean_q_J, color="C1", lw=1.0, label="cumulative [J]")
        ax3.set_ylabel("cumulative heat release [J]")
        for key, ls in (("ca10_deg", ":"), ("ca50_deg", "--"), ("ca90_deg", ":")):
            if s[key] is not None:
                ax2.axvline(
                    s[key], color="0.4", lw=0.8, ls=ls, label=f"{key[:4].upper()} {s[key]:.1f}°"
                )
        ax2.set_xlabel("crank angle [deg] (combustion TDC = 360°)")
        lines = ax2.get_legend_handles_labels()
        more = ax3.get_legend_handles_labels()
        ax2.legend(
            lines[0] + more[0],
            lines[1] + more[1],
            loc="center right",
            fontsize="small",
            title=self.method,
            title_fontsize="small",
        )
        if fig.get_layout_engine() is None:  # a caller's figure without a layout engine
            fig.tight_layout()
        return fig


def analyse_cycles(
    crank_deg: ArrayLike,
    p_cycles: ArrayLike,
    unit: str = "Pa",
    cycles: ArrayLike | None = None,
    geometry: EngineGeometry | None = None,
    settings: CombustionSettings | None = None,
    name: str = "pressure",
) -> CombustionResult:
    """:func:`analyse_cycle` on every row of ``p_cycles`` (cycles × angle bins, ``unit``).

    Warns (in ``warnings``) when the mean peak pressure lands outside
    ``PLAUSIBLE_PEAK_DEG`` after TDC on fired cycles (a wrong ``tdc_offset_deg``).

    Parameters
    ----------
    crank_deg : array_like
        Crank-angle grid of the bins [°], 0–720 with combustion TDC at 360.
    p_cycles : array_like
        Pressure per cycle, shape (n_cycles, n_bins) (a 1-D array is one cycle), in ``unit``.
    unit : str
        Pressure unit of ``p_cycles`` (bar, Pa, kPa, MPa, psi).
    cycles : array_like, optional
        Cycle numbers of the rows; default 0 … n_cycles − 1.
    geometry : EngineGeometry, optional
        Cylinder geometry; default the QCH1125.
    settings : CombustionSettings, optional
        Pegging, γ and heat-release window.
    name : str
        Channel name, for messages.

    Returns
    -------
    CombustionResult
        Metrics per cycle, the mean pressure and heat-release curves, and any warning.
    """
    geom = geometry or EngineGeometry()
    cfg = settings or CombustionSettings()
    th = np.asarray(crank_deg, dtype=float)
    p_all = to_pascal(np.atleast_2d(np.asarray(p_cycles, dtype=float)), unit, name)
    rows = [analyse_cycle(th, row, geom, cfg, name) for row in p_all]
    metrics = {k: np.array([r[k] for r in rows], dtype=float) for k in _SCALARS}
    warn: list[str] = []
    peak = float(np.nanmedian(metrics["p_max_deg"])) - 360.0
    fired = (
        float(np.nanmedian(metrics["heat_J"]))
        > 0.05 * float(np.nanmedian(metrics["p_max_Pa"])) * geom.clearance_m3
    )
    if fired and not PLAUSIBLE_PEAK_DEG[0] <= peak <= PLAUSIBLE_PEAK_DEG[1]:
        where = f"{peak:.1f}° after TDC" if peak >= 0 else f"{-peak:.1f}° before TDC"
        warn.append(
            f"pressure channel {name!r}: peak pressure at {where} (a fired cycle peaks "
            f"{PLAUSIBLE_PEAK_DEG[0]:g}…{PLAUSIBLE_PEAK_DEG[1]:g}° after it): check [crank] tdc_offset_deg "
            "(aetool crank STORE --tdc estimates it from the pressure)"
        )
    method = (
        f"single-zone apparent heat release, constant γ = {cfg.gamma_value:g}"
        if cfg.gamma == "constant"
        else "single-zone apparent heat release, γ(T) of Brunt (1.338 − 6.0e−5 T + 1.0e−8 T²)"
    )
    dq = np.mean([r["dq_J_per_deg"] for r in rows], axis=0)
    q = np.mean([r["q_J"] for r in rows], axis=0)
    mean_p = (
        np.mean([r["p_Pa"] for r in rows], axis=0)
        if len({r["p_Pa"].size for r in rows}) == 1
        else rows[0]["p_Pa"]
    )
    return CombustionResult(
        cycles=np.arange(len(rows)) if cycles is None else np.asarray(cycles),
        metrics=metrics,
        crank_deg=rows[0]["crank_deg"],
        mean_p_Pa=mean_p,
        p_crank_deg=rows[0]["p_crank_deg"],
        mean_dq_J_per_deg=dq,
        mean_q_J=q,
        settings=cfg,
        geometry=geom,
        warnings=tuple(warn),
        method=method,
    )


# ---------------------------------------------------------------------- TDC


@dataclass(frozen=True)
class TdcEstimate:
    """Where combustion TDC lies on the decoded angle scale.

    ``shift_deg``: TDC appears at ``360 + shift_deg`` on the current scale, so the corrected
    ``tdc_offset_deg`` is the current one plus ``shift_deg``. ``uncertainty_deg`` is the
    standard error over cycles (and the spread between the methods where both apply).
    """

    shift_deg: float
    uncertainty_deg: float
    method: str
    per_cycle_deg: NDArray
    peak_shift_deg: float | None = None

    def to_json(self, current_offset_deg: float | None = None) -> dict[str, Any]:
        """The estimate as JSON for ``aetool crank --tdc``.

        Parameters
        ----------
        current_offset_deg : float, optional
            The ``tdc_offset_deg`` [°] the recording was decoded with; when given, the
            corrected offset (mod 360°) is included as ``tdc_offset_deg``.

        Returns
        -------
        dict
            ``shift_deg`` and ``uncertainty_deg`` [°], ``method``, ``cycles`` (count),
            ``peak_shift_deg`` [°] (motored estimate or None) and, if asked, ``tdc_offset_deg``.
        """
        out = {
            "shift_deg": self.shift_deg,
            "uncertainty_deg": self.uncertainty_deg,
            "method": self.method,
            "cycles": int(self.per_cycle_deg.size),
            "peak_shift_deg": self.peak_shift_deg,
        }
        if current_offset_deg is not None:
            out["tdc_offset_deg"] = (current_offset_deg + self.shift_deg) % 360.0
        return out


def _compression_straightness(shift: float, th: NDArray, p: NDArray, geom: EngineGeometry) -> float:
    """Residual of a straight line through log p – log V (300–350°) with V about ``360 + shift``."""
    v = geom.volume_m3(th - shift)
    x, y = np.log(v), np.log(p)
    coef = np.polyfit(x, y, 2)
    return float(coef[0])  # curvature: zero where the compression is a polytrope


def tdc_from_pressure(
    crank_deg: ArrayLike,
    p_cycles: ArrayLike,
    unit: str = "Pa",
    geometry: EngineGeometry | None = None,
    motored: bool = False,
    loss_angle_deg: float = 0.0,
    name: str = "pressure",
    settings: CombustionSettings | None = None,
) -> TdcEstimate:
    """Estimate where TDC lies from cylinder pressure.

    The compression stroke (300–350°) is a polytrope, a straight line in log p – log V, only
    when V is computed about the true TDC; the shift that straightens it is the estimate.

    Parameters
    ----------
    crank_deg : array_like
        Angle grid of the bins [°] (0–720 on the current scale).
    p_cycles : array_like
        Pressure per cycle, shape (n_cycles, n_bins), in ``unit``.
    unit : str
        Pressure unit of ``p_cycles`` (bar, Pa, kPa, MPa, psi).
    geometry : EngineGeometry, optional
        Cylinder geometry; default the QCH1125.
    motored : bool
        The cycles are motored (or ignition-cut): the peak pressure, advanced by
        ``loss_angle_deg`` (heat loss and blow-by put the motored peak that far *before* TDC,
        typically 0.5–1°), is a second estimate.
    loss_angle_deg : float
        Thermodynamic loss angle [°].
    name : str
        Channel name, for error messages.
    settings : CombustionSettings, optional
        Pegging settings (default: intake BDC to 1 bar).

    Returns
    -------
    TdcEstimate
        The shift [°] of TDC from 360° on the current scale, its standard error [°], the
        method and the per-cycle values.

    Raises
    ------
    InputError
        Cycles that do not cover 290–360° (too short), or no compression peak.
    """
    from scipy.optimize import brentq

    geom = geometry or EngineGeometry()
    th = np.asarray(crank_deg, dtype=float)
    p_all = to_pascal(np.atleast_2d(np.asarray(p_cycles, dtype=float)), unit, name)
    win = (th >= 300.0) & (th <= 350.0)
    per: list[float] = []
    peaks: list[float] = []
    for row in p_all:
        ok = win & np.isfinite(row)
        if ok.sum() < max(10, 0.9 * win.sum()):
            raise InputError(
                f"pressure channel {name!r}: a cycle with {int(ok.sum())} samples in 300–350°: "
                "too short to estimate TDC (needs the compression stroke up to 350°)"
            )
        if not np.nanmax(row) > 3.0 * max(float(np.nanpercentile(row, 5)), 1.0):
            raise InputError(f"pressure channel {name!r}: no compression peak; cannot estimate TDC")
        # an offset bends the log p line too: peg at intake BDC first (V is flat there, so a
        # TDC error of a few degrees does not change the pegging)
        pegged, _ = peg(
            th[np.isfinite(row)],
            row[np.isfinite(row)],
            geom,
            settings or CombustionSettings(),
            name,
        )
        full = np.full(row.shape, np.nan)
        full[np.isfinite(row)] = pegged
        t, p = th[ok], full[ok]
        if np.any(p <= 0):
            raise InputError(
                f"pressure channel {name!r}: non-positive pressure after pegging; cannot estimate TDC"
            )
        shifts = np.linspace(-10.0, 10.0, 41)
        curv = np.array([_compression_straightness(s, t, p, geom) for s in shifts])
        change = np.flatnonzero(np.sign(curv[:-1]) != np.sign(curv[1:]))
        if change.size:
            j = change[np.argmin(np.abs(shifts[change]))]
            per.append(
                float(
                    brentq(
                        _compression_straightness,
                        shifts[j],
                        shifts[j + 1],
                        args=(t, p, geom),
                        xtol=1e-4,
                    )
                )
            )
        else:
            per.append(float(shifts[int(np.argmin(np.abs(curv)))]))
        if motored:
            near = (th >= 330.0) & (th <= 390.0) & np.isfinite(full)
            i = np.flatnonzero(near)[int(np.argmax(full[near]))]
            y0, y1, y2 = full[i - 1 : i + 2]
            den = y0 - 2 * y1 + y2
            frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            peaks.append(
                float(th[i] + frac * (th[i + 1] - th[i - 1]) / 2.0) - 360.0 + loss_angle_deg
            )
    arr = np.asarray(per)
    se = float(np.std(arr, ddof=1) / math.sqrt(arr.size)) if arr.size > 1 else math.nan
    shift = float(np.mean(arr))
    method = "log p – log V straightness of the compression stroke (300–350°)"
    peak_shift = None
    if motored and peaks:
        peak_shift = float(np.mean(peaks))
        combined = 0.5 * (shift + peak_shift)
        spread = abs(shift - peak_shift) / 2.0
        se = math.hypot(se if math.isfinite(se) else 0.0, spread)
        shift = combined
        method += f"; motored peak pressure + loss angle {loss_angle_deg:g}°"
    return TdcEstimate(shift, se, method, arr, peak_shift)
