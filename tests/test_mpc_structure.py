"""Structure rules of the MPC package (issue 10): module size, one module per equation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ftmpc.control.mpc as mpc_pkg
from aircraft.parameters import MODEL_ACTUATORS
from ftmpc.control.mpc import MPCConfig, TrackingMPC, blocks
from ftmpc.control.mpc.step import parameters, sync_bounds
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft

MAX_LINES = 500


def test_no_mpc_module_over_500_lines() -> None:
    root = Path(mpc_pkg.__file__).parent
    sizes = {str(p.relative_to(root)): len(p.read_text().splitlines()) for p in root.rglob("*.py")}
    assert sizes, root
    over = {k: v for k, v in sizes.items() if v > MAX_LINES}
    assert not over, f"MPC modules over {MAX_LINES} lines: {over}"


def test_each_equation_block_has_its_builder_module() -> None:
    """The paper-to-code table (README, blocks/__init__): each builder in its equation's module."""
    where = {f.__name__: f.__module__.rsplit(".", 1)[-1] for f in blocks.CONSTRAINT_BUILDERS}
    where |= {f.__name__: f.__module__.rsplit(".", 1)[-1] for f in blocks.COST_BUILDERS}
    where["slack_penalties"] = blocks.slack_penalties.__module__.rsplit(".", 1)[-1]
    assert where == {
        "initial_state": "prediction",  # (7h)
        "dynamics": "prediction",  # (7b)
        "effective_positions": "trajectory",  # (7d)
        "commands": "trajectory",
        "rates": "trajectory",
        "command_rates": "trajectory",
        "load_factor": "trajectory",
        "slacks_nonnegative": "slacks",  # (7f)
        "slack_penalties": "slacks",
        "reference_positions": "reference",  # (7e)
        "reference_commands": "reference",
        "reference_load_factor": "reference",
        "offset_epigraph": "reference",  # (8), exact offset
        "state_tracking": "cost",  # (7a), (8)
        "input_tracking": "cost",
        "offset_cost": "cost",
        "allocation_cost": "cost",
        "input_rate_cost": "cost",
    }
    names = [f.__name__ for f in blocks.CONSTRAINT_BUILDERS]
    assert names[:2] == ["initial_state", "dynamics"]  # the equality rows the condensing eliminates


def _plain_parameters(m, x, lo, hi, nu, u_prev, backoff):  # type: ignore[no-untyped-def]
    """The slice-by-slice formula of ``p`` by the named layout (what parameters() replaced)."""
    pr, pl = m.qp.problem, m.qp.parameters
    p = np.empty(pl.n)
    p[pl.x_init] = x[pr.dy]
    p[pl.w] = x[pr.pa]
    p[pl.g] = m.state.g_dev
    p[pl.nz_s_lo], p[pl.nz_s_hi], p[pl.nu] = lo, hi, nu
    if pl.n_backoff:
        p[pl.nz_backoff] = backoff
    pq = [x[pr.pa], [nu]]
    if pl.n_memory:
        p[pl.u_prev] = u_prev - pr.trim.delta_deg
        pq.append(u_prev - pr.trim.delta_deg)
    return p, np.concatenate(pq)


@pytest.mark.parametrize("probability", [0.03, None])
def test_parameters_follow_the_named_layout_bit_for_bit(probability: float | None) -> None:
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    m = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(nz_violation_probability=probability))
    m.set_reference_bounds("lo", -10.0, 5.0)
    sync_bounds(m.qp, m.state, m.bounds)
    rng = np.random.default_rng(4)
    x = rng.standard_normal(model.layout.n)
    u_prev = FIXTURE_TRIM.delta_deg + rng.standard_normal(4)
    b = rng.random(m.qp.parameters.n_backoff)
    got = parameters(m.qp, m.state, x, -0.4, 0.6, 0.1, u_prev, b if probability else None)
    p, pq = _plain_parameters(m, x, -0.4, 0.6, 0.1, u_prev, b)
    assert got.p.tobytes() == p.tobytes()
    assert got.pq.tobytes() == pq.tobytes()
    if probability:  # (no back-off entries to check without the chance constraint)
        with pytest.raises(ValueError, match="backoff"):
            parameters(m.qp, m.state, x, -0.4, 0.6, 0.1, u_prev, b[:-1])
    m.state.g_dev = m.state.g_dev[:-1]  # a wrong-length piece of p
    with pytest.raises(ValueError, match="parameter vector p"):
        parameters(m.qp, m.state, x, -0.4, 0.6, 0.1, u_prev, b if probability else None)


def test_fast_constructors_build_the_same_frozen_instances() -> None:
    import dataclasses

    from ftmpc.control.mpc.backends.base import SolveResult, StepParameters
    from ftmpc.control.mpc.results import MPCStatus

    a, b = np.arange(3.0), np.arange(2.0)
    sp_fast = StepParameters.of(a, b, a, b, 7)
    plain = StepParameters(a, b, a, b, 7)
    assert vars(sp_fast).keys() == vars(plain).keys()
    assert all(vars(sp_fast)[k] is vars(plain)[k] for k in vars(plain))
    r = SolveResult.of(MPCStatus.SOLVED, 3, lambda: 1.5, a, None)
    assert (r.status, r.iterations, r.objective, r.full, r.nz_states) == (
        MPCStatus.SOLVED,
        3,
        1.5,
        None,
        None,
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.iterations = 4  # type: ignore[misc]
    with pytest.raises(TypeError):  # every field, no more
        SolveResult.of(MPCStatus.SOLVED, 3, None, a, None, None, None)  # type: ignore[call-arg]


def test_plan_nz_equals_the_full_plan_arrays_bit_for_bit() -> None:
    """The flat scatter of the nz states gives plan_arrays' nz exactly (finite states)."""
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    m = TrackingMPC(model, FIXTURE_TRIM)
    maps = m.qp.solution_maps
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = rng.standard_normal(m.qp.n_variables)
        d = rng.standard_normal(len(m.problem.pa))
        assert maps.plan_nz(z[maps.nz_rows], d).tobytes() == maps.plan_arrays(z, d)[2].tobytes()
