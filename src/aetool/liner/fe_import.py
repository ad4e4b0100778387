"""FE results of a cylinder liner into the solver's deformation field (paper, Section 2.2).

The pipeline of the paper's Fig. 6, per time step:

1. keep the inner-surface nodes (those within a tolerance of the smallest radius about the axis);
2. fit a cylinder (axis direction, axis point, radius) to their *deformed* positions by least
   squares and take each node's radial distance from it: this removes the rigid-body translation
   (≈ 0.1 mm in the paper, three orders above the µm-level distortion) and tilt of the liner;
3. unwrap each node to (z below the liner top, φ from the thrust side) using its undeformed
   position, remove the static part (time mean per node, or a reference step) and interpolate
   onto a regular (z, φ) grid, periodic in φ.

A best-fit cylinder absorbs only circumferential order 1 (translation, and tilt: order 1 linear
in z) and the radius; orders ≥ 2 are orthogonal to it and pass through untouched. The fitted
radius change is added back by default (``keep_breathing``), so that only rigid-body motion is
taken out, as :class:`~aetool.liner.field.DeformationField` promises.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CloughTocher2DInterpolator, NearestNDInterpolator
from scipy.optimize import least_squares

from aetool.errors import InputError
from aetool.liner.fe_readers import NodeSeries, read_node_series
from aetool.liner.field import DeformationField


def _unit(v: ArrayLike, what: str) -> NDArray:
    a = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(a)
    if not np.isfinite(n) or n == 0:
        raise InputError(f"{what} must be a non-zero 3-vector, got {tuple(a)}")
    return a / n


def _frame(axis: NDArray, ref: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors perpendicular to ``axis``, the first along ``ref`` projected."""
    e1 = ref - (ref @ axis) * axis
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


class _Cylinder:
    """Least-squares cylinder about a reference axis: parameters (tx, ty, ax, ay, dR), small.

    Axis point ``p = p0 + tx e1 + ty e2``, direction ``d ∝ d0 + ax e1 + ay e2``, radius
    ``R0 + dR``; working in offsets from a close reference keeps every parameter near zero, so
    the finite-difference Jacobian and the tolerances act on the µm scale that matters.
    """

    def __init__(self, p0: NDArray, d0: NDArray, e1: NDArray, R0: float) -> None:
        self.p0, self.d0, self.R0 = p0, d0, R0
        self.e1, self.e2 = _frame(d0, e1)
        self.basis = np.stack([self.e1, self.e2, self.d0])  # rows: e1, e2, d0

    def local(self, pts: NDArray) -> NDArray:
        return (pts - self.p0) @ self.basis.T

    @staticmethod
    def residual(q: NDArray, loc: NDArray, R0: float) -> NDArray:
        d = np.array([q[2], q[3], 1.0])
        d /= np.linalg.norm(d)
        w = loc - np.array([q[0], q[1], 0.0])
        return np.linalg.norm(np.cross(w, d), axis=1) - (R0 + q[4])

    def fit(self, pts: NDArray, q0: NDArray | None = None) -> tuple[NDArray, NDArray]:
        loc = self.local(pts)
        sol = least_squares(
            self.residual,
            np.zeros(5) if q0 is None else q0,
            args=(loc, self.R0),
            method="lm",
            x_scale=np.array([1e-4, 1e-4, 1e-3, 1e-3, 1e-4]),
            ftol=1e-15,
            xtol=1e-15,
            gtol=1e-15,
        )
        return sol.x, sol.fun

    def absolute(self, q: NDArray) -> tuple[NDArray, NDArray, float]:
        """(axis point, unit axis direction, radius) of a parameter vector."""
        d = self.d0 + q[2] * self.e1 + q[3] * self.e2
        return self.p0 + q[0] * self.e1 + q[1] * self.e2, d / np.linalg.norm(d), self.R0 + q[4]


