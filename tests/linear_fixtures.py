"""A synthetic, A320-like linear aircraft and a tiny frame-level linear simulator (tests).

Stand-in for :mod:`trim`'s JSBSim linearization, so the control stack can be tested
without JSBSim. Flight point: 12,500 ft, 335 kt CAS, true airspeed V0 = 680 ft/s, level
flight. States ``[q, V, alpha, theta, h]`` (rad/s, ft/s, rad, rad, ft), inputs the four
surface positions ``delta_li, delta_ri, delta_lo, delta_ro`` [deg], outputs
``[nz, q, V, alpha, theta, h]``, all deviations from trim::

    q'     = M_q q + M_alpha alpha + M_delta δ
    V'     = X_V V + X_alpha alpha - g theta
    alpha' = q + Z_V V + Z_alpha alpha + Z_delta δ
    theta' = q
    h'     = V0 (theta - alpha)
    nz     = (V0/g) (q - alpha') = -(V0/g) (Z_V V + Z_alpha alpha + Z_delta δ)

Numbers (A320-like: W 140,000 lb, S 1,318 ft², q̄ 379 psf at this point, CL 0.28,
CL_alpha 5.5/rad, CD 0.022, CD_alpha 0.13, CL_de 0.193/rad):

- ``Z_alpha = -q̄ S CL_alpha/(m V0) = -0.93 /s``; ``Z_V = -2 g/V0² = -1.39e-4 rad/s per ft/s``
  (lift grows with V²); ``Z_delta = -q̄ S CL_de/(m V0) = -5.7e-4 rad/s per deg``.
- ``X_V = -2 q̄ S CD/(m V0) = -0.0074 /s`` (thrust fixed); ``X_alpha = g - q̄ S CD_alpha/m
  = +17.3 ft/s² per rad`` (wind axes: gravity along the path minus induced drag).
- ``M_q = -0.51 /s`` and ``M_alpha = -10.68 /s²`` chosen for the short-period poles
  ``-0.72 ± 3.26j`` rad/s (NOTES-jsbsim.md: the stock A320 at this point).
- ``M_delta = -0.062 rad/s² per deg`` of collective elevator: about -0.1 g per deg of
  collective at short-period steady state (the reduced [q, V, alpha] model, whose slow
  speed mode also settles, gives -0.13 g/deg). Per surface = total x share, shares inner
  0.28, outer 0.22 (:data:`aircraft.parameters.GEOMETRY`). Positive elevator = trailing
  edge down = nose down = nz decreases.

Poles: short period -0.72 ± 3.26j, phugoid -0.0035 ± 0.065j (damping 0.05), one
integrator (h). The reduced model [q, V, alpha] has -0.72 ± 3.26j and a slow real mode
-0.0075 /s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import (
    FRAME_DT_S,
    FRAMES_PER_STEP,
    GEOMETRY,
    MODEL_ACTUATORS,
    SURFACES,
    ActuatorParams,
)
from aircraft.signals import LONGITUDINAL_STATES, SENSOR_CHANNELS, Measurement
from ftmpc.prediction import PredictionModel, TrimValues, build_prediction_model, zoh

G_FTPS2 = 32.174
V0_FPS = 680.0
Z_ALPHA = -0.93
Z_V = -2.0 * G_FTPS2 / V0_FPS**2
Z_DELTA = -5.7e-4
X_V = -0.0074
X_ALPHA = 17.3
M_Q = -0.51
M_ALPHA = Z_ALPHA * M_Q - 11.15
M_DELTA = -0.062

SHARES = np.array([GEOMETRY[s].share for s in SURFACES])

FIXTURE_TRIM = TrimValues(
    delta_deg=np.array([-1.0, -1.0, -1.0, -1.0]),
    nz_g=0.996,
    V=V0_FPS,
    alpha=math.radians(0.42),
    theta=math.radians(0.42),
    h=12_500.0,
)
"""Trim of the fixture: elevators -1 deg, nz 0.996 g (NOTES-jsbsim.md), alpha = theta."""


def fixture_aircraft(theta_coupling: bool = True, m_delta_scale: float = 1.0) -> control.StateSpace:
    """The continuous fixture aircraft (module docstring).

    Args:
        theta_coupling: keep the ``-g theta`` term of ``V'``. Without it the [q, V,
            alpha] part is autonomous of theta and h, so the plant has true steady states
            with nz != trim (used for exact offset-free tracking tests).
        m_delta_scale: multiply the elevator pitch effectiveness (plant-model mismatch).
    """
    g = G_FTPS2
    A = np.array(
        [
            [M_Q, 0.0, M_ALPHA, 0.0, 0.0],
            [0.0, X_V, X_ALPHA, -g if theta_coupling else 0.0, 0.0],
            [1.0, Z_V, Z_ALPHA, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, -V0_FPS, V0_FPS, 0.0],
        ]
    )
    b = np.array([M_DELTA * m_delta_scale, 0.0, Z_DELTA, 0.0, 0.0])
    B = np.outer(b, SHARES)
    k = V0_FPS / g
    c_nz = np.array([0.0, -k * Z_V, -k * Z_ALPHA, 0.0, 0.0])
    C = np.vstack([c_nz, np.eye(5)])
    D = np.vstack([-k * Z_DELTA * SHARES, np.zeros((5, 4))])
    return control.ss(
        A,
        B,
        C,
        D,
        states=list(LONGITUDINAL_STATES),
        inputs=[f"delta_{s}" for s in SURFACES],
        outputs=["nz", *LONGITUDINAL_STATES],
        name="fixture-A320",
    )


def fixture_model(
    actuators: Mapping[str, ActuatorParams] = MODEL_ACTUATORS, theta_coupling: bool = True
) -> PredictionModel:
    """The prediction model of eq. (6) on the fixture aircraft."""
    return build_prediction_model(fixture_aircraft(theta_coupling), actuators)


def wide_actuators(travel: float = 1e3, rate: float = 1e5) -> dict[str, ActuatorParams]:
    """The nominal actuators with practically unlimited travel and rate (oracle tests)."""
    return {
        s: ActuatorParams(wn=p.wn, zeta=p.zeta, k=p.k, rate_limit_dps=rate, min_deg=-travel, max_deg=travel)
        for s, p in MODEL_ACTUATORS.items()
    }


@dataclass
class FramePlant:
    """A frame-level linear plant with the same frame order as
    :class:`aircraft.linear_plant.LinearPlant` (aircraft integrated over a 0.01-s frame
    with the surface positions at its start, then the actuators by exact ZOH).

    Linear actuators (no rate limit); optional travel clip, stuck surfaces, per-channel
    delays in frames, a constant nz sensor bias and seeded Gaussian noise. Measurements
    are absolute; :attr:`x_ac` and :attr:`el` are deviations from :attr:`trim`.
    """

    aircraft: control.StateSpace
    trim: TrimValues = FIXTURE_TRIM
    actuators: Mapping[str, ActuatorParams] = field(default_factory=lambda: dict(MODEL_ACTUATORS))
    delays_frames: Mapping[str, int] = field(default_factory=dict)
    nz_bias_g: float = 0.0
    noise_std: Mapping[str, float] = field(default_factory=dict)
    seed: int = 0
    clip_travel: bool = True

    def __post_init__(self) -> None:
        self._phi, self._gam = zoh(np.asarray(self.aircraft.A), np.asarray(self.aircraft.B), FRAME_DT_S)
        self._c = np.asarray(self.aircraft.C)[0]
        self._dnz = np.asarray(self.aircraft.D)[0]
        mats = [self.actuators[s].discrete(FRAME_DT_S) for s in SURFACES]
        self._ephi = [m[0] for m in mats]
        self._egam = [m[1][:, 0] for m in mats]
        self._lo = np.array([self.actuators[s].min_deg for s in SURFACES]) - self.trim.delta_deg
        self._hi = np.array([self.actuators[s].max_deg for s in SURFACES]) - self.trim.delta_deg
        self.x_ac = np.zeros(5)
        self.el = np.zeros((4, 3))
        self.frame = 0
        self.stuck: dict[int, float] = {}
        self._rng = np.random.default_rng(self.seed)
        self._readings: list[NDArray[np.float64]] = [self._reading()]
        self.delays = {c: int(self.delays_frames.get(c, 0)) for c in SENSOR_CHANNELS}

    def _reading(self) -> NDArray[np.float64]:
        pos = self.el[:, 0]
        nz = self.trim.nz_g + self._c @ self.x_ac + self._dnz @ pos + self.nz_bias_g
        r = np.concatenate([self.trim.longitudinal() + self.x_ac, [nz], pos + self.trim.delta_deg])
        std = np.array(
            [self.noise_std.get(c, 0.0) for c in ("q", "V", "alpha", "theta", "h", "nz")]
            + [self.noise_std.get("delta", 0.0)] * 4
        )
        if std.any():
            r = r + std * self._rng.standard_normal(r.size)
        return r

    def stick(self, surface: str) -> None:
        """Freeze ``surface`` at its current position from now on."""
        i = SURFACES.index(surface)
        self.stuck[i] = float(self.el[i, 0])

    def measure(self, t: float | None = None) -> Measurement:
        """The delayed measurement available now."""
        j = self.frame
        cols = {c: self._readings[max(j - self.delays[c], 0)] for c in SENSOR_CHANNELS}
        return Measurement(
            t=j * FRAME_DT_S if t is None else t,
            q=cols["q"][0],
            V=cols["V"][1],
            alpha=cols["alpha"][2],
            theta=cols["theta"][3],
            h=cols["h"][4],
            nz=cols["nz"][5],
            delta=cols["delta"][6:10].copy(),
        )

    def step(self, command_deg: ArrayLike) -> Measurement:
        """Hold the absolute command for one controller period (4 frames)."""
        u = np.asarray(command_deg, dtype=float) - self.trim.delta_deg
        for _ in range(FRAMES_PER_STEP):
            self.x_ac = self._phi @ self.x_ac + self._gam @ self.el[:, 0]
            for i in range(4):
                self.el[i] = self._ephi[i] @ self.el[i] + self._egam[i] * u[i]
                if i in self.stuck:
                    self.el[i] = (self.stuck[i], 0.0, 0.0)
                elif self.clip_travel and not (self._lo[i] <= self.el[i, 0] <= self._hi[i]):
                    self.el[i] = (np.clip(self.el[i, 0], self._lo[i], self._hi[i]), 0.0, 0.0)
            self.frame += 1
            self._readings.append(self._reading())
        return self.measure()

    def true_nz(self) -> float:
        """True (bias- and noise-free) nz now, absolute [g]."""
        return float(self.trim.nz_g + self._c @ self.x_ac + self._dnz @ self.el[:, 0])

    def true_x_init_physical(self, model: PredictionModel) -> NDArray[np.float64]:
        """True ``[x̄_AC, x_el]`` of the model's layout (deviations)."""
        return np.concatenate([self.x_ac[list(model.kept)], self.el.reshape(-1)])
