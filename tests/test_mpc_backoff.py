"""Chance-constrained nz back-off of the MPC (issue 9, item 3) on the fixture."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.stats import norm

from aircraft.parameters import MODEL_ACTUATORS
from ftmpc.control.mpc import MPCConfig, MPCStatus, OSQPSettings, TrackingMPC
from ftmpc.control.mpc.backoff import NzSpread, stationary_factor
from ftmpc.errors import ConfigError
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft

NZ0 = FIXTURE_TRIM.nz_g


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_backoff_tightens_trajectory_and_steady_nz_by_z_sigma(solver: str) -> None:
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    p = 0.03
    m = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(nz_violation_probability=p, solver=solver))
    assert m.state.spread is not None
    sigma = np.linspace(0.02, 0.06, m.N)
    m.state.spread.var[:] = sigma**2
    x = np.zeros(model.layout.n)
    nz_max = m.config.nz_max_g
    A, B = np.asarray(model.A), np.asarray(model.B)
    for _ in range(150):  # fly toward a reference beyond the upper limit, on the model itself
        st = m.solve(x, nz_max + 0.3)
        assert st.status is MPCStatus.SOLVED
        m.state.spread.var[:] = sigma**2  # hold σ (the update sees the plan's own nz here)
        m.state.spread.var_s = 0.07**2
        x = A @ x + B @ (st.u0_deg - FIXTURE_TRIM.delta_deg)
    b = norm.ppf(1 - p) * sigma
    np.testing.assert_allclose(st.nz_backoff_g, b, rtol=1e-2)  # one observe() update (Ts/10 s) off
    hi_s = st.steady_nz_bounds_g[1]
    f = stationary_factor(m.N * m.qp.problem.ts, m.config.nz_spread_correlation_s)
    assert f > 1.0
    assert st.steady_nz_backoff_g == pytest.approx(f * st.nz_backoff_g[-1], abs=1e-12)  # z σ_∞
    assert hi_s == pytest.approx(nz_max - m.config.steady_nz_margin_g - st.steady_nz_backoff_g, abs=1e-12)
    assert st.reference.nz_s_g <= hi_s + 1e-3  # the plateau it designs for
    assert st.reference.nz_s_g >= hi_s - 5e-3  # ... and flies at that bound, not below
    assert np.all(st.plan.nz_g[1:] <= nz_max - st.nz_backoff_g + 2e-3)  # every stage backed off
    assert st.plan.nz_g[0] == pytest.approx(hi_s, abs=5e-3)  # at the designed plateau


def test_spread_is_the_rms_k_step_prediction_error() -> None:
    sp = NzSpread.new(3, prior_g=0.0, ts=0.04, window_s=0.04)  # alpha = 1: last sample
    for k in range(3):
        sp.push(1.0, np.array([1.0, 1.1, 1.2, 1.3]) + 0.01 * k)
    sp.observe(1.25, 1.0)
    # plan j steps ago predicted stage j: j=1 -> 1.12, j=2 -> 1.21, j=3 -> 1.30
    np.testing.assert_allclose(sp.sigma, [0.13, 0.04, 0.05], atol=1e-12)
    assert sp.var_s == 0.0  # the plans carried no nz_s (nan): nothing to compare with
    sp.push(1.0, np.zeros(4), 1.2)
    sp.observe(1.25, 1.0)  # settled: e = nz_now - nz_s of the last plan
    assert sp.sigma_steady == pytest.approx(0.05, abs=1e-12)
    sp.push(2.0, np.zeros(4))  # another reference: skipped
    before = sp.var.copy()
    sp.observe(0.0, 1.0)
    assert sp.var[0] == before[0]


def test_probability_is_validated_on_by_default_and_none_is_the_paper() -> None:
    with pytest.raises(ConfigError, match="nz_violation_probability"):
        MPCConfig(nz_violation_probability=0.7)
    assert MPCConfig().nz_violation_probability == 0.03  # the default since session 4
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    on = TrackingMPC(model, FIXTURE_TRIM)
    assert on.state.spread is not None and on.qp.parameters.n_backoff == model_horizon(on)
    m = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(nz_violation_probability=None))
    assert m.state.spread is None and m.qp.parameters.n_backoff == 0
    st = m.solve(np.zeros(model.layout.n), NZ0)
    assert st.nz_backoff_g.size == 0


def model_horizon(m: TrackingMPC) -> int:
    return m.config.horizon


def test_stationary_factor_is_the_markov_k_step_prediction_error_ratio() -> None:
    """σ_∞ / σ_N for a first-order Markov disturbance, against a simulated one: the best
    N-step prediction of an AR(1) is its decayed value, its error variance σ_∞²(1 - ρ^2N)."""
    ts, tau, n = 0.04, 1.3, 20
    rho = np.exp(-ts / tau)
    rng = np.random.default_rng(9)
    w = np.zeros(400_000)
    e = rng.standard_normal(w.size) * np.sqrt(1 - rho**2)
    for k in range(1, w.size):
        w[k] = rho * w[k - 1] + e[k]
    err_n = w[n:] - rho**n * w[:-n]
    measured = np.std(w) / np.std(err_n)
    assert stationary_factor(n * ts, tau) == pytest.approx(measured, rel=0.02)
    assert stationary_factor(n * ts, None) == 1.0
    assert stationary_factor(100.0, tau) == pytest.approx(1.0, abs=1e-12)  # long horizon: σ_N = σ_∞


def test_default_correlation_time_is_the_gust_time_constant_at_the_design_point() -> None:
    from ftmpc.scenarios import get_scenario
    from trim import linearize
    from trim.gust import gust_model

    tau_w = gust_model(linearize(get_scenario("fault-free").flight_point)).tau_w_s
    assert MPCConfig().nz_spread_correlation_s == pytest.approx(tau_w, rel=0.01)
    with pytest.raises(ConfigError, match="nz_spread_correlation_s"):
        MPCConfig(nz_spread_correlation_s=0.0)


def test_forecast_share_of_d_nz_is_left_out_of_the_spread_only() -> None:
    """``forecast_nz_g`` (the gust feed-forward's share of ``d_nz``): the plan is that of
    ``x_init`` as given, the spread's nz now is the model nz less the forecast."""
    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    cfg = MPCConfig(nz_violation_probability=0.03)
    a, b = TrackingMPC(model, FIXTURE_TRIM, cfg), TrackingMPC(model, FIXTURE_TRIM, cfg)
    x = np.zeros(model.layout.n)
    sa, sb = a.solve(x, NZ0 + 0.1), b.solve(x, NZ0 + 0.1, forecast_nz_g=0.02)
    np.testing.assert_array_equal(sa.u0_deg, sb.u0_deg)  # nothing observed yet: same step
    a.solve(x, NZ0 + 0.1)
    b.solve(x, NZ0 + 0.1, forecast_nz_g=0.02)
    assert a.state.spread is not None and b.state.spread is not None
    alpha, prior = a.state.spread.alpha, cfg.nz_spread_prior_g
    e = NZ0 - float(sa.plan.nz_g[1])  # x = 0: the model's nz now is the trim nz
    assert a.state.spread.var[0] == pytest.approx((1 - alpha) * prior**2 + alpha * e**2, rel=1e-9)
    assert b.state.spread.var[0] == pytest.approx((1 - alpha) * prior**2 + alpha * (e - 0.02) ** 2, rel=1e-9)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_plan_nz_from_the_nz_states_only_is_the_full_plans_bit_for_bit(solver: str) -> None:
    """The spread reads each step's plan nz; it is computed from the states nz depends on
    (``SolveResult.nz_states``, ``_SolutionMaps.plan_nz``), which must give exactly the nz of
    the whole reconstructed plan (``plan_arrays``), and the other plan arrays stay those of
    ``plan_arrays`` too."""
    from tests.test_mpc import random_x_init

    model = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS)
    # random x_init are states far outside the closed loop's: OSQP at its eps 5e-5 took up
    # to 1,675 ADMM iterations on these 25 (measured; 1,075 at session 9's 1e-4), beyond
    # its limit of 1,500 (closed loop over the fault space: at most 460 in 16,500 steps,
    # docs/osqp_tuning.md). This test checks the plan's reconstruction, not the limit.
    osqp = OSQPSettings(max_iter=5000)
    m = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver=solver, osqp=osqp))
    assert m.state.spread is not None
    maps = m.qp.solution_maps
    assert 0 < len(maps.nz_cols) < maps.nx  # some states do not enter nz: fewer rows to rebuild
    rng = np.random.default_rng(4)
    for _ in range(25):
        x = random_x_init(model, rng, d_scale=0.3)
        st = m.solve(x, rng.uniform(0.8, 1.3), eps_nl=0.02)
        assert st.status is MPCStatus.SOLVED
        nz_fast = np.array(st.plan.nz_g)  # computed up front
        xs, us, nz, eff = maps.plan_arrays(m.last_solution(), x[m.qp.problem.pa])
        assert nz_fast.tobytes() == nz.tobytes()
        for a, b in ((st.plan.states, xs), (st.plan.inputs_deg, us), (st.plan.effective_position_deg, eff)):
            assert np.asarray(a).tobytes() == b.tobytes()


