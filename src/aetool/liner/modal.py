"""Reduced dynamic model of the liner: a few shell modes forced by piston slap.

The liner is a short cylindrical shell clamped at its top flange and held radially by the
clearance fit and seal near its bottom. Its radial motion is a sum of modes,

    Δ(z, φ, t) = s · Σ_k q_k(t) ψ_k(z, φ),   ψ_k = Z_k(z/L) cos(n_k φ),

with circumferential order n_k (φ from the thrust side, where the slap acts), an axial shape
Z_k — the clamped–pinned beam mode of index a_k, normalised to max |Z| = 1 — and one damped
oscillator per mode,

    m_k q̈_k + 2 ζ_k m_k ω_k q̇_k + m_k ω_k² q_k = F(t) ψ_k(z_load(t), φ_load(t)),

forced by the piston's lateral force at its moving point of application
(:func:`aetool.liner.slap.slap_load`). The modal mass defaults to the shell's mass times the
mode shape's mean square, ``m_k = ρ 2π R_m t L ⟨Z_k²⟩ / 2``.

Time integration: the exact recursion for a damped oscillator under a force linear within each
step (Nigam & Jennings 1969; Chopra, *Dynamics of Structures*, Table 5.2.1), unconditionally
stable and exact for that force, on a fine uniform grid over the cycle, marched for several
cycles from rest until periodic (the last one is kept). The static part — the cycle mean at
every point — is removed, as the paper removes the static distortion.

``s`` (``deformation_scale``) is the fraction of the shell's radial motion that the ring's film
sees as local deformation. A bare shell model gives the whole radial motion of the shell
(tens of µm under an 8 kN side thrust), most of it ovalisation that a ring conforms to and
translation that the paper removes by fitting a cylinder; the paper's FE gives ≈ 0.15 µm for
what remains at 1800 rpm / 40 N·m. The case files state the value and how it was chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aetool._numba import jit
from aetool.errors import InputError

# clamped–pinned beam: roots of tan β = tanh β
_BETA_CP = (3.926602312, 7.068582745, 10.21017612, 13.35176878)


def axial_shape(index: int, xi: ArrayLike) -> NDArray:
    """Clamped (ξ = 0, the flange) – pinned (ξ = 1) beam mode ``index`` (1-based) at ξ = z/L,
    normalised so that its largest magnitude on [0, 1] is 1."""
    if not 1 <= index <= len(_BETA_CP):
        raise InputError(f"axial mode index {index}; expected 1..{len(_BETA_CP)}")
    b = _BETA_CP[index - 1]
    sig = (math.cosh(b) - math.cos(b)) / (math.sinh(b) - math.sin(b))

    def raw(x: NDArray) -> NDArray:
        return np.cosh(b * x) - np.cos(b * x) - sig * (np.sinh(b * x) - np.sin(b * x))

    grid = np.linspace(0.0, 1.0, 2001)
    peak = np.max(np.abs(raw(grid)))
    return raw(np.asarray(xi, dtype=float)) / peak


def mean_square_axial(index: int) -> float:
    """⟨Z²⟩ over the liner length of :func:`axial_shape`."""
    xi = np.linspace(0.0, 1.0, 4001)
    return float(np.trapezoid(axial_shape(index, xi) ** 2, xi))


@jit
def _oscillator(force: np.ndarray, dt: float, omega: float, zeta: float, mass: float,
                cycles: int) -> np.ndarray:
    """Displacement of m q̈ + 2ζmω q̇ + mω² q = f(t) (f linear between samples, periodic over
    the grid), marched ``cycles`` times from rest; returns the last cycle."""
    n = force.size
    k = mass * omega * omega
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    e = math.exp(-zeta * omega * dt)
    s = math.sin(wd * dt)
    c = math.cos(wd * dt)
    r = zeta / math.sqrt(1.0 - zeta * zeta)
    A = e * (r * s + c)
    B = e * s / wd
    C = (2 * zeta / (omega * dt) + e * (((1 - 2 * zeta * zeta) / (wd * dt) - r) * s
                                        - (1 + 2 * zeta / (omega * dt)) * c)) / k
    D = (1 - 2 * zeta / (omega * dt) + e * ((2 * zeta * zeta - 1) / (wd * dt) * s
                                            + 2 * zeta / (omega * dt) * c)) / k
    Ap = -e * omega / math.sqrt(1.0 - zeta * zeta) * s
    Bp = e * (c - r * s)
    Cp = (-1.0 / dt + e * ((omega / math.sqrt(1.0 - zeta * zeta)
                            + zeta / (dt * math.sqrt(1.0 - zeta * zeta))) * s + c / dt)) / k
    Dp = (1.0 - e * (r * s + c)) / (k * dt)
    q = np.zeros(n)
    u = 0.0
    v = 0.0
    for cyc in range(cycles):
        for i in range(n):
            p0 = force[i]
            p1 = force[(i + 1) % n]
            if cyc == cycles - 1:
                q[i] = u
            u_new = A * u + B * v + C * p0 + D * p1
            v = Ap * u + Bp * v + Cp * p0 + Dp * p1
            u = u_new
    return q


def oscillator_response(force: ArrayLike, dt: float, frequency_hz: float, damping: float,
                        mass_kg: float, cycles: int = 4) -> NDArray:
    """Periodic displacement (m) of one damped mode under the periodic force ``force`` (N)
    sampled every ``dt`` seconds (the exact piecewise-linear recursion)."""
    f = np.ascontiguousarray(force, dtype=float)
    return _oscillator(f, float(dt), 2 * math.pi * frequency_hz, float(damping), float(mass_kg),
                       int(cycles))


@dataclass(frozen=True)
class Mode:
    """One liner mode: natural frequency (Hz), circumferential order, axial shape index,
    damping ratio, modal mass (kg)."""

    frequency_hz: float
    order: int
    axial: int
    damping: float
    mass_kg: float


@dataclass(frozen=True)
class ModalDeformation:
    """The liner's dynamic deformation from the modal model over one cycle.

    ``q_m[k]`` holds mode k's coordinate on the fine grid ``crank_deg`` with the static part
    removed and ``scale`` applied, so that Δ(z, φ, θ) = Σ_k q_m[k](θ) Z_k(z/L) cos(n_k φ).
    """

    crank_deg: NDArray
    q_m: NDArray
    modes: tuple[Mode, ...]
    length_m: float
    scale: float
    source: str = "modal"
    info: dict[str, Any] = field(default_factory=dict)

    def covers(self, z_lo: float, z_hi: float) -> bool:
        """Whether [z_lo, z_hi] (m below the liner top) lies on the liner."""
        return bool(0.0 <= z_lo and z_hi <= self.length_m)

    def _q_at(self, crank_deg: ArrayLike) -> NDArray:
        th = np.mod(np.asarray(crank_deg, dtype=float), 720.0)
        grid = np.append(self.crank_deg, 720.0)
        out = np.empty((th.size, len(self.modes)))
        for k in range(len(self.modes)):
            out[:, k] = np.interp(th, grid, np.append(self.q_m[k], self.q_m[k, 0]))
        return out

    def sample(self, crank_deg: ArrayLike, z_m: ArrayLike, phi_rad: ArrayLike) -> NDArray:
        """Δ (m) at crank angles (nt,), axial positions (nt, nx) and strip angles (ns,):
        shape (nt, ns, nx). Same contract as :meth:`DeformationField.sample`."""
        z = np.asarray(z_m, dtype=float)
        if z.min() < 0.0 or z.max() > self.length_m:
            raise InputError(
                f"liner_dynamics.length_mm = {self.length_m * 1e3:g} mm does not cover the "
                f"ring's travel {z.min() * 1e3:.1f}–{z.max() * 1e3:.1f} mm below the liner top"
            )
        q = self._q_at(crank_deg)  # (nt, K)
        phi = np.asarray(phi_rad, dtype=float)
        out = np.zeros((q.shape[0], phi.size, z.shape[1]))
        for k, m in enumerate(self.modes):
            zk = axial_shape(m.axial, z / self.length_m)  # (nt, nx)
            ck = np.cos(m.order * phi)  # (ns,)
            out += (q[:, k][:, None] * zk)[:, None, :] * ck[None, :, None]
        return out

    def at(self, z_m: float, phi_rad: float) -> NDArray:
        """Δ (m) at one point of the liner over the fine crank grid."""
        out = np.zeros(self.crank_deg.size)
        for k, m in enumerate(self.modes):
            zk = float(axial_shape(m.axial, z_m / self.length_m))
            out += self.q_m[k] * zk * math.cos(m.order * phi_rad)
        return out

    def peak_m(self, z_lo: float = 0.0, z_hi: float | None = None, n_z: int = 61,
               n_phi: int = 64) -> float:
        """Largest |Δ| (m) over the cycle for z in [z_lo, z_hi] and every φ."""
        z_hi = self.length_m if z_hi is None else z_hi
        z = np.linspace(z_lo, z_hi, n_z)
        phi = np.arange(n_phi) * 2 * np.pi / n_phi
        best = 0.0
        for zz in z:
            zs = [float(axial_shape(m.axial, zz / self.length_m)) for m in self.modes]
            for p in phi:
                d = sum(self.q_m[k] * zs[k] * math.cos(m.order * p)
                        for k, m in enumerate(self.modes))
                best = max(best, float(np.max(np.abs(d))))
        return best


def modal_response(
    modes: tuple[Mode, ...],
    length_m: float,
    crank_deg: NDArray,
    dt: float,
    force_N: NDArray,
    side: NDArray,
    z_load_m: NDArray,
    scale: float,
    cycles: int = 4,
) -> ModalDeformation:
    """Integrate every mode under the slap load and build the deformation.

    Parameters
    ----------
    modes : tuple of Mode
    length_m : float
        Liner length (m).
    crank_deg, dt : ndarray, float
        Fine uniform crank grid over one cycle (°) and its time step (s).
    force_N, side, z_load_m : ndarray
        The load on the liner: magnitude (N), side (+1 thrust φ = 0, −1 anti-thrust φ = π) and
        axial position below the liner top (m), as from :func:`aetool.liner.slap.slap_load`.
    scale : float
        Fraction of the shell's motion seen by the film (see the module docstring).
    cycles : int
        Cycles marched from rest; the last is kept.
    """
    q = np.empty((len(modes), crank_deg.size))
    for k, m in enumerate(modes):
        # ψ_k at the load point: cos(n·0) = 1 on the thrust side, cos(n·π) = (−1)^n opposite
        circ = np.where(side > 0, 1.0, (-1.0) ** m.order)
        gen = force_N * axial_shape(m.axial, z_load_m / length_m) * circ
        qk = oscillator_response(gen, dt, m.frequency_hz, m.damping, m.mass_kg, cycles)
        q[k] = scale * (qk - qk.mean())
    return ModalDeformation(crank_deg, q, tuple(modes), length_m, scale)
