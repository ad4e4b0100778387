"""A liner's dynamic radial deformation Δ(crank angle, z, φ) on a grid, and its sampling.

Both sources of deformation produce this one object: the reduced modal model
(:mod:`aetool.liner.modal`) and an FE result imported by :mod:`aetool.liner.fe_import`. The
solver only ever asks it for Δ under the ring (:meth:`DeformationField.sample`).

Conventions
-----------
- ``crank_deg``: crank angle over one cycle, 0–720° (combustion TDC at 360°), increasing, the
  field is periodic in it (the value at 720° is the value at 0°).
- ``z_m``: axial position on the liner, measured downward from the liner's top face (m).
- ``phi_rad``: circumferential angle from the thrust side (the side the piston is pushed
  against in the power stroke), increasing, covering [0, 2π) uniformly (periodic).
- ``radial_m[t, z, φ]``: radial deformation of the inner surface (m), **positive when the
  liner moves away from the ring** (the film gets thicker), with the rigid-body motion and the
  static (cycle-mean) part removed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool.errors import InputError


@dataclass(frozen=True)
class DeformationField:
    """Radial deformation of the liner's inner surface over one cycle.

    Parameters
    ----------
    crank_deg : ndarray (nt,)
        Crank angles (°), increasing, within [0, 720).
    z_m : ndarray (nz,)
        Axial positions below the liner top (m), increasing.
    phi_rad : ndarray (nphi,)
        Circumferential angles (rad) from the thrust side, uniform over [0, 2π).
    radial_m : ndarray (nt, nz, nphi)
        Radial deformation (m), positive away from the ring.
    source : str
        Where it came from (``"modal"``, ``"fe:<file>"``), kept in RUN.h5.
    info : dict
        Anything else worth recording (fit residuals, modal parameters, ...).
    """

    crank_deg: NDArray
    z_m: NDArray
    phi_rad: NDArray
    radial_m: NDArray
    source: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t, z, p, d = (
            np.asarray(a, dtype=float)
            for a in (self.crank_deg, self.z_m, self.phi_rad, self.radial_m)
        )
        name = self.source or "deformation"
        if d.ndim != 3 or d.shape != (t.size, z.size, p.size):
            raise InputError(
                f"{name}: radial deformation has shape {d.shape}; expected "
                f"(crank {t.size}, z {z.size}, phi {p.size})"
            )
        if t.size < 2 or np.any(np.diff(t) <= 0) or t[0] < 0 or t[-1] >= 720.0:
            raise InputError(f"{name}: crank angles must increase within [0, 720) deg")
        if z.size < 2 or np.any(np.diff(z) <= 0):
            raise InputError(f"{name}: axial positions must increase (at least two)")
        if p.size < 1 or np.any(np.diff(p) <= 0) or p[0] < 0 or p[-1] >= 2 * np.pi:
            raise InputError(f"{name}: circumferential angles must increase within [0, 2 pi)")
        if not np.all(np.isfinite(d)):
            raise InputError(f"{name}: radial deformation holds non-finite values")
        for attr, arr in (("crank_deg", t), ("z_m", z), ("phi_rad", p), ("radial_m", d)):
            object.__setattr__(self, attr, arr)

    @property
    def peak_m(self) -> float:
        """Largest |Δ| over the whole field (m)."""
        return float(np.max(np.abs(self.radial_m)))

    def covers(self, z_lo: float, z_hi: float) -> bool:
        """Whether an axial range lies inside the grid.

        Parameters
        ----------
        z_lo : float
            Upper end of the range [m below the liner top].
        z_hi : float
            Lower end of the range [m below the liner top].

        Returns
        -------
        bool
            True when ``z_m[0] ≤ z_lo`` and ``z_hi ≤ z_m[-1]`` (to 1e-12 m).
        """
        return bool(self.z_m[0] <= z_lo + 1e-12 and z_hi <= self.z_m[-1] + 1e-12)

    def sample(self, crank_deg: ArrayLike, z_m: ArrayLike, phi_rad: ArrayLike) -> NDArray:
        """Δ at the given crank angles, axial positions and circumferential angles (m).

        Parameters
        ----------
        crank_deg : array (nt,)
            Crank angles (°); taken modulo 720.
        z_m : array (nt, nx)
            Axial positions (m) at each crank angle (the ring face's nodes move with the piston).
        phi_rad : array (ns,)
            Circumferential angles (rad) of the strips.

        Returns
        -------
        ndarray (nt, ns, nx)
            Linear in crank angle (periodic) and in z, linear and periodic in φ.
        """
        th = np.mod(np.asarray(crank_deg, dtype=float), 720.0)
        z = np.asarray(z_m, dtype=float)
        ph = np.mod(np.asarray(phi_rad, dtype=float), 2 * np.pi)
        if z.ndim != 2 or z.shape[0] != th.size:
            raise ValueError("z_m must have shape (len(crank_deg), nodes)")
        if z.min() < self.z_m[0] - 1e-12 or z.max() > self.z_m[-1] + 1e-12:
            raise InputError(
                f"{self.source or 'deformation'}: the grid covers z = {self.z_m[0] * 1e3:.1f}–"
                f"{self.z_m[-1] * 1e3:.1f} mm but the ring travels {z.min() * 1e3:.1f}–"
                f"{z.max() * 1e3:.1f} mm"
            )
        # crank angle: periodic linear interpolation
        tg = np.append(self.crank_deg, self.crank_deg[0] + 720.0)
        it = np.clip(np.searchsorted(tg, th, side="right") - 1, 0, tg.size - 2)
        wt = (th - tg[it]) / (tg[it + 1] - tg[it])
        i0 = it
        i1 = (it + 1) % self.crank_deg.size
        # circumference: periodic linear interpolation
        npp = self.phi_rad.size
        if npp == 1:
            j0 = np.zeros(ph.size, dtype=int)
            j1 = j0
            wp = np.zeros(ph.size)
        else:
            pg = np.append(self.phi_rad, self.phi_rad[0] + 2 * np.pi)
            ph2 = np.where(ph < self.phi_rad[0], ph + 2 * np.pi, ph)
            jp = np.clip(np.searchsorted(pg, ph2, side="right") - 1, 0, npp - 1)
            wp = (ph2 - pg[jp]) / (pg[jp + 1] - pg[jp])
            j0 = jp
            j1 = (jp + 1) % npp
        # axial: linear interpolation per (t, node)
        iz = np.clip(np.searchsorted(self.z_m, z, side="right") - 1, 0, self.z_m.size - 2)
        wz = np.clip((z - self.z_m[iz]) / (self.z_m[iz + 1] - self.z_m[iz]), 0.0, 1.0)
        d = self.radial_m
        out = np.empty((th.size, ph.size, z.shape[1]))
        for k in range(th.size):
            # (nz, nphi) slice at this crank angle, then φ, then z
            sl = (1 - wt[k]) * d[i0[k]] + wt[k] * d[i1[k]]
            cz = sl[:, j0] * (1 - wp) + sl[:, j1] * wp  # (nz, ns)
            lo = cz[iz[k]]  # (nx, ns)
            hi = cz[iz[k] + 1]
            out[k] = ((1 - wz[k])[:, None] * lo + wz[k][:, None] * hi).T
        return out

    def fourier_orders(self, max_order: int = 8) -> tuple[NDArray, NDArray]:
        """Circumferential Fourier coefficients (eq. 1): Δ(φ) = Σ A_i cos iφ + B_i sin iφ.

        Parameters
        ----------
        max_order : int
            Highest circumferential order i returned (orders above the grid's Nyquist
            order are zero).

        Returns
        -------
        A, B : ndarray (nt, nz, max_order + 1)
            Coefficients in m for orders 0 … max_order (needs a uniform φ grid).
        """
        n = self.phi_rad.size
        spec = np.fft.rfft(self.radial_m, axis=2) / n
        # a grid that starts at phi_0 rather than 0 rotates each order by i*phi_0
        orders = np.arange(spec.shape[2])
        spec = spec * np.exp(-1j * orders * self.phi_rad[0])
        A = np.zeros((*self.radial_m.shape[:2], max_order + 1))
        B = np.zeros_like(A)
        m = min(max_order + 1, spec.shape[2])
        A[..., :m] = 2 * spec[..., :m].real
        B[..., :m] = -2 * spec[..., :m].imag
        A[..., 0] /= 2
        B[..., 0] = 0.0
        if n % 2 == 0 and n // 2 <= max_order:
            A[..., n // 2] /= 2
            B[..., n // 2] = 0.0
        return A, B
