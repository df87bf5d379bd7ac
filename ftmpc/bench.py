"""``ftmpc bench``: speed of every MPC backend and of the closed loop, and that it is not
bought with wrong answers (SPEC Section 7; NOTES-qp.md).

One run on this machine, all figures from it (absolute times are noisy on shared machines;
the ratios between backends hold because they are measured interleaved):

1. **Closed loop**, the paper's 60-s fault-free scenario on the JSBSim plant,
   :data:`CLOSED_LOOP_ROUNDS` interleaved rounds per backend (medians reported, the rounds
   beside them): real-time factor (simulated / wall time), the controller step (estimator
   + FD + supervisor + MPC) p50/p99 and the controller time *excluding* the QP solve;
   ``jsbsim_raw_real_time_factor`` (bare ``fdm.run``, 6,000 frames) beside the plant
   wrapper's (``Plant.step`` with trim commands), in turn, medians of
   :data:`JSBSIM_ROUNDS` rounds. The MPC inputs for the replay come from one more run with
   ``--solver``, recorded (its speed figures are not used: the recording costs time).
2. **Interleaved replay**: the MPC inputs of every step of the closed loop run with
   ``--solver`` (estimate, reference, ``eps_nl``, bounds) are fed, step by step, to one
   fresh :class:`~ftmpc.control.mpc.TrackingMPC` per backend, in turn on the same step
   (nothing else runs in between: the exact and cvxpy solves come in later passes, so their
   allocations do not evict the backends' data from the caches). The :data:`VARIANTS`
   (other OSQP settings) run in a pass of their own, interleaved with each other and with a
   fresh MPC of the recorded backend that carries the chain of u_-1 and nz spread. Per
   backend: MPC step p50/p99 [ms] (vector build + solve + bookkeeping), iterations,
   fallbacks; the same in
   the thread's CPU time (``p50_cpu_ms``, ``p99_cpu_ms``; ``daqp_speedup_*_cpu``): on a
   shared machine the wall-clock p99 is the scheduler's ~4-ms time slices (a step
   preempted once), which the CPU time leaves out.
3. **Exactness**: every step's sparse QP re-solved by Clarabel (interior point, tolerances
   1e-10); the first move of each backend against it [deg].
4. **cvxpy**: the same QPs through cvxpy with Parameters and OSQP at *the same* OSQP
   settings, in turn with our OSQP step (a fresh MPC) on each of the first
   ``max_cvxpy_steps`` steps: ``ratio_to_ours`` = cvxpy median / our OSQP step median.
5. ``horizons``: the replay at other horizons N (each with its own closed loop run) for a
   scaling table.

A QP file written by ``ftmpc run --export-qp`` can be re-solved instead
(:func:`bench_qp_file`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.control.mpc import SOLVERS, MPCConfig, TrackingMPC
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.qp_export import RecordingMPC
from ftmpc.scenarios import get_scenario
from trim import linearize

TARGETS = {
    "daqp_step_p99_ms": 0.3,
    "daqp_speedup_vs_osqp": 4.0,
    "osqp_step_p99_ms": 1.0,
    "first_move_error_deg_max_daqp": 1e-4,
    "first_move_error_deg_p99_osqp": 0.015,
    "real_time_factor_best": 80.0,
    "real_time_factor_osqp": 45.0,
}
"""SPEC Section 7 / issue 10 targets the report is read against."""


def _pct(a: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(a), q)) if a else math.nan


def _closed_loop(
    model: Any, cfg: ControllerConfig, scenario: Any, record: bool
) -> tuple[Any, list[Any], FaultTolerantController]:
    ctrl = FaultTolerantController(model, cfg)
    rec = None
    if record:
        rec = RecordingMPC(ctrl.mpc)
        ctrl.mpc = rec  # type: ignore[assignment]
    result = simulate(scenario=scenario, plant=make_plant("jsbsim", scenario, model), controller=ctrl)
    return result, (rec.inputs if rec is not None else []), ctrl


def _set_bounds(mpc: TrackingMPC, ref: np.ndarray, cmd: np.ndarray) -> None:
    b = mpc.bounds
    if not np.array_equal(b.reference_view(), ref):
        b.set_all_reference(ref)
    if not np.array_equal(b.command_view(), cmd):
        b.reset_command()
        travel = b.travel
        from aircraft.parameters import SURFACES

        for i, s in enumerate(SURFACES):
            if not np.array_equal(cmd[i], travel[i]):
                b.set_command(s, cmd[i, 0], cmd[i, 1])


def _clarabel_first_move(
    mpc: TrackingMPC, qp_vecs: tuple[np.ndarray, ...], solver_data: Any
) -> np.ndarray | None:
    import clarabel

    P, A, settings = solver_data
    q, l_, u_ = qp_vecs
    Ac, b, cones = _to_conic(A, l_, u_)
    sol = clarabel.DefaultSolver(P, q, Ac, b, cones, settings).solve()
    if str(sol.status) != "Solved":
        return None
    z = np.asarray(sol.x)
    lay = mpc.layout["u"]
    return (mpc.qp.variable_scale * z)[lay][:4] + mpc.trim.delta_deg


def _to_conic(A: sp.csc_matrix, l_: np.ndarray, u_: np.ndarray) -> tuple[Any, np.ndarray, list[Any]]:
    """``l <= A z <= u`` as Clarabel's ``A z + s = b, s in K`` (equalities, then two-sided)."""
    import clarabel

    A = A.tocsr()
    eq = np.isfinite(l_) & np.isfinite(u_) & (np.abs(u_ - l_) < 1e-12)
    up = np.isfinite(u_) & ~eq
    lo = np.isfinite(l_) & ~eq
    blocks = [A[eq], A[up], -A[lo]]
    b = np.concatenate([u_[eq], u_[up], -l_[lo]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(up.sum() + lo.sum()))]
    return sp.vstack(blocks).tocsc(), b, cones


