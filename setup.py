"""Build the optional compiled per-step kernels, ``ftmpc/_kernels/*.pyx`` and
``aircraft/_kernels/*.pyx`` (issue 10).

Everything else about the package is in ``pyproject.toml``. Each kernel is a Cython
translation of a per-step function whose pure-Python version stays in the package as the
reference and the fallback (``aircraft/_kernels/__init__.py``): if a kernel fails to compile
(no C compiler, say), the build goes on without it (``optional=True``) and ftmpc runs the
Python version, which gives the same bits.

Compiler flags: no ``-ffast-math`` and ``-ffp-contract=off``, so that every floating-point
operation is one IEEE-754 double operation in the order the source gives (no fused
multiply-add, no reassociation); ``-fno-builtin-pow``, so that ``pow(x, 2.0)`` calls libm's
``pow`` as Python's ``x ** 2`` does (GCC otherwise folds it into ``x * x``, which differs in
the last bit for ~0.1 % of x: review A1). That is what makes the kernels bit-for-bit equal
to the Python reference (``tests/test_kernels.py``).
"""

import hashlib
import os
from pathlib import Path

from setuptools import Extension, setup

_FLAGS = ["-O2", "-fno-fast-math", "-ffp-contract=off", "-fno-builtin-pow"]
_DIRECTIVES = {
    "language_level": 3,
    "boundscheck": False,
    "wraparound": False,
    "initializedcheck": False,
    "cdivision": True,
    "infer_types": False,
}


_HERE = Path(__file__).resolve().parent
_KERNEL_DIRS = ("ftmpc/_kernels", "aircraft/_kernels")


def _extensions() -> list[Extension]:
    from Cython.Build import cythonize  # build-system.requires

    sources = [p for d in _KERNEL_DIRS for p in sorted((_HERE / d).glob("*.pyx"))]
    if not sources:  # e.g. an sdist without them (MANIFEST.in ships them)
        raise RuntimeError(f"no kernel sources (*.pyx) under {', '.join(_KERNEL_DIRS)} in {_HERE}")
    compiled: list[Extension] = []
    for source in sources:
        rel = source.relative_to(_HERE)
        extension = Extension(
            ".".join(rel.with_suffix("").parts),
            [str(rel)],
            extra_compile_args=_FLAGS,
            optional=True,
        )
        # the source's hash, for the loader's stale-build check (aircraft/_kernels)
        digest = hashlib.sha256(source.read_bytes()).hexdigest()
        for built in cythonize(
            [extension],
            compiler_directives=_DIRECTIVES,
            compile_time_env={"KERNEL_SOURCE_SHA256": digest},
            quiet=True,
        ):
            built.optional = True
            compiled.append(built)
    return compiled


os.chdir(_HERE)  # the extensions' paths are relative to the project root
setup(ext_modules=_extensions())
