"""RUN.h5: simulation results, self-describing, written atomically.

Layout (``docs/files.md``, "RUN.h5"; extra datasets and attributes are additions)::

    /                       attrs: format="aetool-run", format_version, aetool_version, created,
                                   case_name, case_toml (the full case text), models
    /<model>/crank_deg      (n,) °
    /<model>/hmin_m, F_viscous_N, F_asperity_N, F_total_N, W_hydro_N, W_asperity_N, …  (n,)
    /<model>/converged      (n,) bool    /<model>/status (n,) int8 (0 ok, 1 pressure solve,
                                         2 force balance, 3 h_min bounds)
    /<model>/fields/x_m (N,), crank_deg (m,), p_Pa, h_m, fill, p_asperity_Pa (m, strips, N)
    /<model>/liner/crank_deg, radial_m   (improved models) the liner deformation at the
                                   anti-thrust side, ring at mid-stroke; attrs z_m, phi_rad,
                                   fs_hz, settings (modes, scale, impacts)
    /<model>                attrs: settings (JSON), every setting as its own attribute,
                                   seconds, sign_convention, case_toml, summary (JSON)

``F_viscous_N`` is the viscous friction the liner sees (``F_viscous_liner_N``) and
``F_total_N = F_viscous_liner_N + F_asperity_N``, for every model; ``F_viscous_ring_N`` is the
shear on the ring face and ``F_pressure_axial_N`` the axial pressure force on its barrel face.

Each dataset carries ``unit`` and ``description`` attributes.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from aetool._version import __version__
from aetool.errors import InputError

if TYPE_CHECKING:
    from aetool.lubrication.result import SimulationResult

FORMAT = "aetool-run"
FORMAT_VERSION = 1
SIGN_CONVENTION = (
    "axial forces on the ring, positive toward the crankshaft (increasing piston displacement); "
    "friction opposes sliding; friction_power_W = -F_total_N * piston_velocity_m_s >= 0"
)


def check_target(path: str | Path, force: bool) -> Path:
    """The output path if it may be written: its directory exists, and it does not exist or
    ``force`` is set (and then it is not a store or another kind of HDF5 file).

    Parameters
    ----------
    path : str or Path
        Output file name for RUN.h5.
    force : bool
        Allow replacing an existing RUN.h5.

    Returns
    -------
    Path
        ``path`` as a Path.

    Raises
    ------
    InputError
        The file exists without ``force``, is a folder, a recording store or another kind
        of HDF5 file, or its folder is missing.
    """
    p = Path(path)
    if p.exists() and not force:
        raise InputError(f"{p}: exists; use --force to overwrite it")
    if p.exists() and p.is_dir():
        raise InputError(f"{p}: is a directory; expected a file name for RUN.h5")
    if p.exists() and p.is_file():
        # --force replaces an earlier run, never a recording store or another HDF5 data file
        import h5py

        try:
            with h5py.File(p, "r") as h5:
                kind = h5.attrs.get("format")
                is_store = "aetool_store_schema" in h5.attrs
        except (OSError, ValueError, RuntimeError):
            kind, is_store = FORMAT, False  # not HDF5 (or unreadable): --force may replace it
        if isinstance(kind, bytes):
            kind = kind.decode(errors="replace")
        if is_store:
            raise InputError(
                f"{p}: is an aetool recording store, not a run file; refusing to replace it "
                "even with --force (choose another -o)"
            )
        if kind != FORMAT:
            raise InputError(
                f"{p}: is an HDF5 file whose format is {kind!r}, not {FORMAT!r}; refusing to "
                "replace it even with --force (choose another -o)"
            )
    if not p.parent.exists() and str(p.parent) not in ("", "."):
        raise InputError(f"{p}: directory {p.parent} does not exist")
    return p


def _attr(value: Any) -> Any:
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    if value is None:
        return "none"
    return value


def _write_model(h5: Any, res: SimulationResult) -> None:
    from aetool.lubrication.result import SERIES

    g = h5.create_group(res.model)
    d = g.create_dataset("crank_deg", data=res.crank_deg)
    d.attrs["unit"] = "deg"
    d.attrs["description"] = "crank angle, combustion TDC at 360"
    for name, (_, unit, desc) in SERIES.items():
        d = g.create_dataset(name, data=res.series(name))
        d.attrs["unit"] = unit
        d.attrs["description"] = desc
    for name, (arr, unit, desc) in res._extra().items():
        d = g.create_dataset(name, data=arr)
        d.attrs["unit"] = unit
        d.attrs["description"] = desc
    d = g.create_dataset("converged", data=res.converged)
    d.attrs["description"] = "step converged (pressure solve and force balance within tolerance)"
    d = g.create_dataset("status", data=res.status.astype(np.int8))
    d.attrs["description"] = (
        "0 ok, 1 pressure solve failed, 2 force balance failed, 3 h_min bounds hit, "
        "4 ring collapse (h_min at its upper bound)"
    )
    if res.liner is not None:
        lg = g.create_group("liner")
        lg.attrs["description"] = (
            "liner radial deformation (positive away from the ring, static part removed) at the "
            "anti-thrust side where the ring is at mid-stroke"
        )
        lg.attrs["z_m"] = res.liner["z_m"]
        lg.attrs["phi_rad"] = res.liner["phi_rad"]
        lg.attrs["fs_hz"] = res.liner["fs_hz"]
        lg.attrs["settings"] = json.dumps(res.liner["settings"], default=float)
        d = lg.create_dataset("crank_deg", data=res.liner["crank_deg"])
        d.attrs["unit"] = "deg"
        d = lg.create_dataset("radial_m", data=res.liner["radial_m"])
        d.attrs["unit"] = "m"
    f = g.create_group("fields")
    f.create_dataset("x_m", data=res.x_m).attrs["unit"] = "m"
    f["x_m"].attrs["description"] = "axial position across the ring face from the top edge"
    f.create_dataset("crank_deg", data=res.field_crank_deg).attrs["unit"] = "deg"
    for j, (name, unit) in enumerate(
        (("p_Pa", "Pa"), ("h_m", "m"), ("fill", "1"), ("p_asperity_Pa", "Pa"))
    ):
        ds = f.create_dataset(name, data=res.fields[:, j], compression="gzip", compression_opts=4)
        ds.attrs["unit"] = unit
        ds.attrs["dims"] = "crank_deg, strip, x_m"
    settings = res.settings
    g.attrs["settings"] = json.dumps(settings, default=float)
    for k, v in settings.items():
        g.attrs[f"setting_{k}"] = _attr(v)
    g.attrs["seconds"] = res.seconds
    g.attrs["sign_convention"] = SIGN_CONVENTION
    g.attrs["case_toml"] = res.case.text
    g.attrs["summary"] = json.dumps(res.summary())


def write_run(path: str | Path, results: Sequence[SimulationResult], force: bool = False) -> Path:
    """Write RUN.h5 with one group per model, via a temporary file and ``os.replace``.

    A failure while writing leaves any existing file untouched and no partial file behind.

    Parameters
    ----------
    path : str or Path
        Output file (layout in ``acquisition_formats/HDF5_LAYOUT.md``).
    results : sequence of SimulationResult
        One per model; each becomes the group ``/<model>`` with its per-step datasets (SI,
        unit attributes), fields, status and settings.
    force : bool
        Replace an existing RUN.h5.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        If the file exists and ``force`` is false (see :func:`check_target`).
    """
    import h5py

    p = check_target(path, force)
    directory = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["format_version"] = FORMAT_VERSION
            h5.attrs["aetool_version"] = __version__
            h5.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
            h5.attrs["models"] = json.dumps([r.model for r in results])
            if results:
                h5.attrs["case_name"] = results[0].case.name
                h5.attrs["case_toml"] = results[0].case.text
            for res in results:
                _write_model(h5, res)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def read_run(path: str | Path, model: str = "original") -> dict[str, np.ndarray]:
    """All per-step datasets of one model in RUN.h5, as a dict of arrays.

    Parameters
    ----------
    path : str or Path
        A RUN.h5 written by :func:`write_run`.
    model : str
        Model group: ``original``, ``improved1`` or ``improved2``.

    Returns
    -------
    dict of str to ndarray
        Dataset name (``crank_deg``, ``hmin_m``, ``F_total_N``, ...; SI units as the names
        say) to its values, one per crank step.

    Raises
    ------
    InputError
        No such model group in the file.
    """
    import h5py

    with h5py.File(path, "r") as h5:
        if model not in h5:
            raise InputError(f"{path}: no model group '/{model}' (has {sorted(h5.keys())})")
        g = h5[model]
        return {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
