"""The one TOML table loader: units in key names to SI, and every bad key or value a one-line
error naming the file, the table and the key."""

from __future__ import annotations

import math

import pytest

from aetool.config import OMIT, Document, Key, Table, check_keys, unit_of
from aetool.errors import InputError

KEYS = (
    Key("bore_mm", lo=0.0, lo_open=True),
    Key("peak_bar", lo=1.0, hi=400.0),
    Key("temperature_C", lo=-30.0, hi=350.0),
    Key("delay_ms", default=0.8),
    Key("speed_rpm", default=OMIT),
    Key("nodes", "integer", 201, lo=11, hi=100001),
    Key("mode", "string", "soft", choices=("soft", "hard")),
    Key("angles_deg", "numbers", OMIT, lo=0.0, hi=720.0, hi_open=True),
)


def _read(body: str, where: str = "run.toml") -> dict:
    doc = Document("[engine]\n" + body, where, ("engine",))
    doc.done()
    table = doc.table("engine")
    values = table.read(KEYS)
    table.done()
    return values


def test_units_in_key_names_become_si():
    v = _read("bore_mm = 125\npeak_bar = 86.0\ntemperature_C = 140.0\n")
    assert v["bore"] == pytest.approx(0.125)
    assert v["peak"] == pytest.approx(86e5)
    assert v["temperature"] == pytest.approx(413.15)
    assert v["delay"] == pytest.approx(0.8e-3)  # a default in the key's unit, converted too
    assert "speed_rpm" not in v  # OMIT: left to the dataclass default
    assert v["nodes"] == 201 and v["mode"] == "soft"
    # the project's own units are kept
    assert unit_of("speed_rpm")[1:] == (1.0, 0.0) and unit_of("angle_deg")[1:] == (1.0, 0.0)
    assert unit_of("wiebe_m", "-") == ("", 1.0, 0.0)


def test_integral_float_and_lists():
    v = _read(
        "bore_mm = 1\npeak_bar = 2\ntemperature_C = 3\nnodes = 301.0\nangles_deg = [0, 360.5]\n"
    )
    assert v["nodes"] == 301 and isinstance(v["nodes"], int)
    assert v["angles_deg"] == (0.0, 360.5)


GOOD = "bore_mm = 125\npeak_bar = 86.0\ntemperature_C = 140.0\n"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "peak_bar = 86.0\ntemperature_C = 140.0\n",
            "run.toml: [engine]: missing key 'bore_mm'; add it to the table",
        ),
        (
            GOOD + "bore_m = 1\n",
            "run.toml: [engine]: unknown key 'bore_m' (did you mean 'bore_mm'?)",
        ),
        (
            "bore_mm = -1\npeak_bar = 86.0\ntemperature_C = 140.0\n",
            "run.toml: [engine] bore_mm = -1: expected > 0 mm",
        ),
        (
            "bore_mm = nan\npeak_bar = 86.0\ntemperature_C = 140.0\n",
            "run.toml: [engine] bore_mm = nan: expected a finite number",
        ),
        (
            'bore_mm = "big"\npeak_bar = 86.0\ntemperature_C = 140.0\n',
            "run.toml: [engine] bore_mm = 'big': expected a finite number",
        ),
        (
            "bore_mm = 1\npeak_bar = 500\ntemperature_C = 1\n",
            "run.toml: [engine] peak_bar = 500: expected a value in [1, 400] bar",
        ),
        (GOOD + "nodes = 20.5\n", "run.toml: [engine] nodes = 20.5: expected a whole number"),
        (GOOD + "nodes = true\n", "run.toml: [engine] nodes = True: expected a whole number"),
        (
            GOOD + 'mode = "medium"\n',
            "run.toml: [engine] mode = 'medium': expected one of 'soft', 'hard'",
        ),
        (
            GOOD + "angles_deg = [0, 720]\n",
            "run.toml: [engine] angles_deg = [0, 720]: expected a value in [0, 720) deg",
        ),
        (
            GOOD + "angles_deg = 5\n",
            "run.toml: [engine] angles_deg = 5: expected a list (of numbers in deg)",
        ),
    ],
)
def test_bad_values_are_one_line_naming_file_table_and_key(body, message):
    with pytest.raises(InputError) as info:
        _read(body)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(message), text


def test_bad_documents():
    with pytest.raises(InputError, match=r"^x.toml: not valid TOML"):
        Document("[engine\n", "x.toml", ("engine",))
    doc = Document("[engnie]\nbore_mm = 1\n", "x.toml", ("engine", "oil"))
    with pytest.raises(
        InputError, match=r"^x.toml: unknown table \[engnie\] \(did you mean 'engine'\?\)"
    ):
        doc.done()
    with pytest.raises(InputError, match=r"^x.toml: \[engine\] table is missing"):
        doc.table("engine")
    with pytest.raises(InputError, match=r"^x.toml: \[oil\]: expected a table"):
        Table(5, "oil", "x.toml")


def test_a_dataclass_is_checked_by_the_same_keys():
    from dataclasses import dataclass

    @dataclass
    class Engine:
        bore: float
        peak: float
        temperature: float

    keys = KEYS[:3]
    check_keys(Engine(0.125, 86e5, 413.15), "engine", keys)
    with pytest.raises(InputError, match=r"^\[engine\] bore_mm = -125.0: expected > 0 mm$"):
        check_keys(Engine(-0.125, 86e5, 413.15), "engine", keys)
    # at a bound given in the file's unit, the SI value round-trips without a spurious refusal
    check_keys(Engine(0.125, 400e5, 350.0 + 273.15), "engine", keys)
    with pytest.raises(InputError, match=r"temperature_C = 350.01"):
        check_keys(Engine(0.125, 1e5, 350.01 + 273.15), "engine", keys)
    assert math.isclose(KEYS[2].from_si(273.15), 0.0, abs_tol=1e-12)
    # 7.85 mm read from a file is 7.85e-3 m, which divides back to 7.849999999999999 mm
    clearance = Key("piston_clearance_mm", lo=7.85, hi=10.0)
    si = clearance.to_si(clearance.check(7.85))
    assert si / 1e-3 < 7.85 and clearance.from_si(si) == 7.85
    assert clearance.check(clearance.from_si(si)) == 7.85
