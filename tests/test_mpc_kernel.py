"""The compiled DAQP step (``ftmpc/_kernels/mpc.pyx``, issue 10) against the Python step,
bit for bit: every field of every step, the state between steps (the back-off's ring
buffer, DAQP's vectors, the last command), through reference changes, bound changes that
pin a surface (the equality set changes), non-finite inputs, the gust forecast, copies and
pickles of the step state and of the kernel mid-run (a DAQP ``Model`` itself cannot be
copied), a reset, and DAQP failures (the hand-over to the Python code after the
solve); with OSQP, the part of the step before the solver. The Python step is the same
module with the kernel switched off (``step._K = None``), run side by side on the same
inputs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, SURFACES
from ftmpc import _kernels
from ftmpc.control.mpc import MPCConfig, TrackingMPC
from ftmpc.control.mpc import step as step_module
from ftmpc.control.mpc.results import ArtificialReference, MPCPlan, MPCStep
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft
from tests.test_mpc import random_x_init

pytestmark = pytest.mark.skipif(_kernels.load("mpc") is None, reason="the mpc kernel was not built")

NZ0 = FIXTURE_TRIM.nz_g


@contextmanager
def python_step() -> Iterator[None]:
    """Run :func:`mpc_step`'s Python code (the reference) inside the block."""
    saved = step_module._K
    step_module._K = None
    try:
        yield
    finally:
        step_module._K = saved


def bits(a: Any) -> Any:
    """A bit-exact key of a value: arrays by their int64 view, floats by ``float.hex``."""
    if isinstance(a, np.ndarray):
        a = np.ascontiguousarray(a)
        if a.dtype == np.float64:
            return (a.shape, a.view(np.int64).tobytes())
        return (a.shape, str(a.dtype), a.tobytes())
    if isinstance(a, (float, np.floating)):
        return float(a).hex()
    if isinstance(a, tuple):
        return tuple(bits(x) for x in a)
    return a


def step_key(s: MPCStep) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(MPCStep):
        if f.name == "solve_time_s":
            continue
        v = getattr(s, f.name)
        if isinstance(v, (MPCPlan, ArtificialReference)):
            v = tuple(bits(getattr(v, g.name)) for g in dataclasses.fields(v))
        out[f.name] = bits(v)
    return out


def state_key(m: TrackingMPC) -> dict[str, Any]:
    st, b = m.state, m.backend
    sp = st.spread
    assert sp is not None
    names = ("var", "samples", "var_s", "plans_nz", "plans_nu", "plans_nz_s", "count", "run", "run_nu")
    keys = {name: bits(getattr(sp, name)) for name in names}
    keys.update(
        last_u0=bits(st.last_u0),
        steps=st.steps_since_good,
        qp=bits(m.qp_vectors()),
        last=None if m.last_solution() is None else bits(m.last_solution()),
    )
    if b.name == "daqp":
        keys.update(
            bl=bits(b._bl),
            bu=bits(b._bu),
            f=bits(b._f),
            p=bits(b._p),
            eq=bits(b._eq),
            sense=bits(b._sense),
            bounds_version=b._bounds_version,
        )
    else:
        keys.update(z=bits(b._last_z), y=bits(b._last_y))
    return keys


def pair(solver: str = "daqp", **cfg: Any) -> tuple[TrackingMPC, TrackingMPC]:
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    c = MPCConfig(solver=solver, nz_violation_probability=0.03, command_rate_limit=True, **cfg)
    return TrackingMPC(model, FIXTURE_TRIM, c), TrackingMPC(model, FIXTURE_TRIM, c)


def both(ref: TrackingMPC, cmp_: TrackingMPC, *args: Any, **kw: Any) -> MPCStep:
    with python_step():
        a = ref.solve(*args, **kw)
    b = cmp_.solve(*args, **kw)
    assert step_key(a) == step_key(b)
    assert state_key(ref) == state_key(cmp_)
    return b


@pytest.mark.parametrize(("solver", "seed"), [("daqp", 0), ("daqp", 1), ("daqp", 2), ("osqp", 0)])
def test_compiled_step_equals_the_python_step_bit_for_bit(
    solver: str, seed: int, kernel_steps: list[bool]
) -> None:
    """DAQP: the whole solved step compiled; OSQP: the part up to ``p`` (the same code)."""
    rng = np.random.default_rng(seed)
    ref, cmp_ = pair(solver)
    model = ref.qp.problem.model
    A, B = np.asarray(model.A), np.asarray(model.B)
    x = random_x_init(model, rng, 0.3)
    nu = NZ0 + 0.2
    for k in range(260):
        if k % 50 == 0:
            nu = NZ0 + rng.uniform(-0.6, 0.8)  # reference steps (the spread skips those samples)
        if k == 60:
            for m in (ref, cmp_):
                m.set_reference_bounds(SURFACES[1], -4.0, 3.0)
        if k == 90:  # a surface pinned: equal bounds, the equality set changes
            for m in (ref, cmp_):
                m.set_command_bounds(SURFACES[2], -1.5, -1.5)
                m.set_reference_bounds(SURFACES[2], -1.5, -1.5)
        if k == 140:
            for m in (ref, cmp_):
                m.reset_command_bounds()
                m.reset_reference_bounds()
        if k == 170:  # copied state and a copied / pickled kernel continue bit for bit
            ref.state = copy.deepcopy(ref.state)
            cmp_.state = copy.deepcopy(cmp_.state)  # (its plan closures do not pickle, either path)
            kern = cmp_.backend.__dict__["_mpc_kernel"]
            cmp_.backend._mpc_kernel = copy.deepcopy(kern)
        if k == 190:
            cmp_.state = copy.deepcopy(cmp_.state)
            cmp_.backend._mpc_kernel = pickle.loads(pickle.dumps(cmp_.backend._mpc_kernel))
        if k == 210:
            ref.reset()
            cmp_.reset()
        xin, nuin, eps = x, nu, float(rng.uniform(0.0, 0.05))
        if k == 100:
            xin = x.copy()
            xin[3] = math.nan
        if k == 101:
            nuin = math.inf
        if k == 102:
            eps = math.nan
        fc = float(rng.uniform(-0.03, 0.03)) if k % 3 == 0 else 0.0
        s = both(ref, cmp_, xin, nuin, eps, forecast_nz_g=fc)
        x = (
            A @ x
            + B @ (s.u0_deg - FIXTURE_TRIM.delta_deg)
            + 0.01 * rng.standard_normal(len(x)) * (np.abs(x) + 1e-3)
        )
    assert "_mpc_kernel" in cmp_.backend.__dict__  # the compiled path ran
    assert len(kernel_steps) == 260  # (the reference's steps ran with the kernel off)
    assert sum(kernel_steps) >= 255  # the kernel finished all but the non-finite inputs' steps
    assert cmp_.state.spread is not None and cmp_.state.spread.count == 50  # since the reset


