"""The sequential test beside the RMS test (issue 8): a CUSUM of each pair's whitened
residual difference (ftmpc.fault_detection, FaultDetectionConfig.cusum_check)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS
from ftmpc.errors import ConfigError
from ftmpc.estimation import ElevatorObserver
from ftmpc.fault_detection import (
    DEFAULT_CUSUM_DRIFT,
    DEFAULT_CUSUM_THRESHOLD,
    FaultDetectionConfig,
    FaultDetector,
    FDInputError,
    FlagReason,
    cusum_design,
    pair_cusum_peaks,
    siegmund_arl,
)

LI, RI, LO, RO = range(4)
SIGMA = 0.02


def cusum_only(**kwargs: object) -> FaultDetector:
    """A detector whose only test is the sequential one (RMS thresholds out of reach)."""
    base: dict[str, object] = dict(thresholds_deg=(50.0,) * 4, redundancy_check=False, cusum_check=True)
    base.update(kwargs)
    return FaultDetector(FaultDetectionConfig(**base))  # type: ignore[arg-type]


def observer_row(surface: str) -> tuple[float, ...]:
    obs = ElevatorObserver.design(surface, MODEL_ACTUATORS[surface], CONTROL_PERIOD_S, 1.5)
    return (*np.asarray(obs.Phi).ravel().tolist(), *np.asarray(obs.L).ravel().tolist())


def test_design_follows_the_budget_and_siegmund() -> None:
    """ARL0 = 4 statistics x 3600 s / (0.005/h, the pair test's share, x 0.04 s); k = μ₁/2
    with μ₁ detected in 1 s on average; Siegmund's ARL0 at (k, h) is the budget's; the
    shipped h is not below it."""
    d = cusum_design()
    assert d.arl0_steps == pytest.approx(4 * 3600 / (0.005 * 0.04))
    assert siegmund_arl(-d.drift, d.threshold) == pytest.approx(d.arl0_steps, rel=1e-6)
    assert siegmund_arl(d.offset_sigma - d.drift, d.threshold) == pytest.approx(25.0, rel=1e-3)
    assert d.drift == pytest.approx(d.offset_sigma / 2)
    assert pytest.approx(d.drift, abs=1e-3) == DEFAULT_CUSUM_DRIFT
    assert min(DEFAULT_CUSUM_THRESHOLD) >= d.threshold
    # a tighter delay target needs a larger offset; a smaller budget a higher threshold
    assert cusum_design(detect_within_s=0.5).offset_sigma > d.offset_sigma
    assert cusum_design(budget_per_hour=0.001).threshold > d.threshold
    # Siegmund: no change -> the longer the threshold, the longer the run; a change shortens it
    assert siegmund_arl(0.5, 10.0) < siegmund_arl(0.0, 10.0) < siegmund_arl(-0.5, 10.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_no_alarm_on_white_sensor_noise_with_a_common_manoeuvre(seed: int) -> None:
    """Both surfaces of each pair follow the same (large, fast) motion; only the sensor
    noise differs: 20 000 steps (13 min) give no flag and a peak far below h (the
    per-run peak law of CUSUM_CALIBRATION: median ~6)."""
    rng = np.random.default_rng(seed)
    fd = cusum_only()
    peak = 0.0
    for k in range(20_000):
        motion = 3.0 * math.sin(0.7 * k * CONTROL_PERIOD_S) + rng.normal(0.0, 0.5)
        y = np.array([motion, motion, 0.8 * motion, 0.8 * motion]) + rng.normal(0.0, SIGMA, 4)
        out = fd.update(rng.normal(0.0, 0.05, 4), measured_deg=y)
        assert not out.flagged.any()
        peak = max(peak, max(max(s) for s in fd.state.cusum))
    assert peak < 0.8 * DEFAULT_CUSUM_THRESHOLD[0]


@pytest.mark.parametrize(("jammed", "side"), [(LI, +1), (RI, -1), (LO, -1), (RO, +1)])
def test_a_jam_against_a_healthy_partner_is_flagged_on_the_jammed_surface(jammed: int, side: int) -> None:
    """The jammed surface sits at δf while its partner goes 0.1 deg (3.5 σ of the
    difference) into the jammed side: flagged within Siegmund's delay (plus the wait for
    a full window), on the jammed surface only, reason cusum, with the jam's side
    (+1: the lower side is lost, the residual is positive)."""
    rng = np.random.default_rng(10 + jammed)
    partner = jammed ^ 1
    fd = cusum_only()
    flagged_at = None
    for k in range(200):
        y = rng.normal(0.0, SIGMA, 4)
        e = rng.normal(0.0, 0.0225, 4)
        if k >= 20:
            y[partner] -= side * 0.1  # the partner moves on into the side the jam forbids
            e[jammed] += side * 0.06  # the jammed surface stays behind its model
        out = fd.update(e, measured_deg=y)
        if out.flagged.any():
            flagged_at = k
            break
    assert flagged_at is not None
    assert np.flatnonzero(out.flagged).tolist() == [jammed]
    assert out.reasons[jammed] == FlagReason.CUSUM
    assert int(out.residual_sign[jammed]) == side
    assert out.cusum_statistic[jammed] > DEFAULT_CUSUM_THRESHOLD[0]
    z = 0.1 / (math.sqrt(2) * SIGMA)
    expected = siegmund_arl(z - DEFAULT_CUSUM_DRIFT, DEFAULT_CUSUM_THRESHOLD[0])
    assert 20 < flagged_at <= 20 + 3 * expected + 2


def test_symmetric_pair_jam_is_not_seen_and_supervision_holds_the_statistic() -> None:
    """Both surfaces of a pair jammed alike: no pair difference, no flag (the RMS and
    redundancy tests cover it). A supervised surface holds its pair's statistic at 0."""
    rng = np.random.default_rng(5)
    fd = cusum_only()
    for _ in range(300):
        y = rng.normal(0.0, SIGMA, 4)
        out = fd.update(np.array([0.3, 0.3, 0.0, 0.0]) + rng.normal(0.0, 0.02, 4), measured_deg=y)
        assert not out.flagged.any()
    sup = np.array([False, True, False, False])
    for _ in range(300):
        y = rng.normal(0.0, SIGMA, 4)
        y[LI] += 1.0
        out = fd.update(rng.normal(0.0, 0.02, 4), supervised=sup, measured_deg=y)
        assert not out.flagged.any()
        assert fd.state.cusum[0] == [0.0, 0.0]


