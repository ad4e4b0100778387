"""Exceptions that the command line turns into a one-line message and exit code 2.

Every user-facing error names the thing that is wrong (file, channel, key) and what is wrong
with it, in one line, so that a script's log says what to fix.
"""

from __future__ import annotations


class AetoolError(Exception):
    """Base class of aetool's own errors."""


class InputError(AetoolError, ValueError):
    """Bad input: a file, channel, key or argument that cannot be used as given.

    The command line prints ``aetool: <message>`` on stderr and exits with code 2.
    """


class FormatError(InputError):
    """A file that is not (or not a valid instance of) the format it was read as."""


class StoreError(InputError):
    """A store that is not an aetool store, or a write that would lose data."""


class ConvergenceError(AetoolError, RuntimeError):
    """A numerical solve that did not converge and was asked to be strict about it."""
