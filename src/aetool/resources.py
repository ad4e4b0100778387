"""Where the bundled data lives: bench samples and case files.

In a source checkout (or an editable install) they are the repository's
``acquisition_formats/samples`` and ``simulations`` folders; a wheel installs copies under
``<prefix>/share/aetool/``. ``AETOOL_SAMPLES`` / ``AETOOL_SIMULATIONS`` override both.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from aetool.errors import InputError

_REPO = Path(__file__).resolve().parents[2]


def _find(env: str, repo_rel: str, share: str, pattern: str) -> Path:
    candidates = []
    if os.environ.get(env):
        candidates.append(Path(os.environ[env]))
    candidates += [_REPO / repo_rel, Path(sys.prefix) / "share" / "aetool" / share]
    for folder in candidates:
        if folder.is_dir() and any(folder.glob(pattern)):
            return folder
    raise InputError(f"bundled {share} not found (looked in {', '.join(map(str, candidates))}); set {env}")


def samples_dir() -> Path:
    """Folder of the bundled bench-simulator samples (``qch1125_<rpm>rpm_<torque>Nm.*``)."""
    return _find("AETOOL_SAMPLES", "acquisition_formats/samples", "samples", "qch1125_*")


def simulations_dir() -> Path:
    """Folder of the bundled case files (``qch1125_<rpm>rpm_<torque>Nm.toml``)."""
    return _find("AETOOL_SIMULATIONS", "simulations", "simulations", "qch1125_*.toml")
