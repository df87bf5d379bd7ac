"""State estimation for the MPC: elevator observers, disturbance observer, eps_nl, delays.

Paper Sections 3.1, 3.2, eq. (3), and the sensor-delay compensation of Section 2.1. Every
object here is a controller component: it never touches the plant, it maps
(state, measurement, last command) to (next state, output), and its state is an explicit,
inspectable frozen dataclass (:class:`EstimatorState`). :class:`StateEstimator` holds the
state for the closed loop (:meth:`StateEstimator.update`); :meth:`StateEstimator.step` is
the same map without side effects.

Everything works in **deviations from trim** (:class:`ftmpc.prediction.TrimValues`):
aircraft states (rad/s, ft/s, rad, rad, ft), surface positions and commands [deg],
``nz`` [g]. Commands passed in and positions reported out are absolute [deg].

Timing convention (the one of :class:`aircraft.plant.Plant`): at control step ``k`` (time
``t = 4 k`` frames of 0.01 s) the measurement of channel ``c`` is the sensor reading of
frame ``t - D_c`` (``D_c`` = its delay in frames); the command computed at ``t`` is held
over frames ``[t, t + 4)``. ``update(measurement, last_command_deg)`` receives the command
that was held over the *previous* period ``[t - 4, t)``; it keeps a frame-level history of
the commands so that any delay in whole frames is handled exactly.

Elevator-state observer (Section 3.1)
-------------------------------------
One Luenberger observer per surface on the nominal third-order model (eq. (2)) at the
controller period, in filter ("current") form::

    x⁻ = Φ x⁺_prev + Γ u                  (over the 4 frames before the measurement time)
    r  = δ_m - pos(x⁻)                    (the FD residual, see below)
    x⁺ = x⁻ + L r

``L`` by pole placement so that ``eig((I - L C) Φ) = exp(f · p_j · Ts)``, ``p_j`` the
continuous poles of the actuator model and ``f = observer_pole_factor`` (default 1.5): the
observer is faster than the actuator but not deadbeat (NOTES-diagnosis.md: slower poles
needed odd gains and made the loop bang-bang; a deadbeat gain makes the corrected
residual identically zero).

Saturation rule (Section 3.1): when the measured position is at a **known** travel limit
(``|δ_m - limit| <= saturation_tolerance_deg``; the limits are configuration, by default the
actuator model's travel), the velocity and acceleration estimates are set to 0 and the
position estimate to the measurement. It is never applied on "looks saturated"
heuristics (NOTES-diagnosis.md: that hid the residual of a jam).

FD residual (for Section 3.3)
-----------------------------
``residual_deg = r`` above: *measured position minus the one-step (one control period)
prediction of the nominal elevator model from the previous a-posteriori estimate and the
commands in force*, compared at the same instant (with a delayed position sensor the
observer runs ``D_δ`` frames in the past, so the delayed measurement is compared with the
model at the delayed time; NOTES-diagnosis.md). It is *not* the eq. (3) increment, which
washes out (NOTES-diagnosis.md). It is the only residual definition in this package.

Disturbance observer, eq. (3)
-----------------------------
``d = [d_nz, d_δ]`` with ``d(t+1) = d(t) + K_d e``, ``K_d = diag(disturbance_gain_nz,
disturbance_gain_delta x 4)`` (paper: 1). The errors ``e`` are measured minus the augmented
model's output *including* the current ``d`` (without ``d`` an integrator fed by a jam's
persistent error winds up; with it and ``K_d = 1`` the update is ``d = measured - model
output without d``):

- ``e_δ = δ_m - (pos(x⁺) + d_δ)`` at the measurement time: with ``K_d = 1`` the
  effective position ``pos + d_δ`` handed to the MPC equals the measured one.
- ``e_nz = nz_m - (C_nz x̄_AC + D_nz δ_eff + d_nz)`` at the nz measurement time, with the
  (delay-compensated) aircraft state: ``d_nz`` absorbs constant nz sensor and output-map
  errors, so the MPC tracks the *measured* nz without offset. (A sensor bias cannot be
  told from a true nz offset with these measurements: the true nz is then off by it.)

:meth:`StateEstimator.freeze_elevator_disturbance` holds ``d_δi`` constant and
:meth:`StateEstimator.reset_elevator_disturbance` sets it, for the supervisor when it pins
a surface's artificial reference (NOTES-diagnosis.md: a disturbance winding up against a
pinned bound made the QP infeasible).

Mismatch bound eps_nl (Section 3.2)
-----------------------------------
``eps_nl = || S (x̂_t - x_{t|t-1}) ||_2`` over the MPC's aircraft states ``x̄_AC``, where
``x_{t|t-1}`` is the one-period prediction from the previous estimate. By default
(``eps_model="full"``) it is made with the *full* linearized aircraft (all five states, so
the deliberate truncation of eq. (6) is not counted) driven by the estimated surface
positions over the period: eps_nl then measures what the paper's name says, the plant's
nonlinearity and mismatch against its linearization, and is near zero on the linear plant.
``eps_model="prediction"`` uses the MPC's own model (6) and the command held since.
``S = diag(1/scale)``, default scales 1 deg/s for q, 1 kt for V,
1 deg for alpha (theta 1 deg, h 10 ft if kept): one unit of eps_nl is a one-sample
prediction error of about the size a pilot would notice, so the three states weigh alike
and eps_nl is dimensionless. ``eps_nl_g = |C_nz (x̂_t - x_{t|t-1})|`` is the g-equivalent:
the error in the predicted nz that the state error causes (the output map the MPC
constrains), which is the natural unit for tightening nz bounds.

Delay compensation (Section 2.1)
--------------------------------
The physical states are propagated on a 0.01-s frame model so that any delay in frames
is exact. Elevators: the observer runs at ``t - D_δ``; its estimate is propagated to ``t``
with the commands already sent. Aircraft: with the (full, e.g. 5-state) aircraft model
``x(j+1) = Φ_aa x(j) + Φ_ae x_el(j) + Γ_a u(j) + Γ_ad d_δ``, each measured channel ``c``
gives one linear equation in the current state,
``e_cᵀ Φ_aa^{-D_c} x(t) = y_c + e_cᵀ Φ_aa^{-D_c} F_c`` (``F_c``: forced response over the
last ``D_c`` frames from the elevator-estimate and command histories); the square system
(one row per measured state, inverse precomputed) gives ``x(t)``. On a plant that *is* the
frame model the reconstruction is exact for any delays. The frame model follows
JSBSim's order by default (``frame_model="jsbsim_order"``: the aircraft integrates over a
frame with the surface positions of the start of the frame, as
:class:`aircraft.linear_plant.LinearPlant` does); ``"exact_zoh"`` uses the exact ZOH of the
cascade instead.

Implementation: every frame-by-frame recursion above is linear, so :meth:`StateEstimator.step`
evaluates them as two precomputed stacked maps (powers of the frame matrices): one for the
elevator estimate (observer frames, correction, forward frames), one for the aircraft
reconstruction, the nz model and the eps_nl prediction. Same equations; only the rounding of
the sums differs (relative 1e-13 on random sequences against the frame loops).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import block_diag, solve_discrete_are
from scipy.signal import place_poles

from aircraft.parameters import FRAME_DT_S, SURFACES, ActuatorParams, surface_index
from aircraft.signals import LONGITUDINAL_STATES, SENSOR_CHANNELS, Measurement
from ftmpc import _kernels
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.prediction import PredictionModel, TrimValues, as_trim_values, zoh

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint
    from ftmpc._kernels.estimation import EstimatorStep
    from trim.gust import MeasuredGust

N_SURFACES: Final[int] = len(SURFACES)
FPS_PER_KT: Final[float] = 6076.11549 / 3600.0
"""Feet per second in one knot."""

DEFAULT_EPS_SCALE: Final[dict[str, float]] = {
    "q": math.radians(1.0),  # 1 deg/s, in rad/s
    "V": FPS_PER_KT,  # 1 kt, in ft/s
    "alpha": math.radians(1.0),  # 1 deg, in rad
    "theta": math.radians(1.0),  # 1 deg, in rad
    "h": 10.0,  # 10 ft
}
"""Per-state unit of the eps_nl nondimensionalisation ``S = diag(1/scale)`` (docstring)."""

DEFAULT_GUST_RESIDUAL_STD: Final[dict[str, float]] = {
    "q": 3.0e-4,  # rad/s: campaign_200's q noise (2e-4) on two samples, sqrt(2) x
    "V": 0.05,  # ft/s
    "alpha": 5.0e-5,  # rad
    "theta": 5.0e-5,  # rad
    "h": 0.05,  # ft
}
"""Measurement noise of :class:`GustFilter` per state (EstimatorConfig.gust_residual_std)."""

FRAME_MODELS: Final[tuple[str, ...]] = ("jsbsim_order", "exact_zoh")
EPS_MODELS: Final[tuple[str, ...]] = ("full", "prediction")


_K = _kernels.load("estimation")
"""The compiled step (``ftmpc/_kernels/estimation.pyx``), or None: the Python step runs."""


class EstimatorInputError(FtmpcError, ValueError):
    """A measurement or command given to the estimator has the wrong shape."""


GUST_FEED_FORWARD_STAGES: Final[int] = 10
"""``EstimatorConfig.gust_nz_stages`` of the gust nz feed-forward option (``ftmpc run
--gust-feed-forward``, campaign ``[controller] gust_feed_forward = true``; issue 9)."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :class:`StateEstimator`.

    Attributes:
        delays_frames: sensor channel (``q, V, alpha, theta, h, nz, delta``) -> delay in
            0.01-s frames (int >= 0); missing channels have no delay. These are the
            delays the controller *knows* (they must equal the plant's to be exact).
        observer_pole_factor: observer poles = this factor x the actuator model's
            continuous poles, mapped by ``z = exp(s Ts)``; >= 1 (not slower than the
            actuator) and <= 10 (10 is close to deadbeat).
        disturbance_gain_nz: ``K_d`` of eq. (3) for ``d_nz``, in [0, 2) (paper: 1).
            Default 0.3 (the nz disturbance gain, issue 9): ``d_nz`` is a first-order
            low-pass of the nz output error, ``d ← 0.7 d + 0.3 e`` per period, time
            constant ``-Ts / ln 0.7`` = 0.11 s; a constant nz offset is absorbed as
            ``1 - 0.7^k`` (offset-free tracking is kept, tests/test_estimation.py), while
            each sample's nz sensor noise (0.002 g in campaign_200) and the fast part of
            the gust's nz reach the prediction at 0.3 per g instead of 1. The MPC holds
            ``d_nz`` constant over its horizon (eq. (6)): the gust's nz enters the
            prediction only through this filtered offset; the back-off
            (:mod:`ftmpc.control.mpc.backoff`) covers the rest. A gust state estimated
            here with its own dynamics: ``gust_state`` (issue 9, item 2).
        disturbance_gain_delta: ``K_d`` of eq. (3) for each ``d_δi``, in [0, 2) (paper: 1).
        saturation_tolerance_deg: the saturation rule fires when the measured position is
            within this distance of a travel limit [deg], >= 0.
        travel_limits_deg: surface -> (lower, upper) absolute travel [deg] for the
            saturation rule; ``None`` = the actuator model's ``min_deg, max_deg``.
        eps_scale: state -> unit of the eps_nl nondimensionalisation (rad/s, ft/s, rad,
            rad, ft); missing states take :data:`DEFAULT_EPS_SCALE`.
        frame_model: ``"jsbsim_order"`` (default) or ``"exact_zoh"`` (module docstring).
        eps_model: ``"full"`` (default): ``x_{t|t-1}`` is predicted with the full linear
            aircraft model driven by the estimated surface positions, so eps_nl measures
            the plant's departure from its linearization (the "nl" of eps_nl: zero on the
            linear plant up to actuator-estimate errors); ``"prediction"``: with the MPC's
            own truncated prediction model (6), which adds the cost of dropping theta and h.
        gust_state: run :class:`GustFilter` (issue 9, item 2): the first-order vertical gust
            ``[w_g, q_g]`` of JSBSim's Milspec model (:func:`trim.gust.measured_vertical_gust`)
            estimated from the one-period prediction error of the delay-compensated aircraft
            states; reported as :attr:`EstimatorOutput.gust_estimate` and in
            :attr:`EstimatorState.gust`. Off in this config's default (the controller's
            default turns it on with ``gust_nz_stages``, below): measured on JSBSim, knowing the gust
            (even exactly) removes at most a few per cent of the MPC's nz prediction error
            (``examples/gust_state.md``). Needs the full 5-state aircraft model.
        gust_nz_stages: with ``gust_state``, hand the MPC the gust's predicted nz (issue 9,
            item 2): the gust's share of the predicted nz (:func:`ftmpc.prediction.
            gust_nz_prediction`, ``Δnz_k = nz_gain[k-1] @ ĝ_t``) averaged over the first
            ``gust_nz_stages`` prediction stages is added to ``d_nz`` in
            :attr:`EstimatorOutput.x_init` (not to the estimator's own ``d``, which eq. (3)
            keeps estimating as before). The QP holds ``d_nz`` constant over its horizon, so
            this is the gust's nz feed-forward as one number per step; 0 (default): off.
            Measured on JSBSim (``examples/regulation_floor.md``): the reference LQG without
            its gust state regulates nz 4 % worse than with it, and this offset takes the
            MPC's regulation sigma from 1.065x to 1.012x the LQG's (10 seeds x 120 s) and
            the doublet's absolute tracking RMSE from 0.107 to 0.101 g (50 seeds, p = 3 %). 10
            (0.4 s): the gust's time constant is 1.3 s, and averaging the first 10 stages
            did better than 5 or the whole 20-stage horizon (1.024x, 1.017x). With the
            back-off observing the physical nz (:mod:`ftmpc.control.mpc.backoff`, "Gust
            feed-forward") its samples outside while active are 1.76x / 1.25x / 1.05x the
            designed 1 / 3 / 10 % on 50 seeds (without the feed-forward 1.79x / 1.15x /
            0.90x; ``examples/gust_nz_check_50*.md``). Off in ``EstimatorConfig()``; the
            controller's default since session 7 (:func:`ftmpc.controller.default_estimator`,
            ``gust_state=True, gust_nz_stages=10``) after the 500-case diagnosis validation
            with it on (``examples/gust_feed_forward_validation.md``, "Session 7"; the noisy
            JSBSim test's stall-load engagement restated as a designed case,
            ``docs/gust_floor.md`` section 4).
        gust_severity: Milspec severity index the filter is designed for (3 = light).
        gust_residual_std: state -> standard deviation of the non-gust part of the
            one-period prediction error (rad/s, ft/s, rad, rad, ft): sensor noise and
            plant-model mismatch, the filter's measurement noise; missing states take
            :data:`DEFAULT_GUST_RESIDUAL_STD`.
    """

    delays_frames: Mapping[str, int] = field(default_factory=dict)
    observer_pole_factor: float = 1.5
    disturbance_gain_nz: float = 0.3
    disturbance_gain_delta: float = 1.0
    saturation_tolerance_deg: float = 0.05
    travel_limits_deg: Mapping[str, tuple[float, float]] | None = None
    eps_scale: Mapping[str, float] = field(default_factory=dict)
    frame_model: str = "jsbsim_order"
    eps_model: str = "full"
    gust_state: bool = False
    gust_nz_stages: int = 0
    gust_severity: int = 3
    gust_residual_std: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.delays_frames) - set(SENSOR_CHANNELS))
        if unknown:
            raise ConfigError(
                f"EstimatorConfig.delays_frames: unknown channel(s) {unknown}; "
                f"expected among {SENSOR_CHANNELS}"
            )
        delays: dict[str, int] = {}
        for c in SENSOR_CHANNELS:
            d = self.delays_frames.get(c, 0)
            if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
                raise ConfigError(f"EstimatorConfig.delays_frames[{c!r}] must be an integer >= 0, got {d!r}")
            delays[c] = int(d)
        object.__setattr__(self, "delays_frames", delays)
        f = self.observer_pole_factor
        if not (math.isfinite(f) and 1.0 <= f <= 10.0):
            raise ConfigError(f"EstimatorConfig.observer_pole_factor must be within [1, 10], got {f!r}")
        for name in ("disturbance_gain_nz", "disturbance_gain_delta"):
            k = getattr(self, name)
            if not (math.isfinite(k) and 0.0 <= k < 2.0):
                raise ConfigError(f"EstimatorConfig.{name} must be within [0, 2), got {k!r}")
        tol = self.saturation_tolerance_deg
        if not (math.isfinite(tol) and tol >= 0):
            raise ConfigError(f"EstimatorConfig.saturation_tolerance_deg must be >= 0, got {tol!r}")
        if self.travel_limits_deg is not None:
            missing = sorted(set(SURFACES) - set(self.travel_limits_deg))
            extra = sorted(set(self.travel_limits_deg) - set(SURFACES))
            if missing or extra:
                raise ConfigError(
                    f"EstimatorConfig.travel_limits_deg must have exactly the surfaces "
                    f"{SURFACES}; missing {missing}, unknown {extra}"
                )
            limits: dict[str, tuple[float, float]] = {}
            for s, (lo, hi) in self.travel_limits_deg.items():
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise ConfigError(
                        f"EstimatorConfig.travel_limits_deg[{s!r}] must be finite with "
                        f"lower < upper, got ({lo!r}, {hi!r})"
                    )
                limits[s] = (float(lo), float(hi))
            object.__setattr__(self, "travel_limits_deg", limits)
        unknown = sorted(set(self.eps_scale) - set(LONGITUDINAL_STATES))
        if unknown:
            raise ConfigError(
                f"EstimatorConfig.eps_scale: unknown state(s) {unknown}; expected among {LONGITUDINAL_STATES}"
            )
        scales = {**DEFAULT_EPS_SCALE, **{k: float(v) for k, v in self.eps_scale.items()}}
        for k, v in scales.items():
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"EstimatorConfig.eps_scale[{k!r}] must be > 0, got {v!r}")
        object.__setattr__(self, "eps_scale", scales)
        if self.eps_model not in EPS_MODELS:
            raise ConfigError(
                f"EstimatorConfig.eps_model must be one of {EPS_MODELS}, got {self.eps_model!r}"
            )
        if self.frame_model not in FRAME_MODELS:
            raise ConfigError(
                f"EstimatorConfig.frame_model must be one of {FRAME_MODELS}, got {self.frame_model!r}"
            )
        if not isinstance(self.gust_state, bool):
            raise ConfigError(f"EstimatorConfig.gust_state must be a bool, got {self.gust_state!r}")
        k = self.gust_nz_stages
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k <= 100:
            raise ConfigError(f"EstimatorConfig.gust_nz_stages must be an integer in [0, 100], got {k!r}")
        if k and not self.gust_state:
            raise ConfigError("EstimatorConfig.gust_nz_stages > 0 needs gust_state=True")
        if self.gust_severity not in range(1, 8) or isinstance(self.gust_severity, bool):
            raise ConfigError(f"EstimatorConfig.gust_severity must be 1-7, got {self.gust_severity!r}")
        unknown = sorted(set(self.gust_residual_std) - set(LONGITUDINAL_STATES))
        if unknown:
            raise ConfigError(
                f"EstimatorConfig.gust_residual_std: unknown state(s) {unknown}; "
                f"expected among {LONGITUDINAL_STATES}"
            )
        stds = {**DEFAULT_GUST_RESIDUAL_STD, **{k: float(v) for k, v in self.gust_residual_std.items()}}
        for k, v in stds.items():
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"EstimatorConfig.gust_residual_std[{k!r}] must be > 0, got {v!r}")
        object.__setattr__(self, "gust_residual_std", stds)


@dataclass(frozen=True)
class ElevatorObserver:
    """Luenberger observer of one surface (Section 3.1), filter form, at period ``ts``.

    Attributes:
        surface: ``li``, ``ri``, ``lo`` or ``ro``.
        ts: period [s].
        Phi, Gamma: nominal eq. (2) over ``ts`` (state pos/vel/acc [deg, deg/s, deg/s^2]).
        L: gain (3,) [per deg of innovation].
        poles: discrete observer poles ``eig((I - L C) Phi)`` (3,).
        continuous_poles: the continuous equivalents ``log(z)/ts`` [1/s].
    """

    surface: str
    ts: float
    Phi: NDArray[np.float64]
    Gamma: NDArray[np.float64]
    L: NDArray[np.float64]
    poles: NDArray[np.complex128]
    continuous_poles: NDArray[np.complex128]

    @classmethod
    def design(cls, surface: str, params: ActuatorParams, ts: float, pole_factor: float) -> ElevatorObserver:
        """Place the observer poles at ``pole_factor`` x the actuator's continuous poles."""
        Phi, Gam = params.discrete(ts)
        A, _ = params.continuous()
        s_act = np.linalg.eigvals(A)
        z_des = np.exp(pole_factor * s_act * ts)
        C = np.array([[1.0, 0.0, 0.0]])
        # (I - L C) Phi = Phi - L (C Phi): place eig(Phiᵀ - (C Phi)ᵀ Lᵀ).
        res = place_poles(Phi.T, (C @ Phi).T, z_des)
        L = np.asarray(res.gain_matrix).T[:, 0]
        z = np.asarray(np.linalg.eigvals((np.eye(3) - np.outer(L, C)) @ Phi), dtype=complex)
        return cls(surface, float(ts), Phi, Gam[:, 0], L, z, np.log(z) / ts)

    def predict(self, x: NDArray[np.float64], u: float) -> NDArray[np.float64]:
        """One period of the nominal model with command ``u`` [deg] held."""
        return self.Phi @ x + self.Gamma * u

    def correct(self, x_prior: NDArray[np.float64], y: float) -> tuple[NDArray[np.float64], float]:
        """``(x⁺, r)``: corrected estimate and innovation ``r = y - pos(x_prior)`` [deg]."""
        r = float(y - x_prior[0])
        return x_prior + self.L * r, r


@dataclass(frozen=True, eq=False)
class EstimatorState:
    """Everything :class:`StateEstimator` remembers between steps (deviations from trim).

    Attributes:
        step: number of updates done.
        x_el_post: a-posteriori elevator estimate (12,) at the delayed time ``t - D_δ``.
        d: disturbance ``[d_nz [g], d_δ (4) [deg]]``.
        d_frozen: surfaces whose ``d_δ`` is held (4,) bool.
        el_hist: elevator estimates per frame, last row = frame ``t`` (rows, 12).
        u_hist: commands per frame, last row = frame ``t - 1`` (rows, 4).
        x_init_prev: previous MPC initial state (n,), for eps_nl; ``None`` before the first.
        x_ac_prev: previous full aircraft state estimate, for eps_nl (``eps_model="full"``).
        gust: the gust estimate ``[w_g (ft/s, down), q_g (rad/s)]`` at ``t``
            (:class:`GustFilter`; ``None`` without ``gust_state``).
    """

    step: int
    x_el_post: NDArray[np.float64]
    d: NDArray[np.float64]
    d_frozen: NDArray[np.bool_]
    el_hist: NDArray[np.float64]
    u_hist: NDArray[np.float64]
    x_init_prev: NDArray[np.float64] | None
    x_ac_prev: NDArray[np.float64] | None = None
    gust: NDArray[np.float64] | None = None


@dataclass(frozen=True, eq=False)
class EstimatorOutput:
    """What one :meth:`StateEstimator.update` produced.

    Attributes:
        t: measurement time [s].
        x_init: MPC initial state in the augmented coordinates of eq. (6) (deviations).
        residual_deg: FD residual per surface (module docstring) [deg].
        e_nz: eq. (3) nz error, measured minus predicted [g].
        e_delta_deg: eq. (3) elevator errors (4,) [deg].
        eps_nl: nondimensional one-step prediction mismatch of the aircraft states [-].
        eps_nl_g: its g-equivalent ``|C_nz Δx̄|`` [g].
        predicted_position_deg: one-step model prediction δ^p at the measurement time,
            absolute [deg] (so ``residual_deg = δ_m - predicted_position_deg``).
        effective_position_deg: ``pos + d_δ`` at ``t`` handed to the MPC, absolute [deg].
        disturbance: ``d`` after the update (5,).
        aircraft_state: delay-compensated aircraft state at ``t``, all states of the model
            (e.g. q, V, alpha, theta, h), deviations.
        saturation_reset: surfaces the Section 3.1 rule reset this step (4,) bool.
        gust_estimate: ``[w_g (ft/s), q_g (rad/s)]`` (``None`` without ``gust_state``).
        gust_nz_offset_g: the gust's nz share added to ``d_nz`` in ``x_init``
            (``EstimatorConfig.gust_nz_stages``; 0 when off) [g].
    """

    t: float
    x_init: NDArray[np.float64]
    residual_deg: NDArray[np.float64]
    e_nz: float
    e_delta_deg: NDArray[np.float64]
    eps_nl: float
    eps_nl_g: float
    predicted_position_deg: NDArray[np.float64]
    effective_position_deg: NDArray[np.float64]
    disturbance: NDArray[np.float64]
    aircraft_state: NDArray[np.float64]
    saturation_reset: NDArray[np.bool_]
    gust_estimate: NDArray[np.float64] | None = None
    gust_nz_offset_g: float = 0.0


class StateEstimator:
    """Elevator observers + disturbance observer + eps_nl + delay compensation.

    Args:
        model: the MPC's prediction model (its nominal actuators and aircraft model).
        trim: the operating point the deviations are taken from.
        config: :class:`EstimatorConfig`.
        initial_command_deg: command held before the first step, absolute (default trim).

    Inspectable: :attr:`state`, :attr:`observers` (per surface, with ``L`` and poles),
    :attr:`frames_per_step`, :attr:`delays_frames`.
    """

    def __init__(
        self,
        model: PredictionModel,
        trim: TrimValues | OperatingPoint,
        config: EstimatorConfig | None = None,
        initial_command_deg: ArrayLike | None = None,
    ) -> None:
        self.model = model
        self.trim = as_trim_values(trim)
        self.config = config or EstimatorConfig()
        cfg = self.config
        fps = model.ts / FRAME_DT_S
        if abs(fps - round(fps)) > 1e-9 or round(fps) < 1:
            raise ConfigError(
                f"StateEstimator: model.ts={model.ts} s is not a whole number of {FRAME_DT_S}-s frames"
            )
        self.frames_per_step = F = round(fps)
        self.delays_frames: dict[str, int] = dict(cfg.delays_frames)
        lay = model.layout
        self._lay = lay
        unmeasured = [s for s in model.full_states if s not in LONGITUDINAL_STATES]
        if unmeasured:
            raise ConfigError(
                f"StateEstimator: aircraft state(s) {unmeasured} have no sensor; the "
                f"measured states are {LONGITUDINAL_STATES}"
            )
        self._full_idx = [LONGITUDINAL_STATES.index(s) for s in model.full_states]
        nf = len(model.full_states)
        self._nf = nf

        # --- elevator observers (Section 3.1) -------------------------------------------
        self.observers: dict[str, ElevatorObserver] = {
            s: ElevatorObserver.design(s, model.actuators[s], model.ts, cfg.observer_pole_factor)
            for s in SURFACES
        }
        self._L = block_diag(*[self.observers[s].L[:, None] for s in SURFACES])  # (12, 4)
        pos_sel = np.zeros((N_SURFACES, 3 * N_SURFACES))
        for i in range(N_SURFACES):
            pos_sel[i, 3 * i] = 1.0
        limits = cfg.travel_limits_deg or {
            s: (model.actuators[s].min_deg, model.actuators[s].max_deg) for s in SURFACES
        }
        self._lower = np.array([limits[s][0] for s in SURFACES])
        self._upper = np.array([limits[s][1] for s in SURFACES])
        self._kd = np.array([cfg.disturbance_gain_nz] + [cfg.disturbance_gain_delta] * 4)

        # --- 0.01-s frame model of [x_ac (all states), x_el] ---------------------------
        dt = FRAME_DT_S
        Aee = block_diag(*[model.actuators[s].continuous()[0] for s in SURFACES])
        Bee = block_diag(*[model.actuators[s].continuous()[1] for s in SURFACES])
        Phi_ee, Gam_e = zoh(Aee, Bee, dt)
        Af, Bf = np.asarray(model.A_full), np.asarray(model.B_full)
        if cfg.frame_model == "jsbsim_order":
            Phi_aa, Gam_ap = zoh(Af, Bf, dt)
            Phi_ae = Gam_ap @ pos_sel
            Gam_a = np.zeros((nf, N_SURFACES))
            Gam_ad = Gam_ap
        else:
            ne = 3 * N_SURFACES
            Ac = np.zeros((nf + ne, nf + ne))
            Ac[:nf, :nf] = Af
            Ac[:nf, nf:] = Bf @ pos_sel
            Ac[nf:, nf:] = Aee
            Bc = np.zeros((nf + ne, 2 * N_SURFACES))
            Bc[nf:, :N_SURFACES] = Bee
            Bc[:nf, N_SURFACES:] = Bf
            Phi, Gam = zoh(Ac, Bc, dt)
            Phi_aa, Phi_ae = Phi[:nf, :nf], Phi[:nf, nf:]
            Gam_a, Gam_ad = Gam[:nf, :N_SURFACES], Gam[:nf, N_SURFACES:]
            Phi_ee, Gam_e = Phi[nf:, nf:], Gam[nf:, :N_SURFACES]
        self._Phi_ee, self._Gam_e = Phi_ee, Gam_e
        self._Phi_aa, self._Phi_ae, self._Gam_a, self._Gam_ad = Phi_aa, Phi_ae, Gam_a, Gam_ad

        # --- delay compensation of the aircraft states ----------------------------------
        dmax = max(self.delays_frames.values())
        self._hist_len = dmax + F + 1
        Phi_inv = np.linalg.inv(Phi_aa)

        def window_maps(
            w: NDArray[np.float64], D: int
        ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
            # Row maps of w · F over the last D frames (oldest first) and of d_δ.
            h_el = np.zeros((D, 3 * N_SURFACES))
            h_u = np.zeros((D, N_SURFACES))
            h_d = np.zeros(N_SURFACES)
            P = np.eye(nf)  # Φ_aa^(D-1-i), built from i = D-1 down
            for i in range(D - 1, -1, -1):
                wp = w @ P
                h_el[i] = wp @ Phi_ae
                h_u[i] = wp @ Gam_a
                h_d += wp @ Gam_ad
                P = P @ Phi_aa
            return h_el, h_u, h_d

        rows = []
        self._ac_maps = []
        for j, name in enumerate(model.full_states):
            D = self.delays_frames[name]
            w = np.linalg.matrix_power(Phi_inv, D)[j]
            rows.append(w)
            self._ac_maps.append((D, *window_maps(w, D)))
        self._M_inv = np.linalg.inv(np.array(rows))
        c_emb = np.zeros(nf)
        c_emb[list(model.kept)] = model.C_nz
        Dn = self.delays_frames["nz"]
        a = c_emb @ np.linalg.matrix_power(Phi_inv, Dn)
        self._nz_map = (Dn, a, *window_maps(a, Dn))

        # --- eps_nl --------------------------------------------------------------------
        self._S = np.array([1.0 / cfg.eps_scale[s] for s in model.aircraft_states])
        self._A_ts = np.asarray(model.A)
        self._B_ts = np.asarray(model.B)
        self._precompute_step_maps()
        self.gust_filter: GustFilter | None = None
        if cfg.gust_state:
            if tuple(model.full_states) != LONGITUDINAL_STATES:
                raise ConfigError(
                    f"EstimatorConfig.gust_state needs the full aircraft model {LONGITUDINAL_STATES}, "
                    f"got {model.full_states}"
                )
            self.gust_filter = GustFilter.design(
                Af, c_emb, self.trim, model.ts, cfg.gust_residual_std, cfg.gust_severity
            )
        self._gust_nz_row: NDArray[np.float64] | None = None
        if self.gust_filter is not None and cfg.gust_nz_stages > 0:
            from ftmpc.prediction import gust_nz_prediction

            gain = gust_nz_prediction(model, self.gust_filter.gust, cfg.gust_nz_stages).nz_gain
            self._gust_nz_row = np.asarray(gain, dtype=float).mean(axis=0)

        u0 = np.zeros(N_SURFACES) if initial_command_deg is None else self._command_dev(initial_command_deg)
        self._initial_u = u0
        self._ac_offset: NDArray[np.float64] | None = None
        self._state = self.initial_state()
        self._kstep = self._make_kernel()

    def set_aircraft_drift(self, drift_per_frame: ArrayLike | None) -> None:
        """A known constant input of the aircraft frame model, ``x(j+1) = ... + c`` [state
        units per 0.01-s frame, ``model.full_states`` order]; None or zeros: none (default).

        For a prediction model linearized at a point other than the one flown, e.g. the
        scheduled models of :mod:`ftmpc.control.model_schedule`: the throttle in force differs
        from that point's trim throttle, ``c = B_throttle (throttle - throttle_trim) dt``.
        It enters the delay compensation (the forced response over each channel's delay),
        the nz model and the eps_nl prediction as constant offsets of the aircraft map.
        """
        if drift_per_frame is None:
            self._ac_offset = None
            self._kstep = self._make_kernel()
            return
        c = np.asarray(drift_per_frame, dtype=float)
        nf, F = self._nf, self.frames_per_step
        if c.shape != (nf,) or not np.all(np.isfinite(c)):
            raise EstimatorInputError(f"drift_per_frame must be {nf} finite numbers, got {c!r}")
        if not c.any():
            self._ac_offset = None
            self._kstep = self._make_kernel()
            return
        Phi = self._Phi_aa

        def forced(n: int) -> NDArray[np.float64]:  # sum_{i<n} Phi^i c: n frames of drift
            acc, v = np.zeros(nf), c.copy()
            for _ in range(n):
                acc += v
                v = Phi @ v
            return acc

        Phi_inv = np.linalg.inv(Phi)
        b = np.array(
            [np.linalg.matrix_power(Phi_inv, D)[j] @ forced(D) for j, (D, *_) in enumerate(self._ac_maps)]
        )
        x_off = self._M_inv @ b
        Dn, a = self._nz_map[0], self._nz_map[1]
        nz_off = float(a @ x_off - a @ forced(Dn))
        self._ac_offset = np.concatenate((x_off, [nz_off], forced(F)))
        self._kstep = self._make_kernel()

    def _make_kernel(self) -> EstimatorStep | None:
        """The compiled step on this estimator's constants (``ftmpc/_kernels/estimation.pyx``,
        issue 10), or None (kernel not built, ``FTMPC_KERNELS=python``, or
        ``eps_model="prediction"``, which only the Python step implements). Rebuilt when a
        constant it holds changes (:meth:`set_aircraft_drift`)."""
        if _K is None or self.config.eps_model != "full":
            return None
        gf = self.gust_filter
        return _K.EstimatorStep(
            self.frames_per_step,
            self._hist_len,
            self.delays_frames["delta"],
            self._ac_u.stop - self._ac_u.start,
            self._nf,
            self._kept_idx.tolist(),
            self._trim_delta_l,
            self._trim_long_l,
            self.trim.nz_g,
            self._kd_l,
            self._tol_sat,
            self._lower_l,
            self._upper_l,
            self._el_map,
            self._ac_map,
            self._ac_offset,
            self._fw_psi,
            self._fw_theta,
            self._S,
            self._C_nz,
            None if gf is None else (gf.Phi_gg, gf.K, gf.Phi_xg),
            self._gust_nz_row,
            self._lay.d_nz,
            EstimatorState,
            EstimatorOutput,
        )

    def _precompute_step_maps(self) -> None:
        """The per-step frame loops of :meth:`step` as two stacked linear maps.

        Same equations as frame-by-frame loops (only the rounding of the sums differs):

        - elevator estimate: the observer frames ``t_δ - F .. t_δ`` (prior), the correction
          ``x⁺ = (I - L C) x⁻ + L y`` and the forward frames ``t_δ .. t`` are linear in
          ``[x⁺_prev; commands over [t_δ - F, t); y_δ]``: one map (``Φ`` powers and the
          convolution with ``Γ``). When the saturation rule overrides ``x⁺``, the forward
          frames are recomputed from it (``_fw_psi``, ``_fw_theta``);
        - aircraft state at ``t`` from the delayed channels, the nz model and the eps_nl
          prediction ``x_{t|t-1}`` over the last period are linear in
          ``[y_dev; el_hist rows; u_hist rows; d_δ; x_ac,prev]``: a second map.
        """
        F = self.frames_per_step
        ne, nu, nf = 3 * N_SURFACES, N_SURFACES, self._nf
        H = self._hist_len  # u_hist has H rows (last: frame t-1), el_hist H+1 (last: t)
        Dd = self.delays_frames["delta"]
        Phi, Gam = self._Phi_ee, self._Gam_e

        def frame_maps(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            # X (n*ne) = Ψ x0 + Θ [u_0; ...; u_{n-1}] with x_{i+1} = Φ x_i + Γ u_i.
            powers = [np.eye(ne)]
            for _ in range(n):
                powers.append(Phi @ powers[-1])
            psi = np.zeros((n * ne, ne))
            theta = np.zeros((n * ne, n * nu))
            for i in range(n):
                psi[i * ne : (i + 1) * ne] = powers[i + 1]
                for j in range(i + 1):
                    theta[i * ne : (i + 1) * ne, j * nu : (j + 1) * nu] = powers[i - j] @ Gam
            return psi, theta

        obs_psi, obs_theta = frame_maps(F)
        self._fw_psi, self._fw_theta = frame_maps(Dd)
        # Elevator map on [x⁺_prev (ne); u_hist rows [H-Dd-F, H) ((Dd+F) nu); y_δ (nu)] ->
        # [observer frames 1..F-1 ((F-1) ne); x⁺ (ne); forward frames (Dd ne); prior x⁻
        # (ne)]: the first F+Dd blocks are the el_hist rows [H+1-Dd-F, H+1) in order (the
        # a-posteriori estimate replaces the prior in its row).
        C = np.zeros((nu, ne))
        C[np.arange(nu), 3 * np.arange(nu)] = 1.0
        n_in = ne + (Dd + F) * nu + nu
        obs = np.zeros((F * ne, n_in))
        obs[:, :ne] = obs_psi
        obs[:, ne : ne + F * nu] = obs_theta
        prior = obs[(F - 1) * ne :]
        post = (np.eye(ne) - self._L @ C) @ prior
        post[:, ne + (Dd + F) * nu :] = self._L
        fw = np.zeros((Dd * ne, n_in))
        if Dd:
            fw[:] = self._fw_psi @ post
            fw[:, ne + F * nu : ne + (F + Dd) * nu] += self._fw_theta
        self._el_map = np.vstack([obs[: (F - 1) * ne], post, fw, prior])
        self._el_u = slice(H - (Dd + F), H)  # u_hist rows: observer, then forward frames
        self._fw_u = slice(H - Dd, H)
        self._el_rows = slice(H + 1 - (Dd + F), H + 1)  # el_hist rows written each step

        # Aircraft, nz model and eps_nl on v = [y_dev (5), el_hist rows [H-W, H] (W+1),
        # u_hist rows [H-W, H) (W), d_δ (4), x_ac,prev (nf)], W = max(largest delay, F)
        # -> [x_ac (nf); nz_model; x_{t|t-1} (nf)].
        Dm = max(self.delays_frames.values())
        W = max(Dm, F)
        n_y = len(LONGITUDINAL_STATES)
        o_el = n_y
        o_u = o_el + (W + 1) * ne
        o_d = o_u + W * nu
        o_x = o_d + nu
        n_v = o_x + nf

        def el_cols(rows_back: int, count: int) -> slice:
            # columns of el_hist rows [H - rows_back, H - rows_back + count) in v
            start = o_el + (W - rows_back) * ne
            return slice(start, start + count * ne)

        def u_cols(rows_back: int, count: int) -> slice:
            start = o_u + (W - rows_back) * nu
            return slice(start, start + count * nu)

        B = np.zeros((nf, n_v))
        for j, (D, h_el, h_u, h_d) in enumerate(self._ac_maps):
            B[j, self._full_idx[j]] = 1.0
            if D:  # el_hist rows [H-D, H), u_hist rows [H-D, H)
                B[j, el_cols(D, D)] = h_el.ravel()
                B[j, u_cols(D, D)] = h_u.ravel()
                B[j, o_d:o_x] = h_d
        K_ac = self._M_inv @ B
        Dn, a, h_el_n, h_u_n, h_d_n = self._nz_map
        k_nz = np.zeros(n_v)
        if Dn:
            k_nz[el_cols(Dn, Dn)] = -h_el_n.ravel()
            k_nz[u_cols(Dn, Dn)] = -h_u_n.ravel()
            k_nz[o_d:o_x] = -h_d_n
        row_n = el_cols(Dn, 1).start  # el_hist row H-Dn = -(Dn+1): positions at 0::3
        k_nz[row_n : row_n + ne : 3] += self.model.D_nz
        k_nz[o_d:o_x] += self.model.D_nz
        # eps_nl ("full"): frames t-F .. t-1 from x_ac,prev with el_hist rows [H-F, H),
        # u_hist rows [H-F, H) and d_δ.
        E = np.zeros((nf, n_v))
        P = np.eye(nf)  # Φ_aa^(F-1-i), from i = F-1 down
        for i in range(F - 1, -1, -1):
            E[:, el_cols(F - i, 1)] = P @ self._Phi_ae
            E[:, u_cols(F - i, 1)] = P @ self._Gam_a
            E[:, o_d:o_x] += P @ self._Gam_ad
            P = P @ self._Phi_aa
        E[:, o_x:] = P  # Φ_aa^F
        self._ac_map = np.vstack([K_ac, a @ K_ac + k_nz, E])
        # step() uses .dot on both maps for `@`: the same BLAS routine only on C-contiguous
        # float64 (np.vstack's result; tests/test_estimation.py pins the bits)
        assert self._el_map.flags.c_contiguous and self._ac_map.flags.c_contiguous
        self._ac_el = slice(H - W, H + 1)
        self._ac_u = slice(H - W, H)
        self._kept_idx = np.array(self.model.kept, dtype=np.intp)
        self._trim_long = self.trim.longitudinal()
        self._tol_sat = self.config.saturation_tolerance_deg
        self._lower_l = self._lower.tolist()
        self._upper_l = self._upper.tolist()
        self._zeros_ac = np.zeros(nf)
        self._C_nz = np.asarray(self.model.C_nz, dtype=float)
        # Python-float forms of the constants the per-step arithmetic reads (issue 10:
        # elementwise work on 4- and 5-vectors is done on Python floats, which round as
        # float64 NumPy does, operation for operation).
        self._trim_delta_l: list[float] = np.asarray(self.trim.delta_deg, dtype=float).tolist()
        self._trim_long_l: list[float] = np.asarray(self._trim_long, dtype=float).tolist()
        self._kd_l: list[float] = self._kd.tolist()
        kept_l = self._kept_idx.tolist()
        # x[kept] as a slice when the kept states are contiguous (a view, the same numbers)
        self._kept_sel: slice | NDArray[np.intp] = (
            slice(kept_l[0], kept_l[-1] + 1)
            if kept_l and kept_l == list(range(kept_l[0], kept_l[-1] + 1))
            else self._kept_idx
        )
        self._n_el_rows = n_el = self._el_rows.stop - self._el_rows.start  # F + D_δ
        self._post = slice((F - 1) * ne, F * ne)
        self._prior = slice(n_el * ne, None, 3)
        # el_hist rows kept from the previous step (the rest is this step's frames)
        self._el_keep = slice(F, H + 1 - n_el + F)

    # --- state ---------------------------------------------------------------------------
    def initial_state(self) -> EstimatorState:
        """At rest at trim, the initial command held before ``t = 0``."""
        return EstimatorState(
            step=0,
            x_el_post=np.zeros(3 * N_SURFACES),
            d=np.zeros(1 + N_SURFACES),
            d_frozen=np.zeros(N_SURFACES, dtype=bool),
            el_hist=np.zeros((self._hist_len + 1, 3 * N_SURFACES)),
            u_hist=np.tile(self._initial_u, (self._hist_len, 1)),
            x_init_prev=None,
            gust=None if self.gust_filter is None else np.zeros(2),
        )

    @property
    def state(self) -> EstimatorState:
        """The current state (read-only view; use :meth:`reset` to replace it)."""
        return self._state

    def reset(self, state: EstimatorState | None = None) -> None:
        """Replace the state (default: :meth:`initial_state`)."""
        self._state = state if state is not None else self.initial_state()

    def freeze_elevator_disturbance(self, surface: str, frozen: bool = True) -> None:
        """Hold (or release) ``d_δ`` of ``surface``: eq. (3) stops updating it."""
        i = _surface(surface)
        mask = self._state.d_frozen.copy()
        mask[i] = bool(frozen)
        self._state = replace(self._state, d_frozen=mask)

    def set_frozen_disturbances(self, mask: ArrayLike) -> None:
        """Hold ``d_δ`` of the surfaces where ``mask`` (4,) is true, release the others."""
        m = np.asarray(mask, dtype=bool)
        if m.shape != (N_SURFACES,):
            raise EstimatorInputError(f"mask must have shape (4,) ({SURFACES}), got {m.shape}")
        if m.tolist() == self._state.d_frozen.tolist():
            return  # (the controller calls this every step; the state needs no copy then)
        self._state = replace(self._state, d_frozen=m.copy())

    def reset_elevator_disturbance(self, surface: str, value_deg: float = 0.0) -> None:
        """Set ``d_δ`` of ``surface`` to ``value_deg`` [deg] (default 0)."""
        i = _surface(surface)
        if not math.isfinite(value_deg):
            raise EstimatorInputError(f"value_deg must be finite, got {value_deg!r}")
        d = self._state.d.copy()
        d[1 + i] = value_deg
        self._state = replace(self._state, d=d)

    # --- the step ----------------------------------------------------------------------
    def update(self, measurement: Measurement, last_command_deg: ArrayLike) -> EstimatorOutput:
        """:meth:`step` on the held state, keeping the new state."""
        k = getattr(self, "_kstep", None)  # (an estimator pickled before the kernel had none)
        if k is not None:  # (the compiled step directly: one Python call less per step)
            res = k.step(self._state, measurement, last_command_deg)
            if res is not None:
                self._state = res[0]
                return res[1]
        self._state, out = self.step(self._state, measurement, last_command_deg)
        return out

    def step(
        self, state: EstimatorState, measurement: Measurement, last_command_deg: ArrayLike
    ) -> tuple[EstimatorState, EstimatorOutput]:
        """One controller period: ``(state, measurement at t, command held over
        [t - Ts, t)) -> (next state, output)``. Pure: ``state`` is not modified.

        The equations of the module docstring (Section 3.1 observer and saturation rule,
        eq. (3), Section 3.2 eps_nl, Section 2.1 delay compensation), through the two
        stacked maps of :meth:`_precompute_step_maps`. The elementwise work on the 4- and
        5-vectors (deviations from trim, the residual, the eq. (3) errors and updates, the
        outputs in absolute degrees) is done on Python floats, the same IEEE operations in
        the same order as the NumPy expressions they replace; every matrix product and dot
        product reaches the same BLAS routine on the same arrays (``.dot`` for ``@`` on the
        C-contiguous maps and on 1-D vectors). The result is bit for bit the one
        of the plain formulation (``tests/_estimation_reference.py``, pinned by
        ``tests/test_estimation.py``; issue 10). With the compiled kernel built
        (``ftmpc/_kernels/estimation.pyx``) the same operations run in C, giving the same
        bits (``tests/test_est_kernel.py``); inputs it does not handle fall through to the
        Python code below."""
        kstep = getattr(self, "_kstep", None)  # (an estimator pickled before the kernel had none)
        if kstep is not None:
            res = kstep.step(state, measurement, last_command_deg)
            if res is not None:
                return res
        F = self.frames_per_step
        ne = 3 * N_SURFACES
        trim = self.trim
        tr = self._trim_delta_l
        ul = self._command_array(last_command_deg).tolist()
        u_dev = [ul[0] - tr[0], ul[1] - tr[1], ul[2] - tr[2], ul[3] - tr[3]]  # deg, from trim
        delta_m = np.asarray(measurement.delta, dtype=float)
        if delta_m.shape != (N_SURFACES,):
            raise EstimatorInputError(
                f"measurement.delta must have shape (4,) ({SURFACES}), got {delta_m.shape}"
            )
        dml = delta_m.tolist()
        y_delta = [dml[0] - tr[0], dml[1] - tr[1], dml[2] - tr[2], dml[3] - tr[3]]

        old_u = state.u_hist
        u_hist = np.empty(old_u.shape)
        u_hist[:-F] = old_u[F:]
        u_hist[-F:] = u_dev

        # --- elevators (Section 3.1): observer frames t_δ - F .. t_δ (t_δ = t - D_δ),
        # correction at t_δ, forward frames to t with the commands already sent ----------
        frames = self._el_map.dot(np.concatenate((state.x_el_post, u_hist[self._el_u].ravel(), y_delta)))
        n_rows = self._n_el_rows  # F + D_δ
        x_post = frames[self._post]
        prior_l = frames[self._prior].tolist()  # x⁻ positions, the one-step prediction
        residual = [
            y_delta[0] - prior_l[0],
            y_delta[1] - prior_l[1],
            y_delta[2] - prior_l[2],
            y_delta[3] - prior_l[3],
        ]
        tol, lo, hi = self._tol_sat, self._lower_l, self._upper_l
        at = [
            abs(dml[0] - lo[0]) <= tol or abs(dml[0] - hi[0]) <= tol,
            abs(dml[1] - lo[1]) <= tol or abs(dml[1] - hi[1]) <= tol,
            abs(dml[2] - lo[2]) <= tol or abs(dml[2] - hi[2]) <= tol,
            abs(dml[3] - lo[3]) <= tol or abs(dml[3] - hi[3]) <= tol,
        ]
        if True in at:  # saturation rule, then the forward frames from the reset estimate
            at_limit = np.array(at, dtype=bool)
            x_post = x_post.copy()
            for js in np.flatnonzero(at_limit).tolist():
                x_post[3 * js : 3 * js + 3] = (y_delta[js], 0.0, 0.0)
            frames[self._post] = x_post
            if self._fw_psi.size:
                frames[F * ne : n_rows * ne] = (
                    self._fw_psi @ x_post + self._fw_theta @ u_hist[self._fw_u].ravel()
                )
        else:
            at_limit = np.zeros(N_SURFACES, dtype=bool)
        # el_hist: the previous rows shifted by F, then this step's n_rows frames
        el_hist = np.concatenate((state.el_hist[self._el_keep], frames[: n_rows * ne].reshape(n_rows, ne)))
        d = state.d.tolist()  # [d_nz, d_δ (4)]
        xp = x_post.tolist()
        e_delta = [
            y_delta[0] - (xp[0] + d[1]),
            y_delta[1] - (xp[3] + d[2]),
            y_delta[2] - (xp[6] + d[3]),
            y_delta[3] - (xp[9] + d[4]),
        ]
        kd = self._kd_l
        frozen = state.d_frozen.tolist()
        for i in range(N_SURFACES):  # eq. (3): d_δ ← d_δ + K_d e_δ, unless held
            if not frozen[i]:
                d[1 + i] += kd[1 + i] * e_delta[i]
        x_el = el_hist[-1]
        d_delta = d[1:]

        # --- aircraft states at t from the delayed channels, nz model, eps_nl prediction -
        tl = self._trim_long_l
        m = measurement
        y_dev = [
            float(m.q) - tl[0],
            float(m.V) - tl[1],
            float(m.alpha) - tl[2],
            float(m.theta) - tl[3],
            float(m.h) - tl[4],
        ]
        x_init_prev, x_ac_prev = state.x_init_prev, state.x_ac_prev
        if x_ac_prev is None:  # first step: no prediction to compare with (eps_nl = 0)
            x_ac_prev = self._zeros_ac
        v_ac = (y_dev, el_hist[self._ac_el].ravel(), u_hist[self._ac_u].ravel(), d_delta, x_ac_prev)
        out = self._ac_map.dot(np.concatenate(v_ac))
        if self._ac_offset is not None:  # known constant input (set_aircraft_drift)
            out = out + self._ac_offset
        nf = self._nf
        x_ac = out[:nf]
        nz_model = float(out[nf])

        # --- nz disturbance, eq. (3) -------------------------------------------------------
        e_nz = float(measurement.nz - trim.nz_g) - (nz_model + d[0])
        d[0] += kd[0] * e_nz

        # --- MPC initial state and eps_nl -----------------------------------------------
        kept = self._kept_sel
        x_init = np.concatenate((x_ac[kept], x_el, d))
        # one-period prediction error of the full aircraft state (eps_nl, the gust filter)
        pred_err = None if state.x_ac_prev is None else x_ac - out[nf + 1 :]
        if x_init_prev is None or pred_err is None:
            eps, eps_g = 0.0, 0.0
        else:
            if self.config.eps_model == "full":
                diff = pred_err[kept]
            else:
                x_pred = self._A_ts @ x_init_prev + self._B_ts @ np.array(u_dev)
                lay = self._lay
                diff = x_init[lay.aircraft] - x_pred[lay.aircraft]
            sd = self._S * diff
            eps = math.sqrt(float(sd.dot(sd)))
            eps_g = abs(float(self._C_nz.dot(diff)))

        gust = state.gust
        if self.gust_filter is not None and gust is not None:
            gust = gust.copy() if pred_err is None else self.gust_filter.update(gust, pred_err)

        x_init_mpc, gust_nz = x_init.copy(), 0.0
        if self._gust_nz_row is not None and gust is not None:
            gust_nz = float(self._gust_nz_row.dot(gust))
            x_init_mpc[self._lay.d_nz] += gust_nz

        xe = x_el[0::3].tolist()  # positions at t
        # (the frozen dataclasses filled through __dict__: what their __init__ would store)
        d_arr = np.array(d)
        new_state = object.__new__(EstimatorState)
        new_state.__dict__.update(
            step=state.step + 1,
            x_el_post=x_post,
            d=d_arr,
            d_frozen=state.d_frozen.copy(),
            el_hist=el_hist,
            u_hist=u_hist,
            x_init_prev=x_init,
            x_ac_prev=x_ac,
            gust=gust,
        )
        out_ = object.__new__(EstimatorOutput)
        out_.__dict__.update(
            t=float(measurement.t),
            x_init=x_init_mpc,
            residual_deg=np.array(residual),
            e_nz=e_nz,
            e_delta_deg=np.array(e_delta),
            eps_nl=eps,
            eps_nl_g=eps_g,
            predicted_position_deg=np.array(
                [prior_l[0] + tr[0], prior_l[1] + tr[1], prior_l[2] + tr[2], prior_l[3] + tr[3]]
            ),
            effective_position_deg=np.array(
                [
                    xe[0] + d_delta[0] + tr[0],
                    xe[1] + d_delta[1] + tr[1],
                    xe[2] + d_delta[2] + tr[2],
                    xe[3] + d_delta[3] + tr[3],
                ]
            ),
            disturbance=d_arr.copy(),
            aircraft_state=x_ac,
            saturation_reset=at_limit,
            gust_estimate=None if gust is None else gust.copy(),
            gust_nz_offset_g=gust_nz,
        )
        return new_state, out_

    def _command_array(self, command_deg: ArrayLike) -> NDArray[np.float64]:
        u = np.asarray(command_deg, dtype=float)
        if u.shape != (N_SURFACES,):
            raise EstimatorInputError(f"command must have shape (4,) ({SURFACES}) [deg], got {u.shape}")
        return u

    def _command_dev(self, command_deg: ArrayLike) -> NDArray[np.float64]:
        return self._command_array(command_deg) - self.trim.delta_deg


@dataclass(frozen=True, eq=False)
class GustFilter:
    """Steady-state Kalman filter of the vertical gust (issue 9, item 2).

    Model (:class:`trim.gust.MeasuredGust`, the coordinates the sensors give: q inertial,
    V and alpha air-relative): ``z = [x (5); g (2)]``, ``g = [w_g, q_g]``,
    ``dz/dt = [[A, E_m], [0, F]] z + B delta + [M G; G] xi``, sampled exactly at ``Ts``
    (Van Loan, :func:`trim.gust.discrete_noise_covariance`): ``Φ``, ``Q``. The estimator
    already forms the one-period prediction error of the delay-compensated aircraft state
    against the gust-free model, ``r_t = x̂_t - x_{t|t-1}`` (the eps_nl vector before
    scaling); with the gust it is ``r_t = Φ_xg g_{t-1} + w_x + v`` (``w_x`` the aircraft
    part of the period's noise, ``v`` sensor noise and mismatch, ``R``), while
    ``g_t = Φ_gg g_{t-1} + w_g`` with ``cov([w_x; w_g]) = Q``. The update is the
    conditional mean of ``g_t`` given ``r_t``::

        ĝ_t = Φ_gg ĝ_{t-1} + K (r_t - Φ_xg ĝ_{t-1}),
        K = (Φ_gg P Φ_xgᵀ + Q_gx)(Φ_xg P Φ_xgᵀ + Q_xx + R)⁻¹

    with ``P`` the stationary posterior covariance of ``g`` (the Riccati recursion iterated
    to convergence at design). ``P`` is the gust's estimation uncertainty; the prediction
    propagates it (:func:`ftmpc.prediction.gust_nz_prediction`). The measured nz is not
    used: in these coordinates the gust's lift is already in the measured alpha
    (``H_m = [0, -C_q]``, :class:`trim.gust.MeasuredGust`), and nz carries its sensor noise.

    Attributes:
        gust: the gust model used.
        Phi_xg (5, 2), Phi_gg (2, 2): blocks of ``Φ``.
        K (2, 5): the gain; P (2, 2): posterior covariance [(ft/s)², ..].
        R (5,): measurement-noise variances.
    """

    gust: MeasuredGust
    Phi_xg: NDArray[np.float64]
    Phi_gg: NDArray[np.float64]
    K: NDArray[np.float64]
    P: NDArray[np.float64]
    R: NDArray[np.float64]

    @classmethod
    def design(
        cls,
        A_full: NDArray[np.float64],
        c_nz_full: NDArray[np.float64],
        trim: TrimValues,
        ts: float,
        residual_std: Mapping[str, float],
        severity: int = 3,
    ) -> GustFilter:
        """The filter for the continuous aircraft ``A_full`` over ``[q, V, alpha, theta,
        h]`` at ``trim`` and period ``ts`` [s]."""
        from trim.gust import discrete_noise_covariance, measured_vertical_gust

        g = measured_vertical_gust(
            A_full,
            c_nz_full,
            vt_fps=trim.V,
            h_ft=trim.h,
            gamma_rad=trim.theta - trim.alpha,
            severity=severity,
        )
        Az = np.zeros((7, 7))
        Az[:5, :5] = A_full
        Az[:5, 5:] = g.E
        Az[5:, 5:] = g.F
        Phi, Q = discrete_noise_covariance(Az, np.vstack([g.M @ g.G, g.G]), ts)
        Phi_xg, Phi_gg = Phi[:5, 5:], Phi[5:, 5:]
        Qxx, Qgx, Qgg = Q[:5, :5], Q[5:, :5], Q[5:, 5:]
        R = np.array([residual_std[s] ** 2 for s in LONGITUDINAL_STATES])
        # steady-state predictor Riccati equation with the process/measurement noise
        # cross-covariance Qgx (scipy raises if it has no stabilizing solution)
        P: NDArray[np.float64] = np.asarray(
            solve_discrete_are(Phi_gg.T, Phi_xg.T, Qgg, Qxx + np.diag(R), s=Qgx), dtype=float
        )
        S = Phi_xg @ P @ Phi_xg.T + Qxx + np.diag(R)
        Sgy = Phi_gg @ P @ Phi_xg.T + Qgx
        K: NDArray[np.float64] = np.asarray(np.linalg.solve(S, Sgy.T).T, dtype=float)
        return cls(g, Phi_xg, Phi_gg, K, P, R)

    def update(self, g_prev: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ĝ_t`` from ``ĝ_{t-1}`` and the prediction error ``r_t`` (5,) (class docstring)."""
        return np.asarray(self.Phi_gg @ g_prev + self.K @ (r - self.Phi_xg @ g_prev))


def measurement_longitudinal(m: Measurement) -> NDArray[np.float64]:
    """``[q, V, alpha, theta, h]`` of a measurement (rad/s, ft/s, rad, rad, ft)."""
    return np.array([m.q, m.V, m.alpha, m.theta, m.h], dtype=float)


def _surface(surface: str) -> int:
    try:
        return surface_index(surface)
    except ValueError as exc:
        raise EstimatorInputError(str(exc)) from None


__all__ = [
    "DEFAULT_EPS_SCALE",
    "DEFAULT_GUST_RESIDUAL_STD",
    "ElevatorObserver",
    "EstimatorConfig",
    "EstimatorInputError",
    "EstimatorOutput",
    "EstimatorState",
    "GustFilter",
    "StateEstimator",
    "measurement_longitudinal",
]
