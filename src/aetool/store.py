"""The HDF5 recording store: many recordings under one tree, written atomically.

Layout (documented in ``acquisition_formats/HDF5_LAYOUT.md``), as every HDF5 tool sees it::

    /                               attrs: aetool_store_schema, aetool_version, created
    /recordings/<id>                attrs: provenance (source path, sha256, reader...), operating point
    /recordings/<id>/channels/<ch>  raw samples as stored; attrs: role, unit, scale, offset, fs_hz...
    /recordings/<id>/processed/...  products of ``aetool process``

Two layouts hold that tree. A *single-file* store (schema 1) is one file; every write
(:func:`transaction`) copies it to a temporary file, changes the copy, fsyncs it and renames
it over the store, so a write costs one copy of the whole store. A *linked* store (schema 2)
is a small index file holding the groups, their attributes and HDF5 external links into one
part file per recording and per recording's products, in ``<store>.d/`` beside it; a write
adds new part files (temporary name, fsync, rename into the folder) and then replaces the
small index the same way, so its cost does not depend on how much the store holds. Either
way a failure, a full disk or a killed process leaves the store as it was: HDF5 itself does
not promise that for in-place writes, so no existing file is ever written in place.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import html
import json
import os
import re
import shutil
import socket
import stat
import sys
import threading
import time
import uuid
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from aetool._version import __version__
from aetool.errors import StoreError
from aetool.names import check_name, name_problem
from aetool.recording import Channel, Recording

#: the newest store schema this version reads (1: single file, 2: linked index)
SCHEMA_VERSION = 2
#: the schema a single-file store is written with
SINGLE_FILE_SCHEMA = 1
SCHEMA_ATTR = "aetool_store_schema"

#: compression choices: name -> (h5py create_dataset keyword arguments) builder
COMPRESSIONS = ("none", "gzip", "lzf", "blosc")
#: the default must open in any HDF5 tool without plugins (MATLAB h5read, HDFView): see the
#: compression figures in benchmarks/README.md for why it is "none"
DEFAULT_COMPRESSION = "none"
#: target chunk size in bytes (HDF5 guidance: 10 KiB–1 MiB; larger chunks stream faster)
CHUNK_BYTES = 1 << 20


def compression_options(name: str, dtype: np.dtype) -> dict[str, Any]:
    """h5py ``create_dataset`` keywords for a compression choice.

    Parameters
    ----------
    name : str
        One of :data:`COMPRESSIONS` (``none``, ``gzip``, ``lzf``, ``blosc``).
    dtype : numpy.dtype
        Sample type of the dataset (byte shuffle is used for types wider than one byte).

    Returns
    -------
    dict
        Keyword arguments for ``h5py.Group.create_dataset`` (empty for ``none``).
    """
    if name == "none":
        return {}
    if name == "gzip":
        return {"compression": "gzip", "compression_opts": 1, "shuffle": dtype.itemsize > 1}
    if name == "lzf":
        return {"compression": "lzf", "shuffle": dtype.itemsize > 1}
    if name == "blosc":
        try:
            import hdf5plugin
        except ModuleNotFoundError as exc:
            raise StoreError(
                "compression 'blosc' needs hdf5plugin: pip install 'aetool[compression]'"
            ) from exc
        return dict(hdf5plugin.Blosc(cname="lz4", clevel=5, shuffle=hdf5plugin.Blosc.SHUFFLE))
    raise StoreError(f"compression {name!r}: expected one of {', '.join(COMPRESSIONS)}")


def chunk_length(dtype: np.dtype, n_samples: int) -> int:
    """Samples per HDF5 chunk for a 1-D channel.

    Parameters
    ----------
    dtype : numpy.dtype
        Sample type of the channel.
    n_samples : int
        Length of the channel, samples.

    Returns
    -------
    int
        Samples per chunk: :data:`CHUNK_BYTES` worth, at most the channel's length, at least 1.
    """
    return max(1, min(int(n_samples), CHUNK_BYTES // np.dtype(dtype).itemsize))


# --------------------------------------------------------------------------- checks


def check_store(path: Path) -> None:
    """Raise :class:`StoreError` unless ``path`` is an aetool store this version can read.

    Parameters
    ----------
    path : pathlib.Path
        The store file (in the linked layout: its index file).
    """
    if path.exists() and not path.is_file():
        raise StoreError(
            f"{path}: not a regular file, so not an aetool store (refusing to touch it)"
        )
    try:
        is_hdf5 = h5py.is_hdf5(path)
    except (OSError, ValueError):
        is_hdf5 = False
    if not is_hdf5:
        raise StoreError(f"{path}: not an HDF5 file, so not an aetool store (refusing to touch it)")
    try:
        with h5py.File(path, "r") as f:
            schema = f.attrs.get(SCHEMA_ATTR)
    except (OSError, RuntimeError, ValueError, KeyError) as exc:
        raise StoreError(f"{path}: HDF5 file cannot be opened ({_one_line(exc)})") from exc
    if schema is None:
        raise StoreError(
            f"{path}: HDF5 file without '{SCHEMA_ATTR}': not an aetool store (refusing to touch it)"
        )
    if not (isinstance(schema, int | np.integer) and not isinstance(schema, bool | np.bool_)):
        raise StoreError(
            f"{path}: '{SCHEMA_ATTR}' is {schema!r}, not a schema number: not an aetool store"
        )
    if int(schema) > SCHEMA_VERSION:
        raise StoreError(
            f"{path}: store schema {int(schema)} is newer than this aetool ({SCHEMA_VERSION}); upgrade aetool"
        )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


#: attribute of each recording group: the store-wide write count when it was ingested, so that
#: a writer that read a recording can tell, under the lock, whether it was replaced since
GENERATION_ATTR = "generation"
#: root attribute: the last generation handed out (never reused, even after a delete)
_LAST_GENERATION_ATTR = "last_generation"


def next_generation(f: h5py.File) -> int:
    """A new generation number for a recording written in this transaction.

    Parameters
    ----------
    f : h5py.File
        The store file open for writing; its root ``last_generation`` is advanced.

    Returns
    -------
    int
        The new generation (1 for the first recording ever written to the store).
    """
    value = int(f.attrs.get(_LAST_GENERATION_ATTR, 0)) + 1
    f.attrs[_LAST_GENERATION_ATTR] = value
    return value


def generation_of(group: h5py.Group) -> int:
    """The recording's generation (0 for recordings written before generations existed).

    Parameters
    ----------
    group : h5py.Group
        The recording's group ``/recordings/<id>``.

    Returns
    -------
    int
        Its ``generation`` attribute; 0 when absent, -1 when it is not an integer.
    """
    value = group.attrs.get(GENERATION_ATTR, 0)
    return int(value) if isinstance(value, int | np.integer) else -1


# --------------------------------------------------------------------------- transactions


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


#: flushes a file's data without its metadata where the system can (macOS has no fdatasync)
_datasync = getattr(os, "fdatasync", os.fsync)


class _WriteBehind(threading.Thread):
    """Flushes a file to disk in the background while it is being written.

    The transaction must fsync before its atomic rename; flushing as the data arrives lets the
    disk work in parallel with reading and hashing, so the final fsync has little left to do.
    """

    def __init__(self, path: Path, interval_s: float = 0.05, background: bool = True):
        # 50 ms: a fast ingest (a CSV streams at ~300 MB/s) leaves at most that much unflushed
        super().__init__(daemon=True)
        self.path, self.interval_s = path, interval_s
        self._stop_event = threading.Event()
        if background:  # not for a finished file taken over: its writer flushed it
            self.start()

    def run(self) -> None:
        fd = os.open(self.path, os.O_RDONLY)
        try:
            while not self._stop_event.wait(self.interval_s):
                with contextlib.suppress(OSError):  # the final fsync reports real failures
                    _datasync(fd)  # data only: the final fsync does the metadata once
        finally:
            os.close(fd)

    def stop(self) -> None:
        self._stop_event.set()
        if self.ident is not None:
            self.join()


#: how long a writer waits for another writer's lock by default, s (``--wait``)
DEFAULT_WAIT_S = 60.0
#: polling interval while waiting for a lock, s
_LOCK_POLL_S = 0.1
#: paths whose lock this process holds (a transaction inside an ingest's locked decision
#: must not wait for itself: flock locks belong to an open file, not to the process)
_held: dict[Path, int] = {}
_held_guard = threading.Lock()
#: temporary copies: ``.<store name>.<12 hex>.tmp`` (matched exactly, so that ``bench.h5`` never
#: takes ``.bench.h5.old.h5.<hex>.tmp``, the live temporary of another store, for its own)
_TMP_HEX = 12


def store_target(path: str | Path) -> Path:
    """The file a write to ``path`` changes.

    Parameters
    ----------
    path : str or pathlib.Path
        The store as the user named it.

    Returns
    -------
    pathlib.Path
        The symlink's target for a symlinked store (the link stays a link), else ``path``.
    """
    path = Path(path)
    return path.resolve() if path.is_symlink() else path


def _lock_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.lock")


def _holder(lock_path: Path) -> str:
    """Who holds the lock, as its holder wrote it (pid, host, command)."""
    try:
        text = lock_path.read_text(encoding="utf-8", errors="replace").strip()
        info = json.loads(text) if text else {}
        return f"pid {info.get('pid', '?')} on {info.get('host', '?')} ({info.get('command', '?')})"
    except (OSError, ValueError, AttributeError):
        return "another process"


@contextlib.contextmanager
def locked(path: str | Path, wait_s: float = DEFAULT_WAIT_S) -> Iterator[None]:
    """Hold the store's writer lock (``.<store>.lock`` beside it) for the block.

    Every writer takes it around its whole read–decide–write, so that two writers never race
    (the later one would otherwise replace the earlier one's result). A writer that finds the
    lock taken says who holds it (pid, host, command, written into the lock file by the holder)
    on stderr and waits up to ``wait_s`` seconds, then gives up with a one-line
    :class:`StoreError`. Re-entrant within one process.

    Parameters
    ----------
    path : str or pathlib.Path
        The store (a symlink is resolved: the lock belongs to the target).
    wait_s : float
        Longest wait for another writer's lock, s.

    Yields
    ------
    None
        Control, with the lock held.
    """
    target = store_target(path)
    key = target.absolute()
    with _held_guard:
        if key in _held:
            _held[key] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield
        finally:
            with _held_guard:
                _held[key] -= 1
        return
    lock_path = _lock_path(target)
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise StoreError(
            f"{path}: cannot create the lock file {lock_path} ({exc.strerror or exc}); "
            "the store's folder must be writable to write the store"
        ) from None
    try:
        deadline = time.monotonic() + max(0.0, float(wait_s))
        said = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise StoreError(
                        f"{path}: locked by {_holder(lock_path)} for more than {wait_s:g} s; "
                        "try again when it is done (or wait longer with --wait SECONDS)"
                    ) from None
                if not said:
                    print(
                        f"aetool: {path} is locked by {_holder(lock_path)}; waiting up to {wait_s:g} s",
                        file=sys.stderr,
                        flush=True,
                    )
                    said = True
                time.sleep(_LOCK_POLL_S)
        with contextlib.suppress(OSError):  # who holds it, for the message of a waiting writer
            info = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "command": " ".join(sys.argv)[:200],
            }
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(info).encode(), 0)
        with _held_guard:
            _held[key] = 1
        try:
            yield
        finally:
            with _held_guard:
                del _held[key]
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _temporaries(path: Path) -> list[Path]:
    pattern = re.compile(rf"\.{re.escape(path.name)}\.[0-9a-f]{{{_TMP_HEX}}}\.tmp")
    with contextlib.suppress(OSError):
        return [p for p in path.parent.iterdir() if pattern.fullmatch(p.name)]
    return []


def _remove_stale_temporaries(path: Path) -> None:
    # left behind by a process that was killed mid-write; we hold the lock, so none is live
    for stale in _temporaries(path):
        with contextlib.suppress(OSError):
            stale.unlink()


def links_in(f: h5py.File | h5py.Group) -> list[tuple[str, str]]:
    """Every soft or external link in an HDF5 file (links are not followed).

    Parameters
    ----------
    f : h5py.File or h5py.Group
        The open file (or a group: its links, named from the file's root).

    Returns
    -------
    list of tuple of str
        ``(path, kind)`` per link, ``kind`` saying where it points.
    """
    return [(where, kind) for where, kind, _ in _raw_links(f)]


def _raw_links(f: h5py.File | h5py.Group) -> list[tuple[str, str, Any]]:
    """``(path, kind, value)`` of every link but hard ones; ``value`` is an external link's
    ``(file name, object path)``, else ``None``.

    HDF5's own walk (H5Lvisit) with the link's type from its info: the high-level
    ``visititems_links`` looks every link up again by name, some 0.1 ms each, which made a
    write's checks cost a few milliseconds per recording the store holds.
    """
    found: list[tuple[str, str, Any]] = []
    links = f.id.links
    base = f.name.rstrip("/")

    def visit(name: bytes, info: Any) -> None:
        if info.type == h5py.h5l.TYPE_HARD:
            return
        where = f"{base}/{name.decode('utf-8', 'replace')}"
        value = links.get_val(name)
        if info.type == h5py.h5l.TYPE_SOFT:
            found.append((where, f"soft link to {value.decode('utf-8', 'replace')}", None))
        elif info.type == h5py.h5l.TYPE_EXTERNAL:
            file_name, path = (v.decode("utf-8", "replace") for v in value)
            found.append((where, f"external link to {file_name}:{path}", (file_name, path)))
        else:
            found.append((where, f"user-defined link (type {int(info.type)})", None))

    links.visit(visit, info=True)
    return found


def _check_writable_target(path: Path, target: Path) -> os.stat_result | None:
    """The target's stat if it exists; refuses what an atomic replace would silently break."""
    if not target.exists():
        if not target.parent.exists():
            raise StoreError(f"{path}: folder {target.parent} does not exist")
        return None
    if not target.is_file():
        raise StoreError(
            f"{path}: not a regular file, so not an aetool store (refusing to touch it)"
        )
    check_store(target)
    st = target.stat()
    if st.st_nlink > 1:
        # the rename replaces this name only: the other names would keep the old content, so
        # the "same" store would silently differ depending on the name used to open it
        raise StoreError(
            f"{path}: has {st.st_nlink} hard links; a write replaces only this name and would leave "
            "the others on the old content: remove the other links (or copy the store) first"
        )
    return st


def _keep_ownership(tmp: Path, st: os.stat_result) -> None:
    """Give the new copy the store's mode, owner and group (a copy starts as ours, 0o644)."""
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    with contextlib.suppress(PermissionError):  # only root may give a file away
        os.chown(tmp, st.st_uid, st.st_gid)
    with contextlib.suppress(PermissionError):  # the group alone, where we belong to it
        os.chown(tmp, -1, st.st_gid)


def _check_free_space(path: Path, target: Path, st: os.stat_result | None, need_bytes: int) -> None:
    """Refuse a write that cannot fit: the copy of the store plus what will be added."""
    try:
        free = shutil.disk_usage(target.parent).free
    except OSError:
        return
    need = (st.st_size if st is not None else 0) + int(need_bytes) + _SPACE_MARGIN_BYTES
    if need > free:
        raise StoreError(
            f"{path}: needs about {need / 1e6:.1f} MB free beside the store (a copy of the store plus the new "
            f"data) but {target.parent} has {free / 1e6:.1f} MB; the store is unchanged"
        )


#: HDF5 metadata and attributes on top of the samples, bytes
_SPACE_MARGIN_BYTES = 1 << 20


# --------------------------------------------------------------------------- the linked layout

#: root attribute of a linked store's index: the layout's name (absent in a single-file store)
LAYOUT_ATTR = "aetool_layout"
LINKED = "linked"
#: schema of the linked layout's index (a schema-1 reader refuses it as newer, not as damaged)
LINKED_SCHEMA = 2
#: store layouts: one file, or an index plus one part file per recording and product
LAYOUTS = ("single-file", LINKED)
#: the layout a new store is created in: linked, whose writes cost the same however much the
#: store holds (a single-file store copies itself on every write). It is two things, the index
#: and its folder, copied together; ``aetool store pack`` makes one file of it for sharing, and
#: ``--layout single-file`` creates a single-file store
NEW_STORE_LAYOUT = LINKED
#: the folder of a linked store's part files: ``<store name>.d`` beside the index
PARTS_SUFFIX = ".d"
#: part file names: ``<id slug>.<kind>.g<generation>.<16 hex>.h5``; unique, never reused, so a
#: part is written once and never changed (a name always stands for the same bytes)
_PART_RE = re.compile(r"[A-Za-z0-9_-]{0,40}\.(rec|proc)\.g[0-9]+\.[0-9a-f]{16}\.h5")
#: root attribute of the index: JSON ``{part name: [size, mtime_ns, inode]}`` as each part was
#: when written, so that a write opens (to check it holds no link) only a part that changed since
#: (parts are never written again, so one that did was changed by something else)
PART_STATS_ATTR = "aetool_part_stats"
#: root attribute of the index: its size in bytes when it was last rebuilt (compact); a write
#: copies the index and changes only what it writes, and rebuilds it once it has grown past
#: :data:`_INDEX_SLACK` times that (plus :data:`_INDEX_SLACK_BYTES`) with dead space
INDEX_COMPACT_ATTR = "aetool_index_compact_bytes"
_INDEX_SLACK = 2
_INDEX_SLACK_BYTES = 64 << 10
#: the attribute's value in an index written compact (rebuilt or new): the next write records
#: that index's size (a file's size is only known once it is closed)
_INDEX_JUST_REBUILT = -1
#: root attribute of the index: JSON ``{"last_generation": g, "recordings": {id: [source
#: sha256, source path, channel-map sha256]}}``, what a re-ingest compares, so that it reads one
#: attribute instead of three per recording; trusted only while ``g`` is the root's
#: ``last_generation`` and the ids are the index's (any writer adding a recording advances it)
SOURCES_ATTR = "aetool_sources"
#: root attributes that describe the layout rather than the content (not compared)
_LAYOUT_ROOT_ATTRS = (
    LAYOUT_ATTR,
    SCHEMA_ATTR,
    PART_STATS_ATTR,
    INDEX_COMPACT_ATTR,
    SOURCES_ATTR,
    "aetool_version",
)
#: where each link of a recording group points inside its part file
_LINK_TARGETS = {"channels": "/recording/channels", "processed": "/processed"}
_PART_KIND = {"channels": "rec", "processed": "proc"}


def parts_folder(target: Path) -> Path:
    """The folder holding a linked store's part files.

    Parameters
    ----------
    target : pathlib.Path
        The store's index file (a symlink already resolved, see :func:`store_target`).

    Returns
    -------
    pathlib.Path
        ``<index name>.d`` beside the index.
    """
    return target.with_name(target.name + PARTS_SUFFIX)


def is_linked(path: str | Path) -> bool:
    """Whether an existing store is in the linked layout (an index plus part files).

    Parameters
    ----------
    path : str or pathlib.Path
        The store file.

    Returns
    -------
    bool
        True for a linked store, False for a single-file one.
    """
    with h5py.File(store_target(path), "r") as f:
        return _is_linked_file(f)


def _is_linked_file(f: h5py.File) -> bool:
    return _decode_attr(f.attrs.get(LAYOUT_ATTR, "")) == LINKED


def _part_name(rec_id: str, kind: str, generation: int) -> str:
    slug = re.sub(r"[^A-Za-z0-9_-]", "_", rec_id)[:40]
    return f"{slug}.{kind}.g{generation}.{uuid.uuid4().hex[:16]}.h5"


def index_links(f: h5py.File, folder_name: str) -> dict[str, dict[str, str]]:
    """The part files a linked store's index refers to, checked.

    The index may hold only external links ``/recordings/<id>/channels`` and
    ``/recordings/<id>/processed`` into its own parts folder (a relative path
    ``<folder>/<part name>``), pointing at ``/recording/channels`` and ``/processed``; any other
    link is refused, since it would make the store depend on a file it does not manage.

    Parameters
    ----------
    f : h5py.File
        The open index (links are read, never followed).
    folder_name : str
        Name of the store's parts folder (``<index name>.d``).

    Returns
    -------
    dict
        Recording id to ``{"channels": part name, "processed": part name}`` (``processed``
        only where products exist).
    """
    found: dict[str, dict[str, str]] = {}
    for where, kind, external in _raw_links(f):
        parts = where.strip("/").split("/")
        ok = (
            external is not None
            and len(parts) == 3
            and parts[0] == "recordings"
            and parts[2] in _LINK_TARGETS
            and external[1] == _LINK_TARGETS[parts[2]]
        )
        if ok:
            folder, _, name = external[0].partition("/")
            ok = folder == folder_name and _PART_RE.fullmatch(name) is not None
            if (
                not ok
                and folder.endswith(PARTS_SUFFIX)
                and "/" not in name
                and _PART_RE.fullmatch(name)
            ):
                # the parts folder is named after the index: this index was renamed (or copied
                # under another name), and its folder would be shared with the original
                raise StoreError(
                    f"{f.filename}: {where} links into {folder}/, the parts folder of a store named "
                    f"{folder[: -len(PARTS_SUFFIX)]!r} (this index was renamed: give it that name back, beside "
                    f"that folder, or 'aetool store pack' the original into one file)"
                )
        if not ok:
            raise StoreError(
                f"{f.filename}: {where} is a {kind}; a store links only to its own part files "
                f"({folder_name}/...), so it is not a store this version can read or write"
            )
        found.setdefault(parts[1], {})[parts[2]] = name
    return found


def missing_part(folder: Path, part: str, rec_id: str) -> str | None:
    """Why a part file a linked store's index names is not in the store's own parts folder.

    Checked before a link is followed: HDF5 looks for a relative external file beside the
    index first but then in the current folder, so an index copied without its folder, opened
    from the original store's folder, would otherwise read the original's parts.

    Parameters
    ----------
    folder : pathlib.Path
        The store's parts folder (:func:`parts_folder` of the index).
    part : str
        The part file's name, as the index's link gives it.
    rec_id : str
        The recording the link belongs to, for the message.

    Returns
    -------
    str or None
        What is missing, for a one-line message; ``None`` when the part file is there.
    """
    if not folder.is_dir():
        return (
            f"its parts folder {folder.name}/ is missing beside it (a linked store is the index and "
            "that folder: copy or move both, or make one file of it with 'aetool store pack')"
        )
    if not (folder / part).is_file():
        return f"part file {folder.name}/{part} of recording {rec_id!r} is missing"
    return None


def _part_links(part: h5py.File, rec_id: str) -> list[tuple[str, str]]:
    """Links inside a part file, named by where they appear in the store's tree."""
    out = []
    for where, kind in links_in(part):
        rel = where.strip("/").split("/", 1)
        inner = rel[1] if rel[0] == "recording" and len(rel) > 1 else where.strip("/")
        out.append((f"/recordings/{rec_id}/{inner}", kind))
    return out


class StoreWriter:
    """One write to a store, as :func:`transaction` yields it.

    Writers (ingest, process) say what changes, and the layout decides how it is written:
    into a copy of a single-file store, or into new part files of a linked store whose index
    is then replaced. Nothing is visible to readers before the transaction ends without an
    exception.
    """

    def ids(self) -> list[str]:
        """Recording ids the store holds in this transaction.

        Returns
        -------
        list of str
            The ids, in the index's order.
        """
        raise NotImplementedError

    def generation(self, rec_id: str) -> int | None:
        """A recording's generation as it stands in this transaction.

        Parameters
        ----------
        rec_id : str
            Recording id.

        Returns
        -------
        int or None
            Its generation, ``None`` when the store holds no such recording.
        """
        raise NotImplementedError

    def new_recording(self, rec_id: str, need_bytes: int = 0) -> h5py.Group:
        """Start a recording (replacing one of the same id when the transaction ends).

        Parameters
        ----------
        rec_id : str
            Recording id (a checked name).
        need_bytes : int
            Bytes of samples it will hold, reserved before anything is written.

        Returns
        -------
        h5py.Group
            The recording's group, with its ``generation`` set; the writer adds the
            ``channels`` group and the attributes.
        """
        raise NotImplementedError

    def drop_recording(self, rec_id: str) -> None:
        """Take a recording out of the store in this transaction.

        Parameters
        ----------
        rec_id : str
            Recording id.
        """
        raise NotImplementedError

    def write_processed(self, rec_id: str, tree: Mapping[str, Any] | str | Path) -> None:
        """Write (replace) a recording's ``processed`` products.

        Parameters
        ----------
        rec_id : str
            Recording id; the store must hold it.
        tree : Mapping, str or pathlib.Path
            What :func:`write_tree` writes as ``/recordings/<id>/processed``, or a file
            :func:`stage_processed` wrote (beside the store, a linked store takes it over as
            the products' part file; else its ``/processed`` is copied in, byte for byte).
        """
        raise NotImplementedError


class _SingleFileWriter(StoreWriter):
    """Writes into the temporary copy of a single-file store.

    Indexing gives the copy's items (``writer["recordings"]``), as the ``h5py.File`` that
    single-file transactions used to yield did: code that writes groups directly keeps working
    on single-file stores.
    """

    def __init__(self, f: h5py.File):
        self.file = f

    def __getitem__(self, name: str) -> Any:
        return self.file[name]

    def ids(self) -> list[str]:
        return list(self.file["recordings"])

    def generation(self, rec_id: str) -> int | None:
        recs = self.file["recordings"]
        return generation_of(recs[rec_id]) if rec_id in recs else None

    def new_recording(self, rec_id: str, need_bytes: int = 0) -> h5py.Group:
        recs = self.file["recordings"]
        check_name(rec_id, "recording id")
        if rec_id in recs:
            del recs[rec_id]  # --force: replaced inside the transaction, so still atomic
        g = recs.create_group(rec_id)
        g.attrs[GENERATION_ATTR] = next_generation(self.file)
        return g

    def drop_recording(self, rec_id: str) -> None:
        del self.file["recordings"][rec_id]

    def write_processed(self, rec_id: str, tree: Mapping[str, Any] | str | Path) -> None:
        g = self.file["recordings"][rec_id]
        if isinstance(tree, Mapping):
            write_tree(g, "processed", tree)
            return
        _copy_staged_processed(tree, g)


class _LinkedWriter(StoreWriter):
    """Writes new part files and a new index for a linked store.

    The new index starts as a byte copy of the old one (a few kB), under a temporary name,
    and only the groups of the recordings this write changes are modified in it, so that a
    write costs next to nothing per recording the store already holds. The old index is
    never written. Deleted and rewritten HDF5 objects leave dead space in a file, so once the
    index has grown past twice what a rebuilt one would take it is rebuilt instead, group by
    group (links copied as links). Parts are written under temporary names beside the store,
    renamed into the parts folder when complete, and linked from the new index, which then
    replaces the old.
    """

    def __init__(self, path: Path, target: Path, st: os.stat_result | None):
        self.path, self.target, self.st = path, target, st
        self.folder = parts_folder(target)
        self.index_tmp = _temporary(target)
        #: parts written in this transaction: final name -> (temporary, open file, flusher)
        self.pending: dict[str, tuple[Path, h5py.File, _WriteBehind]] = {}
        self.renamed: list[Path] = []
        self.replaced = False
        self.index: h5py.File | None = None
        #: whether the new index was rebuilt (compacted) rather than copied
        self.rebuilt = False
        #: recordings this write adds, replaces or drops (the others' groups are not touched)
        self.touched: set[str] = set()
        #: the old index's record of its sources, where it can be trusted
        self.old_sources: dict[str, list[str]] | None = None
        if st is None:
            self.old_parts: set[str] = set()
            self._refuse_foreign_parts()
            _reserve_new(self.index_tmp, 0)
            self.index = h5py.File(self.index_tmp, "a")
            self.index.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
            self.index.create_group("recordings")
            self.index.attrs[INDEX_COMPACT_ATTR] = _INDEX_JUST_REBUILT
        else:
            try:
                self._start_from_old(st)
            except BaseException:
                if self.index is not None:
                    with contextlib.suppress(Exception):
                        self.index.close()
                with contextlib.suppress(OSError):
                    self.index_tmp.unlink()
                raise
        assert self.index is not None
        self.index.attrs[SCHEMA_ATTR] = LINKED_SCHEMA
        self.index.attrs[LAYOUT_ATTR] = LINKED
        self.index.attrs["aetool_version"] = __version__

    def _start_from_old(self, st: os.stat_result) -> None:
        """The new index as a copy of the old one, checked; rebuilt when it has grown slack."""
        shutil.copyfile(self.target, self.index_tmp)
        _reserve(self.index_tmp, 0)  # what this write adds to the index: within the margin
        self.index = h5py.File(self.index_tmp, "a")
        self.old_parts = self._check_old(self.index)
        self.old_sources = sources_record(self.index)
        compact = self.index.attrs.get(INDEX_COMPACT_ATTR)
        compact_bytes = int(compact) if isinstance(compact, int | np.integer) else 0
        if compact_bytes == _INDEX_JUST_REBUILT:
            # the old index was written compact by the last write: its size is the reference
            self.index.attrs[INDEX_COMPACT_ATTR] = st.st_size
            return
        if compact_bytes > 0 and st.st_size <= _INDEX_SLACK * compact_bytes + _INDEX_SLACK_BYTES:
            return
        # an index from before the copies (no record of its compact size), or one that has
        # grown slack: rebuilt from the old one, group by group, into a new file
        self.index.close()
        self.index = None
        self.index_tmp.unlink()
        _reserve_new(self.index_tmp, st.st_size)
        self.index = h5py.File(self.index_tmp, "a")
        with h5py.File(self.target, "r") as old:
            for key in old.attrs:
                _copy_attr(old, self.index, key)
            for name in old:
                # H5Ocopy copies the external links as links (expand_external is off); members
                # other than /recordings are kept, never dropped silently
                old.copy(old[name], self.index, name=name)
        self.index.attrs[INDEX_COMPACT_ATTR] = _INDEX_JUST_REBUILT
        self.rebuilt = True

    def _refuse_foreign_parts(self) -> None:
        if self.folder.exists() and (not self.folder.is_dir() or _part_files(self.folder)):
            raise StoreError(
                f"{self.path}: {self.folder} already exists and holds part files of a store whose index is "
                "gone; restore the index or move the folder away (nothing written)"
            )

    def _check_old(self, old: h5py.File) -> set[str]:
        """The parts the current index refers to; its links and its parts' links checked.

        Each part costs one ``stat``: a part whose size, mtime and inode are as the index
        recorded them when it was written is not opened (parts are never written again, so
        one that changed was changed by something else, and is opened and checked).
        """
        recs = old.get("recordings")
        if recs is None or not isinstance(recs, h5py.Group):
            raise StoreError(
                f"{self.path}: /recordings is not a group; not a store this version can write"
            )
        links = index_links(old, self.folder.name)
        known = _part_stats(old)
        names: set[str] = set()
        for rec_id, parts in links.items():
            for part in parts.values():
                names.add(part)
                try:
                    pst: os.stat_result | None = os.stat(self.folder / part)
                except OSError:
                    pst = None
                if pst is None or not stat.S_ISREG(pst.st_mode):
                    problem = missing_part(self.folder, part, rec_id) or (
                        f"part file {self.folder.name}/{part} of recording {rec_id!r} cannot be read"
                    )
                    raise StoreError(f"{self.path}: {problem}; the store is not written")
                if known.get(part) == [pst.st_size, pst.st_mtime_ns, pst.st_ino]:
                    continue  # as written: opening it again would only cost time
                try:
                    with h5py.File(self.folder / part, "r") as pf:
                        found = _part_links(pf, rec_id)
                except (OSError, RuntimeError, ValueError) as exc:
                    raise StoreError(
                        f"{self.path}: part file {self.folder.name}/{part} of recording {rec_id!r} cannot be "
                        f"opened ({_one_line(exc)}); the store is not written"
                    ) from None
                if found:
                    where, kind = found[0]
                    raise StoreError(
                        f"{self.path}: holds {where}, a {kind}; a store keeps its data in its own files, so it "
                        "is not written (remove the link with h5py or h5copy first)"
                    )
        return names

    def _recs(self) -> h5py.Group:
        assert self.index is not None
        return self.index["recordings"]

    def ids(self) -> list[str]:
        return list(self._recs())

    def generation(self, rec_id: str) -> int | None:
        recs = self._recs()
        return generation_of(recs[rec_id]) if rec_id in recs else None

    def _new_part(
        self, rec_id: str, kind: str, generation: int, need_bytes: int
    ) -> tuple[str, h5py.File]:
        name = _part_name(rec_id, kind, generation)
        tmp = _temporary(self.target)
        _reserve_new(tmp, need_bytes)
        part = h5py.File(tmp, "a")
        self.pending[name] = (tmp, part, _WriteBehind(tmp))
        if self.st is not None:
            _keep_ownership(tmp, self.st)
        part.attrs["aetool_part"] = "recording" if kind == "rec" else "processed"
        part.attrs["recording_id"] = rec_id
        part.attrs[GENERATION_ATTR] = generation
        part.attrs["aetool_version"] = __version__
        return name, part

    def _link(self, group: h5py.Group, what: str, name: str) -> None:
        if what in group:
            del group[what]
        group[what] = h5py.ExternalLink(f"{self.folder.name}/{name}", _LINK_TARGETS[what])

    def new_recording(self, rec_id: str, need_bytes: int = 0) -> h5py.Group:
        check_name(rec_id, "recording id")
        assert self.index is not None
        recs = self._recs()
        self.touched.add(rec_id)
        if rec_id in recs:
            del recs[rec_id]  # its parts are removed once the new index is durable
        generation = next_generation(self.index)
        entry = recs.create_group(rec_id)
        entry.attrs[GENERATION_ATTR] = generation
        name, part = self._new_part(rec_id, "rec", generation, need_bytes)
        self._link(entry, "channels", name)  # dangles until the part is renamed into place
        g = part.create_group("recording")
        g.attrs[GENERATION_ATTR] = generation
        return g

    def drop_recording(self, rec_id: str) -> None:
        recs = self._recs()
        self.touched.add(rec_id)
        link = recs[rec_id].get("channels", getlink=True)
        del recs[rec_id]
        name = link.filename.rpartition("/")[2] if isinstance(link, h5py.ExternalLink) else ""
        if name in self.pending:
            tmp, part, flusher = self.pending.pop(name)
            flusher.stop()
            part.close()
            with contextlib.suppress(OSError):
                tmp.unlink()

    def write_processed(self, rec_id: str, tree: Mapping[str, Any] | str | Path) -> None:
        entry = self._recs()[rec_id]
        generation = generation_of(entry)
        if not isinstance(tree, Mapping):
            name = self._adopt_part(Path(tree), rec_id, "proc", generation)
            if name is not None:
                self._link(entry, "processed", name)
                return
        name, part = self._new_part(rec_id, "proc", generation, tree_nbytes(tree))
        if isinstance(tree, Mapping):
            write_tree(part, "processed", tree)
        else:  # on another file system: copied into a new part
            _copy_staged_processed(tree, part)
        self._link(entry, "processed", name)

    def _adopt_part(self, staged: Path, rec_id: str, kind: str, generation: int) -> str | None:
        """Take a finished file over as a part (renamed, not copied); ``None`` when it cannot
        be renamed beside the store (another file system) and must be copied."""
        tmp = _temporary(self.target)
        try:
            os.rename(staged, tmp)
        except OSError:
            return None
        try:
            part = h5py.File(tmp, "a")
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        name = _part_name(rec_id, kind, generation)
        self.pending[name] = (tmp, part, _WriteBehind(tmp, background=False))
        if self.st is not None:
            _keep_ownership(tmp, self.st)
        part.attrs["aetool_part"] = "recording" if kind == "rec" else "processed"
        part.attrs["recording_id"] = rec_id
        part.attrs[GENERATION_ATTR] = generation
        part.attrs["aetool_version"] = __version__
        return name

    def commit(self, verify: Any = None) -> None:
        """Make the parts durable, then the index that refers to them, then drop old parts.

        ``verify(index_tmp)``, when given, checks the complete new store (parts in place, the
        index durable under its temporary name) before it replaces the old one.
        """
        assert self.index is not None
        recs = self._recs()
        for tmp, part, flusher in list(self.pending.values()):
            if "recording" in part:  # the recording's attributes are listed in the index too
                entry = recs[str(_decode_attr(part.attrs["recording_id"]))]
                for key in part["recording"].attrs:
                    _copy_attr(part["recording"], entry, key)
            part.close()  # the last metadata flush: may still find the disk full
            flusher.stop()
            _fsync_path(tmp)
        self.folder.mkdir(exist_ok=True)
        for name, (tmp, _, _) in list(self.pending.items()):
            final = self.folder / name
            os.rename(tmp, final)
            self.renamed.append(final)
            del self.pending[name]
        if self.renamed:
            _fsync_path(self.folder)
        referenced = {
            part
            for parts in index_links(self.index, self.folder.name).values()
            for part in parts.values()
        }
        stats = {k: v for k, v in _part_stats(self.index).items() if k in referenced}
        for final in self.renamed:
            stats[final.name] = _part_stat(final)
        self.index.attrs[PART_STATS_ATTR] = json.dumps(stats, sort_keys=True)
        self._write_sources()
        self.index.close()
        _fsync_path(self.index_tmp)
        if self.st is not None:
            _keep_ownership(self.index_tmp, self.st)
        if verify is not None:
            verify(self.index_tmp)
        os.replace(self.index_tmp, self.target)
        self.replaced = True
        _fsync_path(self.target.parent)
        _remove_orphans(self.folder, referenced)

    def _write_sources(self) -> None:
        """Update the index's record of its recordings' sources (:data:`SOURCES_ATTR`): the
        groups this write did not touch keep their entries, read from the old record."""
        assert self.index is not None
        recs = self._recs()
        old = self.old_sources
        entries = {}
        for rec_id in recs:
            if old is not None and rec_id in old and rec_id not in self.touched:
                entries[rec_id] = old[rec_id]
            else:
                entries[rec_id] = source_entry(recs[rec_id])
        record = {"last_generation": _last_generation(self.index), "recordings": entries}
        self.index.attrs[SOURCES_ATTR] = json.dumps(record, sort_keys=True)

    def abandon(self, exc: BaseException) -> None:
        """Throw away everything this transaction wrote; the store stays as it was."""
        for tmp, part, flusher in self.pending.values():
            flusher.stop()
            _abandon(part, tmp, exc)
            with contextlib.suppress(OSError):
                tmp.unlink()
        self.pending.clear()
        if not self.replaced:
            for final in self.renamed:  # complete parts no durable index refers to
                with contextlib.suppress(OSError):
                    final.unlink()
            if self.index is not None:
                _abandon(self.index, self.index_tmp, exc)
            with contextlib.suppress(OSError):
                self.index_tmp.unlink()


def _last_generation(f: h5py.File) -> int | None:
    value = f.attrs.get(_LAST_GENERATION_ATTR, 0)
    return int(value) if isinstance(value, int | np.integer) else None


def source_entry(group: h5py.Group) -> list[str]:
    """What a re-ingest compares of a recording: its source's sha256, path and map sha256.

    Parameters
    ----------
    group : h5py.Group
        The recording's group ``/recordings/<id>``.

    Returns
    -------
    list of str
        ``[source sha256, source path, channel-map sha256]`` (hex digests; the map's digest
        is computed from the ``channel_map`` text for recordings written before it was
        stored; empty strings where absent).
    """
    a = group.attrs

    def text(key: str) -> str:
        value = a.get(key, "")
        return value.decode() if isinstance(value, bytes) else str(value)

    map_sha = text("channel_map_sha256")
    if not map_sha:
        map_text = text("channel_map").strip()
        map_sha = hashlib.sha256(map_text.encode()).hexdigest() if map_text else ""
    return [text("source_sha256"), text("source_path"), map_sha]


def sources_record(f: h5py.File) -> dict[str, list[str]] | None:
    """A linked index's record of its recordings' sources, where it can be trusted.

    Parameters
    ----------
    f : h5py.File
        The open index.

    Returns
    -------
    dict or None
        Recording id to :func:`source_entry`; ``None`` when the index has no record, or one
        that another writer left behind (its generation or its ids are not the index's).
    """
    value = _decode_attr(f.attrs.get(SOURCES_ATTR, ""))
    if not isinstance(value, dict):
        return None
    entries = value.get("recordings")
    recs = f.get("recordings")
    if (
        not isinstance(entries, dict)
        or value.get("last_generation") != _last_generation(f)
        or not isinstance(recs, h5py.Group)
        or sorted(recs) != sorted(entries)
    ):
        return None
    for entry in entries.values():
        if not (
            isinstance(entry, list) and len(entry) == 3 and all(isinstance(x, str) for x in entry)
        ):
            return None
    return entries


def _part_stats(index: h5py.File) -> dict[str, Any]:
    """The index's record of its parts as written (empty when absent or damaged)."""
    value = _decode_attr(index.attrs.get(PART_STATS_ATTR, "{}"))  # JSON text comes back decoded
    return value if isinstance(value, dict) else {}


def _part_stat(path: Path) -> list[int]:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def _copy_attr(src: h5py.HLObject, dst: h5py.HLObject, key: str) -> None:
    """Copy one attribute with its exact HDF5 type (a plain assignment may change it)."""
    if key in dst.attrs:
        del dst.attrs[key]
    dst.attrs.create(key, src.attrs[key], dtype=src.attrs.get_id(key).dtype)


def _part_files(folder: Path) -> list[Path]:
    with contextlib.suppress(OSError):
        return [p for p in folder.iterdir() if _PART_RE.fullmatch(p.name)]
    return []


def _remove_orphans(folder: Path, referenced: set[str]) -> None:
    """Remove part files the durable index does not refer to (dropped by this write, or
    left by a killed one). Runs under the lock, so no other writer's part is in flight."""
    removed = False
    for part in _part_files(folder):
        if part.name not in referenced:
            with contextlib.suppress(OSError):
                part.unlink()
                removed = True
    if removed:
        with contextlib.suppress(OSError):
            _fsync_path(folder)


def _temporary(target: Path) -> Path:
    return target.with_name(f".{target.name}.{uuid.uuid4().hex[:_TMP_HEX]}.tmp")


def _reserve_new(tmp: Path, need_bytes: int) -> None:
    """Create an empty HDF5 file with ``need_bytes`` of disk reserved behind it."""
    h5py.File(tmp, "w").close()
    try:
        _reserve(tmp, need_bytes)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def transaction(
    path: str | Path, wait_s: float = DEFAULT_WAIT_S, need_bytes: int = 0, layout: str | None = None
) -> Iterator[StoreWriter]:
    """Open the store for writing as one atomic change.

    A new store is created in ``layout``; an existing store is written in its own
    layout (``acquisition_formats/HDF5_LAYOUT.md``): a linked store gets new part files and a
    new index (the cost of a write does not depend on what the store holds); a single-file
    store is copied, changed and renamed over itself. When the block ends without an exception
    the change replaces the store atomically, otherwise everything written is deleted and the
    store is untouched. A symlinked store is written through to its target; the store's mode,
    owner and group are kept. A store with HDF5 links other than a linked store's own, or with
    more than one hard link, is refused.

    Parameters
    ----------
    path : str or pathlib.Path
        The store (created when absent).
    wait_s : float
        Longest wait for another writer's lock, s.
    need_bytes : int
        Bytes the write will add (0 when unknown), checked against the free space first.
    layout : str or None
        Layout of a store this write creates: ``linked`` or ``single-file`` (``None``:
        :data:`NEW_STORE_LAYOUT`); an existing store keeps its own.

    Yields
    ------
    StoreWriter
        What the writer changes the store through.
    """
    path = Path(path)
    layout = NEW_STORE_LAYOUT if layout is None else layout
    if layout not in LAYOUTS:
        raise StoreError(f"{path}: layout {layout!r}: expected one of {', '.join(LAYOUTS)}")
    target = store_target(path)
    _check_writable_target(path, target)
    with locked(path, wait_s):
        st = _check_writable_target(path, target)  # again: another writer may have created it
        _remove_stale_temporaries(target)
        if (st is None and layout == LINKED) or (st is not None and is_linked(target)):
            yield from _linked_transaction(path, target, st, need_bytes)
        else:
            yield from _single_file_transaction(path, target, st, need_bytes)


def _linked_transaction(
    path: Path, target: Path, st: os.stat_result | None, need_bytes: int
) -> Iterator[StoreWriter]:
    writer: _LinkedWriter | None = None
    try:
        _check_free_space(path, target, st, need_bytes)  # st: the index only, not the data
        writer = _LinkedWriter(path, target, st)
        _remove_orphans(writer.folder, writer.old_parts)  # left by a killed writer
        yield writer
        writer.commit()
    except BaseException as exc:
        if writer is not None:
            writer.abandon(exc)
        _raise_write_failure(path, exc)
        raise


def _raise_write_failure(path: Path, exc: BaseException) -> None:
    if isinstance(exc, OSError | RuntimeError) and not isinstance(exc, FileNotFoundError):
        # disk full, quota, I/O error (h5py raises RuntimeError where a flush fails):
        # say so in one line; the store is as it was
        raise StoreError(
            f"{path}: write failed ({_write_failure(exc)}); the store is unchanged"
        ) from None


def _single_file_transaction(
    path: Path, target: Path, st: os.stat_result | None, need_bytes: int
) -> Iterator[StoreWriter]:
    """Copy-on-write of a whole single-file store (its write cost grows with its size)."""
    _check_free_space(path, target, st, need_bytes)
    tmp = _temporary(target)
    flusher: _WriteBehind | None = None
    f: h5py.File | None = None
    try:
        if st is not None:
            shutil.copyfile(target, tmp)
            _keep_ownership(tmp, st)
        elif need_bytes > 0:
            h5py.File(tmp, "w").close()  # an empty HDF5 file, to reserve space behind
        if need_bytes > 0:
            _reserve(tmp, need_bytes)
        f = h5py.File(tmp, "a")
        links = links_in(f)
        if links:
            where, kind = links[0]
            raise StoreError(
                f"{path}: holds {where}, a {kind}; a store keeps its data in itself, so it is "
                "not written (remove the link with h5py or h5copy first)"
            )
        if SCHEMA_ATTR not in f.attrs:
            f.attrs[SCHEMA_ATTR] = SINGLE_FILE_SCHEMA
            f.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
        f.attrs["aetool_version"] = __version__
        if "recordings" in f and not isinstance(f["recordings"], h5py.Group):
            raise StoreError(
                f"{path}: /recordings is not a group; not a store this version can write"
            )
        f.require_group("recordings")
        flusher = _WriteBehind(tmp)
        yield _SingleFileWriter(f)
        f.close()  # the last metadata flush: may still find the disk full
        flusher.stop()
        _fsync_path(tmp)
        os.replace(tmp, target)
        _fsync_path(target.parent)
    except BaseException as exc:
        if flusher is not None:
            flusher.stop()
        if f is not None:
            _abandon(f, tmp, exc)
        with contextlib.suppress(OSError):
            tmp.unlink()
        _raise_write_failure(path, exc)
        raise


def _reserve(tmp: Path, need_bytes: int) -> None:
    """Allocate the disk space the write will take before HDF5 writes any of it.

    HDF5 does not survive running out of space mid-write (see :func:`_abandon`); with the
    blocks allocated up front (``posix_fallocate``, which fails at once with ``ENOSPC``) it
    never does. The file's end moves past HDF5's end of data, which HDF5 accepts and cuts back
    when it closes the file.
    """
    fd = os.open(tmp, os.O_RDWR)
    try:
        size = os.fstat(fd).st_size
        if hasattr(os, "posix_fallocate"):
            try:
                os.posix_fallocate(fd, size, int(need_bytes) + _SPACE_MARGIN_BYTES)
            except OSError as exc:
                # a file system that cannot reserve (some network mounts) writes without it
                if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                    raise
    finally:
        os.close(fd)


def tree_nbytes(tree: Mapping[str, Any] | str | Path) -> int:
    """Bytes of the arrays in a :func:`write_tree` mapping (what a write of it adds, at most).

    Parameters
    ----------
    tree : Mapping, str or pathlib.Path
        Nested mapping of arrays, sub-mappings and attribute values; or a file
        :func:`stage_processed` wrote.

    Returns
    -------
    int
        Sum of ``nbytes`` of every array in it (a staged file: its size), bytes.
    """
    if not isinstance(tree, Mapping):
        return Path(tree).stat().st_size
    total = 0
    for value in tree.values():
        if isinstance(value, np.ndarray):
            total += value.nbytes
        elif isinstance(value, Mapping):
            total += tree_nbytes(value)
    return total


def _abandon(f: h5py.File, tmp: Path, exc: BaseException) -> None:
    """Close a temporary copy that will be thrown away, so that HDF5 holds nothing of it.

    After a failed write (a full disk) HDF5 still holds dirty chunks and metadata, and the
    failed write's frames (kept by the exception's traceback) still hold its datasets. Closing
    the file then fails again, and the datasets are closed later, when the traceback goes:
    on identifiers HDF5 has half released, a segmentation fault after the error was reported.
    So the copy is first truncated to nothing, which gives the space back while HDF5 keeps its
    descriptor; the failed write's datasets are then released and closed (their flush now
    succeeds, into a file no one will read), and last the file itself.
    """
    import gc
    import traceback

    with contextlib.suppress(OSError):
        os.truncate(tmp, 0)
    traceback.clear_frames(exc.__traceback__)  # the datasets the failed write still held
    gc.collect()
    for _ in range(3):
        with contextlib.suppress(OSError):
            os.truncate(tmp, 0)
        try:
            if f.id.valid:
                f.close()
        except Exception:  # still failing: give the space back again and retry
            continue
        break


def _write_failure(exc: BaseException) -> str:
    """What went wrong with a write, short: HDF5's messages carry a whole write request."""
    text = str(exc)
    for code in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG):
        if getattr(exc, "errno", None) == code or f"errno = {code}," in text:
            return os.strerror(code)
    return getattr(exc, "strerror", None) or _one_line(exc)[:200]


def flush_dataset(ds: h5py.Dataset) -> None:
    """Write a dataset's cached chunks now, while a failure can still be raised and handled.

    A dataset that is only closed when its Python object goes away flushes in ``__dealloc__``,
    where h5py can only print a failure (a full disk) and HDF5 is left with a half-closed
    dataset it later crashes on. Every writer flushes its datasets before letting them go.

    Parameters
    ----------
    ds : h5py.Dataset
        The dataset just written.
    """
    ds.flush()


# --------------------------------------------------------------------------- writing


def find_runs(mask: np.ndarray, offset: int = 0) -> list[tuple[int, int]]:
    """Runs of true values in a boolean mask.

    Parameters
    ----------
    mask : numpy.ndarray
        1-D boolean mask (one value per sample).
    offset : int
        Sample index of ``mask[0]`` in the channel, samples.

    Returns
    -------
    list of tuple of int
        ``(start, stop)`` half-open sample ranges where ``mask`` is true, shifted by ``offset``.
    """
    if not mask.any():
        return []
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a) + offset, int(b) + offset) for a, b in zip(edges[::2], edges[1::2])]


