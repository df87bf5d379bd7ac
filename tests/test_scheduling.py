"""FD thresholds, γ and α scheduled on the flight condition (ftmpc.scheduling, issue 12)."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from aircraft.flight_point import FlightPoint
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import shipped_thresholds
from ftmpc.scheduling import (
    GridPoint,
    ScheduleParameters,
    calibrate_grid,
    deflection_per_g,
    parse_schedule,
    schedule_for,
    schedule_parameters,
)
from trim import linearize


@pytest.fixture(scope="module")
def slow_point():  # type: ignore[no-untyped-def]
    return linearize(FlightPoint(20_000, 250))


@pytest.fixture(scope="module")
def low_point():  # type: ignore[no-untyped-def]
    return linearize(FlightPoint(5_000, 350))


def test_design_point_is_unchanged(linear_model) -> None:  # type: ignore[no-untyped-def]
    s = schedule_for(linear_model, shipped_thresholds())
    assert s.ratio == {"inner": 1.0, "outer": 1.0}
    assert s.thresholds_deg == shipped_thresholds()
    c = FaultTolerantController(linear_model)
    assert c.schedule is not None
    assert c.config.fault_detection.thresholds_deg == shipped_thresholds()


def test_shipped_grid_holds_the_design_point_at_ratio_one() -> None:
    p = schedule_parameters()
    d = [
        g
        for g in p.points
        if (g.altitude_ft, g.cas_kt) == (p.design_point.altitude_ft, p.design_point.cas_kt)
    ]
    assert len(d) == 1 and d[0].ratio == {"inner": 1.0, "outer": 1.0}
    assert len(p.points) >= 3
    assert parse_schedule(p.as_dict()) == p  # the data file's form round-trips


def test_deflection_per_g_follows_dynamic_pressure(linear_model, slow_point, low_point) -> None:  # type: ignore[no-untyped-def]
    """Control power ~ qbar ~ CAS^2: deflection per g ~ 1/CAS^2 (within the Mach and
    alpha effects, 15 %)."""
    k0 = deflection_per_g(linear_model)
    for m, cas in ((slow_point, 250.0), (low_point, 350.0)):
        assert deflection_per_g(m) / k0 == pytest.approx((335.0 / cas) ** 2, rel=0.15)


def test_thresholds_follow_the_ratio_and_gamma_the_thresholds(linear_model, low_point) -> None:  # type: ignore[no-untyped-def]
    base = FaultTolerantController(linear_model).config
    s = schedule_for(low_point, shipped_thresholds())
    r = schedule_parameters().ratio(5_000)
    assert s.ratio == r
    assert s.thresholds_deg == pytest.approx(
        [t * r[p] for t, p in zip(shipped_thresholds(), ("inner", "inner", "outer", "outer"), strict=True)]
    )
    c = FaultTolerantController(low_point).config
    assert c.fault_detection.thresholds_deg == s.thresholds_deg
    # gamma = 2.5 J_th / g_stuck follows the thresholds (rounded to 1e-3 deg), alpha = 3 gamma
    for i, (g, g0) in enumerate(zip(c.supervisor.gammas, base.supervisor.gammas, strict=True)):
        assert g / g0 == pytest.approx(s.thresholds_deg[i] / shipped_thresholds()[i], abs=2e-3)
        assert c.supervisor.alpha_of(i) == pytest.approx(3 * g)


def test_interpolation_is_piecewise_linear_and_flat_beyond_the_ends() -> None:
    def gp(h: float, r: float) -> GridPoint:
        return GridPoint(h, 300.0, 10, {"inner": 0.1, "outer": 0.1}, {"inner": r, "outer": 2 * r})

    p = ScheduleParameters(FlightPoint(10_000, 300), (gp(20_000, 2.0), gp(10_000, 1.0)))
    assert p.ratio(15_000) == {"inner": 1.5, "outer": 3.0}
    assert p.ratio(0) == {"inner": 1.0, "outer": 2.0}
    assert p.ratio(40_000) == {"inner": 2.0, "outer": 4.0}
    with pytest.raises(ConfigError, match="one calibrated point per altitude"):
        ScheduleParameters(FlightPoint(), (gp(10_000, 1.0), gp(10_000, 2.0)))
    with pytest.raises(ConfigError, match="ratio"):
        GridPoint(1_000, 300, 1, {}, {"inner": 0.0, "outer": 1.0})
    with pytest.raises(ConfigError, match="bad or missing"):
        parse_schedule({"design_point": {"altitude_ft": 1.0, "cas_kt": 300.0}})


def test_calibrate_grid_takes_medians_relative_to_the_design_point() -> None:
    rows = []
    for h, v, scale in ((12_500, 335, 1.0), (5_000, 350, 1.5)):
        for k in range(5):
            j = scale * (0.1 + 0.01 * k)
            rows.append(
                {"status": "ok", "altitude_ft": h, "cas_kt": v, "J_peak_li": j, "J_peak_ri": j}
                | {"J_peak_lo": 2 * j, "J_peak_ro": 2 * j}
            )
    rows.append(
        {"status": "failed", "altitude_ft": 5_000, "cas_kt": 350}
        | dict.fromkeys(("J_peak_li", "J_peak_ri", "J_peak_lo", "J_peak_ro"), 99.0)
    )
    p = calibrate_grid(pd.DataFrame(rows))
    assert [g.altitude_ft for g in p.points] == [5_000, 12_500]
    assert p.points[0].ratio == pytest.approx({"inner": 1.5, "outer": 1.5})
    assert p.points[0].cases == 5
    with pytest.raises(ConfigError, match="design point"):
        calibrate_grid(pd.DataFrame(rows[5:]))


def test_explicit_thresholds_and_switch_off_are_not_scheduled(slow_point) -> None:  # type: ignore[no-untyped-def]
    off = FaultTolerantController(slow_point, ControllerConfig(scheduled=False))
    assert off.schedule is None
    assert off.config.fault_detection.thresholds_deg == shipped_thresholds()
    cfg = ControllerConfig()
    mine = dataclasses.replace(
        cfg, fault_detection=dataclasses.replace(cfg.fault_detection, thresholds_deg=(0.3, 0.3, 0.25, 0.25))
    )
    c = FaultTolerantController(slow_point, mine)
    assert c.schedule is None
    assert c.config.fault_detection.thresholds_deg == (0.3, 0.3, 0.25, 0.25)
    with pytest.raises(ConfigError, match="scheduled"):
        ControllerConfig(scheduled="yes")  # type: ignore[arg-type]


def test_run_at_another_point_uses_and_reports_the_scheduled_values() -> None:
    import json
    import subprocess
    import sys

    r = subprocess.run(
        [
            *(sys.executable, "-m", "ftmpc.cli", "run", "fault-free", "--plant", "linear"),
            *("--altitude-ft", "5000", "--cas-kt", "300", "--json", "--no-progress"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    fd = json.loads(r.stdout)["fd_schedule"]
    want = schedule_for(linearize(FlightPoint(5_000, 300)), shipped_thresholds())
    assert fd["thresholds_deg"] == pytest.approx(list(want.thresholds_deg))
    assert fd["schedule"]["altitude_ft"] == 5000 and fd["schedule"]["cas_kt"] == 300
    assert len(fd["gamma_per_surface_deg"]) == 4