def _axis_of_undeformed(
    series: NodeSeries, axis: NDArray, thrust: NDArray, tol_m: float, max_rms_frac: float
) -> tuple[_Cylinder, NDArray]:
    """Fit the undeformed inner surface; returns the reference cylinder and the inner-node mask."""
    xyz = series.xyz_m
    e1, e2 = _frame(axis, thrust)
    c = xyz.mean(axis=0)
    rad = np.hypot((xyz - c) @ e1, (xyz - c) @ e2)
    cyl = _Cylinder(c, axis, e1, float(rad.min()))
    inner = rad <= rad.min() + tol_m
    for _ in range(3):  # refit, reselect: the centroid need not lie on the axis
        if inner.sum() < 12:
            raise InputError(
                f"{series.source}: only {inner.sum()} nodes near the smallest radius "
                f"{rad.min() * 1e3:.3f} mm (inner_tol_m = {tol_m:g}); is axis_hint the liner axis?"
            )
        R_guess = float(np.median(rad[inner]))
        cyl = _Cylinder(cyl.p0, cyl.d0, e1, R_guess)
        q, _ = cyl.fit(xyz[inner])
        p, d, R = cyl.absolute(q)
        cyl = _Cylinder(p, d, e1, R)
        loc = cyl.local(xyz)
        rad = np.hypot(loc[:, 0], loc[:, 1])
        inner_new = rad <= rad.min() + tol_m
        if np.array_equal(inner_new, inner):
            break
        inner = inner_new
    # the inner nodes must go all the way round: a symmetric part model, or a bore so far from
    # round that only a strip lies near the smallest radius, cannot give a periodic field
    loc = cyl.local(xyz[inner])
    phi = np.sort(np.mod(np.arctan2(loc[:, 1], loc[:, 0]), 2 * np.pi))
    gaps = np.diff(np.append(phi, phi[0] + 2 * np.pi))
    k = int(np.argmax(gaps))
    typical = np.median(gaps[gaps > 1e-9])
    if gaps[k] > np.radians(60.0) or gaps[k] > max(np.radians(15.0), 3 * typical):
        raise InputError(
            f"{series.source}: the inner-surface nodes leave {np.degrees(gaps[k]):.0f}° of the "
            f"circumference uncovered (from {np.degrees(phi[k]):.0f}°); a full 360° liner is "
            f"needed, not a part model (or check inner_tol_m and axis_hint)"
        )
    rms = float(np.sqrt(np.mean(cyl.residual(np.zeros(5), loc, cyl.R0) ** 2)))
    if rms > max_rms_frac * cyl.R0:
        raise InputError(
            f"{series.source}: the inner nodes are not on a cylinder: fit residual RMS "
            f"{rms * 1e3:.3g} mm = {100 * rms / cyl.R0:.2g} % of the radius {cyl.R0 * 1e3:.4g} mm "
            f"(limit {100 * max_rms_frac:g} %)"
        )
    return cyl, inner


def _crank_angles(
    series: NodeSeries, rpm: float | None, crank_deg_start: float
) -> tuple[NDArray, NDArray]:
    """Crank angle (0–720°) of the steps used, and their indices: the last full cycle, if more
    than one is given (FE transients settle from their start), in increasing crank angle."""
    if series.crank_deg is not None:
        th = np.asarray(series.crank_deg, dtype=float)
    elif series.t_s is None:  # NodeSeries checks that one axis is given
        raise InputError(f"{series.source}: the steps carry neither times nor crank angles")
    else:
        if rpm is None or not np.isfinite(rpm) or rpm <= 0:
            raise InputError(
                f"{series.source}: the steps carry times, so rpm (> 0) is needed for crank angles"
            )
        th = crank_deg_start + 6.0 * rpm * (series.t_s - series.t_s[0])  # 360°·rpm/60 per s
    steps = np.arange(th.size)
    if th.size < 2:
        raise InputError(f"{series.source}: a deformation field needs at least two time steps")
    dth = np.diff(th)
    med = float(np.median(dth))
    span = th[-1] - th[0]
    if span >= 720.0 - 1e-6 * med:
        keep = th > th[-1] - 720.0 + 1e-6 * med
        th, steps = th[keep], steps[keep]
        dth = np.diff(th)
    gaps = np.flatnonzero(dth > 1.5 * med)
    if gaps.size:
        k = int(steps[gaps[0]])
        raise InputError(
            f"{series.source}: time steps missing between step {k + 1} and {k + 2} "
            f"({th[gaps[0]]:.4g}° to {th[gaps[0] + 1]:.4g}°, the step is {med:.4g}°)"
        )
    wrap = 720.0 - (th[-1] - th[0])
    if wrap > 1.5 * med:
        raise InputError(
            f"{series.source}: the steps cover {th[0]:.4g}–{th[-1]:.4g}° only; a full 720° "
            f"cycle is needed (the field is periodic in crank angle)"
        )
    th = np.mod(th, 720.0)
    order = np.argsort(th, kind="stable")
    return th[order], steps[order]