def merge_runs(runs: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Merge touching or overlapping ranges (a run may straddle two chunks).

    Parameters
    ----------
    runs : list of tuple of int
        ``(start, stop)`` half-open sample ranges, in any order.

    Returns
    -------
    list of tuple of int
        Sorted, disjoint, non-touching ranges covering the same samples.
    """
    merged: list[list[int]] = []
    for a, b in sorted(runs):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged]


def _json_attr(value: Any) -> str:
    return json.dumps(value, default=str, sort_keys=True)


def write_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any]) -> None:
    """Write attributes; ``None`` is skipped, mappings and lists of mixed types become JSON.

    HDF5 strings cannot hold NUL: one inside a string a file gave (a damaged property, say) is
    stored as U+FFFD, so the text survives and the write does not fail.

    Parameters
    ----------
    obj : h5py.Group or h5py.Dataset
        Where the attributes go.
    attrs : Mapping
        Attribute name to value.
    """
    for key, value in attrs.items():
        if value is None:
            continue
        key = key.replace("\x00", "\ufffd")
        if isinstance(value, str):
            value = value.replace("\x00", "\ufffd")
        if isinstance(value, Mapping) or (
            isinstance(value, list | tuple) and not _homogeneous(value)
        ):
            obj.attrs[key] = _json_attr(value)
        elif isinstance(value, datetime):
            obj.attrs[key] = value.isoformat()
        elif isinstance(value, Path):
            obj.attrs[key] = str(value)
        else:
            obj.attrs[key] = value


def _homogeneous(values: Any) -> bool:
    return len(values) > 0 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    )


def write_tree(parent: h5py.Group, name: str, tree: Mapping[str, Any]) -> h5py.Group:
    """Write a nested mapping as a group.

    Arrays become datasets (gzip above 4096 elements), mappings sub-groups, everything else
    attributes. An existing group of that name is replaced.

    Parameters
    ----------
    parent : h5py.Group
        Group to write under.
    name : str
        Name of the new group.
    tree : Mapping
        Nested mapping of arrays, sub-mappings and attribute values.

    Returns
    -------
    h5py.Group
        The group written.
    """
    if name in parent:
        del parent[name]
    group = parent.create_group(name)
    attrs = {}
    for key, value in tree.items():
        if isinstance(value, np.ndarray):
            ds = group.create_dataset(
                key,
                data=value,
                **({"compression": "gzip", "compression_opts": 4} if value.size > 4096 else {}),
            )
            flush_dataset(ds)
        elif isinstance(value, Mapping):
            write_tree(group, key, value)
        else:
            attrs[key] = value
    write_attrs(group, attrs)
    return group


def read_tree(group: h5py.Group) -> dict[str, Any]:
    """The inverse of :func:`write_tree` (JSON attributes are decoded).

    Parameters
    ----------
    group : h5py.Group
        Group written by :func:`write_tree`.

    Returns
    -------
    dict
        Nested mapping of arrays (datasets read whole), sub-mappings and attribute values.
    """
    out: dict[str, Any] = {}
    for key, value in group.attrs.items():
        out[key] = _decode_attr(value)
    for key, item in group.items():
        out[key] = read_tree(item) if isinstance(item, h5py.Group) else item[()]
    return out


def _decode_attr(value: Any) -> Any:
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value[:1] in "[{":
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    if isinstance(value, np.generic):
        return value.item()
    return value


# --------------------------------------------------------------------------- reading


class Store:
    """A store opened for reading. Recordings are lazy: channel data stays on disk.

    The layout is checked when the store is opened (``/recordings`` a group, every recording
    a group with a ``channels`` group of 1-D real numeric datasets with a finite positive
    ``fs_hz``, no soft or external links but a linked store's own, valid names): a store
    damaged or written by another tool is a one-line :class:`StoreError` naming what is wrong,
    never a traceback later. Both layouts read the same way. A linked store's part files are
    all opened here and held open until :meth:`close`, so the store reads as it was when
    opened even while a writer replaces recordings and removes their old parts.
    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise StoreError(f"{self.path}: no such store")
        check_store(self.path)
        #: each recording's channels and processed groups (in a linked store: in its part files)
        self._channels: dict[str, h5py.Group] = {}
        self._processed: dict[str, h5py.Group] = {}
        try:
            # the resolved path: HDF5 looks for a link's file beside the file as it was opened
            self._file = h5py.File(store_target(self.path), "r")
        except (OSError, RuntimeError, ValueError) as exc:
            raise StoreError(f"{self.path}: HDF5 file cannot be opened ({_one_line(exc)})") from exc
        try:
            self.linked = _is_linked_file(self._file)
            self._ids = self._check_layout()
        except BaseException:
            self.close()
            raise

    def _bad(self, where: str, what: str) -> StoreError:
        return StoreError(f"{self.path}: {where} {what}; not a store this version can read")

    def _check_layout(self) -> list[str]:
        f = self._file
        try:
            links = links_in(f)
        except (RuntimeError, OSError, ValueError, KeyError) as exc:
            raise self._bad("its object tree", f"cannot be walked ({_one_line(exc)})") from None
        if self.linked:
            try:
                index_links(f, parts_folder(store_target(self.path)).name)
            except StoreError as exc:
                raise self._bad("its index", str(exc).partition(": ")[2].split(";")[0]) from None
        elif links:
            where, kind = links[0]
            raise self._bad(where, f"is a {kind}")
        if "recordings" not in f:
            return []
        recs = f["recordings"]
        if not isinstance(recs, h5py.Group):
            raise self._bad("/recordings", "is not a group")
        ids = list(recs)
        for rid in ids:
            where = f"/recordings/{rid}"
            problem = name_problem(rid)
            if problem:
                raise self._bad(f"recording id {rid!r}", problem)
            g = recs[rid]
            if not isinstance(g, h5py.Group):
                raise self._bad(where, "is not a group")
            channels = self._follow(g, rid, "channels")
            if not isinstance(channels, h5py.Group):
                raise self._bad(where, "has no 'channels' group")
            self._channels[rid] = channels
            processed = self._follow(g, rid, "processed")
            if isinstance(processed, h5py.Group):
                self._processed[rid] = processed
            for name, ds in channels.items():
                here = f"{where}/channels/{name}"
                problem = name_problem(name)
                if problem:
                    raise self._bad(f"{where}: channel name {name!r}", problem)
                if not isinstance(ds, h5py.Dataset):
                    raise self._bad(here, "is not a dataset")
                if ds.ndim != 1:
                    raise self._bad(here, f"has shape {ds.shape}, not 1-D samples")
                if ds.dtype.kind not in "iuf":
                    raise self._bad(here, f"has dtype {ds.dtype}, not real numbers")
                fs = ds.attrs.get("fs_hz")
                if not isinstance(fs, int | float | np.integer | np.floating) or not (
                    np.isfinite(fs) and fs > 0
                ):
                    raise self._bad(here, f"has fs_hz = {fs!r}, not a finite sample rate > 0 Hz")
        return ids

    def _follow(self, g: h5py.Group, rid: str, what: str) -> Any:
        """``g[what]``; in a linked store its part file is opened and checked for links."""
        link = g.get(what, getlink=True)
        if not isinstance(link, h5py.ExternalLink):
            return g.get(what)
        folder = parts_folder(store_target(self.path))
        name = link.filename.partition("/")[2]  # index_links checked the folder and the name
        problem = missing_part(folder, name, rid)
        if problem:
            raise StoreError(f"{self.path}: {problem}; the store cannot be read")
        try:
            item = g[what]
        except (KeyError, OSError, RuntimeError, ValueError) as exc:
            raise self._bad(
                f"/recordings/{rid}/{what}: its part file {link.filename}",
                f"cannot be opened ({_one_line(exc)[:120]})",
            ) from None
        if Path(item.file.filename).resolve() != (folder / name).resolve():
            raise self._bad(
                f"/recordings/{rid}/{what}",
                f"resolved to {item.file.filename}, not to its own part file",
            )
        inner = _part_links(item.file, rid)
        if inner:
            where, kind = inner[0]
            raise self._bad(where, f"is a {kind}")
        return item

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the store's files; recordings read from it can no longer read samples."""
        for group in (*self._channels.values(), *self._processed.values()):
            if group.id.valid and group.file.filename != self._file.filename:
                group.file.close()  # a part file, held open since the store was opened
        self._channels.clear()
        self._processed.clear()
        if self._file.id.valid:
            self._file.close()

    @property
    def ids(self) -> list[str]:
        """Recording ids in the store."""
        return list(self._ids)

    def __contains__(self, rec_id: str) -> bool:
        return rec_id in self._ids

    def __len__(self) -> int:
        return len(self._ids)

    def _group(self, rec_id: str) -> h5py.Group:
        if rec_id not in self._ids:  # never a path lookup: a listed id is one link name
            raise StoreError(
                f"{self.path}: no recording {rec_id!r} (recordings: {', '.join(self.ids) or 'none'})"
            )
        return self._file["recordings"][rec_id]

    def generation(self, rec_id: str) -> int:
        """The recording's generation (changes whenever it is ingested again).

        Parameters
        ----------
        rec_id : str
            Recording id.

        Returns
        -------
        int
            Its generation (0 for recordings written before generations existed).
        """
        return generation_of(self._group(rec_id))

    def recording(self, rec_id: str | None = None) -> Recording:
        """One recording, lazily (channel samples stay on disk until read).

        Parameters
        ----------
        rec_id : str or None
            Recording id; ``None`` for the only one of a store that holds one.

        Returns
        -------
        Recording
            Its channels (raw samples as stored, with scale, offset, unit and ``fs_hz`` in Hz)
            and metadata.
        """
        if rec_id is None:
            if len(self.ids) != 1:
                raise StoreError(
                    f"{self.path}: holds {len(self.ids)} recordings; name one with --id"
                )
            rec_id = self.ids[0]
        g = self._group(rec_id)
        try:
            return self._recording(rec_id, g)
        except (KeyError, ValueError, TypeError, OSError, RuntimeError) as exc:
            raise StoreError(
                f"{self.path}: recording {rec_id!r}: damaged attributes ({_one_line(exc)})"
            ) from None

    def _recording(self, rec_id: str, g: h5py.Group) -> Recording:
        channels = {}
        for name, ds in self._channels[rec_id].items():
            a = ds.attrs
            channels[name] = Channel(
                name=name,
                role=str(_decode_attr(a.get("role", "other"))),
                data=ds,
                fs_hz=float(a["fs_hz"]),
                unit=str(_decode_attr(a.get("unit", ""))),
                scale=float(a.get("scale", 1.0)),
                offset=float(a.get("offset", 0.0)),
                t0_s=float(a.get("t0_s", 0.0)),
                source_name=str(_decode_attr(a.get("source_name", name))),
                gaps=_ranges(a.get("gaps", "[]")),
                invalid=_ranges(a.get("invalid", "[]")),
                attrs=_mapping(a.get("source_attrs", "{}")),
            )
        a = {k: _decode_attr(v) for k, v in g.attrs.items()}
        start = a.get("start_time")
        return Recording(
            id=rec_id,
            channels=channels,
            start_time=datetime.fromisoformat(start) if start else None,
            rpm=a.get("rpm"),
            torque_Nm=a.get("torque_Nm"),
            source_path=a.get("source_path", ""),
            source_sha256=a.get("source_sha256", ""),
            format=a.get("format", ""),
            reader_version=a.get("reader_version", ""),
            channel_map=a.get("channel_map", ""),
            crank=_mapping(a.get("crank", {}) or {}),
            attrs=a,
            history=tuple(a.get("history", []) or []),
        )

    def __iter__(self) -> Iterator[Recording]:
        for rec_id in self.ids:
            yield self.recording(rec_id)

    def _repr_html_(self) -> str:
        from aetool._plotting import amplitude_text
        from aetool.channelmap import gain_dB_of

        parts = [f"<b>Store {html.escape(str(self.path))}</b>: {len(self.ids)} recording(s)"]
        for rec_id in self.ids:
            d = describe(self, rec_id)
            g = self._group(rec_id)
            gain = gain_dB_of(_decode_attr(g.attrs.get("channel_map", "")) or "")
            chans = ", ".join(
                f"{c['name']} ({c['role']}, {c['fs_hz']:.10g} Hz, {c['unit'] or 'no unit'})"
                for c in d["channels"]
            )
            op = "" if d["rpm"] is None else f", {d['rpm']:g} rpm"
            parts.append(
                f"<h4>{html.escape(rec_id)}</h4>{html.escape(d['format'])} from "
                f"{html.escape(d['source'])}{html.escape(op)}<br>channels: {html.escape(chans)}"
            )
            if gain is not None:
                parts.append(f"<br>AE preamplifier gain {gain:g} dB")
            if not d["processed"]:
                parts.append("<br>processed: nothing yet")
                continue
            tree = self.processed(rec_id)
            hist = " → ".join(
                str(h.get("step", "?")) for h in tree.get("history", []) if isinstance(h, dict)
            )
            parts.append(f"<br>processed ({html.escape(hist or ', '.join(d['processed']))}):")
            unit = str(tree.get("ae_rms", {}).get("unit", ""))
            rows = []
            for key in sorted(k for k in tree.get("events", {}) if k.startswith("window_")):
                e = tree["events"][key]
                w = np.asarray(e.get("window_deg", [np.nan, np.nan]), dtype=float).ravel()
                snr = e.get("snr_db")
                cells = [
                    f"{w[0]:g}–{w[-1]:g}",
                    "yes" if e.get("detected") else "no",
                    f"{e['peak_deg']:.2f}" if e.get("peak_deg") is not None else "–",
                    amplitude_text(e.get("amplitude"), unit, gain),
                    "–" if snr is None else f"{float(snr):.1f}",
                ]
                rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            if rows:
                parts.append(
                    "<table><tr><th>window [deg]</th><th>detected</th><th>peak [deg]</th>"
                    f"<th>amplitude [{html.escape(unit or '-')}{', dB_AE' if gain is not None else ''}]</th>"
                    "<th>SNR [dB]</th></tr>" + "".join(rows) + "</table>"
                )
        return "".join(parts)

    def processed(self, rec_id: str) -> dict[str, Any]:
        """What ``aetool process`` wrote for a recording.

        Parameters
        ----------
        rec_id : str
            Recording id.

        Returns
        -------
        dict
            The ``processed`` tree as :func:`read_tree` gives it (empty if nothing was written).
        """
        self._group(rec_id)  # a known id
        return read_tree(self._processed[rec_id]) if rec_id in self._processed else {}

    def summary(self) -> dict[str, Any]:
        """The ``recordings`` list of the ``info``/``ingest`` JSON contract.

        Returns
        -------
        dict
            ``{"store": path, "recordings": [describe(...) per recording]}``.
        """
        try:
            return {"store": str(self.path), "recordings": [describe(self, r) for r in self.ids]}
        except (KeyError, ValueError, TypeError, OSError, RuntimeError) as exc:
            raise StoreError(f"{self.path}: damaged attributes ({_one_line(exc)})") from None


def _ranges(value: Any) -> tuple[tuple[int, int], ...]:
    decoded = _decode_attr(value)
    if not isinstance(decoded, list) or not all(
        isinstance(r, list) and len(r) == 2 for r in decoded
    ):
        raise ValueError(f"sample ranges {decoded!r} are not a list of [start, stop] pairs")
    return tuple((int(a), int(b)) for a, b in decoded)


def _mapping(value: Any) -> dict[str, Any]:
    decoded = _decode_attr(value)
    if not isinstance(decoded, Mapping):
        raise ValueError(f"{decoded!r} is not a JSON object")
    return dict(decoded)


def describe(store: Store, rec_id: str) -> dict[str, Any]:
    """One recording as the ``info`` JSON describes it.

    Parameters
    ----------
    store : Store
        The open store.
    rec_id : str
        Recording id.

    Returns
    -------
    dict
        ``id``, ``source``, ``format``, ``sha256``, ``rpm`` [1/min], ``torque_Nm`` [N m],
        ``start_time``, ``channels`` (name, role, unit, ``fs_hz`` [Hz], samples, dtype) and
        ``processed`` (names of the product groups).
    """
    g = store._group(rec_id)
    a = g.attrs

    def text(key: str) -> str:
        return str(_decode_attr(a.get(key, "")))

    def number(key: str) -> float | None:
        if key not in a:
            return None
        value = _decode_attr(a[key])
        return float(value) if isinstance(value, int | float) and np.isfinite(value) else None

    rec = {
        "id": rec_id,
        "source": text("source_path"),
        "format": text("format"),
        "sha256": text("source_sha256"),
        "rpm": number("rpm"),
        "torque_Nm": number("torque_Nm"),
        "start_time": text("start_time") if "start_time" in a else None,
        "channels": [
            {
                "name": name,
                "role": str(_decode_attr(ds.attrs.get("role", "other"))),
                "unit": str(_decode_attr(ds.attrs.get("unit", ""))),
                "fs_hz": float(ds.attrs["fs_hz"]),
                "samples": int(ds.shape[0]),
                "dtype": str(ds.dtype),
            }
            for name, ds in store._channels[rec_id].items()
        ],
        "processed": sorted(store._processed[rec_id]) if rec_id in store._processed else [],
    }
    return rec


def open_store(path: str | Path) -> Store:
    """Open an aetool store for reading.

    Parameters
    ----------
    path : str or pathlib.Path
        The store file.

    Returns
    -------
    Store
        The open store (use as a context manager).
    """
    return Store(path)


# --------------------------------------------------------------------------- converting


def _storage_nbytes(group: h5py.Group) -> int:
    """Bytes the datasets under a group take on disk."""
    total = 0

    def visit(_: str, obj: Any) -> None:
        nonlocal total
        if isinstance(obj, h5py.Dataset):
            total += int(obj.id.get_storage_size())

    group.visititems(visit)
    return total


def _attrs_equal(
    a: h5py.AttributeManager, b: h5py.AttributeManager, skip: tuple[str, ...] = ()
) -> str | None:
    keys_a = sorted(k for k in a if k not in skip)
    keys_b = sorted(k for k in b if k not in skip)
    if keys_a != keys_b:
        return f"attributes {keys_a} != {keys_b}"
    for key in keys_a:
        va, vb = a[key], b[key]
        if a.get_id(key).dtype != b.get_id(key).dtype or not np.array_equal(
            np.asarray(va), np.asarray(vb)
        ):
            return f"attribute {key!r} differs"
    return None


def _same_bytes(a: h5py.Dataset, b: h5py.Dataset) -> bool:
    step = max(1, (8 << 20) // max(1, a.dtype.itemsize))
    for start in range(0, a.shape[0], step):
        block_a, block_b = a[start : start + step], b[start : start + step]
        if block_a.tobytes() != block_b.tobytes():  # bytes: NaN payloads count too
            return False
    return True


def compare_stores(a: h5py.Group, b: h5py.Group, where: str = "") -> str | None:
    """The first difference between two store trees, following links (``None``: identical).

    Groups must hold the same members in the same order, datasets the same dtype, shape,
    chunks, compression and bytes, every object the same attributes with the same HDF5 types.
    The roots' layout and schema attributes are not compared (they name the layout).

    Parameters
    ----------
    a : h5py.Group
        The first root (or any group).
    b : h5py.Group
        The second, compared with ``a``.
    where : str
        Path of ``a`` and ``b`` in their files, for the message.

    Returns
    -------
    str or None
        Where and how they first differ, or ``None``.
    """
    skip = _LAYOUT_ROOT_ATTRS if not where else ()
    problem = _attrs_equal(a.attrs, b.attrs, skip)
    if problem:
        return f"{where or '/'}: {problem}"
    if list(a) != list(b):
        return f"{where or '/'}: members {list(a)} != {list(b)}"
    for name in a:
        x, y, here = a[name], b[name], f"{where}/{name}"
        if isinstance(x, h5py.Group) and isinstance(y, h5py.Group):
            problem = compare_stores(x, y, here)
            if problem:
                return problem
        elif isinstance(x, h5py.Dataset) and isinstance(y, h5py.Dataset):
            same_layout = (x.dtype, x.shape, x.chunks, x.compression) == (
                y.dtype,
                y.shape,
                y.chunks,
                y.compression,
            )
            if not same_layout:
                return f"{here}: dtype, shape, chunks or compression differ"
            same = (
                _same_bytes(x, y)
                if x.ndim == 1
                else np.asarray(x[()]).tobytes() == np.asarray(y[()]).tobytes()
            )
            if not same:
                return f"{here}: data differ"
            problem = _attrs_equal(x.attrs, y.attrs)
            if problem:
                return f"{here}: {problem}"
        else:
            return f"{here}: a {type(x).__name__} against a {type(y).__name__}"
    return None


def upgrade(path: str | Path, wait_s: float = DEFAULT_WAIT_S) -> dict[str, Any]:
    """Convert a single-file store to the linked layout, atomically and verified.

    Every recording's channels and products are copied (H5Ocopy: same dtype, chunks,
    compression and attributes) into new part files, a new index linking them is written
    beside the store, and the whole new store is compared with the old one, byte for byte,
    before the index replaces the old file. Until then the old file is the store; any failure
    (a full disk, a killed process, a difference) leaves it as it was.

    Parameters
    ----------
    path : str or pathlib.Path
        The store.
    wait_s : float
        Longest wait for another writer's lock, s.

    Returns
    -------
    dict
        ``{"store", "layout": "linked", "converted": bool, "recordings": n, "bytes": b}``;
        ``converted`` is False for a store already linked.
    """
    path = Path(path)
    target = store_target(path)
    if not target.exists():
        raise StoreError(f"{path}: no such store")
    with locked(path, wait_s):
        st = _check_writable_target(path, target)
        assert st is not None
        _remove_stale_temporaries(target)
        if is_linked(target):
            with Store(path) as s:
                return {
                    "store": str(path),
                    "layout": LINKED,
                    "converted": False,
                    "recordings": len(s),
                    "bytes": 0,
                }
        with Store(path) as s:  # the reader's checks: links, names, channels
            n = len(s)
        writer: _LinkedWriter | None = None
        try:
            with h5py.File(target, "r") as old:
                recs = old.get("recordings", {})
                extra = [k for k in old if k != "recordings"]
                for rec_id in recs:
                    extra += [
                        f"recordings/{rec_id}/{k}" for k in recs[rec_id] if k not in _LINK_TARGETS
                    ]
                if extra:
                    raise StoreError(
                        f"{path}: holds /{extra[0]}, which the store layout does not define; not converted "
                        "(nothing would be dropped silently)"
                    )
                nbytes = _storage_nbytes(old)
                _check_free_space(path, target, None, nbytes)
                writer = _LinkedWriter(path, target, None)
                writer.st = st  # parts and index keep the store's mode, owner and group
                index = writer.index
                assert index is not None
                if "created" not in old.attrs:
                    del index.attrs["created"]  # the root keeps exactly the attributes it had
                for key in old.attrs:
                    if key not in (SCHEMA_ATTR, LAYOUT_ATTR, "aetool_version"):
                        _copy_attr(old, index, key)
                new_recs = index["recordings"]
                for rec_id in recs:
                    g = recs[rec_id]
                    entry = new_recs.create_group(rec_id)
                    for key in g.attrs:
                        _copy_attr(g, entry, key)
                    generation = generation_of(g)
                    name, part = writer._new_part(
                        rec_id, "rec", generation, _storage_nbytes(g["channels"])
                    )
                    held = part.create_group("recording")
                    for key in g.attrs:
                        _copy_attr(g, held, key)
                    old.copy(g["channels"], held, name="channels")
                    writer._link(entry, "channels", name)
                    if "processed" in g:
                        name, part = writer._new_part(
                            rec_id, "proc", generation, _storage_nbytes(g["processed"])
                        )
                        old.copy(g["processed"], part, name="processed")
                        writer._link(entry, "processed", name)

                def verify(index_tmp: Path) -> None:
                    with h5py.File(index_tmp, "r") as new:
                        difference = compare_stores(old, new)
                    if difference:
                        raise StoreError(
                            f"{path}: the converted store differs at {difference}; not converted"
                        )

                writer.commit(verify=verify)
        except BaseException as exc:
            if writer is not None:
                writer.abandon(exc)
            _raise_write_failure(path, exc)
            raise
        return {
            "store": str(path),
            "layout": LINKED,
            "converted": True,
            "recordings": n,
            "bytes": nbytes,
        }


def pack(path: str | Path, out: str | Path) -> dict[str, Any]:
    """Write a store's content as one single-file store (links resolved into it).

    For handing a store on as one file; the copy is verified against the store before it
    appears under ``out``, and an existing ``out`` is never replaced.

    Parameters
    ----------
    path : str or pathlib.Path
        The store (either layout).
    out : str or pathlib.Path
        The single-file store to create; must not exist.

    Returns
    -------
    dict
        ``{"store", "output", "layout": "single-file", "recordings": n, "bytes": size of out}``.
    """
    path, out = Path(path), Path(out)
    if out.exists() or out.is_symlink():
        raise StoreError(f"{out}: exists; pack never replaces a file (remove it or name another)")
    if not out.parent.is_dir():
        raise StoreError(f"{out}: folder {out.parent} does not exist")
    tmp = _temporary(out)
    with Store(path) as s:
        try:
            with h5py.File(tmp, "w") as dst:
                for key in s._file.attrs:
                    if key not in _LAYOUT_ROOT_ATTRS or key == "aetool_version":
                        _copy_attr(s._file, dst, key)
                dst.attrs[SCHEMA_ATTR] = SINGLE_FILE_SCHEMA
                recs = dst.create_group("recordings")
                for rec_id in s.ids:
                    g = s._group(rec_id)
                    entry = recs.create_group(rec_id)
                    for key in g.attrs:
                        _copy_attr(g, entry, key)
                    entry.copy(s._channels[rec_id], entry, name="channels")
                    if rec_id in s._processed:
                        entry.copy(s._processed[rec_id], entry, name="processed")
            with h5py.File(tmp, "r") as dst:
                difference = compare_stores(s._file, dst)
            if difference:
                raise StoreError(
                    f"{path}: the packed copy differs at {difference}; nothing written"
                )
            _fsync_path(tmp)
            os.link(tmp, out)  # fails rather than replace a file created meanwhile
            _fsync_path(out.parent)
        except BaseException as exc:
            _raise_write_failure(out, exc)
            raise
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()
        return {
            "store": str(path),
            "output": str(out),
            "layout": "single-file",
            "recordings": len(s),
            "bytes": out.stat().st_size,
        }


def stage_processed(staged: str | Path, tree: Mapping[str, Any]) -> None:
    """Write a recording's products into a file of their own, for a store's writer to take.

    A batch's process tasks write their products where they run, so that the one writer of
    the store only links them (:meth:`StoreWriter.write_processed` with the file's path) and
    never receives or writes them. The file holds ``/processed`` exactly as
    :func:`write_tree` writes it into the store; it is written under a temporary name and
    renamed to ``staged`` when complete, so a task that dies leaves no ``staged`` file.

    Parameters
    ----------
    staged : str or pathlib.Path
        The file to write (its folder must exist; beside the store for it to be taken over
        without a copy).
    tree : Mapping
        The products, as :func:`write_tree` takes them.
    """
    staged = Path(staged)
    tmp = staged.with_name(f".{staged.name}.{uuid.uuid4().hex[:_TMP_HEX]}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            write_tree(f, "processed", tree)
        # flushed here, on the task's machine: the writer's fsync at commit then finds
        # little left to write, instead of waiting for each product file in turn
        _fsync_path(tmp)
        os.replace(tmp, staged)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _copy_staged_processed(staged: str | Path, parent: h5py.Group) -> None:
    """Copy a staged file's ``/processed`` under ``parent`` (H5Ocopy: same bytes, chunks,
    compression and attribute types as :func:`write_tree` gave it)."""
    if "processed" in parent:
        del parent["processed"]
    with h5py.File(staged, "r") as f:
        f.copy(f["processed"], parent, name="processed")


def adopt_recording_part(w: StoreWriter, rec_id: str, staged: str | Path) -> bool:
    """Hand a finished file over to a linked store's transaction as a recording's part file.

    A batch ingest's workers write each recording into a file of its own (``/recording`` with
    its ``channels`` and attributes, see :func:`aetool.io.stage_recording`); in a linked store
    that file can become the recording's part as it is: it is moved (renamed, not copied) to
    the transaction's temporary name, given the part's attributes and the recording's
    generation, and renamed into the parts folder at commit like any part this transaction
    wrote. A single-file store, or a file on another file system, is left to the caller to
    copy.

    Parameters
    ----------
    w : StoreWriter
        The open transaction.
    rec_id : str
        Recording id (replaces one of that id when the transaction ends).
    staged : str or pathlib.Path
        The finished file; on success it is no longer at this path.

    Returns
    -------
    bool
        True when the file was taken over, False when nothing was done (not a linked store,
        or the file cannot be renamed beside the store) and the recording must be copied.
    """
    if not isinstance(w, _LinkedWriter):
        return False
    check_name(rec_id, "recording id")
    assert w.index is not None  # open for the whole transaction
    # the generation this recording gets, taken from the index only once the file is ours
    generation = int(w.index.attrs.get(_LAST_GENERATION_ATTR, 0)) + 1
    name = w._adopt_part(Path(staged), rec_id, "rec", generation)
    if name is None:  # another file system: copied by the caller
        return False
    recs = w._recs()
    w.touched.add(rec_id)
    if rec_id in recs:
        del recs[rec_id]  # its parts are removed once the new index is durable
    next_generation(w.index)  # advances the index's counter to `generation`, taken above
    entry = recs.create_group(rec_id)
    entry.attrs[GENERATION_ATTR] = generation
    w.pending[name][1]["recording"].attrs[GENERATION_ATTR] = generation
    w._link(entry, "channels", name)
    return True
