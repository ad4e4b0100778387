"""Locally computed shear-stress factors φf, φfs, φfp ("improved model 2", paper eqs. 16–18).

The factors are computed from first principles on a synthetic rough-surface patch, tabulated
once against H = h/σ (``validation/make_stress_factor_table.py``) and shipped as package data;
the solver interpolates the table linearly at each node's local H in every step.

Patch and local problems
------------------------
- Composite rough surface δ(x, y), RMS σ = 1: isotropic Gaussian random field with Gaussian
  autocorrelation ``R(r) = exp(−r²/λ²)`` (λ the 1/e length, λ_0.5 = λ√ln2 = 0.833 λ), periodic,
  made by FFT filtering of seeded white noise (amplitude spectrum ``exp(−k²λ²/8)``), mean
  removed and scaled to unit RMS, then clipped at ±3σ (Patir & Cheng's polynomial density
  ``(35/96)(1 − δ²/9)³`` is bounded at ±3σ the same way). N × N = 96 × 96 nodes, λ = 6 cells
  (a 16 λ patch), 8 seeds averaged (``PATCH``). The clipping leaves an RMS of 0.9975σ.
- Local gap ``h_raw = H + Δ − δ`` (units of σ; Δ an optional superposed liner deformation) and
  ``h = max(h_raw, ε)`` with ε = 0.01σ. ε is Patir & Cheng's: their φf for H ≤ 3 carries
  ``ln(300(z + 1))``, z = H/3, which is ``∫ ds/(z − s)`` over the open film up to a gap of
  (1/300)·3σ = 0.01σ; points closer than ε are contact, carrying no viscous shear (their shear
  belongs to the asperity friction). ``tests/lubrication/test_stressfactors.py`` checks that the
  quadrature of ``H·E[1/h; h > ε]`` over the polynomial density with ε = 0.01 gives their closed
  form within 0.2 % (and that counting contact spots at h = ε instead would multiply φf(1) by
  ≈ 12).
- Finite volumes on the node grid, the gap linear between neighbouring nodes along each grid line
  (the same reading as eq. 16): face conductance ``2 a² b²/(a + b)`` (= 1/∫h⁻³ over the segment,
  exact for a linear gap), Couette face gap ``2ab/(a + b)`` (= ∫h⁻²/∫h⁻³, exact for the
  1D segment). Contact nodes (h = ε) are therefore nearly impermeable, as in Patir & Cheng.
- φf (eq. 16): ``H · mean over the x-segments of ∫ dt/g(t)`` over the part of the segment where
  the linearly interpolated raw gap g exceeds ε (``ln(a/b)/(a − b)`` for an open segment).
- φfp (eq. 17 with the factor 1/2 the printed equation lacks, so a smooth film gives 1):
  ``mean(a b/(a + b) · ∂P/∂x) / ((H/2) G)`` with P = G x + p̃, p̃ periodic, the solution of
  ``∇·(h³ ∇P) = 0`` (mean pressure gradient G alone).
- φfs (eq. 18): ``mean(a b/(a + b) · ∂P/∂x) / (μU/H)`` with P periodic, the solution of
  ``∇·(h³ ∇P) = 6 μ U ∂h/∂x`` (sliding alone, zero mean gradient).
  The sums run over the x-faces; faces with both nodes in contact carry no viscous shear.

Sign convention of φfs: the roughness is on the stationary surface and the smooth surface slides
at U in +x (a single rough surface; only the relative sliding matters, the stresses are the
same in the frame of either surface). With u the film velocity, the mean viscous shear
stress ``μ ∂u/∂z`` is ``(μU/H)(φf − φfs) − φfp (H/2) G`` on the rough surface and
``(μU/H)(φf + φfs) + φfp (H/2) G`` on the smooth one. With this sign φfs > 0 for every undeformed
patch (for a 1D gap it is ``3H (m1 − m2²/m3) ≥ 0``, m_k = mean h⁻ᵏ, by Cauchy–Schwarz), as Patir &
Cheng's fit is. The table holds φfs without the σ-ratio factor, to be used in
``τ = (ηU/h)(φf − Vr φfs) + φfp (h/2) ∂p/∂x`` exactly as the Patir–Cheng φfs is. Which sign Vr
carries follows from the above: φfs lowers the shear on the surface whose own roughness it comes
from and raises it on the counterface, so with both surfaces rough (Patir & Cheng's linear
combination by σk²/σ²) the shear on the ring carries ``φf − (σ_ring² − σ_liner²)/σ² · φfs``
and the shear on the liner ``φf − (σ_liner² − σ_ring²)/σ² · φfs``.

Undeformed Gaussian patch vs Patir–Cheng
----------------------------------------
Shipped table (8 seeds, ± the standard error over the seeds) against the Patir–Cheng fits (``docs/model.md``, section 6);
``python validation/stress_factors.py`` prints H = 0.5 … 8 (about 1.5 min in all):

==== ======================== ========================= ========================
H    φf PC / patch            φfs PC / patch            φfp PC / patch
==== ======================== ========================= ========================
1    1.637 / 1.595 ± 0.028    1.147 / 1.842 ± 0.058     0.276 / 0.315 ± 0.017
2    1.746 / 1.648 ± 0.030    0.732 / 1.002 ± 0.052     0.626 / 0.650 ± 0.010
3    1.167 / 1.243 ± 0.027    0.300 / 0.300 ± 0.030     0.807 / 0.828 ± 0.004
5    1.045 / 1.045 ± 0.001    0.049 / 0.068 ± 0.002     0.948 / 0.939 ± 0.001
==== ======================== ========================= ========================

- φf within 6 % (−2.5 %, −5.6 %, +6.5 %, 0.0 %). The difference is the height distribution:
  Patir & Cheng's closed form integrates their polynomial density, the patch a (clipped)
  Gaussian one; quadrature of ``H·E[1/h; h > ε]`` over the clipped Gaussian gives 1.632, 1.627,
  1.217, 1.046, which the patch matches within its seed scatter (a test).
- φfp within 0.04 (+0.039, +0.024, +0.021, −0.009). Beyond H ≈ 4 the fit's
  ``1 − 1.40 exp(−0.66 H)`` approaches 1 faster than the physics: second-order perturbation of
  the pressure problem gives ``1 − φfp ≈ (3/2)/H²`` for isotropic roughness (the 1D value
  3/H² times ⟨kx²/k²⟩ = 1/2), which the table follows (1.51–1.50 at H = 7–10).
- φfs: the same at H = 3, **61 % and 37 % above the fit at H = 1 and 2**, and a tail
  ``φfs ≈ (3/2)/H²`` (perturbation of the sliding problem; the table gives 1.53–1.56 at
  H = 8–10) where the fit is exponentially small and zero from H = 7 (0.068 vs 0.049 at 5).
  Patir & Cheng's φfs and φfp are fits to flow simulations on their own generated surfaces
  (surface generation, autocorrelation form, contact and boundary treatment all differ from
  this patch's), and near contact φfs is dominated by the few nodes with the thinnest films,
  the most model-dependent part. Grid refinement raises the patch φfs further (below), so the
  difference is not a discretisation artefact of this patch. The solver gets these values;
  the Patir–Cheng fit stays available there.
- Asymptotes (thick film, a test): ``φf − 1 ≈ 1/H²``, ``φfs ≈ 1.5/H²``, ``1 − φfp ≈ 1.5/H²``.

Convergence (``validation/stress_factors.py``): the same surfaces (seeds 11, 12) sampled at
λ = 6 (the table), 12 and 24 cells. φf changes by ≤ 1.3 % and φfp by ≤ 0.4 %; φfs rises,
6 → 12 → 24: 1.872, 1.934, 1.959 (H = 1), 0.898, 0.965, 0.983 (H = 2), 0.260, 0.284, 0.290
(H = 3), 0.064, 0.065, 0.065 (H = 5) — second order where the film is open, slower where
contact lines cross the cells. Extrapolated, the shipped φfs is low by about 5 % (H = 1),
9 % (H = 2), 11 % (H = 3) and 1.5 % (H = 5), all in the direction away from Patir–Cheng at
H ≤ 2. A 192² patch (4 other seeds) agrees with the table within the seed scatter. λ = 6 on
96² keeps the table at ≈ 1.5 min (8 seeds × 96 values of H, one sparse LU per patch and H).

Liner deformation (``deformation_sensitivity``)
-----------------------------------------------
Deformation 0.15 µm with a 20 mm axial wavelength, σ = 0.894 µm, a roughness correlation length
of 10 µm (so the 96-cell patch is 160 µm long): level 0.168σ, slope 8.8e-5 σ per cell (a tilt of
8.4e-3σ over the patch; 1.6e-3σ over a 30 µm solver cell), curvature 4.6e-8 σ/cell². Changes of
the factors at H = 1, 2, 3, 5 (2 seeds, paired):

- physical: slope ≤ 8e-4 in any factor, curvature ≤ 1.2e-5;
- 100×: slope (tilt 0.84σ across the patch) ≤ 0.030 (φf at H = 1), ≤ 0.022 (φfs at H = 2),
  ≤ 0.009 (φfp); curvature ≤ 1.1e-3.

The response is not proportional to the amplitude (φfs at H = 1 for 1, 3, 10, 30, 100×:
+2e-3, +5e-3, +1.3e-2, +2.6e-2, −1.4e-2 on one seed): it is a rearrangement of the few
near-contact spots, not a trend, and even at 100× it stays below the seed scatter of the
table (0.03–0.06 at H ≤ 2). The level changes H itself (0.168σ moves φfs at H = 2 by −0.19),
which the solver's local H already carries. So the table is a function of H alone.
"""

