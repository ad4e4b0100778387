"""The project-wide numba wrapper: every kernel is compiled through :func:`jit`.

Defaults follow MNE-Python's ``mne/_numba.py``: ``nopython=True`` (no silent object mode),
``cache=True`` (a second run does not recompile), ``nogil=True`` (kernels can run in threads).
``fastmath`` is never switched on: the solver's Newton iterations and the SURE risk sums rely on
IEEE semantics (NaN checks, no reassociation).

Set ``AETOOL_NO_JIT=1`` to run every kernel as plain Python, for debugging with pdb or coverage.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_DEFAULTS: dict[str, Any] = {"nopython": True, "cache": True, "nogil": True, "fastmath": False}

NO_JIT = os.environ.get("AETOOL_NO_JIT", "") not in ("", "0")


def __getattr__(name: str) -> Any:
    # ``prange``: numba's parallel range inside compiled kernels, the builtin ``range`` without
    # the JIT; looked up lazily so that importing this module does not import numba
    if name == "prange":
        if NO_JIT:
            return range
        import numba

        return numba.prange
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def jit(*args: Any, **kwargs: Any) -> Any:
    """Compile a function with numba using aetool's defaults.

    Usable bare (``@jit``) or with overrides (``@jit(parallel=False)``). ``fastmath`` cannot be
    enabled through this wrapper.
    """
    if kwargs.get("fastmath"):
        raise ValueError("aetool kernels are compiled without fastmath; remove fastmath=True")
    options = {**_DEFAULTS, **kwargs}

    def decorate(func: F) -> F:
        if NO_JIT:
            return func
        import numba  # imported here so that `import aetool` stays fast

        return numba.jit(**options)(func)

    if len(args) == 1 and callable(args[0]) and not kwargs:
        return decorate(args[0])
    return decorate


def _in_disk_cache(dispatcher: Any, sig: tuple[Any, ...]) -> bool:
    """Whether numba's on-disk cache holds a fresh entry of ``dispatcher`` for ``sig``.

    Reads only the cache's small index file (the lookup ``Dispatcher.compile`` does before
    loading), so it is cheap. Uses numba's cache internals (stable since numba 0.49); if they
    are not there, the answer is False and the caller merely says it is compiling.
    """
    cache: Any = getattr(dispatcher, "_cache", None)
    try:
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # a NullCache (cache=False) or other numba internals: not cached
        return False


def compile_ahead(
    dispatcher: Any, calls: Sequence[tuple[Any, ...]], on_cold: Callable[[], None] | None = None
) -> bool:
    """Compile (or load from the cache) a kernel for the argument types of the given calls.

    A kernel compiles on its first call; called before a timed loop, this keeps that time out
    of the loop (and out of its progress bar's rate). ``on_cold`` is called once, before any
    compiling, when a signature is neither compiled in this process nor in numba's disk
    cache, i.e. when the wait will be long (a cold cache: first run, or changed sources).

    Parameters
    ----------
    dispatcher : numba Dispatcher
        A kernel made by :func:`jit`; a plain function (``AETOOL_NO_JIT=1``) is left alone.
    calls : sequence of tuple
        Argument tuples the kernel will be called with; only their numba types matter, so
        tiny arrays of the right dtype and dimensions will do.
    on_cold : callable, optional
        Called with no arguments before compiling from scratch (e.g. to print a status line).

    Returns
    -------
    bool
        True when at least one signature had to be compiled from scratch.
    """
    if not hasattr(dispatcher, "typeof_pyval"):  # not compiled (AETOOL_NO_JIT)
        return False
    sigs = list(dict.fromkeys(tuple(dispatcher.typeof_pyval(a) for a in args) for args in calls))
    missing = [s for s in sigs if s not in dispatcher.overloads]
    cold = [s for s in missing if not _in_disk_cache(dispatcher, s)]
    if cold and on_cold is not None:
        on_cold()
    for s in missing:
        dispatcher.compile(s)
    return bool(cold)
