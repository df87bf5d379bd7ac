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

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS, SURFACES, ActuatorParams
from aircraft.signals import Measurement
from ftmpc.calibration import shipped_thresholds
from ftmpc.control.mpc import MPCConfig, MPCStep, TrackingMPC
from ftmpc.errors import ConfigError
from ftmpc.estimation import EstimatorConfig, StateEstimator
from ftmpc.fault_detection import FaultDetectionConfig, FaultDetector
from ftmpc.prediction import build_prediction_model
from ftmpc.results import Event
from ftmpc.supervisor import SupervisionMode, Supervisor, SupervisorConfig
from trim import LinearModel

BASELINES = ("none", "no-reconfiguration", "passive")
"""``none``: the paper's active scheme. ``no-reconfiguration``: FD runs and detections
are recorded, the bounds never change. ``passive``: detection only; a detected surface is
assumed stuck (the conservative case, no active diagnosis) and pinned at δf."""

REDUNDANCY_FLOOR_DEG = 0.006
"""Floor of the redundancy check [deg RMS]: 20x the fault-free J on a plateau (~3e-4 deg)
and low enough that a pair jammed while drifting at ~0.1 deg/s (the paper's 2.65-s fault)
is flagged within 0.5 s; the ratio test (J_i >= 4 J_j) guards the transients, where inner
and outer J rise together."""

REARM_HOLDOFF_STEPS = 10
"""Steps after a restored surface re-arms before it serves again as a healthy comparator
(= N_eval): its FD window was cleared, so its J reads low until the window refills, and the
redundancy check would flag the other pair against it (seen on the linear plant: a false
detection of the inner pair one step after the outer pair's stall load ended)."""

_SUPERVISOR_MODE = {"none": SupervisionMode.ACTIVE,
                    "no-reconfiguration": SupervisionMode.NO_RECONFIGURATION,
                    "passive": SupervisionMode.PASSIVE}


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the fault-tolerant controller is tuned by.

    Attributes:
        mpc: the MPC for tracking (nz limits, weights, OSQP settings).
        estimator: observers, disturbance observer, known sensor delays.
        fault_detection: window, thresholds (default: the calibrated ones shipped in
            ``ftmpc/data/thresholds.json``, see :mod:`ftmpc.calibration`), redundancy check.
        supervisor: γ, α, τ, travel; its ``mode`` is set from ``baseline``.
        baseline: ``none`` (active scheme), ``no-reconfiguration`` or ``passive``.
        actuators: the controller's nominal actuator models (eq. (2)); by default
            :data:`aircraft.parameters.MODEL_ACTUATORS` (10 % slower than the hardware).
    """

    mpc: MPCConfig = field(default_factory=MPCConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    fault_detection: FaultDetectionConfig = field(
        default_factory=lambda: FaultDetectionConfig(
            thresholds_deg=shipped_thresholds(), redundancy_floor_deg=REDUNDANCY_FLOOR_DEG
        )
    )
    supervisor: SupervisorConfig = field(
        default_factory=lambda: SupervisorConfig(rearm_holdoff_steps=REARM_HOLDOFF_STEPS)
    )
    baseline: str = "none"
    actuators: Mapping[str, ActuatorParams] = field(default_factory=lambda: dict(MODEL_ACTUATORS))

    def __post_init__(self) -> None:
        if self.baseline not in BASELINES:
            raise ConfigError(
                f"ControllerConfig.baseline: unknown baseline {self.baseline!r}; expected one of "
                f"{', '.join(BASELINES)}"
            )
        mode = _SUPERVISOR_MODE[self.baseline]
        if self.supervisor.mode != mode:
            object.__setattr__(self, "supervisor", dataclasses.replace(self.supervisor, mode=mode))


@dataclass
class ControllerOutput:
    """One period's decision: commands, telemetry for the time series, events."""

    command_deg: NDArray[np.float64]
    telemetry: dict[str, Any]
    events: list[Event]


