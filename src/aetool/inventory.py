"""The campaign index: one table row per recording over a store or a folder of stores.

A bench campaign leaves many stores (and sweep output folders) on disk; this module lists
what they hold as one tidy :class:`pandas.DataFrame` — store, recording id, operating point,
duration, sample rate, channels and processing state — for ``aetool info PATH --json`` /
``--parquet OUT.parquet`` and for notebooks (:func:`campaign_index`).

Validation (``aetool validate``) writes no scores into a store (only an HTML report), so the
table carries what ``aetool process`` stored: for each event window its detection, peak angle,
amplitude and SNR.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from aetool.errors import InputError, StoreError

if TYPE_CHECKING:
    import pandas as pd

#: name of a sweep's summary table (``aetool.campaign.ledger.SUMMARY``, spelt out here so that
#: indexing a folder does not import the campaign machinery)
SWEEP_SUMMARY = "summary.parquet"
#: the columns every index has, in this order (event and ``engine.*`` columns follow)
COLUMNS = (
    "kind",
    "store",
    "layout",
    "id",
    "model",
    "format",
    "source",
    "start_time",
    "rpm",
    "torque_Nm",
    "duration_s",
    "fs_hz",
    "n_channels",
    "channels",
    "generation",
    "processed",
    "processed_generation",
    "processed_current",
    "processed_at",
    "cycles",
    "rpm_measured",
)


def _number(value: Any) -> float | None:
    if isinstance(value, bool | np.bool_):
        return None
    if isinstance(value, int | float | np.integer | np.floating) and np.isfinite(value):
        return float(value)
    return None


def _event_columns(summary: dict[str, Any]) -> dict[str, Any]:
    """Columns for each event window ``process`` evaluated (``event_<lo>_<hi>_...``)."""
    out: dict[str, Any] = {}
    events = summary.get("events")
    if not isinstance(events, list):
        return out
    for event in events:
        if not isinstance(event, dict):
            continue
        window = event.get("window_deg")
        if not (
            isinstance(window, list)
            and len(window) == 2
            and all(_number(w) is not None for w in window)
        ):
            continue
        key = f"event_{float(window[0]):g}_{float(window[1]):g}"
        detected = event.get("detected")
        out[f"{key}_detected"] = bool(detected) if isinstance(detected, bool) else None
        out[f"{key}_peak_deg"] = _number(event.get("peak_deg"))
        out[f"{key}_amplitude"] = _number(event.get("amplitude"))
        out[f"{key}_snr_dB"] = _number(event.get("snr_db"))
    return out


def store_rows(path: str | Path) -> list[dict[str, Any]]:
    """One row per recording of one store (either layout).

    Parameters
    ----------
    path : str or pathlib.Path
        The store (in the linked layout: its index file).

    Returns
    -------
    list of dict
        Per recording: ``store``, ``layout``, ``id``, ``format``, ``source``, ``start_time``,
        ``rpm`` [1/min], ``torque_Nm`` [N m], ``duration_s`` [s] (longest channel),
        ``fs_hz`` [Hz] (the AE channel's rate, else the highest), ``n_channels``, ``channels``
        (``name (role)`` list as text), ``generation``, ``processed`` (products exist),
        ``processed_generation`` (the generation the products were written for, where the
        layout records it), ``processed_current`` (they belong to the recording as it is now),
        ``processed_at`` (time of the last processing step), ``cycles``, ``rpm_measured``
        [1/min] (mean speed the crank angle gave), the event columns and ``engine.<key>`` for
        the rest of the channel map's ``[engine]`` table.
    """
    from aetool.store import GENERATION_ATTR, _decode_attr, describe, open_store, read_tree

    rows = []
    with open_store(path) as store:
        layout = "linked" if store.linked else "single-file"
        try:
            for rec_id in store.ids:
                d = describe(store, rec_id)
                g = store._group(rec_id)
                chans = d["channels"]
                ae = [c["fs_hz"] for c in chans if c["role"] == "ae"]
                engine = _decode_attr(g.attrs.get("engine", "{}"))
                generation = store.generation(rec_id)
                processed = bool(d["processed"])
                proc_generation = None
                if processed:
                    # a linked store's product part records the generation it was written for;
                    # a single-file store's products are dropped with their recording, so
                    # they always belong to it
                    value = store._processed[rec_id].file.attrs.get(GENERATION_ATTR)
                    if store.linked and isinstance(value, int | np.integer):
                        proc_generation = int(value)
                # only the summary group and the history: the products' arrays (spectrogram,
                # angle-binned AE) are not read, so indexing a campaign stays quick
                products = store._processed.get(rec_id)
                summary = {}
                history: Any = []
                if products is not None:
                    if isinstance(products.get("summary"), h5py.Group):
                        summary = read_tree(products["summary"])
                    history = _decode_attr(products.attrs.get("history", "[]"))
                times = (
                    [h.get("time") for h in history if isinstance(h, dict)]
                    if isinstance(history, list)
                    else []
                )
                row: dict[str, Any] = {
                    "kind": "recording",
                    "store": str(path),
                    "layout": layout,
                    "id": rec_id,
                    "model": None,
                    "format": d["format"],
                    "source": d["source"],
                    "start_time": d["start_time"],
                    "rpm": d["rpm"],
                    "torque_Nm": d["torque_Nm"],
                    "duration_s": max((c["samples"] / c["fs_hz"] for c in chans), default=None),
                    "fs_hz": (ae[0] if ae else max((c["fs_hz"] for c in chans), default=None)),
                    "n_channels": len(chans),
                    "channels": ", ".join(f"{c['name']} ({c['role']})" for c in chans),
                    "generation": generation,
                    "processed": processed,
                    "processed_generation": proc_generation,
                    "processed_current": processed
                    and (proc_generation is None or proc_generation == generation),
                    "processed_at": str(times[-1]) if times and times[-1] else None,
                    "cycles": int(c) if (c := _number(summary.get("cycles"))) is not None else None,
                    "rpm_measured": _number(summary.get("rpm_mean")),
                    **_event_columns(summary),
                }
                if isinstance(engine, dict):
                    for key, value in sorted(engine.items()):
                        if key not in ("rpm", "torque_Nm") and isinstance(
                            value, str | int | float | bool
                        ):
                            row[f"engine.{key}"] = value
                rows.append(row)
        except InputError:
            raise
        except (KeyError, ValueError, TypeError, OSError, RuntimeError) as exc:
            raise StoreError(
                f"{path}: damaged attributes ({' '.join(str(exc).split())[:200]})"
            ) from None
    return rows


def sweep_rows(folder: str | Path) -> list[dict[str, Any]]:
    """One row per point and model of a sweep output folder (its ``summary.parquet``).

    Parameters
    ----------
    folder : str or pathlib.Path
        The sweep's output folder (``aetool simulate --sweep ... -o OUTDIR``).

    Returns
    -------
    list of dict
        ``kind = "simulation"``, ``store`` (the folder), ``id`` (point id), ``model``,
        ``rpm`` [1/min] and ``torque_Nm`` [N m] where the sweep varied ``engine.rpm`` /
        ``engine.torque_Nm``, then the summary's own columns (varied case keys in the case
        file's units, metrics in SI units, ``status``).
    """
    import pandas as pd

    path = Path(folder) / SWEEP_SUMMARY
    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises its own types for a damaged file
        raise InputError(
            f"{path}: cannot be read as a sweep summary ({' '.join(str(exc).split())[:200]})"
        ) from None
    if "point_id" not in frame.columns:
        raise InputError(f"{path}: has no 'point_id' column, so it is not a sweep summary")
    rows = []
    for record in frame.to_dict("records"):
        row: dict[str, Any] = {
            "kind": "simulation",
            "store": str(folder),
            "id": str(record.pop("point_id")),
            "model": record.pop("model", None),
            "rpm": _number(record.get("engine.rpm")),
            "torque_Nm": _number(record.get("engine.torque_Nm")),
        }
        row.update(record)
        rows.append(row)
    return rows


def _is_store_file(path: Path) -> bool:
    """Whether an HDF5 file says it is an aetool store (a part file or a run file does not)."""
    from aetool.store import SCHEMA_ATTR

    try:
        if not h5py.is_hdf5(path):
            return False
        with h5py.File(path, "r") as f:
            return SCHEMA_ATTR in f.attrs
    except (OSError, ValueError, RuntimeError):
        return False


def find_stores(folder: str | Path) -> tuple[list[Path], list[Path]]:
    """The stores and sweep output folders under a folder, recursively.

    A linked store's parts folder (``<store>.d`` beside its index) is not searched; hidden
    files and folders (temporaries, locks) are skipped; symlinked folders are not followed.

    Parameters
    ----------
    folder : str or pathlib.Path
        Where to look.

    Returns
    -------
    tuple of list of pathlib.Path
        The store files (``*.h5`` with the aetool store attribute) and the folders holding a
        ``summary.parquet``, each sorted.
    """
    stores: list[Path] = []
    sweeps: list[Path] = []
    for here, dirs, files in os.walk(folder):
        names = set(files)
        dirs[:] = sorted(
            d
            for d in dirs
            if not d.startswith(".") and not (d.endswith(".d") and d[: -len(".d")] in names)
        )
        if SWEEP_SUMMARY in names:
            sweeps.append(Path(here))
        for name in sorted(names):
            p = Path(here) / name
            if name.endswith(".h5") and not name.startswith(".") and _is_store_file(p):
                stores.append(p)
    return sorted(stores), sorted(sweeps)


def campaign_index(path: str | Path, skipped: list[dict[str, str]] | None = None) -> pd.DataFrame:
    """A tidy table of every recording in a store, or in every store under a folder.

    Parameters
    ----------
    path : str or pathlib.Path
        An aetool store, or a folder searched recursively for stores and sweep output folders
        (:func:`find_stores`).
    skipped : list or None
        When given, stores under a folder that cannot be read are appended to it as
        ``{"path", "reason"}`` (and reported on stderr) instead of failing the whole index;
        ``None`` makes such a store an error.

    Returns
    -------
    pandas.DataFrame
        One row per recording (``kind = "recording"``; columns as in :func:`store_rows`) and
        one per sweep point and model (``kind = "simulation"``, :func:`sweep_rows`), columns
        starting with :data:`COLUMNS`. Units are in the column names or documented there
        (``rpm`` 1/min, ``torque_Nm`` N m, ``duration_s`` s, ``fs_hz`` Hz).

    Raises
    ------
    InputError
        ``path`` does not exist, or is neither a folder nor a readable store (one line).
    """
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such store or folder")
    rows: list[dict[str, Any]] = []
    if path.is_dir():
        stores, sweeps = find_stores(path)
        found = [(store_rows, p) for p in stores] + [(sweep_rows, p) for p in sweeps]
        for rows_of, found_path in found:
            try:
                rows += rows_of(found_path)
            except InputError as exc:
                if skipped is None:
                    raise
                skipped.append({"path": str(found_path), "reason": str(exc)})
                print(f"aetool: skipped {exc}", file=sys.stderr)
    else:
        rows = store_rows(path)
    frame = pd.DataFrame(rows)
    for column in COLUMNS:
        if column not in frame.columns:
            frame[column] = None
    first = list(COLUMNS)
    frame = frame[first + [c for c in frame.columns if c not in first]]
    # nullable types: a column missing for some rows (a simulation has no channels) stays typed
    for column in ("generation", "n_channels", "processed_generation", "cycles"):
        frame[column] = frame[column].astype("Int64")
    for column in (
        "processed",
        "processed_current",
        *(c for c in frame.columns if c.endswith("_detected")),
    ):
        frame[column] = frame[column].astype("boolean")
    return frame.reset_index(drop=True)


def check_parquet_target(out: str | Path, force: bool = False) -> Path:
    """Refuse a Parquet output that cannot or must not be written (before any work is done).

    Parameters
    ----------
    out : str or pathlib.Path
        The Parquet file to write.
    force : bool
        Whether an existing file may be replaced.

    Returns
    -------
    pathlib.Path
        ``out`` as a Path.
    """
    out = Path(out)
    if out.is_dir():
        raise InputError(f"{out}: is a folder; --parquet expects a file name")
    if not out.parent.is_dir():
        raise InputError(f"{out}: folder {out.parent} does not exist")
    if out.exists() and not force:
        raise InputError(f"{out}: exists; use --force to replace it")
    return out


def write_parquet(frame: pd.DataFrame, out: str | Path, force: bool = False) -> Path:
    """Write an index as Parquet atomically (temporary file beside it, then ``os.replace``).

    Parameters
    ----------
    frame : pandas.DataFrame
        The index (:func:`campaign_index`).
    out : str or pathlib.Path
        The Parquet file to write.
    force : bool
        Replace an existing file (otherwise it is an error and nothing is written).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import uuid

    out = check_parquet_target(out, force)
    tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        frame.to_parquet(tmp, index=False)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return out


def records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    """The index's rows as JSON-ready dicts (NaN and missing values become ``None``).

    Parameters
    ----------
    frame : pandas.DataFrame
        The index (:func:`campaign_index`).

    Returns
    -------
    list of dict
        One dict per row, column name to value.
    """
    import pandas as pd

    out = []
    for row in frame.astype(object).to_dict("records"):
        clean: dict[str, Any] = {}
        for key, value in row.items():
            if np.ndim(value) == 0 and pd.isna(value):  # None, NaN, pandas.NA, NaT
                clean[key] = None
            elif isinstance(value, np.generic):
                clean[key] = value.item()
            else:
                clean[key] = value
        out.append(clean)
    return out
