"""Estimator (ftmpc.estimation): observers, saturation rule, residual, eq. (3), delays.

All on the synthetic fixture (no JSBSim). "Matched" plants use the controller's nominal
actuators, so the model is exact and the checks can be to round-off.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, PLANT_ACTUATORS
from aircraft.signals import SENSOR_CHANNELS
from ftmpc.errors import ConfigError
from ftmpc.estimation import EstimatorConfig, EstimatorInputError, StateEstimator
from tests.linear_fixtures import FIXTURE_TRIM, FramePlant, fixture_aircraft, fixture_model

TRIM_U = FIXTURE_TRIM.delta_deg


def matched_plant(**kw) -> FramePlant:  # type: ignore[no-untyped-def]
    kw.setdefault("clip_travel", False)
    return FramePlant(fixture_aircraft(), actuators=dict(MODEL_ACTUATORS), **kw)


def random_commands(n: int, seed: int, std: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # piecewise constant over 3 steps, so the actuators move and settle a little
    steps = rng.normal(0.0, std, size=(n // 3 + 1, 4))
    return TRIM_U + np.repeat(steps, 3, axis=0)[:n]


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ConfigError, match="unknown channel"):
        EstimatorConfig(delays_frames={"pitch": 2})
    with pytest.raises(ConfigError, match=r"delays_frames\['q'\]"):
        EstimatorConfig(delays_frames={"q": -1})
    with pytest.raises(ConfigError, match=r"delays_frames\['nz'\]"):
        EstimatorConfig(delays_frames={"nz": True})
    with pytest.raises(ConfigError, match="observer_pole_factor"):
        EstimatorConfig(observer_pole_factor=0.8)
    with pytest.raises(ConfigError, match="disturbance_gain_nz"):
        EstimatorConfig(disturbance_gain_nz=2.0)
    with pytest.raises(ConfigError, match="travel_limits_deg"):
        EstimatorConfig(travel_limits_deg={"li": (-30.0, 17.0)})
    with pytest.raises(ConfigError, match="frame_model"):
        EstimatorConfig(frame_model="euler")
    cfg = EstimatorConfig(delays_frames={"q": 3})
    assert cfg.delays_frames == {**{c: 0 for c in SENSOR_CHANNELS}, "q": 3}


def test_observer_poles_faster_than_actuator_not_deadbeat() -> None:
    est = StateEstimator(fixture_model(), FIXTURE_TRIM)
    for s, obs in est.observers.items():
        act = np.linalg.eigvals(MODEL_ACTUATORS[s].continuous()[0])
        z_act = np.exp(act * 0.04)
        assert np.all(np.abs(obs.poles) < 1.0)
        assert np.abs(obs.poles).max() < np.abs(z_act).min()  # faster than the actuator
        assert np.abs(obs.poles).min() > 0.1  # not deadbeat
        np.testing.assert_allclose(sorted(obs.continuous_poles.real), sorted(1.5 * act.real), rtol=1e-6)


def test_observer_converges_from_a_wrong_estimate() -> None:
    model = fixture_model()
    est = StateEstimator(model, FIXTURE_TRIM)
    wrong = replace(est.initial_state(), x_el_post=np.tile([2.0, -30.0, 500.0], 4))
    est.reset(wrong)
    plant = matched_plant()
    u, meas = TRIM_U, plant.measure()
    errs = []
    for cmd in random_commands(40, seed=3):
        out = est.update(meas, u)
        errs.append(np.abs(out.x_init[3:15] - plant.el.reshape(-1)).max())
        u = cmd
        meas = plant.step(u)
    assert errs[0] > 1.0
    assert errs[10] < 1e-3 * errs[0]
    assert max(errs[-10:]) < 1e-9


def test_saturation_reset_only_at_a_known_limit() -> None:
    model = fixture_model()
    est = StateEstimator(model, FIXTURE_TRIM)
    plant = FramePlant(fixture_aircraft(), actuators=dict(MODEL_ACTUATORS), clip_travel=True)
    upper = MODEL_ACTUATORS["li"].max_deg
    u, meas = TRIM_U, plant.measure()
    cmd = TRIM_U.copy()
    cmd[0] = upper + 5.0  # drive li into its upper stop
    resets = []
    for _ in range(30):
        out = est.update(meas, u)
        resets.append(out.saturation_reset.copy())
        u = cmd
        meas = plant.step(u)
    out = est.update(meas, u)
    assert out.saturation_reset[0] and not out.saturation_reset[1:].any()
    assert meas.delta[0] == pytest.approx(upper)
    # position estimate = measurement, velocity and acceleration zero (D_δ = 0)
    np.testing.assert_allclose(out.x_init[3:6], [upper - TRIM_U[0], 0.0, 0.0], atol=1e-12)
    # the residual is computed before the reset: the model still expects motion
    assert abs(out.residual_deg[0]) > 0.0
    assert not resets[0].any()

    # A surface stuck away from the limits "looks saturated" but is not reset.
    est2 = StateEstimator(model, FIXTURE_TRIM)
    plant2 = matched_plant()
    u, meas = TRIM_U, plant2.measure()
    for k, c in enumerate(random_commands(30, seed=5)):
        if k == 10:
            plant2.stick("lo")
        out = est2.update(meas, u)
        assert not out.saturation_reset.any()
        u = c
        meas = plant2.step(u)


@pytest.mark.parametrize("delay", [0, 3, 4, 7])
def test_delay_compensation_is_exact_on_the_linear_model(delay: int) -> None:
    delays = {c: delay for c in SENSOR_CHANNELS}
    model = fixture_model()
    est = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(delays_frames=delays))
    plant = matched_plant(delays_frames=delays)
    u, meas = TRIM_U, plant.measure()
    worst = 0.0
    for cmd in random_commands(60, seed=delay):
        out = est.update(meas, u)
        worst = max(
            worst,
            np.abs(out.x_init[:15] - plant.true_x_init_physical(model)).max(),
            np.abs(out.aircraft_state - plant.x_ac).max(),
            np.abs(out.residual_deg).max(),
            abs(out.e_nz),
        )
        u = cmd
        meas = plant.step(u)
    assert worst < 1e-9


def test_delay_compensation_mixed_delays() -> None:
    delays = {"q": 2, "V": 0, "alpha": 5, "theta": 7, "h": 1, "nz": 6, "delta": 3}
    model = fixture_model()
    est = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(delays_frames=delays))
    plant = matched_plant(delays_frames=delays)
    u, meas = TRIM_U, plant.measure()
    for cmd in random_commands(60, seed=11):
        out = est.update(meas, u)
        np.testing.assert_allclose(out.x_init[:15], plant.true_x_init_physical(model), atol=1e-9)
        u = cmd
        meas = plant.step(u)


def test_uncompensated_delay_would_be_wrong() -> None:
    """Sanity check of the test above: ignoring a 7-frame delay gives visible errors."""
    delays = {c: 7 for c in SENSOR_CHANNELS}
    model = fixture_model()
    est = StateEstimator(model, FIXTURE_TRIM)  # believes there is no delay
    plant = matched_plant(delays_frames=delays)
    u, meas = TRIM_U, plant.measure()
    worst = 0.0
    for cmd in random_commands(30, seed=7):
        out = est.update(meas, u)
        worst = max(worst, np.abs(out.x_init[:15] - plant.true_x_init_physical(model)).max())
        u = cmd
        meas = plant.step(u)
    assert worst > 0.1


def test_residual_zero_when_healthy_large_when_stuck() -> None:
    delays = {c: 4 for c in SENSOR_CHANNELS}
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(delays_frames=delays))
    plant = matched_plant(delays_frames=delays)
    u, meas = TRIM_U, plant.measure()
    res = []
    for k, cmd in enumerate(random_commands(90, seed=2)):
        if k == 30:
            plant.stick("li")
        out = est.update(meas, u)
        res.append(out.residual_deg)
        u = cmd
        meas = plant.step(u)
    r = np.array(res)
    assert np.abs(r[:30]).max() < 1e-9
    rms_after = np.sqrt(np.mean(r[40:] ** 2, axis=0))
    assert rms_after[0] > 0.2  # deg: the stuck surface
    assert rms_after[1:].max() < 1e-9  # the healthy ones, matched model


def test_residual_is_measured_minus_predicted() -> None:
    est = StateEstimator(fixture_model(), FIXTURE_TRIM)
    plant = FramePlant(fixture_aircraft(), actuators=dict(PLANT_ACTUATORS))  # mismatched
    u, meas = TRIM_U, plant.measure()
    for cmd in random_commands(12, seed=9):
        out = est.update(meas, u)
        np.testing.assert_allclose(out.residual_deg, meas.delta - out.predicted_position_deg, atol=1e-12)
        # with K_d = 1 the effective position handed to the MPC is the measured one (D = 0)
        np.testing.assert_allclose(out.effective_position_deg, meas.delta, atol=1e-12)
        u = cmd
        meas = plant.step(u)
    assert np.abs(out.residual_deg).max() > 1e-4  # the 10 % actuator mismatch shows


def test_nz_disturbance_absorbs_a_sensor_bias() -> None:
    """Eq. (3) with the paper's gain 1 absorbs the bias at once."""
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(disturbance_gain_nz=1.0))
    plant = matched_plant(nz_bias_g=0.05)
    u, meas = TRIM_U, plant.measure()
    lay = est.model.layout
    for cmd in random_commands(10, seed=4):
        out = est.update(meas, u)
        assert out.disturbance[0] == pytest.approx(0.05, abs=1e-9)  # K_d = 1: at once
        nz_pred = float(est.model.C[0] @ out.x_init) + FIXTURE_TRIM.nz_g
        assert nz_pred == pytest.approx(meas.nz, abs=1e-9)  # prediction = measurement
        assert out.x_init[lay.d_nz] == out.disturbance[0]
        u = cmd
        meas = plant.step(u)


