"""aetool: acoustic-emission bench recordings, the ring–liner lubrication model, and the two compared.

The command line has one small module per subcommand. Each subcommand module offers ``add_parser(subparsers)`` and ``run(args) -> int``. Errors of type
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


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and a one-line message (its default is 2 as well)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"aetool: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="aetool", description=(__doc__ or "").splitlines()[0],
                     epilog="aetool COMMAND --help for a command's options; exit codes: 0 ok, "
                     "1 a check failed, 2 bad input (one line on stderr)")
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
    """Run the command line; returns the exit code (0 ok, 1 a check failed, 2 bad input)."""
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
