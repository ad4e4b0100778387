"""Combustion analysis against the single-zone model with a known Wiebe heat release."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson

from aetool.engine.combustion import (
    CombustionSettings,
    EngineGeometry,
    analyse_cycle,
    analyse_cycles,
    tdc_from_pressure,
    to_pascal,
)
from aetool.engine.kinematics import velocity
from aetool.engine.pressure import SingleZoneModel
from aetool.errors import InputError

GEOM = EngineGeometry()
BINS = np.arange(0.5, 720.0, 1.0)  # the pipeline's 1° grid (bin centres)


def _model(rpm: float = 1800.0) -> SingleZoneModel:
    return SingleZoneModel(
        bore_m=0.125, stroke_m=0.115, conrod_m=0.190, compression_ratio=18.0, rpm=rpm, peak_Pa=80e5
    )


def _wiebe_ca(model: SingleZoneModel, fraction: float) -> float:
    """Angle where the Wiebe burned fraction 1 − exp(−a y^(m+1)) reaches ``fraction``."""
    y = (-math.log(1.0 - fraction) / model.wiebe_a) ** (1.0 / (model.wiebe_m + 1.0))
    return model.soc_deg + model.duration_deg * y


def _imep_reference(trace, lo: float, hi: float) -> float:
    """∫ p dV/dθ dθ / V_d by Simpson's rule on a 0.01° grid, dV/dθ from the piston velocity."""
    th = np.linspace(lo, hi, round((hi - lo) / 0.01) + 1)
    area = math.pi * 0.125**2 / 4.0
    rpm = 1000.0
    dv_dth = area * velocity(th, 0.0575, 0.190, rpm) / (6.0 * rpm)  # m³/deg
    return simpson(trace(th) * dv_dth, x=th) / GEOM.displacement_m3


@pytest.mark.parametrize("q_J", [600.0, 1400.0])
def test_ca50_imep_peak_against_wiebe(q_J):
    model = _model()
    trace = model.trace(q_J, 0.05)
    # at CA50 the model's index is halfway between compression and expansion (x_b = 0.5)
    gamma = 0.5 * (model.n_compression + model.n_expansion)
    res = analyse_cycle(BINS, trace(BINS), GEOM, CombustionSettings(peg="none", gamma_value=gamma))
    assert res["ca50_deg"] == pytest.approx(_wiebe_ca(model, 0.5), abs=0.5)
    assert res["ca10_deg"] < res["ca50_deg"] < res["ca90_deg"]
    assert res["imep_net_Pa"] == pytest.approx(_imep_reference(trace, 0.0, 720.0), rel=0.01)
    assert res["imep_gross_Pa"] == pytest.approx(_imep_reference(trace, 180.0, 540.0), rel=0.01)
    assert res["p_max_Pa"] == pytest.approx(trace.peak_Pa, rel=0.005)
    assert res["p_max_deg"] == pytest.approx(trace.peak_deg, abs=0.3)


def test_burn_angles_exact_when_gamma_matches():
    """With one polytropic index throughout, the apparent heat release is the model's heat release."""
    base = _model()
    model = SingleZoneModel(**{**base.__dict__, "n_compression": 1.35, "n_expansion": 1.35})
    trace = model.trace(1200.0, 0.05)
    res = analyse_cycle(BINS, trace(BINS), GEOM, CombustionSettings(peg="none", gamma_value=1.35))
    for frac in (10, 50, 90):
        assert res[f"ca{frac}_deg"] == pytest.approx(_wiebe_ca(model, frac / 100.0), abs=0.5)
    assert res["heat_J"] == pytest.approx(1200.0 * (1.0 - math.exp(-model.wiebe_a)), rel=0.02)


def test_gamma_of_temperature_is_stated_and_close():
    model = _model()
    trace = model.trace(1200.0, 0.05)
    out = analyse_cycles(
        BINS,
        trace(BINS)[None, :],
        "Pa",
        settings=CombustionSettings(peg="none", gamma="temperature"),
    )
    assert "γ(T)" in out.summary()["heat_release_model"]
    assert out.summary()["ca50_deg"] == pytest.approx(_wiebe_ca(model, 0.5), abs=2.0)


@pytest.mark.parametrize("method", ["intake", "polytropic"])
def test_pegging_removes_an_unknown_offset(method):
    trace = _model().trace(1000.0, 0.05)
    p = trace(BINS)
    res = analyse_cycle(BINS, p - 3.7e5, GEOM, CombustionSettings(peg=method))
    assert res["peg_offset_Pa"] == pytest.approx(3.7e5, abs=0.02e5)
    assert res["p_max_Pa"] == pytest.approx(p.max(), abs=0.03e5)


