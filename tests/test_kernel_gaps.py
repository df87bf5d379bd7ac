"""Gaps in the compiled MPC step's tests (review B8) and the objects it builds by hand (B9).

Each case runs the compiled step (``ftmpc/_kernels/mpc.pyx``) and the Python step side by
side on the same inputs, bit for bit (the helpers of ``tests/test_mpc_kernel.py``):

- OSQP with command memory but no rate limit (the memory comes from the Δu weight only:
  ``u_{-1}`` is a QP parameter but the applied command is not rate-clamped);
- a NaN (and an infinite) gust forecast, which enters only the back-off's spread estimate;
- ties in the clamps the kernel computes from the strided columns of the command bounds
  (``u_{-1} = min(max(last_u0, cmd[:, 0]), cmd[:, 1])`` and ``u0``), with values equal to
  a bound and with ±0 bounds, where numpy returns the second operand;
- the kernel-built ``MPCStep`` / plan / reference / ``StepParameters`` carry the same
  instance-dict keys, in the same order, and values of the same types as the Python-built
  ones, and every dataclass field reads the same type on both (B9: a field added to one of
  these dataclasses and not to the kernel fails here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, SURFACES
from ftmpc import _kernels
from ftmpc.control.mpc import MPCConfig, TrackingMPC
from ftmpc.control.mpc.backends.base import StepParameters
from ftmpc.control.mpc.results import MPCStep
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft
from tests.test_mpc import random_x_init
from tests.test_mpc_kernel import both, python_step

pytestmark = pytest.mark.skipif(_kernels.load("mpc") is None, reason="the mpc kernel was not built")

NZ0 = FIXTURE_TRIM.nz_g


def pair(**cfg: Any) -> tuple[TrackingMPC, TrackingMPC]:
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    c = MPCConfig(**{"nz_violation_probability": 0.03, **cfg})
    return TrackingMPC(model, FIXTURE_TRIM, c), TrackingMPC(model, FIXTURE_TRIM, c)


def _advance(m: TrackingMPC, x: np.ndarray, s: MPCStep, rng: np.random.Generator) -> np.ndarray:
    model = m.qp.problem.model
    A, B = np.asarray(model.A), np.asarray(model.B)
    return (
        A @ x
        + B @ (s.u0_deg - FIXTURE_TRIM.delta_deg)
        + 0.01 * rng.standard_normal(len(x)) * (np.abs(x) + 1e-3)
    )


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_command_memory_without_rate_limit(solver: str, kernel_steps: list[bool]) -> None:
    """``command_rate_limit=False`` with the Δu weight: memory on, no rate rows, no rate
    clamp of ``u0`` (the kernel's OSQP hand-over passes ``u_prev``, which must then not
    clamp)."""
    ref, cmp_ = pair(solver=solver, command_rate_limit=False, input_rate_weight=1.0)
    assert ref.qp.problem.memory and not ref.qp.problem.config.command_rate_limit
    rng = np.random.default_rng(11)
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    moved, last = 0.0, ref.state.last_u0.copy()
    for k in range(60):
        nu = NZ0 + (0.9 if (k // 15) % 2 else -0.5)  # reference steps: large command moves
        s = both(ref, cmp_, x, nu, 0.01, forecast_nz_g=0.02 if k % 4 == 0 else 0.0)
        assert s.status.ok
        moved = max(moved, float(np.max(np.abs(s.u0_deg - last))))
        last = s.u0_deg.copy()
        x = _advance(ref, x, s, rng)
    assert all(kernel_steps) and len(kernel_steps) == 60
    # without the rate rows a step can move a command by more than the rate step
    assert moved > float(np.max(ref.qp.problem.rate_step)), moved


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_forecast(solver: str, bad: float, kernel_steps: list[bool]) -> None:
    """A non-finite gust forecast at one step: both paths take it the same way, that step
    and every later one (the spread it enters is state)."""
    ref, cmp_ = pair(solver=solver, command_rate_limit=True)
    rng = np.random.default_rng(12)
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    for k in range(40):
        s = both(ref, cmp_, x, NZ0 + 0.3, 0.01, forecast_nz_g=bad if k == 20 else 0.01)
        x = _advance(ref, x, s, rng)
    assert all(kernel_steps) and len(kernel_steps) == 40  # the kernel took every step, the bad one too


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_a_nan_forecast_does_not_poison_the_back_off() -> None:
    """What a NaN forecast does to the chance constraint's spread (the same on both paths,
    above): after it the back-off must be finite again (a NaN σ makes every later step's
    nz bounds NaN). Defect found by review B8's gap tests (session 10): the NaN was folded
    into the spread's EWMA variances for the rest of the run, while every step reported
    ``solved``; mended by not observing a non-finite nz estimate (``step._backoff`` and the
    MPC kernel)."""
    ref, cmp_ = pair(solver="daqp", command_rate_limit=True)
    rng = np.random.default_rng(13)
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    steps = []
    for k in range(40):
        s = both(ref, cmp_, x, NZ0 + 0.3, 0.01, forecast_nz_g=math.nan if k == 20 else 0.01)
        steps.append(s)
        x = _advance(ref, x, s, rng)
    sp = cmp_.state.spread
    assert sp is not None
    assert np.isfinite(sp.sigma).all(), sp.sigma
    assert sp.skipped == 1 and ref.state.spread.skipped == 1  # type: ignore[union-attr]  # recorded, both paths
    assert all(s.status.ok for s in steps[21:]), [s.status.value for s in steps[21:]]
    assert all(np.isfinite(s.nz_backoff_g).all() for s in steps[21:])


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_clamp_ties_on_the_strided_bound_columns(solver: str, kernel_steps: list[bool]) -> None:
    """``last_u0`` exactly at a bound, ±0 bounds and surfaces pinned at ±0 (lo == hi up to
    sign): numpy's clamps return the second operand on ties; the kernel's must too. Also a
    strided ``last_u0`` (a view with stride 2), which the kernel declines to read."""
    ref, cmp_ = pair(solver=solver, command_rate_limit=True)
    rng = np.random.default_rng(14)
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    cases = [
        ((-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, 0.0)),  # every surface pinned at ±0
        ((-0.0, 2.0), (-3.0, 0.0), (0.0, 1.0), (-1.0, -0.0)),  # a ±0 at one end
    ]
    for k in range(48):
        if k % 12 == 0:
            bounds = cases[(k // 12) % 2]
            for m in (ref, cmp_):
                for surface, (lo, hi) in zip(SURFACES, bounds, strict=True):
                    m.set_command_bounds(surface, lo, hi)
        if k % 12 in (3, 7):  # the last command exactly at a bound, with either sign of 0
            lu = np.array([b[(k + i) % 2] for i, b in enumerate(cases[(k // 12) % 2])])
            lu[0] = -lu[0] if lu[0] == 0.0 else lu[0]
            for m in (ref, cmp_):
                m.state.last_u0 = lu.copy()
        if k % 12 == 9:
            for m in (ref, cmp_):
                m.state.last_u0 = np.repeat(m.state.last_u0, 2)[::2]
        s = both(ref, cmp_, x, NZ0 + rng.uniform(-0.4, 0.6), 0.01)
        x = _advance(ref, x, s, rng)
        if k % 12 < 3 and (k // 12) % 2 == 0:
            # pinned at ±0: u0 is the clamp's second operand, an upper bound of +0 or -0
            assert np.signbit(s.u0_deg).tolist() == [False, True, True, False], s.u0_deg
    assert sum(kernel_steps) >= 40  # (the strided last_u0 steps may run in Python)


def _keys_and_types(a: Any, b: Any, where: str) -> None:
    assert list(vars(a)) == list(vars(b)), where
    for name in vars(a):  # (not ``_compute``, the deferred fields' maker: a C callable there)
        if not name.startswith("_"):
            assert type(vars(a)[name]) is type(vars(b)[name]), f"{where}.{name}"
    for f in dataclasses.fields(type(a)):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        assert type(va) is type(vb), f"{where}.{f.name}"
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, f"{where}.{f.name}"


def test_kernel_built_objects_carry_the_python_objects_fields() -> None:
    """B9: every object the DAQP kernel builds through ``__dict__`` (the step, its plan and
    reference, the backend's ``StepParameters``) has the Python-built one's keys, order and
    value types, and every dataclass field of it reads as on the Python object."""
    ref, cmp_ = pair(solver="daqp", command_rate_limit=True)
    rng = np.random.default_rng(15)
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    for _ in range(3):
        with python_step():
            a = ref.solve(x, NZ0 + 0.3, 0.01)
        b = cmp_.solve(x, NZ0 + 0.3, 0.01)
        x = _advance(ref, x, a, rng)
    assert "_mpc_kernel" in cmp_.backend.__dict__
    _keys_and_types(b, a, "MPCStep")
    _keys_and_types(b.plan, a.plan, "plan")
    _keys_and_types(b.reference, a.reference, "reference")
    pa, pb = ref.backend._params, cmp_.backend._params
    assert isinstance(pa, StepParameters) and isinstance(pb, StepParameters)
    _keys_and_types(pb, pa, "StepParameters")
    assert [f.name for f in dataclasses.fields(StepParameters)] == list(vars(pb))
