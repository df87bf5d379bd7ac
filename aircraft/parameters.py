"""Numbers of the derived four-elevator A320 and of its actuators, each with its source.

Surfaces (paper, Section 2.1): left inner ``li``, right inner ``ri``, left outer ``lo``,
right outer ``ro``, always in this order in every vector of the package.

Sign convention (JSBSim's): a positive deflection is trailing edge down, which pitches the
nose down (the stock ``CmDe`` is negative). Deflections are in degrees everywhere in the
public API; the aerodynamics in the XML use radians.

Third-order actuator (paper, Section 2.1, eq. (2): "position, velocity, acceleration"):

    delta'''  = k wn^2 (u - delta) - (wn^2 + 2 zeta wn k) delta' - (2 zeta wn + k) delta''

i.e. ``delta/u = k wn^2 / ((s + k)(s^2 + 2 zeta wn s + wn^2))``: a position loop of
bandwidth ``k`` [1/s] in series with a second-order servo valve (``wn`` [rad/s], ``zeta``).
Unit DC gain. The RECONFIGURE benchmark's numbers are not public; ours are engineering
choices for an airliner's electro-hydraulic elevator servo, with the inner servos faster
and the outer slower as the paper states they differ.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

SURFACES: Final[tuple[str, str, str, str]] = ("li", "ri", "lo", "ro")
"""Elevator surfaces, in vector order: left inner, right inner, left outer, right outer."""

INNER: Final[tuple[str, str]] = ("li", "ri")
OUTER: Final[tuple[str, str]] = ("lo", "ro")

FRAME_DT_S: Final[float] = 0.01
"""JSBSim integration step [s] (SPEC Section 2: Ts = 0.04 s is exactly 4 frames)."""

CONTROL_PERIOD_S: Final[float] = 0.04
"""Controller sampling time Ts [s] (paper, Section 5)."""

FRAMES_PER_STEP: Final[int] = 4


def surface_index(surface: str) -> int:
    """Index of ``surface`` in :data:`SURFACES`; raises ``ValueError`` naming it if unknown."""
    try:
        return SURFACES.index(surface)
    except ValueError:
        raise ValueError(
            f"unknown elevator surface {surface!r}; expected one of {', '.join(SURFACES)}"
        ) from None


@dataclass(frozen=True)
class ActuatorParams:
    """One elevator actuator: third-order dynamics, rate limit and travel.

    Attributes:
        wn: servo-valve natural frequency [rad/s].
        zeta: servo-valve damping ratio [-].
        k: position-loop bandwidth [1/s].
        rate_limit_dps: rate limit on the surface position [deg/s].
        min_deg: travel limit, trailing edge up (nose up) [deg].
        max_deg: travel limit, trailing edge down (nose down) [deg].
    """

    wn: float
    zeta: float
    k: float
    rate_limit_dps: float
    min_deg: float
    max_deg: float

    def __post_init__(self) -> None:
        for name in ("wn", "zeta", "k", "rate_limit_dps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ActuatorParams.{name} must be finite and > 0, got {value!r}")
        if not self.min_deg < 0 < self.max_deg:
            raise ValueError(
                f"ActuatorParams travel must satisfy min_deg < 0 < max_deg, "
                f"got [{self.min_deg}, {self.max_deg}]"
            )

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """Characteristic polynomial ``s^3 + a2 s^2 + a1 s + a0`` as ``(a0, a1, a2)``."""
        wn, z, k = self.wn, self.zeta, self.k
        return (k * wn**2, wn**2 + 2 * z * wn * k, 2 * z * wn + k)

    def continuous(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Continuous ``(A, B)`` in the state ``[delta, delta', delta'']`` (deg, deg/s, deg/s^2)."""
        a0, a1, a2 = self.coefficients
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a0, -a1, -a2]])
        B = np.array([[0.0], [0.0], [a0]])
        return A, B

    def discrete(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Exact zero-order-hold ``(Phi, Gamma)`` of :meth:`continuous` at step ``dt`` [s]
        (new arrays each call, computed once per parameters and ``dt``:
        :func:`_zoh_discrete`)."""
        E = _zoh_discrete(self, float(dt)).copy()  # (views of a new 4 x 4, as before)
        return E[:3, :3], E[:3, 3:]


@functools.lru_cache(maxsize=256)
def _zoh_discrete(params: ActuatorParams, dt: float) -> NDArray[np.float64]:
    """``expm([[A, B], [0, 0]] dt)`` of :meth:`ActuatorParams.continuous` (4 x 4), read-only.

    Memoized (a pure function of frozen parameters and ``dt``): with OpenBLAS's default
    threads this 4 x 4 ``expm`` took 12-20 ms a call on the team's loaded 2-core machine
    (0.07 ms with one thread), and a controller build asks for it 14 times (the
    estimator's and the detector's observer designs), ~0.2 s of every build in a user's
    process (docs/performance.md). Computed on one BLAS thread (``threadpoolctl``, as every
    controller set-up, ``ftmpc/_blas.py``), so the cached bits do not depend on which
    caller, in which thread setting, asked first; callers get copies."""
    from scipy.linalg import expm
    from threadpoolctl import get_cached_controller

    A, B = params.continuous()
    M = np.zeros((4, 4))
    M[:3, :3] = A * dt
    M[:3, 3:] = B * dt
    with get_cached_controller().limit(limits=1):
        E = expm(M)
    E.setflags(write=False)
    return E


# Travel: A320 elevator, 30 deg trailing edge up / 17 deg trailing edge down (public A320
# flight-control descriptions). The stock JSBSim A320 uses -25/+35 deg; we take the
# aircraft's real figures since the limits are what the paper's reconfiguration is about.
# Rate: 40 deg/s inner, 35 deg/s outer (engineering choice; large-transport elevator
# servos run 30-60 deg/s unloaded).
# Dynamics: inner wn 40 rad/s, zeta 0.7, k 25 1/s (the prototype of NOTES-diagnosis.md);
# outer slower, wn 30 rad/s, zeta 0.75, k 18 1/s (engineering choice: the paper only says
# inner and outer differ).
PLANT_ACTUATORS: Final[dict[str, ActuatorParams]] = {
    "li": ActuatorParams(wn=40.0, zeta=0.70, k=25.0, rate_limit_dps=40.0, min_deg=-30.0, max_deg=17.0),
    "ri": ActuatorParams(wn=40.0, zeta=0.70, k=25.0, rate_limit_dps=40.0, min_deg=-30.0, max_deg=17.0),
    "lo": ActuatorParams(wn=30.0, zeta=0.75, k=18.0, rate_limit_dps=35.0, min_deg=-30.0, max_deg=17.0),
    "ro": ActuatorParams(wn=30.0, zeta=0.75, k=18.0, rate_limit_dps=35.0, min_deg=-30.0, max_deg=17.0),
}
"""The actuators as built into the JSBSim model (the "hardware")."""

# The controller's nominal actuator model differs from the hardware by 10 % in wn and k,
# as a real identified model would (NOTES-diagnosis.md: with identical models the
# fault-free residual is exactly zero and the "peak fault-free J" threshold is zero).
MODEL_ACTUATORS: Final[dict[str, ActuatorParams]] = {
    s: ActuatorParams(
        wn=0.9 * p.wn,
        zeta=p.zeta,
        k=0.9 * p.k,
        rate_limit_dps=p.rate_limit_dps,
        min_deg=p.min_deg,
        max_deg=p.max_deg,
    )
    for s, p in PLANT_ACTUATORS.items()
}
"""The actuators as the controller models them (eq. (2)): 10 % slower than the hardware."""


@dataclass(frozen=True)
class SurfaceGeometry:
    """Share of the stock elevator effectiveness and spanwise station of one surface.

    Attributes:
        share: fraction of the stock ``CLDe``, ``CmDe`` and ``CDde`` carried by this surface.
        y_ft: spanwise station of the surface's centre of pressure, positive right [ft].
    """

    share: float
    y_ft: float


# Shares: inner 0.28, outer 0.22 per side (sum 1, so four equal deflections give the stock
# totals). The inner surfaces have the larger chord; engineering choice.
# Stations: A320 horizontal tail span 12.45 m (40.8 ft); inner centroid at ~20 % and outer
# at ~60 % of the 20.4-ft semi-span, i.e. 4.5 ft and 12.5 ft. Source: geometry choice.
GEOMETRY: Final[dict[str, SurfaceGeometry]] = {
    "li": SurfaceGeometry(share=0.28, y_ft=-4.5),
    "ri": SurfaceGeometry(share=0.28, y_ft=4.5),
    "lo": SurfaceGeometry(share=0.22, y_ft=-12.5),
    "ro": SurfaceGeometry(share=0.22, y_ft=12.5),
}

STOCK_CL_DE: Final[float] = 0.1930
"""Stock A320 lift due to elevator [1/rad] on wing area (A320.xml, ``CLDe``)."""
STOCK_CM_DE: Final[float] = -1.5000
"""Stock A320 pitching moment due to elevator [1/rad] (A320.xml, ``CmDe``)."""
STOCK_CD_DE: Final[float] = 0.0500
"""Stock A320 drag due to |elevator| [1/rad] (A320.xml, ``CDde``)."""


@dataclass(frozen=True)
class AircraftSpec:
    """The derived aircraft: actuators and geometry per surface (defaults as documented)."""

    actuators: dict[str, ActuatorParams] = field(default_factory=lambda: dict(PLANT_ACTUATORS))
    geometry: dict[str, SurfaceGeometry] = field(default_factory=lambda: dict(GEOMETRY))

    def __post_init__(self) -> None:
        for name, table in (("actuators", self.actuators), ("geometry", self.geometry)):
            if set(table) != set(SURFACES):
                raise ValueError(
                    f"AircraftSpec.{name} must have exactly the surfaces {SURFACES}, got {tuple(table)}"
                )
        total = sum(g.share for g in self.geometry.values())
        if abs(total - 1.0) > 1e-12:
            raise ValueError(f"AircraftSpec.geometry shares must sum to 1, got {total}")


# --- The rest of the flight-control system (issue 12): lateral hold and autothrust -------
# These laws run inside JSBSim as FCS components of the generated model
# (aircraft/fcs.py builds them, aircraft/build_model.py inserts them), outside the pitch
# MPC, as in a real aircraft's FCS.

LATERAL_DESIGN_POINT: Final[str] = "12,500 ft / 335 kt CAS (the paper's trim point)"

STOCK_ROLL_LP_PER_S: Final[float] = -2.231
"""Roll damping L_p [1/s] of the derived A320 at :data:`LATERAL_DESIGN_POINT`, with the stock
yaw damper on: the (P, P) entry of JSBSim's ``FGLinearization`` (12 states, inputs throttle,
aileron, elevator, rudder) at the trim; roll mode pole -2.21 1/s (time constant 0.45 s).
``tests/test_fcs.py`` re-measures it."""

STOCK_ROLL_LDA_PER_S2: Final[float] = 3.776
"""Roll control power L_da [rad/s^2 per unit of ``fcs/aileron-cmd-norm``] at the same point:
the (P, DaCmd) entry of the linearization. The stock roll channel maps +1 to +15 deg and -1
to -20 deg of left aileron (times 0.02 rad/deg), so the gain differs by +-14 % between the
two directions around this central-difference mean; the loop below tolerates that."""

STOCK_DUTCH_ROLL: Final[tuple[float, float]] = (4.54, 0.73)
"""Dutch roll (natural frequency [rad/s], damping ratio) with the stock yaw damper, poles
-3.33 +/- 3.09j of the same linearization."""


@dataclass(frozen=True)
class RollHoldParams:
    """Wings-level roll-attitude hold on the ailerons, a classical PID on the bank angle.

    Law (normalized aileron command, added to the stock ``fcs/aileron-cmd-norm``)::

        u = clip(-K_phi (phi - phi_ref) - K_p p - K_i integral(phi - phi_ref) dt, +-authority)

    Design (pole placement on the roll-mode model ``phi'' = L_p phi' + L_da u``): with the
    integral, the closed loop is ``s^3 + (-L_p + L_da K_p) s^2 + L_da K_phi s + L_da K_i``;
    we place it at ``(s + a)(s^2 + 2 zeta w s + w^2)``:

    * ``w`` = 1.5 rad/s, ``zeta`` = 0.8: a bank loop a little faster than the open-loop roll
      mode (2.2 1/s) needs (the hold fights slow spiral divergence and gust rolls, not
      manoeuvres), well below the aileron's own bandwidth (stock: instantaneous) and the
      Dutch roll (4.5 rad/s), and at half the pitch loop's short period (3.3 rad/s) so the
      rolling moment of an elevator asymmetry is a slow disturbance to it.
    * ``a`` = w / 5: the integral removes the steady bank a single-surface elevator fault's
      rolling moment would leave; slow enough not to erode the phase margin.
    * authority 0.5 (about 8-10 deg of aileron): an autopilot's limited authority; the
      integrator is clipped to it (anti-windup).
    * rate limit 2.5 /s of normalized command (~40 deg/s of aileron).

    The gains hold at the design point; elsewhere L_da scales with dynamic pressure and the
    bandwidth with it (scheduling is issue 12 item 3, not done).
    """

    omega_rad_s: float = 1.5
    zeta: float = 0.8
    integral_ratio: float = 0.2
    authority_norm: float = 0.5
    rate_limit_norm_per_s: float = 2.5
    l_p: float = STOCK_ROLL_LP_PER_S
    l_da: float = STOCK_ROLL_LDA_PER_S2

    def __post_init__(self) -> None:
        for name in (
            "omega_rad_s",
            "zeta",
            "integral_ratio",
            "authority_norm",
            "rate_limit_norm_per_s",
            "l_da",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"RollHoldParams.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.l_p) and self.l_p < 0):
            raise ValueError(f"RollHoldParams.l_p must be < 0 (roll damping), got {self.l_p!r}")

    @property
    def gains(self) -> tuple[float, float, float]:
        """``(K_phi [1/rad], K_p [s/rad], K_i [1/(rad s)])`` from the pole placement."""
        w, z, a = self.omega_rad_s, self.zeta, self.integral_ratio * self.omega_rad_s
        c2, c1, c0 = 2 * z * w + a, w * w + 2 * z * w * a, a * w * w
        k_p = (c2 + self.l_p) / self.l_da
        if k_p < 0:
            raise ValueError(
                f"RollHoldParams: the roll mode is already faster than asked "
                f"(K_p = {k_p:.3f} < 0); raise omega_rad_s"
            )
        return c1 / self.l_da, k_p, c0 / self.l_da


STOCK_YAW_DAMPER: Final[tuple[float, float]] = (2.0, -5.0)
"""The stock A320's yaw damper (A320.xml, channel Yaw): rudder command
``2 r - 5 beta`` [normalized, r in rad/s, beta in rad; 1 = 25 deg of rudder]. Kept as the
yaw damper of the lateral hold (Dutch roll damping 0.73, :data:`STOCK_DUTCH_ROLL`, above any
target a new design would aim at); made switchable. Without it the same linearization
gives a Dutch roll of 1.81 rad/s at zeta 0.075 (zeta*wn 0.14), short of MIL-F-8785C Level 1
for a transport (zeta >= 0.08, zeta*wn >= 0.15), and a near-neutral spiral (-0.001 1/s
against -0.031 with it)."""

AUTOTHRUST_DV_DTHROTTLE_KT_S: Final[float] = 7.35
"""Speed authority of the throttle [kt CAS /s per unit throttle] at the design point: the
(Vt, ThtlCmd) entry of the linearization, 14.76 ft/s^2, times CAS/TAS = 0.84 there."""


@dataclass(frozen=True)
class AutothrustParams:
    """CAS hold on both throttles: a PI law with anti-windup, around the trim throttle.

    Law: ``throttle = clip(throttle_trim + K_v e + K_i integral(e) dt, 0, 1)`` with
    ``e`` = ``CAS_ref - CAS`` [kt] through a first-order filter of ``filter_tau_s`` = 5 s (the
    airspeed carries the longitudinal gust, ~2 kt sigma in light turbulence; with 2 s and
    0.15 rad/s the throttle swung 0.73-1.0 and sat at full 34 % of a 600-s run, with 5 s
    and 0.1 rad/s 0.86-1.0 and 8 %, for the same 10-s-mean CAS band), the
    integral term clipped to the throttle's range ``[-throttle_trim, 1 - throttle_trim]``
    (anti-windup).
    Design on ``CAS' = b * throttle`` (b = :data:`AUTOTHRUST_DV_DTHROTTLE_KT_S`): closed loop
    ``s^2 + b K_v s + b K_i`` at ``w`` = 0.1 rad/s, ``zeta`` = 1, a third of the altitude
    hold's bandwidth (``ftmpc.autopilot``: speed on the throttle slower than the flight path
    on the elevator, the classical separation) and slow against the CFM56 spool (~1-2 s).
    Margin: the trim throttle is 0.95 at the design point, so the hold can add only ~0.4 kt/s.
    """

    omega_rad_s: float = 0.1
    zeta: float = 1.0
    filter_tau_s: float = 5.0
    dv_dthrottle_kt_s: float = AUTOTHRUST_DV_DTHROTTLE_KT_S

    def __post_init__(self) -> None:
        for name in ("omega_rad_s", "zeta", "filter_tau_s", "dv_dthrottle_kt_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"AutothrustParams.{name} must be finite and > 0, got {v!r}")

    @property
    def gains(self) -> tuple[float, float]:
        """``(K_v [1/kt], K_i [1/(kt s)])``."""
        b = self.dv_dthrottle_kt_s
        return 2 * self.zeta * self.omega_rad_s / b, self.omega_rad_s**2 / b
