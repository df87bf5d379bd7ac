"""Lazy package exports (PEP 562), shared by the packages whose names live in submodules.

A package lists ``{public name: submodule}`` and gets a module ``__getattr__`` that imports
the submodule on first use of a name (and caches the name in the package), and a
``__dir__`` that shows the names before they are loaded. Used by :mod:`ftmpc.campaign` and
:mod:`ftmpc.control.mpc`, so that a process importing one light submodule (a campaign
parent, ``--help``) does not pay for the heavy ones.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, home: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose name ``n`` lives in ``package.home[n]``."""

    def getattr_(name: str) -> Any:
        sub = home.get(name)
        if sub is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{sub}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def dir_() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(home))

    return getattr_, dir_
