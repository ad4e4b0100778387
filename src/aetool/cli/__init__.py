"""The ``aetool`` command line (reference: ``docs/cli.md``).

Each subcommand lives in its own module here, offering ``add_parser(subparsers)`` and
``run(args) -> int``; the work itself is done by the library. Errors of type
:class:`aetool.errors.InputError` become a one-line message on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aetool._version import __version__
from aetool.errors import InputError

# subcommand name -> module under aetool.cli; modules are imported only when present so that a
# partial install (or a subcommand still being written) never breaks the others
COMMANDS: dict[str, str] = {
    "ingest": "ingest",
    "info": "info",
    "synth": "synth",
    "process": "process",
    "crank": "crank",
    "simulate": "simulate",
    "validate": "validate",
    "report": "report",
    "wear": "wear",
    "demo": "demo",
    "store": "store",
}


DESCRIPTION = """\
aetool takes what an engine test bench records - acoustic emission (AE) at
0.5-5 MHz, a crank encoder, TDC and cam markers, speed, cylinder pressure -
from CSV, WAV, raw binary, MATLAB, TDMS, MDF4 or Vallen files into one HDF5
store; puts it in the crank-angle domain (high-passed, wavelet-denoised AE
per 0.1 deg bin, STFT, events in crank-angle windows, combustion metrics);
simulates the piston-ring / cylinder-liner oil film over one engine cycle
(the Li et al. 2017 mixed-lubrication model, rigid or deforming liner); and
scores the friction events the model predicts against the measured AE.

typical chain:
  aetool ingest run1.wav -o bench.h5          files -> store
  aetool process bench.h5                     crank angle, filters, AE events
  aetool simulate CASE.toml -o run.h5         the ring-liner film -> RUN.h5
  aetool validate bench.h5 run.h5             predicted vs measured: a score
  aetool demo                                 all four on the bundled samples
"""

EPILOG = (
    "aetool COMMAND --help lists a command's options with their units and defaults; every "
    "command takes --json and then prints one JSON object on stdout. Exit codes: 0 ok, 1 a "
    "check failed, 2 bad input (one line on stderr, nothing written). Reference: docs/cli.md."
)


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and a one-line message (its default is 2 as well)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"aetool: {message}\n")


class _TopFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks (the chain reads as a table); wraps the epilog."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text is EPILOG:
            return argparse.HelpFormatter._fill_text(self, text, width, indent)
        return super()._fill_text(text, width, indent)


def build_parser() -> argparse.ArgumentParser:
    """Build the ``aetool`` parser with every installed subcommand.

    Returns
    -------
    argparse.ArgumentParser
        The top-level parser; ``parse_args`` yields a namespace whose ``run`` attribute is
        the chosen subcommand's ``run(args) -> int`` (absent when no command was given).
    """
    parser = _Parser(
        prog="aetool", description=DESCRIPTION, epilog=EPILOG, formatter_class=_TopFormatter
    )
    parser.add_argument("--version", action="version", version=f"aetool {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module_name in COMMANDS.values():
        try:
            module = importlib.import_module(f"aetool.cli.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"aetool.cli.{module_name}":
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 ok, 1 a check failed, 2 bad input or usage (one line on stderr),
        130 interrupted.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args) or 0)
    except InputError as exc:
        message = " ".join(str(exc).split())  # one line, whatever the message held
        print(f"aetool: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aetool: interrupted; nothing was written", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`aetool info ... | head`): not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
