"""Optional compiled per-step kernels of the controller (issue 10), and which of all the
project's kernels this process uses.

The controller's kernels (``ftmpc/_kernels/<name>.pyx``: the estimator, the fault
detector, the supervisor's quiet step, the MPC step, the controller's telemetry glue) and the plant's
(``aircraft/_kernels/plant.pyx``) are loaded by :mod:`aircraft._kernels`, whose docstring
says how they keep the Python reference's bits, how ``FTMPC_KERNELS=auto|python|compiled``
chooses once per process, and what a stale kernel is. :func:`status` says what this
process uses and :func:`builds` what each compiled one was built from (source, flags,
directives, Cython); :func:`ftmpc.environment.environment` records both in every saved
run's and campaign's provenance.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from aircraft import _kernels as _loader
from aircraft._kernels import ENV_VAR, MODE, MODES

KERNELS = ("estimation", "fd", "glue", "mpc", "supervisor")
"""The kernels this package defines (one ``<name>.pyx`` each)."""
ALL_KERNELS = tuple(sorted(KERNELS + _loader.KERNELS))
"""Every kernel of the project (this package's and :mod:`aircraft._kernels`')."""


def load(name: str) -> ModuleType | None:
    """The compiled kernel ``name`` (any of :data:`ALL_KERNELS`), or None when this process
    runs its Python version (:func:`aircraft._kernels.load_from`, decided once per process
    by :func:`aircraft._kernels.load_once`).

    Raises:
        ValueError: ``name`` is not one of :data:`ALL_KERNELS`.
        ImportError: ``FTMPC_KERNELS=compiled`` and the kernel was not built, or is stale.
    """
    if name in KERNELS:
        return _loader.load_once(__name__, name)
    if name in _loader.KERNELS:
        return _loader.load(name)
    raise ValueError(f"unknown kernel {name!r}; known: {', '.join(ALL_KERNELS)}")


def status() -> dict[str, str]:
    """Per kernel of :data:`ALL_KERNELS`, ``"compiled"`` or ``"python"``: what this process runs."""
    return {name: "compiled" if load(name) is not None else "python" for name in ALL_KERNELS}


def builds() -> dict[str, dict[str, Any] | None]:
    """Per kernel of :data:`ALL_KERNELS`, the build fingerprint of the compiled kernel this
    process runs (:func:`aircraft._kernels.build_fingerprint`), or None where it runs the
    Python version."""
    out: dict[str, dict[str, Any] | None] = {}
    for name in ALL_KERNELS:
        module = load(name)
        out[name] = None if module is None else _loader.build_fingerprint(module)
    return out


__all__ = ["ALL_KERNELS", "ENV_VAR", "KERNELS", "MODE", "MODES", "builds", "load", "status"]
