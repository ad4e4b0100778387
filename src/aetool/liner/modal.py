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
    """Clamped (ξ = 0, the flange) – pinned (ξ = 1) beam mode shape Z(ξ).

    Parameters
    ----------
    index : int
        Axial mode number, 1-based (1 … 4).
    xi : float or array_like
        Axial position ξ = z/L [−], 0 at the flange (liner top), 1 at the bottom.

    Returns
    -------
    ndarray
        Z(ξ) [−], shape of ``xi``, normalised so that its largest magnitude on [0, 1] is 1.

    Raises
    ------
    InputError
        ``index`` outside 1 … 4.
    """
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
    """Mean square ⟨Z²⟩ of :func:`axial_shape` over the liner length (it sets the modal mass).

    Parameters
    ----------
    index : int
        Axial mode number, 1-based (1 … 4).

    Returns
    -------
    float
        ∫₀¹ Z(ξ)² dξ [−].
    """
    xi = np.linspace(0.0, 1.0, 4001)
    return float(np.trapezoid(axial_shape(index, xi) ** 2, xi))


@jit
def _oscillator(
    force: np.ndarray, dt: float, omega: float, zeta: float, mass: float, cycles: int
) -> np.ndarray:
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
    C = (
        2 * zeta / (omega * dt)
        + e * (((1 - 2 * zeta * zeta) / (wd * dt) - r) * s - (1 + 2 * zeta / (omega * dt)) * c)
    ) / k
    D = (
        1
        - 2 * zeta / (omega * dt)
        + e * ((2 * zeta * zeta - 1) / (wd * dt) * s + 2 * zeta / (omega * dt) * c)
    ) / k
    Ap = -e * omega / math.sqrt(1.0 - zeta * zeta) * s
    Bp = e * (c - r * s)
    Cp = (
        -1.0 / dt
        + e
        * (
            (omega / math.sqrt(1.0 - zeta * zeta) + zeta / (dt * math.sqrt(1.0 - zeta * zeta))) * s
            + c / dt
        )
    ) / k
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


