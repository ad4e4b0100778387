"""Cost of a small write into an empty store and into a store holding ≥ 2 GB, both layouts.

    python benchmarks/bench_store.py              # ≥ 2 GB store (≈ 2 minutes, ≈ 7 GB of disk)
    python benchmarks/bench_store.py --big-gb 0.5 # a smaller store, for a smoke run

A small ingest is a 0.8 MB binary recording (400 000 int16 samples at 1 MS/s). It is timed
(wall clock, the whole `aetool.io.ingest` call: lock, checks, write, fsync, atomic commit)

- into a linked store holding as many recordings as the big one, each of 1000 samples: what
  the number of recordings costs, apart from their bytes;
- into an empty linked store that exists (created, holding no recording, a new one each
  time), into a store path that does not exist yet (the ingest creates the store), and into
  a linked store holding ≥ 2 GB of real samples (random int16, so nothing is sparse or
  compressible), each ingest under a new id;
- into an empty single-file store and into the same ≥ 2 GB content as one single-file store
  (made with `aetool.store.pack`), the old layout, for contrast.

Each figure is the best and the median of ``--repeat`` ingests, all in the same run. Target:
the linked store's big/empty ratio within 10 % (≤ 1.10), against the existing empty store:
like the big one it has an index to read, check and replace, so the two differ only in what
they hold. A store created by the ingest skips those steps but creates the index and the parts
folder instead; its ratio is printed too (``linked_big_over_new``).

On a shared machine the fsyncs (the same number in both stores: counted and printed) wait on
other processes' disk traffic and dominate the spread, so the same ingests are timed a second
time with the store's fsync calls replaced by no-ops: that is the work of a write that could
depend on what the store holds (reading and rebuilding the index, checking the parts, writing
the part, renaming), without the disk queue's noise. Those figures are labelled "no fsync".
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

os.environ.setdefault("AETOOL_PROGRESS", "0")

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import ingest
from aetool.store import SCHEMA_ATTR, SINGLE_FILE_SCHEMA, is_linked, pack, transaction

FS = 1_000_000.0


def write_binary(path: Path, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    get_reader("binary").write(
        path, [Signal("AE", rng.integers(-30000, 30000, n, dtype=np.int16), FS)]
    )


def store_bytes(store: Path) -> int:
    folder = store.with_name(store.name + ".d")
    parts = list(folder.iterdir()) if folder.is_dir() else []
    return store.stat().st_size + sum(p.stat().st_size for p in parts)


def empty_single_file_store(path: Path) -> None:
    """An empty store as the single-file layout starts it (schema 1, an empty /recordings)."""
    with h5py.File(path, "w") as f:
        f.attrs[SCHEMA_ATTR] = SINGLE_FILE_SCHEMA
        f.create_group("recordings")


class SmallSources:
    """A fresh 0.8 MB recording for every ingest: the same bytes twice would be recognised by
    their sha256 and rolled back as a no-op, which is not the write being measured."""

    def __init__(self, folder: Path):
        self.folder, self.count = folder, 0

    def __call__(self) -> Path:
        self.count += 1
        path = self.folder / f"small{self.count}.bin"
        write_binary(path, 400_000, seed=1000 + self.count)
        return path


#: CPU time of this process per timed ingest, s, by the store's label (steadier than the wall
#: clock on a shared machine: it does not count waiting for the disk or for another process)
CPU_S: dict[str, list[float]] = {}


def time_small_ingests(
    store: Path, small: SmallSources, repeat: int, tag: str, label: str = ""
) -> list[float]:
    times = []
    for i in range(repeat):
        src = small()
        t0, c0 = time.perf_counter(), time.process_time()
        result = ingest(
            [src], store, rec_id=f"small-{tag}-{i}", layout="linked"
        )  # layout: a new store only
        times.append(time.perf_counter() - t0)
        CPU_S.setdefault(label, []).append(time.process_time() - c0)
        assert result["recordings"] and not result["unchanged"], result
        src.unlink()
    return times


def count_fsyncs(func) -> int:
    """How many fsync/fdatasync calls of the store's own a call makes (write-behind excluded)."""
    from aetool import store

    calls = 0
    real = store._fsync_path

    def counted(path):
        nonlocal calls
        calls += 1
        real(path)

    store._fsync_path = counted
    try:
        func()
    finally:
        store._fsync_path = real
    return calls


