"""SWEEP.toml: a base case, the parameters to vary, and how to run each point.

A sweep file names a base case (path relative to the sweep file) and varies keys of it, written
exactly as in the case TOML (``engine.rpm``, ``oil.viscosity_Pas``, ``ring.crown_height_um``;
the units are the ones in the key names). Either a ``[parameters]`` table, combined
full-factorial (the last key varies fastest), or ``[[point]]`` tables, one per listed point::

    [sweep]
    case = "../simulations/qch1125_1800rpm_40Nm.toml"
    name = "speed-viscosity"                 # optional
    description = "..."                      # optional

    [run]                                    # optional; as the options of ``aetool simulate``
    model = "original"                       # or a list, or "all"
    step_deg = 1.0
    nodes = 101
    strips = 16
    film = "strips"
    cavitation = "jfo"

    [parameters]
    "engine.rpm" = [1000, 1400, 1800]                          # a list of values
    "oil.viscosity_Pas" = {start = 0.06, stop = 0.10, num = 3} # evenly spaced, both ends
    "engine.torque_Nm" = {start = 10, stop = 40, step = 10}    # start, start+step, ... <= stop

Every point's case is built with the case module's own loader (:func:`load_case` on the base
case's TOML table with the point's values set), so a point gets exactly the validation a case
file gets. Everything is checked when the sweep is loaded; a bad value raises a one-line
:class:`InputError` naming the sweep file, its table and the key.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aetool.errors import InputError
from aetool.lubrication.case import Case, check_step_deg, load_case

MODELS = ("original", "improved1", "improved2")
RUN_KEYS = ("model", "step_deg", "nodes", "strips", "film", "cavitation")
SWEEP_KEYS = ("case", "name", "description")
RANGE_KEYS = ("start", "stop", "step", "num")
MAX_POINTS = 100_000
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class RunOptions:
    """How every point is simulated: the options of ``aetool simulate`` (``None``: the case's).

    Attributes
    ----------
    models : tuple of str
        Models run at each point, from ``original``, ``improved1``, ``improved2``.
    step_deg : float or None
        Crank step [°CA], dividing 720.
    nodes : int or None
        Nodes across the ring face.
    strips : int or None
        Circumferential strips of the improved models (even).
    film : str
        ``strips`` or ``2d`` (improved models).
    cavitation : str or None
        ``jfo`` or ``reynolds``.
    """

    models: tuple[str, ...] = ("original",)
    step_deg: float | None = None
    nodes: int | None = None
    strips: int | None = None
    film: str = "strips"
    cavitation: str | None = None


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its id, the values it sets and the case they give.

    Attributes
    ----------
    point_id : str
        ``p0000``, ``p0001``, ... in sweep order; the part file is ``points/<point_id>.h5``.
    params : dict
        Dotted case key → value, in the case file's units (``{"engine.rpm": 1400}``).
    case : Case
        The base case with those values set (validated).
    """

    point_id: str
    params: dict[str, Any]
    case: Case


@dataclass(frozen=True)
class Sweep:
    """A loaded and validated sweep file.

    Attributes
    ----------
    path : Path
        The sweep file.
    sha256 : str
        SHA-256 of the sweep file's bytes (hex); part files carry it.
    case_path : Path
        The base case file.
    case_sha256 : str
        SHA-256 of the base case file's bytes (hex).
    name : str
        The sweep's name (default the file's stem).
    keys : tuple of str
        The varied case keys, in file order.
    run : RunOptions
        How each point is simulated.
    points : tuple of Point
        Every point, in sweep order.
    """

    path: Path
    sha256: str
    case_path: Path
    case_sha256: str
    name: str
    keys: tuple[str, ...]
    run: RunOptions
    points: tuple[Point, ...]


# --------------------------------------------------------------------------------------------
# dotted keys into the case's TOML table


def _segments(key: str) -> list[tuple[str, int | None]]:
    out: list[tuple[str, int | None]] = []
    for part in key.split("."):
        m = _SEGMENT.match(part)
        if not m:
            raise ValueError(part)
        out.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return out


def leaf_keys(data: dict[str, Any], prefix: str = "") -> list[str]:
    """Every parameter key of a case's TOML table, dotted, with ``[i]`` into arrays of tables.

    Parameters
    ----------
    data : dict
        A parsed case TOML (``tomllib.loads``).
    prefix : str
        Prefix of the keys (used in the recursion).

    Returns
    -------
    list of str
        Keys such as ``engine.rpm`` and ``ring_pack.rings[1].distance_from_crown_mm``.
    """
    keys: list[str] = []
    for k, v in data.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            keys.extend(leaf_keys(v, name + "."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, item in enumerate(v):
                keys.extend(leaf_keys(item, f"{name}[{i}]."))
        else:
            keys.append(name)
    return keys


def get_key(data: dict[str, Any], key: str) -> Any:
    """The value of a dotted key in a case's TOML table, or ``None`` if it is not there.

    Parameters
    ----------
    data : dict
        A parsed case TOML.
    key : str
        Dotted key, e.g. ``oil.viscosity_Pas`` or ``ring_pack.rings[0].axial_height_mm``.

    Returns
    -------
    object or None
        The value as written in the case file (case-file units), ``None`` when absent.
    """
    node: Any = data
    for name, index in _segments(key):
        if not isinstance(node, dict) or name not in node:
            return None
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or index >= len(node):
                return None
            node = node[index]
    return node


def _set_key(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key; missing tables are created (the loader rejects unknown ones)."""
    segs = _segments(key)
    node: Any = data
    for depth, (name, index) in enumerate(segs):
        last = depth == len(segs) - 1
        if not isinstance(node, dict):
            raise KeyError(key)
        if last and index is None:
            if isinstance(node.get(name), dict):
                raise KeyError(key)  # a whole table, not a parameter
            node[name] = value
            return
        if name not in node:
            if index is not None:
                raise KeyError(key)
            node[name] = {}
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or index >= len(node):
                raise KeyError(key)
            if last:
                raise KeyError(key)  # an element of an array of tables is a table
            node = node[index]


# --------------------------------------------------------------------------------------------
# value lists and ranges


def _clean(v: float) -> float:
    # start + i*step accumulates representation noise (0.07500000000000001): keep 12 digits
    return float(f"{v:.12g}")


def _values(where: str, spec: Any) -> list[Any]:
    if isinstance(spec, list):
        if not spec:
            raise InputError(f"{where} = []; expected at least one value")
        return list(spec)
    if isinstance(spec, dict):
        extra = sorted(set(spec) - set(RANGE_KEYS))
        if extra:
            raise InputError(
                f"{where}.{extra[0]} is not a range key; expected start, stop and step or num"
            )
        if "start" not in spec or "stop" not in spec or ("step" in spec) == ("num" in spec):
            raise InputError(
                f"{where} = {spec!r}; a range needs start, stop and exactly one of step or num"
            )
        for k in spec:
            v = spec[k]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"{where}.{k} = {v!r}; expected a finite number")
        start, stop = spec["start"], spec["stop"]
        integral = all(isinstance(spec[k], int) for k in spec if k != "num")
        if "num" in spec:
            num = spec["num"]
            if not isinstance(num, int) or not 1 <= num <= MAX_POINTS:
                raise InputError(f"{where}.num = {num!r}; expected an integer in [1, {MAX_POINTS}]")
            if num == 1:
                return [start]
            vals = [_clean(start + (stop - start) * i / (num - 1)) for i in range(num)]
        else:
            step = spec["step"]
            if step == 0 or (stop - start) * step < 0:
                raise InputError(
                    f"{where}.step = {step!r}; expected a step that goes from start {start!r} "
                    f"toward stop {stop!r}"
                )
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n > MAX_POINTS:
                raise InputError(f"{where} gives {n} values; expected at most {MAX_POINTS}")
            vals = [_clean(start + i * step) for i in range(n)]
        if integral and all(float(v).is_integer() for v in vals):
            return [int(v) for v in vals]
        return vals
    raise InputError(
        f"{where} = {spec!r}; expected a list of values or a range table "
        "{start, stop, step} / {start, stop, num} (a one-element list fixes a value)"
    )


def _is_range(v: Any) -> bool:
    # a table with start or stop is a range (a stray key in it is then an error, not a table)
    return isinstance(v, dict) and ("start" in v or "stop" in v)


def _flatten(table: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``engine.rpm = [...]`` parses as nested tables: back to dotted keys (ranges are leaves)."""
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and not _is_range(v):
            out.extend(_flatten(v, name + "."))
        else:
            out.append((name, v))
    return out


# --------------------------------------------------------------------------------------------
# the file


def _close(key: str, known: list[str]) -> str:
    near = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    if not near:
        tail = key.rsplit(".", 1)[-1]
        near = [k for k in known if k.rsplit(".", 1)[-1].lower().startswith(tail[:3].lower())][:3]
    return f"; close matches: {', '.join(near)}" if near else ""


def _check_table(where: str, table: Any, known: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table")
    for k in table:
        if k not in known:
            raise InputError(
                f"{where}.{k} is not a known key (expected {', '.join(known)}){_close(k, list(known))}"
            )
    return table


def _run_options(where: str, table: dict[str, Any], base: Case) -> RunOptions:
    model = table.get("model", "original")
    names = [model] if isinstance(model, str) else model
    if not isinstance(names, list) or not names or not all(isinstance(m, str) for m in names):
        raise InputError(f"{where}.model = {model!r}; expected a model name or a list of them")
    models: list[str] = []
    for m in names:
        expanded = list(MODELS) if m == "all" else [m]
        for e in expanded:
            if e not in MODELS:
                raise InputError(
                    f"{where}.model = {m!r}; expected one of {', '.join(MODELS)} or 'all'"
                )
            if e not in models:
                models.append(e)
    step = table.get("step_deg")
    if step is not None:
        check_step_deg(step, f"{where}.step_deg")
        step = float(step)
    nodes = table.get("nodes")
    if nodes is not None:
        try:
            base.with_numerics(nodes=nodes)  # the case's own check of a node count
        except InputError as exc:
            # the case loader names its own table ("[numerics] nodes"); the key is the sweep's
            text = str(exc).replace("[numerics] nodes", f"{where}.nodes")
            raise InputError(text.replace("numerics.nodes", f"{where}.nodes")) from None
    strips = table.get("strips")
    if strips is not None and (
        isinstance(strips, bool) or not isinstance(strips, int) or strips < 2 or strips % 2
    ):
        raise InputError(f"{where}.strips = {strips!r}; expected an even integer >= 2")
    film = table.get("film", "strips")
    if film not in ("strips", "2d"):
        raise InputError(f"{where}.film = {film!r}; expected 'strips' or '2d'")
    cav = table.get("cavitation")
    if cav is not None and cav not in ("jfo", "reynolds"):
        raise InputError(f"{where}.cavitation = {cav!r}; expected 'jfo' or 'reynolds'")
    return RunOptions(tuple(models), step, nodes, strips, film, cav)


def _point_case(base_data: dict[str, Any], base: Case, params: dict[str, Any]) -> Case:
    data = copy.deepcopy(base_data)
    for key, value in params.items():
        if value is None:
            continue  # a [[point]] that leaves out a key the base file leaves to its default
        _set_key(data, key, value)
    case = load_case(data)
    # a case given as a table resolves its relative paths (pressure trace, FE export) against
    # the working directory: point them at the base case's directory again
    return dataclasses.replace(case, base_dir=base.base_dir)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep file, building every point's case.

    Parameters
    ----------
    path : str or Path
        The SWEEP.toml file.

    Returns
    -------
    Sweep
        The base case, the run options and every point (ids ``p0000``...).

    Raises
    ------
    InputError
        One line naming the sweep file, the table and the key: an unreadable or invalid file,
        a missing base case, an unknown key (with close matches), a bad range, or a point whose
        case does not validate.
    """
    p = Path(path)
    label = p.name
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read sweep file ({exc.strerror})") from None
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{label}: not valid TOML ({exc})") from None
    for table in doc:
        if table not in ("sweep", "run", "parameters", "point"):
            raise InputError(
                f"{label}: [{table}] is not a table of a sweep file (expected [sweep], [run], "
                f"[parameters] or [[point]]){_close(table, ['sweep', 'run', 'parameters', 'point'])}"
            )
    head = _check_table(f"{label}: [sweep]", doc.get("sweep", {}), SWEEP_KEYS)
    case_ref = head.get("case")
    if not isinstance(case_ref, str) or not case_ref:
        raise InputError(f"{label}: [sweep] case is missing; expected the base case file's path")
    case_path = Path(case_ref)
    if not case_path.is_absolute():
        case_path = p.resolve().parent / case_path
    if not case_path.is_file():
        raise InputError(f"{label}: [sweep] case = {case_ref!r}: no such file ({case_path})")
    try:
        base = load_case(case_path)
    except InputError as exc:
        raise InputError(f"{label}: [sweep] case = {case_ref!r}: {exc}") from None
    base_data = tomllib.loads(case_path.read_text(encoding="utf-8"))
    name = head.get("name", p.stem)
    if not isinstance(name, str):
        raise InputError(f"{label}: [sweep] name = {name!r}; expected a string")
    run = _run_options(
        f"{label}: [run]", _check_table(f"{label}: [run]", doc.get("run", {}), RUN_KEYS), base
    )

    known = leaf_keys(base_data)

    def check_key(where: str, key: str, value: Any) -> None:
        try:
            _segments(key)
        except ValueError:
            raise InputError(
                f"{where}: {key!r} is not a dotted case key such as engine.rpm"
            ) from None
        if isinstance(get_key(base_data, key), dict):
            raise InputError(f"{where}: {key} is a table of the case, not a parameter")
        if key in known:
            return
        # not in the base file: an optional key (a [numerics] default) is fine if the case
        # loader accepts it; anything else is unknown
        try:
            _point_case(base_data, base, {key: value})
        except (InputError, KeyError) as exc:
            if isinstance(exc, InputError) and f"{key} =" in str(exc):
                raise InputError(f"{where}: {exc}") from None  # a known key, a bad value
            detail = f" ({exc})" if isinstance(exc, InputError) else ""
            raise InputError(
                f"{where}: unknown parameter key {key!r}, not a key of {case_path.name}"
                f"{_close(key, known)}{detail}"
            ) from None

    combos: list[dict[str, Any]] = []
    where_of: list[str] = []
    if "parameters" in doc and "point" in doc:
        raise InputError(
            f"{label}: give [parameters] (full factorial) or [[point]] tables, not both"
        )
    if "parameters" in doc:
        table = doc["parameters"]
        if not isinstance(table, dict) or not table:
            raise InputError(f"{label}: [parameters] is empty; expected at least one key to vary")
        axes: list[tuple[str, list[Any]]] = []
        for key, spec in _flatten(table):
            values = _values(f"{label}: [parameters] {key}", spec)
            check_key(f"{label}: [parameters]", key, values[0])
            axes.append((key, values))
        total = math.prod(len(v) for _, v in axes)
        if total > MAX_POINTS:
            raise InputError(
                f"{label}: [parameters] gives {total} points; expected at most {MAX_POINTS}"
            )
        keys = tuple(k for k, _ in axes)
        for combo in itertools.product(*(v for _, v in axes)):
            combos.append(dict(zip(keys, combo, strict=True)))
            where_of.append(f"{label}: [parameters]")
    elif "point" in doc:
        pts = doc["point"]
        if not isinstance(pts, list) or not pts or not all(isinstance(t, dict) for t in pts):
            raise InputError(f"{label}: point must be an array of tables ([[point]])")
        order: list[str] = []
        for j, t in enumerate(pts):
            flat = _flatten(t)
            if not flat:
                raise InputError(f"{label}: [[point]] #{j + 1} is empty")
            for key, value in flat:
                if _is_range(value):
                    raise InputError(
                        f"{label}: [[point]] #{j + 1} {key}: a point takes one value, not a range"
                    )
                check_key(f"{label}: [[point]] #{j + 1}", key, value)
                if key not in order:
                    order.append(key)
            combos.append(dict(flat))
            where_of.append(f"{label}: [[point]] #{j + 1}")
        keys = tuple(order)
        # a key a point leaves out keeps the base case's value: every row has every column
        for given in combos:
            for key in keys:
                given.setdefault(key, get_key(base_data, key))
        combos = [{k: c[k] for k in keys} for c in combos]
    else:
        raise InputError(f"{label}: no [parameters] table and no [[point]] tables; nothing to vary")

    from aetool.lubrication.simulate import choose_step

    improved = any(m != "original" for m in run.models)
    points: list[Point] = []
    width = max(4, len(str(len(combos) - 1)))
    for i, (params, where) in enumerate(zip(combos, where_of, strict=True)):
        pid = f"p{i:0{width}d}"
        try:
            case = _point_case(base_data, base, params)
        except KeyError as exc:
            raise InputError(f"{where}: cannot set {exc.args[0]} in {case_path.name}") from None
        except InputError as exc:
            shown = ", ".join(f"{k} = {v!r}" for k, v in params.items())
            raise InputError(f"{where}: point {pid} ({shown}): {exc}") from None
        if improved:
            # the improved models' step must resolve the liner's highest mode at this point's
            # speed: a check simulate makes only when the point runs, made here up front
            try:
                choose_step(case, run.step_deg)
            except InputError as exc:
                shown = ", ".join(f"{k} = {v!r}" for k, v in params.items())
                message = str(exc).replace("--step-deg", "step_deg")
                raise InputError(f"{label}: [run] point {pid} ({shown}): {message}") from None
        points.append(Point(pid, params, case))
    return Sweep(
        path=p,
        sha256=hashlib.sha256(raw).hexdigest(),
        case_path=case_path,
        case_sha256=_sha256(case_path),
        name=name,
        keys=keys,
        run=run,
        points=tuple(points),
    )


__all__ = ["Point", "RunOptions", "Sweep", "get_key", "leaf_keys", "load_sweep"]