class _PlainSpread:
    """The per-stage loop NzSpread.observe replaced (session 7), kept as the reference."""

    def __init__(self, N: int, prior: float, alpha: float) -> None:
        self.var = [prior**2] * N
        self.samples = [0.0] * N
        self.var_s = prior**2
        self.alpha, self.N = alpha, N
        self.history: list[tuple[float, np.ndarray]] = []
        self.nz_s: list[float] = []

    def observe(self, nz_now: float, nu_g: float) -> None:
        a, h = self.alpha, self.history
        for j in range(1, min(len(h), self.N) + 1):
            nu_plan, nz_plan = h[-j]
            if not (np.isfinite(nu_plan) and nu_plan == nu_g):
                continue
            e = nz_now - float(nz_plan[j])
            v = self.var[j - 1]
            self.var[j - 1] = v + a * (e * e - v)
            self.samples[j - 1] += 1
        if len(h) == self.N and all(nu == nu_g for nu, _ in h):
            e = nz_now - self.nz_s[-1]
            if np.isfinite(e):
                self.var_s += a * (e * e - self.var_s)

    def push(self, nu: float, nz: np.ndarray, nz_s: float = float("nan")) -> None:
        self.history.append((float(nu), np.asarray(nz, dtype=float)))
        self.nz_s.append(float(nz_s))
        if len(self.history) > self.N:
            del self.history[0]
            del self.nz_s[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ring_buffer_spread_equals_the_plain_loop_bit_for_bit(seed: int) -> None:
    """The vectorized observe (ring buffer, settled fast path) is the per-stage loop's IEEE
    operations in the same order: equal bits over references that change, fallbacks (ν nan)
    and the first N steps."""
    rng = np.random.default_rng(seed)
    N = 7
    fast = NzSpread.new(N, prior_g=0.05, ts=0.04, window_s=0.9)
    plain = _PlainSpread(N, 0.05, fast.alpha)
    nu = 1.0
    for t in range(400):
        if t == 200:  # a copy (the model schedule's shared spread, campaign state) continues equal
            fast = copy.deepcopy(fast)
        r = rng.random()
        if r < 0.03:
            nu = float(rng.choice([1.0, 1.3, 0.8]))  # a reference step (sometimes back)
        nz_now = nu + 0.05 * rng.standard_normal()
        fast.observe(nz_now, nu)
        plain.observe(nz_now, nu)
        nz_plan = nu + 0.05 * rng.standard_normal(N + 1)
        nu_push = math.nan if r > 0.97 else nu  # a fallback's plan
        nz_s = nu + 0.01 * rng.standard_normal()
        fast.push(nu_push, nz_plan, nz_s)
        plain.push(nu_push, nz_plan, nz_s)
        assert fast.var.tolist() == plain.var, t
        assert fast.samples.tolist() == plain.samples, t
        assert fast.var_s == plain.var_s, t
    assert fast.nz_s_history == plain.nz_s
    np.testing.assert_array_equal([nu for nu, _ in fast.history], [nu for nu, _ in plain.history])
    np.testing.assert_array_equal(
        np.array([z for _, z in fast.history]), np.array([z for _, z in plain.history])
    )
