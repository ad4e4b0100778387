"""A small TOML writer for case dicts (tables, arrays of tables, scalars, lists of scalars).

Used to keep a case given as a dict self-describing in RUN.h5 in the same text form as a file.
"""

from __future__ import annotations

import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: dict[str, Any], prefix: str = "") -> str:
    """TOML text of a nested dict (the case file stored in RUN.h5, re-readable by tomllib).

    Parameters
    ----------
    data : dict
        Keys to scalars, lists, dicts (tables) or lists of dicts (arrays of tables).
    prefix : str
        Dotted name of the enclosing table, for nested tables' headers (``""`` at the top).

    Returns
    -------
    str
        The TOML document: plain keys first, then each table under its ``[header]``.
    """
    lines: list[str] = []
    tables: list[tuple[str, Any]] = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_value(v)}")
    out = "\n".join(lines)
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            body = dumps(v, name + ".")
            out += f"\n\n[{name}]\n{body}" if out or prefix else f"[{name}]\n{body}"
        else:
            for item in v:
                out += f"\n\n[[{name}]]\n" + dumps(item, name + ".")
    return out.strip("\n") + ("\n" if not prefix else "")
