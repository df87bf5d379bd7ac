"""Shared fixtures. The linear model is trimmed and linearized once per session (~10 ms)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def linear_model():  # type: ignore[no-untyped-def]
    from trim import linearize

    return linearize()


@pytest.fixture
def kernel_steps(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """One entry per MPC step the compiled path was asked for: True when the kernel finished
    it (not handed to the Python step), so a kernel that always declined fails (review B4).
    Used by ``test_mpc_kernel.py`` and ``test_kernel_gaps.py``."""
    from ftmpc.control.mpc import step as step_module

    done: list[bool] = []
    inner = step_module._compiled_step

    def counting(*args, **kw):  # type: ignore[no-untyped-def]
        out = inner(*args, **kw)
        done.append(out is not None)
        return out

    monkeypatch.setattr(step_module, "_compiled_step", counting)
    return done
