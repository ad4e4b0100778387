"""The demo's analysis chain on an ingested store: process, simulate, validate, report.

For every recording with an operating point: the signal path (crank angle, high-pass,
wavelet denoising, AE RMS per crank-angle bin, events in the default windows), the bundled
solver at the matching case file, and one figure that puts measured AE and predicted
friction on one crank-angle axis. Then ``aetool validate`` on every (recording, run) pair —
matched by operating point, with the load trend across the points — and its HTML report in
``report/index.html``. Everything lands in the output folder, with a Markdown summary that
says what was measured and what the model predicts.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from aetool._version import __version__

#: solver settings of the demo: coarse enough to run four operating points in well under a
#: minute, fine enough that h_min and friction are within a few per cent of the case defaults
DEMO_NODES = 61  # nodes across the ring face
DEMO_STRIPS = 16  # circumferential strips of the improved models


def _fmt(value: float | None, spec: str = ".2f") -> str:
    return (
        "–"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else format(value, spec)
    )


def _case_for(rpm: float | None, torque: float | None) -> Path | None:
    from aetool.resources import simulations_dir

    if rpm is None or torque is None:
        return None
    path = simulations_dir() / f"qch1125_{round(rpm)}rpm_{round(torque)}Nm.toml"
    return path if path.exists() else None


def figure(process_result: Any, sim: Any, title: str) -> Any:
    """AE RMS ensemble around combustion TDC above the model's friction and film thickness.

    Parameters
    ----------
    process_result : ProcessResult
        One recording's ``process`` result (AE ensemble and its detected events).
    sim : SimulationResult or None
        The model of its operating point (improved model 2 in the demo); None draws the AE
        only.
    title : str
        Figure title prefix (the recording id).

    Returns
    -------
    matplotlib.figure.Figure
        Measured AE over 320–440° above the asperity and viscous friction [N] and h_min
        [µm] of the model.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    lo, hi = 320.0, 440.0
    fig, (ax_ae, ax_f) = plt.subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    process_result.events.plot(process_result.ae, ax=ax_ae)
    ax_ae.set_xlim(lo, hi)
    ax_ae.set_xlabel("")  # shared with the panel below
    ax_ae.set_title(f"{title}: measured AE (top), predicted friction (bottom)")
    if sim is not None:
        th = sim.crank_deg
        sel = (th >= lo) & (th <= hi)
        ax_f.plot(
            th[sel], sim.friction_asperity[sel], color="tab:red", label="asperity friction (model)"
        )
        ax_f.plot(
            th[sel], sim.friction_viscous[sel], color="tab:orange", label="viscous friction (model)"
        )
        ax_f.set_ylabel("friction, liner side (N)")
        ax_h = ax_f.twinx()
        ax_h.plot(
            th[sel],
            sim.hmin[sel] * 1e6,
            color="tab:blue",
            lw=1.0,
            ls="--",
            label="$h_{min}$ (model)",
        )
        ax_h.set_ylabel("minimum film $h_{min}$ (µm)")
        lines = ax_f.get_lines() + ax_h.get_lines()
        ax_f.legend(lines, [ln.get_label() for ln in lines], loc="lower right", fontsize=8)
    for window in process_result.config.events.windows:
        ax_f.axvspan(window[0], window[1], color="0.9", zorder=0)
    ax_f.axvline(360.0, color="k", lw=0.6, ls=":")
    ax_f.set_xlabel("crank angle (°), combustion TDC at 360°")
    ax_f.grid(alpha=0.3)
    return fig


def run_chain(store: Path, out: Path) -> dict[str, Any]:
    """Process every recording of ``store``, simulate its operating point, write the report.

    Parameters
    ----------
    store : Path
        An ingested recording store (the demo's bench-simulator recordings).
    out : Path
        Folder for the figures, the RUN.h5 files, ``report.md`` and ``report/``; a rerun
        replaces the demo's own files there.

    Returns
    -------
    dict
        The demo's JSON fields: ``report`` (the HTML validation report,
        ``report/index.html``), ``report_md`` (the Markdown summary), ``processed`` (the
        ``process`` records), ``simulated`` (the ``simulate`` records, one per model and
        operating point) and ``validation`` (the ``validate`` record: score, pairs, load
        trend).
    """
    import matplotlib.pyplot as plt

    from aetool.lubrication.case import load_case
    from aetool.lubrication.simulate import simulate
    from aetool.signal.pipeline import process_store

    results = process_store(store, progress=True)
    rows: list[tuple[Any, Any]] = []
    simulated: list[dict[str, Any]] = []
    figures: list[Path] = []
    from aetool.store import open_store

    with open_store(store) as s:
        op = {rid: (s.recording(rid).rpm, s.recording(rid).torque_Nm) for rid in s.ids}
    for result in results:
        rpm, torque = op[result.recording_id]
        case_path = _case_for(rpm, torque)
        sim = None
        if case_path is not None:
            # all three models at a demo resolution (the improved ones on 16 strips); the
            # validation scores improved model 2, the original is drawn beside it
            comp = simulate(
                load_case(case_path),
                model="all",
                show_progress=True,
                nodes=DEMO_NODES,
                strips=DEMO_STRIPS,
            )
            comp.to_hdf5(out / f"run_{result.recording_id}.h5", force=True)
            sim = comp["improved2"]
            simulated.extend({"case": str(case_path), **r.summary()} for r in comp)
        fig = figure(result, sim, result.recording_id)
        png = out / f"{result.recording_id}.png"
        fig.savefig(png, dpi=110)
        plt.close(fig)
        figures.append(png)
        rows.append((result, sim))
    report = out / "report.md"
    report.write_text(_report_text(rows, figures, store), encoding="utf-8")
    payload: dict[str, Any] = {
        "report_md": str(report),
        "processed": [r.summary() for r in results],
        "simulated": simulated,
    }
    runs = [out / f"run_{r.recording_id}.h5" for r, sim in rows if sim is not None]
    if runs:
        from aetool.validate.pairing import validate_pairs
        from aetool.validate.report import write_report

        validation = validate_pairs(store, runs)
        # the demo's own folder: a rerun replaces its report
        html_report = write_report(
            validation,
            out / "report",
            force=True,
            title="aetool demo: validation report",
            extra_figures=_wear_figures(rows),
        )
        payload["report"] = str(html_report)
        payload["validation"] = validation.to_json()
    else:
        payload["report"] = str(report)
    return payload


