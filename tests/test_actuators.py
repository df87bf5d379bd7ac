"""Actuators: the JSBSim model and the Python model are one map; limits hold."""

from __future__ import annotations

import control
import numpy as np
import pytest

from aircraft.actuator import ActuatorBank
from aircraft.parameters import FRAME_DT_S, PLANT_ACTUATORS, SURFACES
from aircraft.plant import PlantConfig
from tests.plants import PLANT_KINDS, make


def _command_sequence(rng: np.random.Generator, trim: np.ndarray, n: int) -> np.ndarray:
    """Held random commands: small moves, big (rate-limited) jumps and beyond-travel ones."""
    cmds = []
    c = trim.copy()
    for k in range(n):
        if k % 40 == 0:
            c = trim + rng.choice([0.5, 4.0, 40.0]) * rng.choice([-1.0, 1.0], 4) * rng.uniform(0.5, 1, 4)
        cmds.append(c.copy())
    return np.array(cmds)


def test_jsbsim_actuators_equal_python_model_frame_by_frame(linear_model) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    plant = make("jsbsim", PlantConfig(duration_s=8.0), linear_model, log_frames=True)
    bank = ActuatorBank(PLANT_ACTUATORS)
    bank.reset(plant.command_deg)
    cmds = _command_sequence(rng, plant.command_deg, 200)
    lo = np.array([PLANT_ACTUATORS[s].min_deg for s in SURFACES])
    hi = np.array([PLANT_ACTUATORS[s].max_deg for s in SURFACES])
    expected = []
    for c in cmds:
        plant.step(c)
        for _ in range(4):
            expected.append(bank.step(c, lo, hi))
    assert plant.frame_log is not None
    got = np.array(plant.frame_log[1:])[:, 6:10]
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", PLANT_KINDS)
def test_rate_and_position_limits_hold(kind: str, linear_model) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    plant = make(kind, PlantConfig(duration_s=8.0), linear_model, log_frames=True)
    for c in _command_sequence(rng, plant.command_deg, 200):
        plant.step(c)
    assert plant.frame_log is not None
    pos = np.array(plant.frame_log)[:, 6:10]
    rate = np.array([PLANT_ACTUATORS[s].rate_limit_dps for s in SURFACES])
    steps = np.abs(np.diff(pos, axis=0))
    assert np.all(steps <= rate * FRAME_DT_S + 1e-9)
    assert steps.max() > 0.99 * rate.min() * FRAME_DT_S, "the test never reached the rate limit"
    lo = np.array([PLANT_ACTUATORS[s].min_deg for s in SURFACES])
    hi = np.array([PLANT_ACTUATORS[s].max_deg for s in SURFACES])
    assert np.all(pos >= lo - 1e-12) and np.all(pos <= hi + 1e-12)
    assert np.isclose(pos, lo).any() and np.isclose(pos, hi).any(), "limits never reached"


@pytest.mark.parametrize("surface", SURFACES)
def test_small_step_follows_the_third_order_model(surface: str) -> None:
    p = PLANT_ACTUATORS[surface]
    A, B = p.continuous()
    sys = control.ss(A, B, [[1, 0, 0]], [[0]])
    t = np.arange(0, 0.6, FRAME_DT_S)
    ref = control.step_response(sys, T=t).outputs * 0.1
    bank = ActuatorBank(PLANT_ACTUATORS)
    bank.reset(np.zeros(4))
    i = SURFACES.index(surface)
    got = [0.0]
    u = np.zeros(4)
    u[i] = 0.1
    for _ in t[1:]:
        got.append(bank.step(u, np.full(4, -30.0), np.full(4, 17.0))[i])
    np.testing.assert_allclose(got, np.ravel(ref), atol=1e-9)
    assert got[-1] == pytest.approx(0.1, rel=1e-3)
