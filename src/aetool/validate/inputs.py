"""The two sides of a validation, read and checked: a model run (RUN.h5) and a processed recording.

Both are put on the same convention — crank angle 0–720° per cycle, combustion TDC at 360°.
The recording's TDC offset is already applied by the crank decoding of ``aetool process``; the
solver writes its crank angle in that convention. Every check raises
:class:`aetool.errors.InputError` with one line naming the file and the key.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import InputError
from aetool.signal.angle import CycleMatrix
from aetool.signal.events import EventSettings

#: preferred model groups, in order, when ``model`` is not given
MODEL_PREFERENCE = ("improved2", "original")
#: asperity-friction datasets, in order of preference: the liner-side force (what an AE sensor
#: on the liner sees) where the model writes it, else the force on the ring
ASPERITY_DATASETS = ("F_asperity_liner_N", "F_asperity_N")


@dataclass(frozen=True)
class OperatingPoint:
    """Nominal engine speed (rpm) and brake torque (N·m); ``None`` where unknown."""

    rpm: float | None
    torque_Nm: float | None

    def matches(self, other: OperatingPoint) -> bool:
        """Same nominal point: speeds within 0.5 rpm and torques within 0.05 N·m.

        Parameters
        ----------
        other : OperatingPoint
            The point to compare with.

        Returns
        -------
        bool
            True when both points are fully known and agree; False if either has an unknown
            speed or torque.
        """
        if (
            self.rpm is None
            or self.torque_Nm is None
            or other.rpm is None
            or other.torque_Nm is None
        ):
            return False
        return abs(self.rpm - other.rpm) <= 0.5 and abs(self.torque_Nm - other.torque_Nm) <= 0.05

    def label(self) -> str:
        """The point for messages.

        Returns
        -------
        str
            E.g. ``"1800 rpm / 40 N·m"``, ``?`` for an unknown speed or torque.
        """

        def f(v: float | None, unit: str) -> str:
            return "?" if v is None else f"{v:g} {unit}"

        return f"{f(self.rpm, 'rpm')} / {f(self.torque_Nm, 'N·m')}"


@dataclass(frozen=True)
class ModelRun:
    """The predicted side: one model group of a RUN.h5.

    Attributes
    ----------
    path : Path
    model : str
        The group name (``original``, ``improved1``, ``improved2``).
    crank_deg : ndarray
        Crank angle of each step, deg (0–720, TDC 360).
    friction_asperity_N : ndarray
        Magnitude of the asperity friction force, N (from ``dataset``).
    dataset : str
        Which dataset ``friction_asperity_N`` came from.
    series : dict
        Every other per-step dataset of the group (``hmin_m``, ``F_viscous_N``, ...), SI units.
    case_name, op, step_deg
        The case, its operating point, the crank step.
    slap_deg : tuple of float
        Crank angles of the piston-slap impacts the liner model predicts (improved models;
        empty otherwise).
    """

    path: Path
    model: str
    crank_deg: np.ndarray
    friction_asperity_N: np.ndarray
    dataset: str
    series: dict[str, np.ndarray]
    case_name: str
    op: OperatingPoint
    step_deg: float
    slap_deg: tuple[float, ...] = ()


def _case_op(path: Path, text: str) -> OperatingPoint:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: attribute 'case_toml' is not valid TOML ({exc})") from None
    eng = data.get("engine", {})
    rpm, torque = eng.get("rpm"), eng.get("torque_Nm")
    for key, value in (("rpm", rpm), ("torque_Nm", torque)):
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise InputError(f"{path}: case_toml [engine] {key} = {value!r}: expected a number")
    return OperatingPoint(float(rpm), float(torque))


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def load_run(path: str | Path, model: str | None = None) -> ModelRun:
    """Read one model group of an aetool RUN.h5.

    Parameters
    ----------
    path : str or Path
        RUN.h5 written by ``aetool simulate``.
    model : str, optional
        Model group; default ``improved2`` if the file has it, else ``original``.

    Returns
    -------
    ModelRun
        The group's crank grid [°], |asperity friction| [N] (liner side where written), its
        other per-step series, the case name, operating point and step [°], and the predicted
        piston-slap angles.

    Raises
    ------
    InputError
        Not an HDF5 file, not an aetool run (``format`` attribute), no such model group, no
        asperity-friction dataset, or no operating point in the case.
    """
    import h5py

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such RUN.h5 file")
    try:
        h5 = h5py.File(p, "r")
    except OSError:
        raise InputError(
            f"{p}: not an HDF5 file (expected a RUN.h5 from aetool simulate)"
        ) from None
    with h5:
        fmt = _text(h5.attrs.get("format", ""))
        if fmt != "aetool-run":
            got = "missing" if "format" not in h5.attrs else repr(fmt)
            raise InputError(
                f"{p}: attribute 'format' is {got}; expected 'aetool-run' (a RUN.h5 from aetool simulate)"
            )
        try:
            models = json.loads(_text(h5.attrs.get("models", "[]")))
        except json.JSONDecodeError:
            models = []
        models = [m for m in models if m in h5] or [k for k in h5 if isinstance(h5[k], h5py.Group)]
        if model is None:
            model = next(
                (m for m in MODEL_PREFERENCE if m in models), models[0] if models else "original"
            )
        if model not in h5 or not isinstance(h5[model], h5py.Group):
            raise InputError(f"{p}: no model group '/{model}' (has {', '.join(models) or 'none'})")
        g = h5[model]
        if "crank_deg" not in g:
            raise InputError(f"{p}: /{model} has no dataset 'crank_deg'")
        dataset = next((d for d in ASPERITY_DATASETS if d in g), None)
        if dataset is None:
            raise InputError(
                f"{p}: /{model} has no asperity-friction output (dataset 'F_asperity_N')"
            )
        series = {
            k: np.asarray(g[k][()], dtype=np.float64)
            for k in g
            if isinstance(g[k], h5py.Dataset) and g[k].ndim == 1 and g[k].dtype.kind in "fiub"
        }
        text = _text(g.attrs.get("case_toml", h5.attrs.get("case_toml", "")))
        if not text:
            raise InputError(f"{p}: attribute 'case_toml' is missing (no operating point)")
        op = _case_op(p, text)
        case_name = _text(h5.attrs.get("case_name", p.stem))
        try:
            slaps = tuple(
                float(a) for a in json.loads(_text(g.attrs.get("setting_liner_impacts_deg", "[]")))
            )
        except (ValueError, TypeError):
            slaps = ()
    crank = series.pop("crank_deg")
    force = np.abs(series[dataset])
    if crank.size < 8 or not np.all(np.diff(crank) > 0) or crank[0] < 0 or crank[-1] > 720:
        raise InputError(f"{p}: /{model}/crank_deg is not an increasing crank angle in 0–720°")
    if not np.isfinite(force).any():
        raise InputError(f"{p}: /{model}/{dataset} holds no finite value")
    step = float(np.median(np.diff(crank)))
    return ModelRun(p, model, crank, force, dataset, series, case_name, op, step, slaps)


@dataclass(frozen=True)
class MeasuredAE:
    """The measured side: what ``aetool process`` stored for one recording.

    Attributes
    ----------
    store, recording_id : Path, str
    ae : CycleMatrix
        AE RMS per crank-angle bin, cycles × bins (0–720°, TDC 360).
    event_settings : EventSettings
        The signal path's event settings (windows, baseline, detection threshold, bootstrap).
    op : OperatingPoint
        The recording's nominal operating point (channel map ``[engine]``).
    channel : str
        The AE channel's name.
    stft : dict or None
        The stored STFT product (``angle_deg``, ``freqs_hz``, ``mean_psd``, settings).
    rpm_mean : float
        Mean speed measured by the crank decoding, rpm.
    """

    store: Path
    recording_id: str
    ae: CycleMatrix
    event_settings: EventSettings
    op: OperatingPoint
    channel: str
    stft: dict[str, Any] | None
    rpm_mean: float
    fs_hz: float


def recording_ops(store: str | Path) -> dict[str, OperatingPoint]:
    """Recording id → nominal operating point, for every recording of a store (no data read).

    Parameters
    ----------
    store : str or Path
        An aetool recording store.

    Returns
    -------
    dict of str to OperatingPoint
        Nominal speed [rpm] and torque [N·m] of each recording, None where the channel map
        gave none.
    """
    from aetool.store import open_store

    def num(v: Any) -> float | None:
        return None if v is None else float(v)

    with open_store(store) as s:
        return {
            rid: OperatingPoint(num(r.rpm), num(r.torque_Nm))
            for rid, r in ((i, s.recording(i)) for i in s.ids)
        }


def load_measured(store: str | Path, rec_id: str | None = None) -> MeasuredAE:
    """Read the processed AE of one recording of a store.

    Parameters
    ----------
    store : str or Path
        An aetool recording store, processed by ``aetool process``.
    rec_id : str, optional
        Recording id; default the store's only recording.

    Returns
    -------
    MeasuredAE
        The AE RMS per crank-angle bin and cycle, the event settings, the operating point,
        the STFT product and the measured mean speed [rpm].

    Raises
    ------
    InputError
        No such recording, or the recording has not been processed (run ``aetool process``).
    """
    from aetool.store import open_store

    store = Path(store)
    with open_store(store) as s:
        rec = s.recording(rec_id)
        tree = s.processed(rec.id)
        if "ae_rms" not in tree or "events" not in tree:
            raise InputError(
                f"{store}: recording {rec.id!r} is not processed (no /recordings/{rec.id}/processed); "
                f"run `aetool process {store}` first"
            )
        ae_channel = next((c for c in rec.channels.values() if c.role == "ae"), None)
    t = tree["ae_rms"]
    ae = CycleMatrix(
        np.asarray(t["values"], dtype=np.float64),
        np.asarray(t["angle_deg"], dtype=np.float64),
        np.asarray(t["cycles"]),
        str(t.get("quantity", "AE RMS")),
        str(t.get("unit", "")),
        float(t["bin_deg"]),
    )
    st = dict(tree["events"].get("settings", {}))
    st["windows"] = tuple(tuple(w) for w in st.get("windows", ()))
    settings = EventSettings(**st)
    stft = tree.get("stft")
    summary = tree.get("summary", {})
    return MeasuredAE(
        store,
        rec.id,
        ae,
        settings,
        OperatingPoint(
            None if rec.rpm is None else float(rec.rpm),
            None if rec.torque_Nm is None else float(rec.torque_Nm),
        ),
        ae_channel.name if ae_channel else "",
        stft,
        float(summary.get("rpm_mean", np.nan)),
        float(ae_channel.fs_hz) if ae_channel else float("nan"),
    )
