"""The on-line actuator-mismatch identification and the pair-mean test it enables (issue 8,
session 6: ftmpc.mismatch_id, FaultDetectionConfig.mean_check).

Harness: per surface the *plant's* third-order actuator (aircraft.parameters.PLANT_ACTUATORS)
driven by the commands, 0.02-deg white position noise, and the controller's nominal
(10 %-off) observer producing the FD residual exactly as ftmpc.estimation does
(``r = y - pos(x⁻)``, ``x⁺ = x⁻ + L r``), no sensor delay. Commands: a common, turbulence-like
random walk per pair plus doublets, the kind of excitation the closed loop produces.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS, PLANT_ACTUATORS, SURFACES
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.errors import ConfigError
from ftmpc.estimation import ElevatorObserver
from ftmpc.fault_detection import (
    DEFAULT_MEAN_THRESHOLD,
    MEAN_CALIBRATION,
    MEAN_TEST_BUDGET_PER_HOUR,
    FaultDetectionConfig,
    FaultDetector,
    FDInputError,
    FlagReason,
    siegmund_arl,
)
from ftmpc.mismatch_id import MismatchIdConfig, PairMismatchIdentifier

SIGMA = 0.02
TS = CONTROL_PERIOD_S


def _observer_row(surface: str) -> tuple[float, ...]:
    obs = ElevatorObserver.design(surface, MODEL_ACTUATORS[surface], TS, 1.5)
    return (*np.asarray(obs.Phi).ravel().tolist(), *np.asarray(obs.L).ravel().tolist())


def mean_only(**kwargs: object) -> FaultDetector:
    """A detector whose only test is the pair-mean one (RMS thresholds out of reach)."""
    base: dict[str, object] = dict(
        thresholds_deg=(50.0,) * 4,
        redundancy_check=False,
        mean_check=True,
        cusum_observer=(_observer_row("li"), _observer_row("lo")),
    )
    base.update(kwargs)
    return FaultDetector(FaultDetectionConfig(**base))  # type: ignore[arg-type]


class Harness:
    """Plant actuators + nominal observers (module docstring); ``jam[i]`` holds surface i."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.plant = [PLANT_ACTUATORS[s].discrete(TS) for s in SURFACES]
        self.obs = [ElevatorObserver.design(s, MODEL_ACTUATORS[s], TS, 1.5) for s in SURFACES]
        self.xp = [np.zeros(3) for _ in SURFACES]
        self.xo = [np.zeros(3) for _ in SURFACES]
        self.walk = np.zeros(2)
        self.k = 0
        self.jam: list[float | None] = [None] * 4

    def command(self) -> np.ndarray:
        """A common command per pair: random walk (gust response) plus a doublet every 10 s."""
        self.walk += self.rng.normal(0.0, 0.15, 2)
        self.walk *= 0.98
        t = self.k * TS
        doublet = 2.0 * (1.0 if (t % 10.0) < 1.0 else -1.0 if (t % 10.0) < 2.0 else 0.0)
        return np.array([self.walk[0], self.walk[0], self.walk[1], self.walk[1]]) + doublet

    def step(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply ``u`` over one period; return (residual, measured position) [deg]."""
        r = np.empty(4)
        y = np.empty(4)
        for i in range(4):
            Phi, Gam = self.plant[i]
            self.xp[i] = Phi @ self.xp[i] + Gam[:, 0] * u[i]
            j = self.jam[i]
            if j is not None:
                self.xp[i] = np.array([j, 0.0, 0.0])
            y[i] = self.xp[i][0] + self.rng.normal(0.0, SIGMA)
            x_prior = self.obs[i].predict(self.xo[i], float(u[i]))
            self.xo[i], r[i] = self.obs[i].correct(x_prior, float(y[i]))
        self.k += 1
        return r, y


def run(fd: FaultDetector, h: Harness, n: int, u_prev: np.ndarray | None = None) -> tuple[list, np.ndarray]:
    """``n`` steps; the detector gets the command held over the period it sees (as the
    controller passes it). Returns (the outputs, the last command)."""
    outs = []
    u = np.zeros(4) if u_prev is None else u_prev
    for _ in range(n):
        u_next = h.command()
        r, y = h.step(u_next)
        u = u_next
        outs.append(fd.update(r, measured_deg=y, command_deg=u))
    return outs, u


def test_identification_converges_on_a_healthy_run() -> None:
    """From a zero prior, 40 s of healthy flight identify the mismatch: the pair-mean
    innovation over the last 10 s has the sensor noise's std σ/sqrt 2 (within 15 %), far
    below the uncorrected simulation error's, and no flag."""
    fd = mean_only()
    h = Harness(seed=3)
    outs, _ = run(fd, h, 750)
    assert not any(o.flagged.any() for o in outs)
    ident = fd.state.mean_id
    assert ident is not None
    assert ident[0].n_learned > 700 and ident[1].n_learned > 700
    # replay the last 250 steps with frozen taps: innovation vs raw simulation error
    snap = [x.theta.copy() for x in ident]
    rows: list[list[float]] = [[], [], [], []]
    for _ in range(250):
        before = fd.state.mean_filter.copy()
        u = h.command()
        r, y = h.step(u)
        fd.update(r, measured_deg=y, command_deg=u)
        hist = fd.state.mean_u
        assert hist is not None
        dphi = hist[:, :0:-1] - hist[:, -2::-1]
        for q, (a, b) in enumerate(((0, 1), (2, 3))):
            s = 0.5 * (r[a] + before[a][0] + r[b] + before[b][0])
            rows[2 * q].append(s - float(snap[q] @ (0.5 * (dphi[a] + dphi[b]))))
            rows[2 * q + 1].append(s)
    for q in (0, 1):
        corrected, raw = np.std(rows[2 * q]), np.std(rows[2 * q + 1])
        assert corrected == pytest.approx(SIGMA / math.sqrt(2), rel=0.15)
        assert raw > 2.0 * corrected


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fault_free_statistic_stays_below_h(seed: int) -> None:
    """60 s fault-free per seed: the pair-mean statistic's peak stays below 0.8 h (the
    calibration law: median 3.4, max 5.4 on 140 JSBSim pair-runs)."""
    fd = mean_only()
    h = Harness(seed=seed)
    peak = 0.0
    for _ in range(1500):
        u = h.command()
        r, y = h.step(u)
        out = fd.update(r, measured_deg=y, command_deg=u)
        assert not out.flagged.any()
        peak = max(peak, *fd.state.mean[0], *fd.state.mean[1])
    assert peak < 0.8 * DEFAULT_MEAN_THRESHOLD[0]


def test_a_symmetric_jam_is_detected_and_never_learned() -> None:
    """Both outer surfaces jam together while the commands move (the pair difference is
    blind to it): the pair-mean test flags both, reason mean, within 1 s, and the
    identified taps do not move while the statistic is elevated (the freeze); the inner
    pair, healthy, is not flagged."""
    fd = mean_only()
    h = Harness(seed=5)
    _, u = run(fd, h, 625)  # 25 s healthy
    ident = fd.state.mean_id
    assert ident is not None
    theta0 = ident[1].theta.copy()
    h.jam[2] = h.jam[3] = float(h.xp[2][0])
    first = None
    for k in range(100):  # 4 s jammed
        u = h.command()
        r, y = h.step(u)
        out = fd.update(r, measured_deg=y, command_deg=u)
        if first is None and out.flagged.any():
            first = k
            assert out.flagged.tolist() == [False, False, True, True]
            assert out.reasons[2] is FlagReason.MEAN and out.reasons[3] is FlagReason.MEAN
    assert first is not None and first * TS < 1.0
    drift = float(np.abs(ident[1].theta - theta0).max())
    assert drift < 2e-3, drift


def test_threshold_follows_the_budget() -> None:
    """h is the larger of Siegmund's at this test's share of the sequential tests' budget
    (MEAN_TEST_BUDGET_PER_HOUR, tests/test_false_alarm_budget.py) and the calibration
    quantile, and Siegmund's ARL0 at (k = 1, h) is at least the share's."""
    arl0 = 4 * 3600.0 / (MEAN_TEST_BUDGET_PER_HOUR * TS)
    h = DEFAULT_MEAN_THRESHOLD[0]
    assert h >= max(MEAN_CALIBRATION["siegmund_h"], MEAN_CALIBRATION["budget_quantile"])
    assert siegmund_arl(-1.0, h) >= arl0


def test_bad_settings_and_inputs_are_refused() -> None:
    with pytest.raises(ConfigError, match="mean_threshold"):
        FaultDetectionConfig(mean_threshold=(8.0,))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="mean_threshold"):
        FaultDetectionConfig(mean_threshold=(8.0, -1.0))
    with pytest.raises(ConfigError, match="mean_drift"):
        FaultDetectionConfig(mean_drift=-0.1)
    with pytest.raises(ConfigError, match="mean_freeze_sigma"):
        FaultDetectionConfig(mean_freeze_sigma=0.0)
    with pytest.raises(ConfigError, match="n_taps"):
        MismatchIdConfig(n_taps=0)
    with pytest.raises(ConfigError, match="forgetting_s"):
        MismatchIdConfig(forgetting_s=0.01)
    with pytest.raises(ConfigError, match="prior_std"):
        MismatchIdConfig(prior_std=math.nan)
    with pytest.raises(ConfigError, match="ts_s"):
        FaultDetectionConfig(mismatch_id=MismatchIdConfig(ts_s=0.02))
    with pytest.raises(ConfigError, match="cusum_observer"):  # at construction, not at the first step
        FaultDetector(FaultDetectionConfig(mean_check=True))
    with pytest.raises(FDInputError, match="command_deg"):
        mean_only().update(np.zeros(4))
    with pytest.raises(FDInputError, match="finite"):
        mean_only().update(np.zeros(4), command_deg=np.array([0.0, math.inf, 0.0, 0.0]))


