"""Readers of finite-element liner results into one in-memory node time series.

Four layouts are read (``acquisition_formats/fe_deformation.md`` describes them):

- ``"ansys"``: ANSYS Mechanical text exports, one tab-separated file per time step with node
  number, X/Y/Z location and X/Y/Z deformation columns (units from the headers), plus a time
  list file;
- ``"meshio"``: an XDMF time series, a ParaView ``.pvd`` collection, or a folder/glob of
  ``.vtu``/``.vtk`` files, with a displacement vector as point data (read through meshio);
- ``"csv"``: the plain long table ``node, t_s, x_m, y_m, z_m, ux_m, uy_m, uz_m``;
- ``"hdf5"``: the same as datasets ``node``, ``t_s``, ``xyz_m``, ``u_m``.

Locations and displacements are kept apart and in float64: the 0.1 µm distortions of interest sit
on a 62.5 mm radius (1.6e-6 relative), below what a 7-digit text export of *deformed positions*
resolves, but well within what the displacement columns alone carry.
"""

from __future__ import annotations

import glob
import io
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import h5py
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from aetool.errors import InputError

FORMATS = ("ansys", "meshio", "csv", "hdf5")

_UNIT_M = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "in": 0.0254}
_TIME_UNIT_S = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
_STEP_EXT = {".txt", ".tsv", ".csv", ".xls", ".dat"}
_MESH_EXT = {".vtu", ".vtk"}
# stems (lower case, letters and digits only) that name a time list rather than a step file
_TIME_STEMS = {"time", "times", "timelist", "timesteps", "timevalues", "tabulardata", "steps"}


@dataclass
class NodeSeries:
    """Displacements of a set of nodes over time steps, in SI units.

    Attributes
    ----------
    source : str
        The file (or folder / glob) read, for messages.
    node : ndarray (N,) of int64
        Node ids, the same in every step.
    xyz_m : ndarray (N, 3)
        Undeformed node positions (m).
    u_m : ndarray (nt, N, 3)
        Displacement of each node at each step (m).
    t_s : ndarray (nt,) or None
        Time of each step (s), increasing; None when crank angles are given instead.
    crank_deg : ndarray (nt,) or None
        Crank angle of each step (°), increasing; None when times are given instead.
    info : dict
        Reader notes, e.g. ``u_resolution_m`` (the last printed digit of a text export).
    """

    source: str
    node: NDArray
    xyz_m: NDArray
    u_m: NDArray
    t_s: NDArray | None = None
    crank_deg: NDArray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.node.size
        nt = self.u_m.shape[0] if self.u_m.ndim == 3 else -1
        if self.xyz_m.shape != (n, 3) or self.u_m.shape != (nt, n, 3):
            raise InputError(
                f"{self.source}: node arrays disagree: {n} ids, locations {self.xyz_m.shape}, "
                f"displacements {self.u_m.shape} (expected (steps, {n}, 3))"
            )
        if n == 0 or nt < 1:
            raise InputError(f"{self.source}: no nodes or no time steps")
        if np.unique(self.node).size != n:
            raise InputError(f"{self.source}: node ids are not unique")
        steps = self.t_s if self.t_s is not None else self.crank_deg
        if steps is None or steps.shape != (nt,):
            raise InputError(f"{self.source}: {nt} steps need as many times or crank angles")
        for name, arr in (("locations", self.xyz_m), ("displacements", self.u_m), ("times", steps)):
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{self.source}: {name} hold NaN or infinite values")
        if nt > 1 and np.any(np.diff(steps) <= 0):
            k = int(np.flatnonzero(np.diff(steps) <= 0)[0])
            raise InputError(
                f"{self.source}: time steps do not increase (step {k + 1}: {steps[k]:g}, "
                f"step {k + 2}: {steps[k + 1]:g})"
            )


# --------------------------------------------------------------------------- text helpers


def _read_text(path: Path) -> str:
    """Whole text of a small text file: UTF-16 or UTF-8 with or without BOM, else Latin-1."""
    raw = path.read_bytes()
    if not raw.strip():
        raise InputError(f"{path}: empty file")
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        return raw.decode("utf-16")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _clean_name(name: object) -> str:
    return re.sub(r"\s+", " ", str(name).replace("\ufeff", "").strip().strip('"').strip())


