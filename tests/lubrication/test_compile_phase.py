"""A cold numba cache is announced as a compile phase, before the progress bar starts timing.

Without it the kernels compile inside the first bar update, and the bar's first rate predicts
an hour for a run of seconds. Each run is a fresh process with its own numba cache folder:
the first compiles from scratch (about 25 s of CPU), the second loads what the first saved.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

SCRIPT = "import sys; from aetool.cli import main; sys.exit(main(sys.argv[1:]))"
COMPILE_LINE = "compiling kernels (first run only)"
BAR = "simulate original:"


def _simulate(case_path, out, cache_dir):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "AETOOL_PROGRESS": "1"}
    env.pop("AETOOL_NO_JIT", None)
    # 0.05° steps, 201 nodes: about 5 s of stepping on a quiet machine (0.1° and 101 nodes
    # took 1.4 s, too close to the 1 s after which the bar appears)
    args = ["simulate", str(case_path), "--step-deg", "0.05", "--nodes", "201"]
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, *args, "-o", str(out), "--force", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stderr


def _remaining_s(bar_text: str) -> list[int]:
    """The ETAs a tqdm bar printed (``[elapsed<remaining, rate]``), in seconds."""
    out = []
    for m in re.finditer(r"<(?:(\d+):)?(\d+):(\d+),", bar_text):
        h, mm, ss = (int(g) if g else 0 for g in m.groups())
        out.append(3600 * h + 60 * mm + ss)
    return out


# a cold compile is 25-30 s of CPU: 64-83 s of wall time on a shared, loaded machine
@pytest.mark.slow
def test_cold_cache_compiles_before_the_bar_and_warm_cache_is_silent(tmp_path, case_path):
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    cold = _simulate(case_path, tmp_path / "a.h5", cache)
    assert cold.count(COMPILE_LINE) == 1, cold[-2000:]
    assert BAR in cold, cold[-2000:]
    start = cold.index(COMPILE_LINE)
    assert start < cold.index(BAR)
    # the compile line is finished (with its duration) before the bar draws
    assert re.search(
        r"compiling kernels \(first run only\) for original \.\.\. done in \d+ s\n", cold
    )
    # the bar times stepping only: its estimates stay near the few seconds the run takes
    etas = _remaining_s(cold[cold.index(BAR) :])
    assert etas and max(etas) < 120, etas
    assert any(cache.rglob("*.nbi")), "numba saved no cache index"

    warm = _simulate(case_path, tmp_path / "b.h5", cache)
    assert COMPILE_LINE not in warm, warm[-2000:]
    assert BAR in warm