def test_identifier_copy_is_independent() -> None:
    a = PairMismatchIdentifier()
    b = a.copy()
    b.learn(np.ones(10), 0.1, 0.05)
    assert not a.theta.any() and b.theta.any() and a.n_learned == 0


@pytest.mark.parametrize("seed", [5, 6])
def test_a_single_surface_jam_flags_only_that_surface(seed: int) -> None:
    """Only lo jams: the pair mean sees half of it; the alarm is attributed to lo alone
    (the two surfaces' innovations differ significantly), never to its healthy partner
    (validation cases 17 and 439 of session 6 under the earlier midpoint rule)."""
    fd = mean_only()
    h = Harness(seed=seed)
    run(fd, h, 625)
    h.jam[2] = float(h.xp[2][0])
    flagged_any = False
    for _ in range(100):
        u = h.command()
        r, y = h.step(u)
        out = fd.update(r, measured_deg=y, command_deg=u)
        assert not out.flagged[3]
        flagged_any = flagged_any or bool(out.flagged[2])
    assert flagged_any


def test_the_controller_without_design_refuses_the_mean_test_at_construction(linear_model) -> None:  # type: ignore[no-untyped-def]
    """``designed=False`` leaves ``cusum_observer`` unset, which the mean test needs: a
    clear error when the controller is built, not at its first step."""
    with pytest.raises(ConfigError, match="mean_check"):
        FaultTolerantController(linear_model, ControllerConfig(designed=False))
    fd = dataclasses.replace(ControllerConfig().fault_detection, mean_check=False)
    FaultTolerantController(linear_model, ControllerConfig(designed=False, fault_detection=fd))


