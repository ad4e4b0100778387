"""Lubricant viscosity: Roelands pressure–temperature law and the liner temperature profile.

Paper eq. (4), with the ``exp`` and the 5.1e-9 /Pa the print lost::

    η = η0 exp{(ln η0 + 9.67) [(1 + 5.1e-9 p)^Z ((T − 138)/(T0 − 138))^(−S) − 1]},  T in K

where η0 is the viscosity at the reference temperature T0 and atmospheric pressure. The paper's
Table 1 gives η0 = 0.095 Pa·s at 40 °C, so T0 is that 40 °C (its "ambient 20 °C" is not the
reference of η0 and is kept in the case file for information only).

The film is isothermal across the ring and takes the local liner temperature (the usual
simplification of ring-pack codes, e.g. Jeng 1992, Akalin & Newaz 2001). The liner temperature
falls linearly along the stroke from the top ring's TDC position to its BDC position.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

ROELANDS_C = 5.1e-9  # 1/Pa
KELVIN = 273.15


def temperature_factor(T_K: ArrayLike, T0_K: float, S: float) -> NDArray:
    """``((T − 138)/(T0 − 138))^(−S)``, −."""
    return ((np.asarray(T_K, dtype=float) - 138.0) / (T0_K - 138.0)) ** (-S)


def roelands(
    p_Pa: ArrayLike, T_K: ArrayLike, eta0: float, T0_K: float, Z: float, S: float
) -> NDArray:
    """Viscosity in Pa·s at gauge pressure p (Pa, clipped at 0) and temperature T (K)."""
    p = np.clip(np.asarray(p_Pa, dtype=float), 0.0, None)
    a = np.log(eta0) + 9.67
    return eta0 * np.exp(a * ((1.0 + ROELANDS_C * p) ** Z * temperature_factor(T_K, T0_K, S) - 1.0))


def liner_temperature(s_m: ArrayLike, stroke_m: float, T_tdc_K: float, T_bdc_K: float) -> NDArray:
    """Liner temperature in K under the ring at piston displacement s (m from TDC)."""
    frac = np.clip(np.asarray(s_m, dtype=float) / stroke_m, 0.0, 1.0)
    return T_tdc_K + (T_bdc_K - T_tdc_K) * frac