def test_arrays_of_another_dtype_or_layout_run_the_python_step(kernel_steps: list[bool]) -> None:
    """The kernel reads its arrays through their data pointers: an int64 ``last_u0`` or a
    Fortran-ordered bound array is declined, and the Python step gives its own result
    (review B2: the kernel read the integers' bits as doubles)."""
    rng = np.random.default_rng(9)
    ref, cmp_ = pair()
    x = random_x_init(ref.qp.problem.model, rng, 0.3)
    for _ in range(5):
        both(ref, cmp_, x, NZ0 + 0.2, 0.01)
    assert kernel_steps == [True] * 5
    for m in (ref, cmp_):
        m.state.last_u0 = np.array([1, 2, -3, 4])
    both(ref, cmp_, x, NZ0 + 0.2, 0.01)
    assert kernel_steps[-1] is False
    both(ref, cmp_, x, NZ0 + 0.2, 0.01)  # last_u0 is the solver's float64 again
    assert kernel_steps[-1] is True


def test_daqp_failures_hand_over_to_the_python_code_bit_for_bit() -> None:
    """A failed hot-started solve (iteration limit): the cold retry, the fallback and the
    recovery are the Python code's, after the kernel's part of the step."""
    rng = np.random.default_rng(5)
    ref, cmp_ = pair()
    model = ref.qp.problem.model
    for k in range(40):
        x = random_x_init(model, rng)
        if k == 10:
            for m in (ref, cmp_):
                m.backend.model.settings = {"iter_limit": 1}
        if k == 25:
            for m in (ref, cmp_):
                m.backend.model.settings = {"iter_limit": 1000}
        s = both(ref, cmp_, x, NZ0 + 0.5, 0.0)
        if 10 <= k < 25:
            assert s.fallback_used and s.status.value == "max_iter_reached"


def test_spread_handed_over_and_command_replaced_rebind() -> None:
    """The model schedule hands the spread from one MPC to another and sets ``last_u0``
    (controller._switch_model): the kernel follows the objects, not stale pointers."""
    rng = np.random.default_rng(9)
    ref, cmp_ = pair()
    ref2, cmp2 = pair()
    model = ref.qp.problem.model
    for _ in range(30):
        both(ref, cmp_, random_x_init(model, rng, 0.2), NZ0 + 0.3, 0.0)
    for old, new in ((ref, ref2), (cmp_, cmp2)):
        new.reset()
        new.state.last_u0 = old.state.last_u0.copy()
        new.state.spread = old.state.spread
    for _ in range(30):
        both(ref2, cmp2, random_x_init(model, rng, 0.2), NZ0 + 0.3, 0.0)
    assert state_key(ref) == state_key(cmp_)  # the old ones' spread is the same object, advanced


def test_kernel_blas_products_are_numpys_matmul() -> None:
    """The kernel calls ``ndarray.dot`` where the Python writes ``@``: the same BLAS routine
    (ddot / dgemv), the same bits, on the shapes of the step."""
    rng = np.random.default_rng(3)
    for n in (4, 6, 14, 15, 16, 17, 33):
        for _ in range(200):
            a, b = rng.standard_normal(n), rng.standard_normal(n)
            assert bits(a @ b) == bits(a.dot(b))
    for _ in range(200):
        M, v = rng.standard_normal((21, 14)), rng.standard_normal(14)
        M[:, rng.random(14) < 0.5] = 0.0
        assert bits(M @ v) == bits(M.dot(v))


def test_numpy_clamps_return_the_second_operand_on_ties() -> None:
    """The kernel's ``np.maximum``/``np.minimum`` (``a > b ? a : b``) is numpy's, ±0 included."""
    z, nz = np.zeros(4), -np.zeros(4)
    assert np.signbit(np.maximum(nz, z)).tolist() == [False] * 4
    assert np.signbit(np.maximum(z, nz)).tolist() == [True] * 4
    assert np.signbit(np.minimum(nz, z)).tolist() == [False] * 4
    assert np.signbit(np.minimum(z, nz)).tolist() == [True] * 4
