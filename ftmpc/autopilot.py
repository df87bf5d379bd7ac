"""Altitude hold: the autopilot's outer loop that produces the nz reference ν for long runs.

The paper's ν is the pilot's (two doublets). In a long regulation run nothing holds the
flight path: a 1-g nz reference with fixed thrust climbed 5,500 ft in 600 s of light
turbulence (NOTES-jsbsim.md). An autopilot closes that loop the way an airliner's does, as
an outer loop around the pitch controller: altitude error -> vertical-speed command
(limited) -> nz command (limited) -> the MPC's ν. It is a controller-side component: it
reads the (delayed, noisy) measurement only and never touches the plant
(:func:`ftmpc.closed_loop.simulate` calls it). Speed is held on the plant side by the
autothrust (:mod:`aircraft.fcs`).

Laws, per controller period Ts = 0.04 s (units: ft, ft/s, g):

1. Vertical channel (baro-inertial complementary filter, 2nd order), from the measured
   altitude ``h`` and load factor ``nz``; vertical acceleration ``a = g0 (nz - nz_trim)``
   (wings level, small attitude; the 1-g specific force at trim is ``nz_trim``)::

       e = h - h_hat
       h_hat <- h_hat + Ts (hdot_hat + k1 e),   hdot_hat <- hdot_hat + Ts (a + k2 e)

   with ``k1 = 2 zeta_f w_f``, ``k2 = w_f^2``. It gives the vertical speed without
   differentiating the altimeter and without the gust's angle of attack (``V sin(theta -
   alpha)`` would carry the vertical gust, ~5 ft/s sigma in light turbulence, into the
   command). A constant nz bias ``b`` leaves a steady ``h_hat`` error ``g0 b / k2`` only.
2. Altitude hold with a vertical-speed limit::

       hdot_cmd = clip(K_h (h_ref - h_hat), +-hdot_max)
       dnz = clip(K_hdot (hdot_cmd - hdot_hat) / g0, +-dnz_max)
       ν = clip(nz_trim + dnz + pilot offset, nz_min, nz_max)

   Inside the limits, ``h'' = g0 dnz`` closes as ``s^2 + K_hdot s + K_hdot K_h``: we place
   it at ``w`` = 0.3 rad/s, ``zeta`` = 0.8, i.e. ``K_hdot = 2 zeta w`` and
   ``K_h = w / (2 zeta)``: ten times slower than the nz loop (the MPC tracks ν within ~1 s)
   and three times the autothrust's bandwidth (the classical separation: flight path on the
   elevator faster than speed on the throttle). ``hdot_max`` = 1,000 ft/min and
   ``dnz_max`` = 0.1 g (passenger comfort; half the nz band) are our choices.
   The pilot offset is ν's departure from the trim nz (the doublets), so a scenario's
   manoeuvre still reaches the MPC; the sum is clipped to the scenario's nz limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from aircraft.signals import Measurement
from ftmpc.errors import ConfigError

G0_FPS2 = 32.174
"""Standard gravity [ft/s^2]."""


@dataclass(frozen=True)
class AltitudeHoldConfig:
    """Gains and limits of the altitude hold (module docstring).

    Attributes:
        omega_rad_s, zeta: closed-loop altitude dynamics inside the limits.
        hdot_max_fps: vertical-speed command limit [ft/s].
        dnz_max_g: nz command limit around the trim nz [g].
        filter_omega_rad_s, filter_zeta: the complementary filter's bandwidth and damping.
    """

    omega_rad_s: float = 0.3
    zeta: float = 0.8
    hdot_max_fps: float = 1000.0 / 60.0
    dnz_max_g: float = 0.1
    filter_omega_rad_s: float = 1.0
    filter_zeta: float = 0.9

    def __post_init__(self) -> None:
        for name in ("omega_rad_s", "zeta", "hdot_max_fps", "dnz_max_g", "filter_omega_rad_s", "filter_zeta"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"AltitudeHoldConfig.{name} must be finite and > 0, got {v!r}")

    @property
    def gains(self) -> tuple[float, float]:
        """``(K_h [1/s], K_hdot [1/s])``."""
        return self.omega_rad_s / (2 * self.zeta), 2 * self.zeta * self.omega_rad_s


class AltitudeHold:
    """The altitude hold of one run. Inspectable state: :attr:`h_hat`, :attr:`hdot_hat`.

    Args:
        config: gains and limits.
        h_ref_ft: altitude to hold [ft] (the trim altitude in a scenario).
        nz_trim_g: the trim nz [g] (the 1-g specific force of level flight).
        nz_limits_g: the scenario's nz limits ``(min, max)`` [g], absolute.
        ts_s: controller period [s].
    """

    def __init__(
        self,
        config: AltitudeHoldConfig,
        *,
        h_ref_ft: float,
        nz_trim_g: float,
        nz_limits_g: tuple[float, float],
        ts_s: float,
    ) -> None:
        lo, hi = nz_limits_g
        if not lo < hi:
            raise ConfigError(f"AltitudeHold: nz limits must be (min, max), got {nz_limits_g}")
        if not (math.isfinite(h_ref_ft) and math.isfinite(nz_trim_g) and ts_s > 0):
            raise ConfigError(f"AltitudeHold: bad h_ref {h_ref_ft!r}, nz_trim {nz_trim_g!r} or Ts {ts_s!r}")
        self.config = config
        self.h_ref_ft = float(h_ref_ft)
        self.nz_trim_g = float(nz_trim_g)
        self.nz_limits_g = (float(lo), float(hi))
        self.ts_s = float(ts_s)
        self._k_h, self._k_hdot = config.gains
        wf, zf = config.filter_omega_rad_s, config.filter_zeta
        self._k1, self._k2 = 2 * zf * wf, wf * wf
        self.h_hat: float | None = None
        self.hdot_hat = 0.0
        self.dnz_g = 0.0

    def nz_command(self, h_ft: float, hdot_fps: float, pilot_offset_g: float = 0.0) -> float:
        """The law of step 2 at an altitude and vertical speed estimate: ν [g], absolute."""
        c = self.config
        hdot_cmd = min(max(self._k_h * (self.h_ref_ft - h_ft), -c.hdot_max_fps), c.hdot_max_fps)
        dnz = self._k_hdot * (hdot_cmd - hdot_fps) / G0_FPS2
        self.dnz_g = min(max(dnz, -c.dnz_max_g), c.dnz_max_g)
        lo, hi = self.nz_limits_g
        return min(max(self.nz_trim_g + self.dnz_g + pilot_offset_g, lo), hi)

    def step(self, measurement: Measurement, pilot_offset_g: float = 0.0) -> float:
        """Update the vertical channel with ``measurement``; return ν [g] for this period."""
        h, nz = float(measurement.h), float(measurement.nz)
        if not (math.isfinite(h) and math.isfinite(nz)):
            raise ConfigError(f"AltitudeHold: non-finite measurement h={h!r}, nz={nz!r}")
        if self.h_hat is None:
            self.h_hat = h
        e = h - self.h_hat
        a = G0_FPS2 * (nz - self.nz_trim_g)
        self.h_hat += self.ts_s * (self.hdot_hat + self._k1 * e)
        self.hdot_hat += self.ts_s * (a + self._k2 * e)
        return self.nz_command(self.h_hat, self.hdot_hat, pilot_offset_g)


__all__ = ["G0_FPS2", "AltitudeHold", "AltitudeHoldConfig"]
