"""Linear vs nonlinear: one scenario on both plants, and what differs.

The controller's prediction model is the linearization at the scenario's flight point on
both plants, so on the linear plant the only mismatch left is the actuator model (the
controller's nominal actuators are 10 % slower than the hardware) and the sensor delays;
on the JSBSim plant the aircraft itself departs from the model. :func:`compare_results`
measures that departure in the closed loop:

* nz: max |nz_jsbsim - nz_linear| and the RMS of the difference [g] (true nz);
* surface positions: max and RMS of the difference per surface [deg];
* events side by side: the k-th event of each (surface, kind) on one plant paired with
  the k-th of the same (surface, kind) on the other, with the time difference
  ``dt_s = t_jsbsim - t_linear`` [s] (None where one plant has no such event);
* eps_nl on each plant (max, mean, p95 [-]) and the steady-nz tightening it produced,
  ``k_eps_g * eps_nl`` [g], next to the nz difference: this is where one sees whether the
  eps_nl tightening is of the size of the real plant-model mismatch.

The series are compared on their common time stamps (both plants log one row per
controller period from t = 0).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aircraft.parameters import SURFACES
from ftmpc.controller import ControllerConfig
from ftmpc.results import Event, RunResult
from ftmpc.scenarios import Scenario, get_scenario
from trim import LinearModel


@dataclass(frozen=True)
class EventPair:
    """The k-th event of one (surface, kind) on each plant; times [s], None if absent."""

    surface: str
    kind: str
    occurrence: int
    t_jsbsim: float | None
    t_linear: float | None

    @property
    def dt_s(self) -> float | None:
        """``t_jsbsim - t_linear`` [s], None unless both happened."""
        if self.t_jsbsim is None or self.t_linear is None:
            return None
        return self.t_jsbsim - self.t_linear

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form, with ``dt_s``."""
        return {
            "surface": self.surface,
            "kind": self.kind,
            "occurrence": self.occurrence,
            "t_jsbsim": self.t_jsbsim,
            "t_linear": self.t_linear,
            "dt_s": self.dt_s,
        }


