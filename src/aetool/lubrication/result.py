"""The result of one simulated cycle: per-step arrays, fields at chosen angles, summary, plots.

Sign convention: axial forces act on the ring and are positive toward the crankshaft (the
direction of increasing piston displacement from TDC). Friction opposes sliding, so it is
negative on the down-strokes (piston velocity > 0) and positive on the up-strokes. Friction
power is the dissipated power, ``−F_total · v ≥ 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aetool.lubrication import _kernels as K
from aetool.lubrication.case import Case

# per-step series: name in results / RUN.h5 → (kernel column or None, unit, description)
SERIES: dict[str, tuple[int, str, str]] = {
    "hmin_m": (K.C_HMIN, "m", "minimum film thickness of the rigid ring"),
    "gap_min_m": (K.C_GAPMIN, "m", "smallest film over the face (= hmin_m without deformation)"),
    "W_hydro_N": (K.C_WH, "N", "radial load carried by the film pressure"),
    "W_asperity_N": (K.C_WA, "N", "radial load carried by asperity contact"),
    "W_applied_N": (K.C_LOAD, "N", "applied radial load (ring tension + gas behind the ring)"),
    "F_viscous_N": (
        K.C_FV_LINER,
        "N",
        "viscous friction as the liner sees it (= F_viscous_liner_N), ring sign convention",
    ),
    "F_viscous_liner_N": (
        K.C_FV_LINER,
        "N",
        "minus the viscous force of the oil on the liner: what a floating liner or an AE "
        "sensor on the liner sees, in the ring's sign convention",
    ),
    "F_viscous_ring_N": (K.C_FV, "N", "viscous shear force of the oil on the ring face"),
    "F_pressure_axial_N": (
        K.C_FP_AXIAL,
        "N",
        "axial component of the film pressure on the ring's barrel face",
    ),
    "F_asperity_N": (K.C_FA, "N", "boundary (asperity) friction, equal on ring and liner"),
    "F_total_N": (
        K.C_FT,
        "N",
        "total friction on the liner side: F_viscous_liner_N + F_asperity_N",
    ),
    "deform_min_m": (K.C_DEFORM_MIN, "m", "smallest liner deformation under the ring"),
    "deform_max_m": (K.C_DEFORM_MAX, "m", "largest liner deformation under the ring"),
    "cavitation_fraction": (K.C_CAV, "1", "fraction of the face that is cavitated (void > 1e-6)"),
    "flow_top_m3_s": (
        K.C_QTOP,
        "m3/s",
        "oil flow across the top face of the solved domain, + down",
    ),
    "flow_bottom_m3_s": (
        K.C_QBOT,
        "m3/s",
        "oil flow across the bottom face of the solved domain, + down",
    ),
    "film_volume_m3": (K.C_VOL, "m3", "oil volume in the solved domain"),
    "p_max_Pa": (K.C_PMAX, "Pa", "peak film pressure (gauge)"),
    "force_residual": (K.C_RES, "1", "force-balance residual relative to the applied load"),
    "balance_evals": (K.C_NEVAL, "1", "force-balance evaluations in the step"),
    "newton_iters": (K.C_NNEWTON, "1", "FB-Newton iterations in the step"),
}


STATUS_NAMES = {
    K.OK: "ok",
    K.INNER_FAILED: "pressure solve failed",
    K.BALANCE_FAILED: "force balance failed",
    K.BRACKET_FAILED: "h_min bounds",
    K.RING_COLLAPSE: "ring collapse",
}


@dataclass
class SimulationResult:
    """One model's cycle. Arrays are per crank step (``crank_deg``), SI units.

    Attributes
    ----------
    model : str
    case : Case
    crank_deg : ndarray
    out : ndarray (n_steps, n_columns)
        Raw kernel output; use :meth:`series` or the named properties.
    status : ndarray of int
        0 converged; 1 pressure solve, 2 force balance, 3 h_min bounds failed; 4 ring collapse
        (h_min at its upper bound: the film cannot carry the load, the ring leaves the liner).
    field_crank_deg, x_m, fields
        Fields at chosen angles: ``fields[angle, quantity, strip, node]`` with quantities
        (p_Pa gauge, h_m, fill fraction, p_asperity_Pa).
    """

    model: str
    case: Case
    crank_deg: NDArray
    out: NDArray
    status: NDArray
    field_crank_deg: NDArray
    x_m: NDArray
    fields: NDArray
    piston_velocity: NDArray
    p_cyl: NDArray
    p_inter: NDArray
    temperature: NDArray
    seconds: float
    settings: dict[str, Any] = field(default_factory=dict)
    liner: dict[str, Any] | None = None

    # ---- access -----------------------------------------------------------------------------
    def series(self, name: str) -> NDArray:
        """A per-step series by its RUN.h5 name (see ``SERIES``).

        Parameters
        ----------
        name : str
            A dataset name of RUN.h5: a ``SERIES`` key (``hmin_m``, ``F_total_N``, ...) or
            ``piston_velocity_m_s``, ``friction_power_W``, ``p_cylinder_Pa``,
            ``p_inter_ring_Pa``, ``liner_temperature_K``.

        Returns
        -------
        ndarray, shape (n_steps,)
            The values, in the unit the name carries.

        Raises
        ------
        KeyError
            An unknown name.
        """
        if name in SERIES:
            return self.out[:, SERIES[name][0]]
        extra = self._extra()
        if name in extra:
            return extra[name][0]
        raise KeyError(name)

    def _extra(self) -> dict[str, tuple[NDArray, str, str]]:
        return {
            "piston_velocity_m_s": (
                self.piston_velocity,
                "m/s",
                "piston velocity, + toward the crankshaft",
            ),
            "friction_power_W": (self.friction_power, "W", "dissipated friction power"),
            "p_cylinder_Pa": (self.p_cyl, "Pa", "cylinder gauge pressure (top edge)"),
            "p_inter_ring_Pa": (self.p_inter, "Pa", "inter-ring gauge pressure (bottom edge)"),
            "liner_temperature_K": (
                self.temperature,
                "K",
                "liner / oil temperature under the ring",
            ),
        }

    @property
    def hmin(self) -> NDArray:
        """Minimum film thickness h_min at each step [m] (the force-balance unknown)."""
        return self.out[:, K.C_HMIN]

    @property
    def friction_viscous(self) -> NDArray:
        """Viscous friction on the liner side (N), the one the comparator and plots use."""
        return self.out[:, K.C_FV_LINER]

    @property
    def friction_asperity(self) -> NDArray:
        """Boundary (asperity) friction at each step [N], equal on ring and liner."""
        return self.out[:, K.C_FA]

    @property
    def friction_total(self) -> NDArray:
        """Total friction on the liner side at each step [N]: viscous (liner) + asperity."""
        return self.out[:, K.C_FT]

    @property
    def friction_power(self) -> NDArray:
        """Dissipated friction power ``−F_total · v_piston`` at each step [W] (≥ 0 when the
        friction opposes the sliding)."""
        return -self.friction_total * self.piston_velocity

    @property
    def converged(self) -> NDArray:
        """Boolean mask of the steps whose solve converged (status ``OK``); only these enter
        the summaries and peaks."""
        return self.status == 0

    # ---- summaries --------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The ``models[i]`` entry of ``aetool simulate --json``.

        Only converged steps enter the figures (peaks, means, their angles); how many did not
        converge, and how many of those are ring collapse, is counted beside them.

        Returns
        -------
        dict
            ``model``, ``seconds`` [s], ``steps``, ``hmin_um`` (min, max, mean [µm]),
            ``friction_N`` (viscous_peak, asperity_peak, total_rms [N]), ``asperity_peak_deg``
            and ``hmin_min_deg`` [°], ``friction_power_mean_W`` [W], ``converged_steps``,
            ``failed_steps``, ``collapsed_steps`` and the settings ``cavitation``, ``nodes``,
            ``step_deg`` [°], ``strips``; figures are NaN when no step converged.
        """
        ok = self.converged
        th = self.crank_deg[ok]
        h = self.hmin[ok] * 1e6
        fa = np.abs(self.friction_asperity[ok])
        fv = np.abs(self.friction_viscous[ok])
        ft = self.friction_total[ok]
        empty = th.size == 0

        def stat(a: NDArray, fn: Any) -> float:
            return float("nan") if empty else float(fn(a))

        def angle(a: NDArray, fn: Any) -> float:
            return float("nan") if empty else float(th[int(fn(a))])

        return {
            "model": self.model,
            "seconds": round(float(self.seconds), 4),
            "steps": int(self.crank_deg.size),
            "hmin_um": {"min": stat(h, np.min), "max": stat(h, np.max), "mean": stat(h, np.mean)},
            "friction_N": {
                "viscous_peak": stat(fv, np.max),
                "asperity_peak": stat(fa, np.max),
                "total_rms": stat(ft, lambda a: np.sqrt(np.mean(a**2))),
            },
            "asperity_peak_deg": angle(fa, np.argmax),
            "hmin_min_deg": angle(h, np.argmin),
            "friction_power_mean_W": stat(self.friction_power[ok], np.mean),
            "converged_steps": int(ok.sum()),
            "failed_steps": int((~ok).sum()),
            "collapsed_steps": int((self.status == K.RING_COLLAPSE).sum()),
            "cavitation": self.settings.get("cavitation"),
            "nodes": self.settings.get("nodes"),
            "step_deg": self.settings.get("step_deg"),
            "strips": self.settings.get("strips"),
        }

    def to_dataframe(self) -> Any:
        """Per-step results as a pandas DataFrame indexed by ``crank_deg``; units in the names.

        Returns
        -------
        pandas.DataFrame
            One row per crank step: film, loads, forces, pressures, deformation, the extra
            series (piston velocity, friction power, pressures, temperature), ``hmin_um``,
            ``converged`` and ``status`` (a categorical of ``STATUS_NAMES``).
        """
        import pandas as pd

        cols: dict[str, NDArray] = {}
        for name in (
            "hmin_m",
            "W_hydro_N",
            "W_asperity_N",
            "W_applied_N",
            "F_viscous_N",
            "F_viscous_liner_N",
            "F_viscous_ring_N",
            "F_pressure_axial_N",
            "F_asperity_N",
            "F_total_N",
            "cavitation_fraction",
            "p_max_Pa",
            "deform_min_m",
            "deform_max_m",
        ):
            cols[name] = self.series(name)
        for name, (arr, _, _) in self._extra().items():
            cols[name] = arr
        cols["hmin_um"] = self.hmin * 1e6
        cols["converged"] = self.converged
        cols["status"] = pd.Categorical(
            [STATUS_NAMES.get(int(c), str(c)) for c in self.status],
            categories=list(STATUS_NAMES.values()),
        )
        df = pd.DataFrame(cols, index=pd.Index(self.crank_deg, name="crank_deg"))
        return df

    def plot(self, ax: Any = None) -> Any:
        """h_min and friction versus crank angle (as Fig. 9 of the paper).

        Parameters
        ----------
        ax : pair of matplotlib Axes, optional
            Draw h_min into ``ax[0]`` and the friction forces into ``ax[1]``; default a new
            two-panel figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure: h_min [µm] above, viscous, asperity and total friction [N] below.
        """
        if ax is None:
            from aetool._plotting import new_figure

            fig, (ax_h, ax_f) = new_figure(2, 1, figsize=(10, 7), sharex=True)
        else:
            ax_h, ax_f = ax
            fig = ax_h.figure
        th = self.crank_deg
        ax_h.plot(th, self.hmin * 1e6, color="C0", lw=1.4, label="$h_{min}$")
        ax_h.set_ylim(0.0, None)
        ax_h.set_ylabel("minimum film $h_{min}$ (µm)")
        ax_f.plot(th, self.friction_viscous, color="C1", lw=1.1, label="viscous")
        ax_f.plot(th, self.friction_asperity, color="C3", lw=1.1, label="asperity")
        ax_f.plot(th, self.friction_total, color="k", lw=0.9, ls="--", label="total")
        ax_f.axhline(0.0, color="0.6", lw=0.6)
        ax_f.set_ylabel("friction on ring (N), + toward crank")
        ax_f.set_xlabel("crank angle (°), combustion TDC at 360°")
        bad = ~self.converged
        if bad.any():
            ax_h.plot(th[bad], self.hmin[bad] * 1e6, "rx", ms=4, label="not converged")
        for a in (ax_h, ax_f):
            for tdc in (0, 360, 720):
                a.axvline(tdc, color="0.4", lw=0.8, ls=":")
            for bdc in (180, 540):
                a.axvline(bdc, color="0.8", lw=0.6, ls=":")
            a.grid(True, alpha=0.3)
            a.set_xlim(0, 720)
            a.set_xticks(np.arange(0, 721, 90))
        ymax = ax_h.get_ylim()[1]
        for tdc, lab in ((0, "TDC"), (360, "firing TDC"), (720, "TDC")):
            ax_h.annotate(
                lab,
                (tdc, ymax),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
                color="0.3",
                annotation_clip=False,
            )
        for bdc in (180, 540):
            ax_h.annotate(
                "BDC",
                (bdc, ymax),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
                color="0.5",
                annotation_clip=False,
            )
        ax_h.legend(loc="lower right", fontsize=9)
        ax_f.legend(loc="lower right", fontsize=9, ncol=3)
        eng = self.case.engine
        fig.suptitle(
            f"{self.case.name}: {self.model} model, {eng.rpm:g} rpm / {eng.torque:g} N·m "
            f"({self.settings.get('cavitation', '')}, {self.settings.get('nodes')} nodes, "
            f"{self.settings.get('step_deg')}°)",
            fontsize=11,
        )
        return fig

    def _repr_html_(self) -> str:
        s = self.summary()
        rows = [
            ("model", s["model"]),
            ("case", self.case.name),
            ("steps", f"{s['steps']} ({s['failed_steps']} not converged)"),
            (
                "h_min (µm)",
                f"min {s['hmin_um']['min']:.3f} at {s['hmin_min_deg']:g}°, "
                f"mean {s['hmin_um']['mean']:.3f}, max {s['hmin_um']['max']:.3f}",
            ),
            ("viscous friction peak (N)", f"{s['friction_N']['viscous_peak']:.2f}"),
            (
                "asperity friction peak (N)",
                f"{s['friction_N']['asperity_peak']:.2f} at {s['asperity_peak_deg']:g}°",
            ),
            ("total friction RMS (N)", f"{s['friction_N']['total_rms']:.2f}"),
            ("mean friction power (W)", f"{s['friction_power_mean_W']:.1f}"),
            ("run time (s)", f"{s['seconds']:.2f}"),
        ]
        body = "".join(
            f"<tr><th style='text-align:left'>{k}</th><td>{v}</td></tr>" for k, v in rows
        )
        return f"<table><caption>SimulationResult</caption>{body}</table>"

    def to_hdf5(self, path: str | Path, force: bool = False) -> Path:
        """Write RUN.h5 atomically (see :func:`aetool.lubrication.runfile.write_run`).

        Parameters
        ----------
        path : str or Path
            Output file.
        force : bool
            Replace an existing RUN.h5.

        Returns
        -------
        Path
            The written file.
        """
        from aetool.lubrication.runfile import write_run

        return write_run(path, [self], force=force)
