"""MPC for tracking (ftmpc.control.mpc), eqs. (7)-(8), on the synthetic fixture (no JSBSim).

Tolerances: OSQP stops at ``eps_abs + eps_rel * max(...)`` in *scaled* units (1 scaled
unit = 10 deg of surface), i.e. about 1e-3 scaled = 0.01 deg for the default settings;
hard-constraint checks allow :data:`TOL_DEG`. Exact-formulation checks run OSQP with
tight tolerances (:data:`TIGHT`) and compare to 1e-4 deg.
"""

from __future__ import annotations

import dataclasses
import pickle
from typing import Any

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from aircraft.parameters import MODEL_ACTUATORS, PLANT_ACTUATORS, SURFACES
from ftmpc.control.mpc import (
    ArtificialReference,
    ExportedQP,
    FallbackSource,
    MPCConfig,
    MPCInputError,
    MPCPlan,
    MPCStatus,
    MPCStep,
    OSQPSettings,
    TrackingMPC,
)
from ftmpc.control.mpc.backends.osqp import OSQP_STATUS_MAP, map_status
from ftmpc.errors import ConfigError
from ftmpc.estimation import EstimatorConfig, StateEstimator
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import (
    FIXTURE_TRIM,
    FramePlant,
    fixture_aircraft,
    fixture_model,
    wide_actuators,
)

TRIM_U = FIXTURE_TRIM.delta_deg
NZ0 = FIXTURE_TRIM.nz_g
TOL_DEG = 0.02
TIGHT = OSQPSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=200_000, time_limit=0.0)


def osqp_config(**changes: Any) -> MPCConfig:
    """The MPC config of these tests: OSQP (the default is DAQP; its own tests are in
    tests/test_mpc_backends.py) with ``changes``."""
    return MPCConfig(solver="osqp", **changes)


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return fixture_model()


@pytest.fixture(scope="module")
def mpc(model):  # type: ignore[no-untyped-def]
    return TrackingMPC(model, FIXTURE_TRIM, osqp_config())


def random_x_init(model, rng: np.random.Generator, d_scale: float = 1.0) -> np.ndarray:  # type: ignore[no-untyped-def]
    """A plausible augmented state: a manoeuvre in progress, surfaces inside their travel."""
    lay = model.layout
    x = np.zeros(model.n)
    x[0] = rng.uniform(-1, 1) * np.radians(3.0)  # q
    x[1] = rng.uniform(-15, 15)  # V [ft/s]
    x[2] = rng.uniform(-1, 1) * np.radians(1.5)  # alpha
    x[lay.position] = rng.uniform(-6, 6, 4)
    x[lay.rate] = rng.uniform(-15, 15, 4)
    x[lay.acceleration] = rng.uniform(-200, 200, 4)
    x[lay.d_nz] = d_scale * rng.uniform(-0.05, 0.05)
    x[lay.d_delta] = d_scale * rng.uniform(-0.5, 0.5, 4)
    return x


def full_p(qp: ExportedQP) -> sp.csc_matrix:
    return (qp.P + sp.triu(qp.P, 1).T).tocsc()


def objective(qp: ExportedQP, z: np.ndarray) -> float:
    return float(0.5 * z @ (full_p(qp) @ z) + qp.q @ z)


def solve_clarabel(qp: ExportedQP) -> np.ndarray:
    clarabel = pytest.importorskip("clarabel")
    A = qp.A.tocsr()
    eq = np.isfinite(qp.l) & np.isfinite(qp.u) & (qp.u - qp.l == 0)
    up = np.isfinite(qp.u) & ~eq
    lo = np.isfinite(qp.l) & ~eq
    Acl = sp.vstack([A[eq], A[up], -A[lo]]).tocsc()
    b = np.concatenate([qp.u[eq], qp.u[up], -qp.l[lo]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(up.sum() + lo.sum()))]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sp.triu(full_p(qp)).tocsc(), qp.q, Acl, b, cones, s).solve()
    assert str(sol.status) == "Solved"
    return np.array(sol.x)


