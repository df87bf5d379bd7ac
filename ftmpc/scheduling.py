"""FD thresholds, γ and α scheduled on the flight condition (issue 12, item 3).

The shipped FD thresholds (``ftmpc/data/thresholds.json``, paper Section 3.3, test (5))
come from a Gumbel false-alarm budget fitted at one flight point, p0 = 12,500 ft / 335 kt
CAS. Elsewhere in the envelope the fault-free residual ``J_i`` (eq. (4), deg RMS of the
measured minus the predicted surface position) has another level, so the thresholds are
scheduled on a grid of calibrated points, shipped as data (``ftmpc/data/schedule.json``)::

    r_pair(p_k) = median over the fault-free cases at p_k of the peak J of the pair
                  / the same at p0            (pairs: inner li+ri, outer lo+ro; one campaign,
                                               examples/campaign_envelope_calibration.toml)
    J_th,i(p)   = J_th,i(p0) * r_pair(i)(h(p))   r interpolated piecewise-linearly in pressure
                                               altitude h, constant beyond the grid's ends

i.e. the peak-J distribution is taken to keep its shape and scale by r, so the budget's
quantile scales by r too. **The variable is the altitude, not the dynamic pressure**,
because that is what the measurements say: in light turbulence the fault-free J is driven
by the surface activity that rejects the gusts, not by the manoeuvre, and the gust
intensity of the Milspec light-turbulence model is a function of altitude. Measured
(12 cases per point, paper manoeuvre scaled 0.5-1.4x, noise, light turbulence): the
median peak J is the same at 20,000 ft / 250 kt as at p0 although the deflection per g
is 1.77x larger there, and 1.15-1.25x larger at 5,000 ft / 350 kt where the deflection
per g is 0.90x (README "Scheduling"). The deflection per g (:func:`deflection_per_g`,
~1/qbar) is recorded with every schedule, as the scaling variable a manoeuvre-dominated
residual would follow.

γ_i follows from the thresholds and ``g_stuck`` (:func:`ftmpc.controller.diagnosis_design`:
γ_i = 2.5 J_th,i / g_stuck,i; ``g_stuck`` is a property of the actuator observer, the same
at every flight point) and α_i = 3 γ_i. At p0 the factor is exactly 1: the paper scenario
is unchanged.

Recalibrating: ``ftmpc campaign examples/campaign_envelope_calibration.toml --out DIR``
(fault-free, no-reconfiguration; add grid points as needed, p0 must be one of them), then
``python -m ftmpc.scheduling --from DIR --write``. After a new design-point calibration
(``ftmpc calibrate-campaign``, new ``thresholds.json``) the ratios stay valid.

Pure functions of a :class:`trim.linearize.LinearModel` and the data: no plant, no solver.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np

from aircraft.flight_point import FlightPoint
from aircraft.parameters import SURFACES
from ftmpc.errors import ConfigError

SCHEDULE_FILE: Final[str] = "data/schedule.json"
"""The calibrated grid, in the package (see :func:`schedule_parameters`)."""

PAIRS: Final[dict[str, tuple[str, str]]] = {"inner": ("li", "ri"), "outer": ("lo", "ro")}
"""The symmetric pairs a ratio is calibrated for."""


@dataclass(frozen=True)
class GridPoint:
    """One calibrated point of the schedule.

    Attributes:
        altitude_ft, cas_kt: the point [ft, kt CAS].
        cases: fault-free cases run there [-].
        median_peak_deg: pair -> median over the cases of the pair's peak J [deg RMS].
        ratio: pair -> median_peak / the design point's [-].
    """

    altitude_ft: float
    cas_kt: float
    cases: int
    median_peak_deg: dict[str, float]
    ratio: dict[str, float]

    def __post_init__(self) -> None:
        for pair in PAIRS:
            r = self.ratio.get(pair)
            if r is None or not (isinstance(r, int | float) and math.isfinite(r) and r > 0):
                raise ConfigError(
                    f"schedule: point {self.altitude_ft:g} ft / {self.cas_kt:g} kt: "
                    f"ratio[{pair!r}] must be a number > 0, got {r!r}"
                )


@dataclass(frozen=True)
class ScheduleParameters:
    """The calibrated grid (``ftmpc/data/schedule.json``).

    Attributes:
        design_point: the point p0 the shipped thresholds were calibrated at.
        points: the grid, by increasing altitude (p0 among them, ratio 1).
        source: how it was made (campaign, command).
    """

    design_point: FlightPoint
    points: tuple[GridPoint, ...]
    source: str = ""

    def __post_init__(self) -> None:
        if not self.points:
            raise ConfigError("schedule: no calibrated points")
        alts = [p.altitude_ft for p in self.points]
        if len(set(alts)) != len(alts):
            raise ConfigError(f"schedule: one calibrated point per altitude, got altitudes {alts}")
        object.__setattr__(self, "points", tuple(sorted(self.points, key=lambda p: p.altitude_ft)))

    def ratio(self, altitude_ft: float) -> dict[str, float]:
        """pair -> r at ``altitude_ft`` (piecewise-linear, constant beyond the ends)."""
        h = [p.altitude_ft for p in self.points]
        return {
            pair: float(np.interp(altitude_ft, h, [p.ratio[pair] for p in self.points])) for pair in PAIRS
        }

    def as_dict(self) -> dict[str, Any]:
        """JSON form (the data file)."""
        return {
            "comment": "ftmpc.scheduling: J_th,i(p) = J_th,i(p0) * r_pair(altitude), r piecewise-linear",
            "source": self.source,
            "design_point": {
                "altitude_ft": self.design_point.altitude_ft,
                "cas_kt": self.design_point.cas_kt,
            },
            "variable": "altitude_ft",
            "points": [
                {
                    "altitude_ft": p.altitude_ft,
                    "cas_kt": p.cas_kt,
                    "cases": p.cases,
                    "median_peak_deg": p.median_peak_deg,
                    "ratio": p.ratio,
                }
                for p in self.points
            ],
        }


def parse_schedule(d: dict[str, Any]) -> ScheduleParameters:
    """The data file's JSON -> :class:`ScheduleParameters` (bad entries: ConfigError)."""
    try:
        return ScheduleParameters(
            FlightPoint(**d["design_point"]),
            tuple(
                GridPoint(
                    float(p["altitude_ft"]),
                    float(p["cas_kt"]),
                    int(p["cases"]),
                    {k: float(v) for k, v in p["median_peak_deg"].items()},
                    {k: float(v) for k, v in p["ratio"].items()},
                )
                for p in d["points"]
            ),
            str(d.get("source", "")),
        )
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"ftmpc/{SCHEDULE_FILE}: bad or missing entry: {exc!r}") from None


