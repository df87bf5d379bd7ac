"""The OSQP backend's tuning (docs/osqp_tuning.md) and the bench's closed-loop rounds
(issue 10): the JSON schema, the rounds' count and interleaving, the medians. No timing
assertions: the closed-loop runs are replaced by stand-ins returning fixed figures."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest

import ftmpc.bench as bench
from ftmpc.control.mpc import SOLVERS

# the keys of `ftmpc bench --json` before session 10 (coordinator's run at cb5c1d8): kept
OLD_TOP_KEYS = {
    "backends", "daqp_speedup_p50", "daqp_speedup_p50_cpu", "daqp_speedup_p99",
    "daqp_speedup_p99_cpu", "exact", "jsbsim_raw_real_time_factor", "jsbsim_rounds",
    "jsbsim_wrapper_real_time_factor", "machine_load", "plant", "recorded_with", "scenario",
    "steps", "targets", "variants", "wrapper_over_raw", "wrapper_over_raw_cpu",
}  # fmt: skip
OLD_BACKEND_KEYS = {
    "closed_loop", "compared_steps", "fallbacks", "first_move_error_deg_max",
    "first_move_error_deg_p99", "iterations_max", "iterations_p50", "max_ms", "p50_cpu_ms",
    "p50_ms", "p99_cpu_ms", "p99_ms", "real_time_factor",
}  # fmt: skip
OLD_CLOSED_LOOP_KEYS = {"controller_minus_mpc_us_p50", "controller_step_ms", "fallbacks", "real_time_factor"}


def _fake_result(rtf: float, step_ms: float) -> Any:
    n = 50
    series = pd.DataFrame(
        {"step_ms": np.full(n, step_ms), "solve_ms": np.full(n, 0.5 * step_ms), "fallback": np.zeros(n, bool)}
    )
    return SimpleNamespace(series=series, meta={"real_time_factor": rtf})


@pytest.fixture
def fake_bench(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, bool]]:
    """Closed-loop runs replaced by stand-ins (recorded as (solver, record) in call order);
    the replay gets the recording run's inputs: none, so only its schema is exercised."""
    calls: list[tuple[str, bool]] = []
    rtfs = {"daqp": iter([90.0, 110.0, 100.0]), "osqp": iter([30.0, 20.0, 40.0])}

    def closed_loop(model: Any, cfg: Any, scenario: Any, record: bool) -> Any:
        s = cfg.mpc.solver
        calls.append((s, record))
        if record:
            return _fake_result(1.0, 9.0), [], None
        rtf = next(rtfs[s])
        return _fake_result(rtf, 1000.0 / rtf), [], None

    monkeypatch.setattr(bench, "_closed_loop", closed_loop)
    monkeypatch.setattr(
        bench,
        "_jsbsim_alone",
        lambda scenario, model: {
            "jsbsim_raw_real_time_factor": 1.0,
            "jsbsim_wrapper_real_time_factor": 1.0,
            "wrapper_over_raw": 1.0,
            "wrapper_over_raw_cpu": 1.0,
            "jsbsim_rounds": 3,
        },
    )
    return calls


def test_bench_closed_loop_is_the_median_of_interleaved_rounds(fake_bench: list[tuple[str, bool]]) -> None:
    out = bench.run_benchmark(exact=False, cvxpy=False, solver="daqp")
    # one recording run (its figures unused), then every backend once per round, in turn
    assert bench.CLOSED_LOOP_ROUNDS == 3
    assert fake_bench == [("daqp", True)] + [(s, False) for _ in range(3) for s in SOLVERS]
    d, o = out["backends"]["daqp"], out["backends"]["osqp"]
    assert d["real_time_factor"] == 100.0 and o["real_time_factor"] == 30.0  # medians, not the last
    assert d["closed_loop"]["real_time_factor_rounds"] == [90.0, 110.0, 100.0]
    assert o["closed_loop"]["rounds"] == 3
    assert o["closed_loop"]["controller_step_ms"]["p50"] == pytest.approx(1000.0 / 30.0)
    assert o["closed_loop"]["controller_minus_mpc_us_p50"] == pytest.approx(1e3 * 500.0 / 30.0)
    # the JSON keys of session 9 are all still there (new keys allowed) and it serialises
    assert set(out) >= OLD_TOP_KEYS
    for s in SOLVERS:
        assert set(out["backends"][s]) >= OLD_BACKEND_KEYS
        assert set(out["backends"][s]["closed_loop"]) >= OLD_CLOSED_LOOP_KEYS
        assert {"iterations_p99", "constraint_violation_max"} <= set(out["backends"][s])
    assert out["max_qp_mismatch"] == 0.0  # (no steps here; the real check is the replay's)
    json.dumps(out)
    assert "median of 3 rounds: 30.0 / 20.0 / 40.0" in bench.format_report(out)