class _ScalarReference:
    """The identifier's update written out in Python floats, one operation per entry (the
    session-6 implementation): the bits the numpy one must reproduce."""

    def __init__(self, cfg: MismatchIdConfig) -> None:
        m, p0 = cfg.n_taps, cfg.prior_std**2
        self.theta = [0.0] * m
        self.P = [[p0 if i == j else 0.0 for j in range(m)] for i in range(m)]
        self.trace0 = float(m) * p0
        self.il = 1.0 / cfg.forgetting_factor

    def p_phi(self, phi: list[float]) -> list[float]:
        out = []
        for row in self.P:
            acc = 0.0
            for p, f in zip(row, phi, strict=True):
                acc += p * f
            out.append(acc)
        return out

    def dot_theta(self, phi: list[float]) -> float:
        acc = 0.0
        for t, f in zip(self.theta, phi, strict=True):
            acc += t * f
        return acc

    def learn_with(self, Pphi: list[float], v: float, var: float) -> None:
        K = [x / var for x in Pphi]
        self.theta = [t + k * v for t, k in zip(self.theta, K, strict=True)]
        m, P = len(K), self.P
        new = [[(P[i][j] - K[i] * Pphi[j]) * self.il for j in range(m)] for i in range(m)]
        tr = 0.0
        for i in range(m):
            tr += new[i][i]
        scale = self.trace0 / tr if tr > self.trace0 else 1.0
        for i in range(m):
            new[i][i] *= scale
            for j in range(i + 1, m):
                new[i][j] = new[j][i] = 0.5 * (new[i][j] + new[j][i]) * scale
        self.P = new


