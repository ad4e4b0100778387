"""How a write changes a linked store's index: only the groups of the recordings it writes.

A write starts its new index as a byte copy of the old one and changes only what it writes,
so that its cost does not grow with the recordings the store holds; the other recordings'
groups keep their place in the file, their attributes and their links byte for byte. The
dead space such in-place changes leave is bounded: the index is rebuilt compact once it has
grown past twice its compact size. The index's record of its sources (what a re-ingest
compares) is checked against the recordings' own attributes and ignored when stale.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import existing_recordings, ingest
from aetool.store import (
    INDEX_COMPACT_ATTR,
    SOURCES_ATTR,
    compare_stores,
    open_store,
    pack,
    source_entry,
    sources_record,
    transaction,
)

sys.path.insert(0, str(Path(__file__).parent))
from storetree import parts_of


@pytest.fixture(autouse=True)
def _new_stores_are_linked(monkeypatch):
    from aetool import store as store_module

    monkeypatch.setattr(store_module, "NEW_STORE_LAYOUT", "linked")


def write_source(path: Path, seed: int, n: int = 2000) -> None:
    ae = np.random.default_rng(seed).normal(size=n).astype(np.float32)
    get_reader("binary").write(path, [Signal("AE", ae, 1e5, unit="V")])


def group_state(f: h5py.File, rec_id: str) -> dict:
    """Where a recording's group lives in the index file and its exact content."""
    g = f["recordings"][rec_id]
    attrs = {
        key: (g.attrs.get_id(key).dtype, np.asarray(g.attrs[key]).tobytes()) for key in g.attrs
    }
    links = {}
    for what in g:
        link = g.get(what, getlink=True)
        links[what] = (type(link).__name__, link.filename, link.path)
    return {"addr": h5py.h5o.get_info(g.id).addr, "attrs": attrs, "links": links}


def test_a_write_leaves_the_other_recordings_groups_byte_identical(tmp_path):
    store = tmp_path / "s.h5"
    for k in range(3):
        write_source(tmp_path / f"r{k}.bin", seed=k)
        ingest([tmp_path / f"r{k}.bin"], store)
    with h5py.File(store, "r") as f:
        before = {rid: group_state(f, rid) for rid in ("r0", "r1", "r2")}
    write_source(tmp_path / "r3.bin", seed=3)
    ingest([tmp_path / "r3.bin"], store)  # a new recording
    write_source(tmp_path / "r1b.bin", seed=11)
    ingest([tmp_path / "r1b.bin"], store, rec_id="r1", force=True)  # one replaced
    with transaction(store) as w:  # products of another
        w.write_processed("r2", {"marker": np.arange(4)})
    with h5py.File(store, "r") as f:
        after = {rid: group_state(f, rid) for rid in ("r0", "r1", "r2", "r3")}
    assert after["r0"] == before["r0"]  # not touched by any of the three writes
    assert after["r1"]["attrs"] != before["r1"]["attrs"]  # replaced (HDF5 may reuse its place)
    assert after["r2"]["attrs"] == before["r2"]["attrs"]  # a link added, nothing else
    assert set(after["r2"]["links"]) == {"channels", "processed"}
    assert after["r2"]["links"]["channels"] == before["r2"]["links"]["channels"]
    with open_store(store) as s:  # and the store reads as written
        assert s.ids == ["r0", "r1", "r2", "r3"]
        assert s.processed("r2")["marker"].tolist() == [0, 1, 2, 3]
        np.testing.assert_array_equal(
            s.recording("r1").channels["AE"].data[()],
            np.random.default_rng(11).normal(size=2000).astype(np.float32),
        )


def test_the_index_is_rebuilt_compact_once_it_has_grown_slack(tmp_path):
    store = tmp_path / "s.h5"
    for k in range(4):
        write_source(tmp_path / f"r{k}.bin", seed=k)
        ingest([tmp_path / f"r{k}.bin"], store)
    sizes = []
    for k in range(40):  # each replaces r0: what it leaves dead in the index adds up
        write_source(tmp_path / "again.bin", seed=100 + k)
        ingest([tmp_path / "again.bin"], store, rec_id="r0", force=True)
        sizes.append(store.stat().st_size)
        with h5py.File(store, "r") as f:
            compact = int(f.attrs[INDEX_COMPACT_ATTR])
        if compact > 0:
            assert store.stat().st_size <= 2 * compact + (64 << 10) + (16 << 10)
    assert any(b < a for a, b in itertools.pairwise(sizes))  # it was rebuilt (it shrank)
    assert max(sizes) < 200_000
    # a rebuilt or copied index holds the same store: compared with a packed single file
    pack(store, tmp_path / "packed.h5")
    with h5py.File(store, "r") as a, h5py.File(tmp_path / "packed.h5", "r") as b:
        assert compare_stores(a, b) is None
    assert len(parts_of(store)) == 4


def test_the_sources_record_matches_the_recordings_and_a_stale_one_is_ignored(tmp_path):
    store = tmp_path / "s.h5"
    for k in range(3):
        write_source(tmp_path / f"r{k}.bin", seed=k)
        ingest([tmp_path / f"r{k}.bin"], store)
    with h5py.File(store, "r") as f:
        record = sources_record(f)
        assert record is not None
        assert record == {rid: source_entry(g) for rid, g in f["recordings"].items()}
    # a writer that adds a recording without updating the record (as an older aetool would):
    with h5py.File(store, "a") as f:
        g = f["recordings"].create_group("hand")
        g.attrs["source_sha256"] = "ab" * 32
        g.attrs["source_path"] = "/elsewhere/hand.bin"
        f.attrs["last_generation"] = int(f.attrs["last_generation"]) + 1
        assert sources_record(f) is None  # its generation is no longer the index's
    known = existing_recordings(store)
    assert known["hand"]["sha256"] == "ab" * 32 and set(known) == {"r0", "r1", "r2", "hand"}
    with h5py.File(store, "a") as f:  # same generation, but the ids differ
        del f["recordings/hand"]
        f.attrs["last_generation"] = int(f.attrs["last_generation"]) - 1
        f["recordings"].create_group("other")
        assert sources_record(f) is None
        del f["recordings/other"]
        assert sources_record(f) is not None
        f.attrs[SOURCES_ATTR] = "{not json"
        assert sources_record(f) is None
    # the same source under another id is still recognised with the record rebuilt
    result = ingest([tmp_path / "r1.bin"], store, rec_id="copy-of-r1")
    assert not result["recordings"] and result["unchanged"][0]["id"] == "r1"
    with h5py.File(store, "r") as f:  # that rolled back; the next write restores the record
        assert sources_record(f) is None
    write_source(tmp_path / "r4.bin", seed=4)
    ingest([tmp_path / "r4.bin"], store)
    with h5py.File(store, "r") as f:
        record = sources_record(f)
        assert record is not None and set(record) == {"r0", "r1", "r2", "r4"}
        assert record == {rid: source_entry(g) for rid, g in f["recordings"].items()}
    result = ingest([tmp_path / "r2.bin"], store, rec_id="copy-of-r2")
    assert not result["recordings"] and result["unchanged"][0]["id"] == "r2"
