"""The names that address things inside a store: recording ids and channel names.

A name becomes one HDF5 link name under ``/recordings`` or ``/recordings/<id>/channels``, so it
must never be read as a path: ``"/recordings"`` would address the root's own group, ``"a/b"`` a
nested group, ``".."`` nothing h5py can create. Every name that comes from outside (``--id``,
a file stem, a channel map, a source file's channel list) passes :func:`check_name` before the
store is touched.

The character set (also in ``acquisition_formats/HDF5_LAYOUT.md``): 1 to 128 printable Unicode
characters (:meth:`str.isprintable`: no NUL, no control characters, no tab or newline; a blank
is allowed) except ``/`` and ``\\``; not starting with ``.`` or a blank and not ending with a
blank. ``qch1125_1800rpm_40Nm``, ``AE 1``, ``Körperschall`` and ``p_cyl[bar]`` are names;
``""``, ``"."``, ``".."``, ``".hidden"``, ``"a/b"`` and ``"x\\0y"`` are not.
"""

from __future__ import annotations

from aetool.errors import InputError

#: longest name in characters (HDF5 has no limit; a name is also a column in tables and logs)
MAX_NAME_CHARS = 128
#: characters never allowed, whatever else is printable: HDF5's path separator and its
#: Windows look-alike (a name is also a file name when products are exported)
FORBIDDEN = "/\\"


def name_problem(name: object) -> str | None:
    """What is wrong with ``name`` as a recording id or channel name.

    Parameters
    ----------
    name : object
        The candidate; anything but a str is wrong.

    Returns
    -------
    str or None
        A phrase for an error message (``"is empty"``, ``"contains '/' ..."``), or None when
        the name is valid.
    """
    if not isinstance(name, str):
        return f"expected text, got {type(name).__name__}"
    if not name:
        return "is empty"
    if "\x00" in name:
        return "contains a NUL character"
    if len(name) > MAX_NAME_CHARS:
        return f"is {len(name)} characters long (at most {MAX_NAME_CHARS})"
    bad = sorted({c for c in name if c in FORBIDDEN})
    if bad:
        return f"contains {' and '.join(repr(c) for c in bad)} (a name is not a path)"
    if name in (".", ".."):
        return "is a path component, not a name"
    if name.startswith("."):
        return "starts with '.'"
    if not name.isprintable():
        unprintable = next(c for c in name if not c.isprintable())
        return f"contains the unprintable character U+{ord(unprintable):04X}"
    if name != name.strip():
        return "starts or ends with a blank"
    return None


def check_name(name: object, what: str) -> str:
    """``name`` if it is a valid recording id or channel name, else :class:`InputError`.

    Parameters
    ----------
    name : object
        The candidate name.
    what : str
        Where it came from, for the message: ``"--id"``, ``"channel map [channels.x]"``,
        ``"data.csv: channel"``.

    Returns
    -------
    str
        ``name``, unchanged.
    """
    problem = name_problem(name)
    if problem is not None:
        raise InputError(
            f"{what} {name!r}: {problem}; a recording id or channel name is 1–{MAX_NAME_CHARS} printable "
            "characters without '/' or '\\', not starting with '.'"
        )
    return name  # type: ignore[return-value]


def is_valid_name(name: object) -> bool:
    """Whether ``name`` passes :func:`check_name`.

    Parameters
    ----------
    name : object
        The candidate recording id or channel name.

    Returns
    -------
    bool
        True for a valid name (see the module docstring for the rules).
    """
    return name_problem(name) is None
