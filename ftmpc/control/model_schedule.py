"""The prediction model scheduled on the flight condition (issue 12, item 3b, online).

The paper's controller predicts with one linearization, at the trim point of the run. On
the JSBSim plant with the thrust fixed the speed drifts (paper scenario: CAS 335 -> 305 kt
in 60 s) and the model drifts away from the aircraft; eps_nl (Section 3.2) measures it.
Measured offline (``examples/campaign_envelope_model_scheduling.py``), a model switched on
a 10-kt CAS grid removes ~57 % of the one-period prediction error, an interpolated one
~58 %: switching keeps almost all of the gain and lets every grid point keep its own QP,
built once, so **the schedule switches** (no per-step QP rebuild, which an interpolated
LPV model would need).

Design (:class:`ModelScheduleConfig`, all documented choices):

* **Grid**: at the run's altitude, CAS = the run's trim CAS + ``step_kt`` x k for
  k = -``steps_below`` .. ``steps_above`` (default 10 kt, 4 below, 1 above: 295-345 kt at the
  paper point, the range a 60-s run reaches with the thrust fixed). Each point is trimmed
  and linearized (:func:`trim.linearize`) when the run starts (:func:`build_model_schedule`,
  outside the controller: the controller gets the models as data). The grid point at the
  run's own CAS *is* the run's model: until the first switch the scheduled controller is
  the fixed one, bit for bit.
* **Known throttle**: a grid point is linearized around its own trim, whose throttle is not
  the one in force (the run's trim throttle, held: autothrust off). The difference is a
  known constant input, ``c = B_throttle (throttle - throttle_j)`` per unit time, with
  ``B_throttle`` JSBSim's own ``FGLinearization`` throttle column at the grid point; the
  estimator takes it as a constant drift of its frame model
  (:meth:`ftmpc.estimation.StateEstimator.set_aircraft_drift`). Without it the scheduled
  models are worse than the fixed one (offline: 0.044 of throttle at 305 kt is 0.6 ft/s^2,
  twice the run's whole eps_nl). The MPC's prediction has no such input: V is held over
  its horizon and the nz disturbance ``d_nz`` (eq. (3)) absorbs the small q/alpha part.
  With autothrust the throttle moves and the drift uses the held value: the schedule is
  meant for runs without it (with it CAS is held and the schedule rarely switches).
* **Scheduling variable**: CAS computed from the *measured* true airspeed and altitude
  (ISA, :func:`cas_from_tas_kt`), so it has the sensors' delays and noise and no new sensor
  is needed; low-passed (first order, ``filter_time_s`` = 2 s: the longitudinal gust of
  light turbulence moves the raw CAS by ~+-10 kt at ~1 Hz, a model switch is for the slow
  drift) and with a hysteresis of ``hysteresis_kt`` past the midpoint between grid points.
* **Bumpless switch** (:func:`map_estimator_state`): every stored deviation of the
  estimator is re-referred to the new point's trim (aircraft states, elevator estimates,
  command history, the previous prediction); the disturbances ``d`` are kept (with
  ``K_d = 1`` eq. (3) re-establishes them in one step). The new point's MPC takes the last
  command and the chance constraint's online spread, its warm start is dropped, and the
  supervisor's artificial-reference and command bounds (absolute) are applied to it.
  Each switch is a ``model_switch`` event (``from_kt=... to_kt=... cas_kt=...``).

Pure model-building and bookkeeping: the controller never touches the plant.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from aircraft.flight_point import FlightPoint
from aircraft.signals import LONGITUDINAL_STATES
from ftmpc.errors import ConfigError
from ftmpc.estimation import EstimatorState

KT_PER_FPS = 3600.0 / 6076.11549
"""Knots per ft/s."""

# ISA, troposphere (the stock JSBSim atmosphere, no temperature offset in any scenario)
_T0_K, _P0_PA, _LAPSE_K_PER_M, _R, _G0, _GAMMA = 288.15, 101_325.0, 0.0065, 287.05287, 9.80665, 1.4
_A0_KT = math.sqrt(_GAMMA * _R * _T0_K) * 3600.0 / 1852.0


def cas_from_tas_kt(tas_fps: float, h_ft: float) -> float:
    """Calibrated airspeed [kt] from true airspeed [ft/s] and pressure altitude [ft] (ISA
    troposphere, compressible: impact pressure ``q_c = p ((1 + 0.2 M^2)^3.5 - 1)``, then
    ``CAS = a0 sqrt(5 ((q_c / p0 + 1)^(2/7) - 1))``)."""
    h_m = min(max(h_ft, -2000.0), 36_089.0) * 0.3048
    t = _T0_K - _LAPSE_K_PER_M * h_m
    p = _P0_PA * (t / _T0_K) ** (_G0 / (_LAPSE_K_PER_M * _R))
    a_fps = math.sqrt(_GAMMA * _R * t) / 0.3048
    mach = max(tas_fps, 0.0) / a_fps
    qc = p * ((1.0 + 0.2 * mach * mach) ** 3.5 - 1.0)
    return _A0_KT * math.sqrt(5.0 * ((qc / _P0_PA + 1.0) ** (2.0 / 7.0) - 1.0))


@dataclass(frozen=True)
class ModelScheduleConfig:
    """The CAS grid and the switching law (module docstring).

    Attributes:
        step_kt: grid spacing [kt] (> 0).
        steps_below, steps_above: grid points below / above the run's trim CAS (>= 0,
            at least one in all).
        hysteresis_kt: how far past the midpoint between two grid points the filtered CAS
            must go before the model switches [kt] (>= 0, < step_kt / 2).
        filter_time_s: time constant of the first-order low-pass on the measured CAS [s]
            (>= 0; 0: none).
    """

    step_kt: float = 10.0
    steps_below: int = 4
    steps_above: int = 1
    hysteresis_kt: float = 2.0
    filter_time_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("step_kt", "hysteresis_kt", "filter_time_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"ModelScheduleConfig.{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.step_kt <= 0:
            raise ConfigError(f"ModelScheduleConfig.step_kt must be > 0, got {self.step_kt!r}")
        if self.hysteresis_kt >= self.step_kt / 2:
            raise ConfigError(
                f"ModelScheduleConfig.hysteresis_kt must be < step_kt / 2 = {self.step_kt / 2:g}, "
                f"got {self.hysteresis_kt!r}"
            )
        for name in ("steps_below", "steps_above"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"ModelScheduleConfig.{name} must be an integer >= 0, got {v!r}")
        if self.steps_below + self.steps_above < 1:
            raise ConfigError("ModelScheduleConfig: the grid needs at least one point besides the run's")

    def grid_kt(self, cas_kt: float) -> tuple[float, ...]:
        """The grid's CAS values [kt] around ``cas_kt``, ascending."""
        return tuple(cas_kt + self.step_kt * k for k in range(-self.steps_below, self.steps_above + 1))


