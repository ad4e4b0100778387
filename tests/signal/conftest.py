"""Fixtures of the signal-path tests: small synthetic recordings and a store writer."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from aesig_helpers import make_recording


@pytest.fixture(scope="session")
def rec1800():
    """1800 rpm, 60-2 wheel, 1 MS/s, bursts at 361° and 380°."""
    return make_recording(rpm=1800.0, cycles=8.3, fs=1e6)


def write_store(path: Path, recordings) -> Path:
    """Write in-memory recordings into an aetool store (schema 1 layout)."""
    from aetool.store import transaction

    with transaction(path) as f:
        for rec in recordings:
            g = f["recordings"].create_group(rec.id)
            g.attrs["crank"] = json.dumps(dict(rec.crank))
            if rec.rpm is not None:
                g.attrs["rpm"] = rec.rpm
            g.attrs["format"] = "memory"
            chans = g.create_group("channels")
            for ch in rec.channels.values():
                ds = chans.create_dataset(ch.name, data=np.asarray(ch.data))
                ds.attrs.update({"role": ch.role, "fs_hz": ch.fs_hz, "unit": ch.unit, "scale": ch.scale,
                                 "offset": ch.offset, "t0_s": ch.t0_s})
    return path


@pytest.fixture
def store_writer():
    return write_store
