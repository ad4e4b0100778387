"""Helpers of the batch tests: small bench-simulator recordings and a store comparison."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import h5py

from aetool.store import compare_stores

# attributes that hold the time of the write (and the generation counter of a whole store)
TIMES = ("ingested_at", "processed_at", "created")


def cli(*argv) -> tuple[int, str, str]:
    """Run ``aetool`` in this process: (exit code, stdout, stderr)."""
    from aetool.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse usage errors
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


#: operating points of the simulated recordings: two speeds, two loads (the shipped cases')
POINTS = ((1800, 40), (1800, 10), (1000, 40), (1000, 10))


def make_recordings(root: Path, n: int, cycles: int = 2) -> list[Path]:
    """n simulated CSV recordings (1 MHz AE; a crank wheel with ±10 % tooth-amplitude
    modulation and a glitch pulse per revolution; a 20 rpm/s speed ramp) with their channel
    maps and truth files beside them, at the operating points of :data:`POINTS` in turn."""
    paths = []
    for i in range(n):
        rpm, torque = POINTS[i % len(POINTS)]
        path = root / f"rec{i}.csv"
        code, _, err = cli(
            "synth",
            "-o",
            path,
            "--cycles",
            cycles,
            "--fs",
            "1e6",
            "--seed",
            i,
            "--rpm",
            rpm,
            "--torque",
            torque,
            "--tooth-modulation",
            "0.1",
            "--glitches-per-rev",
            "1",
            "--ramp",
            "20",
        )
        assert code == 0, err
        paths.append(path)
    return paths


def _no_time(value):
    text = value.decode() if isinstance(value, bytes) else value
    if not isinstance(text, str) or not text.startswith("["):
        return value
    try:
        entries = json.loads(text)
    except ValueError:
        return value
    if isinstance(entries, list):
        for entry in entries:
            if isinstance(entry, dict):
                entry.pop("time", None)
    return json.dumps(entries, sort_keys=True)


def same_stores(a: Path, b: Path, generations: bool = True) -> str | None:
    """The first difference between two stores' recordings, other than the write times (the
    history's ``time``, ``ingested_at``); ``None`` when identical."""
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ra, rb = fa["recordings"], fb["recordings"]
        if list(ra) != list(rb):
            return f"recordings {list(ra)} != {list(rb)}"
        for rid in ra:
            ga, gb = ra[rid], rb[rid]
            skip = set(TIMES) | ({"generation"} if not generations else set())
            keys_a = sorted(k for k in ga.attrs if k not in skip)
            keys_b = sorted(k for k in gb.attrs if k not in skip)
            if keys_a != keys_b:
                return f"{rid}: attributes {keys_a} != {keys_b}"
            for key in keys_a:
                if ga.attrs.get_id(key).dtype != gb.attrs.get_id(key).dtype:
                    return f"{rid}: attribute {key} type differs"
                va, vb = _no_time(ga.attrs[key]), _no_time(gb.attrs[key])
                if str(va) != str(vb):
                    return f"{rid}: attribute {key}: {va!r} != {vb!r}"
            if list(ga) != list(gb):
                return f"{rid}: members {list(ga)} != {list(gb)}"
            problem = compare_stores(ga["channels"], gb["channels"], f"/recordings/{rid}/channels")
            if problem:
                return problem
            if "processed" in ga:
                problem = _same_processed(
                    ga["processed"], gb["processed"], f"/recordings/{rid}/processed"
                )
                if problem:
                    return problem
    return None


def _same_processed(a: h5py.Group, b: h5py.Group, where: str) -> str | None:
    if list(a) != list(b):
        return f"{where}: members {list(a)} != {list(b)}"
    for key in a.attrs:
        if key in TIMES:
            continue
        if key not in b.attrs or str(_no_time(a.attrs[key])) != str(_no_time(b.attrs[key])):
            return f"{where}: attribute {key} differs"
    if sorted(a.attrs) != sorted(b.attrs):
        return f"{where}: attributes differ"
    for name in a:
        x, y = a[name], b[name]
        if isinstance(x, h5py.Group):
            problem = _same_processed(x, y, f"{where}/{name}")
            if problem:
                return problem
        elif x[()].tobytes() != y[()].tobytes() or x.dtype != y.dtype:
            return f"{where}/{name}: data differ"
        else:
            for key in x.attrs:
                if str(_no_time(x.attrs[key])) != str(_no_time(y.attrs.get(key))):
                    return f"{where}/{name}: attribute {key} differs"
    return None


def started_at(seconds: float) -> float:
    """A task that notes when it started (wall-clock time [s]) and then works ``seconds``."""
    import time

    start = time.time()
    time.sleep(seconds)
    return start


def worker_environment(names: tuple[str, ...]) -> dict[str, str | None]:
    """The values of environment variables in the process it runs in."""
    import os

    return {name: os.environ.get(name) for name in names}