@functools.cache
def schedule_parameters() -> ScheduleParameters:
    """The shipped calibrated grid, parsed once per process."""
    return parse_schedule(json.loads(resources.files("ftmpc").joinpath(SCHEDULE_FILE).read_text()))


def deflection_per_g(model: Any) -> float:
    """k = 1 / |d nz / d δ| [deg/g]: short-period quasi-steady deflection of the four
    surfaces moved together per g of nz (states q, α of the linearization, the others held);
    ~ 1 / qbar (the control power).

    Args:
        model: :class:`trim.linearize.LinearModel` (states q, V, α, θ, h; output 0 nz [g];
            inputs the four surface positions [deg]).
    """
    sys = model.continuous
    i = [0, 2]  # q, alpha
    a = np.asarray(sys.A)[np.ix_(i, i)]
    b = np.asarray(sys.B)[i].sum(axis=1, keepdims=True)
    c = np.asarray(sys.C)[0:1, i]
    d = np.asarray(sys.D)[0:1].sum(axis=1, keepdims=True)
    gain = float((d - c @ np.linalg.solve(a, b)).item())
    if not math.isfinite(gain) or gain == 0.0:
        raise ConfigError(f"the linearization has no nz response to the elevators (gain {gain!r})")
    return 1.0 / abs(gain)


@dataclass(frozen=True)
class Schedule:
    """The scheduled FD values at one flight point (recorded in run meta and case records).

    Attributes:
        flight_point: where.
        deflection_per_g: k(p) [deg/g] (recorded; not the scheduling variable).
        ratio: pair -> r(h) [-] (exactly 1 at the design point).
        thresholds_deg: J_th li, ri, lo, ro [deg RMS].
    """

    flight_point: FlightPoint
    deflection_per_g: float
    ratio: dict[str, float]
    thresholds_deg: tuple[float, float, float, float]

    def as_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "altitude_ft": self.flight_point.altitude_ft,
            "cas_kt": self.flight_point.cas_kt,
            "deflection_per_g": self.deflection_per_g,
            "ratio": dict(self.ratio),
            "thresholds_deg": list(self.thresholds_deg),
        }


