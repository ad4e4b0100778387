"""Greenwood–Tripp: exact F_n against quadrature, closed forms and the design table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lub_reference import f2_closed, gaussian_integral_quad

from aetool.lubrication import contact

LAM = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
# docs/model.md, section 8 (4 significant figures)
F2_TABLE = [0.5000, 0.2096, 0.07534, 0.02285, 5.769e-3, 1.199e-3, 2.034e-4]
F52_TABLE = [0.6166, 0.2404, 0.08056, 0.02286, 5.424e-3, 1.064e-3, 1.709e-4]


@pytest.mark.parametrize("n", [2.0, 2.5])
@pytest.mark.parametrize("lam", [0.0, 0.3, 1.0, 2.2, 3.0, 4.0, 6.0])
def test_exact_matches_quadrature(n, lam):
    assert contact.gaussian_integral(n, lam) == pytest.approx(
        gaussian_integral_quad(n, lam), rel=1e-8
    )


@pytest.mark.parametrize("lam", np.linspace(0, 5, 11))
def test_f2_matches_closed_form(lam):
    assert contact.gaussian_integral(2.0, lam) == pytest.approx(f2_closed(lam), rel=1e-10)


@pytest.mark.parametrize(("lam", "f2", "f52"), list(zip(LAM, F2_TABLE, F52_TABLE)))
def test_design_table(lam, f2, f52):
    # the table is rounded to 4 significant figures: allow half a unit in the last digit
    def half_unit(v):
        return 0.5 * 10 ** (math.floor(math.log10(v)) - 3)

    assert abs(contact.gaussian_integral(2.0, lam) - f2) <= half_unit(f2) * 1.0001
    assert abs(contact.gaussian_integral(2.5, lam) - f52) <= half_unit(f52) * 1.0001


def test_kernel_table_interpolation_is_exact_to_1e4():
    lam = np.linspace(0.0, 8.0, 3217)
    ref = np.array([gaussian_integral_quad(2.5, v) for v in lam[::40]])
    got = contact.f52_kernel(lam[::40])
    np.testing.assert_allclose(got, ref, rtol=1e-6)
    # between table nodes too
    np.testing.assert_allclose(
        contact.f52_kernel(lam), contact.gaussian_integral(2.5, lam), rtol=1e-6
    )


def test_fit_option_and_its_known_errors():
    lam = np.array([0.0, 2.0, 3.0, 4.5])
    fit = contact.f52_kernel(lam, exact=False)
    np.testing.assert_allclose(fit[:3], 4.4068e-5 * (4 - lam[:3]) ** 6.804, rtol=1e-12)
    assert fit[3] == 0.0
    exact = contact.gaussian_integral(2.5, lam[:3])
    err = fit[:3] / exact - 1
    # docs/model.md: −11 % at 0, −9 % at 2, −74 % at 3
    np.testing.assert_allclose(err, [-0.11, -0.09, -0.74], atol=0.015)


def test_composite_modulus_conventions():
    e = contact.composite_modulus(122e9, 0.28, 165e9, 0.3, "1/E")
    assert 1 / e == pytest.approx((1 - 0.28**2) / 122e9 + (1 - 0.3**2) / 165e9)
    assert contact.composite_modulus(122e9, 0.28, 165e9, 0.3, "2/E") == pytest.approx(2 * e)


def test_asperity_pressure_scale():
    k = contact.gt_constant(0.05, 1e-3, 77e9)
    assert k == pytest.approx(16 * math.sqrt(2) / 15 * math.pi * 0.05**2 * 77e9 * math.sqrt(1e-3))
    assert contact.asperity_pressure(0.0, 1e-6, k) == pytest.approx(k * 0.61664, rel=1e-4)
