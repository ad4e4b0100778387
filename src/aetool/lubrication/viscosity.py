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
    """Temperature part of the Roelands law, ``((T − 138)/(T0 − 138))^(−S)``.

    Parameters
    ----------
    T_K : array_like
        Oil temperature T [K].
    T0_K : float
        Reference temperature T0 of η0 [K].
    S : float
        Roelands temperature–viscosity index S [−].

    Returns
    -------
    ndarray
        The factor [−], shape of ``T_K``; 1 at T0, < 1 above it.
    """
    return ((np.asarray(T_K, dtype=float) - 138.0) / (T0_K - 138.0)) ** (-S)


def roelands(
    p_Pa: ArrayLike, T_K: ArrayLike, eta0: float, T0_K: float, Z: float, S: float
) -> NDArray:
    """Roelands viscosity at a pressure and temperature (paper eq. 4).

    Parameters
    ----------
    p_Pa : array_like
        Gauge film pressure [Pa]; negative values are taken as 0.
    T_K : array_like
        Oil temperature [K], broadcast against ``p_Pa``.
    eta0 : float
        Viscosity at T0 and atmospheric pressure [Pa·s].
    T0_K : float
        Reference temperature of η0 [K].
    Z : float
        Roelands pressure–viscosity index [−].
    S : float
        Roelands temperature–viscosity index [−].

    Returns
    -------
    ndarray
        Dynamic viscosity η [Pa·s], broadcast shape of ``p_Pa`` and ``T_K``.
    """
    p = np.clip(np.asarray(p_Pa, dtype=float), 0.0, None)
    a = np.log(eta0) + 9.67
    return eta0 * np.exp(a * ((1.0 + ROELANDS_C * p) ** Z * temperature_factor(T_K, T0_K, S) - 1.0))


def liner_temperature(s_m: ArrayLike, stroke_m: float, T_tdc_K: float, T_bdc_K: float) -> NDArray:
    """Liner temperature under the ring: linear along the stroke from its TDC to its BDC value.

    Parameters
    ----------
    s_m : array_like
        Piston displacement from TDC [m] (clipped to 0 … stroke).
    stroke_m : float
        Stroke [m].
    T_tdc_K : float
        Liner temperature at the top ring's TDC position [K].
    T_bdc_K : float
        Liner temperature at its BDC position [K].

    Returns
    -------
    ndarray
        Temperature [K], shape of ``s_m``.
    """
    frac = np.clip(np.asarray(s_m, dtype=float) / stroke_m, 0.0, 1.0)
    return T_tdc_K + (T_bdc_K - T_tdc_K) * frac
