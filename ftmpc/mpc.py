"""MPC for tracking with an artificial steady state, paper eqs. (7)-(8), solved with OSQP.

The only module of the package that imports :mod:`osqp`.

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
- **Solver.** OSQP is set up once; per step only ``update(q=, l=, u=)`` (precomputed dense
  affine maps of ``x_init, w, ν, g_θ`` and the steady nz bounds, evaluated on the rows
  that depend on them) and a warm start from the previous solution shifted by one stage
  (primal and dual). The per-step calls go straight to the compiled solver behind
  ``osqp.OSQP`` (same calls as its Python wrapper, without the wrapper's per-call work).
  Entries of ``P`` and ``A`` that are rounding noise of the assembly (``< 1e-12`` of their
  row's and column's largest, :func:`_drop_negligible`) are dropped: they were a third of
  ``P``'s nonzeros and 8 % of the KKT factor. Measured on the 60-s fault-free JSBSim run
  (``ftmpc bench``), OSQP is ~60 % of the step, ~20 iterations of ~15 µs plus ~55 µs per
  solve; the plan and reference arrays of :class:`MPCStep` are computed when first read.
  Settings: :class:`OSQPSettings`, all passed explicitly. ``eps_rel`` defaults to 1e-4, not
  NOTES-qp.md's 1e-3: checked against Clarabel on the fixture (60-s doublet scenario,
  first doublet beyond the nz limits), 1e-3 gave first moves off by up to 0.8 deg in the
  constrained transients (1e-4: 0.05 deg), for a 99th-percentile solve time of about
  1.5 ms instead of 0.7-0.9 ms.
- **Fallback.** Any status other than ``solved`` (also ``solved inaccurate``: OSQP's
  "solved" is not an accuracy certificate, an inaccurate one less so) applies the
  previous good plan's next input (the plan shifted by the steps since it was computed)
  or, when that plan is used up or absent, holds the last command.
  :attr:`MPCStep.fallback_used` flags it; nothing is raised mid-run.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from enum import Enum
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Final

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import null_space, solve_discrete_are

from aircraft.parameters import SURFACES, surface_index
from aircraft.signals import LONGITUDINAL_STATES
from ftmpc.config import from_mapping
from ftmpc.errors import ConfigError, FtmpcError, SolverError
from ftmpc.prediction import PredictionModel, TrimValues, as_trim_values

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint

N_SURFACES: Final[int] = len(SURFACES)


class MPCInputError(FtmpcError, ValueError):
    """Bad argument to the MPC (shape, unknown surface, inverted bounds)."""


class MPCStatus(Enum):
    """Outcome of one solve (mapped from OSQP's ``info.status_val``, never from strings)."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    PRIMAL_INFEASIBLE_INACCURATE = "primal_infeasible_inaccurate"
    DUAL_INFEASIBLE = "dual_infeasible"
    DUAL_INFEASIBLE_INACCURATE = "dual_infeasible_inaccurate"
    MAX_ITER_REACHED = "max_iter_reached"
    TIME_LIMIT_REACHED = "time_limit_reached"
    NON_CONVEX = "non_convex"
    INTERRUPTED = "interrupted"
    UNSOLVED = "unsolved"
    SOLVER_ERROR = "solver_error"
    """OSQP raised, or returned a non-finite solution."""
    INVALID_INPUT = "invalid_input"
    """Non-finite x_init, reference or eps_nl: not solved, fallback applied."""

    @property
    def ok(self) -> bool:
        """True only for :attr:`SOLVED`."""
        return self is MPCStatus.SOLVED


_OSQP_NAMES: Final[dict[str, MPCStatus]] = {
    "OSQP_SOLVED": MPCStatus.SOLVED,
    "OSQP_SOLVED_INACCURATE": MPCStatus.SOLVED_INACCURATE,
    "OSQP_PRIMAL_INFEASIBLE": MPCStatus.PRIMAL_INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": MPCStatus.PRIMAL_INFEASIBLE_INACCURATE,
    "OSQP_DUAL_INFEASIBLE": MPCStatus.DUAL_INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": MPCStatus.DUAL_INFEASIBLE_INACCURATE,
    "OSQP_MAX_ITER_REACHED": MPCStatus.MAX_ITER_REACHED,
    "OSQP_TIME_LIMIT_REACHED": MPCStatus.TIME_LIMIT_REACHED,
    "OSQP_NON_CVX": MPCStatus.NON_CONVEX,
    "OSQP_SIGINT": MPCStatus.INTERRUPTED,
    "OSQP_UNSOLVED": MPCStatus.UNSOLVED,
}
OSQP_STATUS_MAP: Final[dict[int, MPCStatus]] = {
    int(v): _OSQP_NAMES[k] for k, v in osqp.SolverStatus.__members__.items() if k in _OSQP_NAMES
}
"""OSQP ``status_val`` -> :class:`MPCStatus` (unknown values map to ``SOLVER_ERROR``)."""


class FallbackSource(Enum):
    """Where the applied command came from."""

    NONE = "none"
    """The solve succeeded; ``u0`` is its first move."""
    PREVIOUS_PLAN = "previous_plan"
    """The last good plan, shifted by the steps since it was computed."""
    HOLD_LAST = "hold_last"
    """No usable plan: the last applied command is held."""


@dataclass(frozen=True)
class OSQPSettings:
    """OSQP settings, all passed explicitly to ``setup`` (names as OSQP 1.x).

    Defaults are NOTES-qp.md's "tuned" set (``eps_abs 1e-4``, polishing off, adaptive
    rho, ``check_termination 5``, dual-gap check off) except ``eps_rel = 1e-4`` instead of
    1e-3 (module docstring: measured against Clarabel), plus an explicit iteration limit
    (a solve cut short is a fallback, not a silent answer). The wall-clock ``time_limit``
    is off by default: with it, whether a hard solve is cut depended on the machine's load
    and runs were not repeatable; 1,500 iterations take ~25 ms here, inside Ts = 40 ms. A
    real-time deployment would set ``time_limit`` below Ts.

    Attributes:
        max_iter: OSQP iteration limit.
        time_limit: [s]; 0 disables it.
    """

    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    eps_prim_inf: float = 1e-5
    eps_dual_inf: float = 1e-5
    max_iter: int = 1500
    time_limit: float = 0.0
    polishing: bool = False
    polish_refine_iter: int = 3
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 25
    adaptive_rho_tolerance: float = 5.0
    adaptive_rho_fraction: float = 0.4
    check_termination: int = 5
    check_dualgap: bool = False
    rho: float = 0.1
    sigma: float = 1e-6
    alpha: float = 1.6
    delta: float = 1e-6
    scaling: int = 10
    scaled_termination: bool = False
    warm_starting: bool = True
    rho_is_vec: bool = True
    verbose: bool = False

    def __post_init__(self) -> None:
        for name in ("eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "rho", "sigma",
                     "delta", "adaptive_rho_tolerance", "adaptive_rho_fraction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"OSQPSettings.{name} must be finite and > 0, got {v!r}")
        if not (0.0 < self.alpha < 2.0):
            raise ConfigError(f"OSQPSettings.alpha must be within (0, 2), got {self.alpha!r}")
        if not (math.isfinite(self.time_limit) and self.time_limit >= 0):
            raise ConfigError(f"OSQPSettings.time_limit must be >= 0 s, got {self.time_limit!r}")
        for name in ("max_iter", "check_termination", "scaling", "adaptive_rho_interval",
                     "polish_refine_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"OSQPSettings.{name} must be an integer >= 0, got {v!r}")
        if self.max_iter < 1:
            raise ConfigError(f"OSQPSettings.max_iter must be >= 1, got {self.max_iter!r}")

    def as_osqp_kwargs(self) -> dict[str, Any]:
        """Every setting as the keyword OSQP's ``setup`` takes (``time_limit`` 0 -> off)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = int(v) if isinstance(v, bool) else v
        if self.time_limit == 0:
            out["time_limit"] = 1e10  # OSQP's own "no limit"
        return out


def _default_aircraft_weights() -> dict[str, float]:
    # V is held by default (not a decision state); its weight is used only with
    # held_states=() and is 0 there too: nz, through the output weight, is what matters.
    return {"q": 0.1, "V": 0.0, "alpha": 0.1, "theta": 0.1, "h": 0.0}


def _default_aircraft_scales() -> dict[str, float]:
    # rad/s, ft/s, rad, rad, ft: the size of a typical manoeuvre deviation.
    return {"q": 0.05, "V": 10.0, "alpha": 0.02, "theta": 0.05, "h": 100.0}


@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`TrackingMPC`. Weights and penalties are in *scaled* units.

    Attributes:
        horizon: N (paper: 20).
        aircraft_weights: Q diagonal for the kept aircraft states (scaled units).
        position_weight, rate_weight, acceleration_weight: Q diagonal of each surface's
            pos/vel/acc (scaled units).
        input_weight: R diagonal (scaled units).
        nz_weight: output part of Q, ``w_nz c̃ᵀ c̃`` (per (nz_scale_g)²).
        rho1: ρ1 of eq. (8), on ``((nz_s - ν)/nz_scale_g)²``.
        rho1_exact: weight of an added exact (l1) offset penalty ``|nz_s - ν|/nz_scale_g``
            (module docstring: without it the slow speed mode leaves an offset).
        allocation_weight: weight on the non-collective part ``(I - 11ᵀ/4) δ_eff,s`` of the
            effective steady positions (per position_scale_deg²): prefers equal
            deflection and fixes the steady directions (8) leaves flat (module docstring).
        aircraft_scales: physical size of one scaled unit per aircraft state
            (rad/s, ft/s, rad, rad, ft).
        position_scale_deg, rate_scale_dps, acceleration_scale_dps2, input_scale_deg:
            size of one scaled unit of surface position [deg], velocity [deg/s],
            acceleration [deg/s^2], command [deg].
        nz_scale_g: size of one scaled unit of nz [g] (also the unit of the nz slacks).
        nz_min_g, nz_max_g: load-factor limits, absolute [g].
        nz_slack_linear, nz_slack_quadratic: penalties of the nz slacks of (7d), per
            scaled unit (linear) and per scaled unit squared (quadratic).
        steady_nz_slack_linear, steady_nz_slack_quadratic: same for the soft steady nz of
            (7e).
        rate_constraints: include the soft rate constraints of (7d).
        rate_slack_linear, rate_slack_quadratic: penalties of the shared rate slack (unit
            rate_scale_dps).
        steady_nz_margin_g: constant tightening of the steady nz bounds of (7e) [g] (the
            λ-contraction of Limon et al. 2008: the artificial reference stays strictly
            inside the trajectory constraints, which also keeps the QP non-degenerate).
        tightening: apply ``E ε_nl`` of (7e) to the steady nz bounds.
        k_eps_g: tightening gain [g per unit of the ``eps_nl`` passed to
            :meth:`TrackingMPC.solve`]. 1 g per unit, chosen on the JSBSim plant: the
            fault-free nz violation fell from 0.0065 g (off) to 0.003 g.
        tightening_max_g: cap on the tightening [g]; none by default (the paper). In light
            turbulence eps_nl reaches ~1.9 (gusts are plant-model mismatch too) and the
            steady nz interval collapses to its midpoint: the artificial reference stops
            following the doublet and nz stays inside its limits. Measured on the 200-case
            light-turbulence campaign: with a 0.05-g cap the peak nz violation rose from a
            median 0.048 g to 0.151 g and the time outside from 0.24 s to 5.0 s per run.
        steady_command_in_reference_bounds: bound steady commands by ``g_θ`` too.
        osqp: :class:`OSQPSettings`.
    """

    horizon: int = 20
    aircraft_weights: Mapping[str, float] = field(default_factory=_default_aircraft_weights)
    position_weight: float = 0.1
    rate_weight: float = 0.1
    acceleration_weight: float = 0.1
    input_weight: float = 1.0
    nz_weight: float = 3.0
    rho1: float = 10.0
    rho1_exact: float = 10.0
    allocation_weight: float = 1.0
    aircraft_scales: Mapping[str, float] = field(default_factory=_default_aircraft_scales)
    position_scale_deg: float = 10.0
    rate_scale_dps: float = 40.0
    acceleration_scale_dps2: float = 1000.0
    input_scale_deg: float = 10.0
    nz_scale_g: float = 0.1
    nz_min_g: float = 0.8
    nz_max_g: float = 1.2
    nz_slack_linear: float = 30.0
    nz_slack_quadratic: float = 100.0
    steady_nz_slack_linear: float = 1000.0
    steady_nz_slack_quadratic: float = 1000.0
    rate_constraints: bool = True
    rate_slack_linear: float = 100.0
    rate_slack_quadratic: float = 100.0
    steady_nz_margin_g: float = 0.005
    tightening: bool = True
    k_eps_g: float = 1.0
    tightening_max_g: float = math.inf
    steady_command_in_reference_bounds: bool = False
    osqp: OSQPSettings = field(default_factory=OSQPSettings)

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise ConfigError(f"MPCConfig.horizon must be an integer >= 1, got {self.horizon!r}")
        for name in ("position_weight", "rate_weight", "acceleration_weight", "nz_weight",
                     "allocation_weight", "rho1_exact",
                     "nz_slack_linear", "nz_slack_quadratic", "steady_nz_slack_linear",
                     "steady_nz_slack_quadratic", "rate_slack_linear", "rate_slack_quadratic",
                     "k_eps_g", "steady_nz_margin_g"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"MPCConfig.{name} must be finite and >= 0, got {v!r}")
        for name in ("input_weight", "rho1", "position_scale_deg", "rate_scale_dps",
                     "acceleration_scale_dps2", "input_scale_deg", "nz_scale_g"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"MPCConfig.{name} must be finite and > 0, got {v!r}")
        for name in ("aircraft_weights", "aircraft_scales"):
            table = dict(getattr(self, name))
            unknown = sorted(set(table) - set(LONGITUDINAL_STATES))
            if unknown:
                raise ConfigError(f"MPCConfig.{name}: unknown state(s) {unknown}; expected "
                                  f"among {LONGITUDINAL_STATES}")
            for k, v in table.items():
                ok = math.isfinite(v) and (v >= 0 if name == "aircraft_weights" else v > 0)
                if not ok:
                    raise ConfigError(f"MPCConfig.{name}[{k!r}] must be finite and "
                                      f"{'>= 0' if name == 'aircraft_weights' else '> 0'}, "
                                      f"got {v!r}")
            object.__setattr__(self, name, {k: float(v) for k, v in table.items()})
        if not (math.isfinite(self.nz_min_g) and math.isfinite(self.nz_max_g)
                and self.nz_min_g < self.nz_max_g):
            raise ConfigError(
                f"MPCConfig.nz_min_g < nz_max_g required (finite), got "
                f"[{self.nz_min_g!r}, {self.nz_max_g!r}]"
            )
        if isinstance(self.osqp, Mapping):  # e.g. a TOML table
            object.__setattr__(self, "osqp",
                               from_mapping(OSQPSettings, self.osqp, where="MPCConfig.osqp"))
        if not (self.tightening_max_g >= 0):  # +inf (no cap) allowed, NaN and < 0 not
            raise ConfigError(
                f"MPCConfig.tightening_max_g must be >= 0 (inf: no cap), got {self.tightening_max_g!r}"
            )
        if not isinstance(self.osqp, OSQPSettings):
            raise ConfigError(f"MPCConfig.osqp must be OSQPSettings, got {type(self.osqp)}")


@dataclass(frozen=True, eq=False)
class MPCPlan:
    """The predicted trajectory of one solve (deviations unless stated).

    Attributes:
        states: ``x_0..x_N`` of the dynamic states (N+1, n_x), in the order of
            :attr:`TrackingMPC.dynamic_state_names` (q [rad/s], alpha [rad], then per
            surface pos/vel/acc [deg, deg/s, deg/s^2] by default).
        inputs_deg: ``u_0..u_{N-1}`` absolute [deg] (N, 4).
        nz_g: predicted nz ``nz_0..nz_N`` absolute [g] (N+1,).
        effective_position_deg: ``pos_k + d_δ`` absolute [deg] (N+1, 4).
    """

    states: NDArray[np.float64]
    inputs_deg: NDArray[np.float64]
    nz_g: NDArray[np.float64]
    effective_position_deg: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ArtificialReference:
    """The artificial steady state of one solve.

    Attributes:
        theta: θ (n_θ,), scaled coordinates.
        x_s: steady dynamic state (n_x,), deviations (order as :class:`MPCPlan`).
        u_s_deg: steady commands, absolute [deg] (4,).
        nz_s_g: steady nz, absolute [g].
        delta_eff_s_deg: steady effective positions ``u_s + d_δ``, absolute [deg] (4,).
    """

    theta: NDArray[np.float64]
    x_s: NDArray[np.float64]
    u_s_deg: NDArray[np.float64]
    nz_s_g: float
    delta_eff_s_deg: NDArray[np.float64]


class _Deferred:
    """Mixin for the result dataclasses that :meth:`TrackingMPC.solve` builds once per step:
    the fields named in ``_deferred`` are computed from the QP solution when first read
    (most steps' plans are never read), then stored like ordinary fields. Copies and
    pickles are plain instances of the base class."""

    _deferred: ClassVar[tuple[str, ...]] = ()

    def __getattr__(self, name: str) -> Any:  # only for attributes not set yet
        compute = self.__dict__.get("_compute")
        if compute is None or name not in self._deferred:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        del self.__dict__["_compute"]
        self.__dict__.update(zip(self._deferred, compute(), strict=True))
        return self.__dict__[name]

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        base = type(self).__mro__[2]  # the dataclass after _Deferred
        return base, tuple(getattr(self, f.name) for f in fields(base))

    @classmethod
    def _deferred_from(cls, compute: Callable[[], tuple[Any, ...]], **now: Any) -> Any:
        obj = object.__new__(cls)
        obj.__dict__.update(now, _compute=compute)
        return obj


@dataclass(frozen=True, eq=False)
class _SolutionMaps:
    """What turns a scaled solution ``z`` and ``w`` into the plan's and the reference's
    arrays (held apart from :class:`TrackingMPC` so that a plan does not keep it alive)."""

    N: int
    nx: int
    nu: int
    offsets: tuple[int, int, int, int]  # x, u, theta, end of theta in z
    sx: NDArray[np.float64]
    su: NDArray[np.float64]
    trim_delta_deg: NDArray[np.float64]
    trim_nz_g: float
    c_phys: NDArray[np.float64]
    c_d: NDArray[np.float64]
    ipos: NDArray[np.intp]
    idd: NDArray[np.intp]
    ML: NDArray[np.float64]  # [M_x L_x; M_u L_u]
    s_xu: NDArray[np.float64]  # [s_x; s_u]

    def plan_arrays(self, z: NDArray[np.float64], d: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], ...]:
        N, nx, nu = self.N, self.nx, self.nu
        ox, ou, oth, _ = self.offsets
        xs = z[ox:ou].reshape(N + 1, nx) * self.sx
        us = z[ou:oth].reshape(N, nu) * self.su
        trim_d = self.trim_delta_deg
        nz = xs @ self.c_phys + float(self.c_d @ d) + self.trim_nz_g
        eff = xs[:, self.ipos] + d[self.idd] + trim_d
        return xs, us + trim_d, nz, eff

    def reference_arrays(self, z: NDArray[np.float64], d: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], ...]:
        nx = self.nx
        th = z[self.offsets[2]:self.offsets[3]].copy()
        # [x_s; u_s] = ([M_x L_x; M_u L_u] [θ; w]) * [s_x; s_u] in one product
        xu = (self.ML @ np.concatenate((th, d))) * self.s_xu
        x_s = xu[:nx]
        trim_d = self.trim_delta_deg
        return th, x_s, xu[nx:] + trim_d, x_s[self.ipos] + d[self.idd] + trim_d


class _SolvedPlan(_Deferred, MPCPlan):
    _deferred = ("states", "inputs_deg", "nz_g", "effective_position_deg")


class _SolvedReference(_Deferred, ArtificialReference):
    _deferred = ("theta", "x_s", "u_s_deg", "delta_eff_s_deg")


@dataclass(frozen=True, eq=False)
class MPCStep:
    """What one :meth:`TrackingMPC.solve` decided.

    Attributes:
        u0_deg: command to apply now, absolute [deg] (4,).
        status: :class:`MPCStatus` of the solve.
        iterations: OSQP iterations.
        solve_time_s: wall time of the whole call (vector update, solve, bookkeeping) [s].
        plan: the predicted trajectory (on a fallback: the previous good plan shifted, or
            NaN when there is none).
        reference: the artificial steady state (on a fallback: NaN).
        nz_slack_max_g: largest nz violation the plan allows, (7d) [g].
        steady_nz_slack_g: violation of the steady nz bound (7e) [g].
        rate_slack_dps: violation of the rate limits the plan allows [deg/s].
        fallback_used: the solve did not succeed and :attr:`fallback_source` was applied.
        fallback_source: :class:`FallbackSource`.
        tightening_clamped: the tightened steady nz interval was empty and was clamped.
        steady_nz_bounds_g: the steady nz interval used, absolute [g].
        nu_used_g: the reference in the offset cost, ν saturated to that interval [g].
        objective: QP objective value (NaN on a fallback).
    """

    u0_deg: NDArray[np.float64]
    status: MPCStatus
    iterations: int
    solve_time_s: float
    plan: MPCPlan
    reference: ArtificialReference
    nz_slack_max_g: float
    steady_nz_slack_g: float
    rate_slack_dps: float
    fallback_used: bool
    fallback_source: FallbackSource
    tightening_clamped: bool
    steady_nz_bounds_g: tuple[float, float]
    nu_used_g: float
    objective: float

    @property
    def slack_max_g(self) -> float:
        """Largest nz slack, trajectory or steady [g]."""
        return max(self.nz_slack_max_g, self.steady_nz_slack_g)


@dataclass(frozen=True, eq=False)
class ExportedQP:
    """The QP ``min ½ zᵀPz + qᵀz  s.t.  l <= A z <= u`` of the last solve (scaled variables).

    Attributes:
        P: upper triangle, ``scipy.sparse`` CSC (n_z x n_z).
        q, l, u: vectors (±inf where unbounded).
        A: constraint matrix, CSC (m x n_z).
        layout: variable block name -> slice of ``z`` (``x``, ``u``, ``theta``, ``s_nz``,
            ``s_rate``, ``s_nz_steady``).
        row_layout: constraint block name -> slice of the rows.
        variable_scale: physical value = ``variable_scale * z`` (n_z,).
    """

    P: sp.csc_matrix
    q: NDArray[np.float64]
    A: sp.csc_matrix
    l: NDArray[np.float64]  # noqa: E741 - OSQP's (and the brief's) name for the lower bound
    u: NDArray[np.float64]
    layout: dict[str, slice]
    row_layout: dict[str, slice]
    variable_scale: NDArray[np.float64]

    def save(self, path: str | Path) -> Path:
        """Write to ``path`` (``.npz``, no pickles)."""
        path = Path(path)
        meta = {
            "format": "ftmpc-qp-1",
            "layout": {k: [s.start, s.stop] for k, s in self.layout.items()},
            "row_layout": {k: [s.start, s.stop] for k, s in self.row_layout.items()},
        }
        np.savez(
            path,
            P_data=self.P.data, P_indices=self.P.indices, P_indptr=self.P.indptr,
            P_shape=np.array(self.P.shape),
            A_data=self.A.data, A_indices=self.A.indices, A_indptr=self.A.indptr,
            A_shape=np.array(self.A.shape),
            q=self.q, l=self.l, u=self.u, variable_scale=self.variable_scale,
            meta=json.dumps(meta),
        )
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> ExportedQP:
        """Read a file written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != "ftmpc-qp-1":
                raise FtmpcError(f"{path}: not an ftmpc QP file")
            P = sp.csc_matrix((f["P_data"], f["P_indices"], f["P_indptr"]),
                              shape=tuple(f["P_shape"]))
            A = sp.csc_matrix((f["A_data"], f["A_indices"], f["A_indptr"]),
                              shape=tuple(f["A_shape"]))
            return cls(
                P=P, q=f["q"].copy(), A=A, l=f["l"].copy(), u=f["u"].copy(),
                layout={k: slice(a, b) for k, (a, b) in meta["layout"].items()},
                row_layout={k: slice(a, b) for k, (a, b) in meta["row_layout"].items()},
                variable_scale=f["variable_scale"].copy(),
            )


NEGLIGIBLE_RTOL: Final[float] = 1e-12
"""Entries of ``P`` and ``A`` smaller than this times the largest entry of both their row and
their column are dropped (:func:`_drop_negligible`)."""


def _drop_negligible(M: sp.csc_matrix, *, symmetric: bool = False,
                     rtol: float = NEGLIGIBLE_RTOL) -> sp.csc_matrix:
    """``M`` without the entries that are rounding noise of its assembly.

    The steady-state basis has rows of ~1e-17 for the surface rates and accelerations (they
    are zero at any steady state), so ``E^T W E`` couples θ to every rate and acceleration
    of the horizon with entries of ~1e-16 (a third of ``P``'s nonzeros on the default
    problem), and the linearization's nz row has a ~1e-14 pitch-rate coefficient. As
    explicit nonzeros they only add fill to OSQP's KKT factor (8 % of it) and work to every
    product; dropping an entry ``|m_ij| < rtol * min(max_row_i, max_col_j)`` changes the
    solution at that relative level. ``symmetric``: ``M`` is the upper triangle of a
    symmetric matrix (row and column maxima taken over the whole matrix).
    """
    C = M.tocoo()
    a = np.abs(C.data)
    rmax = np.zeros(C.shape[0])
    cmax = np.zeros(C.shape[1])
    np.maximum.at(rmax, C.row, a)
    np.maximum.at(cmax, C.col, a)
    if symmetric:
        rmax = cmax = np.maximum(rmax, cmax)
    keep = a >= rtol * np.minimum(rmax[C.row], cmax[C.col])
    return sp.csc_matrix((C.data[keep], (C.row[keep], C.col[keep])), shape=C.shape)


class TrackingMPC:
    """MPC for tracking of the load factor, eqs. (7)-(8) (module docstring).

    Args:
        model: the prediction model of eq. (6).
        trim: operating point (surface positions [deg], nz [g]).
        config: :class:`MPCConfig`.

    Public matrices (physical units, deviations; ``x`` = the dynamic states
    :attr:`dynamic_state_names`, ``w`` = the parametric ones :attr:`parametric_state_names`):
    :attr:`M_theta` and :attr:`L_d` map ``θ`` and ``w`` to ``[x_s; u_s]``; :attr:`N_theta`,
    :attr:`N_d` to ``[nz_s; δ_eff,s]`` [g, deg]; :attr:`K` the LQR gain
    (``u - u_s = -K (x - x_s)``, deg per state unit); :attr:`P_terminal` (scaled units).
    Inspectable: :attr:`setup_count` (1: the solver is set up once), :attr:`layout`,
    :attr:`row_layout`, :attr:`n_variables`, :attr:`n_constraints`.
    """

    def __init__(
        self,
        model: PredictionModel,
        trim: TrimValues | OperatingPoint,
        config: MPCConfig | None = None,
    ) -> None:
        self.model = model
        self.trim = as_trim_values(trim)
        self.config = cfg = config or MPCConfig()
        lay = model.layout
        self._lay = lay
        N = cfg.horizon
        self.N = N
        # x: the dynamic states (decisions); w: the parametric ones (held states + d),
        # constant over the horizon and entering as affine offsets.
        dy, pa = lay.dynamic, lay.parametric
        self._dy, self._pa = dy, pa
        nx, nu = len(dy), N_SURFACES
        self._nx, self._nu = nx, nu
        A_pp = np.asarray(model.A)[np.ix_(dy, dy)]
        B_p = np.asarray(model.B)[dy]
        A_pd = np.asarray(model.A)[np.ix_(dy, pa)]
        nd = len(pa)
        self._nd = nd
        ipos = lay.local(lay.position, dy)
        irate = lay.local(lay.rate, dy)
        iacc = lay.local(lay.acceleration, dy)
        idd = lay.local(np.arange(lay.d_delta.start, lay.d_delta.stop), pa)  # d_δ inside w
        self._ipos, self._idd = ipos, idd
        dyn_ac = [model.aircraft_states[j] for j in range(lay.n_aircraft) if j not in lay.held]
        self.dynamic_state_names = tuple(model.state_names[i] for i in dy)
        self.parametric_state_names = tuple(model.state_names[i] for i in pa)

        # --- scaling --------------------------------------------------------------------
        missing = [s for s in dyn_ac
                   if s not in cfg.aircraft_weights or s not in cfg.aircraft_scales]
        if missing:
            raise ConfigError(
                f"MPCConfig.aircraft_weights/aircraft_scales need the state(s) {missing}"
            )
        sx = np.empty(nx)
        qd = np.empty(nx)
        for j, s in enumerate(dyn_ac):
            sx[j] = cfg.aircraft_scales[s]
            qd[j] = cfg.aircraft_weights[s]
        sx[ipos] = cfg.position_scale_deg
        sx[irate] = cfg.rate_scale_dps
        sx[iacc] = cfg.acceleration_scale_dps2
        qd[ipos] = cfg.position_weight
        qd[irate] = cfg.rate_weight
        qd[iacc] = cfg.acceleration_weight
        su = np.full(nu, cfg.input_scale_deg)
        sig = cfg.nz_scale_g
        self._sx, self._su, self._sig = sx, su, sig
        At = A_pp * sx[None, :] / sx[:, None]
        Bt = B_p * su[None, :] / sx[:, None]
        Adt = A_pd / sx[:, None]  # per physical w
        c_phys = np.asarray(model.C)[0, dy]
        c_d = np.asarray(model.C)[0, pa]
        ct = c_phys * sx / sig  # scaled nz per scaled state
        self._c_phys, self._c_d = c_phys, c_d
        Qt = np.diag(qd) + cfg.nz_weight * np.outer(ct, ct)
        Rt = cfg.input_weight * np.eye(nu)

        # --- terminal cost and LQR ----------------------------------------------------------
        try:
            Pt = solve_discrete_are(At, Bt, Qt, Rt)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"TrackingMPC: the Riccati equation has no solution: {exc}") from exc
        Kt = np.linalg.solve(Rt + Bt.T @ Pt @ Bt, Bt.T @ Pt @ At)
        self.P_terminal = Pt
        self.K = su[:, None] * Kt / sx[None, :]  # physical: u - u_s = -K (x - x_s)

        # --- steady-state manifold (7c), (7g) ----------------------------------------------
        Ess = np.hstack([At - np.eye(nx), Bt])
        Mt = null_space(Ess)
        nth = Mt.shape[1]
        if nth == 0:
            raise ConfigError("TrackingMPC: the model has no steady state other than the origin")
        Lt = -np.linalg.pinv(Ess) @ Adt
        Mx, Mu, Lx, Lu = Mt[:nx], Mt[nx:], Lt[:nx], Lt[nx:]
        self._Mx, self._Mu, self._Lx, self._Lu = Mx, Mu, Lx, Lu
        self.n_theta = nth
        scale_xu = np.concatenate([sx, su])
        self.M_theta = Mt * scale_xu[:, None]
        self.L_d = Lt * scale_xu[:, None]
        Cp = np.asarray(model.C)[:, dy]
        Cd = np.asarray(model.C)[:, pa]
        self.N_theta = Cp @ (Mx * sx[:, None])
        self.N_d = Cp @ (Lx * sx[:, None]) + Cd
        nth_nz = self.N_theta[0]
        if np.linalg.norm(nth_nz) < 1e-9:
            raise ConfigError(
                f"TrackingMPC: with the aircraft states {model.aircraft_states} no steady "
                f"state has nz different from trim (drop the integrators theta, h)"
            )

        # --- variable layout -----------------------------------------------------------------
        ox = 0
        ou = ox + (N + 1) * nx
        oth = ou + N * nu
        osn = oth + nth
        osr = osn + N
        oss = osr + 1
        oto = oss + 1
        nz_ = oto + 1
        self.layout: dict[str, slice] = {
            "x": slice(ox, ou), "u": slice(ou, oth), "theta": slice(oth, osn),
            "s_nz": slice(osn, osr), "s_rate": slice(osr, osr + 1),
            "s_nz_steady": slice(oss, oss + 1), "t_offset": slice(oto, oto + 1),
        }
        self._o = (ox, ou, oth, osn, osr, oss)
        self._oto = oto
        self.n_variables = nz_
        # Slack-type variables are expressed in units of 1/sqrt(max(linear penalty, 1)) of
        # the constrained quantity's scale: OSQP's relative tolerances scale with
        # ||q||_inf (dual) and ||z||_inf (primal); a 1000 in q made "solved" first moves
        # wrong by degrees, units of 1/w inflated ||z|| instead. The square root balances.
        def unit(w: float) -> float:
            return 1.0 / math.sqrt(max(w, 1.0))

        k_nz = unit(cfg.nz_slack_linear)
        k_rate = unit(cfg.rate_slack_linear)
        k_nzs = unit(cfg.steady_nz_slack_linear)
        k_off = unit(cfg.rho1_exact)
        self._kappa = (k_nz, k_rate, k_nzs, k_off)
        vscale = np.ones(nz_)
        vscale[ox:ou] = np.tile(sx, N + 1)
        vscale[ou:oth] = np.tile(su, N)
        vscale[osn:osr] = sig * k_nz
        vscale[osr] = cfg.rate_scale_dps * k_rate
        vscale[oss] = sig * k_nzs
        vscale[oto] = sig * k_off
        self._vscale = vscale
        self._slack_scale = (float(vscale[osn]), float(vscale[osr]), float(vscale[oss]))
        self._solution_maps = _SolutionMaps(
            N=N, nx=nx, nu=nu, offsets=(ox, ou, oth, osn), sx=sx, su=su,
            trim_delta_deg=self.trim.delta_deg, trim_nz_g=self.trim.nz_g, c_phys=c_phys,
            c_d=c_d, ipos=np.asarray(ipos, dtype=np.intp), idd=np.asarray(idd, dtype=np.intp),
            ML=np.block([[Mx, Lx], [Mu, Lu]]), s_xu=np.concatenate([sx, su]))

        def xi(k: int) -> slice:
            return slice(ox + k * nx, ox + (k + 1) * nx)

        def ui(k: int) -> slice:
            return slice(ou + k * nu, ou + (k + 1) * nu)

        # --- cost: Σ rᵀWr with r = E z - F d - g ν -------------------------------------------
        E_rows: list[sp.spmatrix] = []
        F_rows: list[NDArray[np.float64]] = []
        g_rows: list[NDArray[np.float64]] = []
        W_blocks: list[NDArray[np.float64]] = []
        for k in range(N + 1):
            Ek = sp.lil_matrix((nx, nz_))
            Ek[:, xi(k)] = sp.eye(nx)
            Ek[:, oth:osn] = -Mx
            E_rows.append(Ek)
            F_rows.append(Lx)
            g_rows.append(np.zeros(nx))
            W_blocks.append(Qt if k < N else Pt)
        for k in range(N):
            Ek = sp.lil_matrix((nu, nz_))
            Ek[:, ui(k)] = sp.eye(nu)
            Ek[:, oth:osn] = -Mu
            E_rows.append(Ek)
            F_rows.append(Lu)
            g_rows.append(np.zeros(nu))
            W_blocks.append(Rt)
        Ek = sp.lil_matrix((1, nz_))
        Ek[0, oth:osn] = nth_nz / sig
        E_rows.append(Ek)
        F_rows.append(-(self.N_d[0] / sig)[None, :])
        g_rows.append(np.array([1.0 / sig]))
        W_blocks.append(np.array([[cfg.rho1]]))
        # Allocation preference: non-collective part of the effective steady positions.
        Pi = np.eye(nu) - np.full((nu, nu), 1.0 / nu)
        Sdd = np.zeros((nu, nd))
        Sdd[:, idd] = np.eye(nu) / cfg.position_scale_deg
        Ek = sp.lil_matrix((nu, nz_))
        Ek[:, oth:osn] = Pi @ Mx[ipos]
        E_rows.append(Ek)
        F_rows.append(-Pi @ (Lx[ipos] + Sdd))
        g_rows.append(np.zeros(nu))
        W_blocks.append(cfg.allocation_weight * np.eye(nu))
        E = sp.vstack(E_rows).tocsc()
        Fm = np.vstack(F_rows)
        gv = np.concatenate(g_rows)
        W = sp.block_diag(W_blocks, format="csc")
        EW = (E.T @ W).tocsc()
        Pq = (2.0 * (EW @ E)).tocsc()
        slack_quad = np.zeros(nz_)
        slack_lin = np.zeros(nz_)
        slack_quad[osn:osr] = cfg.nz_slack_quadratic * k_nz**2
        slack_lin[osn:osr] = cfg.nz_slack_linear * k_nz
        slack_quad[osr] = cfg.rate_slack_quadratic * k_rate**2
        slack_lin[osr] = cfg.rate_slack_linear * k_rate
        slack_quad[oss] = cfg.steady_nz_slack_quadratic * k_nzs**2
        slack_lin[oss] = cfg.steady_nz_slack_linear * k_nzs
        slack_lin[oto] = cfg.rho1_exact * k_off
        Pq = (Pq + sp.diags(2.0 * slack_quad)).tocsc()
        self._P = _drop_negligible(sp.triu(Pq, format="csc"), symmetric=True)
        self._q0 = slack_lin
        self._Gq = np.hstack([-2.0 * np.asarray(EW @ Fm), -2.0 * np.asarray(EW @ gv)[:, None]])

        # --- constraints ------------------------------------------------------------------
        # Parameter vector p = [x_init (nx, dynamic), w (nd), g_lo (4), g_hi (4),
        #                       nz_s_lo (1), nz_s_hi (1), ν (1)]  (deviations)
        ip_x = slice(0, nx)
        ip_d = slice(nx, nx + nd)
        ip_glo = slice(nx + nd, nx + nd + 4)
        ip_ghi = slice(nx + nd + 4, nx + nd + 8)
        ip_slo = nx + nd + 8
        ip_shi = nx + nd + 9
        ip_nu = nx + nd + 10
        self._np = nx + nd + 11
        self._ip = (ip_x, ip_d, ip_glo, ip_ghi, ip_slo, ip_shi)
        travel_lo = np.array([model.actuators[s].min_deg for s in SURFACES]) - self.trim.delta_deg
        travel_hi = np.array([model.actuators[s].max_deg for s in SURFACES]) - self.trim.delta_deg
        rate = np.array([model.actuators[s].rate_limit_dps for s in SURFACES])
        self._travel_lo, self._travel_hi = travel_lo, travel_hi
        nzmin = cfg.nz_min_g - self.trim.nz_g
        nzmax = cfg.nz_max_g - self.trim.nz_g
        self._nz_dev_bounds = (nzmin, nzmax)

        A_blocks: list[sp.spmatrix] = []
        l0: list[NDArray[np.float64]] = []
        u0: list[NDArray[np.float64]] = []
        Gl: list[NDArray[np.float64]] = []
        Gu: list[NDArray[np.float64]] = []
        row_layout: dict[str, slice] = {}
        groups: list[tuple[int, int, int]] = []  # (start, per stage, stages) for dual shift
        nrow = 0

        def add(name: str, Ab: sp.spmatrix, lb: NDArray[np.float64], ub: NDArray[np.float64],
                glb: NDArray[np.float64], gub: NDArray[np.float64], per: int = 0,
                stages: int = 0) -> None:
            nonlocal nrow
            r = Ab.shape[0]
            A_blocks.append(sp.csr_matrix(Ab))
            l0.append(lb)
            u0.append(ub)
            Gl.append(glb)
            Gu.append(gub)
            row_layout[name] = slice(nrow, nrow + r)
            if stages:
                groups.append((nrow, per, stages))
            nrow += r

        def zeros_g(r: int) -> NDArray[np.float64]:
            return np.zeros((r, self._np))

        # x_0 = x_init (7h)
        Ab = sp.lil_matrix((nx, nz_))
        Ab[:, xi(0)] = sp.eye(nx)
        G = zeros_g(nx)
        G[:, ip_x] = np.diag(1.0 / sx)
        add("initial", Ab, np.zeros(nx), np.zeros(nx), G, G.copy())
        # dynamics (7b)
        Ab = sp.lil_matrix((N * nx, nz_))
        G = zeros_g(N * nx)
        for k in range(N):
            r = slice(k * nx, (k + 1) * nx)
            Ab[r, xi(k + 1)] = sp.eye(nx)
            Ab[r, xi(k)] = -At
            Ab[r, ui(k)] = -Bt
            G[r, ip_d] = Adt
        add("dynamics", Ab, np.zeros(N * nx), np.zeros(N * nx), G, G.copy(), nx, N)
        # effective positions k = 1..N (7d), hard
        Ab = sp.lil_matrix((N * nu, nz_))
        Glb = zeros_g(N * nu)
        for k in range(N):
            for i in range(nu):
                row = k * nu + i
                Ab[row, ox + (k + 1) * nx + ipos[i]] = 1.0
                Glb[row, ip_d.start + idd[i]] = -1.0 / cfg.position_scale_deg
        add("position", Ab, np.tile(travel_lo, N) / cfg.position_scale_deg,
            np.tile(travel_hi, N) / cfg.position_scale_deg, Glb, Glb.copy(), nu, N)
        # commands k = 0..N-1 (7d), hard
        Ab = sp.lil_matrix((N * nu, nz_))
        for k in range(N):
            Ab[k * nu:(k + 1) * nu, ui(k)] = sp.eye(nu)
        add("command", Ab, np.tile(travel_lo / su, N), np.tile(travel_hi / su, N),
            zeros_g(N * nu), zeros_g(N * nu), nu, N)
        # rates k = 1..N (7d), soft with one slack
        if cfg.rate_constraints:
            lim = np.tile(rate, N) / cfg.rate_scale_dps
            for name, sign in (("rate_upper", -1.0), ("rate_lower", 1.0)):
                Ab = sp.lil_matrix((N * nu, nz_))
                for k in range(N):
                    for i in range(nu):
                        row = k * nu + i
                        Ab[row, ox + (k + 1) * nx + irate[i]] = 1.0
                        Ab[row, osr] = sign * k_rate
                if sign < 0:
                    add(name, Ab, np.full(N * nu, -np.inf), lim, zeros_g(N * nu),
                        zeros_g(N * nu), nu, N)
                else:
                    add(name, Ab, -lim, np.full(N * nu, np.inf), zeros_g(N * nu),
                        zeros_g(N * nu), nu, N)
        # nz k = 1..N (7d), soft with per-stage slacks
        for name, sign in (("nz_upper", -1.0), ("nz_lower", 1.0)):
            Ab = sp.lil_matrix((N, nz_))
            G = zeros_g(N)
            for k in range(N):
                Ab[k, xi(k + 1)] = ct
                Ab[k, osn + k] = sign * k_nz
                G[k, ip_d] = -c_d / sig
            if sign < 0:
                add(name, Ab, np.full(N, -np.inf), np.full(N, nzmax / sig), zeros_g(N), G, 1, N)
            else:
                add(name, Ab, np.full(N, nzmin / sig), np.full(N, np.inf), G, zeros_g(N), 1, N)
        # slacks >= 0 (7f)
        Ab = sp.lil_matrix((N + 3, nz_))
        Ab[:, osn:nz_] = sp.eye(N + 3)
        add("slack", Ab, np.zeros(N + 3), np.full(N + 3, np.inf), zeros_g(N + 3),
            zeros_g(N + 3))
        # effective steady positions in g_θ (7e), hard
        Ab = sp.lil_matrix((nu, nz_))
        Glb = zeros_g(nu)
        Gub = zeros_g(nu)
        for i in range(nu):
            Ab[i, oth:osn] = Mx[ipos[i]]
            for G, ip in ((Glb, ip_glo), (Gub, ip_ghi)):
                G[i, ip.start + i] = 1.0 / cfg.position_scale_deg
                G[i, ip_d] -= Lx[ipos[i]]
                G[i, ip_d.start + idd[i]] -= 1.0 / cfg.position_scale_deg
        add("reference_position", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)
        # steady commands (7e), hard: travel, or g_θ with steady_command_in_reference_bounds
        Ab = sp.lil_matrix((nu, nz_))
        Ab[:, oth:osn] = Mu
        Glb = zeros_g(nu)
        Gub = zeros_g(nu)
        Glb[:, ip_d] = -Lu
        Gub[:, ip_d] = -Lu
        if cfg.steady_command_in_reference_bounds:
            Glb[:, ip_glo] = np.diag(1.0 / su)
            Gub[:, ip_ghi] = np.diag(1.0 / su)
            add("reference_command", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)
        else:
            add("reference_command", Ab, travel_lo / su, travel_hi / su, Glb, Gub)
        # steady nz (7e), soft
        for name, sign in (("reference_nz_upper", -1.0), ("reference_nz_lower", 1.0)):
            Ab = sp.lil_matrix((1, nz_))
            Ab[0, oth:osn] = nth_nz / sig
            Ab[0, oss] = sign * k_nzs
            G = zeros_g(1)
            G[0, ip_d] = -self.N_d[0] / sig
            if sign < 0:
                G[0, ip_shi] += 1.0 / sig
                add(name, Ab, np.full(1, -np.inf), np.zeros(1), zeros_g(1), G)
            else:
                G[0, ip_slo] += 1.0 / sig
                add(name, Ab, np.zeros(1), np.full(1, np.inf), G, zeros_g(1))
        # exact offset penalty: t >= |nz_s - ν| / σ  (ρ1_exact t in the cost)
        for name, sign in (("offset_upper", 1.0), ("offset_lower", -1.0)):
            # sign * (nz_s - ν)/σ <= t  <=>  t*k - sign*Nθθ/σ >= sign*(N_d d - ν)/σ
            Ab = sp.lil_matrix((1, nz_))
            Ab[0, oto] = k_off
            Ab[0, oth:osn] = -sign * nth_nz / sig
            G = zeros_g(1)
            G[0, ip_d] = sign * self.N_d[0] / sig
            G[0, ip_nu] = -sign / sig
            add(name, Ab, np.zeros(1), np.full(1, np.inf), G, zeros_g(1))

        self._A = _drop_negligible(sp.vstack(A_blocks, format="csc"))
        self._l0 = np.concatenate(l0)
        self._u0 = np.concatenate(u0)
        self._Gl = np.vstack(Gl)
        self._Gu = np.vstack(Gu)
        self.row_layout = row_layout
        self.n_constraints = nrow

        # --- warm-start shift maps ------------------------------------------------------
        src = np.arange(nz_)
        for start, per, stages in ((ox, nx, N + 1), (ou, nu, N), (osn, 1, N)):
            for k in range(stages):
                kk = min(k + 1, stages - 1)
                src[start + k * per: start + (k + 1) * per] = np.arange(
                    start + kk * per, start + (kk + 1) * per)
        self._shift_x = src
        srcy = np.arange(nrow)
        for start, per, stages in groups:
            for k in range(stages):
                kk = min(k + 1, stages - 1)
                srcy[start + k * per: start + (k + 1) * per] = np.arange(
                    start + kk * per, start + (kk + 1) * per)
        self._shift_y = srcy

        # --- reference bounds g_θ (absolute deg) ------------------------------------------
        self._travel_abs = np.column_stack([travel_lo, travel_hi]) + self.trim.delta_deg[:, None]
        self._ref_bounds = self._travel_abs.copy()
        self._g_dev: NDArray[np.float64] | None = None  # [g_lo; g_hi] deviations, cached
        self._cmd_bounds = self._travel_abs.copy()
        cr = row_layout["command"]
        self._cmd_rows = [cr.start + np.arange(N) * nu + i for i in range(nu)]

        # --- OSQP, set up once ---------------------------------------------------------------
        self.setup_count = 0
        self._solver = osqp.OSQP()
        p0 = self._params(np.zeros(nx), np.zeros(nd), *self._steady_nz_bounds(0.0)[:2], 0.0)
        self._q = self._q0 + self._Gq @ np.concatenate([np.zeros(nd), [0.0]])
        self._l = self._l0 + self._Gl @ p0
        self._u = self._u0 + self._Gu @ p0
        self._setup()
        # Per-step buffers (solve() fills them; export_qp() and qp_vectors() copy).
        self._pq = np.zeros(nd + 1)  # [w, ν] for q
        self._p = np.zeros(self._np)
        self._l_osqp = np.empty(nrow)  # l, u clamped to ±OSQP_INFTY for the solver
        self._u_osqp = np.empty(nrow)
        # l and u depend on p only in the rows where G_l, G_u have nonzeros (186 of 689 by
        # default): one dense product over those rows, stacked (l rows, then u rows).
        self._rows_l = np.flatnonzero(np.any(self._Gl != 0.0, axis=1))
        self._rows_u = np.flatnonzero(np.any(self._Gu != 0.0, axis=1))
        self._G_lu = np.vstack([self._Gl[self._rows_l], self._Gu[self._rows_u]])
        self._last_z: NDArray[np.float64] | None = None
        self._last_y: NDArray[np.float64] | None = None
        self._good_plan: MPCPlan | None = None
        self._steps_since_good = 0
        self._last_u0 = self.trim.delta_deg.copy()

    # --- setup / settings ------------------------------------------------------------------
    def _setup(self) -> None:
        self._solver.setup(P=self._P, q=self._q, A=self._A, l=self._l, u=self._u,
                           **self.config.osqp.as_osqp_kwargs())
        self.setup_count += 1
        # The compiled solver behind osqp.OSQP: the per-step calls (vector update, warm
        # start, solve, reading the result) go to it directly, which skips the wrapper's
        # per-call work (looking up OSQP_INFTY twice per update; a namespace of every info
        # field per solve). Same C calls, same results; without it (another osqp build)
        # the wrapper is used.
        self._osqp_infty = float(osqp.constant("OSQP_INFTY"))
        ext = getattr(self._solver, "_solver", None)
        needed = ("update_data_vec", "warm_start", "solve", "info", "solution")
        self._ext = ext if ext is not None and all(hasattr(ext, a) for a in needed) else None

    @property
    def solver(self) -> osqp.OSQP:
        """The OSQP object (set up once in the constructor)."""
        return self._solver

    def solver_settings(self) -> dict[str, Any]:
        """The settings as read back from the OSQP solver object."""
        s = self._solver.settings
        return {f.name: getattr(s, f.name) for f in fields(OSQPSettings)}

    # --- reconfiguration (vectors only) -------------------------------------------------------
    @property
    def reference_bounds(self) -> dict[str, tuple[float, float]]:
        """``g_θ`` per surface, absolute [deg]."""
        return {s: (float(lo), float(hi)) for s, (lo, hi) in zip(SURFACES, self._ref_bounds,
                                                                     strict=True)}

    def set_reference_bounds(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Set ``g_θ`` of one surface (effective steady position), absolute [deg].

        Changes only the ``l``/``u`` vectors of the next solve; the solver is never rebuilt.

        Raises:
            MPCInputError: unknown surface, non-finite values, or ``lower > upper``.
        """
        i = self._checked_surface(surface)
        lo, hi = self._checked_interval(surface, lower_deg, upper_deg)
        self._ref_bounds[i] = (lo, hi)
        self._g_dev = None

    def set_all_reference_bounds(self, bounds_deg: ArrayLike) -> None:
        """Set ``g_θ`` of all surfaces from an array (4, 2) of (lower, upper), absolute [deg]."""
        b = np.asarray(bounds_deg, dtype=float)
        if b.shape != (N_SURFACES, 2):
            raise MPCInputError(f"bounds must have shape (4, 2) ({SURFACES}), got {b.shape}")
        for s, (lo, hi) in zip(SURFACES, b, strict=True):
            self.set_reference_bounds(s, lo, hi)

    def reset_reference_bounds(self) -> None:
        """Restore ``g_θ = g`` (the full travel) for every surface."""
        self._ref_bounds = self._travel_abs.copy()
        self._g_dev = None

    @property
    def command_bounds(self) -> dict[str, tuple[float, float]]:
        """Bounds of the predicted commands ``u_0..u_{N-1}`` per surface, absolute [deg]."""
        return {s: (float(lo), float(hi)) for s, (lo, hi) in zip(SURFACES, self._cmd_bounds,
                                                                     strict=True)}

    def set_command_bounds(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Bound the predicted commands of one surface (7d), absolute [deg], vectors only.

        **Not part of the paper's scheme** (Remark 10 reconfigures only ``g_θ``): an option
        for a surface diagnosed *stuck*. The prediction model still moves a stuck surface
        when commanded, so after the diagnosis the MPC keeps planning transients with it
        that do not happen; on the fixture and the linearized JSBSim model that caused an
        nz undershoot of 0.026 g below the limit in the paper's stuck scenario, and pinning
        the stuck surfaces' commands at δf (with their ``d_δ`` reset to 0 and frozen)
        removed it. The steady command ``u_s`` stays bounded by the travel only.

        Raises:
            MPCInputError: unknown surface, non-finite values, ``lower > upper``, or
                bounds outside the travel.
        """
        i = self._checked_surface(surface)
        lo, hi = self._checked_interval(surface, lower_deg, upper_deg)
        t_lo, t_hi = self._travel_abs[i]
        if lo < t_lo or hi > t_hi:
            raise MPCInputError(
                f"command bounds of {surface!r} [{lo}, {hi}] deg must lie inside the travel "
                f"[{t_lo}, {t_hi}] deg")
        self._cmd_bounds[i] = (lo, hi)
        rows = self._cmd_rows[i]
        self._l0[rows] = (lo - self.trim.delta_deg[i]) / self._su[i]
        self._u0[rows] = (hi - self.trim.delta_deg[i]) / self._su[i]

    def reset_command_bounds(self) -> None:
        """Restore the command bounds of every surface to the travel."""
        for i, s in enumerate(SURFACES):
            self.set_command_bounds(s, *self._travel_abs[i])

    def _checked_surface(self, surface: str) -> int:
        try:
            return surface_index(surface)
        except ValueError as exc:
            raise MPCInputError(str(exc)) from None

    @staticmethod
    def _checked_interval(surface: str, lower_deg: float, upper_deg: float
                          ) -> tuple[float, float]:
        lo, hi = float(lower_deg), float(upper_deg)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise MPCInputError(f"bounds of {surface!r} must be finite, got [{lo!r}, {hi!r}]")
        if lo > hi:
            raise MPCInputError(f"bounds of {surface!r}: lower {lo} deg > upper {hi} deg")
        return lo, hi

    def reset(self) -> None:
        """Forget the warm start, the last plan and the last command (a new run)."""
        self._last_z = None
        self._last_y = None
        self._good_plan = None
        self._steps_since_good = 0
        self._last_u0 = self.trim.delta_deg.copy()

    # --- the step -------------------------------------------------------------------------------
    def _steady_nz_bounds(self, eps_nl: float) -> tuple[float, float, bool]:
        lo, hi = self._nz_dev_bounds
        m = self.config.steady_nz_margin_g
        lo, hi = lo + m, hi - m
        if self.config.tightening:
            t = min(self.config.k_eps_g * max(eps_nl, 0.0), self.config.tightening_max_g)
            lo, hi = lo + t, hi - t
        clamped = lo > hi
        if clamped:
            lo = hi = 0.5 * (lo + hi)
        return lo, hi, clamped

    def _params(self, x_p: NDArray[np.float64], d: NDArray[np.float64], nzs_lo: float,
                nzs_hi: float, nu_dev: float) -> NDArray[np.float64]:
        g = self._ref_bounds - self.trim.delta_deg[:, None]
        return np.concatenate([x_p, d, g[:, 0], g[:, 1], [nzs_lo, nzs_hi, nu_dev]])

    def solve(self, x_init: ArrayLike, nu_nz_abs_g: float, eps_nl: float = 0.0) -> MPCStep:
        """Solve (7)-(8) for the current estimate and reference.

        Args:
            x_init: augmented state of eq. (6), deviations (n,) (:class:`StateEstimator`'s
                ``x_init``).
            nu_nz_abs_g: reference ν = nz_ref, absolute [g].
            eps_nl: mismatch bound ε_nl (units: see :attr:`MPCConfig.k_eps_g`).

        Returns:
            :class:`MPCStep`. Never raises on solver trouble (fallback instead); raises
            :class:`MPCInputError` only on a wrong shape.
        """
        t0 = time.perf_counter()
        x = np.asarray(x_init, dtype=float)
        if x.shape != (self._lay.n,):
            raise MPCInputError(f"x_init must have shape ({self._lay.n},), got {x.shape}")
        eps_ok = math.isfinite(eps_nl)
        nzs_lo, nzs_hi, clamped = self._steady_nz_bounds(float(eps_nl) if eps_ok else 0.0)
        nz_trim = self.trim.nz_g
        bounds_abs = (nzs_lo + nz_trim, nzs_hi + nz_trim)
        if not (eps_ok and math.isfinite(nu_nz_abs_g) and np.isfinite(x).all()):
            return self._fallback(MPCStatus.INVALID_INPUT, 0, t0, clamped, bounds_abs)
        nx, nd = self._nx, self._nd
        d = x[self._pa]
        # ν saturated to the steady nz interval widened by nz_scale/2 (module docstring).
        band = 0.5 * self._sig
        nu_dev = min(max(float(nu_nz_abs_g) - nz_trim, nzs_lo - band), nzs_hi + band)
        # p = [x_p, w, g_lo, g_hi, nz_s_lo, nz_s_hi, ν] (see _params), in place
        p = self._p
        p[:nx] = x[self._dy]
        p[nx:nx + nd] = d
        if self._g_dev is None:
            g = self._ref_bounds - self.trim.delta_deg[:, None]
            self._g_dev = np.concatenate([g[:, 0], g[:, 1]])
        p[nx + nd:nx + nd + 8] = self._g_dev
        p[nx + nd + 8:] = (nzs_lo, nzs_hi, nu_dev)
        pq = self._pq
        pq[:nd] = d
        pq[nd] = nu_dev
        self._q = self._q0 + self._Gq @ pq
        # = l0 + G_l p and u0 + G_u p (the other rows of G are zero)
        r = self._G_lu @ p
        nl = len(self._rows_l)
        self._l = self._l0.copy()
        self._l[self._rows_l] += r[:nl]
        self._u = self._u0.copy()
        self._u[self._rows_u] += r[nl:]
        ws = self._warm_start_point()
        ext = self._ext
        try:
            if ext is not None:
                # vectors only; ±inf clamped to ±OSQP_INFTY as OSQP.update does
                inf = self._osqp_infty
                ext.update_data_vec(q=self._q, l=np.maximum(self._l, -inf, out=self._l_osqp),
                                    u=np.minimum(self._u, inf, out=self._u_osqp))
                if ws is not None:
                    ext.warm_start(*ws)
                ext.solve()
                info = ext.info
                sol = ext.solution
                status_val, iters, obj = int(info.status_val), int(info.iter), info.obj_val
                z = np.asarray(sol.x, dtype=float)
                y = np.asarray(sol.y, dtype=float)
            else:
                solver = self._solver
                solver.update(q=self._q, l=self._l, u=self._u)  # vectors only
                if ws is not None:
                    solver.warm_start(x=ws[0], y=ws[1])
                res = solver.solve(raise_error=False)
                status_val, iters, obj = int(res.info.status_val), int(res.info.iter), \
                    res.info.obj_val
                z = np.asarray(res.x, dtype=float)
                y = np.asarray(res.y, dtype=float)
            status = OSQP_STATUS_MAP.get(status_val, MPCStatus.SOLVER_ERROR)
        except (osqp.OSQPException, ValueError, RuntimeError):
            return self._fallback(MPCStatus.SOLVER_ERROR, 0, t0, clamped, bounds_abs)
        # (a sum is finite iff every term is, short of overflowing 1.8e308)
        if status is MPCStatus.SOLVED and not math.isfinite(float(z.sum()) + float(y.sum())):
            status = MPCStatus.SOLVER_ERROR
        if not status.ok:
            return self._fallback(status, iters, t0, clamped, bounds_abs)

        self._last_z, self._last_y = z, y  # this solve's own arrays (read-only from here)
        plan, ref = self._unpack(z, d)
        _, ou, _, osn, _, oss = self._o
        cmd_b = self._cmd_bounds
        u_first = z[ou:ou + self._nu] * self._su + self.trim.delta_deg  # = plan.inputs_deg[0]
        u0 = np.minimum(np.maximum(u_first, cmd_b[:, 0]), cmd_b[:, 1])
        self._good_plan = plan
        self._steps_since_good = 0
        self._last_u0 = u0.copy()
        s_nz, s_rate, s_nzs = self._slack_scale
        slack = z[osn:oss + 1].tolist()  # s_nz (N), s_rate, s_nz_steady
        return MPCStep(
            u0_deg=u0, status=status, iterations=iters,
            solve_time_s=time.perf_counter() - t0, plan=plan, reference=ref,
            nz_slack_max_g=max(*slack[:-2], 0.0) * s_nz,
            steady_nz_slack_g=max(slack[-1], 0.0) * s_nzs,
            rate_slack_dps=max(slack[-2], 0.0) * s_rate,
            fallback_used=False, fallback_source=FallbackSource.NONE,
            tightening_clamped=clamped, steady_nz_bounds_g=bounds_abs,
            nu_used_g=nu_dev + nz_trim, objective=float(obj),
        )

    def _warm_start_point(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Primal and dual warm start: the last good solution shifted by one stage."""
        z, y = self._last_z, self._last_y
        if z is None or y is None:
            return None
        return z[self._shift_x], y[self._shift_y]

    def _unpack(self, z: NDArray[np.float64], d: NDArray[np.float64]
                ) -> tuple[MPCPlan, ArtificialReference]:
        """Plan and artificial reference of a solution ``z`` (arrays computed when read)."""
        oth, osn = self._o[2], self._o[3]
        nz_s = float(self.N_theta[0] @ z[oth:osn] + self.N_d[0] @ d) + self.trim.nz_g
        maps = self._solution_maps
        plan = _SolvedPlan._deferred_from(partial(maps.plan_arrays, z, d))
        ref = _SolvedReference._deferred_from(partial(maps.reference_arrays, z, d),
                                              nz_s_g=nz_s)
        return plan, ref

    def _fallback(self, status: MPCStatus, iters: int, t0: float, clamped: bool,
                  bounds_abs: tuple[float, float]) -> MPCStep:
        N, nx = self.N, self._nx
        self._steps_since_good += 1
        j = self._steps_since_good
        gp = self._good_plan
        nan_ref = ArtificialReference(
            theta=np.full(self.n_theta, np.nan), x_s=np.full(nx, np.nan),
            u_s_deg=np.full(N_SURFACES, np.nan), nz_s_g=math.nan,
            delta_eff_s_deg=np.full(N_SURFACES, np.nan))
        if gp is not None and j < N:
            u0 = gp.inputs_deg[j].copy()
            source = FallbackSource.PREVIOUS_PLAN
            idx_x = np.minimum(np.arange(N + 1) + j, N)
            idx_u = np.minimum(np.arange(N) + j, N - 1)
            plan = MPCPlan(states=gp.states[idx_x], inputs_deg=gp.inputs_deg[idx_u],
                           nz_g=gp.nz_g[idx_x],
                           effective_position_deg=gp.effective_position_deg[idx_x])
        else:
            u0 = self._last_u0.copy()
            source = FallbackSource.HOLD_LAST
            plan = MPCPlan(states=np.full((N + 1, nx), np.nan),
                           inputs_deg=np.tile(u0, (N, 1)), nz_g=np.full(N + 1, np.nan),
                           effective_position_deg=np.full((N + 1, N_SURFACES), np.nan))
        self._last_u0 = u0.copy()
        return MPCStep(
            u0_deg=u0, status=status, iterations=iters,
            solve_time_s=time.perf_counter() - t0, plan=plan, reference=nan_ref,
            nz_slack_max_g=math.nan, steady_nz_slack_g=math.nan, rate_slack_dps=math.nan,
            fallback_used=True, fallback_source=source, tightening_clamped=clamped,
            steady_nz_bounds_g=bounds_abs, nu_used_g=math.nan, objective=math.nan,
        )

    # --- export -----------------------------------------------------------------------------------
    def export_qp(self) -> ExportedQP:
        """The QP of the last :meth:`solve` (or of the nominal parameters before any)."""
        return ExportedQP(
            P=self._P.copy(), q=self._q.copy(), A=self._A.copy(), l=self._l.copy(),
            u=self._u.copy(), layout=dict(self.layout), row_layout=dict(self.row_layout),
            variable_scale=self._vscale.copy(),
        )

    def qp_vectors(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Copies of ``(q, l, u)`` of the last :meth:`solve` (what :meth:`export_qp` gives,
        without copying the constant ``P`` and ``A``)."""
        return self._q.copy(), self._l.copy(), self._u.copy()

    def last_solution(self) -> NDArray[np.float64] | None:
        """The scaled primal solution ``z`` of the last successful solve (or ``None``)."""
        return None if self._last_z is None else self._last_z.copy()


__all__ = [
    "OSQP_STATUS_MAP",
    "ArtificialReference",
    "ExportedQP",
    "FallbackSource",
    "MPCConfig",
    "MPCInputError",
    "MPCPlan",
    "MPCStatus",
    "MPCStep",
    "OSQPSettings",
    "TrackingMPC",
]