def _grid_interpolate(
    z: NDArray, phi: NDArray, R: float, values: NDArray, z_grid: NDArray, phi_grid: NDArray
) -> NDArray:
    """Scattered (z, φ) node values (n, nt) onto a (nz, nphi) grid, periodic in φ: (nt, nz, nphi).

    Piecewise cubic (Clough–Tocher) on the surface in arc length, with the nodes of the first
    and last 45° copied one turn on, so that the triangulation wraps around; cubic rather than
    linear because linear interpolation at 48 nodes per turn flattens order 4 by ≈ 2 %.
    """
    lo, hi = phi < np.pi / 4, phi > 2 * np.pi - np.pi / 4
    s = np.concatenate([R * (phi[hi] - 2 * np.pi), R * phi, R * (phi[lo] + 2 * np.pi)])
    pts = np.column_stack([np.concatenate([z[hi], z, z[lo]]), s])
    vals = np.concatenate([values[hi], values, values[lo]])
    zz, pp = np.meshgrid(z_grid, R * phi_grid, indexing="ij")
    q = np.column_stack([zz.ravel(), pp.ravel()])
    # a tight gradient tolerance keeps the interpolation linear in the values (to ~1e-16), so
    # that removing the static part before or after it gives the same field
    out = CloughTocher2DInterpolator(pts, vals, tol=1e-12, maxiter=1000)(q)
    miss = ~np.all(np.isfinite(out), axis=1)
    if miss.any():  # grid points a hair outside the nodes' hull (rounded top/bottom rows)
        out[miss] = NearestNDInterpolator(pts, vals)(q[miss])
    return out.reshape(z_grid.size, phi_grid.size, -1).transpose(2, 0, 1)


