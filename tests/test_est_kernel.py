"""The compiled estimator step (``ftmpc/_kernels/estimation.pyx``) against the Python step.

Issue 10: :class:`ftmpc._kernels.estimation.EstimatorStep` must give the bits of
:meth:`ftmpc.estimation.StateEstimator.step`'s Python code in every field of the state and
the output, on closed-loop runs of the synthetic fixture (saturation rule, frozen and reset
disturbances, a known drift, NaN and infinite measurements, copies and pickles mid-run) and
on random states; inputs it does not handle must fall through to the Python code (the same
results and errors). Skipped when the kernel is not built or ``FTMPC_KERNELS=python``.
"""

from __future__ import annotations

import copy
import pickle
from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, PLANT_ACTUATORS
from aircraft.signals import Measurement
from ftmpc import _kernels
from ftmpc.estimation import (
    EstimatorConfig,
    EstimatorInputError,
    EstimatorOutput,
    EstimatorState,
    StateEstimator,
)
from tests.linear_fixtures import FIXTURE_TRIM, FramePlant, fixture_aircraft, fixture_model

pytestmark = pytest.mark.skipif(_kernels.load("estimation") is None, reason="estimation kernel not built")

TRIM_U = np.asarray(FIXTURE_TRIM.delta_deg, dtype=float)

CASES = {
    "controller_default": dict(
        gust_state=True, gust_nz_stages=10, delays_frames={"delta": 4, "q": 4, "nz": 4}
    ),
    "plain": dict(),
    "exact_zoh_mixed_delays": dict(frame_model="exact_zoh", delays_frames={"delta": 7, "alpha": 5, "h": 1}),
    "gust_no_feed_forward": dict(gust_state=True, delays_frames={"V": 2, "theta": 6}),
}


def _bits(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, float | int) and not isinstance(a, bool):
        return type(a) is type(b) and float(a).hex() == float(b).hex()  # type: ignore[arg-type]
    x, y = np.asarray(a), np.asarray(b)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def _assert_same(
    a: tuple[EstimatorState, EstimatorOutput], b: tuple[EstimatorState, EstimatorOutput], tag: object
) -> None:
    for x, y in zip(a, b, strict=True):
        assert type(x) is type(y)
        assert list(x.__dict__) == list(y.__dict__), tag  # the same fields, in the same order
        for f in fields(x):
            assert _bits(getattr(x, f.name), getattr(y, f.name)), (tag, f.name)


def _python_twin(est: StateEstimator) -> StateEstimator:
    """A copy of ``est`` that runs the Python step (the reference)."""
    twin = copy.deepcopy(est)
    twin._kstep = None
    return twin


