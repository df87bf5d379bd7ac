"""The kernels' build fingerprint and the loader's checks (reviews C6, B9).

Every compiled kernel embeds what it was built from (``aircraft/_kernels/_build.py``: the
``.pyx``'s SHA-256, the C flags, the Cython directives, the Cython version); the loader
reads it back without Cython and refuses a kernel whose build differs in any part from what
the tree says now (C6: the source-only check passed a kernel built without
``-fno-builtin-pow``, which changes bits, as fresh). A kernel module's ``self_check`` (the
plant's: the output dataclasses' fields are the ones it fills by hand, B9) is called once at
load and declines the same way. The loader is exercised on the real built modules with their
embedded fingerprint replaced (the ``_read_fingerprint`` seam), not on a rebuild.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path
from typing import Any

import pytest

from aircraft import _kernels as _loader
from aircraft._kernels import _build
from ftmpc import _kernels
from ftmpc.environment import environment

ROOT = Path(__file__).resolve().parent.parent

compiled_only = pytest.mark.skipif(_kernels.MODE == "python", reason="FTMPC_KERNELS=python")


def _module(name: str) -> types.ModuleType:
    package = "aircraft._kernels" if name in _loader.KERNELS else "ftmpc._kernels"
    return importlib.import_module(f"{package}.{name}")  # (load() would hide a stale one)


def _built() -> dict[str, types.ModuleType]:
    out = {}
    for name in _kernels.ALL_KERNELS:
        try:
            out[name] = _module(name)
        except ImportError:
            continue
    return out


def _source(module: types.ModuleType, name: str) -> Path:
    return Path(module.__file__ or "").with_name(f"{name}.pyx")


@compiled_only
def test_every_kernel_embeds_the_fingerprint_of_this_build() -> None:
    """Read back from each built library with ctypes: this tree's source hash, flags and
    directives, and the Cython version the build used."""
    built = _built()
    assert set(built) == set(_kernels.ALL_KERNELS)
    for name, module in built.items():
        fp = _loader.build_fingerprint(module)
        assert fp is not None, name
        assert isinstance(fp["cython"], str) and fp["cython"][0].isdigit(), name
        assert fp == _build.fingerprint(_source(module, name).read_bytes(), fp["cython"]), name
        assert fp["source_sha256"] == module.SOURCE_SHA256
        assert _loader.stale_reason(module, _source(module, name)) is None, name


def _with(monkeypatch: pytest.MonkeyPatch, fp: dict[str, Any] | None) -> None:
    text = None if fp is None else _build.encode(fp)
    monkeypatch.setattr(_loader, "_read_fingerprint", lambda path: text)


@compiled_only
@pytest.mark.parametrize(
    ("part", "value", "expect"),
    [
        ("flags", ["-O2", "-fno-fast-math", "-ffp-contract=off"], "flags"),  # no -fno-builtin-pow
        ("flags", [*_build.FLAGS, "-ffast-math"], "flags"),
        ("directives", {**_build.DIRECTIVES, "cdivision": False}, "directives"),
        ("source_sha256", "0" * 64, "built from another plant.pyx"),
        ("schema", 0, "schema"),
    ],
)
def test_a_kernel_built_otherwise_is_stale(
    monkeypatch: pytest.MonkeyPatch, part: str, value: Any, expect: str
) -> None:
    """Each part of the fingerprint is compared: a kernel built with other flags (review
    C6's case: without ``-fno-builtin-pow``), directives, schema or source is stale; ``auto``
    warns and runs Python, ``compiled`` refuses."""
    module = _module("plant")
    good = _loader.build_fingerprint(module)
    assert good is not None
    _with(monkeypatch, {**good, part: value})
    reason = _loader.stale_reason(module, _source(module, "plant")) or ""
    assert expect in reason
    monkeypatch.setattr(_loader, "_import", lambda name: module)
    monkeypatch.setattr(_loader, "MODE", "auto")
    with pytest.warns(RuntimeWarning, match="stale"):
        assert _loader.load_from("aircraft._kernels", "plant") is None
    monkeypatch.setattr(_loader, "MODE", "compiled")
    with pytest.raises(ImportError, match="stale"):
        _loader.load_from("aircraft._kernels", "plant")


@compiled_only
def test_a_kernel_without_a_fingerprint_is_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    """A kernel built before the fingerprint existed (or whose library lacks it)."""
    module = _module("plant")
    _with(monkeypatch, None)
    assert "without a build fingerprint" in (_loader.stale_reason(module, _source(module, "plant")) or "")


@compiled_only
def test_another_cython_is_recorded_not_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    """The Cython version is provenance, not a staleness criterion: pip builds in an
    isolated environment whose Cython need not be the installed one, and the arithmetic is
    fixed by the source, flags and directives (compared). It is recorded as built."""
    module = _module("plant")
    good = _loader.build_fingerprint(module)
    assert good is not None
    _with(monkeypatch, {**good, "cython": "0.29.37"})
    assert _loader.stale_reason(module, _source(module, "plant")) is None
    assert _loader.build_fingerprint(module)["cython"] == "0.29.37"  # type: ignore[index]


@compiled_only
def test_without_source_only_what_is_here_is_compared(monkeypatch: pytest.MonkeyPatch) -> None:
    """A wheel's environment: no ``.pyx`` (its hash is not compared); the flags and
    directives always are."""
    module = _module("plant")
    good = _loader.build_fingerprint(module)
    assert good is not None
    _with(monkeypatch, good)
    assert _loader.stale_reason(module, Path("/nonexistent/plant.pyx")) is None
    _with(monkeypatch, {**good, "flags": ["-O3"]})
    assert "flags" in (_loader.stale_reason(module, Path("/nonexistent/plant.pyx")) or "")


@compiled_only
def test_the_loader_needs_no_cython() -> None:
    """With Cython neither importable nor installed (its metadata hidden), every kernel
    loads compiled, and the loader never imports Cython (``cython_runtime`` is the compiled
    modules' own runtime module, not the Cython package)."""
    code = textwrap.dedent(
        """
        import importlib.abc, importlib.metadata as md, json, sys

        class NoCython(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0].lower() == "cython":
                    raise ImportError("no Cython here")
                return None

        sys.meta_path.insert(0, NoCython())
        real = md.version
        def version(name):
            if name.lower() == "cython":
                raise md.PackageNotFoundError(name)
            return real(name)
        md.version = version
        from ftmpc import _kernels
        cython = [m for m in sys.modules if m == "Cython" or m.startswith("Cython.")]
        print(json.dumps([_kernels.status(), cython]))
        """
    )
    env = {k: v for k, v in os.environ.items() if k != _kernels.ENV_VAR}
    done = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-c", code],
        env=env,
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    status, imported = json.loads(done.stdout.strip().splitlines()[-1])
    assert status == dict.fromkeys(_kernels.ALL_KERNELS, "compiled")
    assert not imported


def test_setup_builds_with_the_one_definition() -> None:
    """``setup.py`` takes its flags and directives from ``_build.py`` (no second copy that
    could drift from what the loader checks)."""
    text = (ROOT / "setup.py").read_text()
    assert 'aircraft" / "_kernels" / "_build.py' in text
    for flag in _build.FLAGS[1:]:
        assert flag not in text, flag
    for directive in _build.DIRECTIVES:
        assert f'"{directive}"' not in text, directive


def test_fingerprint_c_source_round_trips() -> None:
    """The C literal embeds the canonical JSON unchanged (quotes escaped)."""
    fp = _build.fingerprint(b'x = "1"\n', "3.1.0")
    src = _build.c_source(fp)
    literal = src.split("return ", 1)[1].split("; }", 1)[0]
    assert json.loads(json.loads(literal)) == fp


@compiled_only
def test_provenance_records_each_kernels_build() -> None:
    env = environment()
    assert env["kernel_builds"] == _kernels.builds()
    for name, fp in env["kernel_builds"].items():
        assert env["kernels"][name] == "compiled"
        assert fp is not None and fp["flags"] == list(_build.FLAGS), name
    json.dumps(env)  # (stored in manifest.json / meta.json)


# --- review B9: the output objects the plant kernel builds by hand -------------------------


@compiled_only
def test_the_plant_kernel_fills_exactly_the_signal_dataclasses_fields() -> None:
    from aircraft import signals

    plant = _module("plant")
    assert plant.self_check() is None
    for name, filled in plant.FILLED:
        assert tuple(f.name for f in dataclasses.fields(getattr(signals, name))) == filled, name


@compiled_only
def test_a_new_field_makes_the_plant_kernel_decline(monkeypatch: pytest.MonkeyPatch) -> None:
    """A field added to ``TrueState`` and not to the kernel: its ``self_check`` says so, the
    loader declines it (recorded as Python), and ``bind`` refuses the class (the plant then
    runs its Python step)."""
    from aircraft import signals

    @dataclasses.dataclass(frozen=True)
    class Wider(signals.TrueState):
        gamma: float = 0.0

    plant = _module("plant")
    monkeypatch.setattr(signals, "TrueState", Wider)
    assert "TrueState" in (plant.self_check() or "")
    monkeypatch.setattr(_loader, "_import", lambda name: plant)
    monkeypatch.setattr(_loader, "MODE", "auto")
    with pytest.warns(RuntimeWarning, match="unusable: TrueState"):
        assert _loader.load_from("aircraft._kernels", "plant") is None
    monkeypatch.setattr(_loader, "MODE", "compiled")
    with pytest.raises(ImportError, match="unusable"):
        _loader.load_from("aircraft._kernels", "plant")
    bare = plant.JSBSimStep.__new__(plant.JSBSimStep)
    with pytest.raises(_loader.KernelLimitError, match="TrueState"):
        bare.bind(10, 4, 0.01, signals.Measurement, Wider, signals.PlantOutput)


def test_each_kernel_is_decided_once_per_process(monkeypatch: pytest.MonkeyPatch) -> None:
    """The consumers' choice at import and what the provenance reports later are one
    decision (review R10 #6): an edited ``.pyx`` mid-run does not turn the recorded status
    to "python" while the compiled kernel runs, and ``self_check`` runs once."""
    calls: list[tuple[str, str]] = []

    def counting(package: str, name: str) -> None:
        calls.append((package, name))

    monkeypatch.setattr(_loader, "_LOADED", {})
    monkeypatch.setattr(_loader, "load_from", counting)
    for _ in range(3):
        _kernels.load("fd")
        _kernels.load("plant")
        _kernels.status()
    assert ("ftmpc._kernels", "fd") in calls and ("aircraft._kernels", "plant") in calls
    assert len(calls) == len(set(calls)) == len(_kernels.ALL_KERNELS)  # each once
