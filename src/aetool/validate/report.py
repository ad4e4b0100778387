"""The validation report: one self-contained HTML page, ``DIR/index.html``.

Figures are PNGs inlined as base64 ``data:`` URIs, so the page is one file that loads nothing
from the network (no scripts, no external style sheets or fonts) and can be mailed or archived
as it is. Per operating point: the Fig.-19-style comparison, the score table, the recording's
STFT and the predicted friction; then the load trend. Every string that comes from a file
(recording ids, channel names, paths, case names) goes through :func:`html.escape`.

Extra figures — the wear-mark mapping of :mod:`aetool.validate.wear`, or anything else — are
passed as ``extra_figures`` (:class:`ReportFigure`) and get a section of their own; the
``section`` field groups them (``"wear"`` gives the section "Wear marks and crank angle").
"""

from __future__ import annotations

import base64
import html
import io
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from aetool._version import __version__
from aetool.errors import InputError

#: section titles of known extra-figure groups
SECTION_TITLES = {"wear": "Wear marks and crank angle"}


@dataclass(frozen=True)
class ReportFigure:
    """An extra figure for the report.

    Attributes
    ----------
    title : str
        Caption heading (escaped).
    figure : matplotlib Figure or bytes
        The figure, or PNG bytes.
    caption : str
        Text under the figure (escaped).
    section : str
        Group: ``"wear"`` or any other name (a section per name, in order of appearance).
    """

    title: str
    figure: Any
    caption: str = ""
    section: str = "wear"


def png_data_uri(figure: Any, dpi: int = 110) -> str:
    """A matplotlib Figure (or PNG bytes) as a ``data:image/png;base64,...`` URI.

    Parameters
    ----------
    figure : matplotlib.figure.Figure or bytes
        The figure to save, or an already encoded PNG.
    dpi : int
        Resolution of the saved figure [dots per inch].

    Returns
    -------
    str
        The data URI, for an ``<img src>`` that needs no file or network.

    Raises
    ------
    InputError
        Bytes that are not a PNG.
    """
    if isinstance(figure, bytes | bytearray):
        data = bytes(figure)
        if not data.startswith(b"\x89PNG"):
            raise InputError("report figure: bytes given are not a PNG image")
    else:
        buf = io.BytesIO()
        figure.savefig(buf, format="png", dpi=dpi)
        data = buf.getvalue()
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(v: Any, spec: str = ".2f") -> str:
    if v is None:
        return "–"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _e(v)
    if f != f:
        return "–"
    if f == float("inf"):
        return "∞"
    if f == float("-inf"):
        return "−∞"
    return format(f, spec)


def _img(figure: Any, alt: str) -> str:
    return f'<img src="{png_data_uri(figure)}" alt="{_e(alt)}">'


_STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2rem auto;max-width:1100px;
     padding:0 1rem;color:#222;line-height:1.45}
