"""FD-MPC supervisor (paper, Section 4, Fig. 3): transitions, bound arithmetic, baselines,
invariants under random inputs, configuration."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from aircraft.parameters import SURFACES
from ftmpc.config import from_mapping, to_mapping
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import FaultDetectionConfig, FaultDetector, FDOutput, FlagReason
from ftmpc.supervisor import (
    DEFAULT_TRAVEL_DEG,
    PAPER_GAMMA_DEG,
    EventKind,
    Mode,
    SupervisionMode,
    Supervisor,
    SupervisorConfig,
    SupervisorDecision,
    SupervisorEvent,
    SupervisorInputError,
    check_timing,
    initial_state,
    supervise,
)

LI, RI, LO, RO = range(4)
TS = 0.04
TH = 0.1  # threshold used by the hand-made FD outputs [deg RMS]
LO0, HI0 = DEFAULT_TRAVEL_DEG[0]
GAMMA = PAPER_GAMMA_DEG
ALPHA = 3 * PAPER_GAMMA_DEG


def fd(
    flagged: Sequence[bool] = (False,) * 4,
    J: Sequence[float] | None = None,
    sign: Sequence[int] = (1, 1, 1, 1),
    thresholds: Sequence[float] = (TH,) * 4,
) -> FDOutput:
    """A hand-made FD output (the supervisor only reads it)."""
    flags = np.array(flagged, dtype=bool)
    if J is None:
        J = [2 * TH if f else 0.0 for f in flags]
    return FDOutput(
        residual_rms=np.array(J, dtype=float),
        thresholds_deg=np.array(thresholds, dtype=float),
        flagged=flags,
        reasons=tuple(FlagReason.THRESHOLD if f else None for f in flags),  # type: ignore[arg-type]
        residual_sign=np.array(sign, dtype=int),
        residual_deg=np.zeros(4),
    )


def only(i: int, value: object, other: object) -> list:
    return [value if k == i else other for k in range(4)]


class Driver:
    """Steps a Supervisor at Ts, recording every decision."""

    def __init__(self, config: SupervisorConfig | None = None) -> None:
        self.sup = Supervisor(config)
        self.k = 0
        self.decisions: list[SupervisorDecision] = []

    @property
    def t(self) -> float:
        return round(self.k * TS, 10)

    def step(self, fdo: FDOutput | None = None, measured: Sequence[float] = (0.0,) * 4):
        self.k += 1
        d = self.sup.step(self.t, fd() if fdo is None else fdo, np.array(measured, dtype=float))
        self.decisions.append(d)
        return d

    def run(self, n: int, fdo: FDOutput | None = None, measured: Sequence[float] = (0.0,) * 4):
        return [self.step(fdo, measured) for _ in range(n)]

    def events(self) -> list[tuple[float, str, str]]:
        return [(e.t, e.surface, str(e.kind)) for d in self.decisions for e in d.events]


def detect(drv: Driver, i: int, delta_f: float, sign: int) -> SupervisorDecision:
    return drv.step(fd(flagged=only(i, True, False), sign=only(i, sign, 1)), measured=only(i, delta_f, 0.0))


def original(i: int) -> tuple[float, float]:
    return DEFAULT_TRAVEL_DEG[i]


# ---------------------------------------------------------------- detection (4.1, 4.2)


def test_initial_state_is_monitoring_with_original_bounds() -> None:
    sup = Supervisor()
    assert sup.modes == (Mode.MONITORING,) * 4
    np.testing.assert_array_equal(sup.reference_bounds, np.array(DEFAULT_TRAVEL_DEG))
    drv = Driver()
    d = drv.step()
    assert d.events == () and not d.under_supervision.any()
    np.testing.assert_array_equal(d.reference_bounds, np.array(DEFAULT_TRAVEL_DEG))


def test_detection_positive_residual_raises_lower_bound_by_gamma() -> None:
    """e > 0: the surface did not get as low as commanded; the lower side is jammed, the
    probe asks it to stay at least γ above δf (on its free side)."""
    drv = Driver()
    drv.run(3)
    d = detect(drv, LI, delta_f=-5.0, sign=+1)
    assert d.modes[LI] is Mode.DIAGNOSIS and d.modes[1:] == (Mode.MONITORING,) * 3
    assert d.reference_bounds[LI].tolist() == pytest.approx([-5.0 + GAMMA, HI0])
    np.testing.assert_array_equal(d.reference_bounds[1:], np.array(DEFAULT_TRAVEL_DEG[1:]))
    assert d.events == (SupervisorEvent(t=drv.t, surface="li", kind=EventKind.DETECTED),)
    assert d.clear_fd_window.tolist() == [True, False, False, False]
    assert d.reset_disturbance.tolist() == [True, False, False, False]
    assert d.under_supervision.tolist() == [True, False, False, False]
    s = drv.sup.state.surfaces[LI]
    assert (s.delta_f_deg, s.jam_sign, s.t_detected) == (-5.0, 1, drv.t)


def test_detection_negative_residual_lowers_upper_bound_by_gamma() -> None:
    drv = Driver()
    d = detect(drv, RO, delta_f=4.0, sign=-1)
    assert d.modes[RO] is Mode.DIAGNOSIS
    assert d.reference_bounds[RO].tolist() == pytest.approx([LO0, 4.0 - GAMMA])


def test_detection_near_travel_limit_is_clipped() -> None:
    drv = Driver()
    d = detect(drv, LI, delta_f=HI0 - 0.1, sign=+1)  # δf + γ beyond the upper travel
    assert d.reference_bounds[LI].tolist() == [HI0, HI0]
    d = detect(drv, LO, delta_f=LO0 - 2.0, sign=-1)  # measurement outside the travel
    assert d.reference_bounds[LO].tolist() == [LO0, LO0]
    assert drv.sup.state.surfaces[LO].delta_f_deg == LO0


def test_zero_sign_is_treated_as_positive() -> None:
    drv = Driver()
    d = detect(drv, LI, delta_f=-5.0, sign=0)
    assert d.reference_bounds[LI].tolist() == pytest.approx([-5.0 + GAMMA, HI0])


# ---------------------------------------------------------------- diagnosis (4.3-4.5)


@pytest.mark.parametrize(("sign", "delta_f"), [(+1, -5.0), (-1, 3.0)])
def test_probe_lasts_tau_then_stuck(sign: int, delta_f: float) -> None:
    drv = Driver()
    detect(drv, LI, delta_f, sign)
    t_f = drv.t
    probe = drv.sup.reference_bounds[LI].copy()
    still_high = fd(J=only(LI, 2 * TH, 0.0))
    for d in drv.run(19, still_high):
        assert d.modes[LI] is Mode.DIAGNOSIS and d.events == ()
        np.testing.assert_array_equal(d.reference_bounds[LI], probe)
    d = drv.step(still_high)
    assert d.modes[LI] is Mode.STUCK
    assert [e.kind for e in d.events] == [EventKind.DIAGNOSED_STUCK]
    assert d.events[0].t == pytest.approx(t_f + 20 * TS)  # t_f + τ
    assert d.reference_bounds[LI].tolist() == [delta_f, delta_f]
    assert d.reset_disturbance[LI] and not d.clear_fd_window[LI]
    # Terminal: flags and positions no longer matter.
    for d in drv.run(30, fd(flagged=[True] * 4, J=[1.0] * 4), measured=[10.0] * 4):
        assert d.modes[LI] is Mode.STUCK
        assert d.reference_bounds[LI].tolist() == [delta_f, delta_f]
    assert drv.sup.modes[LI] is Mode.STUCK


def test_diagnosis_at_threshold_is_stuck() -> None:
    """Section 4.3: J(t_f + τ) >= J^th means stuck."""
    drv = Driver()
    detect(drv, LI, -5.0, +1)
    drv.run(19)
    assert drv.step(fd(J=only(LI, TH, 0.0))).modes[LI] is Mode.STUCK


@pytest.mark.parametrize(
    ("sign", "delta_f", "expected"),
    [(+1, -5.0, (-5.0 - ALPHA, HI0)), (-1, 3.0, (LO0, 3.0 + ALPHA))],
)
def test_probe_then_stall_load_bound_alpha_beyond_jam(
    sign: int, delta_f: float, expected: tuple[float, float]
) -> None:
    drv = Driver()
    detect(drv, LI, delta_f, sign)
    drv.run(19)
    d = drv.step(fd(J=only(LI, 0.5 * TH, 0.0)))
    assert d.modes[LI] is Mode.STALL_LOAD
    assert [e.kind for e in d.events] == [EventKind.DIAGNOSED_STALL_LOAD]
    assert d.reference_bounds[LI].tolist() == pytest.approx(list(expected))
    assert d.under_supervision[LI]


def test_stall_bound_clipped_to_travel() -> None:
    drv = Driver()
    detect(drv, LI, LO0 + 0.5, +1)
    drv.run(20, measured=only(LI, LO0 + 0.5, 0.0))
    assert drv.sup.modes[LI] is Mode.STALL_LOAD
    assert drv.sup.reference_bounds[LI].tolist() == [LO0, HI0]


# ---------------------------------------------------------------- stall-load end (4.6, 4.7)


def to_stall(drv: Driver, i: int, delta_f: float, sign: int) -> None:
    detect(drv, i, delta_f, sign)
    drv.run(20, measured=only(i, delta_f, 0.0))
    assert drv.sup.modes[i] is Mode.STALL_LOAD


@pytest.mark.parametrize("sign", [+1, -1])
def test_stall_load_end_restores_bounds_and_rearms(sign: int) -> None:
    drv = Driver()
    to_stall(drv, LI, -5.0, sign)
    # Within α of δf (either side): still a stall load.
    for dev in (0.0, ALPHA, -ALPHA, 0.5 * ALPHA):
        d = drv.step(measured=only(LI, -5.0 + dev, 0.0))
        assert d.modes[LI] is Mode.STALL_LOAD and d.events == ()
    d = drv.step(measured=only(LI, -5.0 - sign * (ALPHA + 0.01), 0.0))
    assert d.modes[LI] is Mode.MONITORING
    assert [e.kind for e in d.events] == [EventKind.STALL_LOAD_ENDED, EventKind.BOUNDS_RESTORED]
    assert d.reference_bounds[LI].tolist() == list(original(LI))
    assert d.clear_fd_window[LI] and d.reset_disturbance[LI] and not d.under_supervision[LI]
    # Re-armed: a new flag starts a new probe.
    d = detect(drv, LI, -8.0, +1)
    assert d.modes[LI] is Mode.DIAGNOSIS and [e.kind for e in d.events] == [EventKind.DETECTED]


def test_flags_ignored_while_stall_load_active() -> None:
    drv = Driver()
    to_stall(drv, LI, -5.0, +1)
    d = drv.step(fd(flagged=only(LI, True, False)), measured=only(LI, -5.0, 0.0))
    assert d.modes[LI] is Mode.STALL_LOAD and d.events == ()


def test_one_sided_end_test_ignores_the_free_side() -> None:
    cfg = SupervisorConfig(stall_end_two_sided=False)
    drv = Driver(cfg)
    to_stall(drv, LI, -5.0, +1)  # lower side jammed: free side is above δf
    assert drv.step(measured=only(LI, -5.0 + 3 * ALPHA, 0.0)).modes[LI] is Mode.STALL_LOAD
    assert drv.step(measured=only(LI, -5.0 - 1.01 * ALPHA, 0.0)).modes[LI] is Mode.MONITORING
    drv = Driver(cfg)
    to_stall(drv, LI, 2.0, -1)  # upper side jammed
    assert drv.step(measured=only(LI, 2.0 - 3 * ALPHA, 0.0)).modes[LI] is Mode.STALL_LOAD
    assert drv.step(measured=only(LI, 2.0 + 1.01 * ALPHA, 0.0)).modes[LI] is Mode.MONITORING


def test_stall_end_threshold_below_alpha() -> None:
    drv = Driver(SupervisorConfig(stall_end_threshold_deg=0.8 * ALPHA))
    to_stall(drv, LI, -5.0, +1)
    assert drv.sup.reference_bounds[LI][0] == pytest.approx(-5.0 - ALPHA)  # bound still α
    assert drv.step(measured=only(LI, -5.0 - 0.85 * ALPHA, 0.0)).modes[LI] is Mode.MONITORING


def test_rearm_holdoff() -> None:
    drv = Driver(SupervisorConfig(rearm_holdoff_steps=3))
    to_stall(drv, LI, -5.0, +1)
    drv.step(measured=only(LI, -5.0 - 2 * ALPHA, 0.0))
    flag = fd(flagged=only(LI, True, False))
    masks = []
    for _ in range(3):
        d = drv.step(flag)
        assert d.modes[LI] is Mode.MONITORING and d.events == ()
        assert d.reference_bounds[LI].tolist() == list(original(LI))
        masks.append(bool(d.under_supervision[LI]))
    assert masks == [True, True, False]  # the mask says: "not armed at the next step"
    d = drv.step(flag)
    assert d.modes[LI] is Mode.DIAGNOSIS and [e.kind for e in d.events] == [EventKind.DETECTED]


# ---------------------------------------------------------------- several surfaces (Remark 9)


def test_surfaces_are_handled_independently() -> None:
    drv = Driver()
    # Both inner surfaces at once (the paper's symmetric fault), opposite signs for the test.
    d = drv.step(fd(flagged=[True, True, False, False], sign=[1, -1, 1, 1]), measured=[-4.0, -3.0, 0, 0])
    assert [e.surface for e in d.events] == ["li", "ri"]
    assert d.reference_bounds[LI].tolist() == pytest.approx([-4.0 + GAMMA, HI0])
    assert d.reference_bounds[RI].tolist() == pytest.approx([LO0, -3.0 - GAMMA])
    drv.run(5)
    d = detect(drv, LO, 1.0, +1)  # lo jams 6 steps later
    drv.run(13)
    # li stuck, ri stall load at t_f + τ; lo still probing.
    d = drv.step(fd(J=[2 * TH, 0.0, 2 * TH, 0.0]), measured=[-4.0, -3.0, 1.0, 0.0])
    assert d.modes == (Mode.STUCK, Mode.STALL_LOAD, Mode.DIAGNOSIS, Mode.MONITORING)
    assert d.reference_bounds[LI].tolist() == [-4.0, -4.0]
    assert d.reference_bounds[RI].tolist() == pytest.approx([LO0, -3.0 + ALPHA])
    assert d.under_supervision.tolist() == [True, True, True, False]
    drv.run(5, fd(J=[2 * TH, 0.0, 0.0, 0.0]), measured=[-4.0, -3.0, 1.0, 0.0])
    d = drv.step(fd(J=[2 * TH, 0.0, 0.0, 0.0]), measured=[-4.0, -3.0, 1.0, 0.0])
    assert d.modes == (Mode.STUCK, Mode.STALL_LOAD, Mode.STALL_LOAD, Mode.MONITORING)
    kinds = {(s, k) for _, s, k in drv.events()}
    assert ("ro", "detected") not in kinds


# ---------------------------------------------------------------- baselines


def test_no_reconfiguration_records_detections_only() -> None:
    drv = Driver(SupervisorConfig(mode="no-reconfiguration"))  # type: ignore[arg-type]
    assert drv.sup.config.mode is SupervisionMode.NO_RECONFIGURATION
    flag = fd(flagged=only(LI, True, False))
    for d in drv.run(30, flag, measured=[-5.0, 0, 0, 0]) + drv.run(5) + drv.run(3, flag):
        np.testing.assert_array_equal(d.reference_bounds, np.array(DEFAULT_TRAVEL_DEG))
        assert d.modes == (Mode.MONITORING,) * 4 and not d.under_supervision.any()
        assert not d.clear_fd_window.any() and not d.reset_disturbance.any()
    # One detection per rising edge of the flag.
    assert [(s, k) for _, s, k in drv.events()] == [("li", "detected"), ("li", "detected")]


def test_passive_assumes_stuck_at_detection() -> None:
    drv = Driver(SupervisorConfig(mode=SupervisionMode.PASSIVE))
    d = detect(drv, RI, -6.0, -1)
    assert d.modes[RI] is Mode.STUCK
    assert [e.kind for e in d.events] == [EventKind.DETECTED, EventKind.DIAGNOSED_STUCK]
    assert d.reference_bounds[RI].tolist() == [-6.0, -6.0]
    for d in drv.run(40, measured=[0.0, 5.0, 0.0, 0.0]):
        assert d.modes[RI] is Mode.STUCK and d.reference_bounds[RI].tolist() == [-6.0, -6.0]


# ---------------------------------------------------------------- wired to the FD module


def run_probe(stuck: bool) -> tuple[Mode, list[str]]:
    """Toy loop: the residual of li is 0.5 deg after a jam at step 10; under the probe, a
    stuck surface keeps a residual of ~γ, a stall-loaded one follows within 3 steps."""
    fd_cfg = FaultDetectionConfig(thresholds_deg=(0.2,) * 4)
    det, sup = FaultDetector(fd_cfg), Supervisor(fd_config=fd_cfg)
    supervised = np.zeros(4, dtype=bool)
    probe_steps = 0
    for k in range(1, 60):
        e = np.full(4, 0.01)
        if sup.modes[LI] is Mode.DIAGNOSIS:
            probe_steps += 1
            e[LI] = GAMMA if stuck or probe_steps <= 3 else 0.01
        elif k >= 10 and sup.modes[LI] is Mode.MONITORING:
            e[LI] = 0.5
        out = det.update(e, supervised=supervised)
        d = sup.step(k * TS, out, np.array([-5.0, 0.0, 0.0, 0.0]))
        supervised = d.under_supervision
        for i in np.flatnonzero(d.clear_fd_window):
            det.clear(int(i))
        if d.modes[LI] in (Mode.STUCK, Mode.STALL_LOAD):
            break
    return d.modes[LI], [str(e.kind) for e in d.events]


def test_wired_with_fault_detector_discriminates_stuck_and_stall() -> None:
    assert run_probe(stuck=True) == (Mode.STUCK, ["diagnosed_stuck"])
    assert run_probe(stuck=False) == (Mode.STALL_LOAD, ["diagnosed_stall_load"])


# ---------------------------------------------------------------- inputs


def test_bad_inputs_are_rejected() -> None:
    sup = Supervisor()
    sup.step(0.04, fd(), np.zeros(4))
    with pytest.raises(SupervisorInputError, match="increase"):
        sup.step(0.04, fd(), np.zeros(4))
    with pytest.raises(SupervisorInputError, match="measured"):
        sup.step(0.08, fd(), np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(SupervisorInputError, match="shape"):
        sup.step(0.08, fd(), np.zeros(3))
    with pytest.raises(SupervisorInputError, match="FDOutput"):
        sup.step(0.08, {"flagged": [True] * 4}, np.zeros(4))  # type: ignore[arg-type]
    with pytest.raises(SupervisorInputError, match="finite"):
        sup.step(float("nan"), fd(), np.zeros(4))
    d = sup.step(0.08, fd(), np.zeros(4))  # the rejected calls left the state alone
    with pytest.raises(ValueError):
        d.reference_bounds[0, 0] = 0.0
    sup.reset()
    assert sup.state == initial_state(sup.config)


def test_pure_function_does_not_mutate_state() -> None:
    cfg = SupervisorConfig()
    s0 = initial_state(cfg)
    s1, _ = supervise(cfg, s0, 0.04, fd(flagged=[True, False, False, False]), np.zeros(4))
    assert s0 == initial_state(cfg) and s1.surfaces[LI].mode is Mode.DIAGNOSIS
    s1b, _ = supervise(cfg, s0, 0.04, fd(flagged=[True, False, False, False]), np.zeros(4))
    assert s1b == s1  # deterministic


# ---------------------------------------------------------------- configuration


def test_defaults_follow_the_paper() -> None:
    cfg = SupervisorConfig()
    assert cfg.mode is SupervisionMode.ACTIVE
    assert cfg.gamma_deg == pytest.approx(0.47)
    assert cfg.alpha == pytest.approx(3 * 0.47) and cfg.alpha_deg is None
    assert cfg.stall_end_threshold == cfg.alpha
    assert cfg.n_probe_steps == 20 and cfg.tau_s == pytest.approx(0.8)
    # α follows γ when left at None (no stale value after replace()).
    assert dataclasses.replace(cfg, gamma_deg=0.6).alpha == pytest.approx(1.8)
    assert {k.value for k in EventKind} == {
        "detected",
        "diagnosed_stuck",
        "diagnosed_stall_load",
        "stall_load_ended",
        "bounds_restored",
    }


def test_from_mapping_round_trip() -> None:
    cfg = from_mapping(
        SupervisorConfig,
        {"mode": "passive", "travel_deg": [[-25, 15]] * 4, "gamma_deg": 0.6, "alpha_deg": 2.0},
    )
    assert cfg.mode is SupervisionMode.PASSIVE and cfg.travel_deg == ((-25.0, 15.0),) * 4
    assert from_mapping(SupervisorConfig, to_mapping(cfg)) == cfg
    hash(cfg)


def test_from_mapping_rejects_unknown_key() -> None:
    with pytest.raises(ConfigError, match="gama_deg"):
        from_mapping(SupervisorConfig, {"gama_deg": 0.5})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mode", "semi-active"),
        ("travel_deg", ((-30.0, 17.0),) * 3),
        ("travel_deg", ((17.0, -30.0),) * 4),
        ("travel_deg", ((-30.0, 17.0, 1.0),) * 4),
        ("travel_deg", ((-30.0, float("inf")),) * 4),
        ("gamma_deg", 0.0),
        ("gamma_deg", -0.5),
        ("gamma_deg", 50.0),
        ("gamma_deg", "0.5"),
        ("alpha_deg", 0.47),
        ("alpha_deg", 0.2),
        ("n_probe_steps", 0),
        ("n_probe_steps", 20.0),
        ("n_probe_steps", True),
        ("stall_end_threshold_deg", 0.3),
        ("stall_end_threshold_deg", 2.0),
        ("stall_end_two_sided", 1),
        ("rearm_holdoff_steps", -1),
    ],
)
def test_bad_values_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        SupervisorConfig(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=field):
        from_mapping(SupervisorConfig, {field: value})


def test_check_timing() -> None:
    check_timing(FaultDetectionConfig(n_eval=10), SupervisorConfig(n_probe_steps=20))
    check_timing(FaultDetectionConfig(n_eval=20), SupervisorConfig(n_probe_steps=20))
    with pytest.raises(ConfigError, match=r"n_eval.*n_probe_steps"):
        check_timing(FaultDetectionConfig(n_eval=21), SupervisorConfig(n_probe_steps=20))
    with pytest.raises(ConfigError):
        Supervisor(SupervisorConfig(n_probe_steps=5), fd_config=FaultDetectionConfig())


# ---------------------------------------------------------------- invariants (property-based)

ALLOWED_NEXT: dict[SupervisionMode, dict[str | None, set[str]]] = {
    SupervisionMode.ACTIVE: {
        None: {"detected"},
        "detected": {"diagnosed_stuck", "diagnosed_stall_load"},
        "diagnosed_stuck": set(),
        "diagnosed_stall_load": {"stall_load_ended"},
        "stall_load_ended": {"bounds_restored"},
        "bounds_restored": {"detected"},
    },
    SupervisionMode.PASSIVE: {
        None: {"detected"},
        "detected": {"diagnosed_stuck"},
        "diagnosed_stuck": set(),
    },
    SupervisionMode.NO_RECONFIGURATION: {None: {"detected"}, "detected": {"detected"}},
}

step_input = st.tuples(
    st.lists(st.booleans(), min_size=4, max_size=4),  # flagged
    st.lists(st.floats(0.0, 0.3), min_size=4, max_size=4),  # J
    st.lists(st.sampled_from([-1, 0, 1]), min_size=4, max_size=4),  # sign
    st.lists(st.floats(-40.0, 25.0), min_size=4, max_size=4),  # measured (may exceed travel)
    st.floats(0.001, 0.1),  # dt
)

configs = st.builds(
    lambda mode, gamma, alpha_factor, n_probe, holdoff, two_sided, lo, span: SupervisorConfig(
        mode=mode,
        travel_deg=((lo, lo + span),) * 4,
        gamma_deg=gamma,
        alpha_deg=alpha_factor * gamma,
        n_probe_steps=n_probe,
        rearm_holdoff_steps=holdoff,
        stall_end_two_sided=two_sided,
    ),
    # The active scheme has the most transitions: sample it more often.
    st.sampled_from(
        [SupervisionMode.ACTIVE] * 4 + [SupervisionMode.PASSIVE, SupervisionMode.NO_RECONFIGURATION]
    ),
    st.floats(0.05, 2.0),
    st.floats(1.05, 5.0),
    st.integers(1, 4),
    st.integers(0, 3),
    st.booleans(),
    st.floats(-35.0, -5.0),
    st.floats(15.0, 50.0),
)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(config=configs, steps=st.lists(step_input, min_size=10, max_size=120))
def test_invariants_under_random_inputs(config: SupervisorConfig, steps: list) -> None:
    cfg = config
    sup = Supervisor(cfg)
    last: list[str | None] = [None] * 4
    t = 0.0
    g = cfg.original_bounds
    for flagged, J, sign, measured, dt in steps:
        t += dt
        d = sup.step(t, fd(flagged=flagged, J=J, sign=sign), np.array(measured))
        b = d.reference_bounds
        assert b.shape == (4, 2)
        assert np.all(b[:, 0] <= b[:, 1]), b
        assert np.all(b[:, 0] >= g[:, 0]) and np.all(b[:, 1] <= g[:, 1]), b
        for i, s in enumerate(sup.state.surfaces):
            mode = d.modes[i]
            assert isinstance(mode, Mode) and mode is s.mode
            assert d.under_supervision[i] == (mode is not Mode.MONITORING or s.holdoff_steps > 0)
            if mode is Mode.MONITORING:
                assert b[i].tolist() == g[i].tolist()  # g_θ = g when monitoring
            else:
                assert s.delta_f_deg is not None and g[i, 0] <= s.delta_f_deg <= g[i, 1]
            if mode is Mode.STUCK:
                assert b[i, 0] == b[i, 1] == s.delta_f_deg
            if mode in (Mode.DIAGNOSIS, Mode.STALL_LOAD):  # exactly one side moved
                assert b[i, 0] == g[i, 0] or b[i, 1] == g[i, 1]
            if cfg.mode is SupervisionMode.NO_RECONFIGURATION:
                assert mode is Mode.MONITORING
            if cfg.mode is SupervisionMode.PASSIVE:
                assert mode in (Mode.MONITORING, Mode.STUCK)
        kinds_this_step: dict[str, list[str]] = {s: [] for s in SURFACES}
        for e in d.events:
            event(f"{cfg.mode}:{e.kind}")
        for e in d.events:
            assert isinstance(e.kind, EventKind) and e.t == t and e.surface in SURFACES
            i = SURFACES.index(e.surface)
            assert str(e.kind) in ALLOWED_NEXT[cfg.mode][last[i]], (last[i], e.kind)
            last[i] = str(e.kind)
            kinds_this_step[e.surface].append(str(e.kind))
        for kinds in kinds_this_step.values():
            if "stall_load_ended" in kinds:
                assert kinds == ["stall_load_ended", "bounds_restored"]
            if cfg.mode is SupervisionMode.ACTIVE:  # diagnosis never in the detection step
                assert not ({"detected"} <= set(kinds) and len(kinds) > 1)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    residuals=st.lists(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4), min_size=10, max_size=150),
    measured=st.lists(st.floats(-35.0, 20.0), min_size=4, max_size=4),
    mode=st.sampled_from(list(SupervisionMode)),
)
def test_invariants_wired_to_fault_detector(
    residuals: list[list[float]], measured: list[float], mode: SupervisionMode
) -> None:
    """The closed FD -> supervisor -> FD loop (mask and window clearing) on random residuals."""
    fd_cfg = FaultDetectionConfig(n_eval=4, thresholds_deg=(0.3,) * 4)
    det = FaultDetector(fd_cfg)
    sup = Supervisor(SupervisorConfig(mode=mode, n_probe_steps=5), fd_config=fd_cfg)
    supervised = np.zeros(4, dtype=bool)
    g = sup.config.original_bounds
    for k, e in enumerate(residuals, start=1):
        out = det.update(e, supervised=supervised)
        assert set(out.residual_sign.tolist()) <= {-1, 0, 1}
        d = sup.step(k * TS, out, np.array(measured) + 0.1 * np.array(e))
        b = d.reference_bounds
        assert np.all(g[:, 0] <= b[:, 0]) and np.all(b[:, 0] <= b[:, 1])
        assert np.all(b[:, 1] <= g[:, 1])
        supervised = d.under_supervision
        for i in np.flatnonzero(d.clear_fd_window):
            det.clear(int(i))
            assert det.residual_rms()[i] == 0.0


def _restored_state(cfg: SupervisorConfig, i: int):
    """Every surface monitoring, surface ``i`` after a declared stall-load end."""
    s0 = initial_state(cfg)
    surfaces = list(s0.surfaces)
    surfaces[i] = dataclasses.replace(surfaces[i], stall_ended_once=True)
    return dataclasses.replace(s0, surfaces=tuple(surfaces))


@pytest.mark.parametrize(
    ("surface", "reason", "J", "enters"),
    [
        (RO, FlagReason.REDUNDANCY, 0.03, False),  # the restored surface: mismatch-sized J
        (RO, FlagReason.REDUNDANCY, 0.07, True),  # a relapse above the floor
        (LO, FlagReason.PARTNER, 0.03, False),  # the restored surface's partner
        (LO, FlagReason.PARTNER, 0.07, True),
        (RO, FlagReason.THRESHOLD, 0.03, True),  # the paper's test (5) is never gated
        (LI, FlagReason.REDUNDANCY, 0.03, True),  # the other pair: not gated
    ],
)
def test_supervised_floor_gates_scale_free_flags_after_a_stall_end(
    surface: int, reason: FlagReason, J: float, enters: bool
) -> None:
    """Issue 8: after a stall-load end on ro, a ``redundancy``/``partner`` flag of ro or of
    its partner lo enters the diagnosis only with ``J >= supervised_floor_deg``; floor 0
    (default) is the ungated behaviour."""
    for floor, expect in ((0.06, enters), (0.0, True)):
        cfg = SupervisorConfig(supervised_floor_deg=floor)
        flags = only(surface, True, False)
        fdo = dataclasses.replace(
            fd(flags, J=only(surface, J, 0.0)),
            reasons=tuple(reason if f else None for f in flags),  # type: ignore[arg-type]
        )
        s1, d = supervise(cfg, _restored_state(cfg, RO), TS, fdo, np.zeros(4))
        assert (s1.surfaces[surface].mode is Mode.DIAGNOSIS) is expect, (floor, reason, J)
        assert ([e.kind for e in d.events] == [EventKind.DETECTED]) is expect


def test_supervised_floor_is_validated() -> None:
    with pytest.raises(ConfigError, match="supervised_floor_deg"):
        SupervisorConfig(supervised_floor_deg=-0.1)


@pytest.mark.parametrize("robust", [False, True])
def test_reused_quiet_bounds_equal_rebuilt_ones(robust: bool) -> None:
    """Issue 10: :class:`Supervisor` passes its last decision to :func:`_supervise`, whose
    quiet step then reuses that decision's read-only bound arrays. Over detections,
    diagnoses, stall-load episodes, ends and hold-offs, every decision and state equals the
    one built without ``previous``; a ``previous`` from another step is ignored."""
    from ftmpc.controller import REARM_HOLDOFF_STEPS, ROBUST_SUPERVISOR
    from ftmpc.supervisor import _supervise

    extra = dict(ROBUST_SUPERVISOR) if robust else {}
    cfg = SupervisorConfig(rearm_holdoff_steps=REARM_HOLDOFF_STEPS, **extra)  # type: ignore[arg-type]
    sup = Supervisor(cfg)
    state = initial_state(cfg)
    rng = np.random.default_rng(4)
    n_quiet = n_reused = 0
    prev_quiet = None
    for k in range(1, 400):
        t = round(k * TS, 10)
        phase = k % 130
        flagged = only(k // 130 % 4, 5 <= phase < 12, False)
        fdo = fd(flagged=flagged, sign=only(k // 130 % 4, 1 if k < 260 else -1, 1))
        jam = only(k // 130 % 4, 3.0 if 5 <= phase < 60 else 0.0, 0.0)
        measured = rng.normal(0.0, 0.5, 4) + np.array(jam)
        d = sup.step(t, fdo, measured)
        state, ref = supervise(cfg, state, t, fdo, measured)
        for f in dataclasses.fields(SupervisorDecision):
            a, b = getattr(d, f.name), getattr(ref, f.name)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (k, f.name)
                assert not a.flags.writeable, (k, f.name)
            else:
                assert a == b, (k, f.name)
        assert sup.state.surfaces == state.surfaces and sup.state.t_last == state.t_last
        np.testing.assert_array_equal(sup.state.positions, state.positions)
        if d.modes == (Mode.MONITORING,) * 4 and not d.events:
            n_quiet += 1
            n_reused += prev_quiet is not None and d.reference_bounds is prev_quiet.reference_bounds
        prev_quiet = d
    assert n_quiet > 100 and n_reused > 80  # the reuse is exercised (not in the hold-offs)
    # a decision that did not produce the state is not reused
    s1, d1 = _supervise(cfg, state, 100.0, fd(), np.zeros(4), ref)
    stale = dataclasses.replace(d1, t=99.0)
    _, d2 = _supervise(cfg, s1, 100.04, fd(), np.zeros(4), stale)
    assert d2.reference_bounds is not stale.reference_bounds
    np.testing.assert_array_equal(d2.reference_bounds, d1.reference_bounds)


def test_the_shared_quiet_mask_cannot_be_made_writable() -> None:
    """Every quiet decision of every run in a process shares one all-False mask
    (:data:`ftmpc.supervisor.NO_SURFACE`): it must not be possible to write through it."""
    from ftmpc.supervisor import NO_SURFACE

    assert not NO_SURFACE.any() and not NO_SURFACE.flags.writeable
    assert isinstance(NO_SURFACE.base, bytes)  # (an ndarray base could be re-flagged first)
    with pytest.raises(ValueError):
        NO_SURFACE.setflags(write=True)


def test_a_restored_supervisor_hands_out_read_only_bounds() -> None:
    """A deepcopy or pickle of a :class:`Supervisor` does not carry its last decision
    (numpy restores its arrays writable), so the quiet step after a restore rebuilds
    read-only bound arrays with the same values."""
    import copy
    import pickle

    cfg = SupervisorConfig()
    sup = Supervisor(cfg)
    d0 = sup.step(0.04, fd(), np.zeros(4))
    sup.step(0.08, fd(), np.zeros(4))
    for twin in (copy.deepcopy(sup), pickle.loads(pickle.dumps(sup))):
        d = twin.step(0.12, fd(), np.zeros(4))
        assert not d.reference_bounds.flags.writeable and not d.command_bounds.flags.writeable
        np.testing.assert_array_equal(d.reference_bounds, d0.reference_bounds)
