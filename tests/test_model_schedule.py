"""The prediction model scheduled on CAS (issue 12, item 3b, ftmpc.control.model_schedule)."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from aircraft.flight_point import FlightPoint
from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS, SURFACES
from aircraft.signals import Measurement
from ftmpc.campaign.spec import ControllerSpec, parse_campaign
from ftmpc.closed_loop import run_scenario
from ftmpc.control.model_schedule import (
    CasScheduler,
    ModelScheduleConfig,
    cas_from_tas_kt,
    map_estimator_state,
)
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.errors import ConfigError
from ftmpc.estimation import StateEstimator
from ftmpc.prediction import TrimValues, build_prediction_model
from ftmpc.scenarios import get_scenario


@pytest.mark.parametrize(
    "kw",
    [
        {"step_kt": 0.0},
        {"step_kt": float("nan")},
        {"hysteresis_kt": 5.0},  # not < step / 2
        {"hysteresis_kt": -1.0},
        {"steps_below": -1},
        {"steps_above": 1.5},
        {"steps_below": 0, "steps_above": 0},
        {"filter_time_s": True},
    ],
)
def test_config_rejects_bad_values_naming_them(kw: dict) -> None:
    with pytest.raises(ConfigError, match=next(iter(kw)) if len(kw) == 1 else "grid"):
        ModelScheduleConfig(**kw)


def test_controller_config_and_campaign_key() -> None:
    with pytest.raises(ConfigError, match="model_schedule"):
        ControllerConfig(model_schedule=True)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="model_schedule"):
        ControllerSpec(model_schedule=1)  # type: ignore[arg-type]
    assert ControllerConfig().model_schedule is None  # default off: the paper's fixed model
    assert ControllerSpec(model_schedule=True).config().model_schedule == ModelScheduleConfig()
    text = (
        '[campaign]\nname = "t"\ncases = 2\nplant = "linear"\nseed = 1\n[controller]\nmodel_schedule = true\n'
    )
    spec = parse_campaign(tomllib.loads(text))
    assert spec.controller.model_schedule is True
    assert spec.as_dict()["controller"]["model_schedule"] is True
    off = parse_campaign(tomllib.loads(text.replace("true", "false")))
    assert "model_schedule" not in off.as_dict()["controller"]  # identity of earlier campaigns


def test_controller_refuses_schedule_config_without_grid(linear_model) -> None:
    with pytest.raises(ConfigError, match="build_model_schedule"):
        FaultTolerantController(linear_model, ControllerConfig(model_schedule=ModelScheduleConfig()))


def test_cas_from_tas_matches_jsbsim_trim() -> None:
    from trim import trim

    for fp in (FlightPoint(), FlightPoint(5000.0, 250.0), FlightPoint(20_000.0, 280.0)):
        op = trim(fp)
        assert cas_from_tas_kt(op.vt_fps, op.h_ft) == pytest.approx(fp.cas_kt, abs=0.2)


def test_scheduler_hysteresis_and_filter() -> None:
    cfg = ModelScheduleConfig(filter_time_s=0.0, hysteresis_kt=2.0)
    s = CasScheduler([315.0, 325.0, 335.0], 2, cfg, CONTROL_PERIOD_S)
    # 330 is the midpoint: within the hysteresis (+-2 kt around it) nothing switches
    for c in (335.0, 330.5, 329.0, 328.2, 331.0):
        assert s.update(c) == 2
    assert s.update(327.9) == 1  # 2.1 kt past the midpoint
    assert s.update(329.5) == 1  # and it stays there coming back within the band
    assert s.update(332.1) == 2
    # the low-pass: one sample of a 20-kt gust moves the filtered CAS by 2 % of it (2 s)
    f = CasScheduler([315.0, 325.0, 335.0], 2, ModelScheduleConfig(), CONTROL_PERIOD_S)
    f.update(335.0)
    assert f.update(315.0) == 2
    assert f.cas_filtered_kt == pytest.approx(335.0 - 20.0 * (1 - np.exp(-0.04 / 2.0)))


def test_state_mapping_is_bumpless_and_invertible(linear_model) -> None:
    pred = build_prediction_model(linear_model.continuous, MODEL_ACTUATORS)
    op = linear_model.operating_point
    a = TrimValues.from_operating_point(op)
    b = dataclasses.replace(
        a, delta_deg=a.delta_deg + np.array([0.3, 0.3, -0.2, -0.2]), V=a.V - 17.0, alpha=0.01
    )
    est = StateEstimator(pred, op)
    m = Measurement(0.0, 0.001, a.V + 1.0, a.alpha + 0.002, a.theta, a.h + 3.0, 1.01, a.delta_deg + 0.1)
    est.update(m, a.delta_deg)
    est.update(dataclasses.replace(m, t=0.04), a.delta_deg + 0.2)
    st = est.state
    moved = map_estimator_state(st, a, b, pred.full_states, pred.kept)
    # absolute values unchanged: deviation + trim is the same in both references
    np.testing.assert_allclose(moved.x_el_post[0::3] + b.delta_deg, st.x_el_post[0::3] + a.delta_deg)
    np.testing.assert_allclose(moved.u_hist + b.delta_deg, st.u_hist + a.delta_deg)
    assert moved.x_ac_prev is not None and st.x_ac_prev is not None
    np.testing.assert_allclose(moved.x_ac_prev + b.longitudinal(), st.x_ac_prev + a.longitudinal())
    back = map_estimator_state(moved, b, a, pred.full_states, pred.kept)
    for f in ("x_el_post", "el_hist", "u_hist", "x_init_prev", "x_ac_prev", "d"):
        np.testing.assert_allclose(getattr(back, f), getattr(st, f), atol=1e-12)


def test_zero_drift_changes_nothing(linear_model) -> None:
    pred = build_prediction_model(linear_model.continuous, MODEL_ACTUATORS)
    op = linear_model.operating_point
    a = TrimValues.from_operating_point(op)
    e0, e1 = StateEstimator(pred, op), StateEstimator(pred, op)
    e1.set_aircraft_drift(np.zeros(len(pred.full_states)))
    with pytest.raises(ValueError, match="drift_per_frame"):
        e1.set_aircraft_drift([1.0])
    m = Measurement(0.0, 0.001, a.V + 1.0, a.alpha, a.theta, a.h, 1.0, a.delta_deg)
    for k in range(3):
        o0 = e0.update(dataclasses.replace(m, t=0.04 * k), a.delta_deg)
        o1 = e1.update(dataclasses.replace(m, t=0.04 * k), a.delta_deg)
        assert o0.eps_nl == o1.eps_nl


@pytest.mark.slow
def test_scheduled_controller_switches_on_the_cas_drift_and_lowers_eps_nl() -> None:
    """Paper fault-free scenario, calm (CAS 335 -> ~305 kt), grid 315-335 kt: the scheduled
    controller is the fixed one bit for bit until its first switch, switches down the grid
    as CAS falls, and its eps_nl over the run is lower (measured 0.0036 vs 0.0068; without
    the known-throttle drift it is higher, 0.0101: the drift is what makes it work)."""
    sc = get_scenario("fault-free")
    cfg = ControllerConfig(model_schedule=ModelScheduleConfig(steps_below=2, steps_above=0))
    fixed = run_scenario(sc, plant="jsbsim")
    sched = run_scenario(sc, plant="jsbsim", config=cfg)
    switches = [e for e in sched.events if e.kind == "model_switch"]
    assert [e.detail.split(" cas")[0] for e in switches] == ["from_kt=335 to_kt=325", "from_kt=325 to_kt=315"]
    t_sw = switches[0].t
    f, s = fixed.series, sched.series
    before = f.index < t_sw - 1e-9
    assert before.sum() > 100
    cols = ["nz_true", "eps_nl"] + [f"cmd_{x}" for x in SURFACES]
    assert (f.loc[before, cols].to_numpy() == s.loc[before, cols].to_numpy()).all()
    assert s["eps_nl"].mean() < 0.7 * f["eps_nl"].mean()
    assert s["nz_true"].between(0.79, 1.21).all()
    assert not [e for e in sched.events if e.kind == "detected"]
    assert sched.meta["model_schedule"]["grid_kt"] == [315.0, 325.0, 335.0]