# --- (7c), (7g): the steady-state manifold ------------------------------------------------
def test_M_theta_gives_steady_states_and_N_theta_their_outputs(model, mpc) -> None:  # type: ignore[no-untyped-def]
    lay = model.layout
    dy, pa = lay.dynamic, lay.parametric
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    rng = np.random.default_rng(0)
    assert mpc.n_theta == 4
    for _ in range(20):
        theta = rng.normal(size=4)
        w = rng.normal(size=len(pa)) * np.array([10.0, 0.05, 0.5, 0.5, 0.5, 0.5])
        xu = mpc.M_theta @ theta + mpc.L_d @ w
        x_s, u_s = xu[: len(dy)], xu[len(dy) :]
        full = np.zeros(model.n)
        full[dy], full[pa] = x_s, w
        residual = A @ full + B @ u_s - full  # a steady state of the whole augmented model
        assert np.abs(residual).max() < 1e-10 * max(1.0, np.abs(full).max())
        np.testing.assert_allclose(C @ full, mpc.N_theta @ theta + mpc.N_d @ w, atol=1e-10)
        # unit DC gain of the actuators: steady positions = steady commands
        np.testing.assert_allclose(full[lay.position], u_s, atol=1e-10)


# --- unconstrained oracle: KKT and LQR ---------------------------------------------------------
def test_unconstrained_first_move_is_the_kkt_optimum_and_the_lqr_law() -> None:
    model = build_prediction_model(fixture_aircraft(), wide_actuators())
    wide = dict(nz_min_g=-50.0, nz_max_g=50.0, rate_constraints=False, rho1_exact=0.0, tightening=False)
    mpcs = {
        "tight": TrackingMPC(model, FIXTURE_TRIM, osqp_config(osqp=TIGHT, **wide)),
        "default": TrackingMPC(model, FIXTURE_TRIM, osqp_config(**wide)),
    }
    rng = np.random.default_rng(1)
    lay = model.layout
    for _ in range(5):
        x = random_x_init(model, rng)
        nu = NZ0 + rng.uniform(-0.3, 0.3)
        u_prev = mpcs["tight"].state.last_u0 - TRIM_U  # u_-1 of the command memory
        steps = {k: m.solve(x, nu) for k, m in mpcs.items()}
        m = mpcs["tight"]
        qp = m.export_qp()
        # KKT of the equality-constrained QP (x0 and dynamics), slacks and t fixed at 0.
        keep = np.r_[qp.layout["x"], qp.layout["u"], qp.layout["theta"]]
        rows = np.r_[qp.row_layout["initial"], qp.row_layout["dynamics"]]
        P = full_p(qp)[keep][:, keep].toarray()
        Aeq = qp.A.tocsr()[rows][:, keep].toarray()
        b = qp.l[rows]
        n, me = len(keep), len(rows)
        K = np.block([[P, Aeq.T], [Aeq, np.zeros((me, me))]])
        z = np.linalg.solve(K, np.concatenate([-qp.q[keep], b]))[:n]
        u_kkt = (z * qp.variable_scale[keep])[qp.layout["u"]][:4] + TRIM_U
        for k, st in steps.items():
            assert st.status is MPCStatus.SOLVED
            assert st.nz_slack_max_g < 1e-6 and st.rate_slack_dps < 1e-6
            tol = 1e-4 if k == "tight" else 0.05  # deg; default OSQP: ~0.1 % of travel
            np.testing.assert_allclose(st.u0_deg, u_kkt, atol=tol)
        # LQR: u0 = u_s - K (x0 - x_s) - K_prev (u_-1 - u_s) with the optimiser's θ (the
        # default Δu cost folded into the augmented LQR).
        st = steps["tight"]
        x0 = x[lay.dynamic]
        us = st.reference.u_s_deg - TRIM_U
        u_lqr = us - m.K @ (x0 - st.reference.x_s) - m.K_prev @ (u_prev - us)
        np.testing.assert_allclose(st.u0_deg - TRIM_U, u_lqr, atol=1e-4)