def test_freeze_and_reset_elevator_disturbance() -> None:
    est = StateEstimator(fixture_model(), FIXTURE_TRIM)
    plant = FramePlant(fixture_aircraft(), actuators=dict(PLANT_ACTUATORS))
    u, meas = TRIM_U, plant.measure()
    cmds = random_commands(30, seed=8)
    for cmd in cmds[:10]:
        out = est.update(meas, u)
        u = cmd
        meas = plant.step(u)
    est.reset_elevator_disturbance("ri", 0.25)
    est.freeze_elevator_disturbance("ri")
    assert est.state.d[2] == 0.25 and est.state.d_frozen[1]
    moving = []
    for cmd in cmds[10:]:
        out = est.update(meas, u)
        moving.append(out.disturbance[[1, 3]].copy())
        assert out.disturbance[2] == 0.25
        u = cmd
        meas = plant.step(u)
    assert np.ptp(np.array(moving), axis=0).min() > 0  # the others still update
    est.freeze_elevator_disturbance("ri", frozen=False)
    assert not est.state.d_frozen.any()
    est.set_frozen_disturbances([True, False, False, True])
    assert list(est.state.d_frozen) == [True, False, False, True]
    with pytest.raises(EstimatorInputError, match="'xx'"):
        est.freeze_elevator_disturbance("xx")
    with pytest.raises(EstimatorInputError, match="shape"):
        est.set_frozen_disturbances([True, False])