def _commands(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 6.0, size=(n // 3 + 1, 4))  # large enough to reach the stops
    u = TRIM_U + np.repeat(steps, 3, axis=0)[:n]
    u[30:45, 0] = MODEL_ACTUATORS["li"].max_deg + 3.0
    u[70:85, 3] = MODEL_ACTUATORS["ro"].min_deg - 3.0
    return u


def _with(m: Measurement, **kw: object) -> Measurement:
    d = dict(m.__dict__)
    d.update(kw)
    return Measurement(**d)  # type: ignore[arg-type]


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the NaN samples
@pytest.mark.parametrize("case", sorted(CASES))
def test_kernel_equals_python_step_closed_loop(case: str) -> None:
    """Each estimator holds its own state over a noisy 120-step run of the fixture: the
    kernel's (through :meth:`StateEstimator.update`) and the Python step's agree in every
    bit at every step, through saturation, freezes, resets, a drift, NaN/inf samples, and
    a pickled and a deep-copied estimator continuing mid-run."""
    delays = CASES[case].get("delays_frames", {})
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**CASES[case]))  # type: ignore[arg-type]
    assert est._kstep is not None
    ref = _python_twin(est)
    plant = FramePlant(
        fixture_aircraft(),
        actuators=dict(PLANT_ACTUATORS),
        clip_travel=True,
        delays_frames=delays,  # type: ignore[arg-type]
        noise_std={"q": 2e-4, "V": 0.05, "alpha": 5e-5, "theta": 5e-5, "h": 0.5, "nz": 2e-3, "delta": 0.02},
        seed=5,
    )
    cmds = _commands(120, seed=9)
    u, meas = TRIM_U, plant.measure()
    pairs = [(est, ref)]  # (kernel, Python) estimators fed the same inputs
    n_sat = 0
    for k, cmd in enumerate(cmds):
        ests = [e for p in pairs for e in p]
        if k == 20:
            for e in ests:
                e.freeze_elevator_disturbance("ri")
        if k == 50:
            for e in ests:
                e.reset_elevator_disturbance("lo", 0.3)
                e.set_frozen_disturbances([True, False, True, False])
        if k == 60:
            for e in ests:
                e.set_frozen_disturbances([False] * 4)
                e.set_aircraft_drift([1e-5, 2e-4, -1e-6, 0.0, 0.01])
        if k == 100:
            for e in ests:
                e.set_aircraft_drift(None)
        if k == 40:  # a pickled and a deep-copied pair continue beside the originals
            # (each against the Python step copied the same way: a pickle stores the gust
            # filter's matrices in another memory layout, which may change a BLAS rounding
            # on either path)
            pairs.append((pickle.loads(pickle.dumps(est)), _python_twin(pickle.loads(pickle.dumps(est)))))
            pairs.append((copy.deepcopy(est), _python_twin(est)))
            assert all(p[0]._kstep is not None for p in pairs)
        m = meas
        if k == 90:
            m = _with(meas, q=float("nan"))
        if k == 91:
            m = _with(meas, delta=np.array([np.nan, meas.delta[1], np.inf, meas.delta[3]]))
        if k == 92:  # exactly at a travel limit
            m = _with(meas, delta=np.array([MODEL_ACTUATORS["li"].max_deg, *meas.delta[1:]]))
        for j, (a, b) in enumerate(pairs):
            out, out_ref = a.update(m, u), b.update(m, u)
            _assert_same((a.state, out), (b.state, out_ref), (case, k, j))
            if j == 0:
                n_sat += int(out.saturation_reset.any())
        u = cmd
        meas = plant.step(u)
    assert n_sat > 0  # the saturation branch ran


def test_kernel_equals_python_step_random_states() -> None:
    """Random states and inputs (wide ranges, signs, exact limits, first step), the same
    input state for both steps: the same bits."""
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**CASES["controller_default"]))  # type: ignore[arg-type]
    ref = _python_twin(est)
    rng = np.random.default_rng(21)
    s0 = est.initial_state()
    lo = np.array([MODEL_ACTUATORS[s].min_deg for s in ("li", "ri", "lo", "ro")])
    for k in range(300):
        scale = 10.0 ** rng.integers(-3, 3)
        first = k % 10 == 0
        state = EstimatorState(
            step=k,
            x_el_post=rng.normal(0, scale, s0.x_el_post.shape),
            d=rng.normal(0, scale, 5),
            d_frozen=rng.random(4) < 0.3,
            el_hist=rng.normal(0, scale, s0.el_hist.shape),
            u_hist=rng.normal(0, scale, s0.u_hist.shape),
            x_init_prev=None if first else rng.normal(0, scale, est._lay.n),
            x_ac_prev=None if first or k % 10 == 5 else rng.normal(0, scale, est._nf),
            gust=rng.normal(0, scale, 2),
        )
        delta = TRIM_U + rng.normal(0, 5 * scale, 4)
        if k % 7 == 0:
            delta[k % 4] = lo[k % 4]
        m = Measurement(
            0.04 * k,
            *(float(v) for v in rng.normal(0, scale, 5) + FIXTURE_TRIM.longitudinal()),
            float(FIXTURE_TRIM.nz_g + rng.normal(0, 0.1)),
            delta,
        )
        u = TRIM_U + rng.normal(0, scale, 4)
        assert est._kstep is not None
        got = est._kstep.step(state, m, u)
        assert got is not None
        _assert_same(got, ref.step(state, m, u), k)


