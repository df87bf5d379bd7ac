"""Metrics as pure functions of a result: constructed series with known answers, and the
calm-air paper scenario on the linear plant (where the answers are physical bounds)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aircraft.parameters import PLANT_ACTUATORS, SURFACES
from ftmpc import metrics
from ftmpc.results import RunResult
from ftmpc.scenarios import NZ_LIMITS_G, PAPER_REFERENCE

TS = 0.04
TRIM = 1.0


def _result(nz_true: np.ndarray, *, cmd: np.ndarray | None = None) -> RunResult:
    t = np.round(np.arange(nz_true.size) * TS, 6)
    ref = np.array([PAPER_REFERENCE.nz(tk, TRIM) for tk in t])
    data = {"t": t, "nz_ref": ref, "nz_true": nz_true}
    cmd = np.zeros((t.size, 4)) if cmd is None else cmd
    for i, s in enumerate(SURFACES):
        data[f"cmd_{s}"] = cmd[:, i]
        data[f"pos_{s}"] = cmd[:, i]
    series = pd.DataFrame(data).set_index("t")
    return RunResult(series, [], {"ts": TS, "nz_limits_g": list(NZ_LIMITS_G), "nz_trim_g": TRIM})


def test_plateaus_find_the_four_doublet_halves_and_measure_against_the_clipped_target() -> None:
    n = round(60.0 / TS)
    t = np.arange(n) * TS
    ref = np.array([PAPER_REFERENCE.nz(tk, TRIM) for tk in t])
    flown = np.clip(ref, *NZ_LIMITS_G) - 0.05 * np.sign(ref - TRIM)  # 0.05 g short everywhere
    ps = metrics.plateaus(_result(flown))
    assert [round(p["target_g"], 6) for p in ps] == [1.3, 0.7, 1.1, 0.9]
    assert [round(p["clipped_g"], 6) for p in ps] == [1.2, 0.8, 1.1, 0.9]
    for p in ps:
        assert p["error_g"] == pytest.approx(-0.05 * np.sign(p["target_g"] - TRIM), abs=1e-12)
        assert p["t_end_s"] - p["t_start_s"] == pytest.approx(10.0 - TS, abs=1e-9)
    assert metrics.plateau_error_max_g(_result(flown)) == pytest.approx(0.05, abs=1e-12)
    # a back-off moves the design target inside the limits, not the plateaus inside them
    ps_b = metrics.plateaus(_result(flown), backoff_g=0.05)
    assert [round(p["design_g"], 6) for p in ps_b] == [1.15, 0.85, 1.1, 0.9]
    assert ps_b[0]["error_vs_design_g"] == pytest.approx(0.0, abs=1e-12)


def test_outside_fraction_counts_samples_beyond_the_band() -> None:
    nz = np.full(1000, 1.0)
    nz[:30] = 1.25  # 3 % above the upper limit
    nz[30:40] = 0.79  # 1 % below the lower one
    r = _result(nz)
    assert metrics.nz_outside_fraction(r) == pytest.approx(0.04)
    assert metrics.nz_outside_fraction(r, tolerance_g=0.02) == pytest.approx(0.03)
    assert metrics.nz_time_outside_s(r) == pytest.approx(40 * TS)


def test_rate_limited_fraction_uses_each_surfaces_hardware_limit() -> None:
    n = 101
    cmd = np.zeros((n, 4))
    inner_step = PLANT_ACTUATORS["li"].rate_limit_dps * TS  # 1.6 deg: exactly the limit
    outer_step = PLANT_ACTUATORS["lo"].rate_limit_dps * TS  # 1.4 deg
    cmd[1::2, 0] = inner_step  # at the limit every step: allowed
    cmd[10, 2] = outer_step + 0.01  # one step beyond the outer limit, and the step back
    r = _result(np.ones(n), cmd=cmd)
    assert metrics.rate_limited_step_fraction(r) == pytest.approx(2 / (n - 1))
    assert metrics.surface_rate_rms_dps(r, "li") == pytest.approx(inner_step / TS)


@pytest.mark.slow
def test_calm_air_paper_scenario_flies_its_plateaus() -> None:
    from ftmpc.closed_loop import run_scenario

    r = run_scenario("fault-free", plant="linear")
    ps = metrics.plateaus(r)
    assert len(ps) == 4
    # the second doublet lies inside the limits: flown to the target
    assert max(abs(p["error_g"]) for p in ps[2:]) < 0.02
    # With the command-rate rows (issue 9, MPCConfig.command_rate_limit) no step asks for
    # more than the rate limit (before: 10 of 1,499, the first after each reference step).
    assert metrics.rate_limited_step_fraction(r) == 0.0
    from ftmpc.control.mpc import MPCConfig
    from ftmpc.controller import ControllerConfig

    off = ControllerConfig(mpc=MPCConfig(input_rate_weight=0.0, command_rate_limit=False))
    r0 = run_scenario("fault-free", plant="linear", config=off)  # the switch back to today
    assert 0.0 < metrics.rate_limited_step_fraction(r0) <= 18 / 1499
    s = metrics.summary(r)
    for key in (
        "tracking_rmse_abs_g",
        "plateau_error_max_g",
        "nz_time_outside_s",
        "rate_limited_step_fraction",
    ):
        assert np.isfinite(s[key])


def _with_bounds(r: RunResult, lo: np.ndarray, hi: np.ndarray, b: np.ndarray) -> RunResult:
    s = r.series.copy()
    s["nz_s_lo"], s["nz_s_hi"], s["nz_backoff_s"] = lo, hi, b
    return RunResult(s, [], r.meta)


def test_outside_fraction_when_active_counts_only_settled_samples_at_the_backed_off_bound() -> None:
    n = round(60.0 / TS)
    r0 = _result(np.full(n, 1.0))
    t = r0.series.index.to_numpy()
    ref = r0.series["nz_ref"].to_numpy()
    b = 0.1
    hi, lo = np.full(n, 1.2 - b), np.full(n, 0.8 + b)
    flown = np.clip(np.clip(ref, 0.8, 1.2), lo, hi)  # at the design plateau everywhere
    flown[125:135] = 1.25  # 10 samples outside on the first plateau (t = 5 s), settled
    flown[15:25] = 1.25  # 10 more within the settle time (t = 0.6 s): not counted
    assert t[125] > 2.04 + metrics.PLATEAU_SETTLE_S
    r = _with_bounds(_result(flown), lo, hi, np.full(n, b))
    active = metrics.backoff_active_mask(r)
    assert active is not None
    # active: the settled parts of the +-0.3 g plateaus (clipped 1.2 / 0.8 beyond 1.1 / 0.9);
    # the +-0.1 g plateaus (1.1, 0.9) sit on the bound, not beyond it
    settled = metrics.settled_mask(r)
    plateau1 = (ref > 1.2) | (ref < 0.8)
    assert np.array_equal(active, settled & plateau1)
    k, m = metrics.nz_outside_counts_when_active(r) or (0, 0)
    assert (k, m) == (10, int(np.count_nonzero(settled & plateau1)))
    assert metrics.nz_outside_fraction_when_active(r) == pytest.approx(10 / m)
    # without the MPC telemetry (a baseline controller): no number, not a zero
    assert metrics.nz_outside_fraction_when_active(_result(flown)) is None


def test_plateau_error_vs_design_uses_the_runs_own_back_off() -> None:
    n = round(60.0 / TS)
    r0 = _result(np.full(n, 1.0))
    ref = r0.series["nz_ref"].to_numpy()
    b = np.full(n, 0.12)
    design = np.clip(np.clip(ref, 0.8, 1.2), 0.8 + b, 1.2 - b)
    r = _with_bounds(_result(design + 0.01), 0.8 + b, 1.2 - b, b)
    ps = metrics.plateaus_vs_design(r)
    assert [round(p["design_g"], 6) for p in ps] == [1.08, 0.92, 1.08, 0.92]
    assert all(p["error_vs_design_g"] == pytest.approx(0.01, abs=1e-12) for p in ps)
    assert metrics.plateau_error_vs_design_max_g(r) == pytest.approx(0.01, abs=1e-12)
    # against the clipped target the same run is 0.11 g short at 1.2 g, 0.13 g at 0.8 g
    assert metrics.plateau_error_max_g(r) == pytest.approx(0.13, abs=1e-12)
