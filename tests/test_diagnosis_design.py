"""Issue 8: detection honest about noise, the designed probe, the active stall-end check.

Fast tier: the FD full-window rule, the noise and stuck-residual gains against a direct
simulation of the observer, the false-alarm-budget thresholds, and property tests of the
new supervisor transitions (probe command bounds, one-sided active stall-end check,
relapse, stuck on top of a stall load).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS, SURFACES
from ftmpc.controller import ROBUST_SUPERVISOR, SEPARATION, diagnosis_design
from ftmpc.estimation import ElevatorObserver
from ftmpc.fault_detection import (
    FaultDetectionConfig,
    FaultDetector,
    FDOutput,
    FlagReason,
    noise_level_floor_deg,
    ratio_noise_exceedance,
    residual_autocorrelation,
    residual_noise_gain,
    shipped_thresholds,
    stuck_residual_gain,
    thresholds_from_budget,
)
from ftmpc.supervisor import EventKind, Mode, Supervisor, SupervisorConfig, SupervisorDecision

LI, RI, LO, RO = range(4)
TH = 0.3


# ---------------------------------------------------------------- FD: full window only
def test_no_decision_until_the_window_is_full_at_start_and_after_clear() -> None:
    fd = FaultDetector(FaultDetectionConfig(n_eval=5, thresholds_deg=(0.1,) * 4))
    big = [1.0, 0.0, 0.0, 0.0]
    outs = [fd.update(big) for _ in range(5)]
    assert [bool(o.flagged[LI]) for o in outs] == [False] * 4 + [True]
    fd.clear(LI)
    outs = [fd.update(big) for _ in range(5)]
    assert [bool(o.flagged[LI]) for o in outs] == [False] * 4 + [True]


def test_a_not_yet_full_window_is_no_redundancy_comparator() -> None:
    cfg = FaultDetectionConfig(n_eval=4, thresholds_deg=(10.0,) * 4, redundancy_floor_deg=0.01)
    fd = FaultDetector(cfg)
    for _ in range(4):
        fd.update([0.05, 0.05, 0.05, 0.05])
    fd.clear(LO)
    fd.clear(RO)  # the outer windows read ~0 now: not comparators until full again
    out = fd.update([0.05, 0.05, 0.0, 0.0])
    assert not out.flagged.any()


def test_redundancy_detection_reports_its_bar() -> None:
    cfg = FaultDetectionConfig(n_eval=2, thresholds_deg=(10.0,) * 4, redundancy_floor_deg=0.01)
    fd = FaultDetector(cfg)
    fd.update([0.5, 0.01, 0.01, 0.01])
    out = fd.update([0.5, 0.01, 0.01, 0.01])
    assert out.flagged[LI] and out.reasons[LI] is FlagReason.REDUNDANCY
    assert out.redundancy_bar_deg[LI] == pytest.approx(max(0.01, 4 * 0.01))


def test_side_of_a_single_surface_jam_comes_from_the_difference_to_its_partner() -> None:
    """Common-mode mismatch (both surfaces of the pair) swamps the own window mean; the
    difference to the healthy partner keeps the jam's sign."""
    cfg = FaultDetectionConfig(
        n_eval=10,
        thresholds_deg=(10.0,) * 4,
        redundancy_floor_deg=0.05,
        sign_from_window_mean=True,
        partner_check=True,
        redundancy_check=False,
    )
    fd = FaultDetector(cfg)
    common = [-0.1] * 9
    for c in common:
        fd.update([c, c, 0.0, 0.0])
    out = fd.update([0.6, -0.1, 0.0, 0.0])  # li jams (+), both share -0.1 of mismatch
    assert out.flagged[LI] and out.reasons[LI] is FlagReason.PARTNER
    assert float(np.mean([*common, 0.6])) < 0  # the own window mean has the wrong sign
    assert out.residual_sign[LI] == 1


