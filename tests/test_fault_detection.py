"""Fault detection (paper, Section 3.3, eqs. (4)-(5)): RMS window, flags, calibration."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ftmpc.config import from_mapping, to_mapping
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import (
    OTHER_PAIR,
    PLACEHOLDER_THRESHOLDS_DEG,
    FaultDetectionConfig,
    FaultDetector,
    FDInputError,
    FlagReason,
    calibrate_thresholds,
    sliding_rms,
)

LI, RI, LO, RO = range(4)


def numpy_rms(trace: np.ndarray, k: int, n: int) -> np.ndarray:
    """Eq. (4) at sample k, zero-padding before the first sample."""
    padded = np.vstack([np.zeros((n, trace.shape[1])), trace])
    return np.sqrt(np.sum(padded[k + 1 : k + n + 1] ** 2, axis=0) / n)


def detector(**kwargs: object) -> FaultDetector:
    return FaultDetector(FaultDetectionConfig(**kwargs))  # type: ignore[arg-type]


# ---------------------------------------------------------------- RMS window, eq. (4)


@pytest.mark.parametrize("n_eval", [1, 3, 10, 17])
def test_rms_window_matches_numpy_on_random_data(n_eval: int) -> None:
    rng = np.random.default_rng(1234 + n_eval)
    trace = rng.normal(scale=rng.uniform(0.01, 2.0, size=4), size=(120, 4))
    fd = detector(n_eval=n_eval)
    for k in range(trace.shape[0]):
        out = fd.update(trace[k])
        np.testing.assert_allclose(out.residual_rms, numpy_rms(trace, k, n_eval), rtol=1e-12)
        np.testing.assert_allclose(fd.residual_rms(), out.residual_rms, rtol=0, atol=0)
    np.testing.assert_allclose(
        sliding_rms(trace, n_eval),
        np.array([numpy_rms(trace, k, n_eval) for k in range(trace.shape[0])]),
        rtol=1e-10,
        atol=1e-14,
    )


def test_residual_rms_has_no_side_effect() -> None:
    fd = detector(n_eval=4)
    fd.update([1.0, -2.0, 0.5, 0.0])
    before = fd.state.copy()
    for _ in range(3):
        fd.residual_rms()
    np.testing.assert_array_equal(fd.state.window, before.window)
    assert fd.state.next_row == before.next_row and fd.state.n_updates == before.n_updates


def test_full_window_of_constant_residual_gives_its_magnitude() -> None:
    fd = detector(n_eval=5)
    for _ in range(5):
        out = fd.update([0.3, -0.3, 0.0, 1.0])
    np.testing.assert_allclose(out.residual_rms, [0.3, 0.3, 0.0, 1.0], rtol=1e-12)


def test_sliding_rms_rejects_bad_shape() -> None:
    with pytest.raises(FDInputError):
        sliding_rms(np.zeros((10, 3)), 5)
    with pytest.raises(ConfigError):
        sliding_rms(np.zeros((10, 4)), 0)


# ---------------------------------------------------------------- threshold test (5)


def test_threshold_flag_is_strict() -> None:
    fd = detector(n_eval=1, thresholds_deg=(0.4, 0.4, 0.65, 0.65), redundancy_check=False)
    out = fd.update([0.4, 0.41, 0.65, 0.66])  # n_eval 1: J = |e|
    assert out.flagged.tolist() == [False, True, False, True]
    assert out.reasons == (None, FlagReason.THRESHOLD, None, FlagReason.THRESHOLD)
    np.testing.assert_array_equal(out.thresholds_deg, [0.4, 0.4, 0.65, 0.65])


def test_threshold_wins_when_both_tests_fire() -> None:
    fd = detector(n_eval=1, thresholds_deg=(0.1,) * 4)
    out = fd.update([1.0, 0.0, 0.01, 0.01])
    assert out.reasons[LI] == FlagReason.THRESHOLD == "threshold"


# ---------------------------------------------------------------- redundancy check


def test_other_pair_table() -> None:
    assert OTHER_PAIR == ((LO, RO), (LO, RO), (LI, RI), (LI, RI))


def test_redundancy_flags_an_inner_surface_against_healthy_outer() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    out = fd.update([0.4, 0.05, 0.1, 0.09])  # 0.4 >= 4 * 0.1; below threshold 1.0
    assert out.flagged.tolist() == [True, False, False, False]
    assert out.reasons == (FlagReason.REDUNDANCY, None, None, None)


def test_redundancy_ratio_boundary_is_inclusive() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    assert fd.update([0.4, 0.0, 0.1, 0.1]).flagged[LI]  # exactly 4x
    assert not fd.update([0.399, 0.0, 0.1, 0.1]).flagged[LI]
    # Must hold against *every* healthy comparator of the other pair.
    assert not fd.update([0.4, 0.0, 0.05, 0.11]).flagged[LI]


def test_symmetric_pair_does_not_mask_itself() -> None:
    """Both inner surfaces jammed together (Remark 9) are both flagged: the partner is no
    comparator."""
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    out = fd.update([0.5, 0.5, 0.1, 0.1])
    assert out.flagged.tolist() == [True, True, False, False]


def test_outer_surface_compared_with_inner() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    out = fd.update([0.02, 0.01, 0.02, 0.5])
    assert out.flagged.tolist() == [False, False, False, True]
    assert out.reasons[RO] == FlagReason.REDUNDANCY


def test_supervised_surfaces_are_not_comparators() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    e = [0.4, 0.0, 0.5, 0.01]  # lo is large: li not redundant-flagged ...
    assert not fd.update(e).flagged[LI]
    # ... unless lo is under supervision (then only ro compares).
    out = fd.update(e, supervised=np.array([False, False, True, False]))
    assert out.flagged[LI]


def test_no_healthy_comparator_disables_redundancy() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    out = fd.update([0.5, 0.0, 0.0, 0.0], supervised=np.array([False, False, True, True]))
    assert not out.flagged[LI]


def test_floor_prevents_tiny_residual_triggers() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05)
    out = fd.update([1e-3, 0.0, 0.0, 0.0])  # infinitely larger than the outer's 0, but tiny
    assert not out.flagged.any()
    out = fd.update([0.05, 0.0, 0.0, 0.0])  # at the floor
    assert out.flagged[LI] and out.reasons[LI] == FlagReason.REDUNDANCY


def test_redundancy_can_be_switched_off() -> None:
    fd = detector(n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_check=False)
    assert not fd.update([0.9, 0.0, 0.0, 0.0]).flagged.any()


# ---------------------------------------------------------------- sign, clearing, inputs


def test_sign_of_this_step_with_zero_fallback() -> None:
    fd = detector(n_eval=3)
    fd.update([0.2, -0.2, 0.0, 0.0])
    out = fd.update([-0.1, 0.0, 0.0, 0.3])
    assert out.residual_sign.tolist() == [-1, -1, 0, 1]  # ri: falls back to newest nonzero
    np.testing.assert_array_equal(out.residual_deg, [-0.1, 0.0, 0.0, 0.3])


def test_sign_from_window_mean_option() -> None:
    fd = detector(n_eval=3, sign_from_window_mean=True)
    fd.update([0.5, -0.5, 0.0, 0.0])
    out = fd.update([-0.1, 0.1, 0.0, 0.0])
    assert out.residual_sign.tolist()[:2] == [1, -1]


def test_clear_one_surface_window() -> None:
    fd = detector(n_eval=4)
    for _ in range(4):
        fd.update([1.0, 2.0, 3.0, 4.0])
    fd.clear("ri")
    fd.clear(LO)
    np.testing.assert_allclose(fd.residual_rms(), [1.0, 0.0, 0.0, 4.0])
    out = fd.update([1.0, 2.0, 3.0, 4.0])  # one sample of four in the cleared windows
    np.testing.assert_allclose(out.residual_rms, [1.0, 1.0, 1.5, 4.0])
    fd.reset()
    np.testing.assert_array_equal(fd.residual_rms(), np.zeros(4))
    with pytest.raises(ValueError):
        fd.clear("xx")
    with pytest.raises(FDInputError):
        fd.clear(4)


def test_update_rejects_bad_inputs() -> None:
    fd = detector()
    with pytest.raises(FDInputError):
        fd.update([0.0, 0.0, 0.0])
    with pytest.raises(FDInputError):
        fd.update([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(FDInputError):
        fd.update([0.0] * 4, supervised=[1.0, 0.0, 0.0, 0.0])
    assert fd.state.n_updates == 0  # a rejected input leaves the state untouched


def test_output_arrays_are_read_only() -> None:
    out = detector().update([0.1, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        out.residual_rms[0] = 1.0


# ---------------------------------------------------------------- calibration


def test_calibrate_thresholds_peak_times_margin() -> None:
    rng = np.random.default_rng(7)
    traces = [np.abs(rng.normal(size=(50, 4))) * [0.1, 0.12, 0.2, 0.18] for _ in range(3)]
    peak = np.max([t.max(axis=0) for t in traces], axis=0)
    th = calibrate_thresholds(traces, 3.0, min_threshold_deg=1e-6)
    assert isinstance(th, tuple) and len(th) == 4
    np.testing.assert_allclose(th, 3.0 * peak)
    pooled = calibrate_thresholds(traces, 3.0, min_threshold_deg=1e-6, pool_pairs=True)
    np.testing.assert_allclose(pooled[:2], 3.0 * max(peak[0], peak[1]))
    np.testing.assert_allclose(pooled[2:], 3.0 * max(peak[2], peak[3]))
    # The result is a valid config value.
    assert FaultDetectionConfig(thresholds_deg=th).thresholds_deg == th


def test_calibrate_thresholds_floor() -> None:
    th = calibrate_thresholds([np.zeros((10, 4))], 1.0)  # identical models: J == 0
    assert th == (0.02, 0.02, 0.02, 0.02)
    th = calibrate_thresholds([np.full((10, 4), 0.5)], 1.0, min_threshold_deg=0.6)
    assert th == (0.6,) * 4


@pytest.mark.parametrize(
    ("traces", "margin", "floor"),
    [
        ([], 2.0, 0.02),
        ([np.zeros((10, 3))], 2.0, 0.02),
        ([np.zeros((0, 4))], 2.0, 0.02),
        ([np.full((3, 4), np.nan)], 2.0, 0.02),
        ([-np.ones((3, 4))], 2.0, 0.02),
        ([np.zeros((3, 4))], 0.5, 0.02),
        ([np.zeros((3, 4))], float("inf"), 0.02),
        ([np.zeros((3, 4))], 2.0, 0.0),
    ],
)
def test_calibrate_thresholds_rejects_bad_input(
    traces: list[np.ndarray], margin: float, floor: float
) -> None:
    with pytest.raises(ConfigError):
        calibrate_thresholds(traces, margin, min_threshold_deg=floor)


# ---------------------------------------------------------------- configuration


def test_defaults() -> None:
    cfg = FaultDetectionConfig()
    assert cfg.n_eval == 10 and cfg.window_s == pytest.approx(0.4)
    assert cfg.thresholds_deg == PLACEHOLDER_THRESHOLDS_DEG
    assert cfg.redundancy_ratio == 4.0


def test_from_mapping_round_trip_and_lists() -> None:
    cfg = from_mapping(FaultDetectionConfig, {"n_eval": 8, "thresholds_deg": [0.4, 0.4, 0.65, 0.65]})
    assert cfg.thresholds_deg == (0.4, 0.4, 0.65, 0.65)
    assert from_mapping(FaultDetectionConfig, to_mapping(cfg)) == cfg
    hash(cfg)  # frozen and hashable after list -> tuple normalisation


def test_from_mapping_rejects_unknown_key() -> None:
    with pytest.raises(ConfigError, match="n_evel"):
        from_mapping(FaultDetectionConfig, {"n_evel": 10})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n_eval", 0),
        ("n_eval", 2.5),
        ("n_eval", True),
        ("thresholds_deg", (0.1, 0.1, 0.1)),
        ("thresholds_deg", (0.1, 0.1, 0.1, 0.0)),
        ("thresholds_deg", (0.1, 0.1, 0.1, float("nan"))),
        ("thresholds_deg", "0.1"),
        ("redundancy_ratio", 1.0),
        ("redundancy_ratio", float("inf")),
        ("redundancy_floor_deg", 0.0),
        ("redundancy_floor_deg", -1.0),
        ("redundancy_check", 1),
        ("sign_from_window_mean", "yes"),
    ],
)
def test_bad_values_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        FaultDetectionConfig(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=field):
        from_mapping(FaultDetectionConfig, {field: value})


def test_config_is_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        FaultDetectionConfig().n_eval = 3  # type: ignore[misc]


def test_redundancy_needs_two_comparators_when_asked() -> None:
    """redundancy_min_comparators=2 (shipped by the controller): with one comparator of the
    other pair supervised the check is off; test (5) still fires."""
    e = [0.4, 0.0, 0.5, 0.01]
    sup = np.array([False, False, True, False])
    fd = detector(
        n_eval=1, thresholds_deg=(1.0,) * 4, redundancy_floor_deg=0.05, redundancy_min_comparators=2
    )
    assert not fd.update(e).flagged.any()  # two comparators, lo too large
    assert not fd.update(e, supervised=sup).flagged[LI]  # one comparator: off
    assert fd.update([1.5, 0.0, 0.5, 0.01], supervised=sup).reasons[LI] == FlagReason.THRESHOLD
    assert fd.update([0.4, 0.0, 0.01, 0.01]).reasons[LI] == FlagReason.REDUNDANCY  # both healthy


@pytest.mark.parametrize("bad", [0, 3, 1.5, True])
def test_redundancy_min_comparators_validated(bad: object) -> None:
    with pytest.raises(ConfigError, match="redundancy_min_comparators"):
        FaultDetectionConfig(redundancy_min_comparators=bad)  # type: ignore[arg-type]


def partner_only_detector() -> FaultDetector:
    """10-sample windows, the partner check alone (floor 0.06 deg), thresholds out of reach."""
    return detector(
        n_eval=10,
        thresholds_deg=(5.0,) * 4,
        redundancy_floor_deg=0.06,
        partner_check=True,
        redundancy_check=False,
    )


def test_partner_check_waits_until_the_divergence_is_attributable() -> None:
    """li jams while the shared command drives on: its own residual f grows (negative),
    and a common-mode mismatch c = +0.05 deg (the hardware leads the slower model) sits on
    both. Early on |c + f| < |c|: when the divergence D first passes the floor, J_ri > J_li
    and the larger-J rule flagged the healthy ri. The flag waits for J_i^2 - J_p^2 >= D^2
    and then goes to li."""
    for seed in range(3):
        rng = np.random.default_rng(seed)
        fd = partner_only_detector()
        larger_j_at_crossing = None
        for k in range(80):
            f = -0.012 * max(0, k - 10)
            out = fd.update(np.array([0.05 + f, 0.05, 0.0, 0.0]) + rng.normal(0.0, 0.0225, 4))
            w = fd.state.window
            d = float(np.sqrt(np.mean((w[:, LI] - w[:, RI]) ** 2) / 2))
            if larger_j_at_crossing is None and d >= 0.06 and fd.state.ready.all():
                larger_j_at_crossing = LI if out.residual_rms[LI] > out.residual_rms[RI] else RI
            if out.flagged.any():
                break
        assert larger_j_at_crossing == RI  # the old rule's false alarm
        assert np.flatnonzero(out.flagged).tolist() == [LI]
        assert out.reasons[LI] == FlagReason.PARTNER
        j = out.residual_rms
        assert j[LI] ** 2 - j[RI] ** 2 >= out.partner_statistic_deg[LI] ** 2


def test_partner_check_without_common_mode_flags_at_the_floor() -> None:
    """No common mode: the jammed surface passes the attribution test at the first step
    the divergence passes the floor (floor >= sqrt(2) * residual noise std), no delay."""
    rng = np.random.default_rng(3)
    fd = partner_only_detector()
    for k in range(80):
        f = 0.012 * max(0, k - 10)
        out = fd.update(np.array([0.0, f, 0.0, 0.0]) + rng.normal(0.0, 0.0225, 4))
        w = fd.state.window
        d = float(np.sqrt(np.mean((w[:, LI] - w[:, RI]) ** 2) / 2))
        if d >= 0.06 and fd.state.ready.all():
            assert np.flatnonzero(out.flagged).tolist() == [RI]
            break
    else:
        pytest.fail("divergence never passed the floor")


# ------------------------------------------- per-step fast paths == their definitions (issue 10)


def _decide_by_definition(
    cfg: FaultDetectionConfig, J: list[float], sup: list[bool], ready: list[bool]
) -> tuple[list[bool], list[FlagReason | None], list[float]]:
    """Test (5) and the redundancy check as the docstring of ``evaluate`` states them."""
    flagged, reasons, bars = [False] * 4, [None] * 4, [float("nan")] * 4
    out: list[FlagReason | None] = list(reasons)
    for i in range(4):
        if not ready[i]:
            continue
        comp = [j for j in OTHER_PAIR[i] if not sup[j] and ready[j]]
        over = J[i] > cfg.thresholds_deg[i]
        red = cfg.redundancy_check and (
            len(comp) >= cfg.redundancy_min_comparators
            and J[i] >= cfg.redundancy_floor_deg
            and all(J[i] >= cfg.redundancy_ratio * J[j] for j in comp)
        )
        if cfg.redundancy_check and comp:
            bars[i] = max(cfg.redundancy_floor_deg, cfg.redundancy_ratio * max(J[j] for j in comp))
        flagged[i] = over or red
        out[i] = FlagReason.THRESHOLD if over else FlagReason.REDUNDANCY if red else None
    return flagged, out, bars


@pytest.mark.parametrize("min_comparators", [1, 2])
@pytest.mark.parametrize("redundancy", [True, False])
def test_decide_matches_its_definition_on_random_inputs(min_comparators: int, redundancy: bool) -> None:
    """The loop form of the decision (written for speed) against the definition, on random
    J with exact ties at the threshold, the floor and the ratio, and random masks."""
    from ftmpc.fault_detection import _decide

    cfg = FaultDetectionConfig(
        thresholds_deg=(0.3, 0.3, 0.2, 0.2),
        redundancy_check=redundancy,
        redundancy_floor_deg=0.05,
        redundancy_ratio=4.0,
        redundancy_min_comparators=min_comparators,
    )
    rng = np.random.default_rng(10)
    specials = [0.0, 0.05, 0.2, 0.3, 0.0125, 0.075]  # floor, thresholds, floor / ratio, ...
    n_flags = 0
    for _ in range(3000):
        J = [float(v) for v in rng.choice(specials + rng.uniform(0, 0.4, 6).tolist(), 4)]
        if rng.random() < 0.3:  # a ratio tie: J_i = ratio * J_j exactly
            i = int(rng.integers(4))
            J[i] = 4.0 * J[OTHER_PAIR[i][int(rng.integers(2))]]
        sup = rng.random(4) < 0.2
        ready = rng.random(4) < 0.85
        bars = [0.0] * 4
        flagged, reasons = _decide(cfg, J, sup.tolist(), ready.tolist(), bars)
        f_ref, r_ref, b_ref = _decide_by_definition(cfg, J, sup.tolist(), ready.tolist())
        assert flagged == f_ref and list(reasons) == r_ref, (J, sup, ready)
        np.testing.assert_array_equal(bars, b_ref)
        n_flags += sum(flagged)
    assert n_flags > 100  # the draw exercises flags, not just the quiet case


def test_signs_match_numpy_sign_with_the_newest_nonzero_fallback() -> None:
    """FaultDetector._signs (Python floats) = np.sign of the window mean, a zero mean taking
    the sign of the newest nonzero residual in the window (0 for an all-zero column)."""
    rng = np.random.default_rng(11)
    det = FaultDetector(FaultDetectionConfig(n_eval=5, sign_from_window_mean=True))
    for _ in range(200):
        e = rng.choice([-1.0, 0.0, 0.0, 1.0, 0.5], 4)
        det.update(e)
        signs = det._signs(e)
        w = det.state.window
        want = np.sign(w.sum(axis=0) / w.shape[0]).astype(int)
        for i in np.flatnonzero(want == 0):
            rows = [(det.state.next_row - 1 - k) % 5 for k in range(5)]
            nz = [w[r, i] for r in rows if w[r, i] != 0.0]
            want[i] = int(np.sign(nz[0])) if nz else 0
        assert signs.dtype == want.dtype and signs.tolist() == want.tolist()