def _numeric(path: Path, col: pd.Series, name: str) -> NDArray:
    """A parsed table column as float64; a word, an empty cell or NaN is an error naming the file,
    the column and the data row."""
    if col.dtype.kind in "iuf":  # the C parser's own numbers: the fast, usual case
        out = col.to_numpy(dtype=float)
        if not np.all(np.isfinite(out)):
            i = int(np.flatnonzero(~np.isfinite(out))[0])
            raise InputError(
                f"{path}: column {name!r} has a NaN, empty or infinite value on data row {i + 1}"
            )
        return out
    s = col.astype("string").str.strip()
    # a decimal comma (German-locale export) when no point is used anywhere in the column
    if s.str.contains(",", regex=False).any() and not s.str.contains(".", regex=False).any():
        s = s.str.replace(",", ".", regex=False)
    vals = pd.to_numeric(s, errors="coerce")
    bad = vals.isna().to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        cell = s.iloc[i]
        what = (
            "a NaN or empty value" if pd.isna(cell) or cell == "" else f"non-numeric value {cell!r}"
        )
        raise InputError(f"{path}: column {name!r} has {what} on data row {i + 1}")
    return _numeric(path, vals.astype(float), name)


def _last_digit(text: str, sep: str, ncols: int, col: int, values: NDArray) -> float | None:
    """Place value of the last printed digit of a column, in the column's unit.

    Taken as the median over the 20 largest values (a fixed-digit export has its coarsest last
    digit there; the median ignores the odd value that lost trailing zeros). None when the lines
    cannot be matched to the rows.
    """
    lines = [ln for ln in text.splitlines() if ln.strip()][1:]
    if len(lines) != values.size:
        return None
    rows = np.argsort(np.abs(values))[-20:]
    cells = []
    for i in rows:
        parts = re.split(sep, lines[i].strip()) if sep == r"\s+" else lines[i].split(sep)
        if len(parts) != ncols:
            return None
        cells.append(parts[col].strip().strip('"'))
    m = pd.Series(cells, dtype="string").str.extract(r"^[+-]?\d*(?:[.,](\d*))?(?:[eE]([+-]?\d+))?$")
    decimals = m[0].fillna("").str.len().to_numpy(dtype=float)
    exponent = pd.to_numeric(m[1], errors="coerce").fillna(0).to_numpy(dtype=float)
    return float(np.median(10.0 ** (exponent - decimals)))


def _table(path: Path, text: str) -> tuple[pd.DataFrame, str]:
    """A delimited text table with a header row (numbers parsed by pandas, other columns as text)
    and the delimiter found."""
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    sep = "\t" if "\t" in first else ("," if "," in first else (";" if ";" in first else r"\s+"))
    try:
        df = pd.read_csv(
            io.StringIO(text),
            sep=sep,
            skipinitialspace=True,
            engine="python" if sep == r"\s+" else "c",
        )
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: not a delimited table ({str(exc).splitlines()[0]})") from None
    df.columns = [_clean_name(c) for c in df.columns]
    if df.empty:
        raise InputError(f"{path}: header without data rows")
    return df, sep


def _unit(path: Path, name: str, unit: str | None, table: dict[str, float]) -> float:
    if unit is None:
        raise InputError(f"{path}: column {name!r} gives no unit (expected e.g. '(mm)' or '(m)')")
    u = unit.strip().lower()
    if u not in table:
        raise InputError(f"{path}: column {name!r} has unit {unit!r}; known: {', '.join(table)}")
    return table[u]


# --------------------------------------------------------------------------- ANSYS text

_NODE_RE = re.compile(r"^node\s*(number|id|no\.?|#)?$", re.I)
_LOC_RE = re.compile(r"^([xyz])\s*location\s*(?:[(\[]\s*([^)\]]*?)\s*[)\]])?$", re.I)
_DEF_RE = re.compile(
    r"^([xyz])\s*(?:directional\s*)?deformation\s*(?:[(\[]\s*([^)\]]*?)\s*[)\]])?$", re.I
)