from __future__ import annotations

import functools
import io
import os
import tempfile
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.linalg import splu

from aetool.errors import InputError

DATA_FILE = "stress_factors.npz"
NAMES = ("phi_f", "phi_fs", "phi_fp")


@dataclass(frozen=True)
class PatchParams:
    """Parameters of the rough-surface patch (lengths in grid cells, heights in σ)."""

    n: int = 96  # nodes per side (periodic N × N)
    corr_cells: float = 6.0  # λ, 1/e length of the Gaussian autocorrelation (cells)
    clip_sigma: float = 3.0  # heights clipped at ±clip_sigma
    eps_sigma: float = 0.01  # contact gap ε (σ)
    seeds: tuple[int, ...] = (11, 12, 13, 14, 15, 16, 17, 18)


PATCH = PatchParams()


# ------------------------------------------------------------------------------------------
# surface


def gaussian_surface(
    n: int, corr_cells: float, seed: int, clip_sigma: float = 3.0, upsample: int = 1
) -> NDArray:
    """Periodic isotropic Gaussian random height field with unit RMS (before clipping).

    Parameters
    ----------
    n : int
        Nodes per side of the patch (axis 0 is x, the sliding direction).
    corr_cells : float
        λ in cells of the n-grid: autocorrelation ``exp(−r²/λ²)``.
    seed : int
        Seed of the white noise (``numpy.random.default_rng``).
    clip_sigma : float
        Heights are clipped at ±clip_sigma (after scaling to unit RMS).
    upsample : int
        Sample the same band-limited surface on an (n·upsample)² grid (Fourier interpolation):
        the grid-convergence check at a fixed surface.

    Returns
    -------
    ndarray, shape (n·upsample, n·upsample)
        Heights in units of σ.
    """
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((n, n))
    kx = 2 * np.pi * np.fft.fftfreq(n)[:, None]
    ky = 2 * np.pi * np.fft.rfftfreq(n)[None, :]
    # the power spectrum of exp(-r²/λ²) is ∝ exp(-k²λ²/4); the filter is its square root. At
    # λ = 6 cells it is 5e-20 at the Nyquist wavenumber (λ = 4: 3e-9), so the field is
    # band-limited and zero-padding samples the same surface.
    spec = np.fft.rfft2(noise) * np.exp(-(kx**2 + ky**2) * corr_cells**2 / 8.0)
    m = n * upsample
    if upsample > 1:
        pad = np.zeros((m, m // 2 + 1), dtype=complex)
        half = n // 2
        pad[:half, : half + 1] = spec[:half, : half + 1]
        pad[m - half :, : half + 1] = spec[n - half :, : half + 1]
        spec = pad
    z = np.fft.irfft2(spec, s=(m, m))
    z -= z.mean()
    z /= z.std()
    return np.clip(z, -clip_sigma, clip_sigma)


# ------------------------------------------------------------------------------------------
# factors of one patch


def _segment_inverse_mean(a: NDArray, b: NDArray, eps: float) -> NDArray:
    """∫₀¹ dt/g over the part where g = a + t(b − a) > eps (0 where both ends are in contact)."""
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    d = hi - lo
    out = np.zeros_like(a)
    open_ = lo > eps
    part = (~open_) & (hi > eps)
    small = open_ & (d < 1e-9 * hi)
    big = open_ & ~small
    out[big] = np.log(hi[big] / lo[big]) / d[big]
    m = 0.5 * (hi[small] + lo[small])
    out[small] = 1.0 / m
    out[part] = np.log(hi[part] / eps) / d[part]
    return out


def _laplacian(kx: NDArray, ky: NDArray) -> sp.csc_matrix:
    """Periodic 5-point operator Σ_faces k (p_nb − p) on an (nx, ny) grid, node 0 removed."""
    nx, ny = kx.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, vals = [], [], []
    for k, nb in ((kx, np.roll(idx, -1, axis=0)), (ky, np.roll(idx, -1, axis=1))):
        p, q, kk = idx.ravel(), nb.ravel(), k.ravel()
        rows += [p, q, p, q]
        cols += [q, p, p, q]
        vals += [kk, kk, -kk, -kk]
    L = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    ).tocsc()
    # the operator is singular (constant pressure); the equations sum to zero, so pinning
    # p = 0 at node 0 and dropping its equation leaves a regular system
    return L[1:, 1:]


def patch_factors(
    H: float, roughness: NDArray, eps: float = PATCH.eps_sigma, deformation: NDArray | None = None
) -> tuple[float, float, float]:
    """φf, φfs, φfp of one patch at nominal separation H (−).

    Parameters
    ----------
    H : float
        Nominal film ratio h/σ (> 0).
    roughness : ndarray, shape (nx, ny)
        Composite roughness heights δ in σ, periodic; axis 0 is the sliding direction x.
    eps : float
        Contact gap ε (σ).
    deformation : ndarray, optional
        Liner deformation Δ in σ added to the gap (positive opens it), periodic, same shape.

    Returns
    -------
    (phi_f, phi_fs, phi_fp) : tuple of float
        Without the σ-ratio factor; sign convention in the module docstring.
    """
    roughness = np.asarray(roughness, dtype=float)
    if not (np.isfinite(H) and H > 0):
        raise InputError(f"patch_factors: H must be a finite positive film ratio, got {H!r}")
    if roughness.ndim != 2 or min(roughness.shape) < 2 or not np.all(np.isfinite(roughness)):
        raise InputError(
            f"patch_factors: roughness must be a finite 2D array of at least 2 × 2 nodes, "
            f"got shape {roughness.shape}"
        )
    if deformation is not None and np.shape(deformation) != roughness.shape:
        raise InputError(
            f"patch_factors: deformation shape {np.shape(deformation)} differs from the "
            f"roughness shape {roughness.shape}"
        )
    h_raw = H - roughness if deformation is None else H + deformation - roughness
    h = np.maximum(h_raw, eps)
    hn_x = np.roll(h, -1, axis=0)
    hn_y = np.roll(h, -1, axis=1)

    phi_f = H * float(np.mean(_segment_inverse_mean(h_raw, np.roll(h_raw, -1, axis=0), eps)))

    kx = 2 * h**2 * hn_x**2 / (h + hn_x)  # 1/∫h⁻³ over a linear segment
    ky = 2 * h**2 * hn_y**2 / (h + hn_y)
    hc = 2 * h * hn_x / (h + hn_x)  # Couette gap ∫h⁻²/∫h⁻³ of the segment (harmonic mean)
    wet = (h_raw > eps) | (np.roll(h_raw, -1, axis=0) > eps)
    w = np.where(wet, 0.5 * hc, 0.0)  # a b/(a + b) of eqs. 17–18

    # symmetric structure: minimum degree on A + Aᵀ is about twice as fast as COLAMD here
    lu = splu(_laplacian(kx, ky), permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    # (1) mean gradient G = 1 (Δx = 1): L p̃ = −G (kx⁺ − kx⁻)
    # (2) sliding, μ = U = 1: flux −k ∇p/12 + hc/2 → L p = 6 (hc⁺ − hc⁻)
    rhs = np.column_stack(
        [
            -(kx - np.roll(kx, 1, axis=0)).ravel()[1:],
            6.0 * (hc - np.roll(hc, 1, axis=0)).ravel()[1:],
        ]
    )
    sol = lu.solve(rhs)
    out = []
    for c in range(2):
        p = np.concatenate([[0.0], sol[:, c]]).reshape(h.shape)
        out.append(np.roll(p, -1, axis=0) - p)
    dpdx_pressure = out[0] + 1.0
    dpdx_sliding = out[1]
    phi_fp = float(np.mean(w * dpdx_pressure)) / (0.5 * H)
    phi_fs = float(np.mean(w * dpdx_sliding)) * H
    return phi_f, phi_fs, phi_fp


def mean_patch_factors(
    H: float, params: PatchParams = PATCH, deformation: NDArray | None = None
) -> tuple[NDArray, NDArray]:
    """Seed-averaged (φf, φfs, φfp) at one film ratio and their standard error over the seeds.

    Parameters
    ----------
    H : float
        Nominal film ratio h/σ [−], > 0.
    params : PatchParams
        Patch size, correlation length [cells], clipping and contact gap [σ], and the seeds.
    deformation : ndarray, shape (n, n), optional
        Liner deformation Δ [σ] added to every patch's gap.

    Returns
    -------
    mean : ndarray, shape (3,)
        (φf, φfs, φfp) [−] averaged over the seeds, φfs without Vr.
    sem : ndarray, shape (3,)
        Their standard error over the seeds [−].
    """
    vals = np.array(
        [
            patch_factors(
                H,
                gaussian_surface(params.n, params.corr_cells, s, params.clip_sigma),
                params.eps_sigma,
                deformation,
            )
            for s in params.seeds
        ]
    )
    return vals.mean(axis=0), vals.std(axis=0, ddof=1) / np.sqrt(len(params.seeds))


def compute_table(
    H0: float = 0.5, dH: float = 0.1, n_H: int = 96, params: PatchParams = PATCH, progress=None
) -> dict:
    """Compute the local stress-factor table on ``H = H0 + j·dH``, j < n_H.

    The same surfaces (seeds) are used at every H, so the table is smooth in H; ``per_seed``
    keeps each seed's values (shape (n_H, n_seeds, 3)) for the seed-to-seed scatter.

    Parameters
    ----------
    H0 : float
        First film ratio of the grid [−].
    dH : float
        Film-ratio step [−].
    n_H : int
        Number of grid points.
    params : PatchParams
        The rough-surface patch and its seeds.
    progress : callable, optional
        Called as ``progress(done, n_H)`` after each film ratio.

    Returns
    -------
    dict
        The arrays stored in the npz: ``H0``, ``dH``, ``table`` (n_H, 3) and ``table_sem``
        (seed mean and standard error of φf, φfs, φfp [−]), ``per_seed``, ``names``, the
        patch parameters and the aetool/numpy/scipy versions.
    """
    import scipy

    from aetool import __version__

    H = H0 + dH * np.arange(n_H)
    surfaces = [
        gaussian_surface(params.n, params.corr_cells, s, params.clip_sigma) for s in params.seeds
    ]
    per_seed = np.empty((n_H, len(surfaces), 3))
    for j, Hj in enumerate(H):
        for k, z in enumerate(surfaces):
            per_seed[j, k] = patch_factors(float(Hj), z, params.eps_sigma)
        if progress is not None:
            progress(j + 1, n_H)
    p = asdict(params)
    return {
        "H0": np.float64(H0),
        "dH": np.float64(dH),
        "table": per_seed.mean(axis=1),
        "table_sem": per_seed.std(axis=1, ddof=1) / np.sqrt(per_seed.shape[1]),
        "per_seed": per_seed,
        "names": np.array(NAMES),
        "n": np.int64(p["n"]),
        "corr_cells": np.float64(p["corr_cells"]),
        "clip_sigma": np.float64(p["clip_sigma"]),
        "eps_sigma": np.float64(p["eps_sigma"]),
        "seeds": np.array(p["seeds"], dtype=np.int64),
        "aetool_version": np.array(__version__),
        "numpy_version": np.array(np.__version__),
        "scipy_version": np.array(scipy.__version__),
    }


def save_table(data: dict, path: str | os.PathLike) -> Path:
    """Write the table atomically (temp file in the same folder, then ``os.replace``).

    Parameters
    ----------
    data : dict
        Arrays as :func:`compute_table` returns them.
    path : str or os.PathLike
        Destination ``.npz`` file; its folder is created if missing.

    Returns
    -------
    Path
        The written file (mode 0644, compressed npz).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getvalue())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; package data must be readable
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def data_path() -> Path:
    """Path of the shipped table (``aetool/lubrication/data/stress_factors.npz``).

    Returns
    -------
    Path
        Location inside the installed package (it may not exist in a broken install).
    """
    return Path(str(resources.files("aetool.lubrication").joinpath("data", DATA_FILE)))


@functools.lru_cache(maxsize=1)
def _load() -> dict:
    path = data_path()
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise InputError(
            f"{path}: stress-factor table missing (run validation/make_stress_factor_table.py)"
        ) from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable stress-factor table ({exc})") from None
    tab = data.get("table")
    if tab is None or tab.ndim != 2 or tab.shape[1] != 3 or not np.all(np.isfinite(tab)):
        raise InputError(f"{path}: key 'table' must be a finite (n, 3) array")
    for arr in data.values():
        arr.setflags(write=False)
    return data


def stress_factor_table() -> tuple[float, float, NDArray]:
    """The shipped table of locally computed stress factors.

    Returns
    -------
    H0, dH : float
        First film ratio and step of the uniform grid ``H = H0 + j·dH`` (−).
    table : ndarray, shape (n_H, 3), read-only
        ``table[j] = (φf, φfs, φfp)`` at ``H0 + j·dH`` (−), φfs without the σ-ratio factor Vr
        (applied by the solver, as for the Patir–Cheng φfs); sign convention in the module
        docstring. Interpolate linearly; beyond the ends use the end values.
    """
    d = _load()
    return float(d["H0"]), float(d["dH"]), d["table"]


def table_metadata() -> dict:
    """Patch parameters, seeds, ε, grid and the versions stored with the shipped table.

    Returns
    -------
    dict
        ``n`` (patch nodes per side), ``corr_cells`` [cells], ``clip_sigma`` and
        ``eps_sigma`` [σ], ``seeds``, the aetool/numpy/scipy versions, and the grid ``H0``,
        ``dH`` [−] and ``n_H``.
    """
    d = _load()
    return {
        "n": int(d["n"]),
        "corr_cells": float(d["corr_cells"]),
        "clip_sigma": float(d["clip_sigma"]),
        "eps_sigma": float(d["eps_sigma"]),
        "seeds": tuple(int(s) for s in d["seeds"]),
        "aetool_version": str(d["aetool_version"]),
        "numpy_version": str(d["numpy_version"]),
        "scipy_version": str(d["scipy_version"]),
        "H0": float(d["H0"]),
        "dH": float(d["dH"]),
        "n_H": int(d["table"].shape[0]),
    }


def stress_factors(H: ArrayLike) -> dict[str, NDArray]:
    """Local φf, φfs, φfp at given film ratios, from the shipped table.

    Parameters
    ----------
    H : array_like
        Film ratio h/σ [−].

    Returns
    -------
    dict of str to ndarray
        ``phi_f``, ``phi_fs``, ``phi_fp`` [−] (φfs without Vr), shape of ``H``; linear in
        the table, end values beyond it.
    """
    H0, dH, tab = stress_factor_table()
    grid = H0 + dH * np.arange(tab.shape[0])
    h = np.asarray(H, dtype=float)
    return {name: np.interp(h, grid, tab[:, j]) for j, name in enumerate(NAMES)}


# ------------------------------------------------------------------------------------------
# liner deformation over the patch

SIGMA_COMPOSITE_M = float(np.hypot(0.8e-6, 0.4e-6))  # σ = √(σ1² + σ2²), paper's roughness


def deformation_sensitivity(
    H: float,
    amplitude_m: float = 0.15e-6,
    wavelength_m: float = 20e-3,
    sigma_m: float = SIGMA_COMPOSITE_M,
    correlation_length_m: float = 10e-6,
    scale: float = 1.0,
    params: PatchParams = PATCH,
    n_seeds: int = 2,
) -> dict[str, dict[str, float]]:
    """Change of (φf, φfs, φfp) when a liner deformation is superposed on the patch.

    The deformation ``Δ = A cos(2π z/Λ)`` (scaled by ``scale``) is taken at its worst points:
    level ``A/σ``, slope ``A(2π/Λ)`` and curvature ``A(2π/Λ)²``, converted to patch cells
    with the roughness correlation length (``correlation_length_m`` is λ, ``corr_cells`` cells).
    A periodic patch holds a tilt or a curvature only as its longest wave, so the superposed
    field is ``Δ(x) = s/k sin(k(x − L/2)) − c/k² cos(k(x − L/2))`` with k = 2π/L (L the patch
    length): exactly the prescribed slope s and curvature c at the patch centre, and the same
    magnitudes (of both signs) elsewhere. The level is not superposed: it only shifts the
    local H (``h = H + Δ − δ``), which the solver's local H already holds; its entry is the
    table's ``φ(H + A/σ) − φ(H)``, for scale.

    Parameters
    ----------
    H : float
        Film ratio h/σ (−).
    amplitude_m : float
        Deformation amplitude A [m] (paper: ≈ 0.15 µm).
    wavelength_m : float
        Axial wavelength Λ of the deformation [m] (tens of mm).
    sigma_m : float
        Composite RMS roughness σ (m).
    correlation_length_m : float
        Physical roughness correlation length λ (m), 1/e length (a honed liner: ≈ 5–20 µm).
    scale : float
        Multiplies A (1 = physical, 100 = the stress test).
    params : PatchParams
        The rough-surface patch.
    n_seeds : int
        How many of its seeds are used (paired differences: little scatter).

    Returns
    -------
    dict
        ``{"inputs": {...}, "slope": {...}, "curvature": {...}, "slope+curvature": {...},
        "level": {...}}``, each case with the absolute changes ``d_phi_f``, ``d_phi_fs``,
        ``d_phi_fp`` (−); ``inputs`` has ``level_sigma``, ``slope_sigma_per_cell``,
        ``curvature_sigma_per_cell2``, ``tilt_sigma`` (slope × patch length) and
        ``patch_length_m``.
    """
    if not (H > 0 and sigma_m > 0 and wavelength_m > 0 and correlation_length_m > 0):
        raise InputError(
            "deformation_sensitivity: H, sigma_m, wavelength_m and correlation_length_m must be > 0"
        )
    A = scale * amplitude_m / sigma_m  # σ
    cell_m = correlation_length_m / params.corr_cells
    kw = 2 * np.pi / wavelength_m * cell_m  # rad per cell
    slope, curv = A * kw, A * kw**2
    n = params.n
    k = 2 * np.pi / n
    x = np.arange(n)[:, None] - n / 2
    fields = {
        "slope": np.broadcast_to(slope / k * np.sin(k * x), (n, n)),
        "curvature": np.broadcast_to(-curv / k**2 * np.cos(k * x), (n, n)),
    }
    fields["slope+curvature"] = fields["slope"] + fields["curvature"]
    seeds = params.seeds[:n_seeds]
    surfaces = [gaussian_surface(n, params.corr_cells, s, params.clip_sigma) for s in seeds]
    base = np.mean([patch_factors(H, z, params.eps_sigma) for z in surfaces], axis=0)
    out: dict[str, dict[str, float]] = {
        "inputs": {
            "H": float(H),
            "scale": float(scale),
            "level_sigma": float(A),
            "slope_sigma_per_cell": float(slope),
            "curvature_sigma_per_cell2": float(curv),
            "tilt_sigma": float(slope * n),
            "patch_length_m": float(n * cell_m),
        }
    }
    for name, d in fields.items():
        v = np.mean(
            [patch_factors(H, z, params.eps_sigma, np.ascontiguousarray(d)) for z in surfaces],
            axis=0,
        )
        out[name] = dict(zip(("d_phi_f", "d_phi_fs", "d_phi_fp"), (v - base).tolist()))
    lv = stress_factors([H, H + A])
    out["level"] = {f"d_{nm}": float(lv[nm][1] - lv[nm][0]) for nm in NAMES}
    return out