def test_eps_nl_zero_at_rest_and_grows_with_mismatch() -> None:
    model = fixture_model()

    def run(plant: FramePlant) -> float:
        est = StateEstimator(model, FIXTURE_TRIM)
        u, meas = TRIM_U, plant.measure()
        eps = []
        for cmd in random_commands(40, seed=6, std=0.5):
            out = est.update(meas, u)
            eps.append(out.eps_nl)
            assert out.eps_nl_g >= 0.0
            u = cmd
            meas = plant.step(u)
        return float(np.mean(eps))

    est = StateEstimator(model, FIXTURE_TRIM)
    plant = matched_plant()
    for _ in range(5):
        out = est.update(plant.measure(), TRIM_U)
        plant.step(TRIM_U)
        assert out.eps_nl == 0.0
    nominal = run(matched_plant())
    mismatched = run(
        FramePlant(fixture_aircraft(m_delta_scale=0.6), actuators=dict(MODEL_ACTUATORS), clip_travel=False)
    )
    assert mismatched > 2.0 * nominal > 0.0


def test_step_is_pure_and_update_keeps_state() -> None:
    est = StateEstimator(fixture_model(), FIXTURE_TRIM)
    plant = matched_plant()
    s0 = est.state
    m = plant.measure()
    s1, o1 = est.step(s0, m, TRIM_U)
    assert s0.step == 0 and s1.step == 1 and est.state is s0
    o2 = est.update(m, TRIM_U)
    np.testing.assert_array_equal(o1.x_init, o2.x_init)
    assert est.state.step == 1
    with pytest.raises(EstimatorInputError, match="shape"):
        est.update(m, TRIM_U[:3])


