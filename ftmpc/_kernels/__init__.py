"""Optional compiled per-step kernels (issue 10), and which of them this process uses.

Each kernel ``ftmpc/_kernels/<name>.pyx`` is a Cython translation of per-step arithmetic
whose pure-Python version stays in the consuming module as the reference and the
fallback. The two give the same bits: the kernels are compiled without ``-ffast-math`` and
with ``-ffp-contract=off`` (``setup.py``), so each operation is one IEEE-754 double
operation in the order of the Python source, and ``tests/test_kernels.py`` checks the
closed loop bit for bit with and without them.

Which version runs is decided once per process, when this module is first imported, by
the environment variable ``FTMPC_KERNELS``:

- ``auto`` (default): the compiled kernel where it was built, else the Python version;
- ``python``: the Python version everywhere (an A/B reference, or a debugger's choice);
- ``compiled``: the compiled kernels, and an ImportError naming the missing one if any
  was not built.

:func:`status` says what this process uses; :func:`ftmpc.environment.environment` records
it in every saved run's and campaign's provenance.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

KERNELS = ("estimation", "fd", "mpc", "plant", "supervisor")
"""The kernels the package defines (one ``<name>.pyx`` each)."""
MODES = ("auto", "python", "compiled")
"""The values of ``FTMPC_KERNELS``."""
ENV_VAR = "FTMPC_KERNELS"

MODE = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"
"""This process's choice, read once at import (see the module docstring)."""
if MODE not in MODES:
    raise ValueError(f"{ENV_VAR}={os.environ.get(ENV_VAR)!r}: expected one of {', '.join(MODES)}")


def load(name: str) -> ModuleType | None:
    """The compiled kernel ``name``, or None when this process runs its Python version.

    Raises:
        ValueError: ``name`` is not one of :data:`KERNELS`.
        ImportError: ``FTMPC_KERNELS=compiled`` and the kernel was not built.
    """
    if name not in KERNELS:
        raise ValueError(f"unknown kernel {name!r}; known: {', '.join(KERNELS)}")
    if MODE == "python":
        return None
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ImportError as exc:
        if MODE == "compiled":
            raise ImportError(
                f"{ENV_VAR}=compiled but the kernel {name!r} was not built ({exc}); "
                "reinstall with a C compiler (`pip install -e .`) or unset the variable"
            ) from exc
        return None


def status() -> dict[str, str]:
    """Per kernel, ``"compiled"`` or ``"python"``: what this process runs."""
    return {name: "compiled" if load(name) is not None else "python" for name in KERNELS}


__all__ = ["ENV_VAR", "KERNELS", "MODE", "MODES", "load", "status"]
