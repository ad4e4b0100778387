"""Shared by the format tests: reassemble a reader's chunks and check the chunk contract."""

from __future__ import annotations

import numpy as np


def collect(reader, header, chunk_samples):
    """Reassemble every channel from iter_chunks, checking each sample comes exactly once."""
    parts: dict[str, dict[int, np.ndarray]] = {c.name: {} for c in header.channels}
    for chunk in reader.iter_chunks(header, chunk_samples=chunk_samples):
        assert len(chunk.data) <= chunk_samples
        assert chunk.start not in parts[chunk.channel]
        parts[chunk.channel][chunk.start] = chunk.data
    out = {}
    for name, blocks in parts.items():
        arr = np.concatenate([blocks[k] for k in sorted(blocks)])
        assert len(arr) == header.channel(name).n_samples
        out[name] = arr
    return out