# ---------------------------------------------------------------- gains vs simulation
def _observer(s: str) -> ElevatorObserver:
    return ElevatorObserver.design(s, MODEL_ACTUATORS[s], CONTROL_PERIOD_S, 1.5)


@pytest.mark.parametrize("surface", ["li", "lo"])
def test_noise_gain_matches_a_simulated_observer(surface: str) -> None:
    obs = _observer(surface)
    rng = np.random.default_rng(7)
    sigma, n = 0.02, 40_000
    x = np.zeros(3)
    r = np.empty(n)
    for k in range(n):  # model exact, surface at rest, white position noise
        x_prior = obs.predict(x, 0.0)
        x, r[k] = obs.correct(x_prior, sigma * rng.standard_normal())
    ratio = float(np.std(r[100:])) / sigma
    assert ratio == pytest.approx(residual_noise_gain(obs.Phi, obs.L), rel=0.03)
    assert ratio > 1.0  # the prediction carries past corrections' noise
    rho = residual_autocorrelation(obs.Phi, obs.L, 4)
    x = r[100:] - r[100:].mean()
    measured = [float(np.dot(x[: -m or None], x[m:]) / np.dot(x, x)) for m in range(4)]
    np.testing.assert_allclose(measured, rho, atol=0.02)
    assert rho[1] < -0.3  # coloured: fewer effective degrees of freedom than N_eval


@pytest.mark.parametrize(("surface", "expected"), [("li", 0.585), ("lo", 0.502)])
def test_stuck_residual_gain_matches_a_simulated_stuck_surface(surface: str, expected: float) -> None:
    obs = _observer(surface)
    x = np.zeros(3)
    offset = 1.0  # command held 1 deg away from a surface stuck at 0
    for _ in range(400):
        x, r = obs.correct(obs.predict(x, offset), 0.0)
    g = stuck_residual_gain(obs.Phi, obs.L, obs.Gamma)
    assert abs(r) == pytest.approx(g, rel=1e-6)
    assert g == pytest.approx(expected, abs=0.002)  # NOTES-diagnosis.md figures


def test_noise_floor_exceedance_matches_its_budget() -> None:
    rng = np.random.default_rng(3)
    n_eval, p = 10, 1e-2
    floor = noise_level_floor_deg(1.0, n_eval, p)
    J = np.sqrt(np.mean(rng.standard_normal((200_000, n_eval)) ** 2, axis=1))
    assert float(np.mean(floor < J)) == pytest.approx(p, rel=0.1)
    # coloured noise (MA(1) with the observer's rho_1): the Satterthwaite floor holds
    a = -0.5  # e_k = w_k + a w_{k-1}: rho_1 = a / (1 + a^2) = -0.4
    w = rng.standard_normal((200_000, n_eval + 1))
    e = (w[:, 1:] + a * w[:, :-1]) / np.sqrt(1 + a * a)
    Jc = np.sqrt(np.mean(e**2, axis=1))
    floor_c = noise_level_floor_deg(1.0, n_eval, p, rho=[1.0, a / (1 + a * a)])
    assert floor_c > floor
    assert float(np.mean(Jc > floor_c)) == pytest.approx(p, rel=0.25)
    assert 0 < ratio_noise_exceedance(4.0, 10) < 1e-3


def test_design_separates_stuck_from_threshold_by_the_separation() -> None:
    th = shipped_thresholds()
    for row in diagnosis_design(th, noise_std_deg=0.02):
        assert row.gamma_deg * row.g_stuck / row.threshold_deg == pytest.approx(SEPARATION, rel=2e-3)
        assert row.alpha_deg == pytest.approx(3 * row.gamma_deg)
        assert row.travel_deg == (MODEL_ACTUATORS[row.surface].min_deg, MODEL_ACTUATORS[row.surface].max_deg)
        assert 0.03 < row.floor_deg < row.threshold_deg
    noiseless = diagnosis_design(th, noise_std_deg=0.0)
    assert noiseless[0].floor_deg < diagnosis_design(th)[0].floor_deg


