"""One MPC step: (QP, backend, run-time state, estimate, bounds, eps_nl) -> plan.

:func:`mpc_step` builds the parameter vector ``p`` of the QP
(:class:`~ftmpc.control.mpc.blocks.ParameterLayout`) from the estimate ``x_init``, the
reference ν, the mismatch bound ``ε_nl`` (the tightening ``E ε_nl`` of (7e)) and the
surface bounds (:class:`~ftmpc.control.mpc.bounds.SurfaceBounds`: ``g_θ`` and command
bounds, inputs of the step), hands the vectors to the backend, solves, and turns the
solution into an :class:`~ftmpc.control.mpc.results.MPCStep`.

**Fallback** (any status other than solved, also "solved inaccurate", and non-finite
inputs): apply the previous good plan's next input (the plan shifted by the steps since it
was computed) or, when that plan is used up or absent, hold the last command.
:attr:`MPCStep.fallback_used` flags it; nothing is raised mid-run, except
``KeyboardInterrupt`` from an interrupted solve (never a fallback).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftmpc.control.mpc.backends.base import Backend, SolveResult, StepParameters
from ftmpc.control.mpc.backoff import NzSpread, stationary_factor, z_quantile
from ftmpc.control.mpc.bounds import SurfaceBounds
from ftmpc.control.mpc.kernel_step import KERNEL as _K
from ftmpc.control.mpc.kernel_step import compiled_step as _compiled_step
from ftmpc.control.mpc.qp import TrackingQP
from ftmpc.control.mpc.results import (
    ArtificialReference,
    FallbackSource,
    MPCInputError,
    MPCPlan,
    MPCStatus,
    MPCStep,
    _SolvedPlan,
    _SolvedPlanStates,
    _SolvedReference,
    _SolvedStep,
)

Array = NDArray[np.float64]


@dataclass
class StepState:
    """The run-time state between steps (explicit and inspectable).

    Attributes:
        good_plan: the last successful plan (``None`` before the first).
        steps_since_good: steps since it was computed.
        last_u0: the last applied command, absolute [deg].
        last_solution: returns the scaled ``z`` of the last successful solve.
        bounds_version: the :attr:`SurfaceBounds.version` the cached vectors below are for.
        g_dev: ``[g_lo; g_hi]`` deviations from trim [deg].
        l_base, u_base: ``l0``/``u0`` of the QP with the command bounds in.
        spread: the online nz spread of the chance constraint (``None`` when off).
    """

    last_u0: Array
    good_plan: MPCPlan | None = None
    steps_since_good: int = 0
    last_solution: Any = None
    bounds_version: int = -1
    g_dev: Array = field(default_factory=lambda: np.zeros(0))
    l_base: Array = field(default_factory=lambda: np.zeros(0))
    u_base: Array = field(default_factory=lambda: np.zeros(0))
    spread: NzSpread | None = None


def new_state(qp: TrackingQP) -> StepState:
    """The state of a new run (no plan, last command = trim, spread at its prior)."""
    pr = qp.problem
    cfg = pr.config
    spread = None
    if cfg.nz_violation_probability is not None:
        spread = NzSpread.new(pr.N, cfg.nz_spread_prior_g, pr.ts, cfg.nz_spread_window_s)
    return StepState(last_u0=pr.trim.delta_deg.copy(), spread=spread)


def steady_nz_bounds(qp: TrackingQP, eps_nl: float, backoff_g: float = 0.0) -> tuple[float, float, bool]:
    """(7e): the steady nz interval (deviations [g]) tightened by the margin and either the
    chance-constraint back-off ``b_s = z σ_∞`` or, without it, ``k_ε ε_nl`` (capped); clamped to its
    midpoint when empty (third value ``True``). The back-off replaces the ε_nl tightening:
    its σ already contains the one-step mismatch ε_nl measures, and adding an uncalibrated
    term on top would move the plateau off the designed ``limit - b``."""
    cfg = qp.problem.config
    lo, hi = qp.problem.nz_dev_bounds
    m = cfg.steady_nz_margin_g + backoff_g
    lo, hi = lo + m, hi - m
    if cfg.tightening and cfg.nz_violation_probability is None:  # the back-off replaces it
        t = min(cfg.k_eps_g * max(eps_nl, 0.0), cfg.tightening_max_g)
        lo, hi = lo + t, hi - t
    clamped = lo > hi
    if clamped:
        lo = hi = 0.5 * (lo + hi)
    return lo, hi, clamped


def sync_bounds(qp: TrackingQP, state: StepState, bounds: SurfaceBounds) -> None:
    """Refresh the bound-dependent vectors of ``state`` if ``bounds`` changed."""
    if state.bounds_version == bounds.version:
        return
    pr = qp.problem
    trim = pr.trim.delta_deg
    g = bounds.reference_view() - trim[:, None]
    state.g_dev = np.concatenate([g[:, 0], g[:, 1]])
    l_base, u_base = qp.l0.copy(), qp.u0.copy()
    cmd = bounds.command_view()
    for i in np.flatnonzero(bounds.command_bounded()).tolist():
        rows = qp.cmd_rows[i]
        l_base[rows] = (cmd[i, 0] - trim[i]) / pr.su[i]
        u_base[rows] = (cmd[i, 1] - trim[i]) / pr.su[i]
    state.l_base, state.u_base = l_base, u_base
    state.bounds_version = bounds.version


def previous_command(qp: TrackingQP, state: StepState, bounds: SurfaceBounds) -> Array:
    """``u_{-1}`` of the command memory [deg, absolute]: the last applied command clipped to
    the step's command bounds (a surface the supervisor has just pinned jumps to its
    bound once; holding ``u_{-1}`` is then always a plan that meets the rate rows)."""
    cmd_b = bounds.command_view()
    return np.minimum(np.maximum(state.last_u0, cmd_b[:, 0]), cmd_b[:, 1])


def parameters(
    qp: TrackingQP,
    state: StepState,
    x: Array,
    nzs_lo: float,
    nzs_hi: float,
    nu_dev: float,
    u_prev: Array | None = None,
    backoff: Array | None = None,
) -> StepParameters:
    """The step's :class:`StepParameters` (``p`` in the named layout; ``u_prev`` [deg,
    absolute], default the last applied command, used with command memory only)."""
    pr, pl = qp.problem, qp.parameters
    # p in its layout order (x_init, w, g_lo, g_hi, nz_s_lo, nz_s_hi, nu, u_prev, nz_backoff):
    # copies of the same values, one concatenation (tests/test_mpc_structure.py pins the order)
    d = x[pr.pa]
    parts = [x[pr.dy], d, state.g_dev, np.array((nzs_lo, nzs_hi, nu_dev))]
    pq_parts = [d, np.array((nu_dev,))]
    if pl.n_memory:
        um = (state.last_u0 if u_prev is None else u_prev) - pr.trim.delta_deg
        parts.append(um)
        pq_parts.append(um)
    if pl.n_backoff:
        b = np.zeros(pl.n_backoff) if backoff is None else np.asarray(backoff, dtype=float)
        if b.shape != (pl.n_backoff,):
            raise ValueError(f"backoff must have shape ({pl.n_backoff},), got {b.shape}")
        parts.append(b)
    p = np.concatenate(parts)
    if p.shape != (pl.n,):  # (the slice assignments this replaced raised on a wrong length)
        raise ValueError(f"the parameter vector p has {p.shape[0]} entries, its layout {pl.n}")
    pq = np.concatenate(pq_parts)
    return StepParameters.of(p, pq, state.l_base, state.u_base, state.bounds_version)


def mpc_step(
    qp: TrackingQP,
    backend: Backend,
    state: StepState,
    bounds: SurfaceBounds,
    x_init: Any,
    nu_nz_abs_g: float,
    eps_nl: float = 0.0,
    forecast_nz_g: float = 0.0,
) -> MPCStep:
    """Solve (7)-(8) for the estimate ``x_init`` (augmented state of eq. (6), deviations),
    the reference ν [g, absolute] and ``eps_nl``, with ``bounds``; update ``state``.

    ``forecast_nz_g`` [g]: the share of ``x_init``'s ``d_nz`` that forecasts nz (the gust
    feed-forward, ``EstimatorConfig.gust_nz_stages``) rather than estimating it now; the
    back-off's spread estimate observes the current nz without it (:func:`_backoff`).

    Raises:
        MPCInputError: ``x_init`` of the wrong shape. (Solver trouble: fallback.)
        KeyboardInterrupt: the solve was interrupted.
    """
    if _K is not None and state.spread is not None and qp.problem.memory:
        compiled = _compiled_step(qp, backend, state, bounds, x_init, nu_nz_abs_g, eps_nl, forecast_nz_g)
        if compiled is not None:
            return compiled
    t0 = time.perf_counter()
    pr = qp.problem
    x = np.asarray(x_init, dtype=float)
    n = pr.model.layout.n
    if x.shape != (n,):
        raise MPCInputError(f"x_init must have shape ({n},), got {x.shape}")
    eps_ok = math.isfinite(eps_nl)
    x_ok = int(np.count_nonzero(np.isfinite(x))) == n  # (ndarray.all() costs 3x more)
    backoff = _backoff(qp, state, x, nu_nz_abs_g, forecast_nz_g, x_ok)
    b_s = _steady_backoff(qp, state)
    nzs_lo, nzs_hi, clamped = steady_nz_bounds(qp, float(eps_nl) if eps_ok else 0.0, b_s)
    nz_trim = pr.trim.nz_g
    bounds_abs = (nzs_lo + nz_trim, nzs_hi + nz_trim)
    if not (eps_ok and math.isfinite(nu_nz_abs_g) and x_ok):
        return fallback(qp, state, MPCStatus.INVALID_INPUT, 0, t0, clamped, bounds_abs, backoff)
    sync_bounds(qp, state, bounds)
    # ν saturated to the steady nz interval widened by nz_scale/2 (package docstring).
    band = 0.5 * pr.sig
    nu_dev = min(max(float(nu_nz_abs_g) - nz_trim, nzs_lo - band), nzs_hi + band)
    u_prev = previous_command(qp, state, bounds) if pr.memory else None
    params = parameters(qp, state, x, nzs_lo, nzs_hi, nu_dev, u_prev, backoff)
    backend.update(params)
    res = backend.solve()
    if not res.status.ok or res.tail is None or res.full is None:
        return fallback(qp, state, res.status, res.iterations, t0, clamped, bounds_abs, backoff)
    return _solved_step(
        qp, state, bounds, params, res, t0, nu_nz_abs_g, nu_dev, u_prev, clamped, bounds_abs, backoff, b_s
    )


def _solved_step(
    qp: TrackingQP,
    state: StepState,
    bounds: SurfaceBounds,
    params: StepParameters,
    res: SolveResult,
    t0: float,
    nu_nz_abs_g: float,
    nu_dev: float,
    u_prev: Array | None,
    clamped: bool,
    bounds_abs: tuple[float, float],
    backoff: Array,
    b_s: float,
) -> MPCStep:
    """The :class:`MPCStep` of a successful solve ``res`` (the second half of
    :func:`mpc_step`); updates ``state``."""
    assert res.tail is not None and res.full is not None
    pr = qp.problem
    nz_trim = pr.trim.nz_g
    vl = qp.variables
    v = res.tail  # z[ou:]
    d = params.pq[: pr.nd]
    full = _Once(res.full)
    maps = qp.solution_maps
    th = v[vl.oth - vl.ou : vl.osn - vl.ou]
    nz_s = float(pr.N_theta[0] @ th + pr.N_d[0] @ d) + nz_trim
    if state.spread is None:
        plan = _SolvedPlan._deferred_from(lambda: maps.plan_arrays(full(), d))
    else:  # the spread reads the plan's nz every step: only the states it needs
        z_nz = res.nz_states() if res.nz_states is not None else full()[maps.nz_rows]
        plan = _SolvedPlanStates._deferred_from(
            lambda: _without_nz(maps.plan_arrays(full(), d)), nz_g=maps.plan_nz(z_nz, d)
        )
    ref = _SolvedReference._deferred_from(lambda: maps.reference_arrays(full(), d), nz_s_g=nz_s)
    cmd_b = bounds.command_view()
    u_first = v[: pr.nu] * pr.su + pr.trim.delta_deg  # = plan.inputs_deg[0]
    if u_prev is not None and pr.config.command_rate_limit:
        # the rows hold to the solver's tolerance (~1e-3 deg); the applied step holds exactly
        u_first = np.minimum(np.maximum(u_first, u_prev - pr.rate_step), u_prev + pr.rate_step)
    u0 = np.minimum(np.maximum(u_first, cmd_b[:, 0]), cmd_b[:, 1])
    state.good_plan = plan
    if state.spread is not None:
        state.spread.push(float(nu_nz_abs_g), plan.nz_g, nz_s)
    state.steps_since_good = 0
    state.last_u0 = u0.copy()
    state.last_solution = full
    s_nz, s_rate, s_nzs = qp.slack_scale
    slack = v[vl.osn - vl.ou : vl.oss + 1 - vl.ou].tolist()  # s_nz (N), s_rate, s_nz_steady
    objective_of = res.objective_of
    assert objective_of is not None  # solved
    # = MPCStep(..., objective=objective_of()), the objective computed when first read
    return _SolvedStep._deferred_from(
        lambda: (objective_of(),),
        u0_deg=u0,
        status=res.status,
        iterations=res.iterations,
        solve_time_s=time.perf_counter() - t0,
        plan=plan,
        reference=ref,
        nz_slack_max_g=max(*slack[:-2], 0.0) * s_nz,
        steady_nz_slack_g=max(slack[-1], 0.0) * s_nzs,
        rate_slack_dps=max(slack[-2], 0.0) * s_rate,
        fallback_used=False,
        fallback_source=FallbackSource.NONE,
        tightening_clamped=clamped,
        steady_nz_bounds_g=bounds_abs,
        nu_used_g=nu_dev + nz_trim,
        nz_backoff_g=backoff,
        steady_nz_backoff_g=b_s,
    )


def _steady_backoff(qp: TrackingQP, state: StepState) -> float:
    """``b_s = z_{1-p} σ_∞`` [g] for (7e), ``σ_∞ = σ_N`` times :func:`.backoff.stationary_factor`
    (``MPCConfig.nz_spread_correlation_s``; 1 when None); 0 when off."""
    cfg = qp.problem.config
    p = cfg.nz_violation_probability
    if state.spread is None or p is None:
        return 0.0
    f = stationary_factor(qp.problem.N * qp.problem.ts, cfg.nz_spread_correlation_s)
    # σ_N = sqrt(var_N): math.sqrt and numpy's are both correctly rounded (the same bits as
    # spread.sigma[-1] without the square roots of the other stages)
    return z_quantile(p) * f * math.sqrt(float(state.spread.var[-1]))


def _backoff(
    qp: TrackingQP,
    state: StepState,
    x: Array,
    nu_abs_g: float,
    forecast_g: float = 0.0,
    x_finite: bool | None = None,
) -> Array:
    """The chance-constraint back-off ``b_k = z_{1-p} σ_k`` [g] after updating the spread
    with the current nz estimate (:mod:`.backoff`; not when that estimate is not finite, e.g.
    a NaN forecast: counted in ``NzSpread.skipped``); empty when off or ``x`` is not finite.

    The current nz estimate is the model's nz of ``x`` less ``forecast_g``, the forecast
    share of ``d_nz`` (the gust feed-forward): the plans predict the physical nz (the
    forecast is the gust's nz *to come*), so their error is measured against the physical
    nz now, which the plateau's true nz scatters around (:mod:`.backoff`, "Gust
    feed-forward"). 0 (default): ``x``'s nz as is. ``x_finite``: whether ``x`` is finite
    (checked here when None)."""
    sp_ = state.spread
    p = qp.problem.config.nz_violation_probability
    if sp_ is None or p is None:
        return np.zeros(0)
    pr = qp.problem
    if x_finite is None:
        x_finite = bool(np.isfinite(x).all())
    if x_finite and math.isfinite(nu_abs_g):
        nz_now = float(pr.c_phys @ x[pr.dy] + pr.c_d @ x[pr.pa]) + pr.trim.nz_g
        if forecast_g:
            nz_now -= float(forecast_g)
        if math.isfinite(nz_now):
            sp_.observe(nz_now, float(nu_abs_g))
        else:  # a non-finite forecast must not poison the spread for the rest of the run
            # (its EWMA variances never recover from one NaN): skipped, and counted
            sp_.skipped += 1
    return z_quantile(p) * sp_.sigma


def _without_nz(arrays: tuple[Array, ...]) -> tuple[Array, ...]:
    """``(states, inputs, effective positions)`` of :meth:`_SolutionMaps.plan_arrays`."""
    xs, us, _nz, eff = arrays
    return xs, us, eff


class _Once:
    """A memoised zero-argument function."""

    __slots__ = ("_f", "_v")

    def __init__(self, f: Any) -> None:
        self._f = f
        self._v: Array | None = None

    def __call__(self) -> Array:
        if self._v is None:
            self._v = self._f()
        return self._v


def fallback(
    qp: TrackingQP,
    state: StepState,
    status: MPCStatus,
    iters: int,
    t0: float,
    clamped: bool,
    bounds_abs: tuple[float, float],
    backoff: Array | None = None,
) -> MPCStep:
    """The documented fallback (module docstring); updates ``state``."""
    pr = qp.problem
    N, nx, nu = pr.N, pr.nx, pr.nu
    state.steps_since_good += 1
    j = state.steps_since_good
    gp = state.good_plan
    nan_ref = ArtificialReference(
        theta=np.full(pr.n_theta, np.nan),
        x_s=np.full(nx, np.nan),
        u_s_deg=np.full(nu, np.nan),
        nz_s_g=math.nan,
        delta_eff_s_deg=np.full(nu, np.nan),
    )
    if gp is not None and j < N:
        u0 = gp.inputs_deg[j].copy()
        source = FallbackSource.PREVIOUS_PLAN
        idx_x = np.minimum(np.arange(N + 1) + j, N)
        idx_u = np.minimum(np.arange(N) + j, N - 1)
        plan = MPCPlan(
            states=gp.states[idx_x],
            inputs_deg=gp.inputs_deg[idx_u],
            nz_g=gp.nz_g[idx_x],
            effective_position_deg=gp.effective_position_deg[idx_x],
        )
    else:
        u0 = state.last_u0.copy()
        source = FallbackSource.HOLD_LAST
        plan = MPCPlan(
            states=np.full((N + 1, nx), np.nan),
            inputs_deg=np.tile(u0, (N, 1)),
            nz_g=np.full(N + 1, np.nan),
            effective_position_deg=np.full((N + 1, nu), np.nan),
        )
    state.last_u0 = u0.copy()
    if state.spread is not None:
        state.spread.push(math.nan, plan.nz_g)
    return MPCStep(
        u0_deg=u0,
        status=status,
        iterations=iters,
        solve_time_s=time.perf_counter() - t0,
        plan=plan,
        reference=nan_ref,
        nz_slack_max_g=math.nan,
        steady_nz_slack_g=math.nan,
        rate_slack_dps=math.nan,
        fallback_used=True,
        fallback_source=source,
        tightening_clamped=clamped,
        steady_nz_bounds_g=bounds_abs,
        nu_used_g=math.nan,
        objective=math.nan,
        nz_backoff_g=np.zeros(0) if backoff is None else backoff,
        steady_nz_backoff_g=_steady_backoff(qp, state),
    )
