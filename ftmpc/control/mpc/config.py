"""Settings of the MPC for tracking (paper Section 3.4, eqs. (7)-(8)) and of its solvers.

Frozen dataclasses validated at construction (the project's rule): :class:`MPCConfig` (the
problem and which backend solves it), :class:`OSQPSettings` (the sparse backend) and
:class:`DAQPSettings` (the exact condensed backend). Nothing here imports a solver.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Final

from aircraft.signals import LONGITUDINAL_STATES
from ftmpc.config import from_mapping
from ftmpc.errors import ConfigError

SOLVERS: Final[tuple[str, ...]] = ("osqp", "daqp")
"""Backends of :attr:`MPCConfig.solver`: ``osqp`` (sparse ADMM, :mod:`.backends.osqp`) and
``daqp`` (condensed, exact dual active set, :mod:`.backends.daqp`)."""


@dataclass(frozen=True)
class OSQPSettings:
    """OSQP settings, all passed explicitly to ``setup`` (names as OSQP 1.x).

    Defaults are NOTES-qp.md's "tuned" set (polishing off, adaptive rho,
    ``check_termination 5``, dual-gap check off) with the tolerances derived from the
    first-move accuracy the MPC needs (docs/osqp_tuning.md), plus an explicit iteration
    limit (a solve cut short is a fallback, not a silent answer).

    **Tolerances** ``eps_abs = eps_rel = 5e-5`` (session 9: 1e-4). OSQP stops when the
    primal and dual residuals are below ``eps_abs + eps_rel * max(norms)``; in this QP the
    dual residual's norms (``Pz``, ``A'y``, ``q``) are ~30-45 in scaled units, the primal's
    (``Az``, ``z``) ~1-2, so ``eps_rel`` sets the dual tolerance, which the first-move
    error follows (measured: ``eps_abs`` 3e-5 alone changed it by -9 %). Requirement (issue
    10): the first move within 0.015 deg of the exact optimum at the p99. Over the fault
    space (calibration set: 7,500 JSBSim steps, faults, light turbulence, sensor noise) the
    first-move error's p99 grew in proportion to the tolerance, 2.0-2.2e2 deg per unit of
    eps (2e-4: 0.039 deg, 1e-4: 0.022, 7e-5: 0.015, 5e-5: 0.011), so 1e-4 missed by 1.44x
    (the requirement alone asks eps <= ~6.9e-5); halving it gives 5e-5, a 1.38x margin for
    unseen runs (a chosen round step, not derived; held-out p99 0.0118 deg). It costs ~20 % more ADMM
    iterations (mean 37 -> 45) and CPU time. Not tuned further: the same sweep showed
    ``rho`` irrelevant (adaptive rho sets it within the first solves and OSQP keeps it
    across solves), ``check_termination`` 10 and the warm-start variants within noise,
    ``check_termination`` 1 slower (a residual check costs more than an ADMM iteration).

    The wall-clock ``time_limit`` is off by default: with it, whether a hard solve is cut
    depended on the machine's load and runs were not repeatable; 1,500 iterations take
    ~25 ms here, inside Ts = 40 ms. A real-time deployment would set ``time_limit`` below
    Ts.

    Attributes:
        max_iter: OSQP iteration limit.
        time_limit: [s]; 0 disables it.
    """

    eps_abs: float = 5e-5
    eps_rel: float = 5e-5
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
        for name in (
            "eps_abs",
            "eps_rel",
            "eps_prim_inf",
            "eps_dual_inf",
            "rho",
            "sigma",
            "delta",
            "adaptive_rho_tolerance",
            "adaptive_rho_fraction",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"OSQPSettings.{name} must be finite and > 0, got {v!r}")
        if not (0.0 < self.alpha < 2.0):
            raise ConfigError(f"OSQPSettings.alpha must be within (0, 2), got {self.alpha!r}")
        if not (math.isfinite(self.time_limit) and self.time_limit >= 0):
            raise ConfigError(f"OSQPSettings.time_limit must be >= 0 s, got {self.time_limit!r}")
        for name in (
            "max_iter",
            "check_termination",
            "scaling",
            "adaptive_rho_interval",
            "polish_refine_iter",
        ):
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


@dataclass(frozen=True)
class DAQPSettings:
    """Settings of the condensed DAQP backend (:mod:`ftmpc.control.mpc.backends.daqp`).

    DAQP is a dual active-set method: it stops at the exact optimum of the condensed QP (to
    ``primal_tol``/``dual_tol``) or reports why it could not. Defaults are DAQP's own except
    ``iter_limit``, which is explicit (a cut solve is a fallback).

    Attributes:
        primal_tol: DAQP's primal feasibility tolerance (scaled units).
        dual_tol: DAQP's dual feasibility tolerance.
        iter_limit: DAQP's iteration limit (one iteration adds or removes one constraint).
        regularization: added to every diagonal entry of the condensed Hessian smaller than
            it (the exact-offset variable ``t`` has no quadratic cost; DAQP needs a positive
            definite Hessian, NOTES-qp.md: 1e-9 was enough and changes no first move
            measurably).
        cold_retry: on a failed hot-started solve, solve once more from an empty working
            set before the fallback applies.
        zero_tol: DAQP's ``zero_tol``, below which it takes a Cholesky pivot of the
            Hessian for singular (DAQP 0.11's default 1e-11). At the default the pivot of
            ``t`` (its ``regularization``) counts as singular: DAQP 0.11 (``eps_prox < 0``,
            "semi-proximal") then regularizes that direction and solves a sequence of
            proximal sub-problems, ~2x the C time of every solve, and its ``iterations``
            add the sub-problems' (the 2-4 "iterations" of a step whose working set did not
            change). 1e-12 lets DAQP take the Hessian as the positive definite matrix it
            is: one exact QP solve (docs/performance.md, "DAQP iterations").
        refactor_tol: DAQP's ``refactor_tol``: at an optimum whose working-set
            factorization has a pivot below it, DAQP refactors the working set from scratch
            and confirms the optimum once more (one more iteration). DAQP 0.11's 1e-9 did that
            on ~60 % of the steps of a 60-s run (the working set's smallest pivot lies
            between 1e-11 and 1e-9) for the same solution to 1e-15; 1e-12 keeps the
            refactorization for a working set nearer to singular.
    """

    primal_tol: float = 1e-6
    dual_tol: float = 1e-12
    iter_limit: int = 1000
    regularization: float = 1e-9
    cold_retry: bool = True
    zero_tol: float = 1e-12
    refactor_tol: float = 1e-12

    def __post_init__(self) -> None:
        for name in ("primal_tol", "dual_tol", "regularization", "zero_tol", "refactor_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"DAQPSettings.{name} must be finite and > 0, got {v!r}")
        v = self.iter_limit
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"DAQPSettings.iter_limit must be an integer >= 1, got {v!r}")
        if not isinstance(self.cold_retry, bool):
            raise ConfigError(f"DAQPSettings.cold_retry must be a boolean, got {self.cold_retry!r}")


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
            :meth:`~ftmpc.control.mpc.TrackingMPC.solve`]. 1 g per unit, chosen on the JSBSim plant: the
            fault-free nz violation fell from 0.0065 g (off) to 0.003 g.
        tightening_signal: which mismatch the controller passes as ``eps_nl`` (issue 9,
            item 1): ``"eps_nl"`` (as shipped: the dimensionless scaled ``[q, V, α]``
            one-step error, 1 g per unit) or ``"eps_nl_g"`` (the one-step nz prediction
            error ``|C_nz Δx̄|`` in g, :mod:`ftmpc.estimation`: the unit of what (7e)
            tightens, so ``k_eps_g`` is then g per g).
        tightening_max_g: cap on the tightening [g]; none by default (the paper). In light
            turbulence eps_nl reaches ~1.9 (gusts are plant-model mismatch too) and the
            steady nz interval collapses to its midpoint: the artificial reference stops
            following the doublet and nz stays inside its limits. Measured on the 200-case
            light-turbulence campaign: with a 0.05-g cap the peak nz violation rose from a
            median 0.048 g to 0.151 g and the time outside from 0.24 s to 5.0 s per run.
        steady_command_in_reference_bounds: bound steady commands by ``g_θ`` too.
        input_rate_weight: weight ``S = w_Δ I`` of the command-change penalty
            ``Σ_{k<N} ||u_k - u_{k-1}||²_S`` added to (8) (per input_scale_deg²), with
            ``u_{-1}`` the previously applied command (a parameter of the QP). The terminal
            cost and the LQR gain are then those of the system augmented with ``u_{k-1}``
            (:mod:`ftmpc.control.mpc.problem`), so the unconstrained MPC is still the
            infinite-horizon LQR. 0 (today's cost) drops the term and the augmentation.
            Default 1: measured on JSBSim (light turbulence, campaign_200 noise, 5 seeds,
            ``examples/smooth_commands.md``) it lowers the inner rate RMS 5.7 -> 5.0 deg/s
            and the fault-free FD residual J p99 0.084 -> 0.077 deg at unchanged nz sigma
            and tracking, and keeps the paper's detections within one period; 10 halved
            the residuals but missed the inner stall load on the linear plant and detected
            the inner faults on JSBSim 0.28 s later (the commands excite the residual less).
        command_rate_limit: hard command-rate rows ``|u_k - u_{k-1}| <= r_i Ts``,
            ``k = 0..N-1`` (``r_i`` the rate limit of the controller's actuator model, equal
            to the hardware's :data:`aircraft.parameters.PLANT_ACTUATORS`), so that no
            command step asks for more than the actuator can give in one period. ``False``
            (today) drops them. Both at their "off" value (``input_rate_weight=0``,
            ``command_rate_limit=False``) restore today's QP exactly. Hard, not soft:
            holding the (clipped) previous command always meets them, so they cannot make
            the QP infeasible; the applied first move is clipped to them exactly (the
            solver meets them to its tolerance, ~0.004 deg with OSQP). On: 18.9 % -> 0 % of
            steps beyond the rate limit in turbulence, no change in nz sigma or tracking.
        nz_rows_after_inverse_response: the soft nz rows of (7d) bound stages
            ``k_0..N`` only, ``k_0`` the first stage after the elevator's inverse response
            (:func:`ftmpc.control.mpc.problem.inverse_response_stages`: the step response
            of elevator -> nz, RHP zero at +9.25 rad/s, has the wrong sign on stages 1-5 at
            the paper's point, so ``k_0 = 6``, 0.24 s). On the earlier stages every held
            command moves nz the wrong way: a plan lowers their predicted excess over the
            backed-off limit only with the inverse response of a move it reverses a few
            stages later. With those rows (False: the paper's rows on ``k = 1..N``, the
            QP before session 6) the MPC answered every predicted excess at the top
            plateau with rate-limited command reversals, and the inner pair's model
            mismatch under them raised the fault-free false alarm of issue 8 (``ftmpc run
            fault-free --turbulence light --sensor-noise --seed 5005``). Default True
            (session 6): measured in ``docs/false_alarm_5005.md``.
        nz_violation_probability: ``p``, the stated probability per sample of nz beyond
            a limit while the backed-off bound is active (issue 9, item 3; a chance
            constraint, :mod:`ftmpc.control.mpc.backoff`): the trajectory nz rows (7d) are
            tightened by ``b_k = z_{1-p} σ_k`` and the steady interval (7e) by ``z_{1-p} σ_∞``.
            With a probability set, the ε_nl tightening of (7e) is not applied (the
            back-off replaces it, :func:`ftmpc.control.mpc.step.steady_nz_bounds`).
            Default 0.03 (session 4): on JSBSim in light turbulence with campaign_200's
            sensor noise it flies the doublet (absolute tracking RMSE 0.107 g against
            0.142-0.144 g with the paper's tightening, ``examples/tradeoff.md``), its
            measured outside fraction while active is 1.10x the design over 50 runs, the
            first 100 diagnosis-validation cases keep their diagnoses, and in calm air nz
            stays inside the band (0.000 g violation; tracking ~10 % worse than the
            paper's tightening, since the doublet's 1.2/0.8-g plateaus sit on the limits
            and are flown ``z_{1-p} σ`` inside them).
            ``None``: the paper's setting (no back-off, ``k_ε ε_nl`` tightening of (7e),
            the QP before issue 9's item 3); campaign TOML ``"paper"``, CLI
            ``--nz-violation-probability paper``.
        nz_spread_prior_g: the initial ``σ_k`` of the online spread estimate [g].
        nz_spread_window_s: its averaging time constant [s].
        nz_spread_correlation_s: correlation time ``τ`` [s] of the nz prediction error,
            used to extrapolate the measured ``σ_N`` (``N Ts`` ahead) to the stationary
            spread ``σ_∞ = σ_N / sqrt(1 - exp(-2 N Ts / τ))`` that a plateau held for longer
            than the horizon sees; the steady back-off of (7e) is ``z_{1-p} σ_∞``
            (:func:`ftmpc.control.mpc.backoff.stationary_factor`, derivation there).
            Default 1.30 s: the Milspec vertical gust's ``τ_w = L_w / (2V)`` at the design
            point (12,500 ft, 335 kt CAS, :func:`trim.gust.gust_model`), the error JSBSim's
            turbulence makes. ``None``: ``b_N = z σ_N`` (before issue 9's item-3 fix:
            2.6x the designed ``p`` at 1 %).
        solver: the backend, ``"daqp"`` (condensed, exact; default) or ``"osqp"``
            (sparse, for long horizons); :data:`SOLVERS`. Both solve the same QP
            (:mod:`ftmpc.control.mpc.qp`). DAQP is the default because it is exact, faster
            and had no fallback over the diagnosis validation campaign (README, "Speed").
        osqp: :class:`OSQPSettings` (used when ``solver == "osqp"``).
        osqp_warm_start: ``"shifted"`` (default: the last good primal and dual solution
            shifted by one stage) or ``"previous"`` (unshifted; NOTES-qp.md measured 15
            instead of 20 iterations; ``ftmpc bench`` reports both).
        daqp: :class:`DAQPSettings` (used when ``solver == "daqp"``).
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
    tightening_signal: str = "eps_nl"
    tightening_max_g: float = math.inf
    steady_command_in_reference_bounds: bool = False
    input_rate_weight: float = 1.0
    command_rate_limit: bool = True
    nz_rows_after_inverse_response: bool = True
    nz_violation_probability: float | None = 0.03
    nz_spread_prior_g: float = 0.02
    nz_spread_window_s: float = 10.0
    nz_spread_correlation_s: float | None = 1.30
    solver: str = "daqp"
    osqp: OSQPSettings = field(default_factory=OSQPSettings)
    osqp_warm_start: str = "shifted"
    daqp: DAQPSettings = field(default_factory=DAQPSettings)

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise ConfigError(f"MPCConfig.horizon must be an integer >= 1, got {self.horizon!r}")
        for name in (
            "position_weight",
            "rate_weight",
            "acceleration_weight",
            "nz_weight",
            "allocation_weight",
            "rho1_exact",
            "nz_slack_linear",
            "nz_slack_quadratic",
            "steady_nz_slack_linear",
            "steady_nz_slack_quadratic",
            "rate_slack_linear",
            "rate_slack_quadratic",
            "k_eps_g",
            "steady_nz_margin_g",
            "input_rate_weight",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"MPCConfig.{name} must be finite and >= 0, got {v!r}")
        for name in (
            "input_weight",
            "rho1",
            "position_scale_deg",
            "rate_scale_dps",
            "acceleration_scale_dps2",
            "input_scale_deg",
            "nz_scale_g",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"MPCConfig.{name} must be finite and > 0, got {v!r}")
        for name in ("aircraft_weights", "aircraft_scales"):
            table = dict(getattr(self, name))
            unknown = sorted(set(table) - set(LONGITUDINAL_STATES))
            if unknown:
                raise ConfigError(
                    f"MPCConfig.{name}: unknown state(s) {unknown}; expected among {LONGITUDINAL_STATES}"
                )
            for k, v in table.items():
                ok = math.isfinite(v) and (v >= 0 if name == "aircraft_weights" else v > 0)
                if not ok:
                    raise ConfigError(
                        f"MPCConfig.{name}[{k!r}] must be finite and "
                        f"{'>= 0' if name == 'aircraft_weights' else '> 0'}, "
                        f"got {v!r}"
                    )
            object.__setattr__(self, name, {k: float(v) for k, v in table.items()})
        if not (
            math.isfinite(self.nz_min_g) and math.isfinite(self.nz_max_g) and self.nz_min_g < self.nz_max_g
        ):
            raise ConfigError(
                f"MPCConfig.nz_min_g < nz_max_g required (finite), got [{self.nz_min_g!r}, {self.nz_max_g!r}]"
            )
        if isinstance(self.osqp, Mapping):  # e.g. a TOML table
            object.__setattr__(self, "osqp", from_mapping(OSQPSettings, self.osqp, where="MPCConfig.osqp"))
        if not (self.tightening_max_g >= 0):  # +inf (no cap) allowed, NaN and < 0 not
            raise ConfigError(
                f"MPCConfig.tightening_max_g must be >= 0 (inf: no cap), got {self.tightening_max_g!r}"
            )
        if not isinstance(self.osqp, OSQPSettings):
            raise ConfigError(f"MPCConfig.osqp must be OSQPSettings, got {type(self.osqp)}")
        if isinstance(self.daqp, Mapping):
            object.__setattr__(self, "daqp", from_mapping(DAQPSettings, self.daqp, where="MPCConfig.daqp"))
        if not isinstance(self.daqp, DAQPSettings):
            raise ConfigError(f"MPCConfig.daqp must be DAQPSettings, got {type(self.daqp)}")
        if self.osqp_warm_start not in ("shifted", "previous"):
            raise ConfigError(
                f"MPCConfig.osqp_warm_start must be 'shifted' or 'previous', got {self.osqp_warm_start!r}"
            )
        p = self.nz_violation_probability
        if p is not None and not (isinstance(p, (int, float)) and 0.0 < p < 0.5):
            raise ConfigError(
                f"MPCConfig.nz_violation_probability must be None or within (0, 0.5), got {p!r}"
            )
        if not (math.isfinite(self.nz_spread_prior_g) and self.nz_spread_prior_g >= 0):
            raise ConfigError(
                f"MPCConfig.nz_spread_prior_g must be finite and >= 0, got {self.nz_spread_prior_g!r}"
            )
        if not (math.isfinite(self.nz_spread_window_s) and self.nz_spread_window_s > 0):
            raise ConfigError(
                f"MPCConfig.nz_spread_window_s must be finite and > 0, got {self.nz_spread_window_s!r}"
            )
        tau = self.nz_spread_correlation_s
        if tau is not None and (
            isinstance(tau, bool) or not isinstance(tau, int | float) or not (0 < tau < math.inf)
        ):
            raise ConfigError(
                f"MPCConfig.nz_spread_correlation_s must be None or finite and > 0, got {tau!r}"
            )
        if self.tightening_signal not in ("eps_nl", "eps_nl_g"):
            raise ConfigError(
                f"MPCConfig.tightening_signal must be 'eps_nl' or 'eps_nl_g', got {self.tightening_signal!r}"
            )
        if not isinstance(self.command_rate_limit, bool):
            raise ConfigError(f"MPCConfig.command_rate_limit must be a bool, got {self.command_rate_limit!r}")
        if not isinstance(self.nz_rows_after_inverse_response, bool):
            raise ConfigError(
                f"MPCConfig.nz_rows_after_inverse_response must be a bool, "
                f"got {self.nz_rows_after_inverse_response!r}"
            )
        if self.solver not in SOLVERS:
            raise ConfigError(
                f"MPCConfig.solver: unknown solver {self.solver!r}; expected one of {', '.join(SOLVERS)}"
            )
