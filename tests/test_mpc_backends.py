"""Both MPC backends (ftmpc.control.mpc.backends): the same QP, exact where claimed, the same
fallback semantics, Ctrl-C never a fallback, the QP export, events identical across backends.

DAQP solves the condensed QP exactly (active set), so its checks against the KKT/LQR oracle
and Clarabel use 1e-4 deg; OSQP's are in tests/test_mpc.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from aircraft.parameters import MODEL_ACTUATORS, SURFACES
from ftmpc.control.mpc import (
    DAQPSettings,
    FallbackSource,
    MPCConfig,
    MPCStatus,
    TrackingMPC,
)
from ftmpc.control.mpc.backends.daqp import DAQP_STATUS_MAP, DAQPBackend
from ftmpc.prediction import build_prediction_model
from tests.linear_fixtures import FIXTURE_TRIM, fixture_aircraft, fixture_model, wide_actuators
from tests.test_mpc import TIGHT, random_x_init, solve_clarabel

TRIM_U = FIXTURE_TRIM.delta_deg
NZ0 = FIXTURE_TRIM.nz_g
EXACT_DEG = 1e-4


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return fixture_model()


def test_daqp_unconstrained_first_move_is_the_lqr_law() -> None:
    model = build_prediction_model(fixture_aircraft(), wide_actuators())
    wide = dict(nz_min_g=-50.0, nz_max_g=50.0, rate_constraints=False, rho1_exact=0.0, tightening=False)
    daqp = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver="daqp", **wide))
    tight = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(osqp=TIGHT, **wide))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = random_x_init(model, rng)
        nu = NZ0 + rng.uniform(-0.3, 0.3)
        u_prev = daqp.state.last_u0 - TRIM_U  # u_-1 of the default command memory
        st, ref = daqp.solve(x, nu), tight.solve(x, nu)
        assert st.status is MPCStatus.SOLVED
        np.testing.assert_allclose(st.u0_deg, ref.u0_deg, atol=EXACT_DEG)
        us = st.reference.u_s_deg - TRIM_U
        u_lqr = us - daqp.K @ (x[model.layout.dynamic] - st.reference.x_s) - daqp.K_prev @ (u_prev - us)
        np.testing.assert_allclose(st.u0_deg - TRIM_U, u_lqr, atol=EXACT_DEG)


def test_daqp_is_exact_against_clarabel_and_meets_the_constraints(model) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("clarabel")
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver="daqp"))
    lo = np.array([MODEL_ACTUATORS[s].min_deg for s in SURFACES])
    hi = np.array([MODEL_ACTUATORS[s].max_deg for s in SURFACES])
    rng = np.random.default_rng(4)
    for trial in range(16):
        x = random_x_init(model, rng, d_scale=0.3)
        nu = rng.uniform(0.7, 1.3) if trial % 3 else NZ0 + 0.5  # last: beyond the limit
        if trial % 4 == 3:  # a pinned surface: an equality row for DAQP
            mpc.set_reference_bounds("li", -3.0, -3.0)
        st = mpc.solve(x, nu, eps_nl=0.1)
        assert st.status is MPCStatus.SOLVED and not st.fallback_used
        qp = mpc.export_qp()
        z_ref = solve_clarabel(qp)
        z = mpc.last_solution()
        assert z is not None
        u_ref = (z_ref * qp.variable_scale)[qp.layout["u"]][:4] + TRIM_U
        np.testing.assert_allclose(st.plan.inputs_deg[0], u_ref, atol=EXACT_DEG)
        # the reconstructed states satisfy the dynamics and every row of the sparse QP
        Az = qp.A @ z
        assert np.all(Az >= qp.l - 1e-6) and np.all(Az <= qp.u + 1e-6)
        P = (qp.P + sp.triu(qp.P, 1).T).tocsc()
        f = float(0.5 * z @ (P @ z) + qp.q @ z)
        assert st.objective == pytest.approx(f, rel=1e-8, abs=1e-8)
        eff = st.plan.effective_position_deg[1:]
        assert np.all(eff >= lo - 1e-6) and np.all(eff <= hi + 1e-6)
        if trial % 4 == 3:
            assert st.reference.delta_eff_s_deg[0] == pytest.approx(-3.0, abs=1e-6)
            mpc.reset_reference_bounds()


def test_daqp_takes_the_condensed_hessian_as_positive_definite(model) -> None:  # type: ignore[no-untyped-def]
    """At the configured ``zero_tol`` DAQP factors the condensed Hessian without its
    semi-proximal regularization (with ``eps_prox = 0`` a pivot it took for singular would
    fail the set-up as non-convex, exit flag -5): one exact QP per solve. At DAQP 0.11's
    default 1e-11 the pivot of the offset variable ``t`` (the 1e-9 regularization) is taken
    for singular, which doubled the solve time (docs/performance.md)."""
    import daqp

    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver="daqp"))
    be = mpc.backend
    assert isinstance(be, DAQPBackend)
    m = be.C.shape[0] + be.n_simple
    bu, bl = np.full(m, 1e30), np.full(m, -1e30)
    f = np.zeros(be.H.shape[0])

    def setup_flag(zero_tol: float) -> int:
        d = daqp.Model()
        d.settings = {"eps_prox": 0.0, "zero_tol": zero_tol}
        flag, _ = d.setup(be.H, f, be.C, bu, bl, np.zeros(m, dtype=np.int32))
        return int(flag)

    assert setup_flag(DAQPSettings().zero_tol) >= 0
    assert setup_flag(1e-11) == -5  # DAQP's default: the t direction counts as singular


def test_daqp_iterates_once_on_an_unchanged_working_set_jsbsim() -> None:
    """The 60-s fault-free JSBSim run: nearly every step keeps the previous step's working
    set, and DAQP then takes one iteration (measured 98.5 % of the steps). At DAQP 0.11's
    ``zero_tol``/``refactor_tol`` (1e-11, 1e-9): 55 % (semi-proximal sub-problems); with
    only ``zero_tol`` changed: 37 % (a refactorization that changed nothing;
    docs/performance.md)."""
    from ftmpc.closed_loop import run_scenario
    from ftmpc.controller import ControllerConfig

    r = run_scenario("fault-free", config=ControllerConfig(mpc=MPCConfig(solver="daqp")))
    it = r.series["iterations"].to_numpy()
    assert np.mean(it == 1) >= 0.9, np.bincount(it)


def test_daqp_command_bounds_and_setup_once(model) -> None:  # type: ignore[no-untyped-def]
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver="daqp"))
    solver = mpc.solver
    mpc.set_reference_bounds("li", -2.5, -2.5)
    mpc.set_command_bounds("li", -2.5, -2.5)
    st = mpc.solve(random_x_init(model, np.random.default_rng(6), d_scale=0.0), NZ0 + 0.1)
    assert st.status is MPCStatus.SOLVED
    np.testing.assert_allclose(st.plan.inputs_deg[:, 0], -2.5, atol=1e-9)
    mpc.reset_command_bounds()
    mpc.reset_reference_bounds()
    st = mpc.solve(random_x_init(model, np.random.default_rng(7), d_scale=0.0), NZ0 + 0.1)
    assert st.status is MPCStatus.SOLVED
    assert mpc.solver is solver and mpc.setup_count == 1


_BITS_SCRIPT = textwrap.dedent(
    """
    import hashlib, numpy as np
    from ftmpc.control.mpc import MPCConfig, TrackingMPC
    from tests.linear_fixtures import FIXTURE_TRIM, fixture_model
    from tests.test_mpc import random_x_init
    model = fixture_model()
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver="daqp"))
    h = hashlib.sha256()
    b = mpc.backend
    for a in (b.H, b.C):
        h.update(np.ascontiguousarray(a).tobytes())
    rng = np.random.default_rng(11)
    for k in range(40):
        st = mpc.solve(random_x_init(model, rng, d_scale=0.3), rng.uniform(0.8, 1.2), eps_nl=0.05)
        h.update(st.plan.inputs_deg.tobytes())
        h.update(np.float64(st.objective).tobytes())
        h.update(mpc.last_solution().tobytes())
    print(h.hexdigest())
    """
)


def test_daqp_results_do_not_depend_on_the_blas_thread_count() -> None:
    """Campaign workers run with one BLAS thread, a user's process with one per core: the
    condensed set-up and the step's products must give the same bits either way (they are
    sparse products and numpy sums, never BLAS; they differed by ~1e-13 with BLAS)."""
    root = Path(__file__).resolve().parents[1]
    digests = []
    for threads in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        out = subprocess.run(
            [sys.executable, "-c", _BITS_SCRIPT],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        digests.append(out.stdout.strip())
    assert len(digests[0]) == 64 and digests[0] == digests[1]


def test_daqp_failed_solve_gives_the_same_fallback_as_osqp(model) -> None:  # type: ignore[no-untyped-def]
    """An iteration limit of 1 (no cold retry) fails every solve that needs more: the
    fallback applies the previous plan, then holds; non-finite input is flagged."""
    mpc = TrackingMPC(model, FIXTURE_TRIM, MPCConfig(horizon=5, solver="daqp"))
    x = np.zeros(model.n)
    good = mpc.solve(x, NZ0 + 0.1)
    assert good.status is MPCStatus.SOLVED
    sabotaged = TrackingMPC(
        model,
        FIXTURE_TRIM,
        MPCConfig(horizon=5, solver="daqp", daqp=DAQPSettings(iter_limit=1, cold_retry=False)),
    )
    st = sabotaged.solve(random_x_init(model, np.random.default_rng(5)), NZ0 + 0.4)
    assert st.fallback_used and st.status is MPCStatus.MAX_ITER_REACHED
    assert st.fallback_source is FallbackSource.HOLD_LAST
    np.testing.assert_array_equal(st.u0_deg, TRIM_U)
    bad = x.copy()
    bad[0] = np.nan
    st = mpc.solve(bad, NZ0)
    assert st.status is MPCStatus.INVALID_INPUT and st.fallback_source is FallbackSource.PREVIOUS_PLAN
    np.testing.assert_array_equal(st.u0_deg, good.plan.inputs_deg[1])
    assert DAQP_STATUS_MAP[1] is MPCStatus.SOLVED and not DAQP_STATUS_MAP[2].ok


_INTERRUPT_SCRIPT = textwrap.dedent("""
    import os, signal, sys, threading
    import numpy as np
    from ftmpc.control.mpc import MPCConfig, OSQPSettings, TrackingMPC
    from tests.linear_fixtures import FIXTURE_TRIM, fixture_model
    from tests.test_mpc import random_x_init
    model = fixture_model()
    # a long horizon and tolerances OSQP cannot meet: each solve runs ~seconds
    cfg = MPCConfig(solver="osqp", horizon=200, osqp=OSQPSettings(eps_abs=1e-15, eps_rel=1e-15,
                                                                  max_iter=10_000_000))
    mpc = TrackingMPC(model, FIXTURE_TRIM, cfg)
    rng = np.random.default_rng(0)
    x = random_x_init(model, rng)
    print("ready", flush=True)
    fallbacks = 0
    for k in range(50):
        st = mpc.solve(x, FIXTURE_TRIM.nz_g + 0.3)
        fallbacks += st.fallback_used
        print("solved", k, st.status.value, flush=True)
    print("finished fallbacks", fallbacks, flush=True)
