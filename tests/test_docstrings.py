"""Every public function and class of the package documents itself in numpy style.

A public callable is one whose name, and whose module's every part, has no leading underscore
and that is defined in the package (not imported from elsewhere). Its docstring must exist; when
it takes arguments it must have a ``Parameters`` section naming each of them, and when it returns
something a ``Returns`` (or ``Yields``) section.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import aetool

SKIP_MODULE_PARTS = ("cli",)  # argparse glue: documented by --help, tested through the CLI


def _public_modules():
    for info in pkgutil.walk_packages(aetool.__path__, "aetool."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]) or any(p in SKIP_MODULE_PARTS for p in parts):
            continue
        yield importlib.import_module(info.name)


def _public_callables():
    seen: set[int] = set()
    for mod in _public_modules():
        for name, obj in vars(mod).items():
            if name.startswith("_") or id(obj) in seen:
                continue
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            if getattr(obj, "__module__", None) != mod.__name__:
                continue
            seen.add(id(obj))
            yield f"{mod.__name__}.{name}", obj
            if inspect.isclass(obj):
                for mname, member in vars(obj).items():
                    if mname.startswith("_"):
                        continue
                    if isinstance(member, property):
                        if not inspect.getdoc(member):
                            yield f"{mod.__name__}.{name}.{mname}", member
                        continue
                    func = member
                    if isinstance(func, (staticmethod, classmethod)):
                        func = func.__func__
                    if inspect.isfunction(func):
                        yield f"{mod.__name__}.{name}.{mname}", func


def _arguments(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [
        n
        for n, p in sig.parameters.items()
        if n not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


def _problems(qualname: str, obj) -> list[str]:
    doc = inspect.getdoc(obj)
    if not doc:
        return [f"{qualname}: no docstring"]
    if inspect.isclass(obj):
        return []  # the class says what it is; its methods and fields are checked on their own
    out = []
    args = _arguments(obj)
    if args:
        if "Parameters" not in doc:
            out.append(f"{qualname}: no Parameters section")
        else:
            for a in args:
                if not re.search(rf"^\s*\**{re.escape(a)}\b", doc, flags=re.M):
                    out.append(f"{qualname}: parameter {a!r} not described")
    ret = inspect.signature(obj).return_annotation
    returns_something = ret is not inspect.Signature.empty and ret not in (None, "None")
    if returns_something and not re.search(r"^(Returns|Yields)\n-+", doc, flags=re.M):
        out.append(f"{qualname}: no Returns section")
    return out


def test_public_api_has_numpy_docstrings():
    problems = [p for q, o in _public_callables() for p in _problems(q, o)]
    if problems:
        pytest.fail(f"{len(problems)} docstring problems:\n" + "\n".join(problems))