def deformation_from_nodes(
    series: NodeSeries,
    *,
    rpm: float | None = None,
    crank_deg_start: float = 0.0,
    thrust_dir: ArrayLike = (1.0, 0.0, 0.0),
    axis_hint: ArrayLike = (0.0, 0.0, 1.0),
    liner_top_z_m: float | None = None,
    grid_z: int | ArrayLike = 64,
    grid_phi: int = 64,
    static: Literal["mean"] | int = "mean",
    inner_tol_m: float = 0.5e-3,
    max_fit_rms_frac: float = 0.01,
    keep_breathing: bool = True,
) -> DeformationField:
    """The deformation field of a node time series (see :func:`load_fe_deformation`).

    Parameters
    ----------
    series : NodeSeries
        Node positions [m] and displacements [m] per step, as the readers return them.
    rpm : float, optional
        Engine speed [rev/min] that turns step times into crank angles.
    crank_deg_start : float
        Crank angle of the first time step [°].
    thrust_dir : array_like, 3-vector
        Direction of the thrust side in the file's coordinates (φ = 0 there).
    axis_hint : array_like, 3-vector
        Approximate liner axis, toward the liner top.
    liner_top_z_m : float, optional
        Coordinate of the liner's top face along the axis [m]; default the topmost inner node.
    grid_z : int or array_like
        Number of axial grid points, or the positions [m below the top] themselves.
    grid_phi : int
        Number of circumferential grid points over [0, 2π).
    static : "mean" or int
        The static part removed: the time mean per node, or the given step (0-based).
    inner_tol_m : float
        Nodes within this distance [m] of the smallest radius are the inner surface.
    max_fit_rms_frac : float
        Largest accepted cylinder-fit residual RMS, as a fraction of the radius [−].
    keep_breathing : bool
        Keep the fitted uniform radius change (order 0) in the field.

    Returns
    -------
    DeformationField
        Radial deformation [m] on (crank_deg, z_m, phi_rad), rigid motion and static part
        removed (see :func:`load_fe_deformation`).
    """
    src = series.source
    axis = _unit(axis_hint, f"{src}: axis_hint")
    thrust = _unit(thrust_dir, f"{src}: thrust_dir")
    if abs(thrust @ axis) > 0.99:
        raise InputError(
            f"{src}: thrust_dir {tuple(np.ravel(thrust_dir).tolist())} is along the liner axis"
        )
    crank, steps = _crank_angles(series, rpm, crank_deg_start)
    cyl0, inner = _axis_of_undeformed(series, axis, thrust, inner_tol_m, max_fit_rms_frac)
    if cyl0.d0 @ axis < 0:  # keep the fitted axis pointing like the hint (toward the top)
        cyl0 = _Cylinder(cyl0.p0, -cyl0.d0, thrust, cyl0.R0)
    X = series.xyz_m[inner]
    loc0 = cyl0.local(X)
    phi = np.mod(np.arctan2(loc0[:, 1], loc0[:, 0]), 2 * np.pi)
    # depth below the top along the hint axis (the fitted one differs by a mesh-level tilt)
    top = float(np.max(X @ axis)) if liner_top_z_m is None else float(liner_top_z_m)
    z = top - X @ axis

    # per step: best-fit cylinder of the deformed inner surface, radial residual of each node
    e = np.empty((inner.sum(), steps.size))
    fit = np.empty((steps.size, 5))
    rms = np.empty(steps.size)
    q = np.zeros(5)
    for j, k in enumerate(steps):
        q, res = cyl0.fit(X + series.u_m[k][inner], q)  # warm start: motion is smooth in time
        fit[j], rms[j] = q, np.sqrt(np.mean(res**2))
        e[:, j] = res + (q[4] if keep_breathing else 0.0)
    worst = int(np.argmax(rms))
    if rms[worst] > max_fit_rms_frac * cyl0.R0:
        raise InputError(
            f"{src}: step {steps[worst] + 1} is not a cylinder: fit residual RMS "
            f"{rms[worst] * 1e3:.3g} mm = {100 * rms[worst] / cyl0.R0:.2g} % of the radius "
            f"(limit {100 * max_fit_rms_frac:g} %)"
        )
    if static == "mean":
        e -= e.mean(axis=1, keepdims=True)
    elif isinstance(static, (int, np.integer)) and not isinstance(static, bool):
        if not 0 <= static < series.u_m.shape[0]:
            raise InputError(
                f"{src}: static reference step {static} is outside 0…{series.u_m.shape[0] - 1}"
            )
        q_ref, res_ref = cyl0.fit(X + series.u_m[static][inner], q)
        e -= (res_ref + (q_ref[4] if keep_breathing else 0.0))[:, None]
    else:
        raise InputError(f"{src}: static must be 'mean' or a step index, got {static!r}")

    if np.ndim(grid_z) == 0:
        nz = int(grid_z)  # type: ignore[arg-type]
        if nz < 2:
            raise InputError(f"{src}: grid_z needs at least 2 points, got {nz}")
        z_grid = np.linspace(z.min(), z.max(), nz)
    else:
        z_grid = np.asarray(grid_z, dtype=float)
        lo, hi = z.min() - 1e-9, z.max() + 1e-9
        if z_grid.ndim != 1 or z_grid.min() < lo or z_grid.max() > hi:
            raise InputError(
                f"{src}: grid_z must lie within the nodes' {z.min() * 1e3:.2f}–"
                f"{z.max() * 1e3:.2f} mm below the top"
            )
    if int(grid_phi) < 8:
        raise InputError(f"{src}: grid_phi needs at least 8 points, got {grid_phi}")
    phi_grid = 2 * np.pi * np.arange(int(grid_phi)) / int(grid_phi)
    radial = _grid_interpolate(z, phi, cyl0.R0, e, z_grid, phi_grid)

    # rigid motion taken out, in the reference frame: translation at the axis point, tilt
    info = {
        "radius_m": float(cyl0.R0),
        "inner_nodes": int(inner.sum()),
        "nodes": int(inner.size),
        "steps_used": int(steps.size),
        "fit_rms_max_m": float(rms.max()),
        "translation_max_m": float(np.max(np.hypot(fit[:, 0], fit[:, 1]))),
        "tilt_max_rad": float(np.max(np.hypot(fit[:, 2], fit[:, 3]))),
        "radius_change_max_m": float(np.max(np.abs(fit[:, 4]))),
        "static": str(static),
        "keep_breathing": bool(keep_breathing),
    }
    res_u = series.info.get("u_resolution_m")
    if res_u is not None:
        info["u_resolution_m"] = float(res_u)
        dyn = float(np.sqrt(np.mean(radial**2)))
        if res_u > 0.01 * dyn:
            print(
                f"aetool: warning: {src}: displacements are printed to {res_u:.2g} m, "
                f"{100 * res_u / max(dyn, 1e-300):.2g} % of the RMS deformation {dyn:.2g} m; "
                f"export more digits",
                file=sys.stderr,
            )
    return DeformationField(crank, z_grid, phi_grid, radial, source=f"fe:{src}", info=info)


