"""Reading acquisition files and ingesting them into the store.

:func:`ingest` streams every channel chunk by chunk from the format reader into the HDF5 store
inside one :func:`aetool.store.transaction`: all inputs land together or none does. The
source's sha256 is computed on a second thread while the samples are copied (hashlib releases
the GIL), so hashing costs no extra wall time on a two-core machine.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import queue
import threading
import uuid
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from aetool._version import __version__
from aetool.channelmap import ChannelMap, ResolvedChannel, load_channel_map, resolve
from aetool.errors import FormatError, InputError, StoreError
from aetool.formats.base import DEFAULT_CHUNK_SAMPLES, MAX_CHANNELS, FormatReader, SourceHeader
from aetool.formats.registry import detect
from aetool.names import check_name
from aetool.progress import progress
from aetool.provenance import history_entry
from aetool.recording import Channel, Recording
from aetool.signal._stream import threaded
from aetool.store import (
    DEFAULT_COMPRESSION,
    DEFAULT_WAIT_S,
    StoreWriter,
    adopt_recording_part,
    check_store,
    chunk_length,
    compression_options,
    find_runs,
    flush_dataset,
    locked,
    merge_runs,
    source_entry,
    sources_record,
    transaction,
    write_attrs,
)

_HASH_BLOCK = 8 << 20
_PREFETCH = 1  # source blocks read ahead of the one being written


def sha256_of(paths: Sequence[Path]) -> str:
    """sha256 over the bytes of files read one after the other.

    Parameters
    ----------
    paths : sequence of pathlib.Path
        The files, in order (one file: the file's own sha256).

    Returns
    -------
    str
        The hex digest.
    """
    digest = hashlib.sha256()
    buffer = bytearray(_HASH_BLOCK)  # reused: a fresh 8 MiB object per read costs page faults
    for path in paths:
        _hash_file(digest, path, buffer)
    return digest.hexdigest()


def _hash_file(
    digest: Any, path: Path, buffer: bytearray, stop: threading.Event | None = None
) -> None:
    view = memoryview(buffer)
    with open(path, "rb", buffering=0) as fh:
        while (n := fh.readinto(buffer)) and not (stop is not None and stop.is_set()):
            digest.update(view[:n])


class _Hasher(threading.Thread):
    """sha256 of the source files on a background thread.

    It starts on the file given before its header is read (the header may name sibling files,
    :meth:`extend` adds them), so hashing overlaps the reader's own first pass over the file.
    """

    def __init__(self, paths: Sequence[Path], start: bool = True):
        super().__init__(daemon=True)
        self.paths = list(paths)
        self._queue: queue.SimpleQueue[Path | None] = queue.SimpleQueue()
        for path in self.paths:
            self._queue.put(path)
        self.result: str | None = None
        self.error: BaseException | None = None
        self._cancelled = threading.Event()
        if start:  # not started: a check that needs no hash (cancel only)
            self.start()

    def cancel(self) -> None:
        """Stop hashing (the ingest failed before it needed the value)."""
        self._cancelled.set()
        self._queue.put(None)

    def extend(self, paths: Sequence[Path]) -> None:
        """Hash ``paths`` after the ones given so far."""
        for path in paths:
            self.paths.append(path)
            self._queue.put(path)

    def run(self) -> None:
        digest = hashlib.sha256()
        buffer = bytearray(_HASH_BLOCK)
        while (path := self._queue.get()) is not None:
            try:
                _hash_file(digest, path, buffer, self._cancelled)
            except BaseException as exc:  # reported by value()
                self.error = exc
        self.result = digest.hexdigest()

    def value(self) -> str:
        self._queue.put(None)
        self.join()
        if self.error is not None:
            raise InputError(f"{self.paths[0]}: cannot read for hashing ({self.error})")
        assert self.result is not None
        return self.result


def _as_channel_map(channel_map: str | Path | ChannelMap | None) -> ChannelMap | None:
    if channel_map is None or isinstance(channel_map, ChannelMap):
        return channel_map
    return load_channel_map(channel_map)


def source_files(header: SourceHeader) -> list[Path]:
    """Every file that makes up a source (a Vallen pridb and its tradb).

    Parameters
    ----------
    header : SourceHeader
        The reader's header of the source.

    Returns
    -------
    list of pathlib.Path
        The files, in the order their bytes are hashed.
    """
    files = header.attrs.get("files")
    return [Path(p) for p in files] if files else [Path(header.path)]


@dataclass
class _Plan:
    path: Path
    reader: FormatReader
    header: SourceHeader
    resolved: list[ResolvedChannel]
    rec_id: str
    hasher: _Hasher
    cmap: ChannelMap | None = None


def _plan(
    inputs: Sequence[Path],
    fmt: str | None,
    cmaps: Sequence[ChannelMap | None],
    rec_id: str | None,
    hash_sources: bool = True,
) -> list[_Plan]:
    if rec_id is not None and len(inputs) > 1:
        raise InputError(f"--id {rec_id!r} names one recording but {len(inputs)} inputs were given")
    plans: list[_Plan] = []
    hashers: list[_Hasher] = []
    ids: set[str] = set()
    try:
        for path, cmap in zip(inputs, cmaps, strict=True):
            path = Path(path)
            options = cmap.reader_options if cmap is not None else {}
            reader = detect(path, fmt, options)
            hashers.append(_Hasher([path], start=hash_sources))
            header = reader.read_header(path, options)
            files = source_files(header)
            if files[0].resolve() != path.resolve():  # a sibling comes first: hash in that order
                hashers[-1].cancel()
                hashers[-1] = _Hasher(files, start=hash_sources)
            else:
                hashers[-1].extend(files[1:])
            if not header.channels:
                raise FormatError(f"{path}: no channels found")
            resolved = resolve(header, cmap)
            _check_channels(path, resolved, cmap)
            _check_sizes(path, header, resolved)
            this_id = _recording_id(path, rec_id)
            if this_id in ids:
                raise InputError(
                    f"{path}: recording id {this_id!r} given twice in one ingest; use --id"
                )
            ids.add(this_id)
            plans.append(_Plan(path, reader, header, resolved, this_id, hashers[-1], cmap))
    except BaseException:
        for hasher in hashers:
            hasher.cancel()
        raise
    return plans


def _recording_id(path: Path, rec_id: str | None) -> str:
    """The recording id: ``--id`` as given (an empty one is refused, not replaced by the
    stem), else the file's stem; checked either way."""
    if rec_id is not None:
        return check_name(rec_id, "--id")
    return check_name(path.stem, f"{path}: recording id from the file name (give one with --id):")


#: the declared samples of a source may need at most this many times the bytes of its files:
#: deflate (MAT v7.3, MDF) compresses at most 1032:1, so more is a damaged size field
MAX_EXPANSION = 1100
#: ... plus this many bytes (zero-filled gaps of a Vallen source hold no bytes in the file)
EXPANSION_SLACK_BYTES = 256 << 20


def _check_sizes(path: Path, header: SourceHeader, resolved: Sequence[ResolvedChannel]) -> None:
    """Declared sizes against what the files can hold, before anything is allocated."""
    if len(resolved) > MAX_CHANNELS:
        raise FormatError(
            f"{path}: declares {len(resolved)} channels (at most {MAX_CHANNELS}; damaged header?)"
        )
    file_bytes = sum(p.stat().st_size for p in source_files(header) if p.is_file())
    declared = sum(int(rc.source.n_samples) * np.dtype(rc.source.dtype).itemsize for rc in resolved)
    limit = MAX_EXPANSION * file_bytes + EXPANSION_SLACK_BYTES
    if declared > limit:
        raise FormatError(
            f"{path}: declares {declared / 1e9:.3g} GB of samples but its {file_bytes} bytes can hold at "
            f"most {limit / 1e9:.3g} GB (damaged size field?)"
        )


def _check_channels(
    path: Path, resolved: Sequence[ResolvedChannel], cmap: ChannelMap | None
) -> None:
    """Every stored channel name is a valid name and every rate one the store can keep, before
    anything is written."""
    mapped = {spec.name for spec in cmap.channels} if cmap is not None else set()
    for rc in resolved:
        if rc.name in mapped:
            check_name(rc.name, f"{path}: channel map [channels] key")
        else:
            check_name(rc.name, f"{path}: channel {rc.source.name!r} stored as")
        try:
            np.dtype(rc.source.dtype)
        except TypeError:
            raise FormatError(
                f"{path}: channel {rc.source.name!r}: unknown sample type {rc.source.dtype!r}"
            ) from None
        fs = rc.source.fs_hz
        if not (isinstance(fs, int | float | np.number) and np.isfinite(fs) and fs > 0):
            raise FormatError(
                f"{path}: channel {rc.source.name!r}: sample rate {fs!r} Hz is not finite and > 0"
            )
        if not (isinstance(rc.source.n_samples, int | np.integer) and rc.source.n_samples >= 0):
            raise FormatError(
                f"{path}: channel {rc.source.name!r}: sample count {rc.source.n_samples!r} is not a count"
            )
        for key, value in (("scale", rc.scale), ("offset", rc.offset)):
            if not np.isfinite(value):
                raise FormatError(
                    f"{path}: channel {rc.source.name!r}: {key} {value!r} is not finite"
                )


def _existing(store_path: Path) -> dict[str, dict[str, Any]]:
    if not store_path.exists():
        return {}
    check_store(store_path)
    with h5py.File(store_path, "r") as f:
        recs = f.get("recordings", {})
        if not isinstance(recs, h5py.Group):
            raise StoreError(
                f"{store_path}: /recordings is not a group; not a store this version can write"
            )
        # a linked index records its sources in one attribute: reading three attributes of
        # every recording instead would cost ~0.1 ms per recording the store holds
        record = sources_record(f)
        if record is None:
            record = {rid: source_entry(g) for rid, g in recs.items()}
        return {
            rid: {"sha256": sha, "source": source, "map_sha256": map_sha}
            for rid, (sha, source, map_sha) in record.items()
        }


def _sha_text(text: str) -> str:
    return hashlib.sha256(text.strip().encode()).hexdigest() if text.strip() else ""


def map_sha256(cmap: ChannelMap | None) -> str:
    """sha256 of a channel map's text, stored with the recording so that a re-ingest with
    another map is noticed.

    Parameters
    ----------
    cmap : ChannelMap or None
        The map the recording is ingested with.

    Returns
    -------
    str
        Hex digest of the stripped TOML text; ``""`` without a map.
    """
    return _sha_text(cmap.text) if cmap is not None else ""


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _write_recording(
    w: StoreWriter,
    plan: _Plan,
    sha: str | None,
    cmap: ChannelMap | None,
    compression: str,
    chunk_samples: int,
    bar: Any,
) -> tuple[dict[str, Any], h5py.Group]:
    header, reader = plan.header, plan.reader
    check_name(plan.rec_id, "recording id")  # a link name, never a path: "/recordings" is not an id
    # replaces a recording of that id (--force) when the transaction ends, so still atomic
    g = w.new_recording(plan.rec_id, _plan_nbytes(plan))
    cg = g.create_group("channels", track_order=True)  # keep the source order
    by_source: dict[str, tuple[ResolvedChannel, h5py.Dataset]] = {}
    for rc in plan.resolved:
        src = rc.source
        dtype = np.dtype(src.dtype)
        check_name(rc.name, f"{plan.path}: channel")
        ds = cg.create_dataset(
            rc.name,
            shape=(src.n_samples,),
            dtype=dtype,
            chunks=chunk_length(dtype, src.n_samples) if src.n_samples else None,
            **(compression_options(compression, dtype) if src.n_samples else {}),
            # uncompressed blocks go straight to the file: HDF5's chunk cache would only add a
            # copy (a filter needs whole chunks, so compressed datasets keep it)
            **({"rdcc_nbytes": 0} if compression == "none" else {}),
        )
        write_attrs(
            ds,
            {
                "role": rc.role,
                "unit": rc.unit,
                "scale": float(rc.scale),
                "offset": float(rc.offset),
                "fs_hz": float(src.fs_hz),
                "t0_s": float(src.t0_s),
                "source_name": src.name,
                "timebase": src.timebase,
                "source_attrs": dict(src.attrs),
            },
        )
        by_source[src.name] = (rc, ds)
    written = dict.fromkeys(by_source, 0)
    gaps: dict[str, list[tuple[int, int]]] = {k: [] for k in by_source}
    invalid: dict[str, list[tuple[int, int]]] = {k: [] for k in by_source}
    # the next blocks are read (and de-interleaved) on a thread of their own while this one
    # writes: one block waits in the queue, one is being read, one written, so a ring of three
    # arrays per channel is never overwritten while in use
    chunks = reader.iter_chunks(header, list(by_source), chunk_samples, scratch=_PREFETCH + 2)
    if not reader.reads_ahead:
        chunks = threaded(chunks, maxsize=_PREFETCH)
    for chunk in chunks:
        rc, ds = by_source[chunk.channel]
        data = np.asarray(chunk.data)
        stop = chunk.start + data.shape[0]
        if chunk.start < 0 or stop > ds.shape[0]:
            raise FormatError(
                f"{plan.path}: channel {chunk.channel!r}: block {chunk.start}:{stop} outside its "
                f"{ds.shape[0]} samples"
            )
        if data.dtype != ds.dtype:
            data = data.astype(ds.dtype, casting="same_kind")
        ds[chunk.start : stop] = data
        written[chunk.channel] += data.shape[0]
        gaps[chunk.channel].extend(chunk.gaps)
        if data.dtype.kind in "fc":
            bad = ~np.isfinite(data)
            if bad.any():
                invalid[chunk.channel].extend(find_runs(bad, chunk.start))
        bar.update(data.nbytes)
    for _, ds in by_source.values():  # a full disk is raised here, not lost in a dataset's __del__
        flush_dataset(ds)
    warnings = []
    for name, (_, ds) in by_source.items():
        if written[name] != ds.shape[0]:
            raise FormatError(
                f"{plan.path}: channel {name!r}: file holds {written[name]} of the "
                f"{ds.shape[0]} samples its header announces (truncated?)"
            )
        runs = merge_runs(invalid[name])
        if runs:
            n_bad = sum(b - a for a, b in runs)
            warnings.append(
                f"{plan.path}: channel {name!r}: {n_bad} NaN/Inf samples in {len(runs)} runs kept and masked"
            )
        ds.attrs["gaps"] = json.dumps(merge_runs(gaps[name]))
        ds.attrs["invalid"] = json.dumps(runs)
    crank = asdict(cmap.crank) if cmap is not None else {}
    engine = dict(cmap.engine) if cmap is not None else {}
    parameters = {"format": reader.name, "compression": compression, "chunk_samples": chunk_samples}
    write_attrs(
        g,
        {
            "source_path": str(plan.path.resolve()),
            "source_files": [str(p.resolve()) for p in source_files(header)],
            "source_sha256": sha,
            "format": reader.name,
            "reader_version": header.reader_version or reader.version(),
            "start_time": header.start_time.isoformat() if header.start_time else None,
            "rpm": float(engine["rpm"]) if "rpm" in engine else None,
            "torque_Nm": float(engine["torque_Nm"]) if "torque_Nm" in engine else None,
            "engine": engine,
            "channel_map": cmap.text if cmap is not None else "",
            "channel_map_sha256": map_sha256(cmap),
            "crank": crank,
            "source_attrs": dict(header.attrs),
            "ingested_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "aetool_version": __version__,
            "history": [history_entry("ingest", parameters)],
        },
    )
    return {
        "id": plan.rec_id,
        "source": str(plan.path),
        "format": reader.name,
        "sha256": sha,
        "channels": [
            {
                "name": rc.name,
                "role": rc.role,
                "unit": rc.unit,
                "fs_hz": float(rc.source.fs_hz),
                "samples": int(rc.source.n_samples),
                "dtype": str(np.dtype(rc.source.dtype)),
            }
            for rc, _ in by_source.values()
        ],
        "warnings": warnings,
    }, g


def _plan_nbytes(plan: _Plan) -> int:
    """Raw bytes of a planned recording: what an uncompressed write adds, and a bound for a
    compressed one (deflate grows incompressible data by well under 1 %)."""
    raw = sum(rc.source.n_samples * np.dtype(rc.source.dtype).itemsize for rc in plan.resolved)
    return raw + raw // 100


def channel_maps(
    paths: Sequence[Path],
    channel_map: str | Path | ChannelMap | Sequence[str | Path | ChannelMap | None] | None,
) -> list[ChannelMap | None]:
    """One parsed channel map (or ``None``) per input, as :func:`ingest` takes them.

    Parameters
    ----------
    paths : sequence of pathlib.Path
        The inputs.
    channel_map : str, pathlib.Path, ChannelMap, sequence of those, or None
        One map for every input, or a list with one per input.

    Returns
    -------
    list of ChannelMap or None
        The maps, parsed, in input order.

    Raises
    ------
    InputError
        A list whose length is not the number of inputs, or a map that cannot be loaded.
    """
    if isinstance(channel_map, (list, tuple)):
        if len(channel_map) != len(paths):
            raise InputError(
                f"{len(channel_map)} channel maps for {len(paths)} inputs; expected one per input"
            )
        return [_as_channel_map(m) for m in channel_map]
    if isinstance(channel_map, str | Path | ChannelMap) or channel_map is None:
        return [_as_channel_map(channel_map)] * len(paths)
    raise InputError(
        f"channel map {channel_map!r}: expected a TOML path, a parsed map or one per input"
    )


def ingest(
    inputs: Iterable[str | Path],
    store_path: str | Path,
    fmt: str | None = None,
    channel_map: str | Path | ChannelMap | Sequence[str | Path | ChannelMap | None] | None = None,
    rec_id: str | None = None,
    force: bool = False,
    compression: str = DEFAULT_COMPRESSION,
    chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
    wait_s: float = DEFAULT_WAIT_S,
    layout: str | None = None,
) -> dict[str, Any]:
    """Ingest acquisition files into an HDF5 store, all or nothing.

    Parameters
    ----------
    inputs : iterable of str or pathlib.Path
        Acquisition files (any registered format).
    store_path : str or pathlib.Path
        The store (created if absent; must be an aetool store if present).
    fmt : str or None
        Format name; detected from extension and content when ``None``.
    channel_map : str, pathlib.Path, ChannelMap, sequence of those, or None
        Channel-map TOML path or parsed map for every input, or a list with one per input
        (None entries: no map); without one every channel is kept under its own name.
    rec_id : str or None
        Recording id (one input only); defaults to the file's stem.
    force : bool
        Replace a recording of the same id from another source, and re-ingest identical sources.
    compression : str
        ``none`` (:data:`aetool.store.DEFAULT_COMPRESSION`, readable by any HDF5 tool),
        ``gzip``, ``lzf`` or ``blosc``.
    chunk_samples : int
        Samples per channel read and written at a time (bounds memory), samples.
    wait_s : float
        How long to wait for another writer's lock on the store, s.
    layout : str or None
        Layout of a store this ingest creates: ``linked`` (an index plus part files: a write
        costs the same however much the store holds) or ``single-file``; ``None``:
        :data:`aetool.store.NEW_STORE_LAYOUT`. An existing store keeps its own.

    Returns
    -------
    dict
        ``{"store", "recordings": [...], "unchanged": [...]}`` — ``unchanged`` lists inputs that
        were already in the store with the same sha256 (a no-op, said so).
    """
    store_path = Path(store_path)
    compression_options(compression, np.dtype("int16"))  # validate the name before any work
    paths = [Path(p) for p in inputs]
    cmaps = channel_maps(paths, channel_map)
    plans = _plan(paths, fmt, cmaps, rec_id)
    try:
        # read, decide and write under one lock: ids read before it could be gone or taken by
        # another writer by the time this one writes
        with locked(store_path, wait_s):
            existing = _existing(store_path)
            by_sha = {info["sha256"]: rid for rid, info in existing.items()}
            todo: list[_Plan] = []
            unchanged: list[dict[str, str]] = []
            for plan in plans:
                if plan.rec_id in existing and not force:
                    # a re-ingest of the same file is the common case: settle it before copying anything
                    sha = plan.hasher.value()
                    if existing[plan.rec_id]["sha256"] == sha:
                        if existing[plan.rec_id]["map_sha256"] != map_sha256(plan.cmap):
                            raise StoreError(
                                f"{store_path}: recording {plan.rec_id!r} holds this same source "
                                "ingested with another channel map (or none); use --force to "
                                "replace it with this map"
                            )
                        unchanged.append(
                            {"id": plan.rec_id, "source": str(plan.path), "sha256": sha}
                        )
                        continue
                    raise StoreError(
                        f"{store_path}: recording {plan.rec_id!r} already holds another source "
                        f"({existing[plan.rec_id]['source']}); use --force to replace it or --id to add it"
                    )
                todo.append(plan)
            results: list[dict[str, Any]] = []
            if todo:
                # raw bytes: what an uncompressed write adds, and a bound for a compressed one
                # (deflate grows incompressible data by well under 1 %)
                total = sum(
                    rc.source.n_samples * np.dtype(rc.source.dtype).itemsize
                    for p in todo
                    for rc in p.resolved
                )
                try:
                    with (
                        progress(total=total, desc="ingest", unit="B", unit_scale=True) as bar,
                        transaction(
                            store_path,
                            wait_s,
                            need_bytes=sum(_plan_nbytes(p) for p in todo),
                            layout=layout,
                        ) as w,
                    ):
                        results, more_unchanged = _write_all(
                            w, todo, compression, chunk_samples, bar, by_sha, force
                        )
                        if not results:
                            raise _NothingToDo(more_unchanged)
                except _NothingToDo as nothing:
                    # every input was in the store already: roll back so the store stays byte-identical
                    more_unchanged = nothing.args[0]
                unchanged.extend(more_unchanged)
    finally:  # a hash no one asked for (the ingest failed) stops reading the file
        for plan in plans:
            plan.hasher.cancel()
    return {"store": str(store_path), "recordings": results, "unchanged": unchanged}


class _NothingToDo(Exception):
    """Raised inside a transaction to roll it back when nothing new was written."""


def _write_all(
    w: StoreWriter,
    todo: Sequence[_Plan],
    compression: str,
    chunk_samples: int,
    bar: Any,
    known_sha: Mapping[str, str],
    force: bool,
) -> tuple[list[dict[str, Any]], list[dict[str, str]]]:
    """Write every planned recording into the open transaction; a source whose sha256 is
    already in the store under another id is taken out again (a no-op, reported)."""
    results: list[dict[str, Any]] = []
    unchanged: list[dict[str, str]] = []
    for plan in todo:
        result, group = _write_recording(w, plan, None, plan.cmap, compression, chunk_samples, bar)
        sha = plan.hasher.value()
        if known_sha.get(sha, plan.rec_id) != plan.rec_id and not force:
            w.drop_recording(plan.rec_id)
            unchanged.append({"id": known_sha[sha], "source": str(plan.path), "sha256": sha})
            continue
        group.attrs["source_sha256"] = sha
        result["sha256"] = sha
        results.append(result)
    return results, unchanged


# ------------------------------------------------------------- batch ingest: staged recordings
# A batch ingest (aetool.campaign.batch) converts each input on a worker into a staged file of
# its own, and the one writer of the store copies the staged recordings into a transaction: a
# worker never writes the store, and a staged file is complete (renamed into place) or absent.


@dataclass(frozen=True)
class CheckedInput:
    """An input whose header, channels and sizes were checked before a batch starts.

    Attributes
    ----------
    path : pathlib.Path
        The input as given.
    rec_id : str
        Its recording id.
    files : tuple of pathlib.Path
        Every file of the source, in the order their bytes are hashed.
    nbytes : int
        Raw bytes of its samples (plus the compression bound), bytes.
    map_sha256 : str
        sha256 of the channel map it is ingested with (``""``: none).
    """

    path: Path
    rec_id: str
    files: tuple[Path, ...]
    nbytes: int
    map_sha256: str


def check_inputs(
    paths: Sequence[Path], fmt: str | None, cmaps: Sequence[ChannelMap | None], rec_id: str | None
) -> list[CheckedInput]:
    """Check every input as :func:`ingest` does before it writes anything (no samples read).

    Parameters
    ----------
    paths : sequence of pathlib.Path
        The inputs.
    fmt : str or None
        Format name; detected when ``None``.
    cmaps : sequence of ChannelMap or None
        One channel map (or ``None``) per input.
    rec_id : str or None
        Recording id (one input only).

    Returns
    -------
    list of CheckedInput
        One per input, in order.

    Raises
    ------
    InputError
        An unreadable header, a bad channel, an impossible size or a repeated recording id.
    """
    # the hash is the task's work (the client of a batch would otherwise read every input
    # once more, only to throw the digest away): only the headers are read here
    plans = _plan(paths, fmt, cmaps, rec_id, hash_sources=False)
    for plan in plans:
        plan.hasher.cancel()
    return [
        CheckedInput(
            p.path, p.rec_id, tuple(source_files(p.header)), _plan_nbytes(p), map_sha256(p.cmap)
        )
        for p in plans
    ]


def existing_recordings(store_path: str | Path) -> dict[str, dict[str, Any]]:
    """What a store holds, as a re-ingest compares it (call it under the store's lock).

    Parameters
    ----------
    store_path : str or pathlib.Path
        The store (absent: empty).

    Returns
    -------
    dict
        Recording id to ``{"sha256", "source", "map_sha256"}`` of the source it holds.
    """
    return _existing(Path(store_path))


class _StageWriter(StoreWriter):
    """A recording written into a staged file's ``/recording`` group instead of a store."""

    def __init__(self, f: h5py.File):
        self.file = f

    def ids(self) -> list[str]:
        return []

    def generation(self, rec_id: str) -> int | None:
        return None

    def new_recording(self, rec_id: str, need_bytes: int = 0) -> h5py.Group:
        return self.file.create_group("recording")


def stage_recording(
    path: str | Path,
    staged: str | Path,
    fmt: str | None = None,
    channel_map: ChannelMap | None = None,
    rec_id: str | None = None,
    compression: str = DEFAULT_COMPRESSION,
    chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
) -> dict[str, Any]:
    """Read and convert one input into a staged HDF5 file, as :func:`ingest` would store it.

    The file holds ``/recording`` with the channels and attributes the store's recording group
    gets (all but its generation, which the store's writer gives); it is written under a
    temporary name and renamed to ``staged`` when complete, so a task that dies leaves no
    ``staged`` file, and one run again replaces it whole.

    Parameters
    ----------
    path : str or pathlib.Path
        The acquisition file.
    staged : str or pathlib.Path
        Where the staged file goes (its folder must exist).
    fmt : str or None
        Format name; detected when ``None``.
    channel_map : ChannelMap or None
        The input's parsed channel map.
    rec_id : str or None
        Recording id; default the file's stem.
    compression : str
        Dataset compression (see :func:`ingest`).
    chunk_samples : int
        Samples per channel read and written at a time, samples.

    Returns
    -------
    dict
        The ingest record of the recording (``id``, ``source``, ``format``, ``sha256``,
        ``channels``, ``warnings``) plus ``reader_warnings`` (the readers' warnings, one line
        each) and ``nbytes`` (its raw sample bytes).
    """
    staged = Path(staged)
    plan = _plan([Path(path)], fmt, [channel_map], rec_id)[0]
    tmp = staged.with_name(f".{staged.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UserWarning)
            with h5py.File(tmp, "w") as f, progress(enabled=False) as bar:
                result, group = _write_recording(
                    _StageWriter(f), plan, None, plan.cmap, compression, chunk_samples, bar
                )
                sha = plan.hasher.value()
                group.attrs["source_sha256"] = sha  # set after the others, as ingest does
                result["sha256"] = sha
        # flushed by the task: the store's writer then only renames it and fsyncs what little
        # it adds (its attributes), instead of waiting for every recording's bytes in turn
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, staged)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    finally:
        plan.hasher.cancel()
    result["reader_warnings"] = [" ".join(str(w.message).split()) for w in caught]
    result["nbytes"] = _plan_nbytes(plan)
    return result


def adopt_staged(w: StoreWriter, rec_id: str, staged: str | Path, need_bytes: int = 0) -> None:
    """Put a staged recording (:func:`stage_recording`) into an open store transaction.

    A linked store takes the staged file itself as the recording's part file
    (:func:`aetool.store.adopt_recording_part`: moved, not copied). Into a single-file store
    the channels are copied as HDF5 objects (same chunks, compression, bytes and attributes)
    and the recording's attributes with their exact HDF5 types. Either way the store's writer
    gives the recording its generation.

    Parameters
    ----------
    w : StoreWriter
        The open transaction.
    rec_id : str
        Recording id (replaces one of that id when the transaction ends).
    staged : str or pathlib.Path
        The staged file.
    need_bytes : int
        Bytes of samples it holds, reserved before the copy, bytes.
    """
    if adopt_recording_part(w, rec_id, staged):  # a linked store takes the file as its part
        return
    g = w.new_recording(rec_id, need_bytes)
    with h5py.File(staged, "r") as f:
        src = f["recording"]
        f.copy(src["channels"], g, name="channels")
        for key in src.attrs:
            if key in g.attrs:
                del g.attrs[key]
            g.attrs.create(key, src.attrs[key], dtype=src.attrs.get_id(key).dtype)


class LazySourceArray:
    """Array-like view of one channel of a source file, read on indexing (``aetool.read``)."""

    def __init__(self, reader: FormatReader, header: SourceHeader, name: str):
        self._reader, self._header, self._name = reader, header, name
        src = header.channel(name)
        self.shape: tuple[int, ...] = (src.n_samples,)
        self.dtype = np.dtype(src.dtype)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        if isinstance(key, slice):
            start, stop, step = key.indices(self.shape[0])
            block = self._reader.read_range(self._header, self._name, start, max(start, stop))
            return block[::step] if step != 1 else block
        return np.asarray(self[:])[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = self[:]
        return out.astype(dtype) if dtype is not None else out


def read(
    path: str | Path,
    channels: str | Path | ChannelMap | None = None,
    fmt: str | None = None,
    rec_id: str | None = None,
) -> Recording:
    """Open an acquisition file as a lazy :class:`~aetool.recording.Recording` (no ingest).

    Samples are read from the file only when a channel is indexed or iterated.

    Parameters
    ----------
    path : str or pathlib.Path
        The acquisition file.
    channels : str, pathlib.Path, ChannelMap or None
        Channel map (TOML path or parsed map); without one every channel keeps its own name.
    fmt : str or None
        Format name; detected when ``None``.
    rec_id : str or None
        Recording id (default: the file's stem).

    Returns
    -------
    Recording
        Channels whose samples are read from the file on indexing (raw, with scale, offset,
        unit and ``fs_hz`` in Hz).
    """
    path = Path(path)
    cmap = _as_channel_map(channels)
    options = cmap.reader_options if cmap is not None else {}
    reader = detect(path, fmt, options)
    header = reader.read_header(path, options)
    by_name: dict[str, Channel] = {}
    for rc in resolve(header, cmap):
        by_name[rc.name] = Channel(
            name=rc.name,
            role=rc.role,
            data=LazySourceArray(reader, header, rc.source.name),
            fs_hz=rc.source.fs_hz,
            unit=rc.unit,
            scale=rc.scale,
            offset=rc.offset,
            t0_s=rc.source.t0_s,
            source_name=rc.source.name,
            attrs=dict(rc.source.attrs),
        )
    return Recording(
        id=rec_id or path.stem,
        channels=by_name,
        start_time=header.start_time,
        rpm=cmap.rpm if cmap else None,
        torque_Nm=cmap.torque_Nm if cmap else None,
        source_path=str(path.resolve()),
        format=reader.name,
        reader_version=header.reader_version or reader.version(),
        channel_map=cmap.text if cmap else "",
        crank=asdict(cmap.crank) if cmap else {},
        attrs=dict(header.attrs),
    )
