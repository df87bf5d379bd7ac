"""A reference LQG regulator of nz in turbulence: the realized elevator-only floor (issue 9).

**Not a product controller.** It exists to fly, through the project's closed loop, sensors,
noise and turbulence seeds, the controller that the floor of ``docs/gust_floor.md``
(section 3) assumes: an H2-optimal (LQR on ``nz^2 + rho |u - u_trim|^2``) state feedback
over aircraft + actuators + gust, with the loop's real timing. It takes measurements and
returns commands like any controller (:class:`ftmpc.closed_loop.Controller`); it never
touches the plant. No fault tolerance, no nz limits, no reference: it regulates nz at trim
and holds the trim altitude with a small weight (:data:`H_WEIGHT`) where the MPC follows
the altitude hold's ν (the long-regulation scenario).

Model (deviations from the trim of the linearization, the coordinates the sensors give;
:class:`trim.gust.MeasuredGust`): ``z = [x_m (5: q, V_air, alpha_air, theta, h); x_el (12:
the four nominal third-order actuators, eq. (2)); g (2: w_g [ft/s, down], q_g [rad/s])]``::

    dx_m/dt = A x_m + B pos + E_m g,   dx_el/dt = A_act x_el + B_act u,   dg/dt = F g + G xi
    nz      = C_nz x_m + D_nz pos + H_m g

sampled with the command held over the period (ZOH, Ts = 0.04 s): ``z_{k+1} = Phi z_k +
Gam u_k``. The gain is the discrete LQR of ``sum nz_k^2 + w_h h_k^2 + rho |u_k|^2`` (``rho`` in g^2 per
deg^2 of command; a ``1e-10`` ridge on every state keeps the Riccati equation regular: h and
V have no weight otherwise).

State estimate at ``t`` (the instant the command takes effect): the project's
:class:`ftmpc.estimation.StateEstimator` with ``gust_state=True`` -- the delay-compensated
aircraft state, the elevator observers propagated to ``t`` with the commands already sent,
and :class:`ftmpc.estimation.GustFilter`'s ``[w_g, q_g]``. So the LQG sees exactly what the
MPC sees (plus the gust estimate, which the MPC's QP does not carry).

Two limits the hardware has and the floor computation does not: the command is clipped to
the nominal travel and to the hardware rate (``|u_k - u_{k-1}| <= rate * Ts``), so no step
asks for more than the actuator gives.

Oracle variant (``gust="true"``): the gust part of the state is JSBSim's own
``atmosphere/turb-down-fps`` (``w_g``) and ``atmosphere/q-turb-rad_sec`` (``q_g``; the sign
question: ``docs/gust_floor.md`` section 7), read by the example's plant wrapper and handed
over by the loop's caller: a full-gust-information bound. ``gust="none"``: the gust part is
0 (the LQR without gust feed-forward; its gain on the aircraft and actuator states is the
same, an LQR's feedback gain does not depend on the exogenous gust model).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_discrete_are

from aircraft.parameters import CONTROL_PERIOD_S, PLANT_ACTUATORS, SURFACES
from aircraft.signals import Measurement
from ftmpc.estimation import EstimatorConfig, StateEstimator
from ftmpc.prediction import as_trim_values, build_prediction_model, zoh
from ftmpc.results import Event
from trim import LinearModel
from trim.gust import measured_vertical_gust

H_INDEX = 4
"""Index of h in ``z`` (``[q, V, alpha, theta, h, ...]``)."""
H_WEIGHT = 0.0
"""Weight of the altitude deviation [g^2/ft^2] (:func:`lqr_gain`): 100 ft cost as much as
0.01 g of nz; slow enough that the gust response is the nz-only LQR's, and it holds the
flight condition (with the scenario's autothrust) as the MPC's altitude hold does."""


@dataclasses.dataclass
class LQGStep:
    """What :meth:`LQGRegulator.step` returns (the loop's ControllerStep)."""

    command_deg: np.ndarray
    telemetry: dict[str, Any]
    events: list[Event]


def augmented_measured(
    model: LinearModel, actuators: Any, ts: float = CONTROL_PERIOD_S, severity: int = 3
) -> dict[str, NDArray[np.float64]]:
    """``Phi, Gam`` (ZOH at ``ts``), the nz row ``c`` and the blocks' slices of the model in
    the module docstring, in the estimator's coordinates (measured states, nominal
    actuators)."""
    pred = build_prediction_model(model.continuous, actuators, ts)
    A, B = np.asarray(pred.A_full), np.asarray(pred.B_full)
    c_x, d_nz = np.asarray(pred.C_nz_full), np.asarray(pred.D_nz_full).ravel()
    tv = as_trim_values(model.operating_point)
    g = measured_vertical_gust(
        A, c_x, vt_fps=tv.V, h_ft=tv.h, gamma_rad=tv.theta - tv.alpha, severity=severity
    )
    nx, ne, ng = A.shape[0], 3 * len(SURFACES), 2
    n = nx + ne + ng
    Az = np.zeros((n, n))
    Bz = np.zeros((n, len(SURFACES)))
    c = np.zeros(n)
    Az[:nx, :nx] = A
    Az[:nx, nx + ne :] = g.E
    Az[nx + ne :, nx + ne :] = g.F
    for i, s in enumerate(SURFACES):
        Aa, Ba = actuators[s].continuous()
        sl = slice(nx + 3 * i, nx + 3 * i + 3)
        Az[sl, sl] = Aa
        Bz[sl, i] = np.asarray(Ba).ravel()
        Az[:nx, nx + 3 * i] = B[:, i]
        c[nx + 3 * i] = d_nz[i]
    c[:nx] = c_x
    c[nx + ne :] = g.H
    Phi, Gam = zoh(Az, Bz, ts)
    return {"Phi": Phi, "Gam": Gam, "c": c, "nx": np.array(nx), "ne": np.array(ne)}


def lqr_gain(
    aug: dict[str, NDArray[np.float64]], rho: float, h_weight: float | None = None
) -> NDArray[np.float64]:
    """Discrete LQR gain ``K`` (``u = -K z``) of ``sum nz_k^2 + w_h h_k^2 + rho |u_k|^2``
    (``h_k`` the altitude deviation [ft], ``w_h = h_weight`` [g^2/ft^2], default
    :data:`H_WEIGHT`)."""
    Phi, Gam, c = aug["Phi"], aug["Gam"], aug["c"]
    n = Phi.shape[0]
    Q = np.outer(c, c) + 1e-10 * np.eye(n)
    Q[H_INDEX, H_INDEX] += H_WEIGHT if h_weight is None else h_weight
    R = rho * np.eye(Gam.shape[1])
    P = solve_discrete_are(Phi, Gam, Q, R)
    return np.asarray(np.linalg.solve(R + Gam.T @ P @ Gam, Gam.T @ P @ Phi))


class LQGRegulator:
    """LQR on the estimated ``[x_m, x_el, g]`` (module docstring); regulates trim.

    Args:
        model: the linearization at the scenario's flight point.
        estimator: the estimator config (delays filled in from the scenario, as
            :func:`ftmpc.closed_loop.controller_config_for` does); ``gust_state`` is forced on.
        actuators: the controller's nominal actuator models.
        rho: control weight [g^2/deg^2].
        gust: ``"estimated"`` (GustFilter) or ``"true"`` (``true_gust()`` supplies it).
        true_gust: callable returning JSBSim's ``(w_g, q_g)`` at the current output.
    """

    def __init__(
        self,
        model: LinearModel,
        estimator: EstimatorConfig,
        actuators: Any,
        *,
        rho: float = 1e-4,
        gust: str = "estimated",
        true_gust: Callable[[], tuple[float, float]] | None = None,
    ) -> None:
        if gust not in ("estimated", "true", "none"):
            raise ValueError(f"gust must be 'estimated', 'true' or 'none', got {gust!r}")
        if gust == "true" and true_gust is None:
            raise ValueError("gust='true' needs true_gust")
        self.rho = rho
        self.gust = gust
        self.true_gust = true_gust
        op = model.operating_point
        self.prediction = build_prediction_model(model.continuous, actuators, CONTROL_PERIOD_S)
        self.estimator = StateEstimator(self.prediction, op, dataclasses.replace(estimator, gust_state=True))
        self.aug = augmented_measured(model, actuators)
        self.K = lqr_gain(self.aug, rho)
        self.trim_deg = np.array([op.elevator_deg[s] for s in SURFACES])
        self.lower = np.array([actuators[s].min_deg for s in SURFACES])
        self.upper = np.array([actuators[s].max_deg for s in SURFACES])
        self.max_step = np.array([PLANT_ACTUATORS[s].rate_limit_dps * CONTROL_PERIOD_S for s in SURFACES])
        self.command_deg = self.trim_deg.copy()

    def step(self, measurement: Measurement, nu_g: float) -> LQGStep:
        """One period: estimate ``z`` at ``t``, ``u = u_trim - K z`` clipped to travel and
        rate. ``nu_g`` is not used: the LQG holds the trim altitude itself (:data:`H_WEIGHT`)
        instead of following the altitude hold's ν."""
        out = self.estimator.update(measurement, self.command_deg)
        x_el = self.estimator.state.el_hist[-1]
        if self.gust == "true":
            assert self.true_gust is not None
            g = np.asarray(self.true_gust(), dtype=float)
        elif self.gust == "none":
            g = np.zeros(2)
        else:
            assert out.gust_estimate is not None
            g = out.gust_estimate
        z = np.concatenate((out.aircraft_state, x_el, g))
        u = self.trim_deg - self.K @ z
        u = np.clip(u, self.command_deg - self.max_step, self.command_deg + self.max_step)
        u = np.clip(u, self.lower, self.upper)
        self.command_deg = u
        nz_pred = float(self.aug["c"] @ z)
        return LQGStep(
            u.copy(),
            {"lqg_w_hat_fps": float(g[0]), "lqg_q_hat_rps": float(g[1]), "lqg_nz_model_g": nz_pred},
            [],
        )
