"""Build the optional compiled per-step kernels, ``ftmpc/_kernels/*.pyx`` and
``aircraft/_kernels/*.pyx`` (issue 10).

Everything else about the package is in ``pyproject.toml``. Each kernel is a Cython
translation of a per-step function whose pure-Python version stays in the package as the
reference and the fallback (``aircraft/_kernels/__init__.py``): if a kernel fails to compile
(no C compiler, say), the build goes on without it (``optional=True``) and ftmpc runs the
Python version, which gives the same bits.

The compiler flags and Cython directives are defined once, in
``aircraft/_kernels/_build.py`` (run here without importing the package), which says why
they make the kernels bit-for-bit equal to the Python reference (``tests/test_kernels.py``).
Each extension embeds its build fingerprint (the ``.pyx``'s SHA-256, the flags, the
directives, the Cython version), linked in as one more C file generated under
``build/kernel_fingerprints/``; the loader checks it (review C6). The generated file is
rewritten only when the fingerprint changes, and then, being one of the extension's sources,
it makes ``build_ext`` rebuild the extension, and the kernel's C is regenerated from its
``.pyx`` (``cythonize(force=...)``): a change of flags, directives or Cython rebuilds it.
"""

import hashlib
import os
import runpy
from pathlib import Path

from setuptools import Extension, setup

_HERE = Path(__file__).resolve().parent
_KERNEL_DIRS = ("ftmpc/_kernels", "aircraft/_kernels")
_BUILD = runpy.run_path(str(_HERE / "aircraft" / "_kernels" / "_build.py"))
_FINGERPRINTS = Path("build") / "kernel_fingerprints"


def _fingerprint_source(name: str, fp: dict) -> tuple[Path, str, bool]:
    """The C file embedding ``fp`` in the extension ``name``, its text, and whether it must
    be (re)written (the fingerprint is new or changed). It is written only after the kernel
    was cythonized (:func:`_write_fingerprint`): written first, an interrupted cythonize
    would leave an old ``.c`` behind an up-to-date fingerprint (review R11)."""
    path = _HERE / _FINGERPRINTS / f"{name}.c"
    text = _BUILD["c_source"](fp)
    return path, text, not path.is_file() or path.read_text() != text


def _write_fingerprint(path: Path, text: str) -> None:
    """Write the fingerprint's C file (an unchanged one is not rewritten: it keeps its mtime)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _extensions() -> list[Extension]:
    import Cython  # build-system.requires
    from Cython.Build import cythonize

    sources = [p for d in _KERNEL_DIRS for p in sorted((_HERE / d).glob("*.pyx"))]
    if not sources:  # e.g. an sdist without them (MANIFEST.in ships them)
        raise RuntimeError(f"no kernel sources (*.pyx) under {', '.join(_KERNEL_DIRS)} in {_HERE}")
    compiled: list[Extension] = []
    for source in sources:
        rel = source.relative_to(_HERE)
        name = ".".join(rel.with_suffix("").parts)
        code = source.read_bytes()
        fp = _BUILD["fingerprint"](code, Cython.__version__)
        fp_path, fp_text, fp_changed = _fingerprint_source(name, fp)
        extension = Extension(
            name,
            [str(rel), str(fp_path.relative_to(_HERE))],
            extra_compile_args=list(_BUILD["FLAGS"]),
            optional=True,
        )
        # the source's hash, also in the module (SOURCE_SHA256; the loader compares the two)
        digest = hashlib.sha256(code).hexdigest()
        for built in cythonize(
            [extension],
            compiler_directives=dict(_BUILD["DIRECTIVES"]),
            compile_time_env={"KERNEL_SOURCE_SHA256": digest},
            # cythonize regenerates a kernel's .c only when its .pyx is newer, not when the
            # directives changed: a changed fingerprint (directives, flags, Cython) forces it,
            # or the old .c would be compiled under a fingerprint claiming the new directives
            force=fp_changed,
            quiet=True,
        ):
            built.optional = True
            compiled.append(built)
        if fp_changed:
            _write_fingerprint(fp_path, fp_text)
    return compiled


os.chdir(_HERE)  # the extensions' paths are relative to the project root
setup(ext_modules=_extensions())