# --- (7d), (7e): constraints of every plan -----------------------------------------------------
def test_every_plan_meets_its_hard_constraints(model, mpc) -> None:  # type: ignore[no-untyped-def]
    lo = np.array([MODEL_ACTUATORS[s].min_deg for s in SURFACES])
    hi = np.array([MODEL_ACTUATORS[s].max_deg for s in SURFACES])
    rng = np.random.default_rng(2)
    mpc.reset()
    for trial in range(40):
        x = random_x_init(model, rng)
        nu = rng.uniform(0.5, 1.5)
        pinned = trial % 4 == 3
        if pinned:
            mpc.set_reference_bounds("li", -3.0, -3.0)
            mpc.set_reference_bounds("ri", -2.0, 1.0)
        st = mpc.solve(x, nu, eps_nl=rng.uniform(0.0, 0.5))
        assert st.status is MPCStatus.SOLVED and not st.fallback_used
        eff = st.plan.effective_position_deg[1:]
        assert np.all(eff >= lo - TOL_DEG) and np.all(eff <= hi + TOL_DEG)
        cmd = st.plan.inputs_deg
        assert np.all(cmd >= lo - TOL_DEG) and np.all(cmd <= hi + TOL_DEG)
        assert np.all(st.u0_deg >= lo) and np.all(st.u0_deg <= hi)
        ref = st.reference
        g = np.array([mpc.reference_bounds[s] for s in SURFACES])
        assert np.all(ref.delta_eff_s_deg >= g[:, 0] - TOL_DEG)
        assert np.all(ref.delta_eff_s_deg <= g[:, 1] + TOL_DEG)
        assert np.all(ref.u_s_deg >= lo - TOL_DEG) and np.all(ref.u_s_deg <= hi + TOL_DEG)
        # the plan is a trajectory of the model (7b) from x_init (7h)
        np.testing.assert_allclose(st.plan.states[0], x[model.layout.dynamic], rtol=1e-4, atol=1e-4)
        # soft nz: the reported slack covers every violation of the plan on the stages
        # the rows bound (k_0..N: after the elevator's inverse response)
        nz_k = st.plan.nz_g[mpc.problem.nz_first_stage :]
        viol = np.maximum(nz_k - mpc.config.nz_max_g, mpc.config.nz_min_g - nz_k).max()
        assert viol <= st.nz_slack_max_g + 1e-3
        if pinned:
            assert ref.delta_eff_s_deg[0] == pytest.approx(-3.0, abs=TOL_DEG)
            mpc.reset_reference_bounds()


def test_nz_slack_is_zero_when_the_limits_can_be_met(model, mpc) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    mpc.reset()
    for _ in range(20):
        x = np.zeros(model.n)
        x[model.layout.d_nz] = rng.uniform(-0.02, 0.02)
        st = mpc.solve(x, rng.uniform(0.85, 1.15))
        assert st.status is MPCStatus.SOLVED
        assert st.nz_slack_max_g < 1e-4 and st.steady_nz_slack_g < 1e-4
        assert np.all(st.plan.nz_g <= mpc.config.nz_max_g + 1e-4)
        assert np.all(st.plan.nz_g >= mpc.config.nz_min_g - 1e-4)


# --- cross-check with an independent solver ----------------------------------------------------
@pytest.mark.parametrize("memory", [False, True], ids=["no-command-memory", "default"])
def test_exported_qp_resolved_by_clarabel_matches_osqp(model, memory: bool) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("clarabel")
    # The paper's nz setting (no back-off): OSQP's accuracy below was measured on that QP. With
    # the default back-off (p = 3 %) OSQP at eps 1e-4 is 2.1 % off the objective on these
    # trials (1e-6: 0.02 %); the QP itself is checked exactly against DAQP in the next test.
    paper = {"nz_violation_probability": None}
    cfg = (
        osqp_config(**paper)
        if memory
        else osqp_config(input_rate_weight=0.0, command_rate_limit=False, **paper)
    )
    mpc = TrackingMPC(model, FIXTURE_TRIM, cfg)
    # With the hard command-rate rows active OSQP's default tolerance leaves them violated by
    # up to ~4e-4 scaled units (0.004 deg) and its objective up to 0.7 % below the exact
    # optimum (measured on these 12 trials); without them 0.5 % holds.
    f_tol = 1e-2 if memory else 5e-3
    rng = np.random.default_rng(4)
    for trial in range(12):
        x = random_x_init(model, rng, d_scale=0.3)
        nu = rng.uniform(0.7, 1.3) if trial % 3 else NZ0 + 0.5  # last: beyond the limit
        st = mpc.solve(x, nu, eps_nl=0.1)
        assert st.status is MPCStatus.SOLVED
        qp = mpc.export_qp()
        z_ref = solve_clarabel(qp)
        z = mpc.last_solution()
        assert z is not None
        u_ref = (z_ref * qp.variable_scale)[qp.layout["u"]][:4] + TRIM_U
        np.testing.assert_allclose(st.plan.inputs_deg[0], u_ref, atol=0.05)
        f, f_ref = objective(qp, z), objective(qp, z_ref)
        # OSQP may sit slightly outside the feasible set (within its tolerance), so its
        # objective can be a little below the exact optimum, too.
        assert abs(f - f_ref) <= f_tol * max(1.0, abs(f_ref))
        Az = qp.A @ z
        assert np.all(Az >= qp.l - 2e-3) and np.all(Az <= qp.u + 2e-3)


