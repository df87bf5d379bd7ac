"""MPC for tracking with an artificial steady state, paper Section 3.4, eqs. (7)-(8).

The package, one job per module (dependencies point down)::

    config.py      MPCConfig, OSQPSettings, DAQPSettings (validated settings)
    problem.py     TrackingProblem: scaled model, weights, Riccati P, steady-state maps
    blocks/        one builder per equation block (7a)-(7h), (8), one module per equation; layouts
    qp.py          TrackingQP: the blocks assembled, affine maps p -> (q, l, u)
    bounds.py      SurfaceBounds: g_theta and command bounds (inputs of the step)
    backends/      osqp.py (sparse), daqp.py (condensed, exact): the only solver imports
    step.py        mpc_step(qp, backend, state, bounds, x_init, nu, eps_nl) -> MPCStep
    results.py     MPCStep, MPCPlan, ArtificialReference, MPCStatus, ExportedQP
    tracking.py    TrackingMPC: the parts composed into one object
    cache.py       QPCache: the problem and QP built once per process, reused by value

Problem (per step, deviations from trim). ``x`` are the *dynamic* states of eq. (6)
(:attr:`StateLayout.dynamic`: q, alpha and the 12 elevator states by default), ``w`` the
*parametric* ones, constant over the horizon (held V and the disturbance ``d``)::

    min   Σ_{k<N} ||x_k - x_s||²_Q + ||u_k - u_s||²_R + ||x_N - x_s||²_P
          + ρ1 ((nz_s - ν)/σ)² + ρ1e |nz_s - ν|/σ + w_a ||Π δ_eff,s||² + slack penalties
    s.t.  x_0 = x_init,  x_{k+1} = A_xx x_k + B u_k + A_xw w                    (7b),(7h)
          [x_s; u_s] = M_θ θ + L_d w,   ŷ_s = [nz_s; δ_eff,s] = N_θ θ + N_d w    (7c),(7g)
          k = 1..N:   travel_lo <= pos_k + d_δ <= travel_hi                 (7d) hard
          k = 0..N-1: travel_lo <= u_k <= travel_hi                         (7d) hard
          k = 1..N:   |vel_k| <= rate_limit + s_rate                        (7d) soft
          k = 1..N:   nz_min - s_k <= nz_k <= nz_max + s_k                  (7d) soft
          g_θ,lo <= δ_eff,s <= g_θ,hi;  travel_lo <= u_s <= travel_hi       (7e) hard
          nz_min + m + k_ε ε_nl - s_θ <= nz_s <= nz_max - m - k_ε ε_nl + s_θ  (7e) soft
          s >= 0                                                            (7f)

(σ = ``nz_scale_g``; Π = I - 11ᵀ/4; all weights in scaled units, see below.)

Design decisions
----------------
- **One θ for the whole horizon** (Limon et al. 2008) instead of the paper's per-stage
  ``θ_t``: ν is assumed constant over the horizon (paper, Section 3.4), so one steady
  state is what the cost tracks; it removes ``N·n_θ`` variables.
- **Steady-state parametrization.** ``M_θ`` is an orthonormal basis of the null space
  (``scipy.linalg.null_space``) of ``[A_xx - I, B]`` *in scaled coordinates*; ``w`` enters
  as an affine offset ``L_d w`` (least-norm particular solution of
  ``[A_xx - I, B][x; u] = -A_xw w``). ``n_θ = 4`` (one per surface).
- **Terminal cost, no terminal set.** ``P`` solves the discrete Riccati equation of
  ``(A_xx, B, Q, R)``: the unconstrained solution equals the infinite-horizon LQR
  ``u = u_s - K (x - x_s)`` (tested). A terminal equality ``x_N = x_s`` was infeasible
  nearly always (NOTES-qp.md). The guarantee is weak: without a terminal invariant set
  for tracking there is **no formal recursive feasibility or stability**; feasibility in
  practice comes from the soft output constraints and the fallback.
- **Q** = ``diag(weights) + w_nz c̃ᵀc̃`` (``c̃`` the nz row in scaled units): nz is what
  is tracked, so it carries the weight; still eq. (8)'s ``||x - x_s||_Q`` with a PSD Q.
  **R** is diagonal.
- **Offset cost.** Eq. (8)'s quadratic ``ρ1`` term is kept moderate (NOTES-qp.md: a large
  one broke OSQP's accuracy) and an *exact* (l1) penalty ``ρ1e |nz_s - ν|`` is added
  (Ferramosca et al. 2009; the paper notes its 2-norm "is not an exact penalty"): above
  a finite weight the artificial reference equals ν whenever ν is admissible, so there is
  no tracking offset from the trade-off between the offset cost and the transient cost.
  ν is saturated to the steady nz interval widened by σ/2 before it enters the offset
  terms: the minimizer over the (interval-shaped) admissible ``nz_s`` is unchanged and
  the cost gradient stays bounded for references far beyond the limits.
- **Allocation preference** ``w_a ||Π δ_eff,s||²`` on the non-collective part of the
  effective steady positions: (8) leaves those directions flat (the four surfaces make
  the same nz), which made OSQP return left/right-asymmetric steady states. It changes
  no nz and yields to ``g_θ`` when a surface is pinned.
- **Steady commands** are bounded by the physical travel, **effective** steady positions
  (``u_s + d_δ``) by the reconfigurable ``g_θ`` (NOTES-diagnosis.md: bounds written on
  the effective position). ``steady_command_in_reference_bounds=True`` bounds the steady
  commands by ``g_θ`` too (infeasible whenever ``d_δ`` is non-zero on a pinned surface).
- **Steady nz** is soft (own slack, heavily penalised): with all authority pinned a hard
  bound could leave no admissible θ. It is tightened by a constant margin ``m`` (the
  λ-contraction of Limon et al. 2008; it also keeps the trajectory constraints inactive
  at a steady state on the limit, which made the QP degenerate and slow) and by
  ``k_ε ε_nl`` (7e). If the tightened interval is empty it is clamped to its midpoint and
  :attr:`MPCStep.tightening_clamped` says so.
- **Rate constraints** on the predicted velocity states are soft with one shared slack
  (the velocity at k = 1 is almost fixed by the estimate; a hard bound would be
  infeasible whenever the observer sees a fast surface). ``rate_constraints=False`` drops
  them.
- **Scaling.** Variables are scaled (``x = s_x x̃``, ``u = s_u ũ``; scales in
  :class:`MPCConfig`), and so are weights and penalties (NOTES-qp.md: unscaled, OSQP
  returned wrong "solved" answers). Slack variables are expressed in units of
  ``1/sqrt(linear penalty)`` so that neither ``q`` nor ``z`` carries large entries (OSQP's
  relative tolerances scale with both).
- **Backends** (``MPCConfig.solver``, :mod:`.backends`): both solve the same QP
  (:mod:`.qp`, assembled from one builder per equation block in :mod:`.blocks`), set up
  once, per step vectors only (reconfiguration never rebuilds a solver).
  ``osqp``: the sparse QP with OSQP (ADMM) through its public API, warm-started
  from the previous solution shifted by one stage (primal and dual); settings
  :class:`OSQPSettings`, all passed explicitly. ``eps_abs = eps_rel = 5e-5``, not
  NOTES-qp.md's 1e-4 / 1e-3: derived from the first-move accuracy (0.015 deg at the p99
  over the fault space; :class:`OSQPSettings`, docs/osqp_tuning.md); 1e-3 gave first
  moves off by up to 0.8 deg in the fixture's constrained transients. OSQP's "solved" is not an accuracy
  certificate: its first move differs from the exact optimum by up to ~0.02 deg (eps 5e-5,
  held-out fault space: docs/osqp_tuning.md).
  ``daqp`` (default): the *condensed* QP (states eliminated with the model's affine prediction
  maps, computed at set-up) solved exactly by the dual active-set solver DAQP,
  hot-started from the previous working set (:mod:`.backends.daqp`). Dense condensing
  loses at long horizons (NOTES-qp.md: slower than OSQP beyond N ~ 50), where OSQP stays
  the sparse backend. Entries of ``P`` and ``A`` that are rounding noise of the assembly
  (``< 1e-12`` of their row's and column's largest, :func:`.qp._drop_negligible`) are
  dropped: they were a third of ``P``'s nonzeros and 8 % of OSQP's KKT factor.
- **Fallback.** Any status other than ``solved`` (also ``solved inaccurate``: OSQP's
  "solved" is not an accuracy certificate, an inaccurate one less so) applies the
  previous good plan's next input (the plan shifted by the steps since it was computed)
  or, when that plan is used up or absent, holds the last command.
  :attr:`MPCStep.fallback_used` flags it; nothing is raised mid-run. An *interrupted*
  solve (SIGINT while OSQP runs) raises ``KeyboardInterrupt``: never a fallback.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ftmpc._lazy import lazy_exports

if TYPE_CHECKING:
    from ftmpc.control.mpc.bounds import SurfaceBounds
    from ftmpc.control.mpc.cache import QPCache
    from ftmpc.control.mpc.config import SOLVERS, DAQPSettings, MPCConfig, OSQPSettings
    from ftmpc.control.mpc.problem import TrackingProblem, build_problem
    from ftmpc.control.mpc.qp import TrackingQP, build_qp
    from ftmpc.control.mpc.results import (
        ArtificialReference,
        ExportedQP,
        FallbackSource,
        MPCInputError,
        MPCPlan,
        MPCStatus,
        MPCStep,
    )
    from ftmpc.control.mpc.step import StepState, mpc_step
    from ftmpc.control.mpc.tracking import TrackingMPC

_HOME: dict[str, str] = {
    "SurfaceBounds": "bounds",
    "QPCache": "cache",
    "SOLVERS": "config",
    "DAQPSettings": "config",
    "MPCConfig": "config",
    "OSQPSettings": "config",
    "TrackingProblem": "problem",
    "build_problem": "problem",
    "TrackingQP": "qp",
    "build_qp": "qp",
    "ArtificialReference": "results",
    "ExportedQP": "results",
    "FallbackSource": "results",
    "MPCInputError": "results",
    "MPCPlan": "results",
    "MPCStatus": "results",
    "MPCStep": "results",
    "StepState": "step",
    "mpc_step": "step",
    "TrackingMPC": "tracking",
}
"""Where each public name lives. The package's names are loaded on first use (PEP 562):
importing one light module (``ftmpc.control.mpc.config``, e.g. by a campaign spec in a
process that never runs a controller) must not import the problem builder and with it
python-control, scipy.signal and matplotlib (about 1 s)."""


__getattr__, __dir__ = lazy_exports(__name__, _HOME)


__all__ = [
    "SOLVERS",
    "ArtificialReference",
    "DAQPSettings",
    "ExportedQP",
    "FallbackSource",
    "MPCConfig",
    "MPCInputError",
    "MPCPlan",
    "MPCStatus",
    "MPCStep",
    "OSQPSettings",
    "QPCache",
    "StepState",
    "SurfaceBounds",
    "TrackingMPC",
    "TrackingProblem",
    "TrackingQP",
    "build_problem",
    "build_qp",
    "mpc_step",
]
