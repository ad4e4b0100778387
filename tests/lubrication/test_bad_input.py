"""Bad input through ``aetool.cli.main``: exit code 2 and one line on stderr naming the key and
the expected range; nothing written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from aetool.cli import main


def _edit(text: str, key: str, new_line: str | None) -> str:
    """Replace (or with None, delete) the line ``key = …`` of a TOML text."""
    pat = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    assert pat.search(text), key
    return pat.sub("" if new_line is None else new_line, text, count=1)


def _run(tmp_path: Path, text: str, capsys, *extra: str) -> tuple[int, str, Path]:
    case = tmp_path / "case.toml"
    case.write_text(text)
    out = tmp_path / "run.h5"
    code = main(["simulate", str(case), "-o", str(out), *extra])
    err = capsys.readouterr().err
    return code, err, out


BAD = [
    ("missing key", "bore_mm", None, ["[engine]: missing key 'bore_mm'", "case.toml"]),
    (
        "negative length",
        "bore_mm",
        "bore_mm = -125.0",
        ["[engine] bore_mm = -125.0: expected > 0 mm"],
    ),
    (
        "zero length",
        "axial_height_mm",
        "axial_height_mm = 0.0",
        ["[ring] axial_height_mm = 0.0: expected > 0 mm"],
    ),
    (
        "zero roughness",
        "roughness_um",
        "roughness_um = 0",
        ["[ring] roughness_um = 0: expected > 0 µm"],
    ),
    (
        "negative viscosity",
        "viscosity_Pas",
        "viscosity_Pas = -0.095",
        ["[oil] viscosity_Pas", "expected > 0 Pa·s"],
    ),
    (
        "zero viscosity",
        "viscosity_Pas",
        "viscosity_Pas = 0.0",
        ["[oil] viscosity_Pas", "expected > 0 Pa·s"],
    ),
    (
        "negative crown",
        "crown_height_um",
        "crown_height_um = -5.0",
        ["ring.crown_height_um", "negative", "> 0 µm"],
    ),
    (
        "crown off the face",
        "crown_offset_mm",
        "crown_offset_mm = 2.0",
        ["ring.crown_offset_mm", "|offset| < 1.5 mm"],
    ),
    ("step not dividing 720", "step_deg", "step_deg = 0.7", ["[numerics] step_deg = 0.7", "720"]),
    (
        "unknown key",
        "rpm",
        "rpm = 1800\nrmp = 1800",
        ["[engine]: unknown key 'rmp' (did you mean 'rpm'?)"],
    ),
    (
        "fraction out of range",
        "inter_ring_fraction",
        "inter_ring_fraction = 1.5",
        ["[boundary] inter_ring_fraction = 1.5: expected a value in [0, 1]"],
    ),
]


@pytest.mark.parametrize(("what", "key", "line", "needles"), BAD, ids=[b[0] for b in BAD])
def test_bad_case_value(tmp_path, case_path, capsys, what, key, line, needles):
    text = _edit(case_path.read_text(), key, line)
    code, err, out = _run(tmp_path, text, capsys)
    assert code == 2, what
    assert err.count("\n") == 1 and err.startswith("aetool: "), err
    for n in needles:
        assert n in err, (n, err)
    assert not out.exists()


def test_bad_table_profile(tmp_path, case_path, capsys):
    text = case_path.read_text()
    text = _edit(
        text,
        "profile",
        'profile = "table"\nprofile_x_mm = [0.0, 1.5, 3.0]\nprofile_h_um = [8.0, -1.0, 8.0]',
    )
    text = _edit(_edit(text, "crown_height_um", None), "crown_offset_mm", None)
    code, err, _ = _run(tmp_path, text, capsys)
    assert code == 2 and "ring.profile_h_um" in err and "negative" in err and ">= 0 µm" in err


def test_step_option_not_dividing_720(tmp_path, case_path, capsys):
    code, err, out = _run(tmp_path, case_path.read_text(), capsys, "--step-deg", "0.7")
    assert code == 2 and "--step-deg" in err and "720" in err and err.count("\n") == 1
    assert not out.exists()


def test_pressure_trace_not_one_cycle(tmp_path, case_path, capsys):
    th = np.arange(0.0, 360.0, 1.0)
    (tmp_path / "p.csv").write_text(
        "crank_deg,p_bar\n" + "".join(f"{a},{1.0 + np.sin(np.radians(a)) ** 2}\n" for a in th)
    )
    text = case_path.read_text()
    start = text.index("[pressure]")
    end = text.index("[ring]")
    text = (
        text[:start]
        + '[pressure]\nsource = "trace"\nfile = "p.csv"\nambient_bar = 1.01325\n\n'
        + text[end:]
    )
    code, err, out = _run(tmp_path, text, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "p.csv" in err and "one full cycle 0–720°" in err
    assert not out.exists()


def test_improved_models_need_the_liner_table(tmp_path, case_path, capsys):
    text = case_path.read_text()
    start = text.index("[liner_dynamics]")
    end = text.index("[numerics]")
    text = text[:start] + text[end:]
    for m in ("improved1", "improved2", "all"):
        code, err, out = _run(tmp_path, text, capsys, "--model", m)
        assert code == 2 and "[liner_dynamics] table is missing" in err
        assert err.count("\n") == 1 and not out.exists()


def test_existing_output_needs_force(tmp_path, case_path, capsys):
    (tmp_path / "run.h5").write_bytes(b"someone else's file")
    code, err, out = _run(tmp_path, case_path.read_text(), capsys)
    assert code == 2 and "--force" in err
    assert out.read_bytes() == b"someone else's file"


def test_not_toml(tmp_path, capsys):
    (tmp_path / "case.toml").write_text("[engine\nbore_mm = ")
    code = main(["simulate", str(tmp_path / "case.toml"), "-o", str(tmp_path / "r.h5")])
    assert code == 2 and "not valid TOML" in capsys.readouterr().err


def test_api_rejects_bad_step(case):
    import aetool
    from aetool.errors import InputError

    with pytest.raises(InputError, match="720"):
        aetool.simulate(case, step_deg=0.7)