def test_exported_qp_with_the_default_backoff_resolved_by_clarabel_matches_daqp(model) -> None:  # type: ignore[no-untyped-def]
    """The default MPC (DAQP, chance-constrained back-off p = 3 %): the QP it solves, exported
    with the back-off in its bounds, has Clarabel's optimum (an exact solver against an
    exact one)."""
    pytest.importorskip("clarabel")
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig())
    assert mpc.config.nz_violation_probability == 0.03
    rng = np.random.default_rng(4)
    for trial in range(12):
        x = random_x_init(model, rng, d_scale=0.3)
        nu = rng.uniform(0.7, 1.3) if trial % 3 else NZ0 + 0.5
        st = mpc.solve(x, nu, eps_nl=0.1)
        assert st.status is MPCStatus.SOLVED and st.nz_backoff_g.size == mpc.config.horizon
        qp = mpc.export_qp()
        z_ref, z = solve_clarabel(qp), mpc.last_solution()
        assert z is not None
        u_ref = (z_ref * qp.variable_scale)[qp.layout["u"]][:4] + TRIM_U
        np.testing.assert_allclose(st.plan.inputs_deg[0], u_ref, atol=1e-4)
        f, f_ref = objective(qp, z), objective(qp, z_ref)
        assert abs(f - f_ref) <= 1e-6 * max(1.0, abs(f_ref))


def test_export_save_load_roundtrip(tmp_path, mpc) -> None:  # type: ignore[no-untyped-def]
    mpc.solve(np.zeros(mpc.model.n), NZ0 + 0.1)
    qp = mpc.export_qp()
    assert sp.isspmatrix_csc(qp.P) and sp.tril(qp.P, -1).nnz == 0  # upper triangle
    assert qp.P.shape == (mpc.n_variables, mpc.n_variables)
    assert qp.A.shape == (mpc.n_constraints, mpc.n_variables)
    assert set(qp.layout) == {"x", "u", "theta", "s_nz", "s_rate", "s_nz_steady", "t_offset"}
    path = qp.save(tmp_path / "qp.npz")
    back = ExportedQP.load(path)
    assert (back.P != qp.P).nnz == 0 and (back.A != qp.A).nnz == 0
    for name in ("q", "l", "u", "variable_scale"):
        np.testing.assert_array_equal(getattr(back, name), getattr(qp, name))
    assert back.layout == qp.layout and back.row_layout == qp.row_layout