def test_budget_thresholds_follow_the_budget_on_gumbel_peaks() -> None:
    rng = np.random.default_rng(11)
    peaks = rng.gumbel(0.15, 0.01, size=(400, 4))
    th_loose, _ = thresholds_from_budget(peaks, 60.0, budget_per_hour=1.0)
    th_tight, rep = thresholds_from_budget(peaks, 60.0, budget_per_hour=0.01)
    assert all(a < b for a, b in zip(th_loose, th_tight, strict=True))
    p_run = rep["p_run_per_surface"]
    # exact Gumbel quantile of the true law, within the fit's error
    exact = 0.15 - 0.01 * np.log(-np.log(1 - p_run))
    assert th_tight[0] == pytest.approx(exact, rel=0.05)


# ---------------------------------------------------------------- supervisor transitions
GAMMA = 1.0
ROBUST = SupervisorConfig(gamma_deg=GAMMA, rearm_holdoff_steps=0, **ROBUST_SUPERVISOR)  # type: ignore[arg-type]
P = ROBUST.stall_check_period_steps
K = ROBUST.stall_check_steps


def fdo(
    flag_i: int | None = None, J: float = 0.0, sign: int = 1, residual: Sequence[float] = (0.0,) * 4
) -> FDOutput:
    flags = np.array([i == flag_i for i in range(4)])
    Js = np.array([J if i == flag_i else 0.0 for i in range(4)])
    return FDOutput(
        residual_rms=Js,
        thresholds_deg=np.full(4, TH),
        flagged=flags,
        reasons=tuple(FlagReason.THRESHOLD if f else None for f in flags),  # type: ignore[arg-type]
        residual_sign=np.full(4, sign),
        residual_deg=np.array(residual, dtype=float),
    )


class Run:
    def __init__(self, cfg: SupervisorConfig = ROBUST) -> None:
        self.sup, self.k, self.log = Supervisor(cfg), 0, []

    def step(self, out: FDOutput, li: float = 0.0):
        self.k += 1
        d = self.sup.step(self.k * 0.04, out, np.array([li, 0.0, 0.0, 0.0]))
        self.log.append(d)
        return d


def _to_stall(run: Run, delta_f: float = 2.0, sign: int = 1) -> None:
    d = run.step(fdo(LI, 2 * TH, sign, residual=(0.5 * sign, 0, 0, 0)), li=delta_f)
    assert d.modes[LI] is Mode.DIAGNOSIS
    c = delta_f + sign * GAMMA
    assert d.command_bounds[LI].tolist() == [c, c]  # the probe: a designed command step
    for _ in range(ROBUST.n_probe_steps - 1):
        d = run.step(fdo(), li=c)
    d = run.step(fdo(), li=c)  # J = 0 < threshold: stall load
    assert d.modes[LI] is Mode.STALL_LOAD


def test_probe_pins_commands_and_stuck_keeps_them_at_delta_f() -> None:
    run = Run()
    run.step(fdo(LI, 2 * TH, -1, residual=(-0.5, 0, 0, 0)), li=-3.0)
    for _ in range(ROBUST.n_probe_steps - 1):
        run.step(fdo(None), li=-3.0)
    out = fdo(None)
    object.__setattr__(out, "residual_rms", np.array([2.5 * TH, 0, 0, 0]))
    d = run.step(out, li=-3.0)
    assert d.modes[LI] is Mode.STUCK
    assert d.command_bounds[LI].tolist() == [-3.0, -3.0]
    assert d.reference_bounds[LI].tolist() == [-3.0, -3.0]
    ev = next(e for e in d.events if e.kind is EventKind.DIAGNOSED_STUCK)
    assert "ratio=2.5" in ev.detail


