"""The nz rows of (7d) start after the elevator's inverse response (issue 8, the fault-free
false alarm of ``ftmpc run fault-free --turbulence light --sensor-noise --seed 5005``;
``docs/false_alarm_5005.md``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aircraft.parameters import MODEL_ACTUATORS, SURFACES
from ftmpc.control.mpc import MPCConfig, TrackingMPC
from ftmpc.control.mpc.problem import INVERSE_RESPONSE_GROUPS, inverse_response_stages
from ftmpc.errors import ConfigError
from ftmpc.prediction import build_prediction_model


def _step_nz(pr, group: tuple[int, ...]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Predicted nz deviation [g] at stages 1..N after a 1-deg step of the group's commands."""
    u = np.zeros(pr.nu)
    u[list(group)] = 1.0 / pr.su[list(group)]
    x = np.zeros(pr.nx)
    y = []
    for _ in range(pr.N):
        x = pr.At @ x + pr.Bt @ u
        y.append(float(pr.c_phys @ (x * pr.sx)))
    return np.array(y)


def test_nz_rows_start_after_the_inverse_response_of_the_paper_point(linear_model) -> None:  # type: ignore[no-untyped-def]
    """At the paper's point the elevator step moves nz the wrong way for the first stages
    (RHP zero): on every stage before k_0 at least one group's step response has the wrong
    sign, from k_0 on every group's has the sign it settles to. The default QP has nz rows
    exactly on k_0..N; the paper's setting (off) on 1..N."""
    pred = build_prediction_model(linear_model.continuous, MODEL_ACTUATORS)
    on = TrackingMPC(pred, linear_model.operating_point, MPCConfig())  # the default
    off = TrackingMPC(pred, linear_model.operating_point, MPCConfig(nz_rows_after_inverse_response=False))
    pr = on.problem
    k0 = pr.nz_first_stage
    assert off.problem.nz_first_stage == 1
    assert 2 <= k0 <= pr.N // 2  # an inverse response, short against the horizon
    signs = np.array([np.sign(_step_nz(pr, g)) for g in INVERSE_RESPONSE_GROUPS])
    settled = signs[:, -1:]
    assert np.all(signs[:, k0 - 1 :] == settled)  # stages k0..N: right sign on every group
    assert np.any(signs[:, k0 - 2] != settled[:, 0])  # stage k0-1: wrong on some group
    assert inverse_response_stages(pr.At, pr.Bt, pr.ct, pr.N) == k0 - 1
    for name in ("nz_upper", "nz_lower"):
        rows = on.row_layout[name]
        assert rows.stop - rows.start == pr.N - k0 + 1
        assert off.row_layout[name].stop - off.row_layout[name].start == pr.N
    # the rows bound x_k0..x_N: no nz row touches an earlier state
    A = on.qp.A.tocsr()[on.row_layout["nz_upper"]]
    vl = on.qp.variables
    touched = np.unique(A.indices[A.indices < vl.ou]) // pr.nx
    assert touched.min() == k0 and touched.max() == pr.N


def test_no_inverse_response_keeps_every_row() -> None:
    """A minimum-phase output (the step response never has the wrong sign) keeps stage 1."""
    At = np.array([[0.5]])
    Bt = np.ones((1, len(SURFACES)))
    assert inverse_response_stages(At, Bt, np.array([1.0]), 10) == 0
    assert inverse_response_stages(At, Bt, np.array([0.0]), 10) == 0  # no response at all


def test_the_switch_is_validated() -> None:
    with pytest.raises(ConfigError, match="nz_rows_after_inverse_response"):
        MPCConfig(nz_rows_after_inverse_response=1)  # type: ignore[arg-type]
    assert dataclasses.replace(MPCConfig(), nz_rows_after_inverse_response=False)


@pytest.mark.slow
def test_seed_5005_flies_the_doublet_without_a_false_alarm() -> None:
    """``ftmpc run fault-free --turbulence light --sensor-noise --seed 5005``: with nz rows on
    the inverse-response stages the plan chased the backed-off upper limit with
    rate-limited command reversals (25 in the run), the inner pair's model mismatch under
    them tripped the redundancy check at 1.64 s (ri). Without those rows: no detection,
    and at most a few reversals."""
    from ftmpc.closed_loop import run_scenario
    from ftmpc.environments import in_environment
    from ftmpc.scenarios import get_scenario

    r = run_scenario(
        in_environment(get_scenario("fault-free"), turbulence="light", sensor_noise=True, seed=5005)
    )
    assert r.events_of("detected") == []
    cmds = np.column_stack([r.series[f"cmd_{s}"].to_numpy() for s in SURFACES])
    dc = np.diff(cmds, axis=0)
    big = np.abs(dc) > 1.2  # 3/4 of the inner pair's 1.6-deg rate step
    reversals = (big[1:] & big[:-1] & (np.sign(dc[1:]) != np.sign(dc[:-1]))).any(axis=1)
    assert int(reversals.sum()) <= 5


def test_inverse_response_of_a_known_nonminimum_phase_system() -> None:
    """y_k = 2 (1 - 0.5^k) - 3 (1 - 0.9^k) (a fast positive and a slow negative mode, by
    hand): positive on stages 1-10, negative from 11 on, settling at -1. The settled sign
    is read beyond the horizon, so a horizon inside the inverse response is recognized
    and falls back to every stage (k_0 = 1) instead of taking y_N's wrong sign as settled."""
    from ftmpc.control.mpc.problem import inverse_response_stages, nz_first_stage

    At = np.diag([0.5, 0.9])
    Bt = np.full((2, 4), 0.25)  # every group moves both modes the same way
    ct = np.array([1.0, -0.3])
    assert inverse_response_stages(At, Bt, ct, 20) == 10
    assert nz_first_stage(At, Bt, ct, 20) == 11
    assert inverse_response_stages(At, Bt, ct, 8) == 8  # y_1..y_8 all on the wrong side
    assert nz_first_stage(At, Bt, ct, 8) == 1
    assert inverse_response_stages(np.diag([0.5, 0.9]), Bt, np.array([1.0, 0.3]), 20) == 0
