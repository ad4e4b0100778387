"""``aetool simulate``: the JSON contract, RUN.h5 contents, and non-convergence reporting."""

from __future__ import annotations

import json
import re

import h5py
import numpy as np

from aetool._version import __version__
from aetool.cli import main


def test_json_and_run_file(tmp_path, case_path, capsys):
    out = tmp_path / "run.h5"
    code = main(
        ["simulate", str(case_path), "--step-deg", "2", "--nodes", "61", "-o", str(out), "--json"]
    )
    cap = capsys.readouterr()
    assert code == 0, cap.err
    lines = cap.out.strip().splitlines()
    assert len(lines) == 1
    js = json.loads(lines[0])
    assert js["run"] == str(out)
    (m,) = js["models"]
    assert m["model"] == "original" and m["steps"] == 360
    assert set(m["hmin_um"]) == {"min", "max", "mean"}
    assert set(m["friction_N"]) == {"viscous_peak", "asperity_peak", "total_rms"}
    assert 0 <= m["asperity_peak_deg"] < 720 and m["seconds"] > 0
    with h5py.File(out) as h5:
        assert h5.attrs["aetool_version"] == __version__
        assert "[engine]" in h5.attrs["case_toml"]
        g = h5["original"]
        for name in (
            "crank_deg",
            "hmin_m",
            "F_viscous_N",
            "F_asperity_N",
            "F_total_N",
            "converged",
        ):
            assert g[name].shape == (360,)
        assert g["converged"].dtype == bool and g["converged"][()].all()
        np.testing.assert_allclose(g["hmin_m"][()].min() * 1e6, m["hmin_um"]["min"])
        settings = json.loads(g.attrs["settings"])
        assert (
            settings["nodes"] == 61
            and settings["step_deg"] == 2.0
            and settings["cavitation"] == "jfo"
        )
        assert g["fields/p_Pa"].shape[2] == 61
    # no temporary files left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_force_overwrites(tmp_path, case_path, capsys):
    out = tmp_path / "run.h5"
    out.write_bytes(b"old")
    code = main(
        ["simulate", str(case_path), "--step-deg", "4", "--nodes", "41", "-o", str(out), "--force"]
    )
    assert code == 0
    assert h5py.is_hdf5(out)
    assert "h_min" in capsys.readouterr().out


def test_nonconverged_steps_exit_1_and_are_flagged(tmp_path, case_path, capsys):
    text = re.sub(r"^max_balance\s*=.*$", "max_balance = 2", case_path.read_text(), flags=re.M)
    case = tmp_path / "case.toml"
    case.write_text(text)
    out = tmp_path / "run.h5"
    code = main(["simulate", str(case), "--step-deg", "4", "--nodes", "41", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "did not converge" in err
    with h5py.File(out) as h5:
        conv = h5["original/converged"][()]
        assert (~conv).any()
        assert (h5["original/status"][()][~conv] > 0).all()
    code = main(
        [
            "simulate",
            str(case),
            "--step-deg",
            "4",
            "--nodes",
            "41",
            "-o",
            str(out),
            "--force",
            "--allow-nonconverged",
        ]
    )
    assert code == 0
