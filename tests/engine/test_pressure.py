"""Cylinder pressure: trace handling and the calibrated single-zone model."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.engine.pressure import SingleZoneModel, from_trace
from aetool.errors import InputError


def _model(rpm, peak_bar):
    return SingleZoneModel(0.125, 0.115, 0.19, 18.0, rpm, peak_bar * 1e5, intake_Pa=0.98e5)


def test_trace_periodic_interpolation():
    th = np.arange(0, 720, 1.0)
    p = 1e5 + 1e4 * np.sin(np.deg2rad(th) / 2) ** 2
    tr = from_trace(th, p)
    assert tr(719.5) == pytest.approx(0.5 * (p[-1] + p[0]))
    assert tr(720.0 + 90.0) == pytest.approx(tr(90.0))
    assert tr.gauge(0.0) == pytest.approx(p[0] - 101325.0)


def test_trace_with_end_point_accepted():
    th = np.linspace(0, 720, 721)
    p = np.full(721, 2e5)
    assert from_trace(th, p).crank_deg.size == 720


@pytest.mark.parametrize(
    "th",
    [
        np.arange(0, 360, 1.0),
        np.arange(0, 1080, 1.0),
        np.arange(90, 810, 1.0),
        np.arange(0, 700, 1.0),
    ],
)
def test_trace_not_one_cycle_rejected(th):
    with pytest.raises(InputError, match="one full cycle"):
        from_trace(th, np.full(th.size, 1e5))


def test_trace_bad_values():
    th = np.arange(0, 720, 1.0)
    with pytest.raises(InputError, match="p_Pa"):
        from_trace(th, np.full(th.size, -1.0))
    with pytest.raises(InputError, match="increasing"):
        from_trace(th[::-1], np.full(th.size, 1e5))


@pytest.mark.parametrize(("rpm", "peak"), [(1800, 86), (1800, 65), (1000, 82), (1000, 62)])
def test_model_calibrated_peak(rpm, peak):
    m = _model(rpm, peak)
    tr, q = m.calibrated()
    assert tr.peak_Pa == pytest.approx(peak * 1e5, rel=1e-4)
    assert 360.0 < tr.peak_deg < 375.0
    assert 300.0 < q < 5000.0  # J per cycle: fuel heat for 0.9–3.6 bar BMEP
    # continuous trace (no jumps across the gas-exchange joins)
    assert np.max(np.abs(np.diff(tr.p_Pa))) < 0.05 * tr.peak_Pa


def test_motored_compression_is_polytropic():
    m = _model(1800, 80)
    tr = m.trace(0.0)
    # closed part: p V^n = const before combustion
    th = np.array([250.0, 300.0, 340.0])
    pv = tr(th) * m.volume(th) ** m.n_compression
    np.testing.assert_allclose(pv, pv[0], rtol=1e-6)


def test_load_raises_peak_and_below_motored_rejected():
    with pytest.raises(InputError, match="motored"):
        _model(1800, 30).calibrated()