def test_detection_event_carries_reason_statistic_and_threshold() -> None:
    run = Run()
    d = run.step(fdo(LI, 0.42, 1, residual=(0.4, 0, 0, 0)), li=1.0)
    det = next(e for e in d.events if e.kind is EventKind.DETECTED)
    kv = dict(p.split("=") for p in det.detail.split())
    assert kv["reason"] == "threshold"
    assert float(kv["statistic_deg"]) == pytest.approx(0.42)
    assert float(kv["threshold_deg"]) == pytest.approx(TH)


def test_jam_plateau_ignores_pre_onset_positions() -> None:
    """A surface moving up from -1 to 1.2, stuck there and then commanded lower: δf is the
    stuck position (large residual samples), not the window's minimum."""
    run = Run()
    for p in np.linspace(-1.0, 1.2, 6):
        run.step(fdo(), li=float(p))
    for _ in range(3):
        run.step(fdo(residual=(0.3, 0, 0, 0)), li=1.2)
    d = run.step(fdo(LI, 2 * TH, 1, residual=(0.4, 0, 0, 0)), li=1.2)
    assert run.sup.state.surfaces[LI].delta_f_deg == pytest.approx(1.2)
    assert d.command_bounds[LI, 0] == pytest.approx(1.2 + GAMMA)


def _probe_then_checks_at_the_jam(run: Run, c: float, jam: float) -> SupervisorDecision:
    """The probe at ``c`` (a stall-loaded surface follows it: stall load), then three check
    periods asking for the jammed side while the surface sits at its jam: no end."""
    for _ in range(ROBUST.n_probe_steps):
        d = run.step(fdo(), li=c)
    assert d.modes[LI] is Mode.STALL_LOAD
    for _ in range(3 * P):  # checks ask for the jammed side: the surface sits at its jam
        lo, _hi = d.command_bounds[LI]
        d = run.step(fdo(), li=min(lo, jam))
        assert d.modes[LI] is Mode.STALL_LOAD
        assert not any(e.kind is EventKind.STALL_LOAD_ENDED for e in d.events)
    return d


def test_jam_plateau_of_a_surface_leaving_the_jam_is_the_jam_not_the_newest_sample() -> None:
    """The residual lags the surface: a stall-loaded surface (upper side jammed at -1.66)
    released toward its free side leaves the jam at once, while the residual keeps showing
    the jam for a few samples. The positions and residuals of the gust feed-forward
    validation, case 278 (lo), ending at the detection: δf is the episode's jammed-side
    extreme (-1.78, 0.12 deg off the true jam), not the newest sample (-2.20, 0.54 deg
    off, more than the end test's 0.5 deg); the first active check then takes the
    still-jammed surface back to its jam without declaring an end."""
    run = Run()
    window = [  # (measured position, residual), 3.84-4.16 s
        (-1.754, 0.012),
        (-1.717, 0.003),
        (-1.694, -0.056),
        (-1.891, -0.032),
        (-2.192, -0.021),
        (-2.080, 0.039),
        (-1.691, 0.031),
        (-1.783, -0.167),
    ]
    for pos, r in window:
        run.step(fdo(residual=(r, 0, 0, 0)), li=pos)
    jam = -1.661
    d = run.step(fdo(LI, 2 * TH, -1, residual=(-0.171, 0, 0, 0)), li=-2.200)
    delta_f = run.sup.state.surfaces[LI].delta_f_deg
    assert delta_f is not None and -1.80 < delta_f <= jam + 1e-9
    assert jam - delta_f < ROBUST.stall_end_threshold
    c = delta_f - GAMMA  # the probe asks for the free side (below)
    assert d.command_bounds[LI].tolist() == pytest.approx([c, c])
    d = _probe_then_checks_at_the_jam(run, c, jam)