@dataclass(frozen=True)
class GridModel:
    """One grid point: its linearization and the known-throttle drift of flying it.

    Attributes:
        cas_kt: the grid point's CAS [kt].
        model: :class:`trim.linearize.LinearModel` at (run altitude, cas_kt).
        drift_per_s: ``B_throttle (throttle_run - throttle_trim)`` over the model's full
            states ``q, V, alpha, theta, h`` [state units / s] (zeros at the run's point).
    """

    cas_kt: float
    model: Any
    drift_per_s: NDArray[np.float64]


@dataclass(frozen=True)
class ModelSchedule:
    """The grid the controller switches on (built by :func:`build_model_schedule`).

    Attributes:
        config: the grid and switching law.
        points: ascending in CAS.
        base_index: the index of the run's own point (its model is the run's model).
    """

    config: ModelScheduleConfig
    points: tuple[GridModel, ...]
    base_index: int

    def as_dict(self) -> dict[str, Any]:
        """For a run's metadata."""
        return {
            **dataclasses.asdict(self.config),
            "grid_kt": [p.cas_kt for p in self.points],
            "base_kt": self.points[self.base_index].cas_kt,
        }


def build_model_schedule(model: Any, config: ModelScheduleConfig | None = None) -> ModelSchedule:
    """Trim and linearize the grid around ``model``'s flight point (JSBSim, ~1 s a point).

    ``model`` (the run's :class:`trim.linearize.LinearModel`) is the grid's point at the
    run's CAS. Raises :class:`ftmpc.errors.ConfigError` naming a grid point that does not trim.
    """
    from aircraft.errors import PlantError, TrimError
    from aircraft.jsbsim_plant import JSBSimAircraft
    from trim import linearize

    cfg = config or ModelScheduleConfig()
    op = model.operating_point
    fp = op.flight_point
    throttle = float(op.throttle)
    grid = cfg.grid_kt(fp.cas_kt)
    points = []
    for cas in grid:
        if cas == fp.cas_kt:
            points.append(GridModel(cas, model, np.zeros(len(LONGITUDINAL_STATES))))
            continue
        point = FlightPoint(fp.altitude_ft, cas)
        try:
            m = linearize(point)
            ac = JSBSimAircraft()
            ac.trim(point)
            lin = ac.jsbsim_linearization()
        except (PlantError, TrimError) as exc:
            raise ConfigError(f"model schedule: grid point {point} does not trim: {exc}") from exc
        inputs = list(cast(Sequence[str], lin["inputs"]))
        states = list(cast(Sequence[str], lin["states"]))
        col = np.asarray(lin["B"], dtype=float)[:, inputs.index("ThtlCmd")]
        names = {"q": "Q", "V": "Vt", "alpha": "Alpha", "theta": "Theta", "h": "Alt"}
        rows = [states.index(names[s]) for s in LONGITUDINAL_STATES]
        drift = col[rows] * (throttle - float(m.operating_point.throttle))
        points.append(GridModel(cas, m, drift))
    return ModelSchedule(cfg, tuple(points), grid.index(fp.cas_kt))


