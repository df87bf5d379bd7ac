"""Issue 8: the assembled controller with sensor noise (campaign_200's) and, on JSBSim,
light turbulence: detection, final diagnosis and the stall-load end, per surface.

Fast tier: the linear plant with noise, a stuck and a stall-loaded inner pair.
Slow tier: JSBSim, light turbulence, several seeds; faults during the first doublet
(2.65 s) and in level flight (22 s, between the doublets), on a pair and on one surface.
Every faulted surface the manoeuvre engaged (:mod:`ftmpc.scoring`) must be detected,
finally diagnosed with its true kind, and a stall load's end declared within 1 s of the
release; no false alarm anywhere. (The thresholds were calibrated on other seeds and a
scaled manoeuvre: examples/campaign_calibration.toml.)
"""

from __future__ import annotations

import dataclasses
from functools import cache

import pytest

from aircraft.faults import Fault, FaultSchedule
from aircraft.parameters import SURFACES
from aircraft.sensors import SensorConfig
from ftmpc.closed_loop import run_scenario
from ftmpc.controller import ControllerConfig, _apply_design
from ftmpc.fault_detection import DEFAULT_MEAN_THRESHOLD, FaultDetector
from ftmpc.results import RunResult
from ftmpc.scenarios import Doublet, Reference, Scenario
from ftmpc.scoring import false_alarms, mean_peaks, score_surfaces

NOISE = {"nz": 0.002, "q": 0.0002, "delta": 0.02}
"""campaign_200's sensor noise (g, rad/s, deg)."""
REF = Reference((Doublet(0.04, 10.0, 0.3),))


def _scenario(
    name: str,
    surfaces: tuple[str, ...],
    kind: str,
    t0: float,
    seed: int,
    turbulence: str,
    duration: float,
    stall_s: float = 3.0,
    side: str = "auto",
) -> Scenario:
    end = t0 + stall_s if kind == "stall_load" else None
    extra = {"side": side} if kind == "stall_load" else {}
    faults = FaultSchedule(tuple(Fault(s, kind, t0, t_end_s=end, **extra) for s in surfaces))  # type: ignore[arg-type]
    sensors = SensorConfig(
        delays_frames={c: 4 for c in ("q", "V", "alpha", "theta", "h", "nz", "delta")},
        noise_std=NOISE,
        seed=1000 + seed,
    )
    return Scenario(
        name,
        duration_s=duration,
        reference=REF,
        faults=faults,
        sensors=sensors,
        turbulence=turbulence,
        seed=seed,
    )


@cache
def _run(
    plant: str,
    surfaces: tuple[str, ...],
    kind: str,
    t0: float,
    seed: int,
    paper: bool = False,
    side: str = "auto",
    stall_s: float = 3.0,
) -> RunResult:
    turb = "light" if plant == "jsbsim" else "none"
    duration = 30.0 if plant == "jsbsim" else 14.0
    name = f"{kind}-{'+'.join(surfaces)}-{t0}-{seed}-{side}-{stall_s}"
    s = _scenario(name, surfaces, kind, t0, seed, turb, duration, stall_s=stall_s, side=side)
    config = None
    if paper:  # the paper's eps_nl tightening, no back-off (the default before session 4)
        from ftmpc.control.mpc import MPCConfig
        from ftmpc.controller import ControllerConfig

        config = ControllerConfig(mpc=MPCConfig(nz_violation_probability=None))
    return run_scenario(s, plant=plant, config=config)


def _check(r: RunResult) -> int:
    assert false_alarms(r) == []
    engaged = 0
    for row in score_surfaces(r):
        if not row["engaged"]:
            continue
        engaged += 1
        assert row["detected"], row
        assert row["final_kind"] == row["kind"], row
        assert not row["relapse_final_stuck"], row
        if row["kind"] == "stall_load":
            assert row["stall_end_delay_s"] is not None and row["stall_end_delay_s"] <= 1.0, row
    return engaged


@pytest.mark.parametrize("kind", ["stuck", "stall_load"])
def test_linear_plant_with_noise_detects_and_diagnoses_the_inner_pair(kind: str) -> None:
    """With the paper's tightening the 1.2-g plateau is flown at the limit and still moving
    at the fault (2.65 s): both surfaces engaged, detected within 1 s, diagnosed right."""
    r = _run("linear", ("li", "ri"), kind, 2.65, 0, paper=True)
    assert _check(r) == 2
    for row in score_surfaces(r):
        assert row["detection_delay_s"] <= 1.0
        assert row["first_kind"] == kind  # right at the first diagnosis