@pytest.mark.parametrize(
    ("window", "sign", "jam"),
    [
        pytest.param(  # validation case 169 (ri), stuck at -2.054 while moving down
            [(-0.988, -0.018), (-0.839, 0.013), (-0.472, 0.071), (-0.254, 0.002), (-0.314, -0.026),
             (-0.611, -0.045), (-0.884, -0.016), (-1.355, -0.085), (-1.980, -0.076), (-2.057, -0.105)],
            -1, -2.054, id="case169-ri-resting-jam-sample",
        ),
        pytest.param(  # validation case 219 (li), stuck at +0.192, no jam sample at rest
            [(-0.618, -0.057), (-0.541, 0.052), (-0.129, 0.091), (0.180, 0.031), (0.289, -0.009),
             (0.328, 0.011), (0.261, -0.011), (0.195, 0.039), (0.193, 0.050), (0.220, 0.051)],
            1, 0.192, id="case219-li-newest-rest",
        ),
    ],
)  # fmt: skip
def test_jam_plateau_takes_samples_at_rest_not_a_surface_still_moving(
    window: list[tuple[float, float]], sign: int, jam: float
) -> None:
    """A surface stuck while still moving, found by the pair-mean test 0.07-0.14 s after the
    onset (gust feed-forward validation, session 7; positions and residuals of the 10-sample
    window ending at the detection): a sample taken while the surface was moving (pre-onset,
    the residual showing the commands' reversal, not the jam) was the episode's jammed-side
    extreme, δf came out 0.70 / 0.32 deg on the jammed side and the stuck surface's probe
    ratio fell from the design's 2.5 to 1.11 / 1.86. δf now comes from samples at rest (a
    neighbour within the 3 sqrt(2) σ band: a jammed surface does not move), else from the
    surface's newest rest."""
    run = Run()
    for pos, r in window[:-1]:
        run.step(fdo(residual=(r, 0, 0, 0)), li=pos)
    pos, r = window[-1]
    run.step(fdo(LI, 2 * TH, sign, residual=(r, 0, 0, 0)), li=pos)
    delta_f = run.sup.state.surfaces[LI].delta_f_deg
    assert delta_f is not None and abs(delta_f - jam) < 0.05
    assert sign * (jam - delta_f) < 0.05  # not on the jammed side beyond the noise


def test_stall_reference_of_a_jam_the_residual_does_not_show_is_the_position_bound() -> None:
    """A shallow symmetric stall load found by the pair-mean test (campaign_200 case 55,
    ri, upper side jammed at +1.047 deg, detection at 22.80 s): the command went only
    0.05-0.15 deg beyond the jam, so no residual sample passes twice the noise bar; the two
    that pass it are noise (22.60 s) and the departure (22.80 s, the surface at 0.32 deg).
    The probe keeps δf from the residual (0.32: on the free side, which only enlarges the
    probe's step); the stall-load reconfiguration works from the least deep reference that
    the window's jammed-side position bound (1.064) makes safe (0.649), so the active checks, which take the
    still-jammed surface back to its jam, end nothing (with δf they ended it: 0.73 deg past
    δf, more than the end test's 0.5 deg); once released, the surface follows the check
    and the end is declared."""
    pos = [0.6599, 0.6921, 0.9187, 1.0657, 1.0282, 1.0816, 1.064, 1.0342, 0.7758, 0.3216]
    res = [-0.0069, 0.0163, 0.0418, 0.0029, -0.0831, 0.0259, -0.0128, -0.0182, -0.0673, -0.0826]
    run = Run()
    for x, r in zip(pos[:-1], res[:-1], strict=True):
        run.step(fdo(residual=(r, 0, 0, 0)), li=x)
    jam = 1.047
    d = run.step(fdo(LI, 0.046, -1, residual=(res[-1], 0, 0, 0)), li=pos[-1])
    s = run.sup.state.surfaces[LI]
    assert s.delta_f_deg == pytest.approx(pos[-1])  # the probe's δf: the residual's
    band = 3.0 * 2**0.5 * ROBUST.position_noise_std_deg
    assert s.stall_ref_deg is not None  # the least deep safe reference: B - (thr - band)
    assert 0.0 < jam - s.stall_ref_deg <= ROBUST.stall_end_threshold - band + 0.02
    c = s.delta_f_deg - GAMMA  # the probe asks for the free side (below)
    assert d.command_bounds[LI].tolist() == pytest.approx([c, c])
    d = _probe_then_checks_at_the_jam(run, c, jam)
    ended = False
    for _ in range(P + 1):  # released: it follows the check into the former jammed side
        lo, _hi = d.command_bounds[LI]
        d = run.step(fdo(), li=lo)
        ended = ended or any(e.kind is EventKind.STALL_LOAD_ENDED for e in d.events)
    assert ended


