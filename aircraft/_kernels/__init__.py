"""Optional compiled per-step kernels (issue 10): the loader, and the plant's kernel.

Each kernel ``<package>/_kernels/<name>.pyx`` is a Cython translation of per-step
arithmetic whose pure-Python version stays in the consuming module as the reference and the
fallback. The two give the same bits: the kernels are compiled without ``-ffast-math``,
with ``-ffp-contract=off`` and ``-fno-builtin-pow`` (``setup.py``), so each operation is one
IEEE-754 double operation in the order of the Python source, and ``tests/test_kernels.py``
checks the closed loop bit for bit with and without them. This package holds the plant's
kernel (``plant``, used by :mod:`aircraft.jsbsim_plant`) and the loader; the controller's
kernels are in :mod:`ftmpc._kernels`, which uses this loader (the dependency runs from
``ftmpc`` to ``aircraft``, never back).

Which version runs is decided once per process, when this module is first imported, by
the environment variable ``FTMPC_KERNELS``:

- ``auto`` (default): the compiled kernel where it was built from the source beside it,
  else the Python version;
- ``python``: the Python version everywhere (an A/B reference, or a debugger's choice);
- ``compiled``: the compiled kernels, and an ImportError naming the missing or stale one.

A kernel is *stale* when its ``.pyx`` beside it no longer has the SHA-256 the build
embedded (``SOURCE_SHA256``): an edited source not rebuilt (``pip install -e .``). A stale
kernel is not used (``auto``: a warning, then the Python version), so that what ran is
what the source, and the provenance's source hash, say.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import warnings
from pathlib import Path
from types import ModuleType

KERNELS = ("plant",)
"""The kernels this package defines (one ``<name>.pyx`` each)."""
MODES = ("auto", "python", "compiled")
"""The values of ``FTMPC_KERNELS``."""
ENV_VAR = "FTMPC_KERNELS"

MODE = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"
"""This process's choice, read once at import (see the module docstring)."""
if MODE not in MODES:
    raise ValueError(f"{ENV_VAR}={os.environ.get(ENV_VAR)!r}: expected one of {', '.join(MODES)}")


class KernelLimitError(ValueError):
    """A problem beyond a compiled kernel's fixed limits (e.g. more inputs or a longer
    delay line than its C arrays hold): its user runs the Python version instead, which
    has none. Any other error of a kernel's set-up is a defect and propagates."""


_import = importlib.import_module
"""How the loader imports a kernel (a seam for the tests)."""


def stale_reason(module: ModuleType, source: Path) -> str | None:
    """Why the compiled ``module`` does not match ``source`` (its ``.pyx``), or None when
    it does or when the source is not there to compare (an installed wheel)."""
    if not source.is_file():
        return None
    built = getattr(module, "SOURCE_SHA256", None)
    now = hashlib.sha256(source.read_bytes()).hexdigest()
    if built != now:
        return f"built from another {source.name} (SHA-256 {str(built)[:12]}, the file has {now[:12]})"
    return None


def load_from(package: str, name: str) -> ModuleType | None:
    """The compiled kernel ``package.name``, or None when this process runs its Python
    version (see the module docstring).

    Raises:
        ImportError: ``FTMPC_KERNELS=compiled`` and the kernel was not built, or is stale.
    """
    if MODE == "python":
        return None
    try:
        module = _import(f"{package}.{name}")
    except ImportError as exc:
        if MODE == "compiled":
            raise ImportError(
                f"{ENV_VAR}=compiled but the kernel {name!r} was not built ({exc}); "
                "reinstall with a C compiler (`pip install -e .`) or unset the variable"
            ) from exc
        return None
    reason = stale_reason(module, Path(module.__file__ or "").with_name(f"{name}.pyx"))
    if reason is not None:
        message = f"the compiled kernel {name!r} is stale: {reason}; rebuild with `pip install -e .`"
        if MODE == "compiled":
            raise ImportError(f"{ENV_VAR}=compiled but {message}")
        warnings.warn(f"{message}; running its Python version", RuntimeWarning, stacklevel=2)
        return None
    return module


def load(name: str) -> ModuleType | None:
    """The compiled kernel ``name`` of this package (:func:`load_from`).

    Raises:
        ValueError: ``name`` is not one of :data:`KERNELS`.
    """
    if name not in KERNELS:
        raise ValueError(f"unknown kernel {name!r}; known: {', '.join(KERNELS)}")
    return load_from(__name__, name)


__all__ = ["ENV_VAR", "KERNELS", "MODE", "MODES", "KernelLimitError", "load", "load_from", "stale_reason"]
