"""Trim the derived A320 at a flight point and linearize it (SPEC Section 3).

The linear model is the input the MPC's prediction model (paper eqs. (1), (6)) is built
from. States ``x = [q, V, alpha, theta, h]`` (rad/s, ft/s, rad, rad, ft), inputs the four
surface positions ``delta_li, delta_ri, delta_lo, delta_ro`` [deg], outputs
``[nz, q, V, alpha, theta, h]`` (nz [g]); all as deviations from the operating point.

Derivatives come from central finite differences of the nonlinear JSBSim model about
the trim (:meth:`aircraft.jsbsim_plant.JSBSimAircraft.derivatives_at`). While JSBSim's
integration is suspended the actuators pass their command straight to the position, so
the columns with respect to the per-surface *commands* and *positions* are the same; the
actuator dynamics (eq. (2)) are separate models (:func:`actuator_models`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from numpy.typing import NDArray

from aircraft.flight_point import FlightPoint, OperatingPoint
from aircraft.jsbsim_plant import JSBSimAircraft
from aircraft.parameters import CONTROL_PERIOD_S, PLANT_ACTUATORS, SURFACES, ActuatorParams
from aircraft.signals import LONGITUDINAL_STATES

INPUTS: tuple[str, ...] = tuple(f"delta_{s}" for s in SURFACES)
OUTPUTS: tuple[str, ...] = ("nz", *LONGITUDINAL_STATES)

FD_STEPS: dict[str, float] = {
    "q": 1e-3,
    "V": 0.5,
    "alpha": 1e-4,
    "theta": 1e-4,
    "h": 10.0,
    "delta": 0.05,
}
"""Central-difference half steps: rad/s, ft/s, rad, rad, ft, deg (small enough to stay
linear, large enough to sit well above JSBSim's double-precision noise)."""


@dataclass(frozen=True)
class LinearModel:
    """The linearized aircraft at an operating point.

    Attributes:
        operating_point: the trim.
        continuous: ``control.StateSpace`` (continuous time), named signals as above.
        ts: sampling time of :attr:`discrete` [s].
        discrete: zero-order-hold discretization at ``ts``.
        actuators: per surface, the third-order actuator (eq. (2)) as a continuous
            ``control.StateSpace`` (states pos/vel/acc [deg, deg/s, deg/s^2]).
    """

    operating_point: OperatingPoint
    continuous: control.StateSpace
    ts: float = CONTROL_PERIOD_S
    discrete: control.StateSpace = field(init=False)
    actuators: dict[str, control.StateSpace] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "discrete", control.c2d(self.continuous, self.ts, method="zoh"))
        object.__setattr__(self, "actuators", actuator_models(PLANT_ACTUATORS))

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Poles of the continuous model [1/s]."""
        return np.linalg.eigvals(np.asarray(self.continuous.A))

    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (``.npz``: matrices + the operating point as JSON)."""
        path = Path(path)
        sys = self.continuous
        np.savez(
            path,
            A=sys.A,
            B=sys.B,
            C=sys.C,
            D=sys.D,
            ts=self.ts,
            meta=json.dumps(
                {
                    "states": list(sys.state_labels),
                    "inputs": list(sys.input_labels),
                    "outputs": list(sys.output_labels),
                    "operating_point": self.operating_point.as_dict(),
                    "format": "ftmpc-linear-model-1",
                }
            ),
        )
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """Read a model written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != "ftmpc-linear-model-1":
                raise ValueError(f"{path}: not an ftmpc linear model file")
            sys = control.ss(
                f["A"],
                f["B"],
                f["C"],
                f["D"],
                states=meta["states"],
                inputs=meta["inputs"],
                outputs=meta["outputs"],
                name="A320-split",
            )
            return cls(OperatingPoint.from_dict(meta["operating_point"]), sys, float(f["ts"]))


def actuator_models(params: dict[str, ActuatorParams]) -> dict[str, control.StateSpace]:
    """Eq. (2) per surface: continuous third-order actuator, command -> position [deg]."""
    out = {}
    for s in SURFACES:
        A, B = params[s].continuous()
        out[s] = control.ss(
            A,
            B,
            [[1.0, 0.0, 0.0]],
            [[0.0]],
            states=[f"{s}_pos", f"{s}_vel", f"{s}_acc"],
            inputs=[f"{s}_cmd"],
            outputs=[f"{s}_pos"],
            name=f"actuator_{s}",
        )
    return out


def trim(point: FlightPoint | None = None) -> OperatingPoint:
    """Trim a fresh instance of the derived A320 at ``point`` (raises ``TrimError``)."""
    return JSBSimAircraft().trim(point or FlightPoint())


def linearize(point: FlightPoint | None = None) -> LinearModel:
    """Trim at ``point`` and linearize by central finite differences (see module doc)."""
    point = point or FlightPoint()
    ac = JSBSimAircraft()
    op = ac.trim(point)
    x0 = np.array([0.0, op.vt_fps, op.alpha_rad, op.theta_rad, op.h_ft])
    d0 = np.array([op.elevator_deg[s] for s in SURFACES])

    def f(x: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
        r = ac.derivatives_at(x, d)
        return np.array([r.qdot, r.vdot, r.alphadot, r.thetadot, r.hdot, r.nz])

    n, m = len(x0), len(d0)
    jac_x = np.zeros((6, n))
    jac_u = np.zeros((6, m))
    for j, name in enumerate(LONGITUDINAL_STATES):
        e = np.zeros(n)
        e[j] = FD_STEPS[name]
        jac_x[:, j] = (f(x0 + e, d0) - f(x0 - e, d0)) / (2 * e[j])
    for j in range(m):
        e = np.zeros(m)
        e[j] = FD_STEPS["delta"]
        jac_u[:, j] = (f(x0, d0 + e) - f(x0, d0 - e)) / (2 * e[j])
    A, B = jac_x[:5], jac_u[:5]
    C = np.vstack([jac_x[5:], np.eye(n)])
    D = np.vstack([jac_u[5:], np.zeros((n, m))])
    sys = control.ss(
        A,
        B,
        C,
        D,
        states=list(LONGITUDINAL_STATES),
        inputs=list(INPUTS),
        outputs=list(OUTPUTS),
        name="A320-split",
    )
    return LinearModel(op, sys)