@dataclass(frozen=True)
class Comparison:
    """Differences between the JSBSim and the linear run of one scenario.

    Attributes:
        scenario: its name.
        nz_max_abs_diff_g, nz_rms_diff_g: of the true nz [g].
        position_max_abs_diff_deg, position_rms_diff_deg: surface -> of the true
            position [deg].
        events: paired events (module docstring), in time order.
        eps_nl: plant -> {max, mean, p95} [-] and ``tightening_max_g`` = k_eps_g * max [g].
        nz_max_g: plant -> peak true nz [g]; ``nz_violation_max_g``: plant -> [g].
    """

    scenario: str
    nz_max_abs_diff_g: float
    nz_rms_diff_g: float
    position_max_abs_diff_deg: dict[str, float]
    position_rms_diff_deg: dict[str, float]
    events: tuple[EventPair, ...]
    eps_nl: dict[str, dict[str, float]]
    nz_violation_max_g: dict[str, float] = field(default_factory=dict)

    @property
    def unmatched_events(self) -> int:
        """Events on one plant with no counterpart on the other."""
        return sum(1 for p in self.events if p.dt_s is None)

    @property
    def event_dt_max_abs_s(self) -> float | None:
        """Largest |dt| over the matched events [s]; None if none matched."""
        dts = [abs(p.dt_s) for p in self.events if p.dt_s is not None]
        return max(dts) if dts else None

    def flat(self) -> dict[str, Any]:
        """One-level dict of the scalar differences (a row of a campaign's comparison table)."""
        row: dict[str, Any] = {
            "nz_max_abs_diff_g": self.nz_max_abs_diff_g,
            "nz_rms_diff_g": self.nz_rms_diff_g,
            "events_matched": sum(1 for p in self.events if p.dt_s is not None),
            "events_unmatched": self.unmatched_events,
            "event_dt_max_abs_s": self.event_dt_max_abs_s,
        }
        for s in SURFACES:
            row[f"pos_max_abs_diff_{s}_deg"] = self.position_max_abs_diff_deg[s]
            row[f"pos_rms_diff_{s}_deg"] = self.position_rms_diff_deg[s]
        for plant, d in self.eps_nl.items():
            for k, v in d.items():
                row[f"eps_nl_{k}_{plant}"] = v
        for plant, v in self.nz_violation_max_g.items():
            row[f"nz_violation_max_g_{plant}"] = v
        det = [p for p in self.events if p.kind == "detected" and p.occurrence == 0]
        dts = [p.dt_s for p in det if p.dt_s is not None]
        row["detection_dt_s"] = min(dts, key=abs) if dts else None
        return row

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (``ftmpc compare --json``)."""
        return {
            "scenario": self.scenario,
            "nz_max_abs_diff_g": self.nz_max_abs_diff_g,
            "nz_rms_diff_g": self.nz_rms_diff_g,
            "position_max_abs_diff_deg": dict(self.position_max_abs_diff_deg),
            "position_rms_diff_deg": dict(self.position_rms_diff_deg),
            "eps_nl": {k: dict(v) for k, v in self.eps_nl.items()},
            "nz_violation_max_g": dict(self.nz_violation_max_g),
            "events_unmatched": self.unmatched_events,
            "event_dt_max_abs_s": self.event_dt_max_abs_s,
            "events": [p.as_dict() for p in self.events],
        }


def pair_events(a: list[Event], b: list[Event]) -> tuple[EventPair, ...]:
    """Pair the k-th event of each (surface, kind) of ``a`` (JSBSim) and ``b`` (linear)."""

    def group(evs: list[Event]) -> dict[tuple[str, str], list[float]]:
        g: dict[tuple[str, str], list[float]] = defaultdict(list)
        for e in sorted(evs, key=lambda e: e.t):
            g[(e.surface, e.kind)].append(e.t)
        return g

    ga, gb = group(a), group(b)
    pairs = []
    for key in set(ga) | set(gb):
        ta, tb = ga.get(key, []), gb.get(key, [])
        for k in range(max(len(ta), len(tb))):
            pairs.append(
                EventPair(key[0], key[1], k, ta[k] if k < len(ta) else None, tb[k] if k < len(tb) else None)
            )

    def order(p: EventPair) -> tuple[float, str, str, int]:
        t = min(x for x in (p.t_jsbsim, p.t_linear) if x is not None)
        return (t, p.surface, p.kind, p.occurrence)

    return tuple(sorted(pairs, key=order))


def _eps_stats(r: RunResult, k_eps_g: float) -> dict[str, float]:
    eps = r.series["eps_nl"].to_numpy(dtype=float)
    return {
        "max": float(np.nanmax(eps)),
        "mean": float(np.nanmean(eps)),
        "p95": float(np.nanpercentile(eps, 95)),
        "tightening_max_g": float(k_eps_g * np.nanmax(eps)),
    }


def compare_results(
    jsbsim: RunResult, linear: RunResult, *, k_eps_g: float | None = None, scenario: str | None = None
) -> Comparison:
    """The differences between a JSBSim and a linear run of one scenario (module docstring).

    Args:
        jsbsim, linear: the two runs (same scenario and controller).
        k_eps_g: the MPC's tightening gain [g per unit eps_nl]; default that of
            :class:`ftmpc.control.mpc.MPCConfig`.
        scenario: name to report; default the runs' scenario name.
    """
    if k_eps_g is None:
        k_eps_g = ControllerConfig().mpc.k_eps_g
    sa, sb = jsbsim.series, linear.series
    common = sa.index.intersection(sb.index)
    if len(common) == 0:
        raise ValueError("compare_results: the two runs share no time stamps")
    a, b = sa.loc[common], sb.loc[common]
    dnz = a["nz_true"].to_numpy(dtype=float) - b["nz_true"].to_numpy(dtype=float)
    pmax, prms = {}, {}
    for s in SURFACES:
        d = a[f"pos_{s}"].to_numpy(dtype=float) - b[f"pos_{s}"].to_numpy(dtype=float)
        pmax[s] = float(np.max(np.abs(d)))
        prms[s] = float(np.sqrt(np.mean(d**2)))
    from ftmpc.metrics import nz_violation_max_g

    return Comparison(
        scenario=scenario or jsbsim.scenario,
        nz_max_abs_diff_g=float(np.max(np.abs(dnz))),
        nz_rms_diff_g=float(np.sqrt(np.mean(dnz**2))),
        position_max_abs_diff_deg=pmax,
        position_rms_diff_deg=prms,
        events=pair_events(jsbsim.events, linear.events),
        eps_nl={"jsbsim": _eps_stats(jsbsim, k_eps_g), "linear": _eps_stats(linear, k_eps_g)},
        nz_violation_max_g={"jsbsim": nz_violation_max_g(jsbsim), "linear": nz_violation_max_g(linear)},
    )


def compare_scenario(
    scenario: Scenario | str,
    *,
    config: ControllerConfig | None = None,
    model: LinearModel | None = None,
) -> tuple[Comparison, RunResult, RunResult]:
    """Run ``scenario`` on the JSBSim and on the linear plant and compare.

    Returns:
        the comparison, the JSBSim run, the linear run.
    """
    from ftmpc.closed_loop import run_scenario
    from trim import linearize

    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    model = model or linearize(scenario.flight_point)
    cfg = config or ControllerConfig()
    nonlinear = run_scenario(scenario, plant="jsbsim", config=cfg, model=model)
    lin = run_scenario(scenario, plant="linear", config=cfg, model=model)
    return compare_results(nonlinear, lin, k_eps_g=cfg.mpc.k_eps_g, scenario=scenario.name), nonlinear, lin


def format_comparison(c: Comparison) -> str:
    """Human-readable report of a comparison (``ftmpc compare``)."""
    lines = [
        f"scenario {c.scenario}: JSBSim vs linear plant",
        f"  nz (true): max |diff| {c.nz_max_abs_diff_g:.4f} g, RMS {c.nz_rms_diff_g:.4f} g",
        "  surface position diff [deg]: "
        + "  ".join(
            f"{s} max {c.position_max_abs_diff_deg[s]:.3f} rms {c.position_rms_diff_deg[s]:.3f}"
            for s in SURFACES
        ),
    ]
    for plant, d in c.eps_nl.items():
        lines.append(
            f"  eps_nl on {plant:6s}: max {d['max']:.3f}, mean {d['mean']:.3f}, "
            f"p95 {d['p95']:.3f}; tightening up to {d['tightening_max_g']:.4f} g"
        )
    lines.append(
        "  nz violation max: " + ", ".join(f"{k} {v:.4f} g" for k, v in c.nz_violation_max_g.items())
    )
    lines.append("  events            jsbsim [s]  linear [s]   dt [s]")

    def fmt(x: float | None, w: int = 10) -> str:
        return f"{x:{w}.2f}" if x is not None else " " * (w - 1) + "-"

    for p in c.events:
        lines.append(
            f"    {p.surface or '-':3s} {p.kind:22s} {fmt(p.t_jsbsim)}  {fmt(p.t_linear)} {fmt(p.dt_s, 8)}"
        )
    return "\n".join(lines)


__all__ = [
    "Comparison",
    "EventPair",
    "compare_results",
    "compare_scenario",
    "format_comparison",
    "pair_events",
]