@settings(derandomize=True, max_examples=60, deadline=None)
@given(free=st.lists(st.floats(0.0, 8.0), min_size=3 * P, max_size=3 * P), sign=st.sampled_from([1, -1]))
def test_free_side_motion_never_ends_a_stall_load(free: list[float], sign: int) -> None:
    """One-sided end test: any motion on the free side, however large, is no end; the check
    asks into the jammed side every P steps for K steps; command bounds stay in travel."""
    run = Run()
    delta_f = 2.0
    _to_stall(run, delta_f, sign)
    for k, x in enumerate(free):
        d = run.step(fdo(), li=delta_f + sign * x)
        assert d.modes[LI] is Mode.STALL_LOAD
        lo, hi = d.command_bounds[LI]
        if (k + 1) % P < K:  # check: commands >= 1 deg into the jammed side
            assert (
                (hi <= delta_f - ROBUST.stall_check_deg)
                if sign > 0
                else (lo >= delta_f + ROBUST.stall_check_deg)
            )
        else:  # the jammed side is closed at δf
            assert (lo == delta_f) if sign > 0 else (hi == delta_f)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(release=st.integers(0, 3 * P), sign=st.sampled_from([1, -1]))
def test_active_check_ends_a_released_stall_within_one_period(release: int, sign: int) -> None:
    """The surface follows its command once released: the end comes at the next check,
    within P steps; a relapse afterwards is detected and probed again."""
    run = Run()
    delta_f = 2.0
    _to_stall(run, delta_f, sign)
    d = run.log[-1]
    ended_at = None
    for k in range(4 * P):
        lo, hi = d.command_bounds[LI]
        cmd = hi if sign > 0 else lo  # the command as far into the jammed side as allowed
        pos = delta_f if k < release else cmd  # jammed until the release
        d = run.step(fdo(), li=pos)
        if any(e.kind is EventKind.STALL_LOAD_ENDED for e in d.events):
            ended_at = k
            break
    assert ended_at is not None and release <= ended_at <= release + P
    assert d.modes[LI] is Mode.MONITORING
    assert d.command_bounds[LI].tolist() == list(ROBUST.travel_deg[LI])
    # relapse: jams again -> probed again, reported as a relapse
    d = run.step(fdo(LI, 2 * TH, sign, residual=(0.5 * sign, 0, 0, 0)), li=delta_f)
    assert d.modes[LI] is Mode.DIAGNOSIS
    det = next(e for e in d.events if e.kind is EventKind.DETECTED)
    assert "relapse" in det.detail


def test_stuck_on_top_of_a_stall_load_is_probed_again() -> None:
    run = Run()
    _to_stall(run)
    # a flag during the check or right after it is ignored ...
    for _ in range(K + ROBUST.stall_check_clear_steps):
        d = run.step(fdo(LI, 2 * TH, 1), li=2.0)
        assert d.modes[LI] is Mode.STALL_LOAD
    d = run.step(fdo(), li=2.0)
    # ... once the window was cleared after the check, a flag is a new jam
    d = run.step(fdo(LI, 2 * TH, 1, residual=(0.5, 0, 0, 0)), li=2.0)
    assert d.modes[LI] is Mode.DIAGNOSIS
    det = next(e for e in d.events if e.kind is EventKind.DETECTED)
    assert "reason=stuck_on_stall" in det.detail


