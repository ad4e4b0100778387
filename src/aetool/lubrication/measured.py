"""Cylinder pressure for the solver from a bench recording in the store.

The recording's pressure channel is put on the crank-angle grid (anti-aliased, 1° by default)
with the recording's own crank angle, averaged over its complete cycles, and handed to the
solver as one cycle of absolute pressure (:func:`aetool.engine.pressure.from_trace`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import InputError

#: pressure units a channel may carry, to Pa
_TO_PA = {"pa": 1.0, "kpa": 1e3, "bar": 1e5, "mbar": 1e2, "mpa": 1e6, "psi": 6894.757293168}


def pressure_from_store(
    store_path: str | Path, rec_id: str | None = None, bin_deg: float = 1.0
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Cycle-averaged cylinder pressure of a stored recording.

    Parameters
    ----------
    store_path
        The aetool store.
    rec_id
        Recording id (the only one if the store holds one).
    bin_deg
        Crank-angle grid, degrees (must divide 720).

    Returns
    -------
    crank_deg, p_Pa, info
        Bin centres (0–720°, combustion TDC at 360°), absolute pressure in Pa (mean over the
        complete cycles), and what was used (recording, channel, cycles, peak).

    Raises
    ------
    InputError
        No pressure channel, a unit that is not a pressure, or a crank angle that cannot be
        decoded (the messages of :func:`aetool.signal.crank.crank_angle`).
    """
    from aetool.signal.angle import cycles
    from aetool.store import open_store

    with open_store(store_path) as store:
        recording = store.recording(rec_id)
        channel = recording.channel("pressure")
        unit = channel.unit.strip().lower()
        if unit not in _TO_PA:
            raise InputError(
                f"recording {recording.id!r} channel {channel.name!r}: unit {channel.unit!r} is not a "
                f"pressure (expected one of {', '.join(sorted(_TO_PA))})"
            )
        matrix = cycles(recording, channel=channel.name, bin_deg=bin_deg)
        mean = np.nanmean(matrix.values, axis=0) * _TO_PA[unit]
        info = {
            "recording": recording.id,
            "channel": channel.name,
            "cycles": int(matrix.values.shape[0]),
            "bin_deg": float(bin_deg),
            "peak_bar": float(np.nanmax(mean) / 1e5),
            "peak_deg": float(matrix.angle_deg[int(np.nanargmax(mean))]),
            "source_sha256": recording.source_sha256,
        }
    if not np.all(np.isfinite(mean)):
        raise InputError(
            f"recording {info['recording']!r}: pressure has empty crank-angle bins at {bin_deg:g}°"
        )
    return np.asarray(matrix.angle_deg, dtype=float), mean, info
