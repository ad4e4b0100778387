"""Stores damaged or written by another tool: ``info`` and ``process`` end in one line naming
what is wrong (exit 2), never a traceback."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.io import ingest


def damage(kind: str, f: h5py.File) -> str:
    """Apply one damage; returns a word the error must contain."""
    ch = f["recordings/a/channels"]
    if kind == "no fs_hz":
        del ch["AE"].attrs["fs_hz"]
        return "fs_hz"
    if kind == "fs_hz inf":
        ch["AE"].attrs["fs_hz"] = np.inf
        return "fs_hz"
    if kind == "fs_hz text":
        ch["AE"].attrs["fs_hz"] = "fast"
        return "fs_hz"
    if kind == "no channels":
        del f["recordings/a/channels"]
        return "channels"
    if kind == "channels a dataset":
        del f["recordings/a/channels"]
        f["recordings/a/channels"] = np.arange(3)
        return "channels"
    if kind == "recordings a dataset":
        del f["recordings"]
        f["recordings"] = np.arange(3)
        return "/recordings"
    if kind == "schema text":
        f.attrs["aetool_store_schema"] = "one"
        return "aetool_store_schema"
    if kind in ("2-D", "complex", "string"):
        data = {
            "2-D": np.zeros((10, 2)),
            "complex": np.zeros(10, complex),
            "string": np.array([b"x"] * 10),
        }[kind]
        del ch["AE"]
        ch["AE"] = data
        ch["AE"].attrs["fs_hz"] = 1e5
        return "/recordings/a/channels/AE"
    if kind == "nested channel":
        ch.create_group("x").create_dataset("y", data=np.arange(3.0)).attrs["fs_hz"] = 1.0
        return "/recordings/a/channels/x"
    if kind == "bad gaps":
        ch["AE"].attrs["gaps"] = "{not json"
        return "'a'"
    raise AssertionError(kind)


KINDS = [
    "no fs_hz",
    "fs_hz inf",
    "fs_hz text",
    "no channels",
    "channels a dataset",
    "recordings a dataset",
    "schema text",
    "2-D",
    "complex",
    "string",
    "nested channel",
    "bad gaps",
]


@pytest.mark.parametrize("kind", KINDS)
def test_hostile_store_is_one_line_in_info_and_process(tmp_path, run_cli, kind, layout):
    src = tmp_path / "a.bin"
    get_reader("binary").write(src, [Signal("AE", np.zeros(1000, np.float32), 1e5)])
    store = tmp_path / "s.h5"
    ingest([src], store)
    with h5py.File(store, "a") as f:
        word = damage(kind, f)
    for command in ("info", "process"):
        code, out, err = run_cli(command, store, "--json")
        if kind == "bad gaps" and command == "info":
            assert code == 0  # info does not read the gaps; process does
            continue
        assert code == 2, (command, out, err)
        assert err.startswith("aetool: ") and err.count("\n") == 1 and word in err, err
        assert out == ""