def _bits(x: object) -> bytes:
    return np.asarray(x, dtype=float).tobytes()  # signed zeros and NaN payloads included


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identifier_update_is_the_scalar_reference_bit_for_bit(seed: int) -> None:
    """The identifier's numpy update (issue 10) gives the bits of the scalar reference: P φ,
    θᵀφ, θ and P after every step, over regressors with signed zeros, quiet phases that
    wind the trace up to its cap, and skipped updates; P stays exactly symmetric and
    positive definite."""
    cfg = MismatchIdConfig()
    rng = np.random.default_rng(seed)
    ident, ref = PairMismatchIdentifier(cfg), _ScalarReference(cfg)
    capped = 0
    for k in range(1500):
        if k < 200 or (k // 100) % 3 == 2:  # quiet: no excitation, forgetting winds P up
            phi = [0.0 if rng.random() < 0.5 else -0.0 for _ in range(cfg.n_taps)]
        else:
            phi = (rng.normal(0.0, 0.3, cfg.n_taps) * (rng.random(cfg.n_taps) < 0.8)).tolist()
            phi = [-0.0 if f == 0.0 and rng.random() < 0.5 else f for f in phi]
        Pphi, Pphi_ref = ident.p_phi(phi), ref.p_phi(phi)
        assert _bits(Pphi) == _bits(Pphi_ref)
        assert _bits(ident.dot_theta(phi)) == _bits(ref.dot_theta(phi))
        quad = 0.0
        for f, x in zip(phi, Pphi, strict=True):
            quad += f * x
        var = (0.02 / math.sqrt(2.0)) ** 2 + quad
        v = float(rng.normal(0.0, 0.02)) + ref.dot_theta(phi) + 0.01 * phi[0]
        if rng.random() < 0.9:
            ident.learn_with(Pphi, v, var)
            ref.learn_with(Pphi_ref, v, var)
        assert _bits(ident.theta) == _bits(ref.theta)
        assert _bits(ident.P) == _bits(ref.P)
        capped += float(np.trace(ident.P)) >= 0.999999 * ref.trace0
    P = ident.P
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0.0
    assert capped > 50  # the cap was exercised


class Scripted:
    """Feeds a detector residuals whose whitened simulation error ``s_i`` is scripted:
    ``e = s - C ε``, then ``ε <- Φ (ε + L e)`` (the inverse of the detector's filter), all
    commands 0, so ``φ = 0``, ``θᵀφ = 0`` and each surface's normalized innovation is
    ``x_i = s_i / σ``."""

    def __init__(self, fd: FaultDetector) -> None:
        self.fd = fd
        obs = fd.config.cusum_observer
        assert obs is not None
        self.obs = [obs[0], obs[0], obs[1], obs[1]]
        self.eps = np.zeros((4, 3))

    def step(self, x: list[float], saturated: list[bool] | None = None) -> np.ndarray:
        e = np.empty(4)
        for i in range(4):
            o, ep = self.obs[i], self.eps[i]
            e[i] = SIGMA * x[i] - ep[0]
            v = ep + np.array(o[9:12]) * e[i]
            self.eps[i] = np.array(o[:9]).reshape(3, 3) @ v
        if saturated is None:
            return self.fd.update(e, command_deg=np.zeros(4)).flagged
        return self.fd.update(e, command_deg=np.zeros(4), saturated=np.array(saturated)).flagged


# ro's stall load at 22 s of tests/test_noisy_scenarios.py (seed 3): x_lo, x_ro [σ] from
# 21.60 s to the pair-mean alarm at 22.24 s (replayed from that run, on session 6's code)
_LO = [-0.981, 2.684, 0.499, -0.678, 1.398, 0.872, 0.061, 0.372, 1.702, 2.061, 2.514, 0.256]
_LO += [0.784, 0.991, 0.558, 0.744, -0.827]
_RO = [0.087, -2.05, 1.034, -1.313, 0.382, 1.451, 2.72, 0.267, 0.589, -1.314, -1.026, 0.107]
_RO += [-0.448, 3.384, 4.188, 5.801, 5.42]


def test_attribution_does_not_flag_the_partner_for_its_noise_before_the_onset() -> None:
    """The healthy lo's noise ran positive (up to 2.5 σ) for 0.3 s before ro jammed; the
    pair statistic's excursion began there, and the session-6 rule (the two surfaces'
    difference summed over that excursion, |D| 14 < 3 x 2 sqrt 13) flagged both. Over
    the leading surface's own excursion (ro's, 4 samples) lo's sum is 1.5 < 3.5 sqrt 4 and
    ro leads by 17 > 3 sqrt 8: ro alone, at the same step."""
    fd = mean_only()
    sc = Scripted(fd)
    for _ in range(2 * fd.config.n_eval):
        assert not sc.step([0.0] * 4).any()
    flags = [sc.step([0.0, 0.0, a, b]).tolist() for a, b in zip(_LO, _RO, strict=True)]
    assert not any(any(f) for f in flags[:-1])
    assert flags[-1] == [False, False, False, True]


@pytest.mark.parametrize("seed", range(4))
def test_a_symmetric_jam_flags_both_surfaces_at_once(seed: int) -> None:
    """Both surfaces of a pair carry the same small offset (1 σ of one surface per sample,
    half the pair test's design offset in the pair mean's units... the smallest the test
    catches within ~1 s): the alarm flags both at once (the partner test, P >= 3.5 sqrt n,
    passes as soon as the pair statistic does: each surface holds half of it)."""
    rng = np.random.default_rng(100 + seed)
    fd = mean_only()
    sc = Scripted(fd)
    for _ in range(2 * fd.config.n_eval):
        sc.step(rng.normal(0.0, 1.0, 4).tolist())
    for _ in range(100):
        x = rng.normal(0.0, 1.0, 4)
        x[2:] += 1.0
        f = sc.step(x.tolist())
        if f.any():
            assert f.tolist() == [False, False, True, True]
            return
    raise AssertionError("never flagged")


def test_single_surface_jams_never_flag_the_partner_over_seeds() -> None:
    """200 scripted single-surface jams (offset 2-4 σ on lo: from the pair test's design
    offset, 2 σ_w in the pair mean = 2 sqrt 2 σ on one surface, down to 1.4 x its drift;
    onset after 2-6 s of white noise): the healthy ro is never flagged, lo always is
    (on the design seeds 0-199 session 6's rule flagged ro in 8; this test runs the
    held-out seeds 1000-1199)."""
    wrong = 0
    for seed in range(1000, 1200):  # (the design runs of MEAN_ATTRIBUTION_PARTNER_SIGMA: 0-599)
        rng = np.random.default_rng(seed)
        fd = mean_only()
        sc = Scripted(fd)
        onset = int(rng.integers(50, 150))
        mu = float(rng.uniform(2.0, 4.0))
        hit = False
        for k in range(onset + 100):
            x = rng.normal(0.0, 1.0, 4)
            if k >= onset:
                x[2] += mu
            f = sc.step(x.tolist())
            wrong += int(f[3])
            if f[2]:
                hit = True
                break
        assert hit, seed
    assert wrong == 0


def test_the_estimators_saturation_rule_holds_the_pair_for_n_taps_plus_one_steps() -> None:
    """A bias of 2 σ on both outer surfaces (what the stop at -30 deg produced in envelope
    cases 108 and 219) is flagged within 10 steps; reported as saturated (the estimator's
    rule fired) it is held: no flag, statistics at 0, z NaN; it stays held for the
    n_taps = 10 steps after the last saturated step (n_taps + 1 held steps from a single
    reset), then the test resumes."""
    fd = mean_only()
    sc = Scripted(fd)
    for _ in range(2 * fd.config.n_eval):
        sc.step([0.0] * 4)
    biased = [0.0, 0.0, 2.0, 2.0]
    for _ in range(200):
        assert not sc.step(biased, [False, False, True, False]).any()
        assert fd.state.mean[1] == [0.0, 0.0] and math.isnan(fd.state.mean_z[1])
        assert not math.isnan(fd.state.mean_z[0])  # the inner pair is not held
    m1 = fd.config.mismatch_id.n_taps + 1
    for _ in range(m1 - 1):
        assert not sc.step([0.0] * 4, [False] * 4).any()
        assert math.isnan(fd.state.mean_z[1])
    sc.step([0.0] * 4, [False] * 4)
    assert not math.isnan(fd.state.mean_z[1])
    fresh = mean_only()
    sf = Scripted(fresh)
    for _ in range(2 * fd.config.n_eval):
        sf.step([0.0] * 4)
    assert any(sf.step(biased).any() for _ in range(10))
    with pytest.raises(FDInputError, match="saturated"):
        fresh.update(np.zeros(4), command_deg=np.zeros(4), saturated=np.zeros(4))


def test_the_hold_counts_down_without_a_mask_and_a_bad_mask_is_refused_with_the_test_off() -> None:
    """A caller that passes ``saturated`` once and then leaves it out (the documented
    default: no surface reset) gets the test back after n_taps + 1 steps (the hold once
    counted down only when a mask was given: the pair stayed held for good); a mask that is
    not a bool mask is refused whether or not the pair-mean test runs."""
    fd = mean_only()
    sc = Scripted(fd)
    for _ in range(2 * fd.config.n_eval):
        sc.step([0.0] * 4)
    sc.step([0.0] * 4, [False, False, True, False])
    assert fd.state.mean_hold[2] == fd.config.mismatch_id.n_taps + 1
    for _ in range(fd.config.mismatch_id.n_taps):
        sc.step([0.0] * 4)
        assert math.isnan(fd.state.mean_z[1])
    sc.step([0.0] * 4)
    assert fd.state.mean_hold == [0, 0, 0, 0]
    assert not math.isnan(fd.state.mean_z[1])
    off = FaultDetector(dataclasses.replace(fd.config, mean_check=False))
    with pytest.raises(FDInputError, match="saturated"):
        off.update(np.zeros(4), measured_deg=np.zeros(4), saturated=np.array([1.0, 2.0, 0.0, 0.0]))


def test_controller_records_the_mean_state_and_passes_the_saturation(linear_model) -> None:
    """The controller in closed loop with the linear plant (a 0.1-g step of the reference,
    2.4 s): after every step the telemetry ``mean_up_*`` / ``mean_dn_*`` / ``mean_z_*`` is
    the detector's pair-mean state (``ftmpc.scoring.mean_peaks`` reads it), and a surface
    measured at its stop reaches the detector as ``saturated=`` (``FDState.mean_hold`` of
    that surface set to n_taps + 1, the others 0)."""
    from aircraft.linear_plant import LinearPlant
    from aircraft.plant import PlantConfig

    plant = LinearPlant(PlantConfig(duration_s=3.0), linear_model.continuous, linear_model.operating_point)
    ctrl = FaultTolerantController(linear_model)
    meas = plant.output().measurement
    nz0 = linear_model.operating_point.nz_g
    rec = ("mean_up_inner", "mean_dn_inner", "mean_z_inner", "mean_up_outer", "mean_dn_outer", "mean_z_outer")
    moved = 0
    for k in range(60):
        out = ctrl.step(meas, nz0 + (0.1 if k >= 5 else 0.0))
        assert not out.events
        st = ctrl.detector.state
        (mi, mo), mz = st.mean, st.mean_z
        for name, want in zip(rec, (mi[0], mi[1], mz[0], mo[0], mo[1], mz[1]), strict=True):
            got = out.telemetry[name]
            assert got == want or (math.isnan(got) and math.isnan(want)), (k, name)
        moved += mi[0] + mi[1] + mo[0] + mo[1] > 0.0
        meas = plant.step(out.command_deg).measurement
    assert moved  # the statistics left zero: the comparison above is not of zeros only
    assert list(ctrl.detector.state.mean_hold) == [0, 0, 0, 0]
    delta = meas.delta.copy()
    delta[2] = MODEL_ACTUATORS[SURFACES[2]].min_deg  # lo measured at its lower stop
    ctrl.step(dataclasses.replace(meas, delta=delta), nz0)
    n_taps = ctrl.config.fault_detection.mismatch_id.n_taps
    assert list(ctrl.detector.state.mean_hold) == [0, 0, n_taps + 1, 0]