def test_bench_rounds_argument_is_validated(fake_bench: list[tuple[str, bool]]) -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="closed_loop_rounds"):
            bench.run_benchmark(exact=False, cvxpy=False, closed_loop_rounds=bad)  # type: ignore[arg-type]
    assert fake_bench == []
    out = bench.run_benchmark(exact=False, cvxpy=False, solver="osqp", closed_loop_rounds=1)
    assert fake_bench == [("osqp", True), *((s, False) for s in SOLVERS)]
    assert out["backends"]["osqp"]["closed_loop"]["real_time_factor_rounds"] == [30.0]


def test_median_figures_sums_fallbacks_and_takes_each_median() -> None:
    rounds = [
        {
            "real_time_factor": r,
            "controller_step_ms": {"p50": p, "p99": 2 * p},
            "controller_minus_mpc_us_p50": c,
            "fallbacks": f,
        }
        for r, p, c, f in ((3.0, 1.0, 7.0, 0), (1.0, 3.0, 9.0, 2), (2.0, 2.0, 8.0, 1))
    ]
    m = bench._median_figures(rounds)
    assert m["real_time_factor"] == 2.0 and m["controller_step_ms"] == {"p50": 2.0, "p99": 4.0}
    assert m["controller_minus_mpc_us_p50"] == 8.0 and m["fallbacks"] == 3 and m["rounds"] == 3
    assert not math.isnan(m["real_time_factor"])


@pytest.mark.slow
def test_osqp_first_move_accuracy_on_a_faulty_turbulent_jsbsim_slice() -> None:
    """Issue 10: OSQP's first move within 0.015 deg of the exact optimum at the p99 in a
    faulty, turbulent case, not only on the calm fault-free bench run. One short slice (the
    fault-space evidence is docs/osqp_tuning.md's held-out set): 8 s of the stuck inner pair
    at 2.65 s, the calibration set's fault and onset with a seed in neither set (21), light
    turbulence and sensor noise, recorded with DAQP and replayed on both backends against
    Clarabel; with 200 steps its p99 is about the second-largest error. Measured: p99 0.0104
    deg (max 0.0117) at eps 5e-5; session 9's eps 1e-4 gave 0.0252 here (so this test fails
    with it). Constraint violation (scaled): OSQP's primal tolerance at eps 5e-5 is
    eps_abs + eps_rel * ||Az||, ~1.5e-4 with norms ~2, so < 1e-3 leaves room for the
    largest rows; DAQP is exact up to its own 1e-12-level feasibility tolerance (< 1e-9)."""
    pytest.importorskip("clarabel")
    from ftmpc.closed_loop import controller_config_for, make_plant, simulate
    from ftmpc.controller import FaultTolerantController
    from ftmpc.environments import in_environment
    from ftmpc.qp_export import RecordingMPC
    from ftmpc.scenarios import get_scenario
    from trim import linearize

    sc = get_scenario("stuck").with_(duration_s=8.0)
    sc = in_environment(sc, turbulence="light", sensor_noise=True, seed=21)
    model = linearize(sc.flight_point)
    cfg = controller_config_for(sc)
    ctrl = FaultTolerantController(model, cfg)
    rec = RecordingMPC(ctrl.mpc)
    ctrl.mpc = rec  # type: ignore[assignment]
    simulate(scenario=sc, plant=make_plant("jsbsim", sc, model), controller=ctrl)
    rep = bench.replay(model, cfg.mpc, rec.inputs, exact=True)
    assert rep["max_qp_mismatch"] == 0.0  # every backend solved the QP Clarabel solved
    o, d = rep["backends"]["osqp"], rep["backends"]["daqp"]
    assert o["fallbacks"] == 0 and o["compared_steps"] == len(rec.inputs) == 200
    assert o["first_move_error_deg_p99"] <= bench.TARGETS["first_move_error_deg_p99_osqp"]
    assert d["first_move_error_deg_max"] <= bench.TARGETS["first_move_error_deg_max_daqp"]
    assert 0.0 <= o["constraint_violation_max"] < 1e-3 and d["constraint_violation_max"] < 1e-9