h1{font-size:1.6rem}h2{font-size:1.3rem;border-bottom:1px solid #ccc;padding-bottom:.2rem;margin-top:2.2rem}
h3{font-size:1.05rem;margin-top:1.4rem}
table{border-collapse:collapse;margin:.6rem 0;font-size:.82rem}.wide{overflow-x:auto}
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}
img{max-width:100%;height:auto;display:block;margin:.5rem 0;border:1px solid #eee}
.pass{color:#1a7f37;font-weight:600}.fail{color:#c62828;font-weight:600}
.note{color:#555;font-size:.9rem}code{background:#f5f5f5;padding:0 .2rem}
"""


def _window_table(result: Any) -> str:
    head = (
        "<tr><th>window [deg]</th><th>event present</th><th>measured peak [deg] (95 % CI)</th>"
        "<th>SNR [dB]</th><th>predicted peak [deg]</th><th>predicted |F| [N]</th><th>offset [deg]</th>"
        "<th>shape r</th><th>ρ measured</th><th>ρ predicted</th><th>s_offset</th><th>s_shape</th>"
        "<th>s_prominence</th><th>score</th></tr>"
    )
    rows = []
    for w in result.windows:
        ci = w.measured_peak_ci_deg
        meas = (
            "–"
            if w.measured_peak_deg is None
            else (
                f"{_num(w.measured_peak_deg)} ({_num(ci[0])}–{_num(ci[1])})"
                if ci
                else _num(w.measured_peak_deg)
            )
        )
        rows.append(
            f"<tr><td>{_num(w.window_deg[0], 'g')}–{_num(w.window_deg[1], 'g')}</td>"
            f"<td>{'yes' if w.present else 'no'}</td><td>{meas}</td><td>{_num(w.measured_snr_db, '.1f')}</td>"
            f"<td>{_num(w.predicted_peak_deg)} ({_e(w.predicted_peak_where)})</td><td>{_num(w.predicted_peak_N, '.1f')}</td>"
            f"<td>{_num(w.offset_deg)}</td><td>{_num(w.shape_r)}</td><td>{_num(w.prominence_measured)}</td>"
            f"<td>{_num(w.prominence_predicted)}</td><td>{_num(w.s_offset)}</td><td>{_num(w.s_shape)}</td>"
            f"<td>{_num(w.s_prominence)}</td><td><b>{_num(w.score, '.3f')}</b></td></tr>"
        )
    return f"<div class='wide'><table>{head}{''.join(rows)}</table></div>"


def _pair_section(k: int, result: Any) -> str:
    from aetool.validate.plots import friction_figure, stft_figure

    m, run = result.measured, result.run
    verdict = (
        '<span class="pass">passed</span>' if result.passed else '<span class="fail">failed</span>'
    )
    parts = [
        f'<h2 id="point-{k}">{_e(m.recording_id)} — {_e(m.op.label())}</h2>',
        f"<p>Score <b>{result.score:.3f}</b>, {verdict} at {result.fail_under:g}. Recording <code>{_e(m.recording_id)}</code> "
        f"of <code>{_e(m.store)}</code> (AE channel <code>{_e(m.channel)}</code>, {m.ae.n_cycles} cycles, "
        f"{_num(m.rpm_mean, '.1f')} rpm measured) against model <code>{_e(run.model)}</code> of "
        f"<code>{_e(run.path)}</code> (case <code>{_e(run.case_name)}</code>, {_e(run.op.label())}, "
        f"<code>{_e(run.dataset)}</code>, step {run.step_deg:g}°).</p>",
        "<h3>Measured AE and predicted asperity friction</h3>",
        _img(result.plot(), f"AE and predicted friction, {m.recording_id}"),
        "<h3>Scores per window</h3>",
        _window_table(result),
    ]
    st = stft_figure(m)
    parts.append("<h3>STFT of the recording</h3>")
    parts.append(
        _img(st, f"STFT, {m.recording_id}")
        if st is not None
        else '<p class="note">The store holds no STFT for this recording (disabled in the pipeline).</p>'
    )
    parts += [
        "<h3>Predicted friction</h3>",
        _img(friction_figure(run), f"predicted friction, {run.case_name}"),
    ]
    return "\n".join(parts)


def _trend_section(trend: dict[str, Any]) -> str:
    rows = []
    for g in trend.get("by_rpm", []):
        rows.append(
            f"<tr><td>{_num(g['rpm'], 'g')}</td><td class='l'>{', '.join(_num(t, 'g') for t in g['torque_Nm'])}</td>"
            f"<td class='l'>{', '.join(_num(v, '.4g') for v in g['measured_peak'])}</td>"
            f"<td class='l'>{', '.join(_num(v, '.1f') for v in g['predicted_peak_N'])}</td>"
            f"<td>{_num(g['tau_measured'])}</td><td>{_num(g['tau_predicted'])}</td></tr>"
        )
    agrees = trend.get("agrees")
    verdict = {
        True: '<span class="pass">agrees</span>',
        False: '<span class="fail">does not agree</span>',
        None: "cannot be checked (no speed with two loads)",
    }[agrees]
    return (
        "<h2 id='trend'>Load trend</h2><p>Higher load, larger peak near 380° (Li et al. 2017 §4.3), in the AE "
        f"and in the model, as Kendall τ between torque and peak height at each speed: {verdict}.</p>"
        "<table><tr><th>rpm</th><th class='l'>torque [N·m]</th><th class='l'>AE peak</th>"
        "<th class='l'>predicted |F| [N]</th><th>τ AE</th><th>τ model</th></tr>"
        + "".join(rows)
        + "</table>"
    )


def _extra_sections(extra: Sequence[ReportFigure]) -> str:
    groups: dict[str, list[ReportFigure]] = {}
    for fig in extra:
        groups.setdefault(fig.section, []).append(fig)
    parts = []
    for name, figs in groups.items():
        title = SECTION_TITLES.get(name, name)
        parts.append(f'<h2 id="section-{_e(name)}">{_e(title)}</h2>')
        for f in figs:
            parts += [f"<h3>{_e(f.title)}</h3>", _img(f.figure, f.title)]
            if f.caption:
                parts.append(f'<p class="note">{_e(f.caption)}</p>')
    return "\n".join(parts)


def render(
    validation: Any,
    extra_figures: Sequence[ReportFigure] = (),
    title: str = "aetool validation report",
) -> str:
    """The report page as a string (see the module notes).

    Parameters
    ----------
    validation : ValidationResult or ValidationSet
        From :func:`aetool.validate`.
    extra_figures : sequence of ReportFigure
        Further figures (e.g. the wear-mark mapping), each group in a section of its own.
    title : str
        Page title.

    Returns
    -------
    str
        One self-contained HTML page (figures inlined as base64 PNG).
    """
    pairs = list(getattr(validation, "pairs", [validation]))
    trend = getattr(validation, "trend", None)
    rows = "".join(
        f"<tr><td class='l'><a href='#point-{k}'>{_e(p.measured.recording_id)}</a></td><td class='l'>{_e(p.measured.op.label())}</td>"
        f"<td class='l'>{_e(p.run.path.name)}</td><td class='l'>{_e(p.run.model)}</td><td>{p.score:.3f}</td>"
        f"<td>{'<span class=pass>passed</span>' if p.passed else '<span class=fail>failed</span>'}</td></tr>"
        for k, p in enumerate(pairs)
    )
    wins = ", ".join(f"{lo:g}–{hi:g}°" for lo, hi in (w.window_deg for w in pairs[0].windows))
    body = [
        f"<h1>{_e(title)}</h1>",
        f"<p class='note'>aetool {_e(__version__)}, {datetime.now(UTC).isoformat(timespec='seconds')}. "
        f"Event windows {wins}, margin ±{pairs[0].windows[0].margin_deg:g}°. Score per window = present × "
        "(0.5 s_offset + 0.25 s_shape + 0.25 s_prominence); the formula and its terms are in "
        "<code>validation/README.md</code>.</p>",
        "<table><tr><th class='l'>recording</th><th class='l'>operating point</th><th class='l'>run</th>"
        f"<th class='l'>model</th><th>score</th><th>verdict</th></tr>{rows}</table>",
    ]
    body += [_pair_section(k, p) for k, p in enumerate(pairs)]
    if trend is not None and len(pairs) > 1:
        body.append(_trend_section(trend))
    if extra_figures:
        body.append(_extra_sections(extra_figures))
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )


def check_report_dir(out_dir: str | Path, force: bool = False) -> Path:
    """The report folder if the report may be written there: its parent exists, and it holds no
    ``index.html`` unless ``force``.

    Parameters
    ----------
    out_dir : str or Path
        The report folder (created later if missing).
    force : bool
        Allow replacing an existing ``index.html``.

    Returns
    -------
    Path
        ``out_dir`` as a Path.

    Raises
    ------
    InputError
        ``out_dir`` is a file, its parent is missing, or it holds a page without ``force``.
    """
    d = Path(out_dir)
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: exists and is not a folder (--report / --out expects a folder)")
    if not d.exists() and not d.parent.is_dir():
        raise InputError(f"{d}: parent folder {d.parent} does not exist")
    if (d / "index.html").exists() and not force:
        raise InputError(f"{d / 'index.html'}: exists; use --force to replace it")
    return d


def write_report(
    validation: Any,
    out_dir: str | Path,
    extra_figures: Sequence[ReportFigure] = (),
    force: bool = False,
    title: str = "aetool validation report",
) -> Path:
    """Write ``out_dir/index.html`` atomically (temporary file and ``os.replace``).

    Parameters
    ----------
    validation : ValidationResult or ValidationSet
        From :func:`aetool.validate`.
    out_dir : str or Path
        Report folder; created if missing (its parent must exist).
    extra_figures : sequence of ReportFigure
        Further figures, each group in a section of its own.
    force : bool
        Replace an existing ``index.html``.
    title : str
        Page title.

    Returns
    -------
    Path
        The written ``index.html``.

    Raises
    ------
    InputError
        If the page exists and ``force`` is false (nothing is written then), or the folder
        cannot hold it (see :func:`check_report_dir`).
    """
    d = check_report_dir(out_dir, force)
    page = render(validation, extra_figures, title)
    d.mkdir(exist_ok=True)
    target = d / "index.html"
    fd, tmp = tempfile.mkstemp(prefix=".index.", suffix=".html.tmp", dir=d)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(page)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
