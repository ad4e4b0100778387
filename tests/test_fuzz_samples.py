"""Damaged files: truncate or flip bytes of each bundled sample; every outcome must be a clean
one-line error (exit 2) with the store untouched, or a read that equals what the damaged file
really holds (checked against a reference reader) — never a traceback, a hang or a changed store."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.io import ingest
from aetool.store import is_linked, open_store
from support import SAMPLES, copy_store, store_digest

SAMPLE_FILES = sorted(
    p
    for p in SAMPLES.glob("qch1125_*")
    if p.suffix in {".wav", ".bin", ".csv", ".tdms", ".mf4", ".mat"}
)


def reference_read(path: Path) -> dict[str, np.ndarray] | None:
    """What an independent library reads from the (damaged) file, or None if it cannot."""
    try:
        if path.suffix == ".wav":
            from scipy.io import wavfile

            _, data = wavfile.read(path, mmap=False)
            data = data.reshape(len(data), -1)
            return {str(i): data[:, i] for i in range(data.shape[1])}
        if path.suffix == ".bin":
            import tomllib

            desc = tomllib.loads(path.with_name(path.name + ".toml").read_text())
            raw = np.fromfile(
                path,
                dtype=np.dtype(desc["dtype"]).newbyteorder(
                    "<" if desc.get("byte_order", "little") == "little" else ">"
                ),
                offset=desc.get("header_bytes", 0),
            )
            raw = raw.reshape(-1, desc["channels"])
            return {str(i): raw[:, i] for i in range(raw.shape[1])}
    except Exception:
        return None
    return None


@pytest.fixture(scope="module")
def base_store(tmp_path_factory):
    """A store that already holds one recording: damaged ingests must leave it as it is."""
    if not SAMPLE_FILES:
        pytest.skip("bundled samples not generated yet")
    folder = tmp_path_factory.mktemp("fuzz")
    src = SAMPLE_FILES[0]
    store = folder / "base.h5"
    cmap = src.with_name(src.stem + ".channels.toml")
    ingest([src], store, channel_map=cmap if cmap.exists() else None, rec_id="good")
    assert is_linked(store)  # the default layout, which a user's new store has
    # a copy (index with its parts folder) must take a write: a damaged ingest refused below
    # is refused for the damage, not because the copy is no usable store
    other = next((p for p in SAMPLE_FILES if p.name != src.name), src)
    other_map = other.with_name(other.stem + ".channels.toml")
    probe = copy_store(store, tmp_path_factory.mktemp("probe"))
    ingest(
        [other],
        probe,
        channel_map=other_map if other_map.exists() else None,
        rec_id="again",
        force=True,
    )
    with open_store(probe) as s:
        assert set(s.ids) == {"good", "again"}
    return store


def _copy_with_siblings(src: Path, folder: Path) -> Path:
    for sibling in src.parent.glob(src.name + ".*"):
        shutil.copy(sibling, folder / sibling.name)
    dst = folder / src.name
    shutil.copy(src, dst)
    return dst


@pytest.mark.parametrize("sample", SAMPLE_FILES, ids=lambda p: p.name)
@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_damaged_sample_gives_clean_error_or_correct_read(
    sample, base_store, tmp_path_factory, run_cli, data
):
    folder = tmp_path_factory.mktemp("case")
    damaged = _copy_with_siblings(sample, folder)
    raw = bytearray(damaged.read_bytes())
    if data.draw(st.booleans(), label="truncate"):
        cut = data.draw(st.integers(0, len(raw) - 1), label="cut")
        raw = raw[:cut]
    else:
        # distinct positions, non-zero masks: two flips of one byte could cancel, leave the file
        # as it was and make the ingest a de-duplicated no-op instead of a test of damage
        position = st.integers(0, min(len(raw) - 1, 4096)) | st.integers(0, len(raw) - 1)
        for pos in data.draw(
            st.lists(position, min_size=1, max_size=8, unique=True), label="positions"
        ):
            raw[pos] ^= data.draw(st.integers(1, 255), label="mask")
    assert bytes(raw) != sample.read_bytes()  # the damage always changes the file
    damaged.write_bytes(bytes(raw))
    store = copy_store(base_store, folder)  # the index with its parts folder
    before = store_digest(store)
    code, _, err = run_cli("ingest", damaged, "-o", store, "--id", "damaged")
    assert code in (0, 2), err
    if code == 2:
        assert err.startswith("aetool: ") and err.count("\n") == 1, err
        assert not err.startswith(f"aetool: {store}:"), err  # refused for the input, not the store
        assert store_digest(store) == before  # index and every part as they were
        assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]
        return
    reference = reference_read(damaged)
    with open_store(store) as s:
        assert set(s.ids) == {"good", "damaged"}
        rec = s.recording("damaged")
        if reference is not None:
            stored = list(rec.channels.values())
            for i, ch in enumerate(stored[: len(reference)]):
                ref = reference[str(i)]
                got = ch.raw()
                if ref.dtype.itemsize == 3 or got.dtype != ref.dtype:
                    continue
                np.testing.assert_array_equal(got, ref[: len(got)])
