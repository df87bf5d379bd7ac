"""``ftmpc bench``: speed of the MPC step and of the closed loop, and that it is not bought
with wrong answers (SPEC Section 7; NOTES-qp.md).

One run of the paper's 60-s fault-free scenario on the JSBSim plant, recording every
step's QP vectors ``(q, l, u)`` (``P`` and ``A`` never change). Reported, all from this
one run on this machine (absolute times are noisy on shared machines; the ratios hold):

* MPC step time (estimator + FD + supervisor + QP update/solve + bookkeeping) p50/p99 [ms]
  and the OSQP solve time and iterations;
* closed-loop real-time factor (simulated time / wall time), and JSBSim alone;
* the recorded QP sequence re-solved by an exact interior-point solver (Clarabel): the
  largest first-move difference [deg], in physical units;
* the same QP sequence through cvxpy with Parameters (what a user would otherwise write),
  and the ratio of its solve time to ours.

Targets (SPEC Section 7): p99 < 1.5 ms, real-time factor > 50.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from aircraft.parameters import SURFACES
from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.controller import ControllerOutput, FaultTolerantController
from ftmpc.metrics import solver_stats
from ftmpc.scenarios import get_scenario
from trim import linearize


class _Recorder:
    """Wraps the controller and keeps each step's QP vectors and first move."""

    def __init__(self, inner: FaultTolerantController) -> None:
        self.inner = inner
        self.q: list[np.ndarray] = []
        self.l: list[np.ndarray] = []
        self.u: list[np.ndarray] = []
        self.u0: list[np.ndarray] = []
        self.ok: list[bool] = []

    def step(self, measurement: Any, nu_g: float) -> ControllerOutput:
        out = self.inner.step(measurement, nu_g)
        # Only the vectors (P and A never change): the closed loop times this whole call as
        # the MPC step, so the recording must cost next to nothing.
        q, l_, u_ = self.inner.mpc.qp_vectors()
        self.q.append(q)
        self.l.append(l_)
        self.u.append(u_)
        self.u0.append(out.command_deg.copy())
        step = self.inner.last_step
        self.ok.append(bool(step is not None and not step.fallback_used))
        return out


def _first_move(z: np.ndarray, qp: Any, trim: np.ndarray) -> np.ndarray:
    """Absolute first command [deg] from a scaled primal solution."""
    sl = qp.layout["u"]
    u = (qp.variable_scale * z)[sl][: len(SURFACES)]
    return trim + u


def run_benchmark(*, exact: bool = True, cvxpy: bool = True, max_cvxpy_steps: int = 300) -> dict[str, Any]:
    """Run the benchmark and return its figures (see module docstring)."""
    scenario = get_scenario("fault-free")
    model = linearize(scenario.flight_point)
    cfg = controller_config_for(scenario)
    ctrl = _Recorder(FaultTolerantController(model, cfg))
    result = simulate(scenario=scenario, plant=make_plant("jsbsim", scenario, model), controller=ctrl)
    stats = solver_stats(result)

    plant = make_plant("jsbsim", scenario, model)
    trim_cmd = plant.command_deg.copy()
    tic = time.perf_counter()
    for _ in range(round(scenario.duration_s / 0.04) - 1):
        plant.step(trim_cmd)
    jsbsim_alone = time.perf_counter() - tic

    out: dict[str, Any] = {
        "scenario": "fault-free", "plant": "jsbsim", "steps": len(ctrl.q),
        "mpc_step_ms": {"p50": stats["p50_ms"], "p99": stats["p99_ms"]},
        "osqp_solve_ms": {"p50": stats["solve_p50_ms"], "p99": stats["solve_p99_ms"]},
        "osqp_iterations": {"p50": stats["iterations_p50"], "max": stats["iterations_max"]},
        "fallbacks": stats["fallbacks"],
        "real_time_factor": result.meta["real_time_factor"],
        "jsbsim_alone_real_time_factor": scenario.duration_s / jsbsim_alone,
        "targets": {"mpc_step_p99_ms": 1.5, "real_time_factor": 50.0},
    }
    qp0 = ctrl.inner.mpc.export_qp()
    if exact:
        out["exact"] = _exact_check(ctrl, qp0, trim_cmd)
    if cvxpy:
        out["cvxpy"] = _cvxpy_check(ctrl, qp0, max_cvxpy_steps, stats["solve_p50_ms"])
    return out


