"""Scenarios of the paper's Section 5, typed and seeded.

The paper's manoeuvre: trim at 12,500 ft / 335 kt CAS, then two nz doublets of the pilot
reference ν, the first from 0.04 s to 20.04 s beyond the nz limits, the second from
30.04 s to 50.04 s inside them, 60 s in all. Our numbers (documented choices):

* nz limits [0.8, 1.2] g absolute, i.e. trim (0.996 g) ± ~0.2 g: a comfort/manoeuvre
  envelope for a transport in clean configuration, far inside the structural +2.5/-1 g.
* First doublet ±0.3 g (10 s up, then 10 s down): its reference, 1.296 / 0.696 g, lies
  beyond both limits. Second doublet ±0.1 g (1.096 / 0.896 g), inside them.
* Up first: with thrust fixed at the trim value (~0.95), an up-first doublet bleeds speed
  (CAS ~313-335 kt, +~900 ft); a down-first one overspeeds past VMO 350 kt
  (NOTES-jsbsim.md).
* Faults at 2.65 s, during the first doublet's up half, on both inner (or outer)
  elevators. A stall load there jams the surfaces while they move trailing edge up
  (the lost side is the direction of motion, ``side="auto"``) and ends 3.0 s later, at
  5.65 s (scheduled end; see :mod:`aircraft.faults`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from aircraft.faults import Fault, FaultSchedule
from aircraft.fcs import FcsConfig
from aircraft.flight_point import FlightPoint
from aircraft.parameters import INNER, OUTER
from aircraft.plant import TURBULENCE_LEVELS, PlantConfig
from aircraft.sensors import SensorConfig
from ftmpc.errors import ConfigError


@dataclass(frozen=True)
class Doublet:
    """``+amplitude_g`` for ``half_s`` seconds from ``start_s``, then ``-amplitude_g`` as long."""

    start_s: float
    half_s: float
    amplitude_g: float

    def __post_init__(self) -> None:
        if not (self.start_s >= 0 and self.half_s > 0 and math.isfinite(self.amplitude_g)):
            raise ConfigError(f"bad doublet {self}")

    def value(self, t: float) -> float:
        """Offset of the reference at time ``t`` [g]."""
        if self.start_s <= t < self.start_s + self.half_s:
            return self.amplitude_g
        if self.start_s + self.half_s <= t < self.start_s + 2 * self.half_s:
            return -self.amplitude_g
        return 0.0


@dataclass(frozen=True)
class Reference:
    """The pilot's nz reference ν: the trim nz plus a sum of doublets [g]."""

    doublets: tuple[Doublet, ...] = ()

    def nz(self, t: float, nz_trim: float) -> float:
        """ν(t) [g], absolute."""
        return nz_trim + sum(d.value(t + 1e-9) for d in self.doublets)


PAPER_REFERENCE = Reference((Doublet(0.04, 10.0, 0.3), Doublet(30.04, 10.0, 0.1)))
"""The paper's two doublets with our amplitudes (module docstring)."""

