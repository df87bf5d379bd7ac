"""Scenario tests with tolerance bands, on the JSBSim plant and on the linear plant.

Each run is a full 60-s closed loop (about 2 s of wall time); results are cached per
session so every band below reads the same run. Bands (stated and defended in the
README's "Results" section):

* nz within its limits to 0.01 g on the linear plant and 0.05 g on JSBSim;
* fault-free: no detection at all, with the shipped (calibrated) thresholds, also in
  light turbulence (JSBSim);
* faults on the inner pair at 2.65 s: detected within 0.5 s, diagnosed correctly at
  detection + τ, and for the stall load the end detected (bounds restored) after the
  physical end; tracking error within 0.03 g RMS of the fault-free run.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from ftmpc.closed_loop import run_scenario
from ftmpc.metrics import (
    nz_violation_max_g,
    steady_error_g,
    tracking_rmse_against,
    tracking_rmse_g,
)
from ftmpc.results import RunResult
from ftmpc.scenarios import FAULT_TIME_S, STALL_DURATION_S, get_scenario

pytestmark = pytest.mark.slow

NZ_TOL = {"linear": 0.01, "jsbsim": 0.05}
"""Fault-free nz tolerance [g] per plant (issue 3: 0.01 g linear, target 0.05 g JSBSim)."""
NZ_TOL_FAULT = 0.03
"""nz tolerance [g] with a jammed pair, both plants: the jam moves nz before it can be
detected (0.35-0.5 s), a transient no controller acting on the residual can prevent."""
DETECTION_DELAY_MAX_S = 0.5
TAU_S = 20 * 0.04
SUPERVISOR_KINDS = (
    "detected",
    "diagnosed_stuck",
    "diagnosed_stall_load",
    "stall_load_ended",
    "bounds_restored",
)


@cache
def _run(
    scenario: str, plant: str, baseline: str = "none", turbulence: str = "none", tightening: bool = True
) -> RunResult:
    import dataclasses

    from ftmpc.controller import ControllerConfig

    s = get_scenario(scenario)
    if turbulence != "none":
        s = s.with_(turbulence=turbulence, seed=1)
    cfg = ControllerConfig()
    if not tightening:
        cfg = dataclasses.replace(cfg, mpc=dataclasses.replace(cfg.mpc, tightening=False))
    return run_scenario(s, plant=plant, config=cfg, baseline=baseline)


def _supervisor_events(r: RunResult) -> list[tuple[float, str, str]]:
    return [(e.t, e.surface, e.kind) for e in r.events if e.kind in SUPERVISOR_KINDS]


PLANTS = ("jsbsim", "linear")


@pytest.mark.parametrize("plant", PLANTS)
def test_fault_free_holds_nz_limits_without_any_detection(plant: str) -> None:
    r = _run("fault-free", plant)
    assert nz_violation_max_g(r) <= NZ_TOL[plant]
    assert _supervisor_events(r) == []
    assert not r.events_of("solver_fallback")
    # The second doublet (inside the limits) is tracked with a small steady error: on
    # JSBSim the slowly drifting speed/altitude mismatch leaves ~0.01 g the constant
    # disturbance model cannot remove.
    band = {"linear": 0.01, "jsbsim": 0.02}[plant]
    assert steady_error_g(r, 33.0, 40.0) < band
    assert steady_error_g(r, 43.0, 50.0) < band


def test_fault_free_in_light_turbulence_has_no_detection() -> None:
    """Held-out seed (thresholds were calibrated with seed 0)."""
    r = _run("fault-free", "jsbsim", turbulence="light")
    assert _supervisor_events(r) == []
    assert nz_violation_max_g(r) <= 0.1
    # The E eps_nl tightening is what keeps nz near its limits in gusts: eps_nl is large
    # and the artificial reference is pulled inside the band.
    assert r.series["eps_nl"].max() > 0.5


def test_linear_plant_eps_nl_is_near_zero_and_below_jsbsim() -> None:
    lin, nl = _run("fault-free", "linear"), _run("fault-free", "jsbsim")
    assert lin.series["eps_nl"].max() < 0.5 * nl.series["eps_nl"].max()


def test_tightening_does_not_worsen_the_nz_violation_on_jsbsim() -> None:
    on, off = _run("fault-free", "jsbsim"), _run("fault-free", "jsbsim", tightening=False)
    assert nz_violation_max_g(on) <= nz_violation_max_g(off) + 1e-3


def _detection(r: RunResult, surfaces: tuple[str, ...]) -> dict[str, float]:
    out = {}
    for s in surfaces:
        det = [e.t for e in r.events_of("detected", s) if e.t >= FAULT_TIME_S]
        assert det, f"no detection on {s}"
        out[s] = det[0]
    return out


@pytest.mark.parametrize("plant", PLANTS)
def test_stall_load_inner_detected_diagnosed_ended_and_restored(plant: str) -> None:
    r, ff = _run("stall-load", plant), _run("fault-free", plant)
    det = _detection(r, ("li", "ri"))
    for s, t_det in det.items():
        assert t_det - FAULT_TIME_S <= DETECTION_DELAY_MAX_S
        diag = r.events_of("diagnosed_stall_load", s)
        assert diag and diag[0].t == pytest.approx(t_det + TAU_S, abs=0.041)
        assert not r.events_of("diagnosed_stuck", s)
        end = r.events_of("stall_load_ended", s)
        restored = r.events_of("bounds_restored", s)
        assert end and restored
        assert restored[0].t >= FAULT_TIME_S + STALL_DURATION_S
    # No false alarm on the healthy outer pair, and none before the fault.
    assert not [e for e in _supervisor_events(r) if e[1] in ("lo", "ro")]
    assert not [e for e in _supervisor_events(r) if e[0] < FAULT_TIME_S]
    assert nz_violation_max_g(r) <= NZ_TOL_FAULT
    assert tracking_rmse_g(r) <= tracking_rmse_g(ff) + 0.03
    assert tracking_rmse_against(r, ff) <= 0.05


@pytest.mark.parametrize("plant", PLANTS)
def test_stuck_inner_detected_diagnosed_pinned_and_reallocated(plant: str) -> None:
    r, ff = _run("stuck", plant), _run("fault-free", plant)
    det = _detection(r, ("li", "ri"))
    for s, t_det in det.items():
        assert t_det - FAULT_TIME_S <= DETECTION_DELAY_MAX_S
        diag = r.events_of("diagnosed_stuck", s)
        assert diag and diag[0].t == pytest.approx(t_det + TAU_S, abs=0.041)
        after = r.series.loc[diag[0].t + 0.04 :]
        jam = r.series.loc[FAULT_TIME_S + 0.05 :, f"pos_{s}"].iloc[0]
        np.testing.assert_allclose(after[f"ref_lower_{s}"], after[f"ref_upper_{s}"])
        assert after[f"ref_lower_{s}"].iloc[0] == pytest.approx(jam, abs=0.05)
    assert not [e for e in _supervisor_events(r) if e[1] in ("lo", "ro")]
    assert nz_violation_max_g(r) <= NZ_TOL_FAULT
    # Control reallocated: the outer surfaces deflect further than in the fault-free run.
    t = slice(6.0, 20.0)
    outer = np.abs(r.series.loc[t, "pos_lo"] - ff.series.loc[t, "pos_lo"]).max()
    assert outer > 0.3
    assert tracking_rmse_g(r) <= tracking_rmse_g(ff) + 0.03


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("kind", ["stall-load-outer", "stuck-outer"])
def test_outer_pair_faults_are_detected_and_diagnosed(kind: str, plant: str) -> None:
    """Outer pair: slower to show (smaller share, slower servos): detected within 1 s."""
    r = _run(kind, plant)
    want = "diagnosed_stuck" if kind.startswith("stuck") else "diagnosed_stall_load"
    for s in ("lo", "ro"):
        det = [e.t for e in r.events_of("detected", s) if e.t >= FAULT_TIME_S]
        assert det and det[0] - FAULT_TIME_S <= 1.0
        assert r.events_of(want, s)
    # The healthy inner pair works harder than in any fault-free run: no false alarm on
    # it (regression: before the comparator hold-off, the outer pair's cleared windows
    # made the redundancy check flag the inner pair right after the stall-load end).
    assert not [e for e in _supervisor_events(r) if e[1] in ("li", "ri")]
    assert nz_violation_max_g(r) <= NZ_TOL_FAULT


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("scenario", ["stall-load", "stuck"])
def test_baselines_run_and_behave_as_documented(scenario: str, plant: str) -> None:
    none = _run(scenario, plant, "no-reconfiguration")
    passive = _run(scenario, plant, "passive")
    # no-reconfiguration: detections recorded, bounds never change.
    assert none.events_of("detected")
    assert not none.events_of("diagnosed_stuck") and not none.events_of("diagnosed_stall_load")
    for s in ("li", "ri"):
        assert none.series[f"ref_lower_{s}"].nunique() == 1
    # passive: a detected surface is assumed stuck, pinned for good (a stall load too).
    for s in ("li", "ri"):
        assert passive.events_of("diagnosed_stuck", s)
        assert not passive.events_of("bounds_restored", s)