# --- reconfiguration: vectors only ---------------------------------------------------------
def _reconfigure_and_solve(mpc: TrackingMPC, n: int) -> tuple[MPCStep, MPCStep]:
    st0 = mpc.solve(np.zeros(n), NZ0 + 0.15)
    mpc.set_reference_bounds("li", -4.0, -4.0)
    mpc.set_reference_bounds("ri", -4.0, -4.0)
    st1 = mpc.solve(np.zeros(n), NZ0 + 0.15)
    mpc.set_all_reference_bounds([[-30.0, 17.0]] * 4)
    mpc.solve(np.zeros(n), NZ0 + 0.15)
    return st0, st1


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_reconfiguration_changes_vectors_only(model, solver) -> None:  # type: ignore[no-untyped-def]
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver=solver))
    obj = mpc.solver  # osqp.OSQP or daqp.Model, set up once in the constructor
    calls: list[set[str]] = []
    original = obj.update

    class Spy:  # records the keyword names of every update (the extension type is sealed)
        def __init__(self, inner):  # type: ignore[no-untyped-def]
            self._inner = inner

        def __getattr__(self, name):  # type: ignore[no-untyped-def]
            return getattr(self._inner, name)

        def update(self, **kw):  # type: ignore[no-untyped-def]
            calls.append(set(kw))
            return original(**kw)

    if solver == "osqp":
        mpc.backend.solver = Spy(obj)  # type: ignore[attr-defined]
        allowed = {"q", "l", "u"}
    else:
        mpc.backend.model = Spy(obj)  # type: ignore[attr-defined]
        allowed = {"f", "bupper", "blower", "sense"}  # sense: only when pinned rows change
    P_before, A_before = mpc.export_qp().P, mpc.export_qp().A
    st0, st1 = _reconfigure_and_solve(mpc, model.n)
    assert mpc.setup_count == 1
    assert calls and all(c <= allowed for c in calls)
    qp = mpc.export_qp()
    assert (P_before != qp.P).nnz == 0 and (A_before != qp.A).nnz == 0
    assert st1.reference.delta_eff_s_deg[:2] == pytest.approx([-4.0, -4.0], abs=TOL_DEG)
    assert not np.allclose(st0.reference.delta_eff_s_deg, st1.reference.delta_eff_s_deg)


def test_plan_and_reference_of_a_solve_behave_as_plain_dataclasses(model, mpc) -> None:  # type: ignore[no-untyped-def]
    # solve() computes the plan's and reference's arrays when first read: the values are
    # those of the solution, and copies/pickles are ordinary instances.
    u_prev = mpc.state.last_u0.copy()
    st = mpc.solve(random_x_init(model, np.random.default_rng(11)), NZ0 + 0.1)
    z = mpc.last_solution()
    assert z is not None
    lay, scale = mpc.layout, mpc.export_qp().variable_scale
    u = (scale * z)[lay["u"]].reshape(mpc.N, 4) + TRIM_U
    np.testing.assert_array_equal(st.plan.inputs_deg, u)
    # applied: the first move within the command-rate step of u_-1 (exactly), then the travel
    r = mpc.qp.problem.rate_step
    np.testing.assert_array_equal(st.u0_deg, np.clip(np.clip(u[0], u_prev - r, u_prev + r), -30.0, 17.0))
    np.testing.assert_array_equal(st.reference.theta, z[lay["theta"]])
    assert st.plan.states.shape == (mpc.N + 1, len(mpc.dynamic_state_names))
    for obj, cls in ((st.plan, MPCPlan), (st.reference, ArtificialReference)):
        back = pickle.loads(pickle.dumps(obj))
        assert type(back) is cls
        for f in dataclasses.fields(cls):
            np.testing.assert_array_equal(getattr(back, f.name), getattr(obj, f.name))
        assert repr(obj).startswith(type(obj).__name__)
    moved = dataclasses.replace(st.plan, nz_g=st.plan.nz_g + 1.0)
    np.testing.assert_array_equal(moved.nz_g, st.plan.nz_g + 1.0)
    with pytest.raises(AttributeError):
        _ = st.plan.no_such_field  # type: ignore[attr-defined]


def test_command_bounds_option_pins_the_planned_commands(model) -> None:  # type: ignore[no-untyped-def]
    mpc = TrackingMPC(model, FIXTURE_TRIM, osqp_config())
    solver = mpc.solver
    mpc.set_reference_bounds("li", -2.5, -2.5)
    mpc.set_command_bounds("li", -2.5, -2.5)
    st = mpc.solve(random_x_init(model, np.random.default_rng(6), d_scale=0.0), NZ0 + 0.1)
    assert st.status is MPCStatus.SOLVED
    np.testing.assert_allclose(st.plan.inputs_deg[:, 0], -2.5, atol=TOL_DEG)
    assert st.u0_deg[0] == -2.5
    assert mpc.solver is solver and mpc.setup_count == 1
    assert mpc.command_bounds["li"] == (-2.5, -2.5)
    mpc.reset_command_bounds()
    assert mpc.command_bounds["li"] == (MODEL_ACTUATORS["li"].min_deg, MODEL_ACTUATORS["li"].max_deg)
    with pytest.raises(MPCInputError, match="inside the travel"):
        mpc.set_command_bounds("ro", -40.0, 0.0)


