"""The nonlinear plant: the derived A320 in JSBSim 1.3.3. The only module importing jsbsim.

:class:`JSBSimAircraft` owns one fresh ``FGFDMExec`` (NOTES-jsbsim: instances are not
reusable bit for bit): it loads ``aircraft/A320-split`` with the wheel's engines, validates
every property we write, trims, and exposes what :mod:`trim` needs to linearize (state
set through ``ic/...``, derivatives, JSBSim's own ``FGLinearization``).
:class:`JSBSimPlant` is the closed loop's plant on top of it (frame loop in
:class:`aircraft.plant.Plant`).

Thrust is held at its trim value for the whole run unless the autothrust acts (at
12,500 ft / 335 kt CAS the A320 trims at ~0.95 throttle, so there is little margin to hold
speed in a pull-up anyway). The lateral hold, yaw damper and autothrust are JSBSim FCS
components (:mod:`aircraft.fcs`), switched once at start-up from ``PlantConfig.fcs``.

A step with no fault due runs in the compiled kernel ``aircraft._kernels.plant`` when it is
built (:meth:`JSBSimPlant.step`): it is handed this module's bound node accessors and
``fdm.run`` (it imports no JSBSim) and gives the Python path's bits.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aircraft import _kernels, fcs
from aircraft.errors import PlantError, TrimError
from aircraft.flight_point import FlightPoint, OperatingPoint
from aircraft.parameters import FRAME_DT_S, FRAMES_PER_STEP, SURFACES
from aircraft.paths import AIRCRAFT_DIR, MODEL_NAME, jsbsim_root
from aircraft.plant import TURBULENCE_LEVELS, Plant, PlantConfig, _Extras, jsbsim_seed
from aircraft.sensors import NOISE_BLOCK_FRAMES
from aircraft.signals import Measurement, PlantOutput, TrueState

os.environ.setdefault("JSBSIM_DEBUG", "0")
import jsbsim

from aircraft.build_model import TRIM_SCALE_DEG

_K = _kernels.load("plant")
"""The compiled fast step (``aircraft/_kernels/plant.pyx``), or None: the Python path."""

_TRIM_RESIDUAL_LIMITS = {"udot": 1e-2, "wdot": 1e-2, "qdot": 1e-3}
"""Largest residual accelerations [ft/s^2, ft/s^2, rad/s^2] accepted from a trim."""

_READ = (
    "velocities/q-rad_sec",
    "velocities/vt-fps",
    "aero/alpha-rad",
    "attitude/theta-rad",
    "position/h-sl-ft",
    "accelerations/Nz",
    *(f"fcs/elevator-{s}/pos-deg" for s in SURFACES),
)
_WRITTEN = (
    *(f"fcs/elevator-{s}/{leaf}" for s in SURFACES for leaf in ("cmd-deg", "lower-deg", "upper-deg")),
    "fcs/pitch-trim-cmd-norm",
    "fcs/elevator-cmd-norm",
    "fcs/throttle-cmd-norm[0]",
    "fcs/throttle-cmd-norm[1]",
    "propulsion/engine[0]/set-running",
    "propulsion/engine[1]/set-running",
    "ic/h-sl-ft",
    "ic/vc-kts",
    "ic/gamma-deg",
    "ic/phi-deg",
    "ic/beta-deg",
    "ic/psi-true-deg",
    "ic/vt-fps",
    "ic/alpha-rad",
    "ic/theta-rad",
    "ic/q-rad_sec",
    "ic/p-rad_sec",
    "ic/r-rad_sec",
    "atmosphere/turb-type",
    "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps",
    "atmosphere/turbulence/milspec/severity",
    "simulation/randomseed",
    *fcs.WRITTEN,
)


class _Silent(jsbsim.FGLogger):
    """Keeps JSBSim's banner and trim chatter off stdout (messages are dropped)."""

    def set_level(self, level: object) -> None:
        pass

    def message(self, message: str) -> None:
        pass

    def flush(self) -> None:
        pass

    def format(self, fmt: object) -> None:
        pass

    def file_location(self, filename: str, line: int) -> None:
        pass


jsbsim.set_logger(_Silent())


@dataclass(frozen=True)
class Derivatives:
    """Time derivatives of the longitudinal states and the load factor at one state."""

    qdot: float  # [rad/s^2]
    vdot: float  # [ft/s^2]
    alphadot: float  # [rad/s]
    thetadot: float  # [rad/s]
    hdot: float  # [ft/s]
    nz: float  # [g]