def _ansys_step(path: Path) -> tuple[NDArray, NDArray, NDArray, float | None]:
    """One ANSYS step export: node ids, locations (m), deformations (m), deformation resolution."""
    text = _read_text(path)
    df, sep = _table(path, text)
    cols: dict[str, tuple[str, str | None]] = {}
    for c in df.columns:
        if _NODE_RE.match(c):
            cols.setdefault("node", (c, None))
        elif m := _LOC_RE.match(c):
            cols.setdefault(f"{m[1].lower()}_loc", (c, m[2]))
        elif m := _DEF_RE.match(c):
            cols.setdefault(f"{m[1].lower()}_def", (c, m[2]))
    need = {"node": "Node Number"} | {f"{a}_loc": f"{a.upper()} Location (mm)" for a in "xyz"}
    need |= {f"{a}_def": f"{a.upper()} Deformation (mm)" for a in "xyz"}
    missing = [label for key, label in need.items() if key not in cols]
    if missing:
        raise InputError(f"{path}: missing column {missing[0]!r} (found: {', '.join(df.columns)})")
    node = _numeric(path, df[cols["node"][0]], cols["node"][0])
    if np.any(node != np.round(node)):
        raise InputError(f"{path}: column {cols['node'][0]!r} holds non-integer node numbers")
    xyz = np.empty((node.size, 3))
    u = np.empty((node.size, 3))
    res: float | None = 0.0
    for j, a in enumerate("xyz"):
        for arr, key in ((xyz, f"{a}_loc"), (u, f"{a}_def")):
            name, unit = cols[key]
            scale = _unit(path, name, unit, _UNIT_M)
            raw = _numeric(path, df[name], name)
            arr[:, j] = raw * scale
            if arr is u and res is not None:
                digit = _last_digit(text, sep, df.shape[1], list(df.columns).index(name), raw)
                res = None if digit is None else max(res, digit * scale)
    return node.astype(np.int64), xyz, u, res