def test_reference_bound_errors(mpc) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(MPCInputError, match="'left_inner'"):
        mpc.set_reference_bounds("left_inner", -1.0, 1.0)
    with pytest.raises(MPCInputError, match=r"'lo'.*lower 2\.0 deg > upper 1\.0 deg"):
        mpc.set_reference_bounds("lo", 2.0, 1.0)
    with pytest.raises(MPCInputError, match="finite"):
        mpc.set_reference_bounds("lo", float("nan"), 1.0)
    with pytest.raises(MPCInputError, match=r"\(4, 2\)"):
        mpc.set_all_reference_bounds([[0.0, 1.0]] * 3)
    with pytest.raises(MPCInputError, match="x_init"):
        mpc.solve(np.zeros(5), 1.0)


def test_osqp_settings_are_passed_explicitly_and_read_back(mpc) -> None:  # type: ignore[no-untyped-def]
    expected = mpc.config.osqp.as_osqp_kwargs()
    got = mpc.solver_settings()
    assert set(got) == set(expected)
    for name, value in expected.items():
        assert float(got[name]) == pytest.approx(float(value)), name
    # eps 5e-5 (session 10: derived from the first-move accuracy, docs/osqp_tuning.md)
    assert got["eps_abs"] == got["eps_rel"] == 5e-5 and got["check_termination"] == 5
    assert got["polishing"] == 0 and got["adaptive_rho"] == 1 and got["check_dualgap"] == 0
    custom = TrackingMPC(
        mpc.model,
        FIXTURE_TRIM,
        osqp_config(osqp=OSQPSettings(eps_abs=3e-5, max_iter=777, time_limit=0.005, rho=0.2)),
    )
    s = custom.solver_settings()
    assert (s["eps_abs"], s["max_iter"], s["time_limit"], s["rho"]) == (3e-5, 777, 0.005, 0.2)


def test_status_mapping_uses_osqp_values_not_strings() -> None:
    assert OSQP_STATUS_MAP[int(osqp.SolverStatus.OSQP_SOLVED)] is MPCStatus.SOLVED
    # an interrupted solve (SIGINT) is Ctrl-C, never a fallback
    with pytest.raises(KeyboardInterrupt):
        map_status(int(osqp.SolverStatus.OSQP_SIGINT))
    assert map_status(int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)) is MPCStatus.MAX_ITER_REACHED
    inacc = OSQP_STATUS_MAP[int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)]
    assert inacc is MPCStatus.SOLVED_INACCURATE and not inacc.ok
    assert OSQP_STATUS_MAP[int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)] is MPCStatus.MAX_ITER_REACHED
    assert len(OSQP_STATUS_MAP) == len(osqp.SolverStatus)


def test_fallback_previous_plan_then_hold(model) -> None:  # type: ignore[no-untyped-def]
    mpc = TrackingMPC(model, FIXTURE_TRIM, osqp_config(horizon=5))
    x = np.zeros(model.n)
    good = mpc.solve(x, NZ0 + 0.1)
    assert good.status is MPCStatus.SOLVED and good.fallback_source is FallbackSource.NONE
    mpc.solver.update_settings(max_iter=1)  # sabotage: every solve stops after 1 iteration
    applied = []
    for j in range(1, 7):
        st = mpc.solve(x + 0.01 * j, NZ0 + 0.1)
        assert st.fallback_used and st.status is MPCStatus.MAX_ITER_REACHED
        applied.append((st.fallback_source, st.u0_deg))
        if j < 5:
            assert st.fallback_source is FallbackSource.PREVIOUS_PLAN
            np.testing.assert_array_equal(st.u0_deg, good.plan.inputs_deg[j])
        else:
            assert st.fallback_source is FallbackSource.HOLD_LAST
            np.testing.assert_array_equal(st.u0_deg, good.plan.inputs_deg[4])
        assert np.isnan(st.reference.nz_s_g)
    # non-finite input: no solve, fallback, flagged
    mpc.solver.update_settings(max_iter=4000)
    bad = x.copy()
    bad[0] = np.nan
    st = mpc.solve(bad, NZ0)
    assert st.status is MPCStatus.INVALID_INPUT and st.fallback_used
    # no plan at all: hold the last command (trim at start)
    fresh = TrackingMPC(model, FIXTURE_TRIM, osqp_config(osqp=OSQPSettings(max_iter=1)))
    st = fresh.solve(random_x_init(model, np.random.default_rng(5)), NZ0 + 0.2)
    assert st.fallback_source is FallbackSource.HOLD_LAST
    np.testing.assert_array_equal(st.u0_deg, TRIM_U)


