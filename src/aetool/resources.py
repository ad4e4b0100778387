"""Where the bundled data lives: bench samples, case files and the pipeline template.

In a source checkout (or an editable install) the samples and case files are the repository's
``acquisition_formats/samples`` and ``simulations`` folders; a wheel installs copies under
``<prefix>/share/aetool/``. ``AETOOL_SAMPLES`` / ``AETOOL_SIMULATIONS`` override both.

The pipeline template (every key of ``aetool process --config`` with its default, unit and
meaning) is package data, ``aetool/data/pipeline.toml``, read through :mod:`importlib.resources`
so that it is found wherever the package is installed. It is the only copy; documentation
points to it (``docs/files.md``, "Pipeline TOML").
"""

from __future__ import annotations

import os
import sys
from importlib import resources
from pathlib import Path

from aetool.errors import InputError

_REPO = Path(__file__).resolve().parents[2]

#: the pipeline template, relative to the ``aetool`` package
PIPELINE_TEMPLATE = "data/pipeline.toml"


def _find(env: str, repo_rel: str, share: str, pattern: str) -> Path:
    candidates = []
    if os.environ.get(env):
        candidates.append(Path(os.environ[env]))
    candidates += [_REPO / repo_rel, Path(sys.prefix) / "share" / "aetool" / share]
    for folder in candidates:
        if folder.is_dir() and any(folder.glob(pattern)):
            return folder
    raise InputError(
        f"bundled {share} not found (looked in {', '.join(map(str, candidates))}); set {env}"
    )


def samples_dir() -> Path:
    """Folder of the bundled bench-simulator samples.

    Looked for in ``$AETOOL_SAMPLES``, then the source tree's ``acquisition_formats/samples``,
    then ``<prefix>/share/aetool/samples`` (a wheel install).

    Returns
    -------
    pathlib.Path
        The first of those folders that holds ``qch1125_<rpm>rpm_<torque>Nm.*`` files
        (recording, channel map and ground truth per operating point).

    Raises
    ------
    InputError
        None of the folders holds the samples; the message lists where it looked.
    """
    return _find("AETOOL_SAMPLES", "acquisition_formats/samples", "samples", "qch1125_*")


def simulations_dir() -> Path:
    """Folder of the bundled case files.

    Looked for in ``$AETOOL_SIMULATIONS``, then the source tree's ``simulations``, then
    ``<prefix>/share/aetool/simulations`` (a wheel install).

    Returns
    -------
    pathlib.Path
        The first of those folders that holds ``qch1125_<rpm>rpm_<torque>Nm.toml`` case files.

    Raises
    ------
    InputError
        None of the folders holds case files; the message lists where it looked.
    """
    return _find("AETOOL_SIMULATIONS", "simulations", "simulations", "qch1125_*.toml")


def pipeline_template_path() -> Path:
    """Path of the shipped pipeline template (``aetool/data/pipeline.toml``).

    Returns
    -------
    pathlib.Path
        The installed file: every ``aetool process --config`` key with its default value,
        unit and meaning. Loading it gives the built-in defaults.
    """
    return Path(str(resources.files("aetool").joinpath(PIPELINE_TEMPLATE)))


def pipeline_template() -> str:
    """Text of the shipped pipeline template, to copy and edit.

    Returns
    -------
    str
        The TOML text of ``aetool/data/pipeline.toml`` (UTF-8), as
        ``aetool process --print-default-config`` prints it.
    """
    return resources.files("aetool").joinpath(PIPELINE_TEMPLATE).read_text(encoding="utf-8")
