"""The ``--workers`` / ``--scheduler`` / ``--resume`` options of the batch commands.

``aetool ingest``, ``process`` and ``validate`` take them with the rules of a sweep
(:mod:`aetool.campaign.cluster`): N > 1 local single-threaded worker processes, an existing
cluster by address, or this process.
"""

from __future__ import annotations

import argparse


def _worker_count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a worker count") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a worker count >= 1")
    return value


def add_cluster_arguments(
    parser: argparse.ArgumentParser, what: str, resume_help: str | None = None
) -> None:
    """Add ``--workers N`` and ``--scheduler ADDRESS`` (and ``--resume``) to a subcommand.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    what : str
        What each task does, for the help (``"one task per input"``).
    resume_help : str or None
        Help of ``--resume``; ``None``: the command takes no ``--resume``.
    """
    g = parser.add_argument_group("running on a dask cluster (needs aetool[scale])")
    g.add_argument(
        "--workers",
        type=_worker_count,
        metavar="N",
        help=f"{what}, on a local dask cluster of N single-threaded worker processes "
        "(default: in this process)",
    )
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"{what}, on an existing dask.distributed scheduler, e.g. tcp://host:8786; its "
        "workers must see the same files (default: none)",
    )
    if resume_help is not None:
        g.add_argument("--resume", action="store_true", help=resume_help)


__all__ = ["add_cluster_arguments"]