def model_loop(mpc: TrackingMPC, x: np.ndarray, nu: float, eps_nl: float, steps: int):  # type: ignore[no-untyped-def]
    """Closed loop on the prediction model itself (x <- the plan's x_1)."""
    x = x.copy()
    for _ in range(steps):
        st = mpc.solve(x, nu, eps_nl)
        x[mpc.model.layout.dynamic] = st.plan.states[1]
    return st


def test_tightening_by_eps_nl_and_clamp(model) -> None:  # type: ignore[no-untyped-def]
    # the paper's eps_nl tightening (the default back-off replaces it: tests/test_mpc_backoff.py)
    cfg = osqp_config(k_eps_g=0.1, steady_nz_margin_g=0.0, nz_violation_probability=None)
    mpc = TrackingMPC(model, FIXTURE_TRIM, cfg)
    x = np.zeros(model.n)
    st = model_loop(mpc, x, 2.0, eps_nl=0.5, steps=150)  # reference far above the limit
    assert st.steady_nz_bounds_g == pytest.approx((0.85, 1.15))
    assert not st.tightening_clamped
    assert st.reference.nz_s_g == pytest.approx(1.15, abs=2e-3)
    assert st.plan.nz_g[0] == pytest.approx(1.15, abs=2e-3)
    st = mpc.solve(x, 2.0, eps_nl=3.0)  # 0.3 g each side: empty -> midpoint
    assert st.tightening_clamped and st.steady_nz_bounds_g == pytest.approx((1.0, 1.0))
    off = TrackingMPC(
        model,
        FIXTURE_TRIM,
        osqp_config(tightening=False, steady_nz_margin_g=0.0, nz_violation_probability=None),
    )
    assert off.solve(x, 2.0, eps_nl=3.0).steady_nz_bounds_g == pytest.approx((0.8, 1.2))
    capped = TrackingMPC(
        model,
        FIXTURE_TRIM,
        osqp_config(
            k_eps_g=0.1, steady_nz_margin_g=0.0, tightening_max_g=0.05, nz_violation_probability=None
        ),
    )
    st = capped.solve(x, 2.0, eps_nl=3.0)  # 0.3 g asked, capped at 0.05 g
    assert not st.tightening_clamped and st.steady_nz_bounds_g == pytest.approx((0.85, 1.15))


def test_config_validation_names_the_field(model) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="horizon"):
        MPCConfig(horizon=0)
    with pytest.raises(ConfigError, match="rho1"):
        MPCConfig(rho1=0.0)
    with pytest.raises(ConfigError, match="nz_min_g"):
        MPCConfig(nz_min_g=1.2, nz_max_g=0.8)
    with pytest.raises(ConfigError, match=r"OSQPSettings\.eps_rel"):
        OSQPSettings(eps_rel=-1.0)
    with pytest.raises(ConfigError, match=r"aircraft_weights\['q'\]"):
        MPCConfig(aircraft_weights={"q": -1.0, "alpha": 1.0})
    with pytest.raises(ConfigError, match="alpha"):
        TrackingMPC(model, FIXTURE_TRIM, osqp_config(aircraft_weights={"q": 1.0}))
    with pytest.raises(ConfigError, match="unknown state"):
        MPCConfig(aircraft_weights={"alpah": 1.0})
    from ftmpc.config import from_mapping

    cfg = from_mapping(MPCConfig, {"horizon": 10, "osqp": {"eps_abs": 1e-5}})
    assert cfg.osqp.eps_abs == 1e-5 and cfg.horizon == 10
    with pytest.raises(ConfigError, match=r"MPCConfig\.osqp.*'eps'"):
        from_mapping(MPCConfig, {"osqp": {"eps": 1e-5}})
    theta_model = build_prediction_model(
        fixture_aircraft(), MODEL_ACTUATORS, states=("q", "alpha", "theta"), held_states=()
    )
    with pytest.raises(ConfigError, match="no steady state has nz"):
        TrackingMPC(theta_model, FIXTURE_TRIM, osqp_config())


