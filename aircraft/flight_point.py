"""Flight points and trimmed operating points."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from aircraft.errors import PlantError


@dataclass(frozen=True)
class FlightPoint:
    """Where to trim: wings level, zero flight-path angle (SPEC Section 3).

    Attributes:
        altitude_ft: pressure altitude above sea level [ft]. Paper default 12,500 ft.
        cas_kt: calibrated airspeed [kt]. Paper default 335 kt.
    """

    altitude_ft: float = 12_500.0
    cas_kt: float = 335.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.altitude_ft) and -1_000.0 <= self.altitude_ft <= 60_000.0):
            raise PlantError(
                f"FlightPoint.altitude_ft must be within [-1000, 60000] ft, got {self.altitude_ft!r}"
            )
        if not (math.isfinite(self.cas_kt) and 0.0 < self.cas_kt <= 600.0):
            raise PlantError(f"FlightPoint.cas_kt must be within (0, 600] kt, got {self.cas_kt!r}")

    def __str__(self) -> str:
        return f"{self.altitude_ft:g} ft / {self.cas_kt:g} kt CAS"


@dataclass(frozen=True)
class OperatingPoint:
    """A trimmed condition of the derived A320 (all surfaces at the same position).

    Attributes:
        flight_point: the requested flight point.
        vt_fps: true airspeed [ft/s].
        alpha_rad, theta_rad: angle of attack and pitch angle [rad].
        h_ft: altitude [ft].
        throttle: throttle command of both engines [0-1], held for the run.
        elevator_deg: trimmed position of each surface [deg].
        nz_g: load factor at the CG [g].
        mach: Mach number [-].
        residuals: ``udot`` [ft/s^2], ``wdot`` [ft/s^2], ``qdot`` [rad/s^2] at the trim.
    """

    flight_point: FlightPoint
    vt_fps: float
    alpha_rad: float
    theta_rad: float
    h_ft: float
    throttle: float
    elevator_deg: dict[str, float]
    nz_g: float
    mach: float
    residuals: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly representation (degrees for angles)."""
        return {
            "altitude_ft": self.flight_point.altitude_ft,
            "cas_kt": self.flight_point.cas_kt,
            "vt_fps": self.vt_fps,
            "alpha_deg": math.degrees(self.alpha_rad),
            "theta_deg": math.degrees(self.theta_rad),
            "h_ft": self.h_ft,
            "throttle": self.throttle,
            "elevator_deg": dict(self.elevator_deg),
            "nz": self.nz_g,
            "mach": self.mach,
            "residuals": dict(self.residuals),
        }

    @classmethod
    def from_dict(cls, d: dict[str, object]) -> OperatingPoint:
        """Inverse of :meth:`as_dict`."""

        def f(key: str) -> float:
            return float(d[key])  # type: ignore[arg-type]

        return cls(
            flight_point=FlightPoint(f("altitude_ft"), f("cas_kt")),
            vt_fps=f("vt_fps"),
            alpha_rad=math.radians(f("alpha_deg")),
            theta_rad=math.radians(f("theta_deg")),
            h_ft=f("h_ft"),
            throttle=f("throttle"),
            elevator_deg={str(k): float(v) for k, v in d["elevator_deg"].items()},  # type: ignore[attr-defined]
            nz_g=f("nz"),
            mach=f("mach"),
            residuals={str(k): float(v) for k, v in d.get("residuals", {}).items()},  # type: ignore[attr-defined]
        )
