"""SWEEP.toml: expansion into points, the case each point gets, and one-line errors."""

from __future__ import annotations

import math

import pytest
from sweep_support import TINY_SWEEP, make_sweep

from aetool.campaign import load_sweep
from aetool.errors import InputError


def test_grid_is_full_factorial_last_key_fastest(tmp_path):
    sw = load_sweep(make_sweep(tmp_path))
    assert sw.keys == ("engine.rpm", "oil.viscosity_Pas")
    assert [p.point_id for p in sw.points] == [f"p{i:04d}" for i in range(6)]
    got = [(p.params["engine.rpm"], p.params["oil.viscosity_Pas"]) for p in sw.points]
    assert got == [(r, v) for r in (1000, 1800) for v in (0.06, 0.08, 0.10)]
    assert sw.run.models == ("original",) and sw.run.step_deg == 2.0 and sw.run.nodes == 41


def test_point_cases_carry_the_values_in_si(tmp_path):
    # the values are given in the case file's units (µm, mm, °C) and land in SI in the Case
    text = """\
[sweep]
case = "../case/base.toml"
[[point]]
ring.crown_height_um = 5.0
"oil.viscosity_temperature_C" = 60.0
[[point]]
"ring_pack.rings[1].distance_from_crown_mm" = 27.5
engine.rpm = 1234
"""
    sw = load_sweep(make_sweep(tmp_path, text))
    a, b = sw.points
    assert sw.keys == (
        "ring.crown_height_um",
        "oil.viscosity_temperature_C",
        "ring_pack.rings[1].distance_from_crown_mm",
        "engine.rpm",
    )
    assert math.isclose(a.case.ring.crown, 5.0e-6)
    assert math.isclose(a.case.oil.viscosity_temperature, 60.0 + 273.15)
    assert a.case.engine.rpm == 1800  # not set by this point: the base case's value
    # a key a point leaves out is filled in with the base case's value (tidy summary rows)
    assert a.params["engine.rpm"] == 1800 and b.params["ring.crown_height_um"] == 8.0
    assert math.isclose(b.case.ring_pack[1].distance_from_crown, 27.5e-3)
    assert b.case.engine.rpm == 1234 and math.isclose(b.case.ring.crown, 8.0e-6)
    # relative paths of a point's case still resolve against the base case's folder
    assert a.case.base_dir == str((tmp_path / "case").resolve())


def test_ranges_by_step_include_the_stop(tmp_path):
    text = TINY_SWEEP.replace(
        "engine.rpm = [1000, 1800]", "engine.rpm = {start = 1000, stop = 2000, step = 250}"
    ).replace("{start = 0.06, stop = 0.10, num = 3}", "{start = 0.1, stop = 0.05, step = -0.025}")
    sw = load_sweep(make_sweep(tmp_path, text))
    rpms = sorted({p.params["engine.rpm"] for p in sw.points})
    assert rpms == [1000, 1250, 1500, 1750, 2000]
    assert all(isinstance(r, int) for r in rpms)
    assert [p.params["oil.viscosity_Pas"] for p in sw.points[:3]] == [0.1, 0.075, 0.05]


BAD = [
    # (what replaces the [parameters] body or the whole file, expected words in the message)
    ("engine.rmp = [1000, 1800]", ["tiny.toml", "[parameters]", "engine.rmp", "engine.rpm"]),
    ('"oil.viscosity" = [0.05]', ["[parameters]", "oil.viscosity", "oil.viscosity_Pas"]),
    ("engine.rpm = [-5, 1800]", ["[parameters]", "p0000", "engine.rpm", "-5"]),
    ("engine.rpm = {start = 1000, stop = 2000, step = 0}", ["engine.rpm.step", "step"]),
    ("engine.rpm = {start = 1000, stop = 2000}", ["engine.rpm", "exactly one of step or num"]),
    ("engine.rpm = {start = 1000, stop = 2000, num = 3, by = 1}", ["engine.rpm.by"]),
    ("engine.rpm = []", ["engine.rpm", "at least one value"]),
    ("engine.rpm = 1800", ["engine.rpm", "one-element list"]),
    ("engine = [1]", ["engine", "table of the case"]),
]


@pytest.mark.parametrize(("body", "words"), BAD)
def test_bad_parameters_exit_2_with_one_line(tmp_path, run_cli, body, words):
    text = TINY_SWEEP.split("[parameters]")[0] + "[parameters]\n" + body + "\n"
    sweep = make_sweep(tmp_path, text)
    code, out, err = run_cli("simulate", "--sweep", sweep, "-o", tmp_path / "out")
    assert code == 2, err
    assert out == "" and len(err.strip().splitlines()) == 1
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out").exists()  # nothing written