def test_whitening_filter_gives_back_the_position_difference() -> None:
    """With the observer's Φ, L the filter turns the pair's residual difference back into
    the measured position difference (equal commands): the statistics with and without
    the filter agree to rounding."""
    rng = np.random.default_rng(7)
    rows = (observer_row("li"), observer_row("lo"))
    phi = [np.array(r[:9]).reshape(3, 3) for r in rows]
    gain = [np.array(r[9:]) for r in rows]
    x = [np.zeros(3) for _ in range(4)]  # each surface's observer prior (commands 0)
    with_filter = cusum_only(cusum_observer=rows)
    without = cusum_only()
    for k in range(400):
        y = rng.normal(0.0, SIGMA, 4)
        if k > 100:
            y[LO] += 0.05  # a divergence, so the statistics move
        r = np.array([y[i] - x[i][0] for i in range(4)])
        for i in range(4):
            q = 0 if i < 2 else 1
            x[i] = phi[q] @ (x[i] + gain[q] * r[i])
        with_filter.update(r, measured_deg=y)
        without.update(r, measured_deg=y)
        for q in (0, 1):
            assert with_filter.state.cusum[q] == pytest.approx(without.state.cusum[q], abs=1e-9)


def test_gate_holds_the_statistic_while_the_model_expects_a_difference() -> None:
    """The pair's commands differ (after a supervision episode): the model's own pair
    difference exceeds the gate, and the statistic is held at 0 although the whitened
    difference carries an offset that, ungated, drives it up (checked on the same inputs
    with the gate opened wide)."""
    rows = (observer_row("li"), observer_row("lo"))
    fd = cusum_only(cusum_observer=rows)
    ungated = cusum_only(cusum_observer=rows, cusum_gate_deg=1e9)
    rng = np.random.default_rng(9)
    for _ in range(50):
        y = rng.normal(0.0, SIGMA, 4)
        e = rng.normal(0.0, 0.001, 4)
        e[LI] += 0.1  # a residual difference the statistic would accumulate ...
        y[LI] += 1.1  # ... while the positions differ by a degree more: the model's own
        fd.update(e, measured_deg=y)
        ungated.update(e, measured_deg=y)
        assert fd.state.cusum[0] == [0.0, 0.0]
        assert fd.state.cusum_quiet[0] == 0
    assert max(ungated.state.cusum[0]) > 0.0  # the inputs do move an ungated statistic


def test_cusum_needs_the_positions_and_validates_its_settings() -> None:
    fd = cusum_only()
    with pytest.raises(FDInputError, match="measured_deg"):
        fd.update(np.zeros(4))
    with pytest.raises(FDInputError, match="measured_deg"):
        fd.update(np.zeros(4), measured_deg=np.zeros(3))
    with pytest.raises(ConfigError, match="cusum_drift"):
        FaultDetectionConfig(cusum_drift=-1.0)
    with pytest.raises(ConfigError, match="cusum_threshold"):
        FaultDetectionConfig(cusum_threshold=(1.0, 1.0, 0.0, 1.0))
    with pytest.raises(ConfigError, match="same value"):
        FaultDetectionConfig(cusum_sigma_deg=(0.02, 0.03, 0.02, 0.02))
    with pytest.raises(ConfigError, match="cusum_observer"):
        FaultDetectionConfig(cusum_observer=((1.0,) * 12,))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="cusum_gate_deg"):
        FaultDetectionConfig(cusum_gate_deg=0.0)