class JSBSimAircraft:
    """A fresh JSBSim instance of the derived A320, trimmed at a flight point."""

    def __init__(self, *, turbulence: str = "none", seed: int = 0) -> None:
        root = jsbsim_root()
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(AIRCRAFT_DIR))
        fdm.set_engine_path(str(root / "engine"))
        fdm.set_systems_path(str(root / "systems"))
        # dt before load_model: components cache it at load (NOTES-jsbsim), and the
        # actuator matrices in the XML are for exactly this frame.
        fdm.set_dt(FRAME_DT_S)
        if not fdm.load_model(MODEL_NAME):
            raise PlantError(f"JSBSim could not load {MODEL_NAME} from {AIRCRAFT_DIR}")
        self.fdm = fdm
        self._pm = fdm.get_property_manager()
        missing = [p for p in (*_WRITTEN, *_READ, *fcs.READ) if not self._pm.hasNode(p)]
        if missing:
            raise PlantError(f"properties missing from the JSBSim model: {missing}")
        self._nodes = {p: self._node(p) for p in (*_WRITTEN, *_READ)}
        self._read_nodes = [self._nodes[p] for p in _READ]
        self._cmd_nodes = [self._nodes[f"fcs/elevator-{s}/cmd-deg"] for s in SURFACES]
        self._lo_nodes = [self._nodes[f"fcs/elevator-{s}/lower-deg"] for s in SURFACES]
        self._hi_nodes = [self._nodes[f"fcs/elevator-{s}/upper-deg"] for s in SURFACES]
        self._rate_nodes = [self._node(f"fcs/elevator-{s}/rate-dps") for s in SURFACES]
        level = TURBULENCE_LEVELS.get(turbulence)
        if level is None:
            raise PlantError(f"unknown turbulence level {turbulence!r}")
        self.set("simulation/randomseed", float(jsbsim_seed(seed)))  # 0 != 1 (plant.py)
        if level[0] > 0:
            self.set("atmosphere/turb-type", 3.0)
            self.set("atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps", level[0])
            self.set("atmosphere/turbulence/milspec/severity", float(level[1]))
        self.operating_point: OperatingPoint | None = None

    # --- properties ----------------------------------------------------------------------
    def _node(self, name: str) -> jsbsim.FGPropertyNode:
        node = self._pm.get_node(name)
        if node is None:
            raise PlantError(f"no JSBSim property named {name!r}")
        return node

    def set(self, name: str, value: float) -> None:
        """Write a property we declared (others raise: JSBSim would silently create them)."""
        node = self._nodes.get(name)
        if node is None:
            raise PlantError(
                f"refusing to write undeclared JSBSim property {name!r} "
                "(JSBSim silently creates misspelled properties)"
            )
        node.set_double_value(float(value))

    def get(self, name: str) -> float:
        """Read any property; an unknown name raises :class:`PlantError` naming it."""
        node = self._nodes.get(name) or self._node(name)
        return float(node.get_double_value())

    # --- trim ----------------------------------------------------------------------------
    def trim(self, point: FlightPoint) -> OperatingPoint:
        """Full trim (JSBSim mode 1) at ``point``, wings level, zero flight-path angle.

        The trim drives ``fcs/pitch-trim-cmd-norm``; afterwards it is folded into the four
        surface commands (same total input, so nothing moves) and the throttle stays put.

        Raises:
            TrimError: naming the flight point, if JSBSim fails or the residuals are large.
        """
        for name, value in (
            ("ic/h-sl-ft", point.altitude_ft),
            ("ic/vc-kts", point.cas_kt),
            ("ic/gamma-deg", 0.0),
            ("ic/phi-deg", 0.0),
            ("ic/beta-deg", 0.0),
            ("ic/psi-true-deg", 0.0),
        ):
            self.set(name, value)
        self.fdm.run_ic()
        for i in (0, 1):
            self.set(f"propulsion/engine[{i}]/set-running", 1.0)
            self.set(f"fcs/throttle-cmd-norm[{i}]", 0.9)
        self.fdm.run_ic()
        try:
            # Through FGFDMExec.__setitem__, which turns JSBSim's C++ TrimFailureException
            # into jsbsim.TrimFailureError (a raw property-node write would abort the process).
            self.fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as exc:
            raise TrimError(f"trim failed at {point}: {exc}") from None
        residuals = {
            "udot": self.get("accelerations/udot-ft_sec2"),
            "wdot": self.get("accelerations/wdot-ft_sec2"),
            "qdot": self.get("accelerations/qdot-rad_sec2"),
        }
        bad = {k: v for k, v in residuals.items() if not abs(v) <= _TRIM_RESIDUAL_LIMITS[k]}
        throttle = self.get("fcs/throttle-cmd-norm[0]")
        if bad or not 0.0 <= throttle <= 1.0:
            raise TrimError(
                f"trim failed at {point}: residual accelerations {bad or residuals}, throttle {throttle:.3f}"
            )
        trim_norm = self.get("fcs/pitch-trim-cmd-norm")
        delta = trim_norm * TRIM_SCALE_DEG
        for node in self._cmd_nodes:
            node.set_double_value(delta)
        self.set("fcs/pitch-trim-cmd-norm", 0.0)
        positions = {s: self.get(f"fcs/elevator-{s}/pos-deg") for s in SURFACES}
        if any(abs(p - delta) > 1e-9 for p in positions.values()):
            raise TrimError(f"trim at {point}: trimmed elevator {delta:.2f} deg is beyond travel")
        self.operating_point = OperatingPoint(
            flight_point=point,
            vt_fps=self.get("velocities/vt-fps"),
            alpha_rad=self.get("aero/alpha-rad"),
            theta_rad=self.get("attitude/theta-rad"),
            h_ft=self.get("position/h-sl-ft"),
            throttle=throttle,
            elevator_deg=positions,
            nz_g=self.get("accelerations/Nz"),
            mach=self.get("velocities/mach"),
            residuals=residuals,
        )
        return self.operating_point

    # --- what trim/ needs to linearize ---------------------------------------------------
    def derivatives_at(self, x: NDArray[np.float64], delta_deg: NDArray[np.float64]) -> Derivatives:
        """Derivatives at longitudinal state ``x = [q, V, alpha, theta, h]`` and positions.

        The state is set through ``ic/...`` and evaluated by ``run_ic()`` (integration
        suspended, so the actuators pass the command straight to the position). ``run_ic``
        runs twice so that ``aero/alphadot-rad_sec`` (used by ``Cmadot``) is that of this
        state and not of the previous one. Throttle stays at its trim value.
        """
        if self.operating_point is None:
            raise PlantError("derivatives_at needs a trimmed aircraft (call trim first)")
        q, vt, alpha, theta, h = (float(v) for v in x)
        for name, value in (
            ("ic/h-sl-ft", h),
            ("ic/vt-fps", vt),
            ("ic/alpha-rad", alpha),
            ("ic/theta-rad", theta),
            ("ic/q-rad_sec", q),
            ("ic/p-rad_sec", 0.0),
            ("ic/r-rad_sec", 0.0),
            ("ic/beta-deg", 0.0),
            ("ic/phi-deg", 0.0),
        ):
            self.set(name, value)
        for node, d in zip(self._cmd_nodes, delta_deg, strict=True):
            node.set_double_value(float(d))
        self.fdm.run_ic()
        self.fdm.run_ic()
        u = self.get("velocities/u-fps")
        w = self.get("velocities/w-fps")
        udot = self.get("accelerations/udot-ft_sec2")
        wdot = self.get("accelerations/wdot-ft_sec2")
        v2 = u * u + w * w
        return Derivatives(
            qdot=self.get("accelerations/qdot-rad_sec2"),
            vdot=(u * udot + w * wdot) / math.sqrt(v2),
            alphadot=(u * wdot - w * udot) / v2,
            thetadot=self.get("velocities/q-rad_sec"),
            hdot=self.get("velocities/h-dot-fps"),
            nz=self.get("accelerations/Nz"),
        )

    def jsbsim_linearization(self) -> dict[str, object]:
        """JSBSim's own ``FGLinearization`` at the current trim (12 states, 4 stock inputs).

        Its ``DeCmd`` input is ``fcs/elevator-cmd-norm``, which moves all four surfaces by
        ``TRIM_SCALE_DEG`` degrees per unit (see :mod:`aircraft.build_model`).
        """
        lin = jsbsim.FGLinearization(self.fdm)
        return {
            "A": np.array(lin.system_matrix),
            "B": np.array(lin.input_matrix),
            "C": np.array(lin.output_matrix),
            "D": np.array(lin.feedforward_matrix),
            "states": tuple(lin.x_names),
            "inputs": tuple(lin.u_names),
            "outputs": tuple(lin.y_names),
            "elevator_deg_per_unit": TRIM_SCALE_DEG,
        }


