"""Optional compiled per-step kernels (issue 10): the loader, and the plant's kernel.

Each kernel ``<package>/_kernels/<name>.pyx`` is a Cython translation of per-step
arithmetic whose pure-Python version stays in the consuming module as the reference and the
fallback. The two give the same bits: the kernels are compiled without ``-ffast-math``,
with ``-ffp-contract=off`` and ``-fno-builtin-pow`` (:mod:`aircraft._kernels._build`, which
``setup.py`` builds with), so each operation is one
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

A kernel is *stale* when its build fingerprint (:mod:`aircraft._kernels._build`: the
``.pyx``'s SHA-256, the C flags, the Cython directives and the Cython version, embedded in
the extension at build time) differs from what is here now: the ``.pyx`` beside it (an
edited source not rebuilt; not compared where there is none, a wheel) and the flags and
directives of ``_build.py`` (which ``setup.py`` builds with). The Cython version is
recorded, not compared (pip builds in an isolated environment whose Cython need not be
the one installed here; the bits are fixed by the source, flags and directives); the
loader never imports Cython. A kernel built before the fingerprint existed is stale too.
A stale kernel is not used (``auto``: a warning, then the Python version), so that what ran
is what the source, the build definition and the provenance (:func:`build_fingerprint`)
say. Rebuild with ``pip install -e .``.

A kernel module may also define ``self_check()``, returning None or why it cannot serve
this process (e.g. the output dataclasses it fills by hand gained a field: review B9). The
loader calls it once, at load, and treats a reason like staleness.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib
import json
import os
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

from aircraft._kernels import _build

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


def _read_fingerprint(path: str) -> str | None:
    """The fingerprint JSON embedded in the extension library ``path`` (``_build.SYMBOL``),
    or None when it has none (built before review C6) or cannot be opened."""
    try:
        function = getattr(ctypes.CDLL(path), _build.SYMBOL)
    except (OSError, AttributeError):
        return None
    function.argtypes = []
    function.restype = ctypes.c_char_p
    raw = function()
    return None if raw is None else raw.decode("ascii")


def build_fingerprint(module: ModuleType) -> dict[str, Any] | None:
    """The build fingerprint the compiled ``module`` embeds (:func:`_build.fingerprint`:
    ``source_sha256``, ``flags``, ``directives``, ``cython``, ``schema``), or None when it
    embeds none."""
    text = _read_fingerprint(module.__file__ or "")
    if text is None:
        return None
    fp: dict[str, Any] = json.loads(text)
    return fp


def stale_reason(module: ModuleType, source: Path) -> str | None:
    """Why the compiled ``module`` is not what its build definition makes now, or None.

    Compared with the fingerprint it embeds (:func:`build_fingerprint`): the SHA-256 of
    ``source`` (its ``.pyx``; not compared when the file is not there, an installed wheel)
    and of the module's own ``SOURCE_SHA256``, and the flags and directives of
    :mod:`aircraft._kernels._build`. The Cython version the kernel was built with is
    recorded (provenance, ``environment()["kernel_builds"]``) but not compared: pip builds
    in an isolated environment whose Cython need not be the one installed here, so a
    comparison with the installed one would call a fresh build stale and run Python; the
    arithmetic is fixed by the source, flags and directives, which are compared."""
    built = build_fingerprint(module)
    if built is None:
        return "built without a build fingerprint (before review C6)"
    now: dict[str, Any] = {
        "schema": _build.SCHEMA,
        "flags": list(_build.FLAGS),
        "directives": dict(_build.DIRECTIVES),
    }
    problems = []
    if source.is_file():
        sha = hashlib.sha256(source.read_bytes()).hexdigest()
        if built.get("source_sha256") != sha:
            problems.append(
                f"built from another {source.name} (SHA-256 {str(built.get('source_sha256'))[:12]}, "
                f"the file has {sha[:12]})"
            )
    if getattr(module, "SOURCE_SHA256", None) != built.get("source_sha256"):
        problems.append("its SOURCE_SHA256 is not its fingerprint's source_sha256 (a mixed build)")
    problems += [f"built with {d}" for d in _build.differences(built, now)]
    return "; ".join(problems) or None


def unusable_reason(module: ModuleType, source: Path) -> str | None:
    """:func:`stale_reason`, else the module's own ``self_check()`` (if it defines one):
    why this process must not use the compiled ``module``, or None."""
    reason = stale_reason(module, source)
    if reason is not None:
        return f"stale: {reason}"
    check = getattr(module, "self_check", None)
    reason = check() if callable(check) else None
    return None if reason is None else f"unusable: {reason}"


def load_from(package: str, name: str) -> ModuleType | None:
    """The compiled kernel ``package.name``, or None when this process runs its Python
    version (see the module docstring).

    Raises:
        ImportError: ``FTMPC_KERNELS=compiled`` and the kernel was not built, or is stale,
            or its ``self_check`` declines.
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
    reason = unusable_reason(module, Path(module.__file__ or "").with_name(f"{name}.pyx"))
    if reason is not None:
        message = f"the compiled kernel {name!r} is {reason}"
        if reason.startswith("stale"):
            message += "; rebuild with `pip install -e .`"
        if MODE == "compiled":
            raise ImportError(f"{ENV_VAR}=compiled but {message}")
        warnings.warn(f"{message}; running its Python version", RuntimeWarning, stacklevel=2)
        return None
    return module


_LOADED: dict[tuple[str, str], ModuleType | None] = {}
"""What :func:`load_once` decided per ``(package, name)`` in this process."""


def load_once(package: str, name: str) -> ModuleType | None:
    """:func:`load_from`, decided once per process: the consumers' choice at import and what
    the provenance later reports (``status``, ``builds``) are the same decision, even if a
    ``.pyx`` is edited while the process runs (and a kernel's ``self_check`` runs once)."""
    key = (package, name)
    if key not in _LOADED:
        _LOADED[key] = load_from(package, name)
    return _LOADED[key]


def load(name: str) -> ModuleType | None:
    """The compiled kernel ``name`` of this package (:func:`load_once`).

    Raises:
        ValueError: ``name`` is not one of :data:`KERNELS`.
    """
    if name not in KERNELS:
        raise ValueError(f"unknown kernel {name!r}; known: {', '.join(KERNELS)}")
    return load_once(__name__, name)


__all__ = [
    "ENV_VAR",
    "KERNELS",
    "MODE",
    "MODES",
    "KernelLimitError",
    "build_fingerprint",
    "load",
    "load_from",
    "load_once",
    "stale_reason",
    "unusable_reason",
]