def test_exact_on_the_project_linear_plant() -> None:
    """Interop: aircraft.linear_plant (same frame order), delays through its sensors."""
    lp = pytest.importorskip("aircraft.linear_plant")
    from aircraft.flight_point import FlightPoint, OperatingPoint
    from aircraft.plant import PlantConfig
    from aircraft.sensors import SensorConfig
    from ftmpc.prediction import build_prediction_model

    op = OperatingPoint(
        flight_point=FlightPoint(),
        vt_fps=FIXTURE_TRIM.V,
        alpha_rad=FIXTURE_TRIM.alpha,
        theta_rad=FIXTURE_TRIM.theta,
        h_ft=FIXTURE_TRIM.h,
        throttle=0.95,
        elevator_deg={"li": -1.0, "ri": -1.0, "lo": -1.0, "ro": -1.0},
        nz_g=FIXTURE_TRIM.nz_g,
        mach=0.6,
    )
    delays = {"q": 3, "V": 4, "alpha": 3, "theta": 4, "h": 4, "nz": 5, "delta": 4}
    plant = lp.LinearPlant(
        PlantConfig(duration_s=5.0, sensors=SensorConfig(delays_frames=delays)), fixture_aircraft(), op
    )
    model = build_prediction_model(fixture_aircraft(), PLANT_ACTUATORS)  # the plant's own
    est = StateEstimator(model, op, EstimatorConfig(delays_frames=delays))
    u = TRIM_U.copy()
    meas = plant.output().measurement
    for cmd in random_commands(60, seed=1, std=0.3):  # small: no rate limiting
        out = est.update(meas, u)
        truth = np.concatenate(
            [
                plant.x[list(model.kept)],
                plant.actuators.x.reshape(-1) - np.repeat(TRIM_U, 3) * np.tile([1.0, 0.0, 0.0], 4),
            ]
        )
        np.testing.assert_allclose(out.x_init[:15], truth, atol=1e-8)
        u = cmd
        meas = plant.step(u).measurement


def test_nz_disturbance_with_a_lower_gain_converges_geometrically() -> None:
    """The default K_d = 0.3 filters turbulence: the bias is absorbed as 1 - 0.7^k."""
    est = StateEstimator(fixture_model(), FIXTURE_TRIM)
    assert est.config.disturbance_gain_nz == 0.3
    plant = matched_plant(nz_bias_g=0.05)
    meas = plant.measure()
    for k in range(1, 30):
        out = est.update(meas, TRIM_U)
        assert out.disturbance[0] == pytest.approx(0.05 * (1 - 0.7**k), abs=1e-9)
        meas = plant.step(TRIM_U)


