"""The sequential tests' false-alarm budget (issue 8, session 7): an explicit split, both
thresholds from the same kind of law at their shares, and a calibration replay that keeps
the pair-mean test's identification freeze (ftmpc.fault_detection: SEQUENTIAL_BUDGET_PER_HOUR,
PAIR_TEST_BUDGET_PER_HOUR, budget_split, pair_mean_peaks)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from ftmpc.errors import ConfigError
from ftmpc.fault_detection import (
    CUSUM_CALIBRATION,
    DEFAULT_CUSUM_DRIFT,
    DEFAULT_CUSUM_THRESHOLD,
    DEFAULT_MEAN_DRIFT,
    DEFAULT_MEAN_THRESHOLD,
    MEAN_CALIBRATION,
    MEAN_TEST_BUDGET_PER_HOUR,
    PAIR_TEST_BUDGET_PER_HOUR,
    SEQUENTIAL_BUDGET_PER_HOUR,
    FDInputError,
    _bisect,
    budget_split,
    cusum_design,
    pair_mean_peaks,
    siegmund_arl,
)
from tests.test_mismatch_id import Harness, mean_only

TS = 0.04
RUN_S = 60.0


def _siegmund_rate(k: float, h: float) -> float:
    """False alarms per hour of 4 one-sided CUSUMs at (k, h) by Siegmund's law [1/h]."""
    return 4 * 3600.0 / (siegmund_arl(-k, h) * TS)


def _gumbel_rate(cal: dict[str, float], h: float) -> float:
    """False alarms per hour of a test whose per-pair-run peak law is the fitted Gumbel [1/h]."""
    return float(stats.gumbel_r.sf(h, cal["gumbel_loc"], cal["gumbel_scale"])) * 2 * 3600.0 / RUN_S


def test_the_budget_is_split_and_each_test_stays_within_its_share() -> None:
    """Each test's shipped h spends no more than its share by *either* law (Siegmund's
    white-noise law and its own Gumbel fit on the calibration set): together at most the
    budget. Session 6's h = 14.4 spent 0.0097/h by
    its own Gumbel law, nearly the whole budget."""
    total = 0.0
    for k, h, cal, share in (
        (DEFAULT_CUSUM_DRIFT, DEFAULT_CUSUM_THRESHOLD[0], CUSUM_CALIBRATION, PAIR_TEST_BUDGET_PER_HOUR),
        (DEFAULT_MEAN_DRIFT, DEFAULT_MEAN_THRESHOLD[0], MEAN_CALIBRATION, MEAN_TEST_BUDGET_PER_HOUR),
    ):
        worst = max(_siegmund_rate(k, h), _gumbel_rate(cal, h))
        assert worst <= share * (1 + 1e-9), (k, h, worst, share)
        assert cal["p_run_per_pair"] == pytest.approx(share * RUN_S / 3600.0 / 2.0)
        # the shipped h is the larger of the two laws' h at the share, rounded up to 0.1
        p_run = share * RUN_S / 3600.0 / 2.0
        h_g = float(stats.gumbel_r.isf(p_run, cal["gumbel_loc"], cal["gumbel_scale"]))
        arl0 = 4 * 3600.0 / (share * TS)
        h_s = _bisect(lambda x, k=k, arl0=arl0: siegmund_arl(-k, x) - arl0, 0.0, 1e4)
        assert h == pytest.approx(math.ceil(10 * max(h_g, h_s)) / 10)
        total += worst
    assert total <= SEQUENTIAL_BUDGET_PER_HOUR


def test_the_split_is_near_the_delay_optimum_and_k_follows_the_share() -> None:
    """budget_split: the optimum of ln D1 + ln D2 gives the pair test about half (the two
    tests' sensitivities to budget are nearly equal), and a test with a larger drift (which
    a factor of budget buys less) gets less. The pair test's k is cusum_design's at its
    share, and its h clears Siegmund's there."""
    f = budget_split()
    assert 0.45 < f < 0.55
    assert pytest.approx(f, abs=0.05) == PAIR_TEST_BUDGET_PER_HOUR / SEQUENTIAL_BUDGET_PER_HOUR
    assert budget_split(drifts=(DEFAULT_CUSUM_DRIFT, 3.0)) > f
    d = cusum_design()
    assert d.budget_per_hour == PAIR_TEST_BUDGET_PER_HOUR
    assert d.drift == pytest.approx(DEFAULT_CUSUM_DRIFT, abs=1e-3)
    assert DEFAULT_CUSUM_THRESHOLD[0] >= d.threshold
    with pytest.raises(ConfigError, match="budget_per_hour"):
        budget_split(0.0)


def _record(seed: int, gain: float, n_after: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual, position and command traces of the linear harness: 25 s healthy, then
    for ``n_after`` steps both outer surfaces respond ``gain x Δu`` more than before (a
    common change of the actuators' mismatch, the kind of excursion the identification
    can learn: ``z`` of 1-3, below the freeze's outlier gate). ``U[t]`` is the command
    decided at ``t`` (the detector at ``t`` gets ``U[t - 1]``, as pair_mean_peaks replays it)."""
    h = Harness(seed=seed)
    E, Y, U = [], [], []
    u_prev = np.zeros(4)
    for k in range(625 + n_after):
        u = h.command()
        r, y = h.step(u)
        if k >= 625:
            extra = gain * (u[2:] - u_prev[2:])
            r, y = r.copy(), y.copy()
            r[2:] += extra
            y[2:] += extra
        u_prev = u
        E.append(r)
        Y.append(y)
        U.append(u)
    return np.array(E), np.array(Y), np.vstack([U[1:], U[-1:]])


@pytest.mark.parametrize("seed", [5, 6])
def test_the_replay_keeps_the_freeze_of_the_identification(seed: int) -> None:
    """pair_mean_peaks replays the detector as configured: it reproduces the statistic of
    the detector run on line, and its identification freezes above h/2, so the excursion
    is not learned as mismatch while the statistic climbs. A replay with the thresholds
    out of reach (the session-6 calibration) keeps learning and reads lower."""
    E, Y, U = _record(seed=seed, gain=0.04, n_after=250)
    cfg = mean_only().config
    online = mean_only()
    peak = [0.0, 0.0]
    for k in range(E.shape[0]):
        online.update(E[k], measured_deg=Y[k], command_deg=U[k - 1] if k > 0 else U[0])
        for q in (0, 1):
            peak[q] = max(peak[q], *online.state.mean[q])
    shipped = pair_mean_peaks(E, Y, U, cfg)
    assert shipped == (peak[0], peak[1])
    assert shipped[1] > 0.5 * DEFAULT_MEAN_THRESHOLD[1]
    no_freeze = pair_mean_peaks(E, Y, U, dataclasses.replace(cfg, mean_threshold=(1e300, 1e300)))
    assert no_freeze[1] < shipped[1] - 0.3
    assert no_freeze[0] == shipped[0]  # the inner pair never passed h/2: same either way


def test_replay_input_errors() -> None:
    cfg = mean_only().config
    with pytest.raises(FDInputError, match="same shape"):
        pair_mean_peaks(np.zeros((5, 4)), np.zeros((5, 4)), np.zeros((4, 4)), cfg)
    with pytest.raises(ConfigError, match="mean_check"):
        pair_mean_peaks(
            np.zeros((5, 4)), np.zeros((5, 4)), np.zeros((5, 4)), dataclasses.replace(cfg, mean_check=False)
        )
