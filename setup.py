"""Build the optional compiled per-step kernels, ``ftmpc/_kernels/*.pyx`` (issue 10).

Everything else about the package is in ``pyproject.toml``. Each kernel is a Cython
translation of a per-step function whose pure-Python version stays in the package as the
reference and the fallback (``ftmpc/_kernels/__init__.py``): if a kernel fails to compile
(no C compiler, say), the build goes on without it (``optional=True``) and ftmpc runs the
Python version, which gives the same bits.

Compiler flags: no ``-ffast-math`` and ``-ffp-contract=off``, so that every floating-point
operation is one IEEE-754 double operation in the order the source gives (no fused
multiply-add, no reassociation); that is what makes the kernels bit-for-bit equal to the
Python reference (``tests/test_kernels.py``).
"""

from pathlib import Path

from setuptools import Extension, setup

_FLAGS = ["-O2", "-fno-fast-math", "-ffp-contract=off"]
_DIRECTIVES = {
    "language_level": 3,
    "boundscheck": False,
    "wraparound": False,
    "initializedcheck": False,
    "cdivision": True,
    "infer_types": False,
}


def _extensions() -> list[Extension]:
    sources = sorted(Path("ftmpc/_kernels").glob("*.pyx"))
    extensions = [
        Extension(
            f"ftmpc._kernels.{source.stem}",
            [str(source)],
            extra_compile_args=_FLAGS,
            optional=True,
        )
        for source in sources
    ]
    try:
        from Cython.Build import cythonize
    except ImportError:  # pragma: no cover - Cython is in build-system.requires
        return []
    compiled = cythonize(extensions, compiler_directives=_DIRECTIVES, quiet=True)
    for extension in compiled:
        extension.optional = True
    return compiled


setup(ext_modules=_extensions())