def test_gust_filter_error_matches_its_covariance() -> None:
    """GustFilter (issue 9, item 2) on its own model: the joint aircraft + gust system sampled
    exactly, driven by its noise, measured as the one-period prediction error plus noise of
    variance R. A Kalman filter's actual error covariance equals its P (to sampling error),
    and it knows the gust far better than the prior (the stationary gust covariance)."""
    from ftmpc.estimation import DEFAULT_GUST_RESIDUAL_STD, GustFilter
    from trim.gust import discrete_noise_covariance

    model = fixture_model()
    gf = GustFilter.design(
        np.asarray(model.A_full), np.asarray(model.C_nz_full), FIXTURE_TRIM, 0.04, DEFAULT_GUST_RESIDUAL_STD
    )
    g = gf.gust
    Az = np.zeros((7, 7))
    Az[:5, :5] = model.A_full
    Az[:5, 5:] = g.E
    Az[5:, 5:] = g.F
    Phi, Q = discrete_noise_covariance(Az, np.vstack([g.M @ g.G, g.G]), 0.04)
    rng = np.random.default_rng(9)
    n = 20_000
    W = rng.multivariate_normal(np.zeros(7), Q, size=n)
    V = rng.normal(size=(n, 5)) * np.sqrt(gf.R)
    z = np.zeros(7)
    g_hat = np.zeros(2)
    errs = []
    for k in range(n):
        z_next = Phi @ z + W[k]
        r = z_next[:5] - Phi[:5, :5] @ z[:5] + V[k]  # what the estimator's x_hat - x_{t|t-1} is
        g_hat = gf.update(g_hat, r)
        z = z_next
        if k > 500:
            errs.append(g_hat - z[5:])
    C = np.cov(np.array(errs).T)
    np.testing.assert_allclose(np.diag(C), np.diag(gf.P), rtol=0.1)
    stationary = np.linalg.solve(np.eye(4) - np.kron(gf.Phi_gg, gf.Phi_gg), Q[5:, 5:].ravel()).reshape(2, 2)
    assert gf.P[0, 0] < 0.25 * stationary[0, 0]  # w_g known to better than sigma_w / 2


def test_gust_state_option_is_off_by_default_and_changes_nothing_else() -> None:
    model = fixture_model()
    off = StateEstimator(model, FIXTURE_TRIM)
    on = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(gust_state=True))
    assert off.gust_filter is None and off.state.gust is None
    assert on.gust_filter is not None and np.array_equal(on.state.gust, np.zeros(2))
    plant = matched_plant()
    for u in random_commands(30, 3):
        m = plant.step(u)
        a, b = off.update(m, u), on.update(m, u)
        assert a.gust_estimate is None and b.gust_estimate is not None and b.gust_estimate.shape == (2,)
        assert a.eps_nl == b.eps_nl and np.array_equal(a.x_init, b.x_init)
    with pytest.raises(ConfigError, match="gust_residual_std"):
        EstimatorConfig(gust_residual_std={"w": 1.0})
    with pytest.raises(ConfigError, match="gust_severity"):
        EstimatorConfig(gust_severity=9)


