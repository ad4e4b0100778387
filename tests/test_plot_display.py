"""Every ``.plot()`` shows exactly once in a Jupyter notebook, last line of its cell or not.

A real kernel (ipykernel, inline backend) executes a generated notebook through nbclient, on a
store written by the bench simulator; each cell's outputs are counted.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import aetool
from aetool.cli import main
from support import REPO

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

CASE = REPO / "simulations" / "qch1125_1000rpm_10Nm.toml"
SRC = Path(aetool.__file__).resolve().parents[1]
GAIN_DB = 40.0

SETUP = f"""
import aetool
from aetool.signal.denoise import wavelet_mra
from aetool.signal.pipeline import run
store = aetool.open_store({{store!r}})
rec = store.recording("run1")
crank = rec.crank_angle()
hp = rec.highpass(cutoff_hz=100e3, order=4)
ae = hp.cycles(crank=crank)
spec = rec.stft(crank=crank)
proc = run(rec, progress=False)
mra = wavelet_mra(rec.channel("ae").values(0, 4096), rec.channel("ae").fs_hz)
sim = aetool.simulate({str(CASE)!r}, step_deg=4, nodes=41)
wear = __import__("aetool.validate.wear_plot", fromlist=["wear_figure"])
"""

PLOTS = {
    "crank": "crank.plot()",
    "spectrogram_time": "spec.plot()",
    "spectrogram_angle": "spec.plot(axis='angle')",
    "cycles": "ae.plot()",
    "events": "proc.plot()",
    "events_gain": f"proc.plot(gain_dB={GAIN_DB})",
    "wavelet_mra": "mra.plot()",
    "simulation": "sim.plot()",
    "wear": f"wear.wear_figure({str(CASE)!r})",
}


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("nb")
    wav = d / "run1.wav"
    assert main(["synth", "-o", str(wav), "--format", "wav", "--cycles", "6"]) == 0
    cmap = d / "run1.channels.toml"
    # the AE channel's preamplifier gain, which the display turns into dB_AE
    text = cmap.read_text().replace(
        '[channels.ae]\nsource = "AE"\n', f'[channels.ae]\nsource = "AE"\ngain_dB = {GAIN_DB}\n'
    )
    assert "gain_dB" in text
    cmap.write_text(text)
    out = d / "bench.h5"
    assert main(["ingest", str(wav), "-o", str(out), "--channels", str(cmap)]) == 0
    assert main(["process", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def executed(store, tmp_path_factory):
    """The notebook, executed: a dict cell label -> outputs."""
    kernels = tmp_path_factory.mktemp("jupyter") / "kernels" / "aetool-test"
    kernels.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "aetool test",
        "language": "python",
        "env": {"PYTHONPATH": str(SRC), "AETOOL_PROGRESS": "0"},
    }
    (kernels / "kernel.json").write_text(json.dumps(spec))
    cells: list[tuple[str, str]] = [("setup", SETUP.format(store=str(store)))]
    for name, call in PLOTS.items():
        cells.append((f"{name}:last", call))
        cells.append((f"{name}:not_last", f"fig = {call}\nn_axes = len(fig.axes)"))
        cells.append((f"{name}:semicolon", f"{call};"))
        # the figure thrown away and the collector run before the cell ends
        cells.append((f"{name}:discarded", f"{call}\nimport gc\n_ = gc.collect()"))
        cells.append((f"{name}:nothing", "n_axes"))  # no figure made here: none may show
    cells.append(("type", "type(fig).__module__ + '.' + type(fig).__name__"))
    cells.append(("html_raw", "rec"))
    cells.append(("html_hp", "hp"))
    cells.append(("html_channel", "hp.channel('ae')"))
    cells.append(("html_store", "store"))
    cells.append(("html_proc", "proc"))
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(src) for _, src in cells])
    mp = pytest.MonkeyPatch()
    # the test process runs with Agg; the kernel must pick its own (inline) backend
    mp.delenv("MPLBACKEND", raising=False)
    mp.setenv("JUPYTER_PATH", str(kernels.parent.parent))
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="aetool-test").execute()
    finally:
        mp.undo()
    return {label: cell.outputs for (label, _), cell in zip(cells, nb.cells)}


def _images(outputs) -> int:
    return sum("image/png" in o.get("data", {}) for o in outputs)


def _errors(outputs) -> list[str]:
    return [f"{o.ename}: {o.evalue}" for o in outputs if o.output_type == "error"]


@pytest.mark.parametrize("name", list(PLOTS))
@pytest.mark.parametrize("where", ["last", "not_last", "semicolon", "discarded"])
def test_each_plot_shows_exactly_once(executed, name, where):
    outputs = executed[f"{name}:{where}"]
    assert not _errors(outputs)
    assert _images(outputs) == 1, [o.output_type for o in outputs]


@pytest.mark.parametrize("name", list(PLOTS))
def test_no_figure_shows_again_later(executed, name):
    assert not _errors(executed[f"{name}:nothing"])
    assert _images(executed[f"{name}:nothing"]) == 0


def test_plot_returns_a_matplotlib_figure(executed):
    (out,) = executed["type"]
    assert out["data"]["text/plain"].strip("'") == "matplotlib.figure.Figure"


def test_html_shows_what_was_applied(executed):
    raw = executed["html_raw"][0]["data"]["text/html"]
    hp = executed["html_hp"][0]["data"]["text/html"]
    assert "processing applied: none" in raw and "as recorded" in raw
    assert "highpass" in hp and "cutoff_hz=100000.0" in hp and "none (raw" not in hp
    assert f"gain {GAIN_DB:g} dB" in raw
    ch = executed["html_channel"][0]["data"]["text/html"]
    assert "Channel ae" in ch and "samples" in ch
    st = executed["html_store"][0]["data"]["text/html"]
    assert "SNR [dB]" in st and "dB_AE" in st and "run1" in st
    proc = executed["html_proc"][0]["data"]["text/html"]
    assert "SNR [dB]" in proc and "amplitude [V]" in proc and "highpass" in proc
    assert not any(_errors(executed[k]) for k in executed if k.startswith("html"))


# ---------------------------------------------------------------------- without a kernel


def test_db_ae_matches_vallenae():
    conversion = pytest.importorskip("vallenae.features.conversion")
    from aetool._plotting import amplitude_text, db_ae

    for volts, gain in ((0.2768, 40.0), (1e-3, 0.0), (5.0, 34.0)):
        at_sensor = volts / 10 ** (gain / 20)
        assert db_ae(volts, "V", gain) == pytest.approx(conversion.amplitude_to_db(at_sensor))
    assert db_ae(276.8, "mV", 40.0) == pytest.approx(db_ae(0.2768, "V", 40.0))
    assert db_ae(1.0, "bar", 40.0) is None and db_ae(0.0, "V", 40.0) is None
    assert amplitude_text(0.2768, "V", 40.0) == "0.2768 V (68.8 dB_AE)"
    assert amplitude_text(0.2768, "V") == "0.2768 V"


def test_channel_map_gain_key():
    from aetool.channelmap import gain_dB_of, parse_channel_map
    from aetool.errors import InputError

    text = '[channels.ae]\nsource = "AE"\nunit = "V"\ngain_dB = 34\n[channels.x]\nsource = 1\n'
    cmap = parse_channel_map(text)
    assert [c.gain_dB for c in cmap.channels] == [34.0, None]
    assert gain_dB_of(text) == 34.0 and gain_dB_of("") is None
    with pytest.raises(
        InputError, match=r"\[channels.ae\] gain_dB = 'high': expected a finite number"
    ):
        parse_channel_map('[channels.ae]\nsource = "AE"\ngain_dB = "high"\n')
    with pytest.raises(InputError, match=r"\[channels.ae\] gain_dB = 1e\+300"):
        parse_channel_map('[channels.ae]\nsource = "AE"\ngain_dB = 1e300\n')


def test_spectrogram_angle_plot_skips_segments_without_angle():
    import numpy as np

    from aetool.errors import InputError
    from aetool.signal.spectral import Spectrogram

    n = 40
    angle = np.linspace(300.0, 900.0, n)
    angle[:3] = np.nan  # before the first resolved tooth
    angle[-2:] = np.nan
    sp = Spectrogram(
        power=np.ones((5, n)),
        freqs_hz=np.linspace(0, 4e5, 5),
        times_s=np.arange(n) * 1e-3,
        fs_hz=1e6,
        nperseg=8,
        hop=8,
        window="hann",
        unit="V",
        angle_deg=angle,
    )
    fig = sp.plot(axis="angle")
    (mesh,) = fig.axes[0].collections
    assert mesh.get_array().shape == (5, n - 5)
    lo, hi = fig.axes[0].get_xlim()
    assert lo < np.nanmin(angle) < np.nanmax(angle) < hi
    assert fig.axes[0].get_xlabel().startswith("crank angle")
    with pytest.raises(InputError, match="segments have a crank angle"):
        Spectrogram(**{**sp.__dict__, "angle_deg": np.full(n, np.nan)}).plot(axis="angle")


def test_scripts_get_a_plain_figure_that_saves(tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from aetool._plotting import new_figure

    before = plt.get_fignums()
    fig, (a, _) = new_figure(2, 1, figsize=(4, 3), sharex=True)
    a.plot([0, 1], [0, 1])
    assert isinstance(fig, Figure) and plt.get_fignums() == before  # nothing left in pyplot
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