NZ_LIMITS_G: tuple[float, float] = (0.8, 1.2)
"""Default nz limits [g], absolute (module docstring)."""


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run's definition. Deterministic given its seeds.

    Attributes:
        name: identifier.
        duration_s: run length [s].
        flight_point: trim point.
        reference: the pilot's nz reference.
        nz_limits_g: nz constraints (min, max) [g], absolute.
        faults: the fault schedule.
        sensors: delays and noise.
        turbulence: ``none``/``light``/``moderate``/``severe``.
        seed: seed of the turbulence (and of anything random in the run).
        lateral_hold: wings-level roll-attitude hold on the ailerons, plant side (JSBSim FCS,
            :mod:`aircraft.fcs`; a no-op on the linear plant). On by default.
        yaw_damper: the stock yaw damper on the rudder, plant side. On by default.
        autothrust: CAS hold on the throttles at the trimmed CAS, plant side. Off by default
            (the paper holds thrust at trim).
        altitude_hold: the autopilot's altitude hold (:mod:`ftmpc.autopilot`), controller
            side: it produces the nz reference ν (plus the doublets' offsets) from the
            measured altitude. Off by default (the paper's ν is the pilot's doublets).
    """

    name: str
    duration_s: float = 60.0
    flight_point: FlightPoint = field(default_factory=FlightPoint)
    reference: Reference = PAPER_REFERENCE
    nz_limits_g: tuple[float, float] = NZ_LIMITS_G
    faults: FaultSchedule = field(default_factory=FaultSchedule)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    turbulence: str = "none"
    seed: int = 0
    lateral_hold: bool = True
    yaw_damper: bool = True
    autothrust: bool = False
    altitude_hold: bool = False

    def __post_init__(self) -> None:
        lo, hi = self.nz_limits_g
        if not lo < hi:
            raise ConfigError(
                f"Scenario.nz_limits_g must be (min, max) with min < max, got {self.nz_limits_g}"
            )
        if self.turbulence not in TURBULENCE_LEVELS:
            raise ConfigError(
                f"Scenario.turbulence: unknown level {self.turbulence!r}; expected one of "
                f"{', '.join(TURBULENCE_LEVELS)}"
            )
        if not isinstance(self.altitude_hold, bool):
            raise ConfigError(f"Scenario.altitude_hold must be a bool, got {self.altitude_hold!r}")
        self.plant_config()  # validates faults against the duration and the FCS switches

    def plant_config(self) -> PlantConfig:
        """The plant's part of the scenario."""
        return PlantConfig(
            flight_point=self.flight_point,
            duration_s=self.duration_s,
            faults=self.faults,
            sensors=self.sensors,
            turbulence=self.turbulence,
            turbulence_seed=self.seed,
            fcs=self.fcs_config(),
        )

    def fcs_config(self) -> FcsConfig:
        """The plant-side FCS switches of the scenario."""
        try:
            return FcsConfig(
                lateral_hold=self.lateral_hold, yaw_damper=self.yaw_damper, autothrust=self.autothrust
            )
        except ValueError as exc:
            raise ConfigError(f"Scenario: {exc}") from None

    def with_(self, **changes: object) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)  # type: ignore[arg-type]


LONG_RUN_S = 600.0
"""Length of the long regulation scenarios [s] (issue 12: a 10-minute turbulent run)."""

LONG_NZ_LIMITS_G: tuple[float, float] = (0.796, 1.196)
"""nz limits of the long regulation scenarios [g]: the default point's trim nz (0.996 g)
+-0.2 g, centred on trim. In turbulence eps_nl exceeds ~0.2 most of the time and the MPC's
steady nz interval (7e) collapses to the midpoint of the limits (``MPCConfig.k_eps_g``);
with the paper's [0.8, 1.2] that midpoint is 1.0 g, 0.004 g above level flight, a steady
pull that ν cannot override while the interval is collapsed. Measured over 600 s with the
altitude hold and autothrust: -1/+177 ft with the paper's limits, -17/+37 ft centred.
(Without them the run climbs ~6,700 ft with either limits: at fixed thrust and nz held
at 1 g speed is traded for height.)"""


FAULT_TIME_S = 2.65
STALL_DURATION_S = 3.0


def _pair_faults(pair: tuple[str, str], kind: str) -> FaultSchedule:
    end = FAULT_TIME_S + STALL_DURATION_S if kind == "stall_load" else None
    return FaultSchedule(tuple(Fault(s, kind, FAULT_TIME_S, t_end_s=end) for s in pair))  # type: ignore[arg-type]


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "fault-free": lambda: Scenario("fault-free"),
    "stall-load": lambda: Scenario("stall-load", faults=_pair_faults(INNER, "stall_load")),
    "stuck": lambda: Scenario("stuck", faults=_pair_faults(INNER, "stuck")),
    "stall-load-outer": lambda: Scenario("stall-load-outer", faults=_pair_faults(OUTER, "stall_load")),
    "stuck-outer": lambda: Scenario("stuck-outer", faults=_pair_faults(OUTER, "stuck")),
    "long-regulation": lambda: Scenario(
        "long-regulation",
        duration_s=LONG_RUN_S,
        reference=Reference(),
        nz_limits_g=LONG_NZ_LIMITS_G,
        turbulence="light",
        seed=1,
        autothrust=True,
        altitude_hold=True,
    ),
    "long-regulation-fixed": lambda: Scenario(
        "long-regulation-fixed",
        duration_s=LONG_RUN_S,
        reference=Reference(),
        nz_limits_g=LONG_NZ_LIMITS_G,
        turbulence="light",
        seed=1,
    ),
}
"""Built-in scenarios by name: the paper's fault-free, stall-load and stuck runs (inner
pair), the same faults on the outer pair, and 600 s of regulation at trim nz in light
turbulence with the autothrust and the altitude hold (``long-regulation``) or, as the
paper's scenarios, with thrust fixed and ν = trim nz (``long-regulation-fixed``)."""


def get_scenario(name: str) -> Scenario:
    """A built-in scenario; an unknown name raises :class:`ConfigError` listing the known ones."""
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(SCENARIOS)}") from None