def test_gust_nz_stages_adds_the_gusts_mean_predicted_nz_to_d_nz_in_x_init_only() -> None:
    """EstimatorConfig.gust_nz_stages (issue 9): x_init's d_nz gains the gust's nz share
    averaged over the first k prediction stages (gust_nz_prediction's superposition gains
    times the estimate); the estimator's own d and every other entry are unchanged."""
    from ftmpc.prediction import gust_nz_prediction

    model = fixture_model()
    base = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(gust_state=True))
    ff = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(gust_state=True, gust_nz_stages=10))
    assert ff.gust_filter is not None
    row = gust_nz_prediction(model, ff.gust_filter.gust, 10).nz_gain.mean(axis=0)
    i = model.layout.d_nz
    plant = matched_plant()
    rng = np.random.default_rng(4)
    seen = 0.0
    for u in random_commands(30, 3):
        m = plant.step(u)
        m = replace(m, alpha=m.alpha + float(rng.normal(0.0, 2e-4)))  # a "gust" in alpha
        a, b = base.update(m, u), ff.update(m, u)
        assert b.gust_estimate is not None and np.array_equal(a.gust_estimate, b.gust_estimate)
        expected = float(row @ b.gust_estimate)
        assert b.gust_nz_offset_g == pytest.approx(expected, abs=1e-15)
        assert b.x_init[i] == pytest.approx(a.x_init[i] + expected, abs=1e-12)
        mask = np.ones(a.x_init.size, dtype=bool)
        mask[i] = False
        assert np.array_equal(a.x_init[mask], b.x_init[mask])
        assert np.array_equal(a.disturbance, b.disturbance)  # eq. (3)'s d is not fed the offset
        seen = max(seen, abs(expected))
    assert seen > 1e-4  # the constructed mismatch did move the offset (the test can fail)
    with pytest.raises(ConfigError, match="gust_state"):
        EstimatorConfig(gust_nz_stages=10)
    with pytest.raises(ConfigError, match="gust_nz_stages"):
        EstimatorConfig(gust_state=True, gust_nz_stages=-1)


def test_gust_feed_forward_campaign_key_and_run_option() -> None:
    """``[controller] gust_feed_forward`` and ``ftmpc run --[no-]gust-feed-forward`` turn
    the gust nz feed-forward (issue 9) on and off and nothing else; on is the default
    since session 7 (controller, campaign spec and run option); off, the campaign identity
    is the one before the key existed (campaigns made then resume with it set false)."""
    import tomllib

    from ftmpc.campaign.spec import ControllerSpec, parse_campaign
    from ftmpc.cli import build_parser
    from ftmpc.controller import ControllerConfig
    from ftmpc.estimation import GUST_FEED_FORWARD_STAGES

    with pytest.raises(ConfigError, match="gust_feed_forward"):
        ControllerSpec(gust_feed_forward=1)  # type: ignore[arg-type]
    on = ControllerSpec(gust_feed_forward=True).config()
    assert on.estimator.gust_state and on.estimator.gust_nz_stages == GUST_FEED_FORWARD_STAGES
    assert on.estimator == ControllerConfig().estimator  # the default
    off_cfg = ControllerSpec(gust_feed_forward=False).config()
    assert off_cfg.estimator == EstimatorConfig()
    assert replace(off_cfg, estimator=on.estimator) == ControllerConfig()  # nothing else
    assert ControllerSpec().config() == ControllerConfig()
    text = (
        '[campaign]\nname = "t"\ncases = 2\nplant = "linear"\nseed = 1\n'
        "[controller]\ngust_feed_forward = true\n"
    )
    spec = parse_campaign(tomllib.loads(text))
    assert spec.as_dict()["controller"]["gust_feed_forward"] is True
    off = parse_campaign(tomllib.loads(text.replace("true", "false")))
    assert "gust_feed_forward" not in off.as_dict()["controller"]
    args = build_parser().parse_args(["run", "--gust-feed-forward"])
    assert args.gust_feed_forward is True
    assert build_parser().parse_args(["run", "--no-gust-feed-forward"]).gust_feed_forward is False
    assert build_parser().parse_args(["run"]).gust_feed_forward is None  # the default: on
    default = parse_campaign(tomllib.loads(text.replace("gust_feed_forward = true\n", "")))
    assert default.controller.gust_feed_forward is True


