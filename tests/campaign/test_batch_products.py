"""A batch's process tasks write their products where they run; the one writer only links them.

The store is the in-process one either way (datasets, chunks, bytes, attributes); in a linked
store the task's file becomes the products' part, in a single-file store its ``/processed`` is
copied in; and the client process never writes a product tree itself.
"""

from __future__ import annotations

import h5py
import pytest
from batch_support import make_recordings, same_stores

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Two small simulated recordings and the store they give in this process."""
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    root = tmp_path_factory.mktemp("products")
    inputs = make_recordings(root, 2)
    store = root / "serial.h5"
    ingest(inputs, store, channel_map=[p.with_suffix(".channels.toml") for p in inputs])
    process_store(store, progress=False)
    return inputs, store


@pytest.mark.parametrize("layout", ["linked", "single-file"])
def test_products_are_written_by_the_tasks_and_linked_by_the_client(
    recordings, client, tmp_path, monkeypatch, layout
):
    from aetool import store as store_module
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    inputs, serial = recordings
    store = tmp_path / "batch.h5"
    ingest(
        inputs, store, channel_map=[p.with_suffix(".channels.toml") for p in inputs], layout=layout
    )

    def no_tree_here(*args, **kwargs):
        raise AssertionError("the client wrote a product tree")

    monkeypatch.setattr(store_module, "write_tree", no_tree_here)  # this process only
    results = process_store(store, progress=False, client=client)
    monkeypatch.undo()
    assert [r.recording_id for r in results] == [p.stem for p in inputs]
    assert same_stores(serial, store) is None
    assert not list(tmp_path.glob(".batch.h5.staging*"))  # staged files taken or removed
    if layout == "linked":
        with h5py.File(store, "r") as f:
            for rid in f["recordings"]:
                link = f["recordings"][rid].get("processed", getlink=True)
                part = tmp_path / link.filename
                with h5py.File(part, "r") as p:
                    assert p.attrs["aetool_part"] == "processed"
                    assert p.attrs["recording_id"] == rid
                    assert p.attrs["generation"] == f["recordings"][rid].attrs["generation"]
        assert len(list((tmp_path / "batch.h5.d").iterdir())) == 2 * len(inputs)
    # processed again: the new products replace the old parts, none is left behind
    process_store(store, progress=False, client=client)
    assert same_stores(serial, store) is None
    if layout == "linked":
        assert len(list((tmp_path / "batch.h5.d").iterdir())) == 2 * len(inputs)