def test_robust_options_are_validated() -> None:
    from ftmpc.errors import ConfigError

    with pytest.raises(ConfigError):
        SupervisorConfig(stall_check_period_steps=24)  # needs probe_command_bound
    with pytest.raises(ConfigError):
        dataclasses.replace(ROBUST, stall_end_two_sided=True)
    with pytest.raises(ConfigError):
        dataclasses.replace(ROBUST, stall_check_steps=30)
    with pytest.raises(ConfigError):
        dataclasses.replace(ROBUST, gamma_per_surface_deg=(1.0, 1.0, 1.0))
    assert dataclasses.replace(ROBUST, gamma_per_surface_deg=(1, 2, 3, 1.5)).gammas == (1.0, 2.0, 3.0, 1.5)
    assert SURFACES == ("li", "ri", "lo", "ro")


@pytest.mark.parametrize("noise", [0.0, 0.02, 0.04])
def test_supervised_floor_is_the_design_noise_floor_and_never_below_the_fd_floor(noise: float) -> None:
    """Issue 8: the floor of the supervised surfaces' scale-free flags is the noise floor at
    max(noise, 0.02 deg): noiseless it lifts the FD's 0.006 deg to the design 0.060 deg; at
    or above the design noise it equals the FD's floor (so the gate cannot change a noisy run)."""
    from ftmpc.controller import ControllerConfig, _apply_design

    cfg = _apply_design(ControllerConfig(position_noise_std_deg=noise))
    fd_floor = cfg.fault_detection.redundancy_floor_deg
    sup_floor = cfg.supervisor.supervised_floor_deg
    design = _apply_design(ControllerConfig(position_noise_std_deg=max(noise, 0.02)))
    assert sup_floor == design.fault_detection.redundancy_floor_deg
    assert sup_floor >= fd_floor
    if noise >= 0.02:
        assert sup_floor == fd_floor
    else:
        assert fd_floor == pytest.approx(0.006) and sup_floor == pytest.approx(0.0598, abs=5e-4)


@pytest.mark.parametrize(
    "res",
    [
        pytest.param([0, 0, 0, 0, 0.05, 0.3, 0.25, 0.15, 0.1, 0.08], id="lagging-residual-at-rest"),
        pytest.param([0, 0, 0, 0, 0.05, 0.3, 0.1, 0.05, 0.02, 0.0], id="residual-shows-one-sample"),
    ],
)
def test_a_surface_resting_on_the_free_side_keeps_the_end_test_at_its_jam(res: list[float]) -> None:
    """A surface that touched its jam (lower side, at -1.0) for one sample and came to rest
    on the free side (-0.3) while the residual still showed the jam (review of session 7):
    its rest sample is at rest and jam-showing, so the probe's δf may lie on the free side
    (harmless: a larger probe step), but the stall-load reference the end test works from
    stays at the jam (the deeper of the rest rule and the session-6 rule), so a still-jammed
    surface taken back to its jam by the first active check ends nothing."""
    pos = [0.5, 0.3, 0.0, -0.4, -0.8, -1.0, -0.6, -0.3, -0.3, -0.3]
    run = Run()
    for p, r in zip(pos[:-1], res[:-1], strict=True):
        run.step(fdo(residual=(r, 0, 0, 0)), li=p)
    run.step(fdo(LI, 2 * TH, 1, residual=(res[-1], 0, 0, 0)), li=pos[-1])
    s = run.sup.state.surfaces[LI]
    assert s.delta_f_deg is not None and s.stall_ref_deg is not None
    assert s.stall_ref_deg <= -1.0 + 0.05
    assert s.delta_f_deg >= s.stall_ref_deg