""")


def test_sigint_during_an_osqp_solve_raises_keyboardinterrupt(tmp_path: Path) -> None:
    """OSQP catches SIGINT inside its solve and returns "interrupted": the backend turns
    that into KeyboardInterrupt (issue 11), so the run stops and records no fallback."""
    script = tmp_path / "interrupt.py"
    script.write_text(_INTERRUPT_SCRIPT)
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    import time

    time.sleep(1.0)  # inside the first solve (each takes seconds)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert "KeyboardInterrupt" in err, err
    assert "OSQP solve interrupted" in err, err  # raised by the backend, not by Python
    # the interrupted solve returned nothing (no "solved" line, no fallback, no finish)
    assert not any(line.startswith(("solved", "finished")) for line in out.splitlines()), out
    assert proc.returncode != 0


@pytest.fixture(scope="module")
def short_linear_run(tmp_path_factory, linear_model):  # type: ignore[no-untyped-def]
    from ftmpc.qp_export import run_and_export
    from ftmpc.scenarios import get_scenario

    path = tmp_path_factory.mktemp("qp") / "run.npz"
    s = get_scenario("stuck").with_(duration_s=4.0)  # fault at 2.65 s, reconfigurations
    result = run_and_export(s, path, plant="linear", model=linear_model)
    return s, path, result


def test_export_qp_file_replays_on_every_backend(short_linear_run, linear_model) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("clarabel")
    from ftmpc.bench import bench_qp_file
    from ftmpc.closed_loop import run_scenario
    from ftmpc.qp_export import load_qp_sequence

    s, path, result = short_linear_run
    plain = run_scenario(s, plant="linear", model=linear_model)
    cols = [c for c in plain.series.columns if c not in ("step_ms", "solve_ms")]
    assert plain.series[cols].equals(result.series[cols])  # the export changes nothing
    seq = load_qp_sequence(path)
    K = len(result.series)
    assert seq.q.shape[0] == seq.l.shape[0] == seq.x_init.shape[0] == K
    assert seq.P.shape[0] == seq.q.shape[1] and seq.A.shape == (seq.l.shape[1], seq.q.shape[1])
    np.testing.assert_array_equal(seq.u0_deg, result.series[[f"cmd_{x}" for x in SURFACES]])
    rep = bench_qp_file(path)
    assert rep["max_vector_mismatch"] == 0.0  # the rebuilt MPC gives the file's QPs
    d, o = rep["backends"]["daqp"], rep["backends"]["osqp"]
    # DAQP (exact) solves every step. OSQP hits its iteration limit once here, at the
    # stuck diagnosis (3.92 s: the commands pinned at delta_f against the command-rate rows
    # of issue 9): solved_inaccurate -> the documented fallback, recorded and not compared.
    assert d["fallbacks"] == 0 and d["compared_steps"] == K
    assert o["fallbacks"] <= 1 and o["compared_steps"] == K - o["fallbacks"]
    assert d["first_move_error_deg_max"] < EXACT_DEG
    assert o["first_move_error_deg_max"] < 0.1
    assert all(r["p99_cpu_ms"] >= r["p50_cpu_ms"] > 0 for r in (d, o))  # CPU-time figures beside the wall's


def _events(scenario: str, plant: str, solver: str, model) -> list[tuple[float, str, str]]:  # type: ignore[no-untyped-def]
    from ftmpc.closed_loop import run_scenario
    from ftmpc.controller import ControllerConfig

    r = run_scenario(
        scenario, plant=plant, model=model, config=ControllerConfig(mpc=MPCConfig(solver=solver))
    )
    # DAQP (exact) never falls back. OSQP may hit its iteration limit (1,500: ~25 ms, inside
    # Ts) once, at a stuck diagnosis where the pinned commands meet the command-rate rows
    # (measured: linear stuck at 3.92 s, solved_inaccurate -> the documented fallback).
    fallbacks = [e for e in r.events if e.kind == "solver_fallback"]
    assert len(fallbacks) <= (1 if solver == "osqp" else 0), fallbacks
    return [(round(e.t, 6), e.surface, e.kind) for e in r.events if e.kind != "solver_fallback"]


def _same_events(a: list[tuple[float, str, str]], b: list[tuple[float, str, str]], tol_s: float) -> None:
    key = sorted((s, k) for _, s, k in a)
    assert key == sorted((s, k) for _, s, k in b)  # the same events, per surface
    ta = {(s, k): t for t, s, k in a}
    tb = {(s, k): t for t, s, k in b}
    assert all(abs(ta[e] - tb[e]) <= tol_s + 1e-9 for e in ta), (a, b)


@pytest.mark.parametrize("scenario", ["stall-load", "stuck"])
def test_paper_scenario_events_identical_across_backends_linear(scenario, linear_model) -> None:  # type: ignore[no-untyped-def]
    """On the (left/right symmetric) linear plant the events agree to one controller period:
    measured, OSQP detects ``li`` one step before ``ri`` (its inexact first moves, up to
    ~0.1 deg, break the symmetry), DAQP (exact) both at once."""
    _same_events(
        _events(scenario, "linear", "osqp", linear_model),
        _events(scenario, "linear", "daqp", linear_model),
        tol_s=0.04,
    )


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["stall-load", "stuck"])
def test_paper_scenario_events_identical_across_backends_jsbsim(scenario, linear_model) -> None:  # type: ignore[no-untyped-def]
    """On JSBSim the paper scenarios' events are identical (times included), measured."""
    assert _events(scenario, "jsbsim", "osqp", linear_model) == _events(
        scenario, "jsbsim", "daqp", linear_model
    )