def _max_diff(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> float:
    """The largest difference between two ``(q, l, u)`` (inf where their infinities differ)."""
    out = 0.0
    for x, y in zip(a, b, strict=True):
        fin = np.isfinite(x)
        if not np.array_equal(fin, np.isfinite(y)) or not np.array_equal(x[~fin], y[~fin]):
            return math.inf
        if fin.any():
            out = max(out, float(np.max(np.abs(x[fin] - y[fin]))))
    return out


def _violation(A: sp.csc_matrix, z: np.ndarray, vecs: tuple[np.ndarray, ...]) -> float:
    """The largest violation of ``l <= A z <= u`` by a solution ``z``, in the QP's scaled
    units (0 when feasible; OSQP meets the rows only to its tolerance)."""
    _, l_, u_ = vecs
    Az = A @ z
    return float(max(0.0, np.max(l_ - Az), np.max(Az - u_)))


def _clarabel_setup(P_upper: sp.csc_matrix, A: sp.csc_matrix) -> Any:
    try:
        import clarabel
    except ImportError:
        return None
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    return sp.triu(P_upper).tocsc(), A.tocsc(), settings


class _CvxpyOSQP:
    """The same QP in cvxpy with Parameters, solved by OSQP at our OSQP settings."""

    def __init__(self, mpc: TrackingMPC) -> None:
        import cvxpy as cp

        qp = mpc.qp
        P = (qp.P + sp.triu(qp.P, 1).T).tocsc()
        n, m = P.shape[0], qp.A.shape[0]
        self.z = cp.Variable(n)
        self.q = cp.Parameter(n)
        self.lb = cp.Parameter(m)
        self.ub = cp.Parameter(m)
        self.prob = cp.Problem(
            cp.Minimize(0.5 * cp.quad_form(self.z, cp.psd_wrap(P)) + self.q @ self.z),
            [qp.A @ self.z >= self.lb, qp.A @ self.z <= self.ub],
        )
        s = mpc.config.osqp
        self.kw = {
            "eps_abs": s.eps_abs,
            "eps_rel": s.eps_rel,
            "max_iter": s.max_iter,
            "polishing": s.polishing,
            "adaptive_rho": s.adaptive_rho,
            "check_termination": s.check_termination,
            "rho": s.rho,
            "alpha": s.alpha,
            "scaling": s.scaling,
        }
        self.cp = cp

    def solve(self, q: np.ndarray, l_: np.ndarray, u_: np.ndarray) -> float:
        big = 1e9
        self.q.value = q
        self.lb.value = np.maximum(l_, -big)
        self.ub.value = np.minimum(u_, big)
        tic = time.perf_counter()
        self.prob.solve(solver=self.cp.OSQP, warm_start=True, **self.kw)
        return time.perf_counter() - tic


VARIANTS: dict[str, dict[str, Any]] = {
    "osqp_warm_previous": {"solver": "osqp", "osqp_warm_start": "previous"},
    "osqp_eps_1e-4": {"solver": "osqp", "osqp": {"eps_abs": 1e-4, "eps_rel": 1e-4}},
}
"""Extra configurations replayed beside the backends (reported under ``variants``):
OSQP warm-started from the unshifted previous solution, and OSQP at session 9's
tolerances (1e-4; the default is 5e-5, docs/osqp_tuning.md). An ``osqp`` entry is a
mapping of :class:`~ftmpc.control.mpc.config.OSQPSettings` changes."""


def _spread_snapshot(spread: Any) -> dict[str, Any] | None:
    """The fields of a step state's nz spread (:class:`~ftmpc.control.mpc.backoff.NzSpread`,
    the back-off's online estimate, which each MPC updates from its own plans), copied."""
    if spread is None:
        return None
    return {
        f.name: (v.copy() if isinstance(v, np.ndarray) else v)
        for f in dataclasses.fields(spread)
        for v in (getattr(spread, f.name),)
    }


def _copy_spread(spread: Any, snapshot: dict[str, Any] | None) -> None:
    """Set ``spread`` to ``snapshot`` in place (arrays copied into: the compiled step binds
    the spread's arrays by identity), so that every backend builds the back-off, hence the
    QP, of the recorded run's backend: otherwise an inexact backend's plans move its own
    spread and its "first-move error" mixes a different QP into the solver's error."""
    if spread is None or snapshot is None:
        return
    for name, v in snapshot.items():
        cur = getattr(spread, name)
        if isinstance(v, np.ndarray) and isinstance(cur, np.ndarray) and cur.shape == v.shape:
            np.copyto(cur, v)
        else:
            setattr(spread, name, v.copy() if isinstance(v, np.ndarray) else v)


def _variant_config(cfg: MPCConfig, changes: dict[str, Any]) -> MPCConfig:
    """``cfg`` with a :data:`VARIANTS` entry's changes (``osqp``: changes of its settings)."""
    ch = dict(changes)
    osqp_changes = ch.pop("osqp", None)
    if osqp_changes is not None:
        ch["osqp"] = dataclasses.replace(cfg.osqp, **osqp_changes)
    return dataclasses.replace(cfg, **ch)


def replay(
    model: Any,
    cfg: MPCConfig,
    inputs: list[Any],
    *,
    exact: bool = True,
    cvxpy_steps: int = 0,
    vectors: Any = None,
    variants: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Feed the recorded MPC inputs to one fresh MPC per backend, interleaved per step.

    ``vectors``: the recorded ``(q, l, u)`` per step (a QP file): Clarabel solves those, and
    their largest difference from the rebuilt MPC's vectors is reported."""
    op = model.operating_point
    from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS
    from ftmpc.prediction import build_prediction_model

    pm = build_prediction_model(model.continuous, dict(MODEL_ACTUATORS), CONTROL_PERIOD_S)
    mpcs = {s: TrackingMPC(pm, op, dataclasses.replace(cfg, solver=s)) for s in SOLVERS}
    for name, changes in (variants or {}).items():
        mpcs[name] = TrackingMPC(pm, op, _variant_config(cfg, changes))
    names = list(mpcs)
    any_mpc = mpcs[cfg.solver]  # the recorded run's backend
    times: dict[str, list[float]] = {s: [] for s in names}
    cpu_times: dict[str, list[float]] = {s: [] for s in names}
    iters: dict[str, list[int]] = {s: [] for s in names}
    fallbacks = dict.fromkeys(names, 0)
    errors: dict[str, list[float]] = {s: [] for s in names}
    csetup = _clarabel_setup(any_mpc.qp.P, any_mpc.qp.A) if exact else None
    cvx = None
    if cvxpy_steps:
        try:
            cvx = _CvxpyOSQP(any_mpc)
        except ImportError:
            cvx = None
    violation: dict[str, list[float]] = {s: [] for s in names}
    A_qp = any_mpc.qp.A
    not_solved = 0
    mismatch = 0.0
    perf, cpu = time.perf_counter, time.thread_time
    # pass 1: the backends in turn on each step, nothing else in between; pass 1b: the
    # variants in turn on each step, beside a fresh MPC of the recorded backend that
    # carries the chain (a variant interleaved in pass 1 slowed the backends' timed solves:
    # DAQP p50 0.14 -> 0.22 ms with two OSQP variants between its solves)
    firsts: list[dict[str, np.ndarray | None]] = [{} for _ in inputs]
    step_vecs: list[tuple[np.ndarray, ...]] = []

    def timed_pass(group: dict[str, TrackingMPC], chain: TrackingMPC, keep: tuple[str, ...]) -> float:
        """Every step through ``group`` in turn (``chain``, one of them, supplies every
        MPC's u_-1 and nz spread); figures of the names in ``keep``. Returns the largest
        QP-vector difference from pass 1's recorded backend (0: the same QP)."""
        worst = 0.0
        for k, (x, nu, eps, ref, cmd, *fc) in enumerate(inputs):  # fc: [forecast_nz_g]
            # command memory (issue 9): u_-1 is a QP parameter, and the back-off's nz spread
            # is state built from the plans; every backend gets the chain of the recorded
            # run's backend, so that all solve the same QP as Clarabel (max_qp_mismatch 0)
            u_prev = chain.state.last_u0.copy()
            spread = _spread_snapshot(chain.state.spread)
            for mpc in group.values():
                mpc.state.last_u0 = u_prev.copy()
            first = firsts[k]
            for s, mpc in group.items():
                _set_bounds(mpc, ref, cmd)
                _copy_spread(mpc.state.spread, spread)
                tic, tic_cpu = perf(), cpu()
                st = mpc.solve(x, nu, eps, *fc)
                t, tc = perf() - tic, cpu() - tic_cpu
                if s in keep:
                    times[s].append(t)
                    cpu_times[s].append(tc)
                    iters[s].append(st.iterations)
                    fallbacks[s] += bool(st.fallback_used)
                    first[s] = None if st.fallback_used else st.plan.inputs_deg[0]
            # the checks after the step's timed solves, and only their scalars kept
            # (copies held per step and backend grew the process by ~100 MB a replay)
            vecs_s = {s: group[s].qp_vectors() for s in keep}  # (copies)
            for s in keep:
                z = None if first[s] is None else group[s].last_solution()
                if z is not None:
                    violation[s].append(_violation(A_qp, z, vecs_s[s]))
            if chain is any_mpc:
                step_vecs.append(vecs_s[cfg.solver])
            for s in keep:  # the same QP for all (the check of the chain above)
                worst = max(worst, _max_diff(vecs_s[s], step_vecs[k]))
        return worst

    qp_mismatch = timed_pass({s: mpcs[s] for s in SOLVERS}, any_mpc, SOLVERS)
    variant_names = tuple(n for n in names if n not in SOLVERS)
    if variant_names:
        chain_mpc = TrackingMPC(pm, op, cfg)
        group = {"chain": chain_mpc, **{n: mpcs[n] for n in variant_names}}
        qp_mismatch = max(qp_mismatch, timed_pass(group, chain_mpc, variant_names))
    # pass 2: cvxpy and our OSQP step (a fresh MPC) in turn on the first cvxpy_steps steps
    cvx_times: list[float] = []
    ours_on_cvx_steps: list[float] = []
    if cvx is not None:
        mpc_c = TrackingMPC(pm, op, dataclasses.replace(cfg, solver="osqp"))
        for (x, nu, eps, ref, cmd, *fc), vecs in zip(inputs[:cvxpy_steps], step_vecs, strict=False):
            _set_bounds(mpc_c, ref, cmd)
            tic = perf()
            mpc_c.solve(x, nu, eps, *fc)
            ours_on_cvx_steps.append(perf() - tic)
            cvx_times.append(cvx.solve(*vecs))
    # pass 3: the exact re-solve (Clarabel) of every step
    for k, vecs in enumerate(step_vecs):
        if vectors is not None:
            rec_v = vectors[k]
            for a, b in zip(vecs, rec_v, strict=True):
                fin = np.isfinite(a) & np.isfinite(b)
                if not np.array_equal(np.isfinite(a), np.isfinite(b)):
                    mismatch = math.inf
                elif fin.any():
                    mismatch = max(mismatch, float(np.max(np.abs(a[fin] - b[fin]))))
            vecs = rec_v
        if csetup is None:
            continue
        u_ref = _clarabel_first_move(any_mpc, vecs, csetup)
        if u_ref is None:
            not_solved += 1
            continue
        for s in names:
            f = firsts[k][s]
            if f is not None:
                errors[s].append(float(np.max(np.abs(f - u_ref))))
    out: dict[str, Any] = {
        "steps": len(inputs),
        "horizon": cfg.horizon,
        "max_vector_mismatch": mismatch if vectors is not None else None,
        "max_qp_mismatch": qp_mismatch,
        "n_variables": any_mpc.n_variables,
        "n_constraints": any_mpc.n_constraints,
        "backends": {},
        "variants": {},
    }
    for s in names:
        t = [1e3 * v for v in times[s]]
        tc = [1e3 * v for v in cpu_times[s]]
        e = errors[s]
        out["backends" if s in SOLVERS else "variants"][s] = {
            "p50_ms": _pct(t, 50),
            "p99_ms": _pct(t, 99),
            "p50_cpu_ms": _pct(tc, 50),
            "p99_cpu_ms": _pct(tc, 99),
            "max_ms": max(t) if t else math.nan,
            "iterations_p50": _pct(iters[s], 50),
            "iterations_p99": _pct(iters[s], 99),
            "iterations_max": int(max(iters[s])) if iters[s] else 0,
            "constraint_violation_max": max(violation[s]) if violation[s] else math.nan,
            "fallbacks": fallbacks[s],
            "first_move_error_deg_max": max(e) if e else math.nan,
            "first_move_error_deg_p99": _pct(e, 99),
            "compared_steps": len(e),
        }
    b = out["backends"]
    out["daqp_speedup_p50"] = b["osqp"]["p50_ms"] / b["daqp"]["p50_ms"]
    out["daqp_speedup_p99"] = b["osqp"]["p99_ms"] / b["daqp"]["p99_ms"]
    out["daqp_speedup_p50_cpu"] = b["osqp"]["p50_cpu_ms"] / b["daqp"]["p50_cpu_ms"]
    out["daqp_speedup_p99_cpu"] = b["osqp"]["p99_cpu_ms"] / b["daqp"]["p99_cpu_ms"]
    out["exact"] = (
        {"solver": "clarabel (tol 1e-10)", "not_solved": not_solved}
        if csetup is not None
        else {"skipped": "clarabel not installed"}
    )
    if cvx is not None and cvx_times:
        med = 1e3 * float(np.median(cvx_times[1:] or cvx_times))
        ours = 1e3 * float(np.median(ours_on_cvx_steps[1:] or ours_on_cvx_steps))
        out["cvxpy"] = {
            "solver": "cvxpy+OSQP (Parameters, our OSQP settings)",
            "steps": len(cvx_times),
            "solve_ms_p50": med,
            "ours_ms_p50": ours,
            "ratio_to_ours": med / ours if ours > 0 else math.inf,
        }
    elif cvxpy_steps:
        out["cvxpy"] = {"skipped": "cvxpy not installed (pip install ftmpc[check])"}
    return out


def _closed_loop_figures(result: Any) -> dict[str, Any]:
    """A closed-loop run's speed figures: real-time factor, controller step p50/p99 [ms],
    controller time outside the MPC solve p50 [µs], fallbacks."""
    step = result.series["step_ms"].to_numpy()
    solve = result.series["solve_ms"].to_numpy()
    return {
        "real_time_factor": result.meta["real_time_factor"],
        "controller_step_ms": {"p50": float(np.median(step)), "p99": float(np.percentile(step, 99))},
        "controller_minus_mpc_us_p50": 1e3 * float(np.median(step - solve)),
        "fallbacks": int(result.series["fallback"].sum()),
    }


CLOSED_LOOP_ROUNDS = 3
"""Closed-loop rounds per backend in :func:`run_benchmark` (every backend once per round, in
turn); the figures reported are the medians over the rounds (:func:`_median_figures`): one
run per backend was at the mercy of the machine's load (session 9: DAQP 69x at load ~1,
103x on a quiet machine)."""


def _median_figures(rounds: list[dict[str, Any]]) -> dict[str, Any]:
    """The median of each :func:`_closed_loop_figures` figure over the rounds (each figure's
    own median: they need not come from the same round), fallbacks summed, and the rounds'
    real-time factors (``real_time_factor_rounds``, in run order) and count (``rounds``)."""
    med = statistics.median
    return {
        "real_time_factor": med(r["real_time_factor"] for r in rounds),
        "controller_step_ms": {k: med(r["controller_step_ms"][k] for r in rounds) for k in ("p50", "p99")},
        "controller_minus_mpc_us_p50": med(r["controller_minus_mpc_us_p50"] for r in rounds),
        "fallbacks": sum(r["fallbacks"] for r in rounds),
        "real_time_factor_rounds": [r["real_time_factor"] for r in rounds],
        "rounds": len(rounds),
    }


JSBSIM_ROUNDS = 3
"""Interleaved wrapper / raw rounds of :func:`_jsbsim_alone` (the median is reported)."""


def _jsbsim_alone(scenario: Any, model: Any, rounds: int = JSBSIM_ROUNDS) -> dict[str, float]:
    """``Plant.step`` with trim commands against bare ``fdm.run`` (4 frames a step) over the
    scenario's duration, ``rounds`` times in turn on fresh plants: the real-time factors and
    the wrapper/raw ratios (wall and thread CPU time) are the medians over the rounds (one
    shot each was at the mercy of the machine's load)."""
    n_steps = round(scenario.duration_s / 0.04)
    sim = (n_steps - 1) * 0.04
    raw_w, raw_c, wrap_w, wrap_c = [], [], [], []
    for _ in range(rounds):
        plant = make_plant("jsbsim", scenario, model)
        trim_cmd = plant.command_deg.copy()
        tic, tic_cpu = time.perf_counter(), time.thread_time()
        for _ in range(n_steps - 1):
            plant.step(trim_cmd)
        wrap_w.append(time.perf_counter() - tic)
        wrap_c.append(time.thread_time() - tic_cpu)
        fdm = make_plant("jsbsim", scenario, model).aircraft.fdm  # type: ignore[attr-defined]
        tic, tic_cpu = time.perf_counter(), time.thread_time()
        for _ in range(4 * (n_steps - 1)):
            fdm.run()
        raw_w.append(time.perf_counter() - tic)
        raw_c.append(time.thread_time() - tic_cpu)
    med = statistics.median
    return {
        "jsbsim_raw_real_time_factor": sim / med(raw_w),
        "jsbsim_wrapper_real_time_factor": sim / med(wrap_w),
        "wrapper_over_raw": med(w / r for w, r in zip(wrap_w, raw_w, strict=True)),
        "wrapper_over_raw_cpu": med(w / r for w, r in zip(wrap_c, raw_c, strict=True)),
        "jsbsim_rounds": rounds,
    }


def run_benchmark(
    *,
    exact: bool = True,
    cvxpy: bool = True,
    max_cvxpy_steps: int = 300,
    solver: str = MPCConfig.solver,
    horizons: tuple[int, ...] = (),
    closed_loop_rounds: int = CLOSED_LOOP_ROUNDS,
) -> dict[str, Any]:
    """Run the benchmark and return its figures (module docstring). ``solver``: the backend
    whose closed-loop run is recorded and replayed (default: the project's,
    :attr:`MPCConfig.solver`, as ``ftmpc bench``'s ``--solver``). ``closed_loop_rounds``:
    interleaved closed-loop rounds per backend (:func:`_median_figures`; >= 1).
    ``machine_load``: the
    1-min load average at the start and the end and the CPU count (absolute times on a
    loaded machine are inflated; the ratios between interleaved backends much less)."""
    n_rounds = closed_loop_rounds
    if isinstance(n_rounds, bool) or not isinstance(n_rounds, int) or n_rounds < 1:
        raise ValueError(f"closed_loop_rounds must be an integer >= 1, got {closed_loop_rounds!r}")
    load0 = _load_average()
    scenario = get_scenario("fault-free")
    model = linearize(scenario.flight_point)
    base = controller_config_for(scenario)
    out: dict[str, Any] = {
        "scenario": "fault-free",
        "plant": "jsbsim",
        "recorded_with": solver,
        "targets": TARGETS,
    }
    cfgs = {s: dataclasses.replace(base, mpc=dataclasses.replace(base.mpc, solver=s)) for s in SOLVERS}
    # the recording run gives the replay its inputs only: the recording's copies sit between
    # the controller's step timer and the solve's, so its speed figures are not used
    _, inputs, _ = _closed_loop(model, cfgs[solver], scenario, record=True)
    rounds: dict[str, list[dict[str, Any]]] = {s: [] for s in SOLVERS}
    for _ in range(closed_loop_rounds):  # interleaved: every backend once per round
        for s in SOLVERS:
            result, _, _ = _closed_loop(model, cfgs[s], scenario, record=False)
            rounds[s].append(_closed_loop_figures(result))
    closed = {s: _median_figures(rounds[s]) for s in SOLVERS}
    rep = replay(
        model, base.mpc, inputs, exact=exact, cvxpy_steps=max_cvxpy_steps if cvxpy else 0, variants=VARIANTS
    )
    out["variants"] = rep["variants"]
    out["steps"] = rep["steps"]
    out["max_qp_mismatch"] = rep["max_qp_mismatch"]
    out["backends"] = rep["backends"]
    for s in SOLVERS:
        out["backends"][s]["real_time_factor"] = closed[s]["real_time_factor"]
        out["backends"][s]["closed_loop"] = closed[s]
    out["daqp_speedup_p50"] = rep["daqp_speedup_p50"]
    out["daqp_speedup_p99"] = rep["daqp_speedup_p99"]
    out["daqp_speedup_p50_cpu"] = rep["daqp_speedup_p50_cpu"]
    out["daqp_speedup_p99_cpu"] = rep["daqp_speedup_p99_cpu"]
    out["exact"] = rep["exact"]
    if "cvxpy" in rep:
        out["cvxpy"] = rep["cvxpy"]
    out.update(_jsbsim_alone(scenario, model))
    if horizons:
        table = []
        for N in horizons:
            mcfg = dataclasses.replace(base.mpc, horizon=N, solver=solver)
            cfg = dataclasses.replace(base, mpc=mcfg)
            _, rec_n, _ = _closed_loop(model, cfg, scenario, record=True)
            r = replay(model, mcfg, rec_n, exact=exact, cvxpy_steps=0)
            table.append(
                {
                    "horizon": N,
                    "n_variables": r["n_variables"],
                    "n_constraints": r["n_constraints"],
                    **{
                        f"{s}_{k}": r["backends"][s][k]
                        for s in SOLVERS
                        for k in ("p50_ms", "p99_ms", "first_move_error_deg_max", "fallbacks")
                    },
                }
            )
        out["horizons"] = table
    out["machine_load"] = {
        "load_average_1min_start": load0,
        "load_average_1min_end": _load_average(),
        "cpu_count": os.cpu_count(),
    }
    return out


def _load_average() -> float | None:
    """The 1-min load average (None where the OS has none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return None


def bench_qp_file(path: str | Path, *, exact: bool = True) -> dict[str, Any]:
    """Re-solve an exported QP sequence (``ftmpc run --export-qp``) with every backend and
    Clarabel, interleaved per step (:mod:`ftmpc.qp_export`)."""
    from ftmpc.qp_export import load_qp_sequence

    seq = load_qp_sequence(path)
    cfg = MPCConfig(**seq.config)
    inputs = list(seq.inputs())
    vectors = list(zip(seq.q, seq.l, seq.u, strict=True))
    rep = replay(seq.linear_model(), cfg, inputs, exact=exact, cvxpy_steps=0, vectors=vectors)
    rep["file"] = str(path)
    rep["scenario"] = seq.meta.get("scenario")
    return rep


def format_report(b: dict[str, Any]) -> str:
    """Human-readable benchmark report."""
    lines = [
        f"ftmpc bench: {b.get('scenario', 'QP file')} scenario, {b.get('steps')} MPC steps "
        f"(replayed on every backend, interleaved)"
    ]
    for s, r in b["backends"].items():
        lines.append(
            f"  {s:5s} MPC step p50 {r['p50_ms']:.3f} ms  p99 {r['p99_ms']:.3f} ms  iterations "
            f"p50 {r['iterations_p50']:.0f} p99 {r.get('iterations_p99', math.nan):.0f} "
            f"max {r['iterations_max']}  fallbacks "
            f"{r['fallbacks']}  first move vs Clarabel max {r['first_move_error_deg_max']:.2e} "
            f"p99 {r['first_move_error_deg_p99']:.2e} deg"
        )
        if "p50_cpu_ms" in r:
            cpu = f"p50 {r['p50_cpu_ms']:.3f} ms p99 {r['p99_cpu_ms']:.3f} ms"
            lines.append(f"        CPU time per step {cpu}")
        if "closed_loop" in r:
            c = r["closed_loop"]
            lines.append(
                f"        closed loop {r['real_time_factor']:.1f}x real time"
                + (
                    f" (median of {c['rounds']} rounds: "
                    + " / ".join(f"{v:.1f}" for v in c["real_time_factor_rounds"])
                    + ")"
                    if "real_time_factor_rounds" in c
                    else ""
                )
                + "; controller step "
                f"p50 {c['controller_step_ms']['p50']:.3f} ms p99 "
                f"{c['controller_step_ms']['p99']:.3f} ms; controller minus MPC "
                f"{c['controller_minus_mpc_us_p50']:.0f} us (p50)"
            )
    for s, r in b.get("variants", {}).items():
        lines.append(
            f"  {s}: p50 {r['p50_ms']:.3f} ms  p99 {r['p99_ms']:.3f} ms  iterations p50 "
            f"{r['iterations_p50']:.0f} p99 {r.get('iterations_p99', math.nan):.0f}  "
            "first move vs Clarabel max "
            f"{r['first_move_error_deg_max']:.2e} p99 {r['first_move_error_deg_p99']:.2e} deg"
        )
    if "daqp_speedup_p50" in b:
        lines.append(
            f"  DAQP faster than OSQP: {b['daqp_speedup_p50']:.1f}x (p50), {b['daqp_speedup_p99']:.1f}x (p99)"
            + (
                f"; in CPU time {b['daqp_speedup_p50_cpu']:.1f}x / {b['daqp_speedup_p99_cpu']:.1f}x"
                if "daqp_speedup_p50_cpu" in b
                else ""
            )
        )
    if "jsbsim_raw_real_time_factor" in b:
        lines.append(
            f"  JSBSim raw fdm.run {b['jsbsim_raw_real_time_factor']:.0f}x real time, "
            f"plant wrapper {b['jsbsim_wrapper_real_time_factor']:.0f}x "
            f"({b['wrapper_over_raw']:.2f}x raw; {b.get('wrapper_over_raw_cpu', math.nan):.2f}x in CPU time)"
        )
    ml = b.get("machine_load")
    if ml and ml.get("load_average_1min_start") is not None:
        lines.append(
            f"  machine load    {ml['load_average_1min_start']:.1f} -> {ml['load_average_1min_end']:.1f} "
            f"(1-min average, {ml['cpu_count']} CPUs): absolute times inflated above ~1 per CPU"
        )
    cv = b.get("cvxpy")
    if cv and "skipped" not in cv:
        lines.append(
            f"  cvxpy           {cv['solver']}: {cv['solve_ms_p50']:.2f} ms per solve, "
            f"{cv['ratio_to_ours']:.1f}x our OSQP step ({cv['steps']} steps)"
        )
    elif cv:
        lines.append(f"  cvxpy           skipped: {cv['skipped']}")
    for row in b.get("horizons", []):
        lines.append(
            f"  N = {row['horizon']:3d} ({row['n_variables']} variables): "
            + "  ".join(f"{s} p50 {row[f'{s}_p50_ms']:.3f} p99 {row[f'{s}_p99_ms']:.3f} ms" for s in SOLVERS)
        )
    return "\n".join(lines)