@pytest.mark.parametrize("gust", [False, True])
def test_the_fast_constructor_sets_every_field(gust: bool) -> None:
    """The estimator builds its state and output without the dataclass ``__init__``
    (they are filled through ``__dict__``): after an update they hold exactly the declared
    fields, none missing, none extra (with the gust feed-forward off and on)."""
    from dataclasses import fields

    from ftmpc.estimation import GUST_FEED_FORWARD_STAGES, EstimatorOutput, EstimatorState

    cfg = EstimatorConfig(gust_state=gust, gust_nz_stages=GUST_FEED_FORWARD_STAGES if gust else 0)
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, cfg)
    plant = matched_plant()
    out = est.update(plant.measure(), TRIM_U)
    assert set(vars(out)) == {f.name for f in fields(EstimatorOutput)}
    assert set(vars(est.state)) == {f.name for f in fields(EstimatorState)}


_BITWISE_CASES = {
    "controller_default": dict(
        gust_state=True, gust_nz_stages=10, delays_frames={"delta": 4, "q": 4, "nz": 4}
    ),
    "plain": dict(),
    "prediction_eps": dict(eps_model="prediction", delays_frames={"q": 3, "nz": 2}),
    "exact_zoh_mixed_delays": dict(frame_model="exact_zoh", delays_frames={"delta": 7, "alpha": 5, "h": 1}),
}


def _same_bits(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is b
    x, y = np.asarray(a), np.asarray(b)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


@pytest.mark.parametrize("case", sorted(_BITWISE_CASES))
def test_step_bitwise_equal_to_reference(case: str) -> None:
    """Issue 10: the fast :meth:`StateEstimator.step` (Python floats for the 4- and 5-vector
    arithmetic, ``.dot`` for the products with C-contiguous maps) gives the same bits, in
    every field of the state and the output, as the plain formulation of main 3be5fa6
    (``tests/_estimation_reference.py``), on a noisy run that drives surfaces into their
    stops (the saturation rule), freezes and resets ``d_δ``, adds a known drift and includes
    the first step (no prediction). The reference is run on the same state each step."""
    from dataclasses import fields

    from tests._estimation_reference import reference_step

    kw = dict(_BITWISE_CASES[case])
    delays = kw.get("delays_frames", {})
    est = StateEstimator(fixture_model(), FIXTURE_TRIM, EstimatorConfig(**kw))
    # the .dot products are the same BLAS call as @ for C-contiguous float64 maps only
    assert est._el_map.flags.c_contiguous and est._ac_map.flags.c_contiguous
    plant = FramePlant(
        fixture_aircraft(),
        actuators=dict(PLANT_ACTUATORS),
        clip_travel=True,
        delays_frames=delays,
        noise_std={"q": 2e-4, "V": 0.05, "alpha": 5e-5, "theta": 5e-5, "h": 0.5, "nz": 2e-3, "delta": 0.02},
        seed=11,
    )
    cmds = random_commands(240, seed=3, std=6.0)  # large enough to reach the travel stops
    cmds[60:80, 0] = MODEL_ACTUATORS["li"].max_deg + 3.0
    cmds[150:170, 3] = MODEL_ACTUATORS["ro"].min_deg - 3.0
    u, meas = TRIM_U, plant.measure()
    n_sat = 0
    for k, cmd in enumerate(cmds):
        if k == 40:
            est.freeze_elevator_disturbance("ri")
        if k == 90:
            est.reset_elevator_disturbance("lo", 0.3)
            est.set_frozen_disturbances([True, False, True, False])
        if k == 120:
            est.set_frozen_disturbances([False] * 4)
            if case == "plain":
                est.set_aircraft_drift([1e-5, 2e-4, -1e-6, 0.0, 0.01])
        state = est.state
        new_ref, out_ref = reference_step(est, state, meas, u)
        out = est.update(meas, u)
        for a, b in ((est.state, new_ref), (out, out_ref)):
            for f in fields(a):
                assert _same_bits(getattr(a, f.name), getattr(b, f.name)), (case, k, f.name)
        n_sat += int(out.saturation_reset.any())
        u = cmd
        meas = plant.step(u)
    assert n_sat > 0  # the saturation branch was exercised
