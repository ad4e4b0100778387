"""A tiny sweep of the shipped 1800 rpm / 40 N·m case: six points of about half a second each."""

from __future__ import annotations

import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BASE_CASE = REPO / "simulations" / "qch1125_1800rpm_40Nm.toml"

# coarse crank step and few nodes: each point is a real cycle of the original model, fast
TINY_SWEEP = """\
[sweep]
case = "../case/base.toml"
name = "tiny"

[run]
model = "original"
step_deg = 2.0
nodes = 41

[parameters]
engine.rpm = [1000, 1800]
"oil.viscosity_Pas" = {start = 0.06, stop = 0.10, num = 3}
"""


def make_sweep(root: Path, text: str = TINY_SWEEP, name: str = "tiny.toml") -> Path:
    """Write a sweep file at root/sweeps/<name> whose case is root/case/base.toml."""
    (root / "case").mkdir(exist_ok=True)
    if not (root / "case" / "base.toml").exists():
        shutil.copy(BASE_CASE, root / "case" / "base.toml")
    (root / "sweeps").mkdir(exist_ok=True)
    path = root / "sweeps" / name
    path.write_text(text, encoding="utf-8")
    return path
