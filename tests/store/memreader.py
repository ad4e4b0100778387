"""A minimal format reader for testing the store without any real format: ``.npz`` files of
1-D arrays (one per channel) plus a scalar ``fs_hz``. It can be told to fail or to be slow."""

from __future__ import annotations

import os
import time
import zipfile
from pathlib import Path

import numpy as np

from aetool.errors import FormatError
from aetool.formats import registry
from aetool.formats.base import FormatReader, SourceChannel, SourceHeader


class NpzReader(FormatReader):
    name = "npz"
    extensions = (".npz",)

    def can_read(self, path: Path) -> bool:
        return zipfile.is_zipfile(path)

    def read_header(self, path, options=None):
        try:
            with np.load(path) as z:
                fs = float(z["fs_hz"])
                chans = tuple(
                    SourceChannel(
                        k, str(z[k].dtype), int(z[k].shape[0]), fs, unit="V", scale=0.5, index=i
                    )
                    for i, k in enumerate(x for x in z.files if x != "fs_hz")
                )
        except Exception as exc:
            raise FormatError(f"{path}: not a test npz ({exc})") from exc
        return SourceHeader(Path(path), "npz", chans)

    def read_range(self, header, name, start, stop):
        fail_after = int(os.environ.get("NPZ_FAIL_AFTER", "-1"))
        if 0 <= fail_after < stop:
            raise FormatError(f"{header.path}: simulated corruption at sample {start}")
        delay = float(os.environ.get("NPZ_SLOW_S", "0"))
        if delay:
            time.sleep(delay)
        with np.load(header.path) as z:
            return z[name][start:stop]


def install(monkeypatch=None) -> None:
    """Register the test reader as format ``npz``."""
    target = f"{__name__}:NpzReader"
    if monkeypatch is not None:
        monkeypatch.setitem(registry.BUILTIN, "npz", target)
    else:
        registry.BUILTIN["npz"] = target
    registry._targets.cache_clear()
    registry.get_reader.cache_clear()
