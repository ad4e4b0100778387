"""SimulationResult: DataFrame, plot, HTML, HDF5 (atomic) and the dict form of a case."""

from __future__ import annotations

import tomllib

import h5py
import numpy as np
import pytest

import aetool
from aetool.errors import InputError
from aetool.lubrication.runfile import read_run, write_run


def test_dataframe(coarse_result):
    df = coarse_result.to_dataframe()
    assert df.index.name == "crank_deg" and len(df) == 720
    for col in (
        "hmin_m",
        "F_viscous_N",
        "F_asperity_N",
        "F_total_N",
        "friction_power_W",
        "converged",
    ):
        assert col in df
    np.testing.assert_allclose(df["F_total_N"], df["F_viscous_N"] + df["F_asperity_N"])


def test_plot_and_html(coarse_result, tmp_path):
    fig = coarse_result.plot()
    ax_h, ax_f = fig.axes[:2]
    assert (
        "µm" in ax_h.get_ylabel()
        and "(N)" in ax_f.get_ylabel()
        and "crank angle" in ax_f.get_xlabel()
    )
    assert ax_f.get_legend() is not None
    fig.savefig(tmp_path / "fig.png", dpi=80)
    html = coarse_result._repr_html_()
    assert "<table" in html and "h_min" in html


def test_hdf5_round_trip_and_no_overwrite(coarse_result, tmp_path):
    p = coarse_result.to_hdf5(tmp_path / "r.h5")
    data = read_run(p)
    np.testing.assert_array_equal(data["hmin_m"], coarse_result.hmin)
    with pytest.raises(InputError, match="--force"):
        coarse_result.to_hdf5(p)
    with h5py.File(p) as h5:
        case = tomllib.loads(h5.attrs["case_toml"])
        assert case["engine"]["bore_mm"] == 125.0


def test_failed_write_leaves_nothing(coarse_result, tmp_path, monkeypatch):
    from aetool.lubrication import runfile

    target = tmp_path / "r.h5"
    target.write_bytes(b"keep me")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(runfile, "_write_model", boom)
    with pytest.raises(RuntimeError):
        write_run(target, [coarse_result], force=True)
    assert target.read_bytes() == b"keep me"
    assert [q.name for q in tmp_path.iterdir()] == ["r.h5"]


def test_case_from_dict_round_trip(case_path):
    data = tomllib.loads(case_path.read_text())
    c1 = aetool.load_case(data)
    c2 = aetool.load_case(case_path)
    assert c1.to_dict() | {"base_dir": ""} == c2.to_dict() | {"base_dir": ""}
    assert tomllib.loads(c1.text) == data


def test_measured_trace_api(case):
    """A trace given to the API replaces the model pressure."""
    from aetool.lubrication.simulate import cylinder_pressure

    trace, _ = cylinder_pressure(case)
    a = aetool.simulate(case, step_deg=2.0, nodes=61)
    b = aetool.simulate(case, step_deg=2.0, nodes=61, pressure=(trace.crank_deg, trace.p_Pa))
    np.testing.assert_allclose(a.hmin, b.hmin, rtol=1e-6)
    with pytest.raises(InputError, match="one full cycle"):
        aetool.simulate(
            case, step_deg=2.0, nodes=61, pressure=(trace.crank_deg[:3600], trace.p_Pa[:3600])
        )