def _wear_figures(rows: list[tuple[Any, Any]]) -> list[Any]:
    """The wear section: where the top ring is when the AE event happens (375–385°), and the
    paper's fourth wear mark read with the case's ring pack."""
    from aetool.validate.report import ReportFigure
    from aetool.validate.wear import crank_to_position, figure, paper_check
    from aetool.validate.wear_marks import marks_from_positions

    sims = [sim for _, sim in rows if sim is not None]
    if not sims:
        return []
    case = sims[0].case
    top = case.ring_pack[0].name
    at = [float(crank_to_position(case, a, ring=top, datum="ring")) for a in (375.0, 385.0)]
    marks = marks_from_positions(case, [round(sum(at) / 2, 2)], ring=top)
    check = paper_check(case)
    caption = (
        f"The top ring is {at[0]:.2f}–{at[1]:.2f} mm below its TDC position at 375–385°; the "
        f"dashed line marks {marks[0]['position_mm']:.2f} mm and the crank angles at which each "
        f"ring passes it. {' '.join(str(n) for n in check['notes'])}"
    )
    return [
        ReportFigure("Wear marks and ring positions", figure(case, marks), caption, section="wear")
    ]


def _report_text(rows: list[tuple[Any, Any]], figures: list[Path], store: Path) -> str:
    lines = [
        "# aetool demo report",
        "",
        f"aetool {__version__}; store `{store}`. Measured: the bundled bench recordings after "
        "high-pass, wavelet denoising and crank-angle binning (ensemble over cycles, 95 % bootstrap "
        "interval of the peak angle). Predicted: the bundled ring–liner solver (improved model 2: "
        "the liner's slap-induced deformation and locally computed stress factors; the original "
        "rigid-liner model is in the same RUN.h5) at the same operating point.",
        "",
        "| recording | rpm (measured) | cycles | AE peak in 350–370° | AE peak in 375–385° | model h_min | model asperity-friction peak |",
        "|---|---|---|---|---|---|---|",
    ]
    for result, sim in rows:
        cells = []
        for event in result.events.events:
            if event.detected:
                ci = event.peak_ci_deg or (float("nan"), float("nan"))
                cells.append(
                    f"{_fmt(event.peak_deg)}° ({_fmt(ci[0])}–{_fmt(ci[1])}°), SNR {_fmt(event.snr_db, '.1f')} dB"
                )
            else:
                cells.append("not detected")
        while len(cells) < 2:
            cells.append("–")
        if sim is not None:
            i = int(np.argmin(sim.hmin))
            j = int(np.argmax(np.abs(sim.friction_asperity)))
            model = (
                f"{sim.hmin[i] * 1e6:.2f} µm at {sim.crank_deg[i]:.1f}°",
                f"{abs(sim.friction_asperity[j]):.0f} N at {sim.crank_deg[j]:.1f}°",
            )
        else:
            model = ("no case file", "–")
        lines.append(
            f"| {result.recording_id} | {result.crank.rpm_mean:.1f} | {result.crank.n_cycles} | "
            f"{cells[0]} | {cells[1]} | {model[0]} | {model[1]} |"
        )
    lines += [
        "",
        "All three models put the asperity-friction peak a few degrees after combustion TDC, "
        "where the film is thinnest. The paper attributes the short event at 375–385° that the "
        "AE shows to the liner's slap-induced deformation; with the deformation the case files "
        "give (0.15 µm, calibrated to the paper) the improved models do not raise a second peak "
        "there (`python validation/improved_models.py` says by how much and why).",
        "",
    ]
    for png in figures:
        lines += [f"![{png.stem}]({png.name})", ""]
    return "\n".join(lines)