@pytest.mark.parametrize("kind", ["stuck", "stall_load"])
def test_linear_plant_with_noise_default_backoff_diagnoses_what_it_engages(kind: str) -> None:
    """The default back-off (p = 3 %) flies the same plateau 0.04 g inside the limit (its
    0.02-g prior spread, calm air): measured, the surfaces have settled by 2.65 s, so the
    stall load (a limit on the deflection the manoeuvre no longer asks for) is not engaged,
    and the stuck pair is detected 1.55 s after onset, when the plan moves them again. No
    false alarm, and what is engaged is detected and diagnosed with its true kind."""
    r = _run("linear", ("li", "ri"), kind, 2.65, 0)
    engaged = _check(r)
    if kind == "stuck":
        assert engaged == 2
        for row in score_surfaces(r):
            assert row["detection_delay_s"] <= 2.0 and row["first_kind"] == kind


CASES = [
    (("li", "ri"), "stuck", 2.65),
    (("li", "ri"), "stall_load", 2.65),
    (("lo", "ro"), "stuck", 2.65),
    (("lo", "ro"), "stall_load", 2.65),
    (("ri",), "stuck", 2.65),
    (("lo",), "stall_load", 2.65),
    (("li", "ri"), "stuck", 22.0),
    (("ro",), "stall_load", 22.0),
]


@pytest.mark.slow
@pytest.mark.parametrize(("surfaces", "kind", "t0"), CASES)
@pytest.mark.parametrize("seed", [3, 4])
def test_jsbsim_noise_and_light_turbulence(
    surfaces: tuple[str, ...], kind: str, t0: float, seed: int
) -> None:
    r = _run("jsbsim", surfaces, kind, t0, seed)
    _check(r)
    if t0 < 10.0 and kind == "stuck":  # the doublet moves every surface: a stuck one engages
        assert all(row["engaged"] for row in score_surfaces(r))
    # A stall load (side "auto": the side the surface moves toward at the onset, which the
    # turbulence decides) engages only if the commands then go into that side; whether
    # they do is the manoeuvre's and the seed's, not the diagnosis's (with the gust
    # feed-forward, the default since session 7, the outer pair at 2.65 s, seed 3, is
    # asked only 0.59 deg past its jam in session 6 and not engaged). The designed case
    # is below.


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4])
@pytest.mark.parametrize("surfaces", [("li", "ri"), ("lo", "ro")])
def test_jsbsim_stall_load_on_the_side_the_doublet_asks_for_is_engaged(
    surfaces: tuple[str, ...], seed: int
) -> None:
    """A stall load from 2.65 s (on the doublet's +0.3 g half: trailing edge up) to
    10.65 s that loses the trailing-edge down travel ("positive"): the doublet's step down
    at 10.04 s asks every surface for that side by degrees, so the fault engages by
    design (not by the turbulence's luck), and must be detected, diagnosed stall_load and
    its end declared within 1 s."""
    r = _run("jsbsim", surfaces, "stall_load", 2.65, seed, side="positive", stall_s=8.0)
    assert _check(r) == len(surfaces)


@pytest.mark.slow
def test_jsbsim_single_surface_stall_in_level_flight_is_caught_by_the_sequential_tests() -> None:
    """A stall load on one outer surface in level flight shows only as small, intermittent
    requests into the jammed side (turbulence rejection, 0.02-0.13 deg past δf in this
    run). The sequential tests (the pair difference, FaultDetectionConfig.cusum_check, or
    the pair mean, mean_check) flag the jammed surface alone, with the lost side, while
    the RMS-based tests replayed on the same recorded residuals (exact up to the first
    flag) have flagged nothing yet. (Until session 7 the pair-mean test flagged the
    healthy lo too, 0.24 s after the onset: its attribution summed over the pair
    statistic's excursion, which began on lo's noise before the onset.)"""
    r = _run("jsbsim", ("ro",), "stall_load", 22.0, 3)
    _check(r)
    det = [e for e in r.events_of("detected") if e.t >= 22.0]
    assert det and det[0].surface == "ro"
    assert not [e for e in det if e.surface != "ro"]
    assert "reason=cusum" in det[0].detail or "reason=mean" in det[0].detail
    start = r.events_of("fault_stall_load_start", "ro")[0]  # the lost side the plant chose
    lost = "lower" if "side=negative" in start.detail else "upper"
    assert f"side={lost}" in det[0].detail
    assert det[0].t - 22.0 <= 1.2
    # the pair-mean statistic is in the telemetry: its peak up to the detection is >= h
    # when it made the detection, below h otherwise (ftmpc.scoring.mean_peaks)
    peaks = mean_peaks(r)
    assert peaks is not None
    assert (peaks[1] > DEFAULT_MEAN_THRESHOLD[1]) == ("reason=mean" in det[0].detail)
    # the other tests on the same signals, without the sequential tests: no flag yet
    fd = ControllerConfig().fault_detection
    other = FaultDetector(
        dataclasses.replace(
            _apply_design(ControllerConfig()).fault_detection, cusum_check=False, mean_check=False
        )
    )
    assert fd.cusum_check and fd.mean_check
    s = r.series.loc[: det[0].t]
    res = s[[f"residual_{x}" for x in SURFACES]].to_numpy()
    for e in res:
        assert not other.update(e).flagged.any()