def _exact_check(ctrl: _Recorder, qp0: Any, trim: np.ndarray) -> dict[str, Any]:
    try:
        import clarabel
    except ImportError:
        return {"skipped": "clarabel not installed (pip install ftmpc[check])"}
    P = sp.triu(qp0.P).tocsc()
    P = (P + sp.triu(P, 1).T).tocsc()
    A = qp0.A.tocsc()
    n = A.shape[1]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    errs, times, unsolved = [], [], 0
    for q, l_, u_, u0, ok in zip(ctrl.q, ctrl.l, ctrl.u, ctrl.u0, ctrl.ok, strict=True):
        if not ok:
            continue
        Ac, b, cones = _to_conic(A, l_, u_)
        tic = time.perf_counter()
        sol = clarabel.DefaultSolver(P, q, Ac, b, cones, settings).solve()
        times.append(time.perf_counter() - tic)
        if str(sol.status) != "Solved":
            unsolved += 1
            continue
        z = np.asarray(sol.x)[:n]
        errs.append(np.max(np.abs(_first_move(z, qp0, trim) - u0)))
    e = np.array(errs)
    return {
        "solver": "clarabel", "compared_steps": len(errs), "not_solved": unsolved,
        "first_move_error_deg": {"max": float(e.max()), "p99": float(np.percentile(e, 99)),
                                 "median": float(np.median(e))},
        "solve_ms_p50": 1e3 * float(np.median(times)),
    }


def _to_conic(A: sp.csc_matrix, l_: np.ndarray, u_: np.ndarray) -> tuple[Any, np.ndarray, list[Any]]:
    """``l <= A z <= u`` as Clarabel's ``A z + s = b, s in K`` (equalities, then two-sided)."""
    import clarabel

    eq = np.isfinite(l_) & np.isfinite(u_) & (np.abs(u_ - l_) < 1e-12)
    up = np.isfinite(u_) & ~eq
    lo = np.isfinite(l_) & ~eq
    blocks = [A[eq], A[up], -A[lo]]
    b = np.concatenate([u_[eq], u_[up], -l_[lo]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(up.sum() + lo.sum()))]
    return sp.vstack(blocks).tocsc(), b, cones


def _cvxpy_check(ctrl: _Recorder, qp0: Any, max_steps: int, ours_ms: float) -> dict[str, Any]:
    try:
        import cvxpy as cp
    except ImportError:
        return {"skipped": "cvxpy not installed (pip install ftmpc[check])"}
    P = sp.triu(qp0.P).tocsc()
    P = (P + sp.triu(P, 1).T).tocsc()
    n = P.shape[0]
    z = cp.Variable(n)
    q = cp.Parameter(n)
    lb = cp.Parameter(qp0.A.shape[0])
    ub = cp.Parameter(qp0.A.shape[0])
    big = 1e9
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(P)) + q @ z),
                      [qp0.A @ z >= lb, qp0.A @ z <= ub])
    times = []
    steps = min(max_steps, len(ctrl.q))
    for k in range(steps):
        q.value = ctrl.q[k]
        lb.value = np.maximum(ctrl.l[k], -big)
        ub.value = np.minimum(ctrl.u[k], big)
        tic = time.perf_counter()
        prob.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-4, eps_rel=1e-3, polishing=False)
        times.append(time.perf_counter() - tic)
    med = 1e3 * float(np.median(times[1:] if len(times) > 1 else times))
    return {"solver": "cvxpy+OSQP (Parameters)", "steps": steps, "solve_ms_p50": med,
            "ratio_to_ours": med / ours_ms if ours_ms > 0 else math.inf}


def format_report(b: dict[str, Any]) -> str:
    """Human-readable benchmark report."""
    lines = [
        f"ftmpc bench: {b['scenario']} scenario, {b['plant']} plant, {b['steps']} MPC steps",
        f"  MPC step        p50 {b['mpc_step_ms']['p50']:.3f} ms   p99 {b['mpc_step_ms']['p99']:.3f} ms"
        f"   (target p99 < {b['targets']['mpc_step_p99_ms']} ms)",
        f"  OSQP solve      p50 {b['osqp_solve_ms']['p50']:.3f} ms   p99 {b['osqp_solve_ms']['p99']:.3f} ms",
        f"  OSQP iterations p50 {b['osqp_iterations']['p50']:.0f}   max {b['osqp_iterations']['max']}"
        f"   fallbacks {b['fallbacks']}",
        f"  closed loop     {b['real_time_factor']:.1f}x real time "
        f"(target > {b['targets']['real_time_factor']:.0f}x);"
        f" JSBSim alone {b['jsbsim_alone_real_time_factor']:.0f}x",
    ]
    ex = b.get("exact")
    if ex and "skipped" not in ex:
        fe = ex["first_move_error_deg"]
        lines.append(f"  exact re-solve  {ex['solver']}: first-move error max {fe['max']:.2e} deg, "
                     f"p99 {fe['p99']:.2e}, median {fe['median']:.2e} over {ex['compared_steps']} steps"
                     f" ({ex['not_solved']} not solved); {ex['solve_ms_p50']:.2f} ms per solve")
    elif ex:
        lines.append(f"  exact re-solve  skipped: {ex['skipped']}")
    cv = b.get("cvxpy")
    if cv and "skipped" not in cv:
        lines.append(f"  cvxpy           {cv['solver']}: {cv['solve_ms_p50']:.2f} ms per solve, "
                     f"{cv['ratio_to_ours']:.1f}x our OSQP solve ({cv['steps']} steps)")
    elif cv:
        lines.append(f"  cvxpy           skipped: {cv['skipped']}")
    return "\n".join(lines)
