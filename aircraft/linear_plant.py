"""The linear plant: the linearized aircraft with the same actuators, faults and sensors.

Same interface and frame loop as the JSBSim plant (:class:`aircraft.plant.Plant`), so a
scenario runs unchanged on either. Per 0.01-s frame, in JSBSim's order (its ``run()``
integrates the state first, with the accelerations of the previous frame, then runs the
flight controls and the aerodynamics):

    x_{k+1} = Phi x_k + Gamma (delta_k - delta_trim)          (ZOH at 0.01 s)
    delta_{k+1} = actuators(delta_k, command, travel)          (aircraft.actuator)
    nz_{k+1} = nz_trim + C_nz x_{k+1} + D_nz (delta_{k+1} - delta_trim)

The aircraft model is any continuous ``control.StateSpace`` with states
``[q, V, alpha, theta, h]``, inputs the four surface positions [deg] and outputs
``[nz, ...]`` (e.g. :attr:`trim.LinearModel.continuous`); this module does not import
:mod:`trim` so that the dependency runs one way (aircraft <- trim <- ftmpc).
"""

from __future__ import annotations

import math

import control
import numpy as np
from numpy.typing import NDArray

from aircraft.actuator import ActuatorBank
from aircraft.errors import PlantError
from aircraft.flight_point import OperatingPoint
from aircraft.parameters import FRAME_DT_S, PLANT_ACTUATORS, SURFACES
from aircraft.plant import Plant, PlantConfig, nominal_travel

_KT_PER_FPS = 3600.0 / 6076.11549


class LinearPlant(Plant):
    """The linearized aircraft at ``operating_point`` as a plant (no turbulence model)."""

    kind = "linear"

    def __init__(
        self,
        config: PlantConfig,
        aircraft: control.StateSpace,
        operating_point: OperatingPoint,
        *,
        log_frames: bool = False,
    ) -> None:
        if config.turbulence != "none":
            raise PlantError(
                f"the linear plant has no turbulence model; got turbulence={config.turbulence!r}"
            )
        if aircraft.nstates != 5 or aircraft.ninputs != 4 or not aircraft.isctime():
            raise PlantError("LinearPlant needs a continuous 5-state, 4-input aircraft model")
        if config.flight_point != operating_point.flight_point:
            raise PlantError(
                f"the linear model was trimmed at {operating_point.flight_point}, "
                f"the run asks for {config.flight_point}"
            )
        d = control.c2d(aircraft, FRAME_DT_S, method="zoh")
        self._phi = np.asarray(d.A)
        self._gamma = np.asarray(d.B)
        self._c_nz = np.asarray(aircraft.C)[0]
        self._d_nz = np.asarray(aircraft.D)[0]
        self._x0 = np.array(
            [
                0.0,
                operating_point.vt_fps,
                operating_point.alpha_rad,
                operating_point.theta_rad,
                operating_point.h_ft,
            ]
        )
        self._delta_trim = np.array([operating_point.elevator_deg[s] for s in SURFACES])
        self._cas_trim = operating_point.flight_point.cas_kt
        self._cas_per_fps = math.sqrt(_density_ratio(operating_point)) * _KT_PER_FPS
        self.x = np.zeros(5)
        self.actuators = ActuatorBank(PLANT_ACTUATORS)
        self.actuators.reset(self._delta_trim)
        self._lower, self._upper = nominal_travel()
        self._command = self._delta_trim.copy()
        super().__init__(config, operating_point, log_frames=log_frames)

    def _reading(self) -> NDArray[np.float64]:
        delta = self.actuators.x[:, 0]
        nz = self.operating_point.nz_g + self._c_nz @ self.x + self._d_nz @ (delta - self._delta_trim)
        return np.concatenate([self._x0 + self.x, [nz], delta])

    def _surface_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.actuators.x[:, 0].copy(), self.actuators.x[:, 1].copy()

    def _set_command(self, command_deg: NDArray[np.float64]) -> None:
        self._command = command_deg.copy()

    def _set_travel(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
        self._lower, self._upper = lower.copy(), upper.copy()

    def _run_frame(self) -> None:
        delta = self.actuators.x[:, 0]
        self.x = self._phi @ self.x + self._gamma @ (delta - self._delta_trim)
        self.actuators.step(self._command, self._lower, self._upper)

    def _extra_truth(self) -> tuple[float, float]:
        # CAS to first order: the same equivalent-airspeed change as the true airspeed's.
        return self._cas_trim + self._cas_per_fps * self.x[1], 0.0


def _density_ratio(op: OperatingPoint) -> float:
    """sigma = (EAS/TAS)^2 ~ (CAS/TAS)^2 at the operating point (compressibility ignored)."""
    vt_kt = op.vt_fps * _KT_PER_FPS
    return (op.flight_point.cas_kt / vt_kt) ** 2
