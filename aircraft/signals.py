"""Signals that cross the plant/controller boundary: measurements and true state.

Units (used everywhere in the package): q [rad/s], V true airspeed [ft/s], alpha [rad],
theta [rad], h altitude [ft], nz [g] (specific force at the CG along body -z over g0,
positive up, ~1 in level flight: JSBSim ``accelerations/Nz``), delta surface positions
[deg] in the order of :data:`aircraft.parameters.SURFACES`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

LONGITUDINAL_STATES: Final[tuple[str, ...]] = ("q", "V", "alpha", "theta", "h")
"""Longitudinal rigid-body states, in vector order (units in the module docstring)."""

SENSOR_CHANNELS: Final[tuple[str, ...]] = ("q", "V", "alpha", "theta", "h", "nz", "delta")
"""Sensor channels; ``delta`` is the four surface-position sensors (one delay for all)."""


@dataclass(frozen=True)
class Measurement:
    """What the sensors deliver at time ``t`` (each channel delayed by its own delay).

    Attributes:
        t: time at which the measurement is available [s].
        q, V, alpha, theta, h, nz: see the module docstring for units.
        delta: measured surface positions [deg], shape (4,).
    """

    t: float
    q: float
    V: float
    alpha: float
    theta: float
    h: float
    nz: float
    delta: NDArray[np.float64]

    def longitudinal(self) -> NDArray[np.float64]:
        """``[q, V, alpha, theta, h]`` as an array."""
        return np.array([self.q, self.V, self.alpha, self.theta, self.h])


@dataclass(frozen=True)
class TrueState:
    """The plant's true (undelayed, noiseless) state at time ``t``.

    Attributes:
        t: simulation time [s].
        q, V, alpha, theta, h, nz: as in :class:`Measurement`.
        delta: true surface positions [deg], shape (4,).
        delta_rate: true surface rates [deg/s], shape (4,).
        command: surface commands in force [deg], shape (4,).
        cas_kt: calibrated airspeed [kt].
        phi: bank angle [rad] (left/right asymmetry rolls the aircraft).
        lower_deg, upper_deg: the travel each surface has now (faults shrink it) [deg].
        beta: sideslip [rad] (0 on the linear plant, which has no lateral axes).
        aileron_deg: roll-effective (left) aileron [deg], positive rolling right: what the
            lateral hold (:mod:`aircraft.fcs`) spends holding wings level.
        rudder_deg: rudder [deg] (positive trailing edge left, JSBSim's convention).
        throttle: throttle position of engine 1 [-] (the trim value unless autothrust acts).
    """

    t: float
    q: float
    V: float
    alpha: float
    theta: float
    h: float
    nz: float
    delta: NDArray[np.float64]
    delta_rate: NDArray[np.float64]
    command: NDArray[np.float64]
    cas_kt: float
    phi: float
    lower_deg: NDArray[np.float64]
    upper_deg: NDArray[np.float64]
    beta: float = 0.0
    aileron_deg: float = 0.0
    rudder_deg: float = 0.0
    throttle: float = 0.0


@dataclass(frozen=True)
class PlantOutput:
    """Result of one controller period of the plant."""

    measurement: Measurement
    truth: TrueState


_new = object.__new__


def measurement(
    t: float, q: float, V: float, alpha: float, theta: float, h: float, nz: float, delta: NDArray[np.float64]
) -> Measurement:
    """``Measurement(t, q, V, alpha, theta, h, nz, delta)``, built for the per-step path of
    the plants: the same object (same fields, equality, repr), without the frozen
    dataclass's ``object.__setattr__`` per field (~0.3 us a field; the instance is filled
    once, here, and stays frozen)."""
    o = _new(Measurement)
    d = o.__dict__
    d["t"] = t
    d["q"] = q
    d["V"] = V
    d["alpha"] = alpha
    d["theta"] = theta
    d["h"] = h
    d["nz"] = nz
    d["delta"] = delta
    return o


def true_state(
    t: float,
    q: float,
    V: float,
    alpha: float,
    theta: float,
    h: float,
    nz: float,
    delta: NDArray[np.float64],
    delta_rate: NDArray[np.float64],
    command: NDArray[np.float64],
    cas_kt: float,
    phi: float,
    lower_deg: NDArray[np.float64],
    upper_deg: NDArray[np.float64],
    beta: float,
    aileron_deg: float,
    rudder_deg: float,
    throttle: float,
) -> TrueState:
    """``TrueState(...)`` with every field given, built like :func:`measurement`: the same
    object without the per-field ``object.__setattr__``."""
    o = _new(TrueState)
    o.__dict__.update(
        t=t,
        q=q,
        V=V,
        alpha=alpha,
        theta=theta,
        h=h,
        nz=nz,
        delta=delta,
        delta_rate=delta_rate,
        command=command,
        cas_kt=cas_kt,
        phi=phi,
        lower_deg=lower_deg,
        upper_deg=upper_deg,
        beta=beta,
        aileron_deg=aileron_deg,
        rudder_deg=rudder_deg,
        throttle=throttle,
    )
    return o


def plant_output(measurement: Measurement, truth: TrueState) -> PlantOutput:
    """``PlantOutput(measurement, truth)``, built like :func:`measurement`."""
    o = _new(PlantOutput)
    d = o.__dict__
    d["measurement"] = measurement
    d["truth"] = truth
    return o