def test_pair_cusum_peaks_replays_the_detector() -> None:
    rng = np.random.default_rng(11)
    E = rng.normal(0.0, 0.02, (300, 4))
    Y = rng.normal(0.0, SIGMA, (300, 4))
    Y[150:, RO] += 0.2
    cfg = FaultDetectionConfig()
    inner, outer = pair_cusum_peaks(E, Y, cfg)
    assert inner < DEFAULT_CUSUM_THRESHOLD[0] < outer
    assert pair_cusum_peaks(E, Y, cfg, until=150)[1] < DEFAULT_CUSUM_THRESHOLD[0]


def test_partner_sign_ignores_a_noise_only_difference() -> None:
    """Validation case 397: both inner surfaces jammed alike, li's J crosses the
    threshold one step before ri's. The window mean of e_li - e_ri is noise: li takes the
    sign of its own window mean (the jam's side), not the difference's."""
    fd = FaultDetector(
        FaultDetectionConfig(
            thresholds_deg=(0.296, 0.296, 5.0, 5.0),
            redundancy_check=False,
            partner_check=True,
            sign_from_window_mean=True,
            redundancy_floor_deg=0.06,
        )
    )
    li = [0.035, -0.089, 0.071, 0.086, 0.009, -0.028, -0.114, 0.024, 0.573, 0.721]
    ri = [0.003, -0.02, 0.046, 0.082, 0.028, -0.037, -0.082, -0.027, 0.575, 0.723]
    for a, b in zip(li, ri, strict=True):
        out = fd.update(np.array([a, b, 0.0, 0.0]))
    assert out.flagged.tolist() == [True, False, False, False]
    assert float(np.mean(np.subtract(li, ri))) < 0.0  # the difference's sign: wrong side
    assert int(out.residual_sign[LI]) == +1


@pytest.mark.slow
def test_direction_test_keeps_the_healthy_partner_unflagged_on_jsbsim(tmp_path: object) -> None:
    """campaign_200 case 124 (JSBSim, light turbulence, sensor noise): ri stall-loaded on
    its upper side at 14.5 s while the commands rise. The pair difference's CUSUM crossed
    h at 15.08 s and the residual energies (J, with the turbulent common mode) picked li:
    a false alarm on the healthy partner. The direction test (ri's jam makes the
    difference follow the commanded motion, ``Σ Δw Δm > 0``) disagrees, so the test
    waits: no surface but ri may be flagged."""
    from pathlib import Path

    from ftmpc.campaign import load_campaign, run_single_case

    spec = load_campaign(Path(__file__).resolve().parents[1] / "examples" / "campaign_200.toml")
    rec = run_single_case(spec, 124, Path(str(tmp_path)) / "c124")
    events = rec["runs"]["jsbsim"]["events"]
    assert any(e["kind"] == "fault_stall_load_start" and e["surface"] == "ri" for e in events)
    flagged = {e["surface"] for e in events if e["kind"] == "detected"}
    assert flagged <= {"ri"}, [(e["t"], e["surface"], e["detail"]) for e in events]


@pytest.mark.slow
@pytest.mark.parametrize("index", [2, 3])
def test_recorded_statistic_equals_the_replay_on_jsbsim(index: int) -> None:
    """The controller records max(S+, S-) per pair (telemetry ``cusum_inner`` /
    ``cusum_outer``); ``scoring.cusum_peaks`` reads it instead of replaying the detector.
    Until the run's first detection nobody is supervised, so the two are equal to the bit
    (validation case 2: a stall load on li+lo detected by the partner check; 3: whatever
    the campaign draws, faulted or not)."""
    from pathlib import Path

    from ftmpc.campaign.cases import case_at
    from ftmpc.campaign.run import make_runner
    from ftmpc.campaign.spec import load_campaign
    from ftmpc.results import RunResult
    from ftmpc.scoring import cusum_peaks

    spec = load_campaign(Path(__file__).resolve().parents[1] / "examples" / "campaign_validation.toml")
    r = make_runner().run(case_at(spec, index), "jsbsim")
    assert {"cusum_inner", "cusum_outer"} <= set(r.series.columns)
    recorded = cusum_peaks(r)
    replay = cusum_peaks(RunResult(r.series.drop(columns=["cusum_inner", "cusum_outer"]), r.events, r.meta))
    assert recorded is not None and recorded == replay
    assert recorded[0] > 0.0 and recorded[1] > 0.0
