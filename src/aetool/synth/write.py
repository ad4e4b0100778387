"""Write a simulated recording in an acquisition format, with its channel map and truth.

Every file is written under a temporary name in the target folder and moved into place with
``os.replace`` (atomic on one file system), so an interrupted run never leaves a half file
under the final name. The channel map is derived by reading the written file back with the
format's own reader: whatever scaling and naming the format keeps (or drops) is measured,
not assumed, and a writer that does not round-trip the samples is caught here.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError, InputError
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader
from aetool.synth.core import SynthResult, channel_map_toml, synthesize

#: samples compared when measuring a format's scaling
_PROBE = 4096
#: fixed nominal start of every simulated recording (deterministic files)
START_TIME = datetime(2017, 6, 1, 9, 0, 0, tzinfo=UTC)


def _current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


def _atomic_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the user's usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_header(reader: FormatReader, path: Path, fs_hz: float) -> tuple[SourceHeader, dict]:
    """Header of the written file; text/raw formats may need the sample rate from a map."""
    try:
        return reader.read_header(path), {}
    except FormatError:
        time = {"fs_hz": fs_hz}
        return reader.read_header(path, {"time": time}), time


def _match(header: SourceHeader, sig: Signal, position: int) -> tuple[SourceChannel, str | int]:
    for ch in header.channels:
        if ch.name == sig.name:
            return ch, sig.name
    tails = [ch for ch in header.channels if ch.name.rsplit("/", 1)[-1] == sig.name]
    if len(tails) == 1:
        return tails[0], tails[0].name
    for ch in header.channels:
        if ch.index == position:
            return ch, position
    raise FormatError(f"{header.path}: written file has no channel for {sig.name!r}")


def _first_samples(reader: FormatReader, header: SourceHeader, name: str, n: int) -> np.ndarray:
    for chunk in reader.iter_chunks(header, [name], chunk_samples=n):
        if chunk.channel == name and chunk.start == 0:
            return np.asarray(chunk.data[:n])
    raise FormatError(f"{header.path}: channel {name!r} yielded no samples")


def _measure_scaling(
    reader: FormatReader, header: SourceHeader, sig: Signal, ch: SourceChannel
) -> tuple[float, float]:
    """The map's (scale, offset) that turn the reader's values into the signal's physical
    values, fitted on the first samples and checked to half an ADC step."""
    n = min(_PROBE, len(sig.data))
    raw = _first_samples(reader, header, ch.name, n)
    if raw.size != n:
        raise FormatError(
            f"{header.path}: channel {ch.name!r} read back {raw.size} samples, expected {n}"
        )
    got = raw.astype(float) * ch.scale + ch.offset
    want = np.asarray(sig.data[:n], dtype=float) * sig.scale + sig.offset
    if np.array_equal(raw, np.asarray(sig.data[:n])):
        # the ADC codes survived: the map's scaling follows exactly from the two scalings
        scale = sig.scale / ch.scale
        offset = sig.offset - ch.offset * scale
    elif np.ptp(got) > 0:
        # the format stores something else (floats, normalised values): fit, then snap the
        # last digits of fitting noise away
        scale, offset = (float(f"{c:.12g}") for c in np.polyfit(got, want, 1))
    else:
        scale, offset = 1.0, float(want[0] - got[0])
    if abs(scale - 1.0) < 1e-9 and abs(offset) < 1e-9 * max(1.0, float(np.abs(want).max())):
        scale, offset = 1.0, 0.0
    err = float(np.max(np.abs(got * scale + offset - want)))
    if err > 0.5 * sig.scale + 1e-9 * float(np.abs(want).max()):
        raise FormatError(
            f"{header.path}: channel {ch.name!r} does not round-trip through format "
            f"{header.format!r} (max error {err:g} {sig.unit})"
        )
    return float(scale), float(offset)


def _signals_for(result: SynthResult, reader: FormatReader) -> tuple[SynthResult, list[Signal]]:
    sigs = result.signals
    if reader.single_rate and len({(s.fs_hz, len(s.data)) for s in sigs}) > 1:
        # same seed, same AE and markers: only pressure and speed change rate
        result = synthesize(result.config, single_rate=True)
        sigs = result.signals
    if reader.name == "vallen":
        # a Vallen pridb/tradb pair carries the AE transient data plus parametric inputs
        keep = {"AE", "Pressure", "Speed"}
        sigs = [s for s in sigs if s.name in keep]
    return result, sigs


def write_recording(result: SynthResult, path: Path, fmt: str) -> list[Path]:
    """Write ``result`` as format ``fmt`` to ``path``, plus ``<stem>.channels.toml`` and
    ``<stem>.truth.json`` beside it.

    Parameters
    ----------
    result : SynthResult
        From :func:`aetool.synth.synthesize`. Single-rate formats (CSV, binary, WAV) get every
        channel at the AE rate (the recording is re-synthesised at one rate if needed, with
        identical AE and markers).
    path : Path
        The recording's file name; the format's extension is added if it has none.
    fmt : str
        A writable format name of :mod:`aetool.formats.registry`.

    Returns
    -------
    list of Path
        Every file written: the recording's files, the channel map, the truth.

    Raises
    ------
    InputError
        Unknown or read-only format, or a folder that does not exist.
    """
    from aetool.formats.registry import get_reader

    path = Path(path)
    reader = get_reader(fmt)
    if not reader.writable:
        raise InputError(
            f"format {fmt!r} cannot be written (writable formats write with aetool synth --format)"
        )
    if not path.suffix and reader.extensions:
        path = path.with_name(path.name + reader.extensions[0])
    folder = path.parent
    if not folder.is_dir():
        raise InputError(f"{folder}: output folder does not exist")
    result, sigs = _signals_for(result, reader)
    stem = path.name[: -len(path.suffix)] if path.suffix else path.name
    map_path = folder / f"{stem}.channels.toml"
    truth_path = folder / f"{stem}.truth.json"

    tmpdir = Path(tempfile.mkdtemp(prefix=f".{stem}.", dir=folder))
    try:
        written = [Path(p) for p in reader.write(tmpdir / path.name, sigs, START_TIME)]
        header, time_table = _read_header(reader, tmpdir / path.name, result.config.fs_hz)
        scaling: dict[str, tuple[float, float]] = {}
        sources: dict[str, str | int] = {}
        for i, sig in enumerate(sigs):
            ch, src = _match(header, sig, i)
            sources[sig.name] = src
            scaling[sig.name] = _measure_scaling(reader, header, sig, ch)
        finals = []
        for p in written:
            final = folder / p.relative_to(tmpdir)
            os.replace(p, final)
            finals.append(final)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)

    text = channel_map_toml(result.config, sigs, scaling, sources, time_table)
    _atomic_text(map_path, text)
    truth: dict[str, Any] = dict(result.truth)
    truth["recording"] = {
        "format": fmt,
        "files": [p.name for p in finals],
        "channel_map": map_path.name,
        "start_time": START_TIME.isoformat(),
        "channels": [{"name": s.name, "fs_hz": s.fs_hz, "samples": len(s.data)} for s in sigs],
    }
    _atomic_text(truth_path, json.dumps(truth, allow_nan=False, indent=None) + "\n")
    return [*finals, map_path, truth_path]


__all__ = ["START_TIME", "replace", "write_recording"]
