"""Light-turbulence JSBSim scenarios over seeds (issue 9, item 8): smooth commands at the
default, and the chance-constrained back-off flies the plateau it designs for with a
bounded violation. Short (60-s runs, 3 seeds per setting, ~30 s in all)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ftmpc import metrics
from ftmpc.closed_loop import run_scenario
from ftmpc.environments import in_environment
from ftmpc.scenarios import get_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

SEEDS = (11, 12, 13)
TODAY_TRACKING_G = 0.142  # median absolute tracking RMSE before issue 9 (light turbulence)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_default_commands_never_exceed_the_hardware_rate_in_turbulence(seed: int) -> None:
    sc = in_environment(get_scenario("fault-free"), turbulence="light", sensor_noise=True, seed=seed)
    r = run_scenario(sc, plant="jsbsim")
    assert metrics.rate_limited_step_fraction(r) == 0.0  # was 18 % in turbulence
    assert max(metrics.surface_rate_rms_dps(r, s) for s in ("li", "ri")) <= 10.0
    # The default designs p = 3 % outside while the backed-off bound is active (calibration:
    # the test below); over 50 runs (examples/tradeoff.md) p95 peak violation 0.158 g and
    # 1.50 s outside per 60-s run on average. Single-run bands, loose on both:
    assert metrics.nz_violation_max_g(r) < 0.25
    assert metrics.nz_time_outside_s(r) < 4.5
    assert not r.events_of("solver_fallback")


@pytest.mark.slow
def test_backoff_flies_the_designed_plateau_with_bounded_violation() -> None:
    from backoff_calibration import one  # examples/backoff_calibration.py

    p = 0.03
    rows = [one((p, seed)) for seed in SEEDS]
    errs = [abs(pl["err_vs_design_g"]) for r in rows for pl in r["plateaus"]]
    assert len(errs) >= 4 * len(SEEDS) - 1
    assert np.percentile(errs, 95) <= 0.05  # calibration campaign: p95 0.03 g over 50 runs
    n_act = sum(r["active"] for r in rows)
    frac = sum(r["outside_active"] for r in rows) / n_act
    assert n_act > 500 and 0.25 * p <= frac <= 4 * p  # loose: 3 runs; the campaign's band is 0.5-2x
    assert np.median([r["tracking_abs"] for r in rows]) < TODAY_TRACKING_G