class JSBSimPlant(Plant):
    """The nonlinear plant for one run: a fresh, trimmed :class:`JSBSimAircraft`."""

    kind = "jsbsim"
    _reading_has_positions = True  # _READ ends with the four position nodes

    def __init__(self, config: PlantConfig, *, log_frames: bool = False) -> None:
        self.aircraft = JSBSimAircraft(turbulence=config.turbulence, seed=config.turbulence_seed)
        op = self.aircraft.trim(config.flight_point)
        for name, value in config.fcs.properties().items():
            self.aircraft.set(name, value)
        self.aircraft.set(fcs.AT_CAS_REF, self.aircraft.get("velocities/vc-kts"))
        self._cas = self.aircraft._node("velocities/vc-kts")
        self._phi = self.aircraft._node("attitude/phi-rad")
        self._fcs_nodes = [self.aircraft._node(p) for p in fcs.READ[:4]]
        # What truth() reads besides the reading (rates, CAS, phi, aileron, rudder,
        # throttle, beta), and both in one pass at the end of a step (_reading_and_extras)
        self._extra_nodes = [*self.aircraft._rate_nodes, self._cas, self._phi, *self._fcs_nodes]
        self._all_nodes = [*self.aircraft._read_nodes, *self._extra_nodes]
        self._fdm_run = self.aircraft.fdm.run
        super().__init__(config, op, log_frames=log_frames)
        self._kernel = None
        if _K is not None and not log_frames:
            try:
                kernel = _K.JSBSimStep(
                    [n.set_double_value for n in self.aircraft._cmd_nodes],
                    self._fdm_run,
                    [n.get_double_value for n in self._all_nodes],
                    self.sensors,
                    self._segments,
                    NOISE_BLOCK_FRAMES,
                    np.empty,
                )
                kernel.bind(self._n_frames, FRAMES_PER_STEP, FRAME_DT_S, Measurement, TrueState, PlantOutput)
                self._kernel = kernel
            except _kernels.KernelLimitError:  # beyond the kernel's limits (a delay line over
                self._kernel = None  # 4096 frames; output classes of other fields than it
                # fills, review B9): the Python step, which has none (B6, C1)

    def step(self, command_deg: NDArray[np.float64]) -> PlantOutput:
        """:meth:`Plant.step`; a step in which no fault is due runs in the compiled kernel
        when it is built (the same bits: ``tests/test_plant_kernel.py``). Anything else --
        a fault due, a bad command, the end of the run, no kernel -- runs
        :meth:`Plant.step` (which raises the errors)."""
        k = self._kernel
        out = None if k is None else k.output_step(self, command_deg)
        if out is None:
            return super().step(command_deg)
        if type(out) is tuple:  # the run is over: the state and the errors of Plant.step
            code, frame, reading, extras = out
            if reading is not None:  # the step's last reading, as _take_reading keeps it
                self._last_reading = reading
                self._last_reading_frame = frame if code == 2 else self.sensors._frame
            self._last_extras = None if extras is None else _extras_of(extras)
            if code == 1:
                raise PlantError(f"JSBSim stopped at t={self.t:.2f} s")
            raise PlantError(f"the plant diverged (non-finite state) at t={self.t:.2f} s")
        return out

    def _reading(self) -> NDArray[np.float64]:
        return np.array([n.get_double_value() for n in self.aircraft._read_nodes])

    def _surface_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        a = self.aircraft
        pos = np.array([n.get_double_value() for n in a._read_nodes[6:]])
        rate = np.array([n.get_double_value() for n in a._rate_nodes])
        return pos, rate

    def _surface_rates(self) -> NDArray[np.float64]:
        return np.array([n.get_double_value() for n in self.aircraft._rate_nodes])

    def _set_command(self, command_deg: NDArray[np.float64]) -> None:
        for node, c in zip(self.aircraft._cmd_nodes, command_deg.tolist(), strict=True):
            node.set_double_value(c)

    def _set_travel(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
        a = self.aircraft
        for lo_node, hi_node, lo, hi in zip(a._lo_nodes, a._hi_nodes, lower, upper, strict=True):
            lo_node.set_double_value(float(lo))
            hi_node.set_double_value(float(hi))

    def _run_frame(self) -> None:
        if not self._fdm_run():
            raise PlantError(f"JSBSim stopped at t={self.t:.2f} s")

    def _run_frames(self, n: int) -> None:
        run, frame = self._fdm_run, self.frame
        for i in range(n):
            if not run():
                self.frame = frame + i
                # the extras read with the last reading are not the nodes' values now (JSBSim
                # ran since): truth() reads them anew, on this path as on the kernel's (B5)
                self._last_extras = None
                raise PlantError(f"JSBSim stopped at t={self.t:.2f} s")
        self.frame = frame + n

    def _reading_and_extras(self) -> tuple[NDArray[np.float64], _Extras | None]:
        v = [n.get_double_value() for n in self._all_nodes]
        # _READ's 10 values, then as _extras (the same node values, read in one pass)
        return np.array(v[:10]), _extras_of(v[10:])

    def _extras(self) -> _Extras:
        return _extras_of([n.get_double_value() for n in self._extra_nodes])

    def _extra_truth(self) -> tuple[float, float]:
        return self._cas.get_double_value(), self._phi.get_double_value()

    def _fcs_truth(self) -> tuple[float, float, float, float]:
        ail, rud, thr, beta = [n.get_double_value() for n in self._fcs_nodes]
        return beta, ail, rud, thr


def _extras_of(v: list[float]) -> _Extras:
    """``_extra_nodes``' values (4 rates, cas, phi, aileron, rudder, throttle, beta) as the
    plant's extras (position None: the reading's)."""
    return None, np.array(v[:4]), v[4], v[5], v[9], v[6], v[7], v[8]
