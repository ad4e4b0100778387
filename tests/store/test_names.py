"""Recording ids and channel names are link names, never paths: what cannot be stored safely is
refused at the boundary (exit 2, one line naming the flag or key) and the store stays as it was;
what is accepted is stored under exactly that name and every later ``info`` reads it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.errors import InputError
from aetool.formats.base import Signal
from aetool.formats.registry import get_reader
from aetool.names import check_name, is_valid_name
from support import store_digest

#: text hypothesis draws names from: everything TOML can carry (no lone surrogates), with the
#: dangerous characters made likely
NAMES = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",))
    | st.sampled_from(["/", ".", "\x00", " ", "\\", "a"]),
    max_size=12,
)


def write_source(path: Path, n: int = 2000, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    ae = rng.normal(size=n).astype(np.float32)
    get_reader("binary").write(path, [Signal("AE", ae, 1e5, unit="V")])


@pytest.fixture
def store(tmp_path, run_cli):
    """A store holding recording ``a`` (a second ``a``-less recording ``b`` too)."""
    write_source(tmp_path / "a.bin", seed=1)
    write_source(tmp_path / "b.bin", seed=2)
    s = tmp_path / "s.h5"
    assert run_cli("ingest", tmp_path / "a.bin", "-o", s)[0] == 0
    assert run_cli("ingest", tmp_path / "b.bin", "-o", s)[0] == 0
    return s


@pytest.mark.parametrize(
    "bad",
    [
        "/recordings",
        "/recordings/a",
        "../x",
        "a/b",
        ".",
        "..",
        "/",
        "",
        "x\x00y",
        ".hidden",
        " a",
        "a\\b",
        "a\nb",
        "x" * 129,
    ],
)
def test_bad_ids_are_refused_and_the_store_kept(store, tmp_path, run_cli, bad):
    write_source(tmp_path / "c.bin", seed=3)
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "c.bin", "-o", store, "--id", bad)
    assert code == 2 and err.startswith("aetool: --id ") and err.count("\n") == 1, err
    assert store_digest(store) == before
    code, out, _ = run_cli("info", store, "--json")
    assert code == 0 and [r["id"] for r in json.loads(out)["recordings"]] == ["a", "b"]


def test_empty_id_is_not_replaced_by_the_stem(store, tmp_path, run_cli):
    write_source(tmp_path / "c.bin", seed=3)
    code, _, err = run_cli("ingest", tmp_path / "c.bin", "-o", store, "--id", "")
    assert code == 2 and "is empty" in err


def test_stem_that_is_not_a_name_asks_for_an_id(tmp_path, run_cli):
    write_source(tmp_path / ".hidden.bin")
    code, _, err = run_cli("ingest", tmp_path / ".hidden.bin", "-o", tmp_path / "s.h5")
    assert code == 2 and "--id" in err and "starts with '.'" in err
    assert not (tmp_path / "s.h5").exists()


@pytest.mark.parametrize("key", ['"x/y"', '"x\\u0000y"', '".."', '".x"', '""'])
def test_bad_channel_map_key_is_refused_naming_the_key(store, tmp_path, run_cli, key):
    write_source(tmp_path / "c.bin", seed=3)
    cmap = tmp_path / "map.toml"
    cmap.write_text(f'[channels.{key}]\nsource = "AE"\n')
    before = store_digest(store)
    code, _, err = run_cli("ingest", tmp_path / "c.bin", "-o", store, "--channels", cmap)
    assert code == 2 and err.count("\n") == 1, err
    assert "[channels" in err
    assert store_digest(store) == before
    assert run_cli("info", store)[0] == 0


def test_valid_unusual_names_are_kept_exactly(tmp_path, run_cli):
    write_source(tmp_path / "c.bin")
    store = tmp_path / "s.h5"
    cmap = tmp_path / "map.toml"
    cmap.write_text('[channels."Körperschall [V]"]\nsource = "AE"\nrole = "ae"\n')
    code, _, err = run_cli(
        "ingest", tmp_path / "c.bin", "-o", store, "--id", "run 1 (40 N·m)", "--channels", cmap
    )
    assert code == 0, err
    rec = json.loads(run_cli("info", store, "--json")[1])["recordings"][0]
    assert rec["id"] == "run 1 (40 N·m)" and rec["channels"][0]["name"] == "Körperschall [V]"


@given(name=NAMES)
def test_check_name_accepts_exactly_the_documented_set(name):
    documented = (
        1 <= len(name) <= 128
        and not any(c in "/\\" for c in name)
        and name.isprintable()
        and not name.startswith(".")
        and name == name.strip()
    )
    assert is_valid_name(name) == documented
    if not documented:
        with pytest.raises(InputError, match="--id"):
            check_name(name, "--id")


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(name=NAMES)
def test_any_id_is_refused_or_stored_under_exactly_that_name(store, tmp_path, run_cli, name):
    src = tmp_path / "c.bin"
    if not src.exists():
        write_source(src, seed=3)
    before = store_digest(store)
    code, _, err = run_cli("ingest", src, "-o", store, "--id", name, "--force")
    assert code in (0, 2), err
    code_info, out, err_info = run_cli("info", store, "--json")
    assert code_info == 0, err_info
    ids = [r["id"] for r in json.loads(out)["recordings"]]
    if code == 2:
        assert err.count("\n") == 1 and store_digest(store) == before
        assert ids == ["a", "b"]
    else:
        assert is_valid_name(name)
        assert sorted(ids) == sorted({"a", "b", name})
        # undo, so that the next example starts from the same two recordings
        import h5py

        if name not in ("a", "b"):
            with h5py.File(store, "a") as f:
                del f["recordings"][name]


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(name=NAMES)
def test_any_channel_map_key_is_refused_or_stored_exactly(tmp_path, run_cli, name):
    src = tmp_path / "c.bin"
    if not src.exists():
        write_source(src, seed=3)
    store = tmp_path / "s.h5"
    store.unlink(missing_ok=True)
    cmap = tmp_path / "map.toml"
    cmap.write_text(f'[channels.{json.dumps(name)}]\nsource = "AE"\n', encoding="utf-8")
    code, _, err = run_cli("ingest", src, "-o", store, "--channels", cmap)
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and not store.exists()
        return
    assert is_valid_name(name)
    code, out, _ = run_cli("info", store, "--json")
    assert code == 0 and [c["name"] for c in json.loads(out)["recordings"][0]["channels"]] == [name]