def oscillator_response(
    force: ArrayLike,
    dt: float,
    frequency_hz: float,
    damping: float,
    mass_kg: float,
    cycles: int = 4,
) -> NDArray:
    """Periodic displacement of one damped mode under a periodic force.

    Solves m q̈ + 2ζmω q̇ + mω² q = f(t) with f linear between samples (the exact recursion
    for piecewise-linear forcing, no step-size error), marching ``cycles`` periods from rest.

    Parameters
    ----------
    force : array_like, shape (n,)
        Generalised force f over one period [N], sampled every ``dt``.
    dt : float
        Sample interval [s].
    frequency_hz : float
        Undamped natural frequency ω/2π [Hz].
    damping : float
        Damping ratio ζ [−].
    mass_kg : float
        Modal mass m [kg].
    cycles : int
        Periods marched from rest; the last is returned (ζ = 2 % decays the start-up
        transient well within four at the liner's frequencies).

    Returns
    -------
    ndarray, shape (n,)
        Modal displacement q over the last period [m].
    """
    f = np.ascontiguousarray(force, dtype=float)
    return _oscillator(
        f, float(dt), 2 * math.pi * frequency_hz, float(damping), float(mass_kg), int(cycles)
    )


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
        """Whether an axial range lies on the liner.

        Parameters
        ----------
        z_lo : float
            Upper end of the range [m below the liner top].
        z_hi : float
            Lower end of the range [m below the liner top].

        Returns
        -------
        bool
            True when 0 ≤ ``z_lo`` and ``z_hi`` ≤ ``length_m``.
        """
        return bool(0.0 <= z_lo and z_hi <= self.length_m)

    def _q_at(self, crank_deg: ArrayLike) -> NDArray:
        th = np.mod(np.asarray(crank_deg, dtype=float), 720.0)
        grid = np.append(self.crank_deg, 720.0)
        out = np.empty((th.size, len(self.modes)))
        for k in range(len(self.modes)):
            out[:, k] = np.interp(th, grid, np.append(self.q_m[k], self.q_m[k, 0]))
        return out

    def sample(self, crank_deg: ArrayLike, z_m: ArrayLike, phi_rad: ArrayLike) -> NDArray:
        """Radial deformation Δ under the ring face (the contract of
        :meth:`aetool.liner.field.DeformationField.sample`).

        Parameters
        ----------
        crank_deg : array_like, shape (nt,)
            Crank angles [°], taken modulo 720 (linear interpolation of the mode coordinates).
        z_m : array_like, shape (nt, nx)
            Axial positions of the face nodes at each angle [m below the liner top].
        phi_rad : array_like, shape (ns,)
            Circumferential strip angles [rad], 0 on the thrust side.

        Returns
        -------
        ndarray, shape (nt, ns, nx)
            Δ = Σ_k q_k(θ) Z_k(z/L) cos(n_k φ) [m], positive away from the ring.

        Raises
        ------
        InputError
            A position off the liner (outside 0 … ``length_m``).
        """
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
        """Radial deformation at one point of the liner over the cycle.

        Parameters
        ----------
        z_m : float
            Axial position [m below the liner top].
        phi_rad : float
            Circumferential angle [rad], 0 on the thrust side.

        Returns
        -------
        ndarray
            Δ [m] on the fine grid ``crank_deg``.
        """
        out = np.zeros(self.crank_deg.size)
        for k, m in enumerate(self.modes):
            zk = float(axial_shape(m.axial, z_m / self.length_m))
            out += self.q_m[k] * zk * math.cos(m.order * phi_rad)
        return out

    def peak_m(
        self, z_lo: float = 0.0, z_hi: float | None = None, n_z: int = 61, n_phi: int = 64
    ) -> float:
        """Largest |Δ| over the cycle on a band of the liner.

        Parameters
        ----------
        z_lo : float
            Upper end of the band [m below the liner top].
        z_hi : float, optional
            Lower end of the band [m below the liner top]; default the liner's length.
        n_z : int
            Axial sample points over the band.
        n_phi : int
            Circumferential sample points over [0, 2π).

        Returns
        -------
        float
            max |Δ| [m] over the samples and the fine crank grid.
        """
        z_hi = self.length_m if z_hi is None else z_hi
        z = np.linspace(z_lo, z_hi, n_z)
        phi = np.arange(n_phi) * 2 * np.pi / n_phi
        best = 0.0
        for zz in z:
            zs = [float(axial_shape(m.axial, zz / self.length_m)) for m in self.modes]
            for p in phi:
                d = sum(
                    self.q_m[k] * zs[k] * math.cos(m.order * p) for k, m in enumerate(self.modes)
                )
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
        The liner modes (frequency, order, axial shape, damping, modal mass).
    length_m : float
        Liner length L [m].
    crank_deg : ndarray, shape (n,)
        Fine uniform crank grid over one cycle [°].
    dt : float
        Time step of that grid [s].
    force_N : ndarray, shape (n,)
        Magnitude of the load on the liner [N], as from :func:`aetool.liner.slap.slap_load`.
    side : ndarray, shape (n,)
        Side the load acts on: +1 thrust side (φ = 0), −1 anti-thrust side (φ = π).
    z_load_m : ndarray, shape (n,)
        Axial position of the load [m below the liner top].
    scale : float
        Fraction of the shell's motion seen by the film [−] (see the module docstring).
    cycles : int
        Cycles marched from rest; the last is kept.

    Returns
    -------
    ModalDeformation
        The mode coordinates q_k(θ) [m] (static part removed, ``scale`` applied) on
        ``crank_deg``.
    """
    q = np.empty((len(modes), crank_deg.size))
    for k, m in enumerate(modes):
        # ψ_k at the load point: cos(n·0) = 1 on the thrust side, cos(n·π) = (−1)^n opposite
        circ = np.where(side > 0, 1.0, (-1.0) ** m.order)
        gen = force_N * axial_shape(m.axial, z_load_m / length_m) * circ
        qk = oscillator_response(gen, dt, m.frequency_hz, m.damping, m.mass_kg, cycles)
        q[k] = scale * (qk - qk.mean())
    return ModalDeformation(crank_deg, q, tuple(modes), length_m, scale)