def test_solver_config_and_cli_option() -> None:
    from ftmpc.cli import DEFAULT_SOLVER, SOLVER_CHOICES, build_parser
    from ftmpc.config import from_mapping
    from ftmpc.control.mpc import SOLVERS
    from ftmpc.errors import ConfigError

    # the default backend is the exact one (README "Speed": exact, faster, no fallback over
    # the diagnosis validation campaign); the CLI's default is the config's
    assert SOLVER_CHOICES == SOLVERS and MPCConfig().solver == DEFAULT_SOLVER == "daqp"
    with pytest.raises(ConfigError, match=r"solver.*'cplex'"):
        MPCConfig(solver="cplex")
    cfg = from_mapping(MPCConfig, {"solver": "daqp", "daqp": {"iter_limit": 50}})
    assert cfg.daqp.iter_limit == 50
    with pytest.raises(ConfigError, match=r"MPCConfig\.daqp.*'tol'"):
        from_mapping(MPCConfig, {"daqp": {"tol": 1.0}})
    parser = build_parser()
    for cmd in (["run"], ["compare", "stuck"], ["bench"], ["calibrate"]):
        assert parser.parse_args([*cmd, "--solver", "daqp"]).solver == "daqp"
        assert parser.parse_args(cmd).solver == "daqp"
        assert parser.parse_args([*cmd, "--solver", "osqp"]).solver == "osqp"
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "--solver", "cplex"])


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_qp_cache_builds_once_and_changes_no_result(model, solver) -> None:  # type: ignore[no-untyped-def]
    """Campaign workers reuse the QP (ftmpc.control.mpc.cache): an MPC on a cached QP that
    another MPC already used gives the same bits as one that built its own."""
    from ftmpc.control.mpc import QPCache

    cfg = MPCConfig(solver=solver)
    cache = QPCache()
    rng = np.random.default_rng(21)
    steps = [(random_x_init(model, rng, d_scale=0.3), rng.uniform(0.8, 1.2)) for _ in range(15)]
    first = TrackingMPC(model, FIXTURE_TRIM, cfg, cache=cache)
    for x, nu in steps:
        first.solve(x, nu, eps_nl=0.05)
    again = TrackingMPC(model, FIXTURE_TRIM, cfg, cache=cache)
    fresh = TrackingMPC(model, FIXTURE_TRIM, cfg)
    assert again.qp is first.qp and fresh.qp is not first.qp and cache.builds == 1
    assert not first.qp.l0.flags.writeable  # shared: read-only
    for x, nu in steps:
        a, b = again.solve(x, nu, eps_nl=0.05), fresh.solve(x, nu, eps_nl=0.05)
        assert np.array_equal(a.u0_deg, b.u0_deg) and a.objective == b.objective
        assert np.array_equal(a.plan.inputs_deg, b.plan.inputs_deg)
    TrackingMPC(model, FIXTURE_TRIM, MPCConfig(solver=solver, horizon=10), cache=cache)
    assert cache.builds == 2 and len(cache) == 2


