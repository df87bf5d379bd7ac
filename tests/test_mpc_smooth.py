"""Command memory of the MPC (issue 9, item 4): the Δu cost with the augmented terminal
cost (LQR oracle), the hard command-rate rows, and the "off" switch restoring today's QP."""

from __future__ import annotations

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, PLANT_ACTUATORS, SURFACES
from ftmpc.control.mpc import MPCConfig, MPCStatus, OSQPSettings, TrackingMPC
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft, wide_actuators

TRIM_U = FIXTURE_TRIM.delta_deg
NZ0 = FIXTURE_TRIM.nz_g
TIGHT = OSQPSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=200_000, time_limit=0.0)
OFF = dict(input_rate_weight=0.0, command_rate_limit=False)  # today's QP (the switch)
WIDE = dict(nz_min_g=-50.0, nz_max_g=50.0, rate_constraints=False, rho1_exact=0.0, tightening=False)


def _x(model, rng: np.random.Generator) -> np.ndarray:  # type: ignore[no-untyped-def]
    lay = model.layout
    x = np.zeros(lay.n)
    x[lay.dynamic] = rng.normal(size=len(lay.dynamic)) * 1e-3
    return x


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_unconstrained_move_with_du_cost_is_the_augmented_lqr_law(solver: str) -> None:
    """Nothing active: u_0 - u_s = -K (x_0 - x_s) - K_prev (u_-1 - u_s), the infinite-horizon
    LQR of the system augmented with the previous command (Δu weight folded in)."""
    model = build_prediction_model(fixture_aircraft(), wide_actuators())
    m = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(osqp=TIGHT, input_rate_weight=10.0, solver=solver, **WIDE))
    assert np.abs(m.K_prev).max() > 1e-3  # the memory matters
    rng = np.random.default_rng(3)
    lay = model.layout
    for _ in range(4):
        m.reset()
        u_prev = TRIM_U + rng.uniform(-0.5, 0.5, 4)
        m.state.last_u0 = u_prev.copy()
        x = _x(model, rng)
        st = m.solve(x, NZ0 + rng.uniform(-0.2, 0.2))
        assert st.status is MPCStatus.SOLVED
        us = st.reference.u_s_deg - TRIM_U
        u_lqr = us - m.K @ (x[lay.dynamic] - st.reference.x_s) - m.K_prev @ (u_prev - TRIM_U - us)
        np.testing.assert_allclose(st.u0_deg - TRIM_U, u_lqr, atol=1e-4)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_predicted_commands_respect_the_hardware_rate(solver: str) -> None:
    """Every plan's command steps, u_0 - u_-1 included, stay within rate_limit * Ts of the
    hardware, while the unconstrained plan would step far beyond it."""
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    step = np.array([PLANT_ACTUATORS[s].rate_limit_dps for s in SURFACES]) * model.ts
    on = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(command_rate_limit=True, solver=solver))
    off = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver=solver, **OFF))
    x = np.zeros(model.layout.n)
    big = {}
    for name, m in (("on", on), ("off", off)):
        u_prev = m.state.last_u0.copy()
        steps = []
        for k in range(30):
            nu = NZ0 + (0.3 if k < 15 else -0.3)  # a doublet beyond the limits
            st = m.solve(x, nu)
            assert not st.fallback_used
            cmds = np.vstack([u_prev, st.plan.inputs_deg])
            steps.append(np.abs(np.diff(cmds, axis=0)).max(axis=0))
            if name == "on":
                assert np.all(np.abs(st.u0_deg - u_prev) <= step + 1e-12)  # applied: exact
                # the plan: to the solver's tolerance (OSQP's default: < 1 % of a step)
                tol = 1e-6 if solver == "daqp" else 0.01 * step
                assert np.all(np.abs(np.diff(cmds, axis=0)) <= step + tol)
            u_prev = st.u0_deg.copy()
        big[name] = np.max(steps)
    assert big["off"] > 2 * step.max()


def test_off_switch_restores_todays_qp() -> None:
    """input_rate_weight = 0 and command_rate_limit = False: the QP without command memory
    (no u_prev parameter, no Δu rows, no rate rows, the plain Riccati terminal cost)."""
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    a = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(**OFF))
    b = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(**OFF, rate_weight=0.1))  # built twice: same
    c = TrackingMPC(model, FIXTURE_TRIM, MPCConfig())
    assert a.qp.problem.Pa is None and not a.qp.problem.memory and c.qp.problem.memory
    assert a.qp.parameters.n == b.qp.parameters.n < c.qp.parameters.n
    assert (a.qp.P != b.qp.P).nnz == 0 and (a.qp.A != b.qp.A).nnz == 0
    assert np.array_equal(a.qp.Gq, b.qp.Gq) and np.array_equal(a.qp.Gl, b.qp.Gl)
    assert "command_rate" in c.row_layout and "command_rate" not in a.row_layout