class CasScheduler:
    """Which grid point is active: low-passed measured CAS, nearest point with hysteresis.

    Inspectable: :attr:`active` (index), :attr:`cas_filtered_kt`.
    """

    def __init__(
        self, grid_kt: Sequence[float], base_index: int, config: ModelScheduleConfig, ts_s: float
    ) -> None:
        self.grid = tuple(float(c) for c in grid_kt)
        self.config = config
        self.active = base_index
        self.cas_filtered_kt: float | None = None
        tau = config.filter_time_s
        self._a = 1.0 if tau == 0 else 1.0 - math.exp(-ts_s / tau)

    def update(self, cas_kt: float) -> int:
        """Feed one measured CAS [kt]; return the active index (maybe new)."""
        if self.cas_filtered_kt is None or not math.isfinite(self.cas_filtered_kt):
            self.cas_filtered_kt = cas_kt
        else:
            self.cas_filtered_kt += self._a * (cas_kt - self.cas_filtered_kt)
        c = self.cas_filtered_kt
        j = self.active
        near = min(range(len(self.grid)), key=lambda k: abs(c - self.grid[k]))
        if near != j and abs(c - self.grid[j]) > abs(c - self.grid[near]) + 2 * self.config.hysteresis_kt:
            self.active = near
        return self.active


def map_estimator_state(
    state: EstimatorState,
    trim_from: Any,
    trim_to: Any,
    full_states: Sequence[str],
    kept: Sequence[int],
) -> EstimatorState:
    """``state`` (deviations from ``trim_from``) re-referred to ``trim_to`` (both
    :class:`ftmpc.prediction.TrimValues`): the same absolute values, bumpless."""
    s_el = np.asarray(trim_from.delta_deg) - np.asarray(trim_to.delta_deg)
    idx = [LONGITUDINAL_STATES.index(s) for s in full_states]
    s_ac = (np.asarray(trim_from.longitudinal()) - np.asarray(trim_to.longitudinal()))[idx]
    x_el_post = state.x_el_post.copy()
    x_el_post[0::3] += s_el
    el_hist = state.el_hist.copy()
    el_hist[:, 0::3] += s_el
    u_hist = state.u_hist + s_el
    x_init_prev = state.x_init_prev
    if x_init_prev is not None:
        x_init_prev = x_init_prev.copy()
        nk = len(kept)
        x_init_prev[:nk] += s_ac[list(kept)]
        x_init_prev[nk : nk + 3 * len(s_el) : 3] += s_el
    x_ac_prev = None if state.x_ac_prev is None else state.x_ac_prev + s_ac
    return dataclasses.replace(
        state,
        x_el_post=x_el_post,
        el_hist=el_hist,
        u_hist=u_hist,
        x_init_prev=x_init_prev,
        x_ac_prev=x_ac_prev,
    )


__all__ = [
    "CasScheduler",
    "GridModel",
    "ModelSchedule",
    "ModelScheduleConfig",
    "build_model_schedule",
    "cas_from_tas_kt",
    "map_estimator_state",
]