def test_export_replays_the_gust_feed_forward_share(tmp_path, linear_model) -> None:  # type: ignore[no-untyped-def]
    """With the gust nz feed-forward the MPC's ``forecast_nz_g`` is recorded and replayed:
    the rebuilt MPC's back-off sees the same nz, so it gives the file's QPs exactly."""
    pytest.importorskip("clarabel")
    from ftmpc.bench import bench_qp_file
    from ftmpc.controller import ControllerConfig
    from ftmpc.environments import in_environment
    from ftmpc.estimation import EstimatorConfig
    from ftmpc.qp_export import load_qp_sequence, run_and_export
    from ftmpc.scenarios import get_scenario

    s = in_environment(get_scenario("fault-free"), turbulence="light", seed=3).with_(duration_s=2.0)
    cfg = ControllerConfig(estimator=EstimatorConfig(gust_state=True, gust_nz_stages=10))
    path = tmp_path / "gust.npz"
    run_and_export(s, path, plant="jsbsim", config=cfg, model=linear_model)
    seq = load_qp_sequence(path)
    assert np.count_nonzero(seq.forecast_nz_g) > 0  # the feed-forward was on
    assert bench_qp_file(path, exact=False)["max_vector_mismatch"] == 0.0


def test_bench_jsbsim_alone_smoke(linear_model) -> None:  # type: ignore[no-untyped-def]
    """Smoke test of the bench's wrapper-over-raw figure (the medians over interleaved
    rounds on fresh plants are read off the code, not timed here): it runs the rounds asked
    for, and the wrapper, which does strictly more than bare ``fdm.run``, is the slower."""
    import dataclasses

    from ftmpc.bench import _jsbsim_alone
    from ftmpc.scenarios import get_scenario

    sc = dataclasses.replace(get_scenario("fault-free"), duration_s=2.0)
    r = _jsbsim_alone(sc, linear_model, rounds=3)
    assert r["jsbsim_rounds"] == 3
    assert r["wrapper_over_raw"] > 1.0 and r["wrapper_over_raw_cpu"] > 1.0
    assert r["jsbsim_wrapper_real_time_factor"] < r["jsbsim_raw_real_time_factor"]