def test_cov_of_imep_over_cycles():
    model = _model()
    qs = np.array([900.0, 1000.0, 1100.0, 1000.0])
    cycles = np.array([model.trace(q, 0.05)(BINS) for q in qs]) / 1e5
    out = analyse_cycles(BINS, cycles, "bar", settings=CombustionSettings(peg="none"))
    imep = np.array([_imep_reference(model.trace(q, 0.05), 0.0, 720.0) for q in qs])
    assert out.cov_imep == pytest.approx(100 * np.std(imep, ddof=1) / imep.mean(), rel=0.02)
    fig = out.plot()
    assert fig.axes[0].get_ylabel() == "cylinder pressure [bar]"
    assert "crank angle" in fig.axes[1].get_xlabel()


def test_volts_and_non_pressure_are_refused():
    with pytest.raises(
        InputError,
        match=r"pressure channel 'P': unit 'V' is not a pressure; give \[channels.P\] scale",
    ):
        to_pascal([1.0], "V", "P")
    flat = np.full(BINS.size, 1.0)
    with pytest.raises(InputError, match="no compression peak"):
        analyse_cycle(BINS, flat * 1e5, GEOM, CombustionSettings(peg="none"))


@pytest.mark.parametrize("shift", [-4.0, 0.0, 2.5])
def test_tdc_from_motored_cycles(shift):
    """The decoded scale puts TDC at 360 + shift: the estimate finds the shift within 0.5°."""
    motored = _model().trace(0.0, 0.05)
    rng = np.random.default_rng(1)
    cycles = np.array([motored(BINS - shift) + 0.4e5 for _ in range(4)])
    cycles += 0.05e5 * rng.standard_normal(cycles.shape)  # the simulator's pressure noise
    est = tdc_from_pressure(BINS, cycles, "Pa", motored=True)
    assert est.shift_deg == pytest.approx(shift, abs=0.5)
    assert est.peak_shift_deg == pytest.approx(shift, abs=0.3)
    assert 0 < est.uncertainty_deg < 0.5
    assert est.to_json(80.0)["tdc_offset_deg"] == pytest.approx((80.0 + shift) % 360.0, abs=0.5)


def test_tdc_from_fired_cycles_compression_stroke():
    fired = _model().trace(1200.0, 0.05)
    est = tdc_from_pressure(BINS, fired(BINS - 3.0)[None, :], "Pa")
    assert est.shift_deg == pytest.approx(3.0, abs=0.5)


def test_tdc_needs_the_compression_stroke():
    motored = _model().trace(0.0, 0.05)(BINS)
    short = np.where((BINS > 320.0) & (BINS < 400.0), motored, np.nan)
    with pytest.raises(InputError, match=r"too short to estimate TDC"):
        tdc_from_pressure(BINS, short[None, :], "Pa", motored=True)


def test_peak_far_from_tdc_is_a_warning():
    fired = _model().trace(1200.0, 0.05)
    out = analyse_cycles(
        BINS, fired(BINS - 56.0)[None, :], "Pa", settings=CombustionSettings(peg="none")
    )
    assert any("after TDC" in w and "tdc_offset_deg" in w for w in out.warnings)
    ok = analyse_cycles(BINS, fired(BINS)[None, :], "Pa", settings=CombustionSettings(peg="none"))
    assert ok.warnings == ()


@pytest.mark.parametrize(
    "table",
    [{"bore_mm": -1.0}, {"stroke_mm": float("nan")}, {"compression_ratio": 0.5}, {"bore_mm": "x"}],
)
def test_engine_table_is_judged_as_channel_maps_and_case_files_judge_it(table):
    """The recording's [engine] attributes (from its channel map) are read by the same keys:
    what the channel map refuses, the combustion geometry refuses with the same words."""
    import tomllib

    from aetool.channelmap import parse_channel_map
    from aetool.errors import InputError

    key, value = next(iter(table.items()))
    text = f"[engine]\n{key} = {value!r}\n".replace("'", '"')
    with pytest.raises(InputError) as from_map:
        parse_channel_map(text)
    with pytest.raises(InputError) as from_attrs:
        EngineGeometry.from_table(tomllib.loads(text)["engine"])
    assert str(from_map.value).removeprefix("channel map: ") == str(from_attrs.value)


def test_engine_table_keeps_defaults_and_ignores_the_operating_point():
    geom = EngineGeometry.from_table({"bore_mm": 120.0, "rpm": 1800.0, "torque_Nm": 40.0})
    assert geom.bore_m == pytest.approx(0.120)
    assert geom.stroke_m == GEOM.stroke_m and geom.compression_ratio == GEOM.compression_ratio
