"""The sweep's output directory: its guard against overwriting, the ledger and the summary.

Layout of OUTDIR::

    sweep.json        the ledger: sweep and case files with their SHA-256, the varied keys,
                      every point's parameters and state (pending / done / error)
    points/<id>.h5    one RUN.h5 per point (written by the task that ran it)
    summary.parquet   one row per point and model (written when the sweep ends)

Only the client process writes ``sweep.json`` and ``summary.parquet``, always through a
temporary file and ``os.replace``. The part files, not the ledger, are what ``--resume``
trusts: each is verified before a point is skipped.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from aetool._version import __version__
from aetool.campaign.spec import Sweep
from aetool.errors import InputError

LEDGER = "sweep.json"
SUMMARY = "summary.parquet"
POINTS = "points"
LEDGER_FORMAT = "aetool-sweep"


def _atomic_write(path: Path, write: Any) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def has_results(out_dir: Path) -> bool:
    """Whether a directory holds results of a sweep (ledger, summary or part files).

    Parameters
    ----------
    out_dir : Path
        The directory.

    Returns
    -------
    bool
        True if ``sweep.json``, ``summary.parquet`` or any ``points/*.h5`` exists.
    """
    if (out_dir / LEDGER).exists() or (out_dir / SUMMARY).exists():
        return True
    points = out_dir / POINTS
    return points.is_dir() and any(points.glob("*.h5"))


def prepare_out_dir(out_dir: str | Path, sweep: Sweep, resume: bool, create: bool = True) -> Path:
    """Check (and create) the output directory before any point runs.

    Parameters
    ----------
    out_dir : str or Path
        OUTDIR; created if its parent exists.
    sweep : Sweep
        The sweep to be run into it.
    resume : bool
        Continue an earlier run of the same sweep in OUTDIR.
    create : bool
        Create OUTDIR and ``points/`` and remove stale temporary files; ``False`` only checks
        (nothing is written).

    Returns
    -------
    Path
        OUTDIR, with its ``points/`` folder, and no temporary files left by a killed run.

    Raises
    ------
    InputError
        OUTDIR is a file, its parent is missing, it holds results and ``resume`` is false
        (they are never overwritten), or ``resume`` is set and its ledger belongs to a
        different sweep file or base case.
    """
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise InputError(
            f"{p}: exists and is not a directory; expected the sweep's output directory"
        )
    if not p.exists():
        if not p.parent.is_dir():
            raise InputError(f"{p}: parent directory {p.parent} does not exist")
        if create:
            p.mkdir()
        else:
            return p
    elif has_results(p) and not resume:
        raise InputError(
            f"{p}: holds the results of an earlier sweep; use --resume to complete it, or choose "
            "another -o (results are never overwritten)"
        )
    ledger = p / LEDGER
    if resume and ledger.exists():
        try:
            old = json.loads(ledger.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{ledger}: cannot read the sweep ledger ({exc})") from None
        if not isinstance(old, dict) or old.get("format") != LEDGER_FORMAT:
            raise InputError(f"{ledger}: not an aetool sweep ledger; refusing to resume into {p}")
        if old.get("sweep_sha256") != sweep.sha256:
            raise InputError(
                f"{p}: was written by a sweep file with sha256 {str(old.get('sweep_sha256'))[:12]}..., "
                f"{sweep.path.name} has {sweep.sha256[:12]}...; --resume needs the same sweep file "
                "(choose another -o for a changed sweep)"
            )
        if old.get("case_sha256") != sweep.case_sha256:
            raise InputError(
                f"{p}: the base case {sweep.case_path.name} changed since this sweep was started; "
                "--resume would mix two cases (choose another -o)"
            )
    if create:
        (p / POINTS).mkdir(exist_ok=True)
        remove_stale_parts(p)
    return p


def remove_stale_parts(out_dir: Path) -> list[Path]:
    """Delete the temporary part files that a killed run or worker left in ``points/``.

    Call it only while no task of the sweep runs (before it starts, after it ends).

    Parameters
    ----------
    out_dir : Path
        The sweep's output directory.

    Returns
    -------
    list of Path
        The files removed.
    """
    stale = sorted((out_dir / POINTS).glob(".*.tmp*"))
    for f in stale:
        f.unlink(missing_ok=True)
    return stale


class Ledger:
    """The sweep's ledger ``sweep.json``, written only by the client, atomically.

    Parameters
    ----------
    out_dir : Path
        The sweep's output directory.
    sweep : Sweep
        The sweep.
    min_interval_s : float
        Least time between two writes of the ledger while points complete [s]; the final write
        always happens.
    """

    def __init__(self, out_dir: Path, sweep: Sweep, min_interval_s: float = 1.0) -> None:
        self.path = out_dir / LEDGER
        self.min_interval_s = min_interval_s
        self._last = 0.0
        now = datetime.now(UTC).isoformat(timespec="seconds")
        self.data: dict[str, Any] = {
            "format": LEDGER_FORMAT,
            "format_version": 1,
            "aetool_version": __version__,
            "name": sweep.name,
            "sweep_file": str(sweep.path.resolve()),
            "sweep_sha256": sweep.sha256,
            "case_file": str(sweep.case_path),
            "case_sha256": sweep.case_sha256,
            "keys": list(sweep.keys),
            "models": list(sweep.run.models),
            "created": now,
            "updated": now,
            "points": {
                pt.point_id: {"params": pt.params, "state": "pending"} for pt in sweep.points
            },
        }
        if self.path.exists():
            try:
                old = json.loads(self.path.read_text(encoding="utf-8"))
                self.data["created"] = old.get("created", now)
            except (OSError, ValueError):
                pass

    def mark(self, point_id: str, state: str, error: str = "") -> None:
        """Record a point's state and write the ledger if the last write is old enough.

        Parameters
        ----------
        point_id : str
            The point.
        state : str
            ``pending``, ``done``, ``kept`` (a part file from an earlier run) or ``error``.
        error : str
            The error message of a failed point.
        """
        entry = self.data["points"][point_id]
        entry["state"] = state
        if error:
            entry["error"] = error
        else:
            entry.pop("error", None)
        if time.monotonic() - self._last >= self.min_interval_s:
            self.write()

    def write(self) -> None:
        """Write the ledger now (temporary file + ``os.replace``)."""
        self.data["updated"] = datetime.now(UTC).isoformat(timespec="seconds")
        text = json.dumps(self.data, indent=1, default=str)

        def write(tmp: str) -> None:
            Path(tmp).write_text(text, encoding="utf-8")

        _atomic_write(self.path, write)
        self._last = time.monotonic()


def write_summary(out_dir: Path, frame: Any) -> Path:
    """Write ``summary.parquet`` atomically.

    Parameters
    ----------
    out_dir : Path
        The sweep's output directory.
    frame : pandas.DataFrame
        The summary (one row per point and model).

    Returns
    -------
    Path
        The written file.
    """
    path = out_dir / SUMMARY

    def write(tmp: str) -> None:
        frame.to_parquet(tmp, index=False)

    _atomic_write(path, write)
    return path


__all__ = [
    "LEDGER",
    "POINTS",
    "SUMMARY",
    "Ledger",
    "has_results",
    "prepare_out_dir",
    "remove_stale_parts",
    "write_summary",
]
