"""One loader for aetool's TOML configuration tables (case files, channel maps, pipeline and
bench-simulator settings).

Units are in the key names (``bore_mm``, ``peak_bar``, ``temperature_tdc_C``,
``impact_duration_ms``): a number is checked in the unit the file gives it in and returned in
SI (m, Pa, K, s, kg, Hz). Crank angles (``_deg``), speeds (``rpm``), torques (``_Nm``), gains
(``_dB``) and voltages (``_V``) are the project's own units and are kept as they are.

Every check raises :class:`aetool.errors.InputError` with one line naming the file, the table
and the key, the value and what was expected::

    case.toml: [engine] bore_mm = -125.0: expected > 0 mm
    p.toml: [highpass]: unknown key 'cutof_hz' (did you mean 'cutoff_hz'?)

A setting is declared once as a :class:`Key` (name with unit, type, range, default); the same
declaration reads the TOML table (:meth:`Table.read`) and checks a dataclass built in Python
(:func:`check_keys`), so a file and the API accept and refuse the same values.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, ClassVar

from aetool.errors import InputError

#: unit suffix of a key name → (label, factor, offset): SI value = value · factor + offset
UNITS: dict[str, tuple[str, float, float]] = {
    "m": ("m", 1.0, 0.0), "mm": ("mm", 1e-3, 0.0), "um": ("µm", 1e-6, 0.0), "L": ("L", 1e-3, 0.0),
    "Pa": ("Pa", 1.0, 0.0), "kPa": ("kPa", 1e3, 0.0), "bar": ("bar", 1e5, 0.0), "MPa": ("MPa", 1e6, 0.0),
    "GPa": ("GPa", 1e9, 0.0), "s": ("s", 1.0, 0.0), "ms": ("ms", 1e-3, 0.0), "C": ("°C", 1.0, 273.15),
    "K": ("K", 1.0, 0.0), "Hz": ("Hz", 1.0, 0.0), "hz": ("Hz", 1.0, 0.0), "kg": ("kg", 1.0, 0.0),
    "kgm3": ("kg/m³", 1.0, 0.0), "kgm2": ("kg·m²", 1.0, 0.0), "Pas": ("Pa·s", 1.0, 0.0),
    # the project's own units, kept as they are
    "deg": ("deg", 1.0, 0.0), "rpm": ("rpm", 1.0, 0.0), "Nm": ("N·m", 1.0, 0.0), "dB": ("dB", 1.0, 0.0),
    "V": ("V", 1.0, 0.0),
}  # fmt: skip


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


class _Omit:
    def __repr__(self) -> str:
        return "OMIT"


#: default of a key that must be given
REQUIRED: Any = _Required()
#: default of a key that may be left out: it is then not in :meth:`Table.read`'s result, so the
#: dataclass's own default applies
OMIT: Any = _Omit()

KINDS = (
    "number",
    "integer",
    "boolean",
    "string",
    "numbers",
    "integers",
    "pairs",
    "number_or_string",
)


def unit_of(key: str, unit: str | None = None) -> tuple[str, float, float]:
    """The unit a key's name gives its value in.

    Parameters
    ----------
    key : str
        TOML key, the unit as its last ``_``-separated part (``bore_mm``) or the whole name
        (``rpm``).
    unit : str or None
        Suffix to use instead of the name's (``"-"``: dimensionless, e.g. ``wiebe_m``); a
        word not in :data:`UNITS` is a label of its own (``"samples"``), not converted.

    Returns
    -------
    tuple of (str, float, float)
        Label, factor and offset: the SI value is ``value · factor + offset``; ``("", 1, 0)``
        for a dimensionless key.
    """
    if unit is not None and unit not in UNITS:
        return ("" if unit == "-" else unit, 1.0, 0.0)  # a label of its own ("samples")
    suffix = unit if unit is not None else key.rsplit("_", 1)[-1]
    return UNITS.get(suffix, ("", 1.0, 0.0))


@dataclass(frozen=True)
class Key:
    """One setting of a table: its TOML name (unit in the name), type, range and default.

    Attributes
    ----------
    name : str
        TOML key (``bore_mm``).
    kind : str
        One of :data:`KINDS`: ``number`` (finite float), ``integer`` (whole number),
        ``boolean``, ``string``, ``numbers``/``integers`` (lists), ``pairs`` (list of
        ``[lo, hi]``), ``number_or_string`` (a number, or one of ``choices``).
    default : Any
        Value in the key's own unit when the key is left out; :data:`REQUIRED` or
        :data:`OMIT` (left out of the result). ``None`` is a default too (not given).
    lo, hi : float or None
        Range in the key's own unit (``bore_mm > 0`` is ``lo=0, lo_open=True``).
    lo_open, hi_open : bool
        Whether the bound itself is refused.
    choices : tuple of str
        Allowed strings (``string``, ``number_or_string``).
    unit : str or None
        Unit suffix overriding the name's (``"-"`` for dimensionless names such as ``wiebe_m``).
    attr : str or None
        Dataclass field the SI value goes to; default the name without its unit.
    convert : bool
        Whether the value is converted to SI (``False``: kept in the unit of the name, as
        the bench simulator keeps ``pressure_noise_bar``).
    expected : str
        Wording of what is expected instead of the range, after ``expected`` in the message
        (``"0 < h < 0.5 (fraction of the swing)"``).
    """

    name: str
    kind: str = "number"
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    unit: str | None = None
    attr: str | None = None
    expected: str = ""
    convert: bool = True

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Key {self.name!r}: kind {self.kind!r} is not one of {KINDS}")

    @property
    def field(self) -> str:
        """Name of the dataclass field the value fills."""
        if self.attr is not None:
            return self.attr
        if self._factor() != (1.0, 0.0) and "_" in self.name:
            return self.name.rsplit("_", 1)[0]
        return self.name

    @property
    def label(self) -> str:
        """The unit label (``mm``), empty for a dimensionless key."""
        return unit_of(self.name, self.unit)[0]

    def _factor(self) -> tuple[float, float]:
        _, factor, offset = unit_of(self.name, self.unit)
        return (factor, offset) if self.convert else (1.0, 0.0)

    def to_si(self, value: Any) -> Any:
        """A checked value in SI (numbers and lists of numbers; others unchanged).

        Parameters
        ----------
        value : Any
            A value already checked (:meth:`check`), in the key's own unit.

        Returns
        -------
        Any
            The value in SI (a tuple for lists).
        """
        factor, offset = self._factor()
        if (factor, offset) == (1.0, 0.0) or isinstance(value, str) or value is None:
            return value
        if self.kind == "numbers":
            return tuple(v * factor + offset for v in value)
        if self.kind == "pairs":
            return tuple((a * factor + offset, b * factor + offset) for a, b in value)
        return value * factor + offset

    def from_si(self, value: Any) -> Any:
        """An SI value back in the key's own unit (to check a dataclass built in Python).

        Parameters
        ----------
        value : Any
            A field value in SI.

        Returns
        -------
        Any
            The value in the key's own unit, rounded to 12 significant digits (so that a
            bound given in the file's unit is met exactly).
        """
        factor, offset = self._factor()
        if (factor, offset) == (1.0, 0.0):
            return value

        def back(v: Any) -> Any:
            if not _is_number(v) or not math.isfinite(v):
                return v
            return float(f"{(v - offset) / factor:.12g}")  # 0.01 m is 10 mm, not 10.000000000000002

        if self.kind == "numbers" and isinstance(value, tuple):
            return tuple(back(v) for v in value)
        return back(value)

    def range_text(self) -> str:
        """The range as the messages word it (``> 0 mm``, ``a value in [0, 1]``).

        Returns
        -------
        str
            The wording after ``expected``; empty when the key has no range.
        """
        if self.expected:
            return self.expected
        if self.kind == "number_or_string":
            return "a number or " + " or ".join(map(repr, self.choices))
        unit = f" {self.label}" if self.label else ""
        lo, hi = self.lo, self.hi
        if lo is not None and hi is not None:
            left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
            return f"a value in {left}{lo:g}, {hi:g}{right}{unit}"
        if lo is not None:
            return f"{'>' if self.lo_open else '≥'} {lo:g}{unit}"
        if hi is not None:
            return f"{'<' if self.hi_open else '≤'} {hi:g}{unit}"
        return ""

    def in_range(self, x: float) -> bool:
        """Whether ``x`` (the key's own unit) lies in the range.

        Parameters
        ----------
        x : float
            A value in the key's own unit.

        Returns
        -------
        bool
            ``True`` inside the range (or when there is none).
        """
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        return not (self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi))

    def check(self, value: Any) -> Any:
        """``value`` (the key's own unit) checked; returns it normalised (integral floats of an
        ``integer`` key as int, lists as tuples).

        Parameters
        ----------
        value : Any
            The value as given, in the key's own unit.

        Returns
        -------
        Any
            The value normalised: an ``int`` for ``integer``, a ``float`` for ``number``, tuples for lists.

        Raises
        ------
        ValueError
            With the expectation (``expected > 0 mm``); :meth:`Table.error` words the line.
        """
        kind = self.kind
        if value is None and self.default is None:
            return None
        if kind == "boolean":
            if not isinstance(value, bool):
                raise ValueError("expected true or false")
            return value
        if kind == "string":
            if not isinstance(value, str):
                raise ValueError("expected a string")
            if self.choices and value not in self.choices:
                raise ValueError(f"expected one of {', '.join(repr(c) for c in self.choices)}")
            return value
        if kind == "number_or_string":
            if isinstance(value, str):
                if value not in self.choices:
                    raise ValueError(f"expected {self.range_text()}")
                return value
            return self._number(value, f"expected {self.range_text()}")
        if kind == "number":
            return self._number(value)
        if kind == "integer":
            return self._integer(value)
        if not isinstance(value, list | tuple):
            raise ValueError(f"expected a list ({self._list_text()})")
        if kind == "numbers":
            return tuple(self._number(v) for v in value)
        if kind == "integers":
            return tuple(self._integer(v) for v in value)
        pairs = []
        for w in value:
            if not isinstance(w, list | tuple) or len(w) != 2:
                raise ValueError(f"expected a list of [lo, hi] pairs{self._unit_text()}")
            lo, hi = self._number(w[0]), self._number(w[1])
            if not lo < hi:
                raise ValueError(f"[{lo:g}, {hi:g}]{self._unit_text()}: expected lo < hi")
            pairs.append((lo, hi))
        return tuple(pairs)

    def _unit_text(self) -> str:
        return f" {self.label}" if self.label else ""

    def _list_text(self) -> str:
        return {
            "numbers": "of numbers",
            "integers": "of whole numbers",
            "pairs": "of [lo, hi] pairs",
        }[self.kind] + (f" in {self.label}" if self.label else "")

    def _number(self, value: Any, wording: str = "") -> float:
        if not _is_number(value) or not math.isfinite(value):
            rng = self.range_text()
            raise ValueError(wording or ("expected a finite number" + (f" ({rng})" if rng else "")))
        if not self.in_range(value):
            raise ValueError(f"expected {self.range_text()}")
        return float(value)

    def _integer(self, value: Any) -> int:
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            rng = self.range_text()
            raise ValueError("expected a whole number" + (f" ({rng})" if rng else ""))
        if not self.in_range(value):
            raise ValueError(f"expected {self.range_text()}")
        return value


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _suggest(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def setting_error(where: str, table: str, key: str, value: Any, why: str) -> InputError:
    """The one-line error of a bad setting.

    Parameters
    ----------
    where : str
        The file (or what the text is, ``"channel map"``); empty: not said.
    table : str
        TOML table name without brackets (``engine``, ``channels.ae``).
    key : str
        The key.
    value : Any
        The value as given.
    why : str
        What was expected (``expected > 0 mm``).

    Returns
    -------
    InputError
        ``"<where>: [<table>] <key> = <value>: <why>"``.
    """
    head = f"{where}: " if where else ""
    return InputError(f"{head}[{table}] {key} = {value!r}: {why}")


def check_keys(obj: Any, table: str, keys: Sequence[Key]) -> None:
    """Check a dataclass built in Python against the keys that declare its fields.

    Parameters
    ----------
    obj : Any
        The dataclass instance (SI values in the fields named by :attr:`Key.field`).
    table : str
        The TOML table the fields come from, for the message.
    keys : sequence of Key
        The declarations.

    Raises
    ------
    InputError
        ``[table] key = value: expected …`` (the value in the key's own unit).
    """
    for key in keys:
        value = key.from_si(getattr(obj, key.field))
        try:
            key.check(value)
        except ValueError as exc:
            raise setting_error("", table, key.name, _shown(value), str(exc)) from None


def _shown(value: Any) -> Any:
    """A value as a message shows it: floats rounded off their unit conversion's last bits."""
    if isinstance(value, float) and math.isfinite(value) and value != 0:
        return float(f"{value:.12g}")
    return value


class Checked:
    """Base of a settings dataclass whose fields are declared by keys: after construction
    every field is checked (:func:`check_keys`) against the keys, under the table's name.

    A subclass names both, ``class Oil(Checked, table="oil", keys=OIL_KEYS)``, or gives
    each field its key: ``viscosity: float = field(metadata={"key": Key("viscosity_Pas")})``.
    """

    TABLE: ClassVar[str] = ""
    KEYS: ClassVar[tuple[Key, ...]] = ()

    def __init_subclass__(cls, table: str = "", keys: tuple[Key, ...] = (), **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if table:
            cls.TABLE, cls.KEYS = table, keys

    @classmethod
    def keys(cls) -> tuple[Key, ...]:
        """The keys that declare the fields.

        Returns
        -------
        tuple of Key
            ``KEYS`` as given to the class, else each field's ``metadata["key"]`` (its
            :attr:`Key.attr` set to the field's name).
        """
        if not cls.KEYS:
            cls.KEYS = tuple(
                replace(f.metadata["key"], attr=f.name)
                for f in fields(cls)  # type: ignore[arg-type]
                if "key" in f.metadata
            )
        return cls.KEYS

    def __post_init__(self) -> None:
        """Check the fields (see :func:`check_keys`)."""
        check_keys(self, self.TABLE, self.keys())


class Table:
    """A TOML table being read: typed, unit-aware getters that record which keys were read,
    so that :meth:`done` refuses the unknown (misspelt) ones.

    Parameters
    ----------
    data : Any
        The table as ``tomllib`` gives it (a dict; anything else is refused).
    name : str
        Its name without brackets (``engine``, ``channels.ae``, ``ring_pack.rings[0]``).
    where : str
        The file (or what the text is), first in every message.
    """

    def __init__(self, data: Any, name: str, where: str = "") -> None:
        self.where = where
        self.name = name
        if not isinstance(data, Mapping):
            raise InputError(f"{self._head()}[{name}]: expected a table, got {data!r}")
        self.data: Mapping[str, Any] = data
        self.used: set[str] = set()

    def _head(self) -> str:
        return f"{self.where}: " if self.where else ""

    def error(self, key: str, value: Any, why: str) -> InputError:
        """The one-line error of ``key = value`` in this table (see :func:`setting_error`).

        Parameters
        ----------
        key : str
            The key that is wrong.
        value : Any
            Its value as given.
        why : str
            What was expected.

        Returns
        -------
        InputError
            ``<file>: [<table>] <key> = <value>: <why>``.
        """
        return setting_error(self.where, self.name, key, value, why)

    def has(self, key: str) -> bool:
        """Whether the table gives ``key``.

        Parameters
        ----------
        key : str
            The key looked for.

        Returns
        -------
        bool
            ``True`` when the key is in the table.
        """
        return key in self.data

    def raw(self, key: str, default: Any = REQUIRED) -> Any:
        """The value as given (marks the key as known); ``default`` when left out.

        Parameters
        ----------
        key : str
            The key to read.
        default : Any
            Returned when the key is left out; :data:`REQUIRED`: the key must be given.

        Returns
        -------
        Any
            The value as ``tomllib`` gave it, or ``default``.

        Raises
        ------
        InputError
            The key is left out and required.
        """
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is REQUIRED:
            raise InputError(
                f"{self._head()}[{self.name}]: missing key {key!r}; add it to the table"
            )
        return default

    def get(self, key: Key) -> Any:
        """One declared key: checked in its own unit, returned in SI (or ``OMIT``).

        Parameters
        ----------
        key : Key
            The declaration.

        Returns
        -------
        Any
            The value in SI; the key's default (in SI) when left out, or :data:`OMIT`.
        """
        value = self.raw(key.name, key.default)
        if value is OMIT:
            return OMIT
        if key.name not in self.data:
            return key.to_si(value)  # a default is taken as valid
        try:
            return key.to_si(key.check(value))
        except ValueError as exc:
            raise self.error(key.name, value, str(exc)) from None

    def read(self, keys: Sequence[Key]) -> dict[str, Any]:
        """Every declared key: ``{field: SI value}``, the left-out ``OMIT`` keys not included.

        Parameters
        ----------
        keys : sequence of Key
            The declarations.

        Returns
        -------
        dict
            ``{field name: SI value}``.
        """
        out = {}
        for key in keys:
            value = self.get(key)
            if value is not OMIT:
                out[key.field] = value
        return out

    def number(self, name: str, default: Any = REQUIRED, **spec: Any) -> Any:
        """A number key (``Key(name, "number", default, **spec)``), in SI.

        Parameters
        ----------
        name : str
            The key (unit in the name).
        default : Any
            Value in the key's unit when left out; :data:`REQUIRED` by default.
        **spec
            Further :class:`Key` fields (``lo``, ``hi``, ``lo_open``, ...).

        Returns
        -------
        Any
            The number in SI, or :data:`OMIT`.
        """
        return self.get(Key(name, "number", default, **spec))

    def table(self, name: str, default: Any = REQUIRED) -> Table:
        """A sub-table (``[ring_pack]`` of a case, ``[channels.<name>]``).

        Parameters
        ----------
        name : str
            The sub-table's key.
        default : Any
            Used when it is left out (e.g. ``{}``); :data:`REQUIRED` by default.

        Returns
        -------
        Table
            The sub-table, named ``<table>.<name>``.
        """
        return Table(
            self.raw(name, default), f"{self.name}.{name}" if self.name else name, self.where
        )

    def tables(self, name: str) -> list[Table]:
        """An array of tables (``[[ring_pack.rings]]``), at least one.

        Parameters
        ----------
        name : str
            The array's key.

        Returns
        -------
        list of Table
            One table per element, named ``<table>.<name>[i]``.
        """
        value = self.raw(name)
        if not isinstance(value, list) or not value:
            raise self.error(
                name, value, f"expected a non-empty array of tables ([[{self.name}.{name}]])"
            )
        return [Table(v, f"{self.name}.{name}[{i}]", self.where) for i, v in enumerate(value)]

    def done(self) -> None:
        """Refuse the keys no getter asked for.

        Raises
        ------
        InputError
            ``[table]: unknown key 'x' (did you mean 'y'?)``.
        """
        extra = sorted(set(self.data) - self.used)
        if extra:
            known = sorted(self.used)
            raise InputError(
                f"{self._head()}[{self.name}]: unknown key {extra[0]!r}{_suggest(extra[0], known)} "
                f"(expected one of {', '.join(known)})"
            )

    def build(self, cls: Any, keys: Sequence[Key], **more: Any) -> Any:
        """``cls(**read(keys), **more)`` with the table checked complete; an error of ``cls``'s
        own cross-field checks gets the file in front.

        Parameters
        ----------
        cls : type
            The dataclass.
        keys : sequence of Key
            The table's declarations.
        **more
            Further constructor arguments (fields read on their own).

        Returns
        -------
        Any
            The instance.
        """
        values = self.read(keys)
        self.done()
        try:
            return cls(**values, **more)
        except InputError as exc:
            if self.where and not str(exc).startswith(self.where):
                raise InputError(f"{self.where}: {exc}") from None
            raise


class Document(Table):
    """A whole TOML file: its top-level tables, checked against the known ones.

    Parameters
    ----------
    text : str
        The TOML text.
    where : str
        The file (or what the text is) for the messages.
    tables : iterable of str
        Known top-level table names; any other is refused by :meth:`done`.
    """

    def __init__(self, text: str | Mapping[str, Any], where: str, tables: Iterable[str]) -> None:
        data = parse_toml(text, where) if isinstance(text, str) else text
        super().__init__(data, "", where)
        self.known_tables = tuple(tables)

    def table(self, name: str, default: Any = REQUIRED) -> Table:
        """A top-level table; ``default`` (e.g. ``{}``) when left out, else it is required.

        Parameters
        ----------
        name : str
            The table's name.
        default : Any
            Used when the table is left out (e.g. ``{}``); :data:`REQUIRED`: the table must be given.

        Returns
        -------
        Table
            The table.
        """
        self.used.add(name)
        if name not in self.data:
            if default is REQUIRED:
                raise InputError(f"{self._head()}[{name}] table is missing")
            return Table(default, name, self.where)
        return Table(self.data[name], name, self.where)

    def done(self) -> None:
        """Refuse unknown top-level tables (with a close match)."""
        extra = sorted(set(self.data) - set(self.known_tables))
        if extra:
            raise InputError(
                f"{self._head()}unknown table [{extra[0]}]{_suggest(extra[0], self.known_tables)} "
                f"(expected {', '.join(sorted(self.known_tables))})"
            )


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """TOML text as a dict.

    Parameters
    ----------
    text : str
        The TOML.
    where : str
        The file (or what it is) for the message.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    InputError
        ``<where>: not valid TOML (<parser's message>)``.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from None


def read_text(path: str | Path, what: str) -> str:
    """A configuration file's text (UTF-8).

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it is, for the message (``"channel map"``, ``"case file"``).

    Returns
    -------
    str
        Its text.

    Raises
    ------
    InputError
        The file cannot be read or is not UTF-8.
    """
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path}: {what} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None


__all__ = [
    "OMIT",
    "REQUIRED",
    "UNITS",
    "Document",
    "Key",
    "Table",
    "check_keys",
    "parse_toml",
    "read_text",
    "setting_error",
    "unit_of",
]
