"""The closed loop: the one place where a plant and the controller meet (Fig. 2).

Per controller period ``k`` (Ts = 0.04 s): the controller receives the (delayed)
measurement available at ``t_k`` and the pilot reference ν(t_k), returns the four surface
commands, which the plant holds for the next four 0.01-s frames. Logging is the loop's
job: every step's true state, measurement, command and controller telemetry go into the
result's time series; plant faults, supervisor transitions and solver fallbacks go into
its events.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import pandas as pd

from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.linear_plant import LinearPlant
from aircraft.parameters import CONTROL_PERIOD_S, FRAMES_PER_STEP, SURFACES
from aircraft.plant import Plant
from aircraft.signals import Measurement
from ftmpc.autopilot import AltitudeHold, AltitudeHoldConfig
from ftmpc.control.mpc import QPCache
from ftmpc.controller import ControllerConfig, DesignCache, FaultTolerantController
from ftmpc.errors import ConfigError
from ftmpc.results import Event, RunResult
from ftmpc.scenarios import Scenario, get_scenario
from trim import LinearModel, linearize

PLANTS = ("jsbsim", "linear")


class ControllerStep(Protocol):
    """What a controller returns each period."""

    command_deg: np.ndarray
    telemetry: dict[str, Any]
    events: list[Event]


class Controller(Protocol):
    """A controller: measurement and reference in, commands and telemetry out."""

    def step(self, measurement: Measurement, nu_g: float) -> ControllerStep: ...


def make_plant(kind: str, scenario: Scenario, model: LinearModel | None = None) -> Plant:
    """A fresh plant of ``kind`` for ``scenario`` (the linear one needs ``model``)."""
    config = scenario.plant_config()
    if kind == "jsbsim":
        return JSBSimPlant(config)
    if kind == "linear":
        model = model or linearize(scenario.flight_point)
        return LinearPlant(config, model.continuous, model.operating_point)
    raise ConfigError(f"unknown plant {kind!r}; expected one of {', '.join(PLANTS)}")


def simulate(
    *,
    scenario: Scenario,
    plant: Plant,
    controller: Controller,
    meta: dict[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """Run ``controller`` on ``plant`` for the scenario's duration and record everything.

    With ``scenario.altitude_hold`` the autopilot (:mod:`ftmpc.autopilot`) turns the
    measurement into ν, adding the reference's departure from trim (the doublets).
    """
    n_steps = round(scenario.duration_s / CONTROL_PERIOD_S)
    nz_trim = plant.operating_point.nz_g
    autopilot = (
        AltitudeHold(
            AltitudeHoldConfig(),
            h_ref_ft=plant.operating_point.h_ft,
            nz_trim_g=nz_trim,
            nz_limits_g=scenario.nz_limits_g,
            ts_s=CONTROL_PERIOD_S,
        )
        if scenario.altitude_hold
        else None
    )
    log = _SeriesLog()
    telemetry: list[dict[str, Any]] = []
    events: list[Event] = []
    out = plant.output()
    perf_counter = time.perf_counter
    wall0 = perf_counter()
    for k in range(n_steps):
        t = out.truth.t
        nu = scenario.reference.nz(t, nz_trim)
        if autopilot is not None:
            nu = autopilot.step(out.measurement, nu - nz_trim)
        tic = perf_counter()
        step = controller.step(out.measurement, nu)
        step_ms = 1e3 * (perf_counter() - tic)
        if step.events:
            events.extend(step.events)
        log.record(t, nu, out, step.command_deg, step_ms)
        telemetry.append(step.telemetry)
        if k == n_steps - 1:
            break
        out = plant.step(step.command_deg)
        if progress is not None:
            progress(k + 1, n_steps)
    wall = perf_counter() - wall0
    for fe in plant.fault_events:
        events.append(
            Event(
                fe.t,
                fe.surface,
                f"fault_{fe.kind}",
                f"delta_f_deg={fe.delta_f_deg:.4f}" + (f" side={fe.side}" if fe.side else ""),
            )
        )
    events.sort(key=lambda e: e.t)  # stable: same-time events keep their causal order
    series = log.frame(telemetry)
    info = {
        "scenario": scenario.name,
        "plant": plant.kind,
        "ts": CONTROL_PERIOD_S,
        "frames_per_step": FRAMES_PER_STEP,
        "duration_s": scenario.duration_s,
        "nz_limits_g": list(scenario.nz_limits_g),
        "nz_trim_g": nz_trim,
        "operating_point": plant.operating_point.as_dict(),
        "turbulence": scenario.turbulence,
        "seed": scenario.seed,
        "wall_time_s": wall,
        "real_time_factor": scenario.duration_s / wall if wall > 0 else math.inf,
        "faults": [
            {
                "surface": f.surface,
                "kind": f.kind.value,
                "t_start_s": f.t_start_s,
                "t_end_s": f.t_end_s,
                "side": f.side,
            }
            for f in scenario.faults.faults
        ],
        "sensor_delays_frames": dict(scenario.sensors.delays_frames),
        "fcs": {
            "lateral_hold": scenario.lateral_hold,
            "yaw_damper": scenario.yaw_damper,
            "autothrust": scenario.autothrust,
            "altitude_hold": scenario.altitude_hold,
            "plant_side_acts": plant.kind == "jsbsim",
        },
        **(meta or {}),
    }
    return RunResult(series, events, info)


_SCALARS = (
    "t",
    "nz_ref",
    "nz_true",
    "nz_meas",
    "cas_kt",
    "h_ft",
    "alpha_deg",
    "theta_deg",
    "q_dps",
    "phi_deg",
    "vt_fps",
    "step_ms",
    "beta_deg",
    "aileron_deg",
    "rudder_deg",
    "throttle",
)
_PER_SURFACE = ("cmd", "pos", "pos_meas", "travel_lower", "travel_upper")
_DEGREES = ("alpha_deg", "theta_deg", "q_dps", "phi_deg", "beta_deg")
_FLOAT = {float}


class _SeriesLog:
    """The plant side of the time series (one row per controller period), kept as the
    step's own values and arrays and turned into columns once at the end.

    Columns and values are what a per-step row dict ``t, nz_ref, nz_true, nz_meas, cas_kt,
    h_ft, alpha_deg, theta_deg, q_dps, phi_deg, vt_fps, step_ms, beta_deg, aileron_deg,
    rudder_deg, throttle`` (the FCS around the pitch channel) then per surface ``cmd_,
    pos_, pos_meas_, travel_lower_, travel_upper_`` would give, followed by the
    controller's telemetry.
    """

    def __init__(self) -> None:
        self.scalars: list[tuple[float, ...]] = []
        self.arrays: list[np.ndarray] = []

    def record(self, t: float, nu: float, out: Any, command: np.ndarray, step_ms: float) -> None:
        tr, m = out.truth, out.measurement
        # angles in rad here, converted to deg (np.degrees = math.degrees, bit for bit) in frame()
        self.scalars.append(
            (
                round(t, 6),
                nu,
                tr.nz,
                m.nz,
                tr.cas_kt,
                tr.h,
                tr.alpha,
                tr.theta,
                tr.q,
                tr.phi,
                tr.V,
                step_ms,
                tr.beta,
                tr.aileron_deg,
                tr.rudder_deg,
                tr.throttle,
            )
        )
        # The plant's arrays are its own per step (Plant.truth, SensorBank.measure); the
        # command is copied (a controller may reuse its array). Kept flat, in _PER_SURFACE
        # order: frame() concatenates them once.
        self.arrays.extend((np.array(command, dtype=float), tr.delta, m.delta, tr.lower_deg, tr.upper_deg))

    def frame(self, telemetry: list[dict[str, Any]]) -> pd.DataFrame:
        n = len(self.scalars)
        scalars = np.array(self.scalars, dtype=float).reshape(n, len(_SCALARS))
        # (np.concatenate copies the values as they are: the same bits as np.array of the
        # nested rows, in half the time)
        surfaces = (np.concatenate(self.arrays, dtype=float) if self.arrays else np.empty(0)).reshape(
            n, len(_PER_SURFACE), len(SURFACES)
        )
        data: dict[str, Any] = {}
        for j, name in enumerate(_SCALARS):
            col = scalars[:, j]
            # np.degrees multiplies by the same constant as math.degrees (180 / pi): same bits
            data[name] = np.degrees(col) if name in _DEGREES else col
        for i, s in enumerate(SURFACES):
            for j, prefix in enumerate(_PER_SURFACE):
                data[f"{prefix}_{s}"] = surfaces[:, j, i]
        keys = tuple(telemetry[0]) if telemetry else ()
        if all(map(keys.__eq__, map(tuple, telemetry))):  # every step has the keys, in order
            # one transpose of the rows' values (in key order) instead of a lookup per cell
            columns = zip(*map(dict.values, telemetry), strict=True) if keys else ()
            for key, column in zip(keys, columns, strict=True):
                # a key the plant side also has is overwritten (as dict.update); a column of
                # Python floats goes in as the float64 array pandas would infer from it
                data[key] = (
                    np.array(column, dtype=float) if set(map(type, column)) == _FLOAT else list(column)
                )
            frame = pd.DataFrame(data)
        else:  # telemetry keys differ between steps: per-row dicts, as pandas aligns them
            plant_cols = pd.DataFrame(data)
            rows = [{**r, **d} for r, d in zip(plant_cols.to_dict("records"), telemetry, strict=True)]
            frame = pd.DataFrame(rows)
        return frame.set_index("t")


def controller_config_for(
    scenario: Scenario, config: ControllerConfig | None = None, baseline: str | None = None
) -> ControllerConfig:
    """``config`` with the scenario's nz limits and (known) sensor delays and position
    noise std filled in (the noise only where the config leaves it None)."""
    cfg = config or ControllerConfig()
    lo, hi = scenario.nz_limits_g
    noise = cfg.position_noise_std_deg
    if noise is None:
        noise = float(scenario.sensors.noise_std.get("delta", 0.0))
    return dataclasses.replace(
        cfg,
        position_noise_std_deg=noise,
        mpc=dataclasses.replace(cfg.mpc, nz_min_g=lo, nz_max_g=hi),
        estimator=dataclasses.replace(cfg.estimator, delays_frames=dict(scenario.sensors.delays_frames)),
        baseline=cfg.baseline if baseline is None else baseline,
    )


def run_scenario(
    scenario: Scenario | str,
    *,
    plant: str = "jsbsim",
    config: ControllerConfig | None = None,
    baseline: str | None = None,
    model: LinearModel | None = None,
    progress: Callable[[int, int], None] | None = None,
    qp_cache: QPCache | None = None,
    design_cache: DesignCache | None = None,
) -> RunResult:
    """Run one scenario closed loop on the JSBSim or the linear plant.

    The controller's prediction model is the linearization at the scenario's flight point
    (``model``, computed if not given), on either plant. ``qp_cache``: where the MPC takes
    its QP from (:class:`~ftmpc.control.mpc.QPCache`; campaigns reuse one per process).
    ``design_cache``: where the controller takes its diagnosis design, prediction model and
    estimator from (:class:`~ftmpc.controller.DesignCache`; campaigns reuse one per process;
    the same designs, bit for bit).
    """
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    if plant not in PLANTS:
        raise ConfigError(f"unknown plant {plant!r}; expected one of {', '.join(PLANTS)}")
    model = model or linearize(scenario.flight_point)
    cfg = controller_config_for(scenario, config, baseline)
    the_plant = make_plant(plant, scenario, model)
    grid = None
    if cfg.model_schedule is not None:  # the grid of linearizations (ftmpc.control.model_schedule)
        from ftmpc.control.model_schedule import build_model_schedule

        grid = build_model_schedule(model, cfg.model_schedule)
    controller = FaultTolerantController(
        model, cfg, qp_cache=qp_cache, design_cache=design_cache, model_schedule=grid
    )
    used = controller.config  # after scheduling and the diagnosis design (ftmpc.scheduling)
    meta = {
        "baseline": cfg.baseline,
        "thresholds_deg": list(used.fault_detection.thresholds_deg),
        "gamma_deg": cfg.supervisor.gamma_deg,
        "gamma_per_surface_deg": list(used.supervisor.gammas),
        "alpha_per_surface_deg": [used.supervisor.alpha_of(i) for i in range(len(used.supervisor.gammas))],
        "schedule": None if controller.schedule is None else controller.schedule.as_dict(),
        "tightening": cfg.mpc.tightening,
        "nz_violation_probability": cfg.mpc.nz_violation_probability,
        "nz_first_stage": controller.mpc.problem.nz_first_stage,  # k_0 of (7d)'s nz rows
        **({} if grid is None else {"model_schedule": grid.as_dict()}),
    }
    return simulate(scenario=scenario, plant=the_plant, controller=controller, meta=meta, progress=progress)