@contextlib.contextmanager
def no_fsync():
    """The store's fsyncs (and its background data flushes) replaced by no-ops."""
    from aetool import store

    saved = store._fsync_path, store._datasync
    store._fsync_path = lambda path: None
    store._datasync = lambda fd: None
    try:
        yield
    finally:
        store._fsync_path, store._datasync = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--big-gb", type=float, default=2.2, help="size of the big store, GB (default 2.2)"
    )
    parser.add_argument("--repeat", type=int, default=5, help="small ingests per store (default 5)")
    parser.add_argument(
        "--dir", type=Path, default=None, help="work folder (default: a temporary one)"
    )
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_store_", dir=args.dir))
    try:
        (work / "small").mkdir()
        small = SmallSources(work / "small")
        # the big store: a few large recordings of real (random) samples, ingested one by one
        big = work / "big" / "store.h5"
        big.parent.mkdir()
        n_big = 4
        per = int(args.big_gb * 1e9 / n_big / 2)
        t0 = time.perf_counter()
        for k in range(n_big):
            src = work / f"large{k}.bin"
            write_binary(src, per, seed=k + 1)
            ingest([src], big, layout="linked")
            src.unlink()
        build_s = time.perf_counter() - t0
        # as many recordings as the big store, each tiny: what the number of recordings costs
        few = work / "few" / "store.h5"
        few.parent.mkdir()
        for k in range(n_big):
            src = work / f"tiny{k}.bin"
            write_binary(src, 1000, seed=500 + k)
            ingest([src], few, layout="linked")
            src.unlink()
        assert is_linked(big)
        big_single = work / "big-single" / "store.h5"
        big_single.parent.mkdir()
        pack(big, big_single)
        (work / "empty").mkdir()
        fresh = iter(range(1_000_000))

        def empty_linked() -> Path:  # an existing store holding nothing, a new one each time
            path = work / "empty" / f"linked{next(fresh)}.h5"
            with transaction(path, layout="linked"):
                pass  # an empty write: creates the index and its parts folder
            return path

        def new_linked() -> Path:  # no store yet: the ingest creates it
            return work / "empty" / f"new{next(fresh)}.h5"

        def empty_single() -> Path:
            path = work / "empty" / f"single{next(fresh)}.h5"
            empty_single_file_store(path)
            return path

        sizes = {"linked": store_bytes(big), "single-file": big_single.stat().st_size}
        figures: dict[str, dict[str, float]] = {}
        # interleaved, so that a disturbance of the shared machine hits both sides alike
        runs: dict[str, list[float]] = {
            k: []
            for k in (
                "linked empty",
                "linked new",
                "linked few",
                "linked big",
                "single empty",
                "single big",
            )
        }
        for i in range(args.repeat):
            runs["linked empty"] += time_small_ingests(
                empty_linked(), small, 1, f"e{i}", "linked empty"
            )
            runs["linked new"] += time_small_ingests(new_linked(), small, 1, f"n{i}", "linked new")
            runs["linked big"] += time_small_ingests(big, small, 1, f"b{i}", "linked big")
            runs["linked few"] += time_small_ingests(few, small, 1, f"f{i}", "linked few")
            runs["single empty"] += time_small_ingests(
                empty_single(), small, 1, f"e{i}", "single empty"
            )
            runs["single big"] += time_small_ingests(big_single, small, 1, f"b{i}", "single big")
        for key, times in runs.items():
            figures[key] = {
                "best_s": min(times),
                "median_s": statistics.median(times),
                "median_cpu_s": statistics.median(CPU_S[key]),
            }
        counted = empty_linked()  # created before counting: only the ingest's own fsyncs
        fsyncs = count_fsyncs(lambda: time_small_ingests(counted, small, 1, "count-e"))
        fsyncs_big = count_fsyncs(lambda: time_small_ingests(big, small, 1, "count-b"))
        quiet: dict[str, list[float]] = {k: [] for k in runs}
        with no_fsync():
            for i in range(args.repeat):
                quiet["linked empty"] += time_small_ingests(
                    empty_linked(), small, 1, f"qe{i}", "linked empty (no fsync)"
                )
                quiet["linked new"] += time_small_ingests(
                    new_linked(), small, 1, f"qn{i}", "linked new (no fsync)"
                )
                quiet["linked big"] += time_small_ingests(
                    big, small, 1, f"qb{i}", "linked big (no fsync)"
                )
                quiet["linked few"] += time_small_ingests(
                    few, small, 1, f"qf{i}", "linked few (no fsync)"
                )
                if i < 2:  # each of these copies 2 GB: two are enough to show it
                    quiet["single empty"] += time_small_ingests(
                        empty_single(), small, 1, f"qe{i}", "single empty (no fsync)"
                    )
                    quiet["single big"] += time_small_ingests(
                        big_single, small, 1, f"qb{i}", "single big (no fsync)"
                    )
        for key, times in quiet.items():
            figures[f"{key} (no fsync)"] = {
                "best_s": min(times),
                "median_s": statistics.median(times),
                "median_cpu_s": statistics.median(CPU_S[f"{key} (no fsync)"]),
            }
        result = {
            "small_MB": 400_000 * 2 / 1e6,
            "big_store_GB": {k: v / 1e9 for k, v in sizes.items()},
            "big_store_build_s": build_s,
            "repeat": args.repeat,
            "figures": figures,
            "linked_big_over_empty": {
                "best": figures["linked big"]["best_s"] / figures["linked empty"]["best_s"],
                "median": figures["linked big"]["median_s"] / figures["linked empty"]["median_s"],
                "median_cpu": figures["linked big"]["median_cpu_s"]
                / figures["linked empty"]["median_cpu_s"],
                "target": 1.10,
            },
            "linked_big_over_new": {
                "best": figures["linked big"]["best_s"] / figures["linked new"]["best_s"],
                "median": figures["linked big"]["median_s"] / figures["linked new"]["median_s"],
            },
            "linked_big_over_few_tiny": {
                "median": figures["linked big"]["median_s"] / figures["linked few"]["median_s"],
                "median_no_fsync": figures["linked big (no fsync)"]["median_s"]
                / figures["linked few (no fsync)"]["median_s"],
            },
            "fsyncs_per_small_ingest": {"linked empty": fsyncs, "linked big": fsyncs_big},
            "linked_big_over_empty_no_fsync": {
                "best": figures["linked big (no fsync)"]["best_s"]
                / figures["linked empty (no fsync)"]["best_s"],
                "median": figures["linked big (no fsync)"]["median_s"]
                / figures["linked empty (no fsync)"]["median_s"],
                "target": 1.10,
            },
            "single_big_over_empty": {
                "best": figures["single big"]["best_s"] / figures["single empty"]["best_s"],
                "median": figures["single big"]["median_s"] / figures["single empty"]["median_s"],
            },
        }
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
