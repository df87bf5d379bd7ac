"""The elevator actuators as a Python model, frame for frame the same map as the XML.

:mod:`aircraft.build_model` writes this very map into the JSBSim model; the linear plant
uses this class, and ``tests/test_actuators.py`` checks that the two agree to the sample.
See :mod:`aircraft.build_model` for the law (exact ZOH of the third-order model, then the
rate limit on the position increment, then the travel available now, which stops the
surface: velocity and acceleration zero at a bound).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from aircraft.parameters import FRAME_DT_S, SURFACES, ActuatorParams


class ActuatorBank:
    """Four third-order actuators with rate and (time-varying) travel limits.

    State (inspectable): ``x`` of shape (4, 3): per surface position [deg], velocity
    [deg/s], acceleration [deg/s^2].
    """

    def __init__(self, params: Mapping[str, ActuatorParams], dt: float = FRAME_DT_S) -> None:
        self.params = dict(params)
        self.dt = dt
        mats = [self.params[s].discrete(dt) for s in SURFACES]
        self._phi = np.stack([m[0] for m in mats])  # (4, 3, 3)
        self._gamma = np.stack([m[1][:, 0] for m in mats])  # (4, 3)
        self._rate = np.array([self.params[s].rate_limit_dps for s in SURFACES])
        self.x = np.zeros((4, 3))

    def reset(self, position_deg: NDArray[np.float64]) -> None:
        """Put every surface at rest at ``position_deg`` (4,) (as after a trim)."""
        self.x = np.zeros((4, 3))
        self.x[:, 0] = position_deg

    def step(
        self,
        u_deg: NDArray[np.float64],
        lower_deg: NDArray[np.float64],
        upper_deg: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Advance one frame with command ``u_deg`` and travel ``[lower, upper]``; return positions."""
        x = self.x
        n = np.einsum("sij,sj->si", self._phi, x) + self._gamma * u_deg[:, None]
        step = self._rate * self.dt
        p = np.clip(n[:, 0], x[:, 0] - step, x[:, 0] + step)
        at_stop = (p <= lower_deg) | (p >= upper_deg)
        new = np.empty_like(x)
        new[:, 0] = np.maximum(lower_deg, np.minimum(upper_deg, p))
        new[:, 1] = np.where(at_stop, 0.0, np.clip(n[:, 1], -self._rate, self._rate))
        new[:, 2] = np.where(at_stop, 0.0, n[:, 2])
        self.x = new
        return new[:, 0].copy()
