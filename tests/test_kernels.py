"""The optional compiled kernels (``ftmpc/_kernels``, issue 10): built, selectable, and
bit-for-bit equal to the pure-Python reference in the closed loop on JSBSim.

Each kernel also has its own unit tests beside the module that uses it; this file checks
the whole: the same scenarios run in two fresh processes, one with ``FTMPC_KERNELS=python``
and one with the compiled kernels, must give the same series (every column but the wall
times) and the same events, with both MPC backends.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest

from aircraft import _kernels as _loader
from aircraft._kernels import _build
from ftmpc import _kernels
from ftmpc.environment import environment, format_environment

_HASH = textwrap.dedent(
    """
    import dataclasses, hashlib, json
    import numpy as np
    from ftmpc import _kernels
    from ftmpc.closed_loop import controller_config_for, run_scenario
    from ftmpc.environments import in_environment
    from ftmpc.scenarios import get_scenario

    def digest(res):
        m = hashlib.sha256()
        s = res.series
        for c in sorted(x for x in s.columns if x not in ("step_ms", "solve_ms")):
            v = s[c].to_numpy()
            if v.dtype.kind in "fiub":
                m.update(c.encode())
                m.update(np.ascontiguousarray(v.astype(np.float64)).tobytes())
        m.update(np.ascontiguousarray(s.index.to_numpy(dtype=float)).tobytes())
        ev = [[e.kind, e.surface, repr(e.t)] for e in res.events]
        m.update(json.dumps(ev).encode())
        return m.hexdigest()[:16]

    out = {"status": _kernels.status()}
    turb = in_environment(get_scenario("stall-load"), turbulence="light", sensor_noise=True, seed=3)
    stuck = get_scenario("stuck")
    for solver in ("daqp", "osqp"):
        for name, sc in (("stall-load-turb", turb), ("stuck", stuck)):
            cfg = controller_config_for(sc)
            cfg = dataclasses.replace(cfg, mpc=dataclasses.replace(cfg.mpc, solver=solver))
            out[f"{name}/{solver}"] = digest(run_scenario(sc, config=cfg))
    print(json.dumps(out))
    """
)


def _run(mode: str) -> dict[str, object]:
    env = {**os.environ, _kernels.ENV_VAR: mode}
    done = subprocess.run(
        [sys.executable, "-c", _HASH], env=env, capture_output=True, text=True, timeout=600, check=False
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_every_kernel_is_built() -> None:
    """Every machine we run on has a C compiler, so a kernel that is not built means the
    build skipped it (``optional=True`` in ``setup.py``): read pip's log."""
    if _kernels.MODE == "python":
        pytest.skip("FTMPC_KERNELS=python")
    assert _kernels.status() == dict.fromkeys(_kernels.ALL_KERNELS, "compiled")


def test_every_kernel_is_built_from_the_source_beside_it() -> None:
    """The embedded SHA-256 of every compiled kernel is its ``.pyx``'s: a source edited
    and not rebuilt would be stale (the loader then runs the Python version, warning)."""
    if _kernels.MODE == "python":
        pytest.skip("FTMPC_KERNELS=python")
    for name in _kernels.ALL_KERNELS:
        package = "aircraft._kernels" if name in _loader.KERNELS else "ftmpc._kernels"
        module = importlib.import_module(f"{package}.{name}")  # (load() would hide a stale one)
        assert module.__file__ is not None
        source = Path(module.__file__).with_name(f"{name}.pyx")
        if source.is_file():
            assert _loader.stale_reason(module, source) is None, name


def test_a_stale_kernel_is_not_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A compiled kernel whose embedded source hash is not its source's: ``auto`` warns and
    runs the Python version, ``compiled`` refuses (review B3). (The other parts of the build
    fingerprint: ``tests/test_kernel_build.py``.)"""
    source = tmp_path / "k.pyx"
    source.write_text("x = 1\n")
    fake = types.ModuleType("k")
    fake.__file__ = str(tmp_path / "k.so")

    def built_from(text: bytes) -> None:
        fp = _build.fingerprint(text, "3.0.0")
        fake.SOURCE_SHA256 = fp["source_sha256"]  # type: ignore[attr-defined]
        monkeypatch.setattr(_loader, "_read_fingerprint", lambda path: _build.encode(fp))

    built_from(b"x = 0\n")
    assert "built from another k.pyx" in (_loader.stale_reason(fake, source) or "")
    built_from(b"x = 1\n")
    assert _loader.stale_reason(fake, source) is None
    assert _loader.stale_reason(fake, tmp_path / "absent.pyx") is None  # a wheel: no source
    built_from(b"x = 2\n")
    monkeypatch.setattr(_loader, "_import", lambda name: fake)
    for mode, expect in (("auto", None), ("compiled", ImportError)):
        monkeypatch.setattr(_loader, "MODE", mode)
        if expect is None:
            with pytest.warns(RuntimeWarning, match="stale"):
                assert _loader.load_from("pkg", "k") is None
        else:
            with pytest.raises(ImportError, match="stale"):
                _loader.load_from("pkg", "k")


def test_status_is_in_the_provenance() -> None:
    env = environment()
    assert env["kernels"] == _kernels.status()
    assert "compiled kernels:" in format_environment(env)


def test_unknown_kernel_and_mode_are_errors() -> None:
    with pytest.raises(ValueError, match="unknown kernel 'nope'"):
        _kernels.load("nope")
    env = {**os.environ, _kernels.ENV_VAR: "fast"}
    done = subprocess.run(
        [sys.executable, "-c", "import ftmpc._kernels"], env=env, capture_output=True, text=True, check=False
    )
    assert done.returncode != 0
    assert "FTMPC_KERNELS='fast'" in done.stderr


def test_python_mode_runs_no_kernel() -> None:
    env = {**os.environ, _kernels.ENV_VAR: "python"}
    code = "import json; from ftmpc import _kernels; print(json.dumps(_kernels.status()))"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert json.loads(done.stdout) == dict.fromkeys(_kernels.ALL_KERNELS, "python")


@pytest.mark.jsbsim
def test_closed_loop_is_bitwise_equal_with_and_without_the_kernels() -> None:
    """Stall load in light turbulence with sensor noise (seed 3) and the calm stuck case,
    60 s on JSBSim, with DAQP and OSQP: the same bits with the kernels as without."""
    if _kernels.MODE == "python":
        pytest.skip("FTMPC_KERNELS=python")
    python, compiled = _run("python"), _run("compiled")
    assert python.pop("status") == dict.fromkeys(_kernels.ALL_KERNELS, "python")
    assert compiled.pop("status") == dict.fromkeys(_kernels.ALL_KERNELS, "compiled")
    assert compiled == python