def test_unhandled_inputs_fall_through_to_python() -> None:
    """Lists, wrong shapes and non-contiguous state arrays: the kernel declines (None)
    and :meth:`StateEstimator.step` gives the Python step's result or error."""
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**CASES["controller_default"]))  # type: ignore[arg-type]
    ref = _python_twin(est)
    assert est._kstep is not None
    m = Measurement(0.0, *FIXTURE_TRIM.longitudinal().tolist(), FIXTURE_TRIM.nz_g, TRIM_U.copy())
    s = est.state
    assert est._kstep.step(s, m, TRIM_U.tolist()) is None
    _assert_same(est.step(s, m, TRIM_U.tolist()), ref.step(s, m, TRIM_U.tolist()), "list")
    wide = np.zeros((s.el_hist.shape[0], 2 * s.el_hist.shape[1]))
    s_nc = EstimatorState(**{**s.__dict__, "el_hist": wide[:, ::2]})
    assert not s_nc.el_hist.flags.c_contiguous and est._kstep.step(s_nc, m, TRIM_U) is None
    _assert_same(est.step(s_nc, m, TRIM_U), ref.step(s_nc, m, TRIM_U), "non-contiguous")
    with pytest.raises(EstimatorInputError, match="command must have shape"):
        est.step(s, m, TRIM_U[:3])
    with pytest.raises(EstimatorInputError, match=r"measurement\.delta must have shape"):
        est.step(s, _with(m, delta=TRIM_U[:3]), TRIM_U)
    s_f32 = EstimatorState(**{**s.__dict__, "d": s.d.astype(np.float32)})
    assert est._kstep.step(s_f32, m, TRIM_U) is None


def _outcome(f: Any) -> Any:
    try:
        return f()
    except Exception as exc:  # (the error itself is what is compared)
        return (type(exc), str(exc))


def test_state_arrays_of_another_shape_with_the_same_bytes_fall_through() -> None:
    """Review A5: a C-contiguous state array of the right byte count but another shape
    (the (H, 4) command history as (4, H), the (H + 1, 12) elevator history as
    (12, H + 1), the 5-vector d as (5, 1)) is not what the kernel reads: it declines
    and the Python step gives its own result or error. (It checked the byte count only.)"""
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**CASES["controller_default"]))  # type: ignore[arg-type]
    ref = _python_twin(est)
    assert est._kstep is not None
    m = Measurement(0.0, *FIXTURE_TRIM.longitudinal().tolist(), FIXTURE_TRIM.nz_g, TRIM_U.copy())
    s = est.state
    variants = {
        "u_hist": s.u_hist.reshape(s.u_hist.shape[::-1]),
        "el_hist": s.el_hist.reshape(s.el_hist.shape[::-1]),
        "d": s.d.reshape(-1, 1),
        "x_el_post": s.x_el_post.reshape(3, 4),
        "d_frozen": s.d_frozen.reshape(2, 2),
    }
    for name, arr in variants.items():
        assert arr.flags.c_contiguous and arr.nbytes == getattr(s, name).nbytes
        bad = EstimatorState(**{**s.__dict__, name: arr})
        assert est._kstep.step(bad, m, TRIM_U) is None, name
        a = _outcome(lambda: est.step(bad, m, TRIM_U))  # noqa: B023 (called at once)
        b = _outcome(lambda: ref.step(bad, m, TRIM_U))  # noqa: B023
        if isinstance(a, tuple) and isinstance(a[0], type):
            assert a == b, name
        else:
            _assert_same(a, b, name)


def test_kernel_pickles_and_prediction_eps_stays_python() -> None:
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**CASES["controller_default"]))  # type: ignore[arg-type]
    k = est._kstep
    assert k is not None
    k2 = pickle.loads(pickle.dumps(k))
    assert len(k2.args) == len(k.args)
    m = Measurement(0.0, *FIXTURE_TRIM.longitudinal().tolist(), FIXTURE_TRIM.nz_g, TRIM_U.copy())
    r1, r2 = k.step(est.state, m, TRIM_U), k2.step(est.state, m, TRIM_U)
    assert r1 is not None and r2 is not None
    _assert_same(r1, r2, "pickled kernel")
    # eps_model="prediction" is implemented by the Python step only
    assert (
        StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(eps_model="prediction"))._kstep is None
    )