def _natural_key(p: Path) -> tuple:
    return tuple(int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", p.name))


def _is_time_list(p: Path) -> bool:
    return re.sub(r"[^a-z0-9]", "", p.stem.lower()) in _TIME_STEMS


def _expand(path: str | Path, exts: set[str]) -> tuple[list[Path], Path]:
    """The files of a folder or a glob with one of the extensions, naturally sorted, and the
    folder they are in."""
    s = str(path)
    if any(ch in s for ch in "*?["):
        files = [Path(f) for f in glob.glob(s)]
        folder = Path(s).parent
        if not files:
            raise InputError(f"{s}: the pattern matches no file")
    else:
        folder = Path(s)
        if not folder.is_dir():
            raise InputError(f"{s}: no such folder")
        files = [f for f in folder.iterdir() if f.is_file()]
    files = sorted(
        (f for f in files if f.suffix.lower() in exts and not _is_time_list(f)), key=_natural_key
    )
    if not files:
        raise InputError(f"{s}: no step files ({', '.join(sorted(exts))}) found")
    return files, folder


def _check_numbering(source: str, files: list[Path]) -> None:
    """Step files numbered by the last integer in their names must be numbered without gaps."""
    nums = []
    for f in files:
        found = re.findall(r"\d+", f.stem)
        if not found:
            return
        nums.append(int(found[-1]))
    d = np.diff(nums)
    if d.size and np.any(d != 1):
        k = int(np.flatnonzero(d != 1)[0])
        raise InputError(
            f"{source}: step files are not numbered consecutively: {files[k].name} is followed "
            f"by {files[k + 1].name} (missing time steps?)"
        )


def read_time_list(path: str | Path) -> tuple[str, NDArray]:
    """A time list: one time per line, or a table with a time (or crank-angle) column.

    Parameters
    ----------
    path : str or Path
        Text file. One column: times in s (an optional header may give the unit, ``time (ms)``).
        Several columns: the one whose header names ``time`` (unit from the header, default s) or
        ``crank`` (°); without a header, the first column is the step number and the second the
        time in s (ANSYS "Tabular Data" layout).

    Returns
    -------
    kind, values : ("t_s" or "crank_deg", ndarray)
        Times (s) or crank angles (°) of the steps, in file order.
    """
    p = Path(path)
    text = _read_text(p)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    first = re.split(r"[\t,;]|\s+", lines[0].strip())
    has_header = any(pd.isna(pd.to_numeric(tok, errors="coerce")) for tok in first if tok)
    if not has_header:
        text = "\n".join(["\t".join(f"c{i}" for i in range(len(first))), *lines])
    df, _ = _table(p, text)
    names = list(df.columns)
    kind, col, scale = "t_s", None, 1.0
    for c in names:
        low = c.lower()
        if "crank" in low:
            kind, col = "crank_deg", c
            break
        if "time" in low and col is None:
            col = c
            m = re.search(r"[(\[]\s*([^)\]]+?)\s*[)\]]", c)
            scale = _unit(p, c, m[1], _TIME_UNIT_S) if m else 1.0
    if col is None:
        if has_header and len(names) > 1:
            raise InputError(f"{p}: no column named like 'time' or 'crank' ({', '.join(names)})")
        col = names[0] if len(names) == 1 else names[1]
    values = _numeric(p, df[col], col) * scale
    step_col = names[0] if col != names[0] else None
    if step_col is not None and re.match(r"^(c0|steps?|set|substeps?)$", step_col, re.I):
        steps = _numeric(p, df[step_col], step_col)
        # load-step numbers repeat over the substeps of one load step; only unique ones count
        if np.unique(steps).size == steps.size and np.any(np.diff(steps) != 1):
            k = int(np.flatnonzero(np.diff(steps) != 1)[0])
            raise InputError(
                f"{p}: steps are not consecutive ({steps[k]:g} is followed by {steps[k + 1]:g})"
            )
    return kind, values


def _find_time_list(folder: Path, source: str) -> Path:
    found = sorted(f for f in folder.iterdir() if f.is_file() and _is_time_list(f))
    if not found:
        raise InputError(
            f"{source}: no time list (a file named e.g. times.txt beside the step files; "
            f"or pass time_file=)"
        )
    if len(found) > 1:
        raise InputError(f"{source}: several time lists ({', '.join(f.name for f in found)})")
    return found[0]


class _StepAxis(TypedDict, total=False):
    """The one step axis of a :class:`NodeSeries`, as its keyword arguments."""

    t_s: NDArray
    crank_deg: NDArray


def _step_axis(kind: str, values: NDArray) -> _StepAxis:
    """``{kind: values}`` for ``kind`` ``"t_s"`` or ``"crank_deg"``."""
    return {"crank_deg": values} if kind == "crank_deg" else {"t_s": values}


def _attach_times(source: str, nsteps: int, time_file: Path) -> _StepAxis:
    kind, values = read_time_list(time_file)
    if values.size != nsteps:
        raise InputError(
            f"{time_file}: {values.size} times for {nsteps} step files in {source} "
            f"(missing time steps?)"
        )
    return _step_axis(kind, values)


def _stack_steps(source: str, steps: list[tuple[Path, NDArray, NDArray, NDArray]]):
    """Put per-step (ids, locations, displacements) in the first step's node order, by id."""
    _, node0, xyz0, _ = steps[0]
    order0 = np.argsort(node0)
    u = np.empty((len(steps), node0.size, 3))
    for k, (f, node, xyz, uk) in enumerate(steps):
        if node.size != node0.size:
            raise InputError(
                f"{f}: {node.size} nodes, but {steps[0][0].name} has {node0.size} "
                f"(node counts differ between steps)"
            )
        if np.unique(node).size != node.size:
            dup = node[np.flatnonzero(np.diff(np.sort(node)) == 0)[0]]
            raise InputError(f"{f}: node {dup} appears twice")
        o = np.argsort(node)
        if not np.array_equal(node[o], node0[order0]):
            extra = np.setdiff1d(node, node0)
            raise InputError(
                f"{f}: node ids differ from {steps[0][0].name} (e.g. node {extra[0]} is new)"
            )
        # map this step's rows onto the first step's order
        idx = np.empty_like(o)
        idx[order0] = o
        dx = np.abs(xyz[idx] - xyz0).max()
        if dx > 1e-6 + 1e-6 * np.abs(xyz0).max():
            raise InputError(
                f"{f}: node locations differ from {steps[0][0].name} by up to {dx * 1e3:.4g} mm "
                f"(locations must be the undeformed ones)"
            )
        u[k] = uk[idx]
    return node0, xyz0, u


def read_ansys_text(path: str | Path, time_file: str | Path | None = None) -> NodeSeries:
    """ANSYS Mechanical result exports, one tab-separated text file per time step.

    Parameters
    ----------
    path : str or Path
        Folder of step files (``.txt``, ``.tsv``, ``.xls`` as ANSYS writes, ``.csv``, ``.dat``) or a
        glob matching them; steps are in natural name order (``step_2`` before ``step_10``).
        Each file needs ``Node Number``, ``X/Y/Z Location (unit)`` and ``X/Y/Z Deformation
        (unit)`` columns (unit m, mm, cm, µm or in); further columns are ignored.
    time_file : str or Path, optional
        Time list (see :func:`read_time_list`); default the file named like ``times.txt`` or
        ``tabular data.txt`` beside the step files.

    Returns
    -------
    NodeSeries
        Nodes in the first file's order (later files are matched by node number);
        ``info["u_resolution_m"]`` is the place value of the last printed deformation digit.
    """
    files, folder = _expand(path, _STEP_EXT)
    source = str(path)
    _check_numbering(source, files)
    tfile = Path(time_file) if time_file is not None else _find_time_list(folder, source)
    times = _attach_times(source, len(files), tfile)
    steps = []
    res: float | None = 0.0  # None once a step's resolution is unknown
    for f in files:
        node, xyz, u, r = _ansys_step(f)
        steps.append((f, node, xyz, u))
        res = None if r is None or res is None else max(res, r)
    node, xyz, u = _stack_steps(source, steps)
    return NodeSeries(
        source, node, xyz, u, **times, info={"u_resolution_m": res, "time_file": str(tfile)}
    )


# --------------------------------------------------------------------------- meshio

_DISP_NAMES = re.compile(r"^(displacements?|disp|u|deformation|total[ _]?deformation)$", re.I)
_ID_NAMES = re.compile(
    r"^(node|nodes|node[ _]?id|node[ _]?number|globalnodeid|ansys_node_num|vtkoriginalpointids)$",
    re.I,
)


def _meshio():
    try:
        import meshio
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("reading VTK/XDMF needs meshio: pip install 'aetool[fe]'") from None
    return meshio


def _pick_field(source: str, point_data: dict[str, NDArray], name: str | None, n: int) -> NDArray:
    if name is not None:
        if name not in point_data:
            raise InputError(
                f"{source}: no point field {name!r} (fields: {', '.join(point_data) or 'none'})"
            )
        arr = np.asarray(point_data[name], dtype=float)
    else:
        cands = [
            k
            for k, v in point_data.items()
            if _DISP_NAMES.match(k.strip()) and np.ndim(v) == 2 and np.shape(v)[1] == 3
        ]
        if not cands:
            raise InputError(
                f"{source}: no 3-component point field named like 'displacement', 'U' or "
                f"'Deformation' (fields: {', '.join(point_data) or 'none'}; pass field=)"
            )
        name = cands[0]
        arr = np.asarray(point_data[name], dtype=float)
    if arr.shape != (n, 3):
        raise InputError(f"{source}: point field {name!r} has shape {arr.shape}, expected ({n}, 3)")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{source}: point field {name!r} holds NaN or infinite values")
    return arr


def _node_ids(point_data: dict[str, NDArray], n: int) -> NDArray:
    for k, v in point_data.items():
        if _ID_NAMES.match(k.strip()) and np.ndim(v) == 1 and len(v) == n:
            return np.asarray(v).astype(np.int64)
    return np.arange(n, dtype=np.int64)


def read_meshio_series(
    path: str | Path,
    *,
    field: str | None = None,
    length_unit: str = "m",
    time_file: str | Path | None = None,
) -> NodeSeries:
    """A displacement time series from XDMF, ParaView ``.pvd`` or ``.vtu``/``.vtk`` files.

    Parameters
    ----------
    path : str or Path
        ``.xdmf`` time series (one mesh, point data per step), ``.pvd`` collection (times from
        its ``timestep`` attributes), or a folder / glob of ``.vtu``/``.vtk`` files (times from
        their ``TimeValue`` field data, else from a time list as for ANSYS).
    field : str, optional
        Point-data name of the displacement vector; default the first 3-component field named
        like ``displacement``, ``U`` or ``Deformation``.
    length_unit : str
        Unit of points and displacements in the file (``"m"``, ``"mm"``, ...).
    time_file : str or Path, optional
        Time list for a folder of VTK files without ``TimeValue``.

    Returns
    -------
    NodeSeries
        Node ids from a point field named like ``node_id``/``GlobalNodeId`` if present, else
        the point index.
    """
    meshio = _meshio()
    p = Path(path)
    source = str(path)
    scale = _unit(p, "length_unit", length_unit, _UNIT_M)
    if p.suffix.lower() == ".xdmf":
        if not p.is_file():
            raise InputError(f"{p}: no such file")
        try:
            with meshio.xdmf.TimeSeriesReader(str(p)) as r:
                points, _ = r.read_points_cells()
                ts, us = [], []
                for k in range(r.num_steps):
                    t, pd_k, _ = r.read_data(k)
                    ts.append(float(t))
                    us.append(_pick_field(f"{p} step {k}", pd_k, field, len(points)))
                ids = _node_ids(pd_k, len(points)) if r.num_steps else None
        except InputError:
            raise
        except Exception as exc:
            raise InputError(f"{p}: not a readable XDMF time series ({exc})") from None
        if not us or ids is None:
            raise InputError(f"{p}: the XDMF file holds no time steps")
        return NodeSeries(
            source,
            ids,
            np.asarray(points, float)[:, :3] * scale,
            np.stack(us) * scale,
            t_s=np.asarray(ts),
        )
    if p.suffix.lower() == ".pvd":
        if not p.is_file():
            raise InputError(f"{p}: no such file")
        try:
            sets = ET.parse(p).getroot().iter("DataSet")
            entries = [
                (float(e.get("timestep", "nan")), p.parent / e.get("file", "")) for e in sets
            ]
        except (ET.ParseError, ValueError) as exc:
            raise InputError(f"{p}: not a ParaView collection ({exc})") from None
        if not entries:
            raise InputError(f"{p}: the collection lists no data sets")
        times: _StepAxis | None = {"t_s": np.array([t for t, _ in entries])}
        files = [f for _, f in entries]
    else:
        files, folder = _expand(path, _MESH_EXT)
        _check_numbering(source, files)
        times = None
    steps, tv = [], []
    for f in files:
        try:
            mesh = meshio.read(str(f))
        except Exception as exc:
            raise InputError(f"{f}: not a readable mesh ({str(exc).splitlines()[0]})") from None
        n = len(mesh.points)
        u = _pick_field(str(f), mesh.point_data, field, n)
        steps.append((f, _node_ids(mesh.point_data, n), np.asarray(mesh.points, float)[:, :3], u))
        fd = {k.lower(): v for k, v in mesh.field_data.items()}
        tv.append(float(np.ravel(fd["timevalue"])[0]) if "timevalue" in fd else np.nan)
    if times is None:
        if time_file is None and np.all(np.isfinite(tv)):
            times = {"t_s": np.array(tv)}
        else:
            tfile = Path(time_file) if time_file is not None else _find_time_list(folder, source)
            times = _attach_times(source, len(files), tfile)
    node, xyz, u = _stack_steps(source, steps)
    return NodeSeries(source, node, xyz * scale, u * scale, **times)


# --------------------------------------------------------------------------- plain layout

PLAIN_COLUMNS = ("node", "t_s", "x_m", "y_m", "z_m", "ux_m", "uy_m", "uz_m")


def read_plain_csv(path: str | Path) -> NodeSeries:
    """The plain long table: one row per node per step (``acquisition_formats/fe_deformation.md``).

    Parameters
    ----------
    path : str or Path
        Comma (or tab/semicolon) separated file with columns ``node, t_s, x_m, y_m, z_m, ux_m,
        uy_m, uz_m`` (``crank_deg`` may replace ``t_s``); rows in any order.

    Returns
    -------
    NodeSeries
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    df, _ = _table(p, _read_text(p))
    df.columns = [c.lower() for c in df.columns]
    tcol = "t_s" if "t_s" in df.columns else ("crank_deg" if "crank_deg" in df.columns else None)
    if tcol is None:
        raise InputError(f"{p}: missing column 't_s' (or 'crank_deg')")
    need = [c if c != "t_s" else tcol for c in PLAIN_COLUMNS]
    for c in need:
        if c not in df.columns:
            raise InputError(f"{p}: missing column {c!r} (found: {', '.join(df.columns)})")
    v = {c: _numeric(p, df[c], c) for c in need}
    node = v["node"]
    if np.any(node != np.round(node)):
        raise InputError(f"{p}: column 'node' holds non-integer node ids")
    t_u, t_idx = np.unique(v[tcol], return_inverse=True)
    n_u, n_idx = np.unique(node.astype(np.int64), return_inverse=True)
    nt, nn = t_u.size, n_u.size
    count = np.bincount(t_idx * nn + n_idx, minlength=nt * nn).reshape(nt, nn)
    if np.any(count > 1):
        k, j = np.argwhere(count > 1)[0]
        raise InputError(f"{p}: node {n_u[j]} appears twice at {tcol} = {t_u[k]:g}")
    if np.any(count == 0):
        k, j = np.argwhere(count == 0)[0]
        raise InputError(
            f"{p}: node {n_u[j]} is missing at {tcol} = {t_u[k]:g} "
            f"(node counts differ between steps: {count[k].sum()} vs {nn})"
        )
    xyz = np.full((nn, 3), np.nan)
    u = np.empty((nt, nn, 3))
    for j, (cx, cu) in enumerate((("x_m", "ux_m"), ("y_m", "uy_m"), ("z_m", "uz_m"))):
        u[t_idx, n_idx, j] = v[cu]
        loc = np.empty((nt, nn))
        loc[t_idx, n_idx] = v[cx]
        dx = np.abs(loc - loc[0]).max()
        if dx > 1e-9 + 1e-9 * np.abs(loc).max():
            raise InputError(
                f"{p}: column {cx!r} differs between steps by up to {dx:.3g} m "
                f"(locations must be the undeformed ones)"
            )
        xyz[:, j] = loc[0]
    return NodeSeries(str(p), n_u, xyz, u, **_step_axis(tcol, t_u))


def read_plain_h5(path: str | Path) -> NodeSeries:
    """The plain layout as HDF5: datasets ``node (N,)``, ``t_s (nt,)`` (or ``crank_deg``),
    ``xyz_m (N, 3)``, ``u_m (nt, N, 3)``.

    Parameters
    ----------
    path : str or Path
        HDF5 file with those datasets at its root.

    Returns
    -------
    NodeSeries
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    if p.stat().st_size == 0:
        raise InputError(f"{p}: empty file")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(f"{p}: not an HDF5 file ({exc})") from None
    with f:
        tkey = "t_s" if "t_s" in f else ("crank_deg" if "crank_deg" in f else None)
        if tkey is None:
            raise InputError(f"{p}: missing dataset 't_s' (or 'crank_deg')")
        data = {}
        for key in ("node", tkey, "xyz_m", "u_m"):
            if key not in f or not isinstance(f[key], h5py.Dataset):
                raise InputError(f"{p}: missing dataset {key!r}")
            if f[key].dtype.kind not in "iuf":
                raise InputError(f"{p}: dataset {key!r} is not numeric ({f[key].dtype})")
            data[key] = np.asarray(f[key][()], dtype=float)
    node = data["node"]
    if node.ndim != 1 or np.any(node != np.round(node)):
        raise InputError(f"{p}: dataset 'node' must hold integer ids, shape (N,)")
    for key, arr in data.items():
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{p}: dataset {key!r} holds NaN or infinite values")
    if data[tkey].ndim != 1:
        raise InputError(f"{p}: dataset {tkey!r} must have shape (nt,)")
    nt, n = data[tkey].size, node.size
    for key, shape in (("xyz_m", (n, 3)), ("u_m", (nt, n, 3))):
        if data[key].shape != shape:
            raise InputError(f"{p}: dataset {key!r} has shape {data[key].shape}, expected {shape}")
    return NodeSeries(
        str(p), node.astype(np.int64), data["xyz_m"], data["u_m"], **_step_axis(tkey, data[tkey])
    )


# --------------------------------------------------------------------------- dispatch


def guess_format(path: str | Path) -> str:
    """Which reader a path is for, from its extension or, for a folder, the files in it.

    Parameters
    ----------
    path : str or Path
        File, folder or glob of an FE deformation export.

    Returns
    -------
    str
        ``"ansys"``, ``"meshio"``, ``"csv"`` or ``"hdf5"``.

    Raises
    ------
    InputError
        No such path, a folder holding an ``.xdmf``/``.pvd`` file, or no known extension.
    """
    s = str(path)
    p = Path(s)
    ext = p.suffix.lower()
    if any(ch in s for ch in "*?["):
        exts = {Path(f).suffix.lower() for f in glob.glob(s)}
    elif p.is_dir():
        exts = {f.suffix.lower() for f in p.iterdir() if f.is_file() and not _is_time_list(f)}
        if ".xdmf" in exts or ".pvd" in exts:
            raise InputError(f"{s}: pass the .xdmf or .pvd file itself, not its folder")
    else:
        if not p.exists():
            raise InputError(f"{s}: no such file or folder")
        exts = {ext}
        if ext in (".h5", ".hdf5"):
            return "hdf5"
        if ext == ".csv":
            return "csv"
        if ext in (".xdmf", ".pvd", ".vtu", ".vtk"):
            return "meshio"
        raise InputError(f"{s}: cannot tell the format from the name (pass format=)")
    if exts & _MESH_EXT:
        return "meshio"
    if exts & _STEP_EXT:
        return "ansys"
    raise InputError(f"{s}: no FE result files found (pass format=)")


def read_node_series(
    path: str | Path,
    *,
    format: str | None = None,
    time_file: str | Path | None = None,
    field: str | None = None,
    length_unit: str = "m",
) -> NodeSeries:
    """Read any of the supported layouts (see the module docstring) into a :class:`NodeSeries`.

    Parameters
    ----------
    path : str or Path
        File, folder or glob.
    format : {"ansys", "meshio", "csv", "hdf5"}, optional
        Default: from the path (:func:`guess_format`).
    time_file : str or Path, optional
        Time list of an ANSYS or VTK-folder export (ignored by the other layouts); default
        the file named like ``times.txt`` beside the steps.
    field : str, optional
        Displacement point field of a VTK/XDMF file; default found by name.
    length_unit : str
        Length unit of VTK/XDMF coordinates and displacements (``"m"``, ``"mm"``, ...); the
        other layouts state theirs.

    Returns
    -------
    NodeSeries
        Node ids, undeformed positions [m], displacements [m] per step and the step times [s]
        or crank angles [°].
    """
    fmt = format or guess_format(path)
    if fmt == "ansys":
        return read_ansys_text(path, time_file=time_file)
    if fmt == "meshio":
        return read_meshio_series(path, field=field, length_unit=length_unit, time_file=time_file)
    if fmt == "csv":
        return read_plain_csv(path)
    if fmt == "hdf5":
        return read_plain_h5(path)
    raise InputError(f"{path}: unknown FE format {fmt!r} (known: {', '.join(FORMATS)})")