BAD_FILES = [
    (
        TINY_SWEEP.replace('case = "../case/base.toml"', 'case = "missing.toml"'),
        ["[sweep] case", "missing.toml", "no such file"],
    ),
    (TINY_SWEEP.replace('case = "../case/base.toml"', ""), ["[sweep] case is missing"]),
    (TINY_SWEEP.replace("[run]", "[runs]"), ["[runs]", "not a table", "run"]),
    (TINY_SWEEP.replace("nodes = 41", "node = 41"), ["[run].node", "nodes"]),
    (TINY_SWEEP.replace("nodes = 41", "nodes = 3"), ["[run].nodes", "3"]),
    (TINY_SWEEP.replace("step_deg = 2.0", "step_deg = 7.0"), ["[run].step_deg", "720"]),
    (TINY_SWEEP.replace('model = "original"', 'model = "improved3"'), ["[run].model", "improved3"]),
    (TINY_SWEEP + "[[point]]\nengine.rpm = 1000\n", ["not both"]),
    (TINY_SWEEP.split("[parameters]")[0], ["nothing to vary"]),
    ("[sweep\ncase = 1", ["tiny.toml", "not valid TOML"]),
    (
        TINY_SWEEP.replace('model = "original"', 'model = ["original", "improved1"]'),
        ["[run]", "p0000", "step_deg 2", "too coarse", "1000 rpm"],
    ),
]


@pytest.mark.parametrize(("text", "words"), BAD_FILES)
def test_bad_sweep_files_exit_2_with_one_line(tmp_path, run_cli, text, words):
    sweep = make_sweep(tmp_path, text)
    code, out, err = run_cli("simulate", "--sweep", sweep, "-o", tmp_path / "out", "--json")
    assert code == 2, err
    assert out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("aetool: ")
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out").exists()


def test_cluster_options_without_distributed_say_install_scale(tmp_path, run_cli, monkeypatch):
    import aetool.campaign.cluster as cluster

    monkeypatch.setattr(cluster, "have_distributed", lambda: False)
    sweep = make_sweep(tmp_path)
    for extra in (["--workers", "2"], ["--scheduler", "tcp://127.0.0.1:1"]):
        code, stdout, err = run_cli("simulate", "--sweep", sweep, "-o", tmp_path / "out", *extra)
        assert stdout == ""
        assert code == 2 and "install aetool[scale]" in err and extra[0] in err
        assert not (tmp_path / "out").exists()
    # one worker needs no cluster: the check does not apply
    cluster.check_request(1, None)


def test_option_conflicts_exit_2(tmp_path, run_cli):
    sweep = make_sweep(tmp_path)
    out = tmp_path / "out"
    for argv, word in (
        (["--workers", "2", "--scheduler", "tcp://x:1"], "exclude"),
        (["--workers", "0"], "--workers"),
        (["--nodes", "61"], "[run] table"),
        (["--force"], "--force"),
    ):
        code, _, err = run_cli("simulate", "--sweep", sweep, "-o", out, *argv)
        assert code == 2 and word in err, (argv, err)
    code, _, err = run_cli(
        "simulate", tmp_path / "case" / "base.toml", "-o", tmp_path / "r.h5", "--workers", "2"
    )
    assert code == 2 and "--sweep" in err
    assert not out.exists() and not (tmp_path / "r.h5").exists()


def test_a_key_the_base_file_leaves_to_its_default_can_be_varied(tmp_path):
    # the base case without its optional [numerics] table: numerics.nodes is still a parameter
    make_sweep(tmp_path)
    base = tmp_path / "case" / "base.toml"
    text = base.read_text()
    base.write_text(text[: text.index("[numerics]")] + text[text.index("[output]") :])
    body = "[sweep]\ncase = '../case/base.toml'\n[[point]]\nnumerics.nodes = 61\n"
    sw = load_sweep(make_sweep(tmp_path, body + "[[point]]\nengine.rpm = 1200\n"))
    a, b = sw.points
    assert a.case.numerics.nodes == 61 and b.case.numerics.nodes == 201  # the loader's default
    assert b.params["numerics.nodes"] is None and b.case.engine.rpm == 1200
    with pytest.raises(
        InputError, match=r"unknown parameter key 'numerics\.nodez'.*unknown key 'nodez'"
    ):
        load_sweep(make_sweep(tmp_path, body.replace("nodes", "nodez")))
