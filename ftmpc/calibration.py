"""FD threshold calibration (paper, Section 3.3): peak fault-free J times a margin.

"Each threshold J_i^th can be selected as the peak value of J_i(t) in a large set of
fault-free scenarios ... we determine the thresholds by using dynamic fault-free
manoeuvres". :func:`calibrate` runs a set of fault-free manoeuvres closed loop (the FD
running, the supervisor in ``no-reconfiguration`` mode so that no detection changes the
flight), takes the peak of each surface's J, and multiplies by ``margin``.
:func:`ftmpc.fault_detection.calibrate_thresholds` does the arithmetic (one residual
definition throughout: :mod:`ftmpc.estimation`).

The shipped calibration is data owned by the fault-detection layer:
``ftmpc/data/thresholds.json``, read once per process by
:func:`ftmpc.fault_detection.shipped_thresholds` (re-exported here). The controller takes
its default thresholds from there, so this module is no longer imported by the
controller (the former import cycle calibration -> closed_loop -> controller ->
calibration is gone). Since issue 8 the shipped file comes from ``ftmpc
calibrate-campaign examples/campaign_calibration.toml --budget-per-hour 0.01 --install``:
100 fault-free JSBSim runs with sensor noise and light turbulence over many seeds and a
scaled manoeuvre (not the tests' scenarios), 30 % held out, thresholds from a Gumbel fit
of the per-run peak J at a false-alarm budget
(:func:`ftmpc.fault_detection.thresholds_from_budget`). :func:`calibrate` (``ftmpc
calibrate``) is the original small peak x margin calibration, kept for comparison.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aircraft.parameters import SURFACES
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import SHIPPED_CALIBRATION, calibrate_thresholds, shipped_thresholds
from ftmpc.scenarios import Doublet, Reference, Scenario

DEFAULT_MARGIN = 2.0
"""Margin on the peak fault-free J (our choice; NOTES-diagnosis found 1.5-2x too tight
when the manoeuvres were milder than the faulted runs; the redundancy check carries the
detection of isolated faults)."""


def calibration_manoeuvres(turbulence: Sequence[str] = ("none", "light"), seed: int = 0) -> list[Scenario]:
    """Fault-free dynamic manoeuvres: the paper's doublets and faster, larger ones.

    Doublets of 0.15-0.4 g with half periods of 1-5 s, all up first (down-first doublets
    overspeed the aircraft with fixed thrust, NOTES-jsbsim.md), 30 s each, plus the
    paper's 60-s run; each in calm air and in light turbulence (seed ``seed``; the
    scenario tests check light turbulence with another seed, held out).
    """
    out = []
    for level in turbulence:
        tag = "" if level == "none" else f"-{level}"
        out.append(Scenario(f"calib-paper{tag}", turbulence=level, seed=seed))
        for amp, half in ((0.15, 2.0), (0.3, 2.0), (0.3, 5.0), (0.4, 5.0), (0.2, 1.0)):
            ref = Reference((Doublet(0.04, half, amp), Doublet(0.04 + 2 * half + 5.0, half, amp / 2)))
            out.append(
                Scenario(
                    f"calib-{amp:g}g-{half:g}s{tag}",
                    duration_s=30.0,
                    reference=ref,
                    turbulence=level,
                    seed=seed,
                )
            )
    return out


@dataclass(frozen=True)
class Calibration:
    """Result of a calibration: thresholds and the peaks they came from."""

    thresholds_deg: tuple[float, float, float, float]
    margin: float
    peaks_deg: dict[str, list[float]]
    """Scenario name -> peak J per surface [deg RMS]."""
    plant: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "thresholds_deg": list(self.thresholds_deg),
            "margin": self.margin,
            "peaks_deg": self.peaks_deg,
            "plant": self.plant,
            "surfaces": list(SURFACES),
        }

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.as_dict(), indent=1) + "\n")
        return p


def calibrate(
    scenarios: Sequence[Scenario] | None = None,
    *,
    margin: float = DEFAULT_MARGIN,
    plant: str = "jsbsim",
    config: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> Calibration:
    """Run fault-free ``scenarios`` and set thresholds from their peak J (see module doc).

    ``config``: the :class:`~ftmpc.controller.ControllerConfig` to run with (e.g. another
    MPC solver); default the standard one. ``progress(done, total)`` is called after each
    scenario (e.g. a progress bar).
    """
    from ftmpc.closed_loop import run_scenario

    scenarios = list(scenarios) if scenarios is not None else calibration_manoeuvres()
    for s in scenarios:
        if s.faults.faults:
            raise ConfigError(f"calibration scenario {s.name!r} has faults; use fault-free runs")
    traces, peaks = [], {}
    for k, s in enumerate(scenarios):
        r = run_scenario(s, plant=plant, baseline="no-reconfiguration", config=config)
        J = r.series[[f"J_{x}" for x in SURFACES]].to_numpy()
        traces.append(J)
        peaks[s.name] = [float(v) for v in J.max(axis=0)]
        if progress is not None:
            progress(k + 1, len(scenarios))
    th = calibrate_thresholds(traces, margin)
    return Calibration(tuple(float(v) for v in th), margin, peaks, plant)  # type: ignore[arg-type]


def shipped_calibration_path() -> Path:
    """Where ``ftmpc calibrate --install`` writes (inside the source tree)."""
    return Path(__file__).resolve().parent / SHIPPED_CALIBRATION


__all__ = [
    "Calibration",
    "calibrate",
    "calibration_manoeuvres",
    "shipped_calibration_path",
    "shipped_thresholds",
]