def load_fe_deformation(
    path: str | Path,
    *,
    format: str | None = None,
    rpm: float | None = None,
    crank_deg_start: float = 0.0,
    thrust_dir: ArrayLike = (1.0, 0.0, 0.0),
    axis_hint: ArrayLike = (0.0, 0.0, 1.0),
    liner_top_z_m: float | None = None,
    grid_z: int | ArrayLike = 64,
    grid_phi: int = 64,
    static: Literal["mean"] | int = "mean",
    time_file: str | Path | None = None,
    field: str | None = None,
    length_unit: str = "m",
    inner_tol_m: float = 0.5e-3,
    max_fit_rms_frac: float = 0.01,
    keep_breathing: bool = True,
) -> DeformationField:
    """Read an FE result of the liner and turn it into the solver's deformation field.

    Parameters
    ----------
    path : str or Path
        ANSYS text exports (folder or glob of step files + time list), an ``.xdmf``/``.pvd``
        file or folder/glob of ``.vtu``/``.vtk`` files, a plain ``.csv`` or ``.h5`` file
        (``acquisition_formats/fe_deformation.md``).
    format : {"ansys", "meshio", "csv", "hdf5"}, optional
        Default: from the path.
    rpm : float, optional
        Engine speed (rev/min), to turn step times into crank angle; not needed when the file
        gives crank angles.
    crank_deg_start : float
        Crank angle of the first time step (°).
    thrust_dir : 3-vector
        Direction of the thrust side in the file's coordinates; φ = 0 there and increases
        right-handed about ``axis_hint``.
    axis_hint : 3-vector
        Approximate liner axis, pointing toward the liner top (the fit refines it).
    liner_top_z_m : float, optional
        Coordinate of the liner's top face along ``axis_hint`` (m); default the topmost inner
        node. z of the field is measured downward from it.
    grid_z : int or array
        Number of axial grid points spanning the inner nodes, or the axial positions (m below
        the top) themselves.
    grid_phi : int
        Number of circumferential grid points over [0, 2π).
    static : "mean" or int
        What is static: the time mean at each node over the cycle used, or the given step
        (0-based index into the file's steps).
    time_file : str or Path, optional
        Time list of an ANSYS (or VTK folder) export; default found beside the step files.
    field : str, optional
        Displacement point field of a VTK/XDMF file (default: found by name).
    length_unit : str
        Length unit of VTK/XDMF files (``"m"``, ``"mm"``, ...); the other layouts state theirs.
    inner_tol_m : float
        Nodes within this distance (m) of the smallest radius are the inner surface.
    max_fit_rms_frac : float
        Largest accepted cylinder-fit residual RMS as a fraction of the radius.
    keep_breathing : bool
        Keep the fitted uniform radius change (order 0, not a rigid motion) in the field;
        False subtracts the whole fitted cylinder as the paper does.

    Returns
    -------
    DeformationField
        Radial deformation (m, positive away from the ring) on (crank_deg, z_m, phi_rad), rigid
        motion and static part removed; ``info`` holds the radius, the largest translation,
        tilt and fit residual, and the displacement print resolution of a text export.

    Raises
    ------
    InputError
        One line naming the file and what is wrong (missing steps, node mismatch between steps,
        not a cylinder, missing or non-numeric columns, empty file, NaN values).
    """
    series = read_node_series(
        path, format=format, time_file=time_file, field=field, length_unit=length_unit
    )
    return deformation_from_nodes(
        series,
        rpm=rpm,
        crank_deg_start=crank_deg_start,
        thrust_dir=thrust_dir,
        axis_hint=axis_hint,
        liner_top_z_m=liner_top_z_m,
        grid_z=grid_z,
        grid_phi=grid_phi,
        static=static,
        inner_tol_m=inner_tol_m,
        max_fit_rms_frac=max_fit_rms_frac,
        keep_breathing=keep_breathing,
    )
