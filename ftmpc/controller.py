"""The fault-tolerant controller of Fig. 2: estimators, FD, supervisor and MPC in one step.

Order within one controller period (Ts = 0.04 s), measurement available at ``t``:

1. :class:`ftmpc.estimation.StateEstimator` (Sections 3.1, 3.2, 2.1): delay-compensated
   state, disturbance update (3), FD residual ``e_δ``, ``eps_nl``;
2. :class:`ftmpc.fault_detection.FaultDetector` (3.3): ``J_i`` (4), flags (5) and the
   redundancy check, with the surfaces under supervision excluded as comparators;
3. :class:`ftmpc.supervisor.Supervisor` (4, Fig. 3): mode transitions and the
   artificial-reference bounds ``g_θ``; FD windows cleared where it says so;
4. :class:`ftmpc.control.mpc.TrackingMPC` (3.4): bounds updated (vectors only), QP solved,
   first move returned (or the documented fallback, recorded as an event).

The controller never sees the plant: measurements in, commands and telemetry out.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import math
import pickle
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from aircraft.parameters import CONTROL_PERIOD_S, FRAME_DT_S, MODEL_ACTUATORS, SURFACES, ActuatorParams
from aircraft.signals import LONGITUDINAL_STATES, Measurement
from ftmpc import _kernels
from ftmpc._blas import one_blas_thread
from ftmpc.baselines import BASELINES
from ftmpc.control.model_schedule import (
    CasScheduler,
    ModelSchedule,
    ModelScheduleConfig,
    cas_from_tas_kt,
    map_estimator_state,
)
from ftmpc.control.mpc import MPCConfig, MPCStep, QPCache, TrackingMPC
from ftmpc.errors import ConfigError
from ftmpc.estimation import GUST_FEED_FORWARD_STAGES, ElevatorObserver, EstimatorConfig, StateEstimator
from ftmpc.fault_detection import (
    MEAN_CHECK,
    REDUNDANCY_CHECK,
    REDUNDANCY_POLICIES,
    FaultDetectionConfig,
    FaultDetector,
    noise_level_floor_deg,
    residual_autocorrelation,
    residual_noise_gain,
    shipped_thresholds,
    stuck_residual_gain,
)
from ftmpc.prediction import build_prediction_model
from ftmpc.results import Event
from ftmpc.scheduling import Schedule, schedule_for
from ftmpc.supervisor import NO_SURFACE, SupervisionMode, Supervisor, SupervisorConfig
from trim import LinearModel

_KG = _kernels.load("glue")
"""The compiled glue of :meth:`FaultTolerantController.step` (the telemetry row and the
sequential statistics, ``ftmpc/_kernels/glue.pyx``), or None: the Python code runs."""

REDUNDANCY_FLOOR_DEG = 0.006
"""The pre-issue-8 floor of the redundancy check [deg RMS] (20x the noiseless fault-free J
on a plateau). Below the 0.02-deg position-sensor noise it let noise alone trip the
scale-free ratio test; the default floor is now derived from the noise
(:func:`diagnosis_design`); this value is kept for comparison runs only."""

REARM_HOLDOFF_STEPS = 10
"""Steps after a restored surface re-arms before it serves again as a healthy comparator
(= N_eval): its FD window was cleared, so its J reads low until the window refills, and the
redundancy check would flag the other pair against it (seen on the linear plant: a false
detection of the inner pair one step after the outer pair's stall load ended). (The FD
now also refuses a not-yet-full window as comparator; the hold-off is kept.)"""

POSITION_NOISE_STD_DEG = 0.02
"""Design std of the surface-position sensor noise [deg] (campaign_200's sensor)."""

CUSUM_CHECK = True
"""The default controller runs the sequential test beside the paper's RMS test
(:attr:`ftmpc.fault_detection.FaultDetectionConfig.cusum_check`: a CUSUM of each pair's
position difference, k and h from the false-alarm budget by
:func:`ftmpc.fault_detection.cusum_design`; its σ is the scenario's position-noise std,
never below :data:`POSITION_NOISE_STD_DEG`). Evidence: README, issue 8."""


NOISE_FLOOR_P_STEP = 1e-8
"""False-alarm budget of the noise floor per pair (or surface) and step: the noise alone
passes the floor with this probability (:func:`ftmpc.fault_detection.noise_level_floor_deg`,
with the observer's residual autocorrelation: ρ_1 = -0.44, Satterthwaite ν = 7.4 of
N_eval = 10). The partner check has nothing else guarding it: 2 pairs x 25 steps/s x
3600 s x 1e-8 = 0.002 expected noise-only alarms per flight hour. Floor 0.0598 deg at
0.02 deg sensor noise. (A first version took white noise, ν = 10, p = 1e-6: floor
0.049 deg; measured in fault-free JSBSim runs with noise and light turbulence, the
per-run maximum of the partner statistic reached 0.037-0.047 deg, and one validation
run passed 0.049 deg, as the coloured-noise law predicts: 2.5 % per pair and run.)"""

SEPARATION = 2.5
"""Designed separation of the diagnosis: the stuck residual under the probe is sized to
``SEPARATION x J^th`` (γ_i = SEPARATION J_i^th / g_stuck,i, :func:`diagnosis_design`), so
that J/J^th >= 2 for stuck even with δf off by its noise and the window not fully settled,
while a stall-loaded surface follows the bounded commands and reads J/J^th ~ noise/J^th."""

ROBUST_SUPERVISOR = {
    "probe_command_bound": True,
    "delta_f_from_window": True,
    "stall_end_two_sided": False,
    "stall_end_threshold_deg": 0.5,
    "stall_check_period_steps": 22,
    "stall_check_steps": 4,
    "stall_check_deg": 1.0,
    "stall_check_clear_steps": 3,
    "stall_redetect": True,
}
"""The issue-8 supervisor options the default controller uses (see
:class:`ftmpc.supervisor.SupervisorConfig`): commands bounded during the probe and the
stall load, δf from the jam plateau, an active one-sided stall-end check every 22 steps
(0.88 s) of 4 steps (0.16 s), the first at the diagnosis, asking 1 deg into the jammed
side, the end at 0.5 deg (25 σ of the position noise) past δf: worst-case end delay
(22 - 4) x 0.04 s + the surface's response and the 0.04-s sensor delay (~0.12 s) =
0.84 s < 1 s (with 24 steps the measured worst case was 0.95 s). Between checks the FD
window is cleared 3 steps after the check and is full again 10 steps later: 4 steps per
cycle watch for a stuck fault on top of the stall load."""


@dataclass(frozen=True)
class SurfaceDesign:
    """One row of the diagnosis table (:func:`diagnosis_design`).

    Attributes:
        surface: li, ri, lo, ro.
        travel_deg: (lower, upper) from ``aircraft.parameters.MODEL_ACTUATORS`` [deg].
        h: ``C (I - Φ)⁻¹ L`` of the surface's observer [-].
        g_stuck: steady residual per deg of command offset of a stuck surface [deg/deg].
        noise_gain: residual std per std of position noise [-].
        threshold_deg: J^th [deg RMS].
        floor_deg: redundancy floor from the noise [deg RMS].
        gamma_deg: probe margin γ [deg].
        alpha_deg: stall-load margin α = 3γ [deg].
    """

    surface: str
    travel_deg: tuple[float, float]
    h: float
    g_stuck: float
    noise_gain: float
    threshold_deg: float
    floor_deg: float
    gamma_deg: float
    alpha_deg: float


def diagnosis_design(
    thresholds_deg: tuple[float, ...],
    *,
    actuators: Mapping[str, ActuatorParams] | None = None,
    pole_factor: float = 1.5,
    n_eval: int = 10,
    noise_std_deg: float = POSITION_NOISE_STD_DEG,
    p_step: float = NOISE_FLOOR_P_STEP,
    separation: float = SEPARATION,
) -> tuple[SurfaceDesign, ...]:
    """Travel, γ, α, redundancy floor per surface from one table (issue 8).

    * Stuck residual under the probe (:func:`ftmpc.fault_detection.stuck_residual_gain`):
      with the suspect surface's commands held at least γ into the free side of δf
      (``probe_command_bound``) a stuck surface's residual settles at ``g_stuck γ``
      (0.585 γ inner, 0.50 γ outer), so ``J_stuck / J^th = g_stuck γ / J^th``.
      γ_i = ``separation J_i^th / g_stuck,i``. A stall-loaded surface follows the same
      commands; its J is the noise and model mismatch (fault-free J), ``<< J^th``.
    * Redundancy floor: the J that the position noise alone passes with probability
      ``p_step`` per step (:func:`ftmpc.fault_detection.noise_level_floor_deg`, with the
      residual's noise std ``noise_gain x noise_std_deg``). One floor for all surfaces:
      the largest.
      Never below :data:`REDUNDANCY_FLOOR_DEG` (the model-mismatch floor measured
      noiseless: 20x the fault-free J on a plateau), which is what it is with noiseless
      sensors.
    * α = 3 γ (the paper's Section 5 ratio).
    """
    acts = dict(MODEL_ACTUATORS) if actuators is None else dict(actuators)
    rows = []
    for s, th in zip(SURFACES, thresholds_deg, strict=True):
        p = acts[s]
        obs = ElevatorObserver.design(s, p, CONTROL_PERIOD_S, pole_factor)
        inv = np.linalg.inv(np.eye(3) - obs.Phi)
        h = float((inv @ obs.L)[0])
        g = stuck_residual_gain(obs.Phi, obs.L, obs.Gamma)
        ng = residual_noise_gain(obs.Phi, obs.L)
        floor = REDUNDANCY_FLOOR_DEG
        if noise_std_deg > 0:
            rho = residual_autocorrelation(obs.Phi, obs.L, n_eval)
            floor = max(floor, noise_level_floor_deg(ng * noise_std_deg, n_eval, p_step, rho))
        gamma = round(separation * float(th) / g, 3)
        rows.append(SurfaceDesign(s, (p.min_deg, p.max_deg), h, g, ng, float(th), floor, gamma, 3.0 * gamma))
    floor = max(r.floor_deg for r in rows)
    return tuple(dataclasses.replace(r, floor_deg=floor) for r in rows)


DISTURBANCE_POLICIES = ("keep", "reset", "reset_freeze")
"""Measured (paper scenarios, JSBSim, calm): with the probe's commands pinned the decision
statistics are identical under ``keep`` and ``reset_freeze`` (J/J^th 2.4994 stuck,
2e-5 stall); nz: stuck inner 0.0175 g (keep) vs 0.0217 g, stuck outer 0.0038 g vs 0.
No gain to the diagnosis, mixed on nz: the default is ``keep`` (the supervisor's
``reset_disturbance`` output is not applied), the others stay selectable."""

_SUPERVISOR_MODE = {
    "none": SupervisionMode.ACTIVE,
    "no-reconfiguration": SupervisionMode.NO_RECONFIGURATION,
    "passive": SupervisionMode.PASSIVE,
}


def default_estimator() -> EstimatorConfig:
    """The controller's default estimator: the gust state and its nz feed-forward over
    :data:`ftmpc.estimation.GUST_FEED_FORWARD_STAGES` stages (issue 9,
    ``docs/gust_floor.md`` section 4; the default since session 7,
    ``examples/gust_feed_forward_validation.md``): regulation nz sigma 1.012x the realized
    elevator-only floor against 1.065x without, the back-off calibration kept, and on the
    500-case diagnosis validation no end declared while a stall load is active, no relapse
    and no false alarm. ``EstimatorConfig()`` is the estimator without it."""
    return EstimatorConfig(gust_state=True, gust_nz_stages=GUST_FEED_FORWARD_STAGES)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the fault-tolerant controller is tuned by.

    Attributes:
        mpc: the MPC for tracking (nz limits, weights, OSQP settings).
        estimator: observers, disturbance observer, known sensor delays. Default (since
            session 7): the gust nz feed-forward on (:func:`default_estimator`:
            ``EstimatorConfig(gust_state=True, gust_nz_stages=10)``, issue 9,
            ``docs/gust_floor.md`` section 4); ``EstimatorConfig()`` is the estimator
            without it (the default up to session 6).
        fault_detection: window, thresholds (default: the calibrated ones shipped in
            ``ftmpc/data/thresholds.json``, see :mod:`ftmpc.calibration`), redundancy check.
        supervisor: γ, α, τ, travel; its ``mode`` is set from ``baseline``.
        baseline: ``none`` (active scheme), ``no-reconfiguration`` or ``passive``.
        actuators: the controller's nominal actuator models (eq. (2)); by default
            :data:`aircraft.parameters.MODEL_ACTUATORS` (10 % slower than the hardware).
        designed: True: γ per surface and the redundancy floor are set at construction
            from the thresholds in force and the observers (:func:`diagnosis_design`),
            overriding ``supervisor.gamma_*``, ``supervisor.supervised_floor_deg`` (the
            noise floor at ``max(noise, POSITION_NOISE_STD_DEG)``) and
            ``fault_detection.redundancy_floor_deg``; False: taken as given.
        position_noise_std_deg: std of the surface-position sensor noise [deg] the design
            assumes (a known sensor characteristic, like the delays:
            :func:`ftmpc.closed_loop.controller_config_for` fills it in from the
            scenario's sensors); None: :data:`POSITION_NOISE_STD_DEG`.
        redundancy_check: the redundancy check of Section 3.3 (with ``designed``):
            ``"noiseless"`` (default, :data:`ftmpc.fault_detection.REDUNDANCY_CHECK`: the
            evidence) = on only when ``position_noise_std_deg`` is 0, ``True`` / ``False``
            force it; sets ``fault_detection.redundancy_check``. A conflict is a
            :class:`ConfigError`: with ``designed=True`` a
            ``fault_detection.redundancy_check=False`` the policy does not force (set
            ``redundancy_check=False`` instead; ``True`` is the FD's default and is
            overwritten); with ``designed=False`` (the FD taken as given) a ``True`` /
            ``False`` that disagrees with ``fault_detection.redundancy_check`` (the
            default ``"noiseless"`` is then not used).
        scheduled: True (default): when ``fault_detection.thresholds_deg`` are the shipped
            ones (calibrated at 12,500 ft / 335 kt), replace them by the thresholds
            scheduled at the model's flight point (:mod:`ftmpc.scheduling`), before γ and
            α are designed from them; explicit thresholds are used as given. False: the
            shipped thresholds everywhere.
        disturbance_policy: what the controller does with the supervisor's
            ``reset_disturbance`` / ``under_supervision`` outputs for ``d_δ`` (eq. (3)):
            ``keep`` (ignore them), ``reset`` (reset ``d_δi`` to 0 at each transition),
            ``reset_freeze`` (reset, and hold ``d_δi`` while the surface is supervised).
        model_schedule: None (default, the paper's fixed linearization at the trim
            point): the prediction model is fixed. A :class:`ModelScheduleConfig`: the
            estimator's and the MPC's prediction model is switched on the measured CAS
            over a grid of linearizations (:mod:`ftmpc.control.model_schedule`; the grid
            is built by :func:`ftmpc.control.model_schedule.build_model_schedule` and
            given to the controller).
    """

    mpc: MPCConfig = field(default_factory=MPCConfig)
    estimator: EstimatorConfig = field(default_factory=default_estimator)
    fault_detection: FaultDetectionConfig = field(
        default_factory=lambda: FaultDetectionConfig(
            thresholds_deg=shipped_thresholds(),
            sign_from_window_mean=True,
            partner_check=True,
            redundancy_min_comparators=2,
            cusum_check=CUSUM_CHECK,
            mean_check=MEAN_CHECK,
        )
    )
    supervisor: SupervisorConfig = field(
        default_factory=lambda: SupervisorConfig(rearm_holdoff_steps=REARM_HOLDOFF_STEPS, **ROBUST_SUPERVISOR)  # type: ignore[arg-type]
    )
    baseline: str = "none"
    actuators: Mapping[str, ActuatorParams] = field(default_factory=lambda: dict(MODEL_ACTUATORS))
    designed: bool = True
    disturbance_policy: str = "reset_freeze"
    position_noise_std_deg: float | None = None
    redundancy_check: bool | str = REDUNDANCY_CHECK
    scheduled: bool = True
    model_schedule: ModelScheduleConfig | None = None

    def __post_init__(self) -> None:
        if self.model_schedule is not None and not isinstance(self.model_schedule, ModelScheduleConfig):
            raise ConfigError(
                "ControllerConfig.model_schedule must be None or a ModelScheduleConfig, "
                f"got {self.model_schedule!r}"
            )
        if self.baseline not in BASELINES:
            raise ConfigError(
                f"ControllerConfig.baseline: unknown baseline {self.baseline!r}; expected one of "
                f"{', '.join(BASELINES)}"
            )
        if self.disturbance_policy not in DISTURBANCE_POLICIES:
            raise ConfigError(
                f"ControllerConfig.disturbance_policy: unknown {self.disturbance_policy!r}; "
                f"expected one of {', '.join(DISTURBANCE_POLICIES)}"
            )
        if self.position_noise_std_deg is not None and not (
            math.isfinite(self.position_noise_std_deg) and self.position_noise_std_deg >= 0
        ):
            raise ConfigError(
                "ControllerConfig.position_noise_std_deg must be finite and >= 0, "
                f"got {self.position_noise_std_deg!r}"
            )
        r = self.redundancy_check
        if not (isinstance(r, bool) or (isinstance(r, str) and r in REDUNDANCY_POLICIES)):
            raise ConfigError(
                "ControllerConfig.redundancy_check must be true, false or 'noiseless', "
                f"got {self.redundancy_check!r}"
            )
        if not isinstance(self.scheduled, bool):
            raise ConfigError(f"ControllerConfig.scheduled must be a bool, got {self.scheduled!r}")
        if not isinstance(self.designed, bool):
            raise ConfigError(f"ControllerConfig.designed must be a bool, got {self.designed!r}")
        fd_red = self.fault_detection.redundancy_check
        if self.designed and fd_red is False and r is not False:
            raise ConfigError(
                "ControllerConfig: fault_detection.redundancy_check=False would be overwritten by the "
                f"design from ControllerConfig.redundancy_check={r!r} (designed=True); set "
                "ControllerConfig.redundancy_check=False instead"
            )
        if not self.designed and isinstance(r, bool) and r is not fd_red:
            raise ConfigError(
                f"ControllerConfig.redundancy_check={r!r} disagrees with "
                f"fault_detection.redundancy_check={fd_red!r}, which designed=False takes as given; "
                "set them alike (or designed=True)"
            )
        mode = _SUPERVISOR_MODE[self.baseline]
        if self.supervisor.mode != mode:
            object.__setattr__(self, "supervisor", dataclasses.replace(self.supervisor, mode=mode))


_T = TypeVar("_T")


class DesignCache:
    """Per-process cache of the designs a :class:`FaultTolerantController` builds from its
    flight point and configuration (issue 10, item 4): the diagnosis design
    (:func:`_apply_design`: γ per surface, floors, the pair observers), the prediction model
    (eq. (6)) and the state estimator (observer gains, delay-compensation maps, gust filter;
    :class:`ftmpc.estimation.StateEstimator`). A campaign worker makes one and passes it to
    every controller it builds (``FaultTolerantController(..., design_cache=cache)``); the
    default (None) builds everything, as before.

    Each entry is keyed by a SHA-256 of the pickle of everything that design reads (the
    configuration, the aircraft model's matrices and labels, the operating point, the
    period), so a different case can never hit another's entry (an equal case pickled
    differently only misses). The designs are deterministic, and the results are bit for
    bit those of a controller built without the cache
    (``tests/test_controller_design_cache.py``).

    The cache keeps every entry it built (one per flight point and configuration a worker
    meets: a few MB each); a campaign over very many flight points per worker should use one
    cache per flight point. What could be modified in place is not shared (review C9): each
    controller gets its own deep copy of the designed configuration (its dicts: actuators,
    weights, scales, delays, ... ~0.5 ms) and its estimator its own copies of the
    estimator's mappings (``delays_frames``, ``observers``) and configuration; what stays
    shared is the estimator's constant arrays and the prediction model.

    Attributes:
        hits, misses: look-ups served from the cache / built.
    """

    def __init__(self) -> None:
        self._entries: dict[str, object] = {}
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, kind: str, key_parts: object, build: Callable[[], _T]) -> _T:
        """The entry of ``kind`` for ``key_parts`` (anything picklable that determines
        the result of ``build``), built and stored on the first look-up."""
        key = f"{kind}:{hashlib.sha256(pickle.dumps(key_parts, protocol=5)).hexdigest()}"
        if key in self._entries:
            self.hits += 1
            return self._entries[key]  # type: ignore[return-value]
        self.misses += 1
        value = build()
        self._entries[key] = value
        return value


def _state_space_key(ss: Any) -> tuple[object, ...]:
    """What :func:`ftmpc.prediction.build_prediction_model` reads of a ``control.StateSpace``
    (which does not pickle): its matrices, labels and ``dt``."""
    return (
        np.asarray(ss.A, dtype=float),
        np.asarray(ss.B, dtype=float),
        np.asarray(ss.C, dtype=float),
        np.asarray(ss.D, dtype=float),
        tuple(ss.state_labels),
        tuple(ss.input_labels),
        tuple(ss.output_labels),
        ss.dt,
    )


def _fresh_estimator(est: StateEstimator) -> StateEstimator:
    """A cached estimator for one controller: the same constant arrays (never modified in
    place), its own mappings and configuration (copies: review C9) and its own state
    (:meth:`StateEstimator.reset` builds a new one; every later change replaces ``_state``,
    ``_ac_offset`` or ``_kstep``, on the copy only)."""
    new = copy.copy(est)
    new.config = copy.deepcopy(est.config)
    new.delays_frames = dict(est.delays_frames)
    new.observers = dict(est.observers)
    new.reset()
    return new


@dataclass
class ControllerOutput:
    """One period's decision: commands, telemetry for the time series, events."""

    command_deg: NDArray[np.float64]
    telemetry: dict[str, Any]
    events: list[Event]


class FaultTolerantController:
    """FD-MPC of the paper (Fig. 2). Inspectable parts: :attr:`estimator`, :attr:`detector`,
    :attr:`supervisor`, :attr:`mpc`; :attr:`last_step` is the last MPC decision.
    ``qp_cache``: a :class:`~ftmpc.control.mpc.QPCache` the MPC takes its QP from (campaign
    workers: built once per process; the same QP as built here). ``model_schedule``: the
    grid of linearizations (required when ``config.model_schedule`` is set; its point at
    the run's CAS is ``model``); the active point's estimator, MPC and prediction model
    are :attr:`estimator`, :attr:`mpc`, :attr:`prediction`, the switching state
    :attr:`cas_scheduler`. ``design_cache``: a :class:`DesignCache` the diagnosis design,
    the prediction model and the estimator come from (campaign workers: built once per
    process; the same designs, the same bits)."""

    @one_blas_thread
    def __init__(
        self,
        model: LinearModel,
        config: ControllerConfig | None = None,
        *,
        qp_cache: QPCache | None = None,
        model_schedule: ModelSchedule | None = None,
        design_cache: DesignCache | None = None,
    ) -> None:
        cfg = config or ControllerConfig()
        self.schedule: Schedule | None = None
        """The thresholds scheduled at the model's flight point (None: not scheduled)."""
        if cfg.scheduled and cfg.fault_detection.thresholds_deg == shipped_thresholds():
            self.schedule = schedule_for(model, cfg.fault_detection.thresholds_deg)
            fd = dataclasses.replace(cfg.fault_detection, thresholds_deg=self.schedule.thresholds_deg)
            cfg = dataclasses.replace(cfg, fault_detection=fd)
        op = model.operating_point
        if design_cache is None:
            if cfg.designed:
                cfg = _apply_design(cfg)
            self.prediction = build_prediction_model(model.continuous, cfg.actuators, CONTROL_PERIOD_S)
            self.estimator = StateEstimator(self.prediction, op, cfg.estimator)
        else:  # the same designs, built once per process (DesignCache)
            if cfg.designed:  # (a copy: the cached entry's dicts are not this controller's)
                cfg = copy.deepcopy(design_cache.get("design", cfg, functools.partial(_apply_design, cfg)))
            ss_key = _state_space_key(model.continuous)
            pred_key = (ss_key, cfg.actuators, CONTROL_PERIOD_S)
            self.prediction = design_cache.get(
                "prediction",
                pred_key,
                functools.partial(build_prediction_model, model.continuous, cfg.actuators, CONTROL_PERIOD_S),
            )
            est = design_cache.get(
                "estimator",
                (pred_key, op, cfg.estimator),
                # the cached estimator gets its own copy of the configuration: ``cfg`` is
                # this controller's, which its owner may edit in place (review R10 #2);
                # copied on a miss only (a lambda: a partial's argument is built every time)
                lambda: StateEstimator(self.prediction, op, copy.deepcopy(cfg.estimator)),
            )
            self.estimator = _fresh_estimator(est)
        self.config = cfg
        self.detector = FaultDetector(cfg.fault_detection)
        self.supervisor = Supervisor(cfg.supervisor, fd_config=cfg.fault_detection)
        self.mpc = TrackingMPC(self.prediction, op, cfg.mpc, cache=qp_cache)
        self.command_deg = np.array([op.elevator_deg[s] for s in SURFACES])
        self._supervised = np.zeros(len(SURFACES), dtype=bool)
        self._bounds = self.supervisor.reference_bounds.copy()
        self._cmd_bounds = self._bounds.copy()
        # the same bounds as nested lists (compared with the supervisor's every step)
        self._bounds_l: list[list[float]] = self._bounds.tolist()
        self._cmd_bounds_l: list[list[float]] = self._cmd_bounds.tolist()
        # the supervisor's last bound arrays seen (decision arrays are read-only; the quiet
        # step passes the previous ones on unchanged, issue 10)
        self._ref_seen: object = None
        self._cmd_seen: object = None
        self._nz_skipped = 0  # NzSpread.skipped already reported as an event
        self.last_step: MPCStep | None = None
        self.model_schedule = model_schedule
        self.cas_scheduler: CasScheduler | None = None
        if cfg.model_schedule is not None:
            if model_schedule is None or model_schedule.points[model_schedule.base_index].model is not model:
                raise ConfigError(
                    "FaultTolerantController: config.model_schedule is set: give the grid "
                    "(model_schedule=build_model_schedule(model, config.model_schedule))"
                )
            self._bank: list[tuple[Any, StateEstimator, TrackingMPC]] = []
            for i, gp in enumerate(model_schedule.points):
                if i == model_schedule.base_index:
                    self._bank.append((self.prediction, self.estimator, self.mpc))
                    continue
                gop = gp.model.operating_point
                pred = build_prediction_model(gp.model.continuous, cfg.actuators, CONTROL_PERIOD_S)
                est = StateEstimator(pred, gop, cfg.estimator)
                est.set_aircraft_drift(
                    [gp.drift_per_s[LONGITUDINAL_STATES.index(s)] * FRAME_DT_S for s in pred.full_states]
                )
                self._bank.append((pred, est, TrackingMPC(pred, gop, cfg.mpc)))
            self.cas_scheduler = CasScheduler(
                [p.cas_kt for p in model_schedule.points],
                model_schedule.base_index,
                cfg.model_schedule,
                CONTROL_PERIOD_S,
            )

    def _switch_model(self, t: float, j: int, cas_kt: float) -> Event:
        """Make grid point ``j`` active, bumplessly (:mod:`ftmpc.control.model_schedule`)."""
        assert self.model_schedule is not None
        old_est, old_mpc = self.estimator, self.mpc
        i = next(k for k, b in enumerate(self._bank) if b[1] is old_est)
        pred, est, mpc = self._bank[j]
        est.reset(map_estimator_state(old_est.state, old_est.trim, est.trim, pred.full_states, pred.kept))
        old = old_mpc.state
        mpc.reset()  # no warm start or plan from the other point's deviations
        mpc.state.last_u0 = old.last_u0.copy()  # absolute [deg]
        mpc.state.spread = old.spread  # the chance constraint's online nz spread [g]
        mpc.set_all_reference_bounds(self._bounds)
        for k, s in enumerate(SURFACES):
            mpc.set_command_bounds(s, float(self._cmd_bounds[k, 0]), float(self._cmd_bounds[k, 1]))
        self.prediction, self.estimator, self.mpc = pred, est, mpc
        pts = self.model_schedule.points
        return Event(
            t, "", "model_switch", f"from_kt={pts[i].cas_kt:g} to_kt={pts[j].cas_kt:g} cas_kt={cas_kt:.2f}"
        )

    def step(self, measurement: Measurement, nu_g: float) -> ControllerOutput:
        """One controller period: measurement at ``t`` and reference ν [g] -> commands [deg]."""
        cfg = self.config
        t = measurement.t
        switch: Event | None = None
        sched = self.cas_scheduler
        if sched is not None:
            cas = cas_from_tas_kt(measurement.V, measurement.h)
            j = sched.update(cas)
            if self._bank[j][1] is not self.estimator:
                switch = self._switch_model(t, j, cas)
        est = self.estimator.update(measurement, self.command_deg)
        fd = self.detector.update(
            est.residual_deg,
            supervised=self._supervised,
            measured_deg=measurement.delta,
            command_deg=self.command_deg,
            saturated=est.saturation_reset,
        )
        # the sequential test's statistic max(S+, S-) per pair after this update, before any
        # clear (NaN when the test is off): ftmpc.scoring.cusum_peaks reads it, no replay
        fst = self.detector.state
        fcfg = self.detector.config
        if _KG is not None:  # the same reads in C (ftmpc/_kernels/glue.pyx)
            seq = _KG.sequential(fst, fcfg.cusum_check, fcfg.mean_check)
        else:
            cs = fst.cusum if fcfg.cusum_check else ((math.nan,), (math.nan,))
            cusum_stat = (max(cs[0]), max(cs[1]))
            # the pair-mean test's S+, S- and z per pair, same instant (NaN when the test is
            # off; z NaN while it holds the pair): ftmpc.scoring.mean_peaks reads them
            if fcfg.mean_check:
                (mi, mo), mz = fst.mean, fst.mean_z
                mean_stat = (mi[0], mi[1], mz[0], mo[0], mo[1], mz[1])
            else:
                mean_stat = (math.nan,) * 6
        decision = self.supervisor.step(t, fd, measurement.delta)
        if decision.clear_fd_window is not NO_SURFACE:  # (the quiet step's shared mask)
            clear = decision.clear_fd_window.tolist()
            if True in clear:  # (= clear_fd_window.any(); Python lists are faster on 4, issue 10)
                for i, c in enumerate(clear):
                    if c:
                        self.detector.clear(i)
        self._supervised = np.asarray(decision.under_supervision, dtype=bool)
        # The supervisor's quiet step hands back the previous decision's (read-only) bound
        # arrays: the same object, the same bounds, nothing to compare or forward.
        ref_arr = decision.reference_bounds
        if ref_arr is self._ref_seen:
            bounds_l = self._bounds_l
        else:
            bounds = np.asarray(ref_arr)
            bounds_l = bounds.tolist()
            if bounds_l != self._bounds_l:  # (= (bounds != self._bounds).any(); no NaN bounds)
                for j in np.flatnonzero(np.any(bounds != self._bounds, axis=1)).tolist():
                    self.mpc.set_reference_bounds(SURFACES[j], float(bounds[j, 0]), float(bounds[j, 1]))
                self._bounds = bounds.copy()
                self._bounds_l = bounds_l
            self._ref_seen = ref_arr
        cmd_arr = decision.command_bounds
        if cmd_arr is not self._cmd_seen:
            cmd = np.asarray(cmd_arr)
            cmd_l = cmd.tolist()
            if cmd_l != self._cmd_bounds_l:
                for j in np.flatnonzero(np.any(cmd != self._cmd_bounds, axis=1)).tolist():
                    self.mpc.set_command_bounds(SURFACES[j], float(cmd[j, 0]), float(cmd[j, 1]))
                self._cmd_bounds = cmd.copy()
                self._cmd_bounds_l = cmd_l
            self._cmd_seen = cmd_arr
        policy = cfg.disturbance_policy
        if policy != "keep":
            reset = decision.reset_disturbance
            if True in reset.tolist():  # (= reset.any(), faster on 4)
                for j in np.flatnonzero(reset).tolist():
                    self.estimator.reset_elevator_disturbance(SURFACES[j], 0.0)
            if policy == "reset_freeze":
                self.estimator.set_frozen_disturbances(self._supervised)
        # (7e) tightening input, MPCConfig.tightening_signal (issue 9): eps_nl or eps_nl_g [g]
        eps = est.eps_nl_g if self.config.mpc.tightening_signal == "eps_nl_g" else est.eps_nl
        step = self.mpc.solve(est.x_init, nu_g, eps, forecast_nz_g=est.gust_nz_offset_g)
        self.last_step = step
        self.command_deg = np.asarray(step.u0_deg, dtype=float).copy()

        events = (
            [Event(e.t, e.surface, str(e.kind.value), e.detail) for e in decision.events]
            if decision.events
            else []
        )
        if switch is not None:
            events.insert(0, switch)
        if step.fallback_used:
            events.append(
                Event(
                    t,
                    "",
                    "solver_fallback",
                    f"status={step.status.value} source={step.fallback_source.value}",
                )
            )
        spread = self.mpc.state.spread
        if spread is not None and spread.skipped != self._nz_skipped:  # (a NaN forecast)
            self._nz_skipped = spread.skipped
            events.append(
                Event(
                    t,
                    "",
                    "nz_observation_skipped",
                    f"nz estimate not finite (forecast_nz_g={est.gust_nz_offset_g!r}); "
                    f"spread kept, skipped={spread.skipped}",
                )
            )
        if _KG is not None:  # the row below, built in C (ftmpc/_kernels/glue.pyx)
            tel = _KG.telemetry(
                _TELEMETRY_ROW, _TELEMETRY_COLUMNS, step, est, fd, decision.modes, bounds_l, seq
            )
            if sched is not None:
                tel["model_cas_kt"] = self.model_schedule.points[sched.active].cas_kt  # type: ignore[union-attr]
                tel["cas_sched_kt"] = sched.cas_filtered_kt
            return ControllerOutput(self.command_deg.copy(), tel, events)
        dist = est.disturbance.tolist()
        res = est.residual_deg.tolist()
        rms = fd.residual_rms.tolist()
        m0, m1, m2, m3 = decision.modes
        b0, b1, b2, b3 = bounds_l
        # the values in column order (_TELEMETRY_COLUMNS): the scalars, per surface
        # residual, J, mode, ref_lower, ref_upper, d_delta, then the sequential tests'
        tel = _TELEMETRY_ROW.copy()  # (presized, in column order)
        tel.update(
            zip(
                _TELEMETRY_COLUMNS,
                (
                    step.reference.nz_s_g,
                    est.eps_nl,
                    est.eps_nl_g,
                    step.status._value_,  # (= .value: Enum's documented member attribute, 10x cheaper)
                    step.iterations,
                    1e3 * step.solve_time_s,
                    step.slack_max_g,
                    step.fallback_used,
                    dist[0],
                    *step.steady_nz_bounds_g,
                    step.steady_nz_backoff_g,
                    res[0], rms[0], m0._name_, b0[0], b0[1], dist[1],  # li (._name_ = .name)
                    res[1], rms[1], m1._name_, b1[0], b1[1], dist[2],  # ri
                    res[2], rms[2], m2._name_, b2[0], b2[1], dist[3],  # lo
                    res[3], rms[3], m3._name_, b3[0], b3[1], dist[4],  # ro
                    *cusum_stat,
                    *mean_stat,
                ),
                strict=True,
            )
        )  # fmt: skip
        if sched is not None:
            tel["model_cas_kt"] = self.model_schedule.points[sched.active].cas_kt  # type: ignore[union-attr]
            tel["cas_sched_kt"] = sched.cas_filtered_kt
        return ControllerOutput(self.command_deg.copy(), tel, events)


def _apply_design(cfg: ControllerConfig) -> ControllerConfig:
    """γ per surface and the redundancy floor from :func:`diagnosis_design`."""
    fd = cfg.fault_detection
    noise = POSITION_NOISE_STD_DEG if cfg.position_noise_std_deg is None else cfg.position_noise_std_deg
    table = diagnosis_design(
        fd.thresholds_deg,
        actuators=cfg.actuators,
        pole_factor=cfg.estimator.observer_pole_factor,
        n_eval=fd.n_eval,
        noise_std_deg=noise,
    )
    # The floor of a supervised surface's redundancy/partner flags (relapse, stuck on
    # stall, the restored surface's partner): the noise floor at the design sensor noise,
    # whatever the scenario's noise (SupervisorConfig.supervised_floor_deg). Above the
    # measured actuator-model mismatch of those surfaces on calm noiseless runs (max
    # 0.048 deg, README issue 8); equal to the FD's floor at 0.02-deg noise (no effect).
    design_noise = max(noise, POSITION_NOISE_STD_DEG)
    supervised_floor = (
        table[0].floor_deg
        if design_noise == noise
        else diagnosis_design(
            fd.thresholds_deg,
            actuators=cfg.actuators,
            pole_factor=cfg.estimator.observer_pole_factor,
            n_eval=fd.n_eval,
            noise_std_deg=design_noise,
        )[0].floor_deg
    )
    sup = dataclasses.replace(
        cfg.supervisor,
        supervised_floor_deg=supervised_floor,
        gamma_per_surface_deg=(
            table[0].gamma_deg,
            table[1].gamma_deg,
            table[2].gamma_deg,
            table[3].gamma_deg,
        ),
        position_noise_std_deg=noise,
    )
    sigma = max(noise, POSITION_NOISE_STD_DEG)  # the sequential test's σ: never below the design
    pairs = []
    for name in ("li", "lo"):  # the pair's nominal observer (both surfaces of a pair share it)
        obs = ElevatorObserver.design(
            name, cfg.actuators[name], CONTROL_PERIOD_S, cfg.estimator.observer_pole_factor
        )
        pairs.append(
            (
                *np.asarray(obs.Phi, dtype=float).ravel().tolist(),
                *np.asarray(obs.L, dtype=float).ravel().tolist(),
            )
        )
    policy = cfg.redundancy_check
    redundancy = noise == 0.0 if policy == "noiseless" else bool(policy)
    fd = dataclasses.replace(
        fd,
        redundancy_check=redundancy,
        redundancy_floor_deg=table[0].floor_deg,
        cusum_sigma_deg=(sigma,) * 4,
        cusum_observer=(tuple(pairs[0]), tuple(pairs[1])),
    )
    return dataclasses.replace(cfg, supervisor=sup, fault_detection=fd, designed=False)


_SCALAR_KEYS = (
    "nz_hat",
    "eps_nl",
    "eps_nl_g",
    "status",
    "iterations",
    "solve_ms",
    "slack_max",
    "fallback",
    "d_nz",
    "nz_s_lo",
    "nz_s_hi",
    "nz_backoff_s",
)
_PER_SURFACE_KEYS = ("residual", "J", "mode", "ref_lower", "ref_upper", "d_delta")
# step() writes the per-surface values out in this order: a reordered tuple must fail here
# rather than swap column labels (the count alone would still match)
assert _PER_SURFACE_KEYS == ("residual", "J", "mode", "ref_lower", "ref_upper", "d_delta")
_TELEMETRY_TEMPLATE: dict[str, Any] = dict.fromkeys(
    [*_SCALAR_KEYS, *(f"{name}_{s}" for s in SURFACES for name in _PER_SURFACE_KEYS)]
)
"""Telemetry keys in column order: the scalars, then per surface residual_, J_, mode_,
ref_lower_, ref_upper_, d_delta_."""
_SEQUENTIAL_KEYS = (
    "cusum_inner",
    "cusum_outer",
    "mean_up_inner",
    "mean_dn_inner",
    "mean_z_inner",
    "mean_up_outer",
    "mean_dn_outer",
    "mean_z_outer",
)
_TELEMETRY_COLUMNS: tuple[str, ...] = (*_TELEMETRY_TEMPLATE, *_SEQUENTIAL_KEYS)
"""Every telemetry key of a step in column order: the template's, then the sequential
tests' statistics (``model_cas_kt``, ``cas_sched_kt`` follow with a model schedule)."""
_TELEMETRY_ROW: dict[str, Any] = dict.fromkeys(_TELEMETRY_COLUMNS)
"""Copied and filled every step: a dict's copy is presized, faster than building one."""