class FaultTolerantController:
    """FD-MPC of the paper (Fig. 2). Inspectable parts: :attr:`estimator`, :attr:`detector`,
    :attr:`supervisor`, :attr:`mpc`; :attr:`last_step` is the last MPC decision."""

    def __init__(self, model: LinearModel, config: ControllerConfig | None = None) -> None:
        self.config = cfg = config or ControllerConfig()
        op = model.operating_point
        self.prediction = build_prediction_model(model.continuous, cfg.actuators, CONTROL_PERIOD_S)
        self.estimator = StateEstimator(self.prediction, op, cfg.estimator)
        self.detector = FaultDetector(cfg.fault_detection)
        self.supervisor = Supervisor(cfg.supervisor, fd_config=cfg.fault_detection)
        self.mpc = TrackingMPC(self.prediction, op, cfg.mpc)
        self.command_deg = np.array([op.elevator_deg[s] for s in SURFACES])
        self._supervised = np.zeros(len(SURFACES), dtype=bool)
        self._bounds = self.supervisor.reference_bounds.copy()
        self.last_step: MPCStep | None = None

    def step(self, measurement: Measurement, nu_g: float) -> ControllerOutput:
        """One controller period: measurement at ``t`` and reference ν [g] -> commands [deg]."""
        t = measurement.t
        est = self.estimator.update(measurement, self.command_deg)
        fd = self.detector.update(est.residual_deg, supervised=self._supervised)
        decision = self.supervisor.step(t, fd, measurement.delta)
        clear = decision.clear_fd_window
        if clear.any():
            for i in np.flatnonzero(clear).tolist():
                self.detector.clear(i)
        self._supervised = np.asarray(decision.under_supervision, dtype=bool)
        bounds = np.asarray(decision.reference_bounds)
        if (bounds != self._bounds).any():
            for j in np.flatnonzero(np.any(bounds != self._bounds, axis=1)).tolist():
                self.mpc.set_reference_bounds(SURFACES[j], float(bounds[j, 0]),
                                              float(bounds[j, 1]))
            self._bounds = bounds.copy()
        # (7e) tightening input, MPCConfig.tightening_signal (issue 9): eps_nl or eps_nl_g [g]
        eps = est.eps_nl_g if self.config.mpc.tightening_signal == "eps_nl_g" else est.eps_nl
        step = self.mpc.solve(est.x_init, nu_g, eps)
        self.last_step = step
        self.command_deg = np.asarray(step.u0_deg, dtype=float).copy()

        events = [Event(e.t, e.surface, str(e.kind.value)) for e in decision.events]
        if step.fallback_used:
            events.append(Event(t, "", "solver_fallback",
                                f"status={step.status.value} source={step.fallback_source.value}"))
        dist = est.disturbance.tolist()
        tel: dict[str, Any] = _TELEMETRY_TEMPLATE.copy()  # (fixes the column order)
        tel.update(zip(_TELEMETRY_KEYS, (
            step.reference.nz_s_g, est.eps_nl, est.eps_nl_g, step.status.value,
            step.iterations, 1e3 * step.solve_time_s, step.slack_max_g, step.fallback_used,
            dist[0], *est.residual_deg.tolist(), *fd.residual_rms.tolist(),
            *[m.name for m in decision.modes], *bounds[:, 0].tolist(), *bounds[:, 1].tolist(),
            *dist[1:1 + len(SURFACES)]), strict=True))
        return ControllerOutput(self.command_deg.copy(), tel, events)


_SCALAR_KEYS = ("nz_hat", "eps_nl", "eps_nl_g", "status", "iterations", "solve_ms",
                "slack_max", "fallback", "d_nz")
_PER_SURFACE_KEYS = ("residual", "J", "mode", "ref_lower", "ref_upper", "d_delta")
_TELEMETRY_TEMPLATE: dict[str, Any] = dict.fromkeys(
    [*_SCALAR_KEYS, *(f"{name}_{s}" for s in SURFACES for name in _PER_SURFACE_KEYS)])
"""Telemetry keys in column order: the scalars, then per surface residual_, J_, mode_,
ref_lower_, ref_upper_, d_delta_."""
_TELEMETRY_KEYS: tuple[str, ...] = (
    *_SCALAR_KEYS, *(f"{name}_{s}" for name in _PER_SURFACE_KEYS for s in SURFACES))
"""The same keys in the order the values are gathered (per quantity, then surface)."""