def schedule_for(
    model: Any,
    design_thresholds_deg: Sequence[float],
    params: ScheduleParameters | None = None,
) -> Schedule:
    """The thresholds at ``model``'s flight point from those at the design point (module doc).

    Args:
        model: the linearization at the flight point.
        design_thresholds_deg: J_th,i(p0), li, ri, lo, ro [deg RMS] (the shipped ones).
        params: the calibrated grid (default: the shipped one).
    """
    p = params or schedule_parameters()
    if len(design_thresholds_deg) != len(SURFACES):
        raise ConfigError(f"expected {len(SURFACES)} design thresholds, got {design_thresholds_deg!r}")
    fp = model.operating_point.flight_point
    ratio = {k: 1.0 for k in PAIRS} if fp == p.design_point else p.ratio(fp.altitude_ft)
    pair_of = {s: pair for pair, ss in PAIRS.items() for s in ss}
    th = tuple(float(t) * ratio[pair_of[s]] for s, t in zip(SURFACES, design_thresholds_deg, strict=True))
    return Schedule(fp, deflection_per_g(model), ratio, th)  # type: ignore[arg-type]


def fd_design_at(model: Any) -> dict[str, Any]:
    """The scheduled FD values at ``model``'s flight point with the default controller's
    design (what ``ftmpc trim`` prints): :meth:`Schedule.as_dict` plus per surface
    ``gamma_deg`` and ``alpha_deg`` (:func:`ftmpc.controller.diagnosis_design`)."""
    from ftmpc.controller import diagnosis_design
    from ftmpc.fault_detection import shipped_thresholds

    sch = schedule_for(model, shipped_thresholds())
    rows = diagnosis_design(sch.thresholds_deg)
    return sch.as_dict() | {
        "gamma_deg": [r.gamma_deg for r in rows],
        "alpha_deg": [r.alpha_deg for r in rows],
    }


def calibrate_grid(
    table: Any, design_point: FlightPoint | None = None, source: str = ""
) -> ScheduleParameters:
    """The grid from a fault-free campaign's results table (one point per altitude).

    Args:
        table: :meth:`ftmpc.campaign.store.CampaignStore.table` (columns ``status``,
            ``altitude_ft``, ``cas_kt``, ``J_peak_li`` .. ``J_peak_ro``).
        design_point: p0 (default the paper's); must be in the table.
    """
    p0 = design_point or FlightPoint()
    t = table[table["status"] == "ok"]
    med: dict[tuple[float, float], tuple[int, dict[str, float]]] = {}
    for (h, v), g in t.groupby(["altitude_ft", "cas_kt"]):
        m = {
            pair: float(np.median(g[[f"J_peak_{s}" for s in ss]].to_numpy(dtype=float)))
            for pair, ss in PAIRS.items()
        }
        med[(float(h), float(v))] = (len(g), m)
    key0 = (p0.altitude_ft, p0.cas_kt)
    if key0 not in med:
        raise ConfigError(f"the calibration table has no case at the design point {p0}")
    ref = med[key0][1]
    pts = tuple(
        GridPoint(h, v, n, m, {pair: m[pair] / ref[pair] for pair in PAIRS})
        for (h, v), (n, m) in sorted(med.items())
    )
    return ScheduleParameters(p0, pts, source)


def main(argv: list[str] | None = None) -> int:
    """``python -m ftmpc.scheduling [--from DIR [--write]]``: print (or recalibrate) the grid."""
    ap = argparse.ArgumentParser(prog="python -m ftmpc.scheduling", description=main.__doc__)
    ap.add_argument("--from", dest="source", metavar="DIR", help="a fault-free campaign's output directory")
    ap.add_argument("--write", action="store_true", help=f"write the grid to ftmpc/{SCHEDULE_FILE}")
    args = ap.parse_args(argv)
    if args.source is None:
        print(json.dumps(schedule_parameters().as_dict(), indent=1))
        return 0
    from ftmpc.campaign.store import CampaignStore

    params = calibrate_grid(
        CampaignStore(Path(args.source)).table(),
        source=f"python -m ftmpc.scheduling --from {args.source} "
        "(examples/campaign_envelope_calibration.toml)",
    )
    text = json.dumps(params.as_dict(), indent=1) + "\n"
    if args.write:
        Path(str(resources.files("ftmpc").joinpath(SCHEDULE_FILE))).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