# --- closed loop on the fixture ------------------------------------------------------------
def closed_loop(
    reference,
    steps: int,
    *,
    coupling: bool = False,
    nz_bias: float = 0.0,  # type: ignore[no-untyped-def]
    delays: int = 0,
    config: MPCConfig | None = None,
    estimator: EstimatorConfig | None = None,
):
    model = fixture_model(theta_coupling=coupling)
    mpc = TrackingMPC(model, FIXTURE_TRIM, config)
    d = {c: delays for c in ("q", "V", "alpha", "theta", "h", "nz", "delta")}
    est = StateEstimator(model, FIXTURE_TRIM, estimator or EstimatorConfig(delays_frames=d))
    plant = FramePlant(
        fixture_aircraft(theta_coupling=coupling),
        actuators=dict(PLANT_ACTUATORS),
        nz_bias_g=nz_bias,
        delays_frames=d,
    )
    u, meas = TRIM_U.copy(), plant.measure()
    log = []
    for k in range(steps):
        out = est.update(meas, u)
        st = mpc.solve(out.x_init, reference(k * 0.04), out.eps_nl)
        assert not st.fallback_used
        u = st.u0_deg
        log.append((plant.true_nz(), meas.nz, st.reference.nz_s_g, st.steady_nz_bounds_g[1]))
        meas = plant.step(u)
    return np.array(log)


def test_closed_loop_tracks_a_step_without_offset_despite_an_nz_bias() -> None:
    """Plant: actuators 10 % faster than the model, nz sensor bias +0.03 g, 4-frame delays.
    The disturbance observer makes the *measured* nz track ν with no offset; the true nz is
    then off by the bias (a constant sensor bias cannot be told from a true nz offset)."""
    ref = NZ0 + 0.1

    def nu(t: float) -> float:
        return ref if t >= 0.04 else NZ0

    log = closed_loop(nu, 200, nz_bias=0.03, delays=4)
    true_nz, measured = log[-25:, 0], log[-25:, 1]
    assert np.abs(measured - ref).max() < 1e-3
    assert np.abs(true_nz - (ref - 0.03)).max() < 1e-3
    assert log[:, 0].max() < ref + 0.01  # no overshoot worth the name
    # without eq. (3)'s nz disturbance the bias shows up as a steady offset
    no_d = closed_loop(
        nu,
        200,
        nz_bias=0.03,
        delays=4,
        estimator=EstimatorConfig(
            delays_frames={c: 4 for c in ("q", "V", "alpha", "theta", "h", "nz", "delta")},
            disturbance_gain_nz=0.0,
        ),
    )
    assert abs(no_d[-1, 1] - ref) > 0.02


def test_closed_loop_holds_a_reference_beyond_the_limit_at_the_limit() -> None:
    """The paper's setting flies a reference beyond the limit at the limit; the default
    back-off (p = 3 %) at the plateau it designs, ``limit - margin - b_s`` (its steady
    bound, 0.04-0.05 g inside the limit here: the 0.02-g prior spread is still being learned
    on this noise-free plant), and never above it."""
    step = lambda t: NZ0 + 0.4 if t >= 0.04 else NZ0  # noqa: E731
    limit = osqp_config().nz_max_g
    nz = closed_loop(step, 200, config=osqp_config(nz_violation_probability=None))[:, 0]
    assert nz.max() <= limit + 0.01
    assert np.abs(nz[-50:] - limit).max() < 0.01
    log = closed_loop(step, 200)
    nz, design = log[:, 0], log[:, 3]
    assert nz.max() <= limit
    assert np.all(design[-50:] < limit - 0.02)
    assert np.abs(nz[-50:] - design[-50:]).max() < 0.01


def test_closed_loop_on_the_gravity_coupled_plant() -> None:
    """theta feeds V on the plant, not in the model: a realistic mismatch."""
    log = closed_loop(lambda t: NZ0 + 0.1 if t >= 0.04 else NZ0, 250, coupling=True, delays=4)
    assert np.abs(log[-50:, 0] - (NZ0 + 0.1)).max() < 0.005
