"""Campaign statistics: pure functions of run results and of the campaign's results table.

Per case (:func:`case_statistics`, one closed-loop run plus its fault-free twin), with the
ground truth read from the run itself (``meta["faults"]`` and the plant's ``fault_*``
events, so the statistics need nothing but the :class:`~ftmpc.results.RunResult`):

* **detection**: the first ``detected`` event on a faulted surface at or after that
  surface's physical onset. ``detection_delay_s`` is the earliest such delay over the
  faulted surfaces, ``detection_delay_max_s`` the latest (every faulted surface detected).
* **diagnosis**: the first ``diagnosed_stuck`` / ``diagnosed_stall_load`` on each faulted
  surface after its onset; ``diagnosed_kind`` is the kind if all diagnosed faulted
  surfaces agree, ``mixed`` if they do not, ``none`` if none was diagnosed.
  ``diagnosis_correct`` is True only if *every* faulted surface was diagnosed with the
  true kind (None on a fault-free run). On a fault-free run ``diagnosed_kind`` is the
  kind of the first (false) diagnosis on any surface.
* **stall-load end**: ``stall_end_detection_delay_s`` = first ``stall_load_ended`` on a
  faulted surface after the onset minus the physical end (``fault_stall_load_end``). It
  is signed: the supervisor may declare the end *before* the scheduled end, when the
  surface has been commanded back out of the jam (it then moves freely again,
  :mod:`aircraft.faults`).
* **false alarms**: ``detected`` events on a surface without a fault (any time) or on a
  faulted surface before its onset.
* **nz**: peak excursion beyond the limits [g] and time outside them by more than
  ``nz_tolerance_g`` [s]; ``nz_violated`` if the peak exceeds the tolerance.
* **tracking**: RMS error to the limit-clipped reference, and RMS of the nz difference to
  the fault-free run of the same case (same seeds, turbulence, flight point) [g].
* **eps_nl**, **solver** (QP solver iterations, fallbacks, steps not ``solved``) and the peak
  residual RMS ``J_peak_<s>`` per surface [deg RMS] (threshold calibration at scale).

Wall-clock figures are kept apart under ``timing_*`` names: they are the only values that
differ between two runs of the same case.

Per campaign (:func:`campaign_statistics`, over the results table): detection, missed
detection, false-alarm, diagnosis-accuracy and nz-violation rates with Wilson and
Clopper-Pearson intervals, the confusion matrix of true vs diagnosed kind, delay
percentiles with distribution-free (order-statistic) intervals on the median.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sps

from aircraft.parameters import SURFACES
from ftmpc import metrics
from ftmpc.results import Event, RunResult
from ftmpc.scoring import SCORE_FIELDS, campaign_scores, case_scores

FAULT_KINDS = ("none", "stuck", "stall_load")
"""True fault kinds of a case, in confusion-matrix order."""

DIAGNOSED_KINDS = ("none", "stuck", "stall_load", "mixed")
"""Diagnosed kinds: ``none`` (no diagnosis), the two kinds, ``mixed`` (surfaces disagree)."""

DEFAULT_NZ_TOLERANCE_G = 0.01
"""Default tolerance on the nz limits for counting a violation [g] (as ``ftmpc run``)."""

NZ_REPORT_TOLERANCES_G = (0.0, 0.01, 0.02, 0.05, 0.1)
"""Tolerances [g] at which the campaign also reports the nz-violation rate, from the peak
violation of each run (the project's scenario bands are 0.01 g linear, 0.05 g JSBSim)."""

CASE_FIELDS: dict[str, str] = {
    "true_kind": "string",
    "fault_surfaces": "string",
    "fault_onset_s": "float64",
    "detected": "boolean",
    "all_surfaces_detected": "boolean",
    "detection_time_s": "float64",
    "detection_delay_s": "float64",
    "detection_delay_max_s": "float64",
    "diagnosed_kind": "string",
    "diagnosis_time_s": "float64",
    "diagnosis_delay_s": "float64",
    "diagnosis_correct": "boolean",
    "stall_end_s": "float64",
    "stall_end_detected": "boolean",
    "stall_end_detection_delay_s": "float64",
    "false_alarms": "Int64",
    "false_alarm": "boolean",
    "first_false_alarm_s": "float64",
    "false_alarm_surfaces": "string",
    "nz_violation_max_g": "float64",
    "nz_time_outside_s": "float64",
    "nz_violated": "boolean",
    "tracking_rmse_g": "float64",
    "tracking_rmse_vs_fault_free_g": "float64",
    # issues 9 and 12: absolute tracking, command smoothness, lateral axes, speed
    "plateau_error_max_g": "float64",
    "plateau_error_vs_design_max_g": "float64",
    "nz_outside_fraction": "float64",
    "nz_outside_active_samples": "Int64",
    "nz_active_samples": "Int64",
    "design_violation_probability": "float64",
    "rate_limited_step_fraction": "float64",
    "inner_rate_rms_dps": "float64",
    "bank_max_deg": "float64",
    "cas_drift_kt": "float64",
    "eps_nl_max": "float64",
    "eps_nl_mean": "float64",
    "eps_nl_p95": "float64",
    "eps_nl_g_max": "float64",
    "iterations_p50": "float64",
    "iterations_max": "Int64",
    "fallbacks": "Int64",
    "unsolved_steps": "Int64",
    **{f"J_peak_{s}": "float64" for s in SURFACES},
    "duration_s": "float64",
    # issue 8: per-surface scoring (ftmpc.scoring)
    **SCORE_FIELDS,
}
"""Every per-case statistic and its pandas dtype (nullable: a failed run has none)."""

TIMING_FIELDS: dict[str, str] = {
    "timing_wall_s": "float64",
    "timing_real_time_factor": "float64",
    "timing_step_p50_ms": "float64",
    "timing_step_p99_ms": "float64",
    "timing_solve_p50_ms": "float64",
    "timing_solve_p99_ms": "float64",
}
"""Wall-clock statistics: the only columns that differ between two runs of one case."""

_DIAGNOSIS_EVENTS = {"diagnosed_stuck": "stuck", "diagnosed_stall_load": "stall_load"}
_EPS = 1e-9


# --- ground truth ----------------------------------------------------------------------
@dataclass(frozen=True)
class FaultTruth:
    """What really happened in a run's plant.

    Attributes:
        kind: ``none``, ``stuck``, ``stall_load`` (or ``mixed`` for a schedule mixing them).
        onset_s: surface -> physical onset time [s] (the plant's ``fault_*_start`` event,
            which falls on the first 0.01-s frame at or after the scheduled time).
        end_s: surface -> physical end of a stall load [s] (absent if it lasts the run).
    """

    kind: str
    onset_s: Mapping[str, float]
    end_s: Mapping[str, float]

    @property
    def surfaces(self) -> tuple[str, ...]:
        """Faulted surfaces in :data:`SURFACES` order."""
        return tuple(s for s in SURFACES if s in self.onset_s)

    @property
    def first_onset_s(self) -> float | None:
        """Earliest onset [s]; None for a fault-free run."""
        return min(self.onset_s.values()) if self.onset_s else None


def fault_truth(result: RunResult) -> FaultTruth:
    """The ground truth of ``result`` from its metadata and plant events (first fault per surface)."""
    faults = list(result.meta.get("faults", []))
    kinds = {str(f["kind"]) for f in faults}
    kind = "none" if not kinds else (kinds.pop() if len(kinds) == 1 else "mixed")
    onset: dict[str, float] = {}
    end: dict[str, float] = {}
    for f in sorted(faults, key=lambda f: float(f["t_start_s"])):
        s = str(f["surface"])
        if s in onset:
            continue
        started = [
            e.t
            for e in result.events
            if e.surface == s and e.kind in ("fault_stuck_start", "fault_stall_load_start")
        ]
        onset[s] = float(started[0]) if started else float(f["t_start_s"])
        ended = [e.t for e in result.events if e.surface == s and e.kind == "fault_stall_load_end"]
        if ended:
            end[s] = float(ended[0])
        elif f.get("t_end_s") is not None:
            end[s] = float(f["t_end_s"])
    return FaultTruth(kind, onset, end)


# --- per case ---------------------------------------------------------------------------
def _first(events: Iterable[Event], *, kinds: Iterable[str], surface: str, t_from: float) -> Event | None:
    ks = set(kinds)
    for e in events:
        if e.surface == surface and e.kind in ks and e.t >= t_from - _EPS:
            return e
    return None


def _opt(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def case_statistics(
    result: RunResult,
    *,
    fault_free: RunResult | None = None,
    nz_tolerance_g: float = DEFAULT_NZ_TOLERANCE_G,
) -> dict[str, Any]:
    """Every statistic of :data:`CASE_FIELDS` for one run (module docstring for definitions).

    Args:
        result: the run.
        fault_free: the fault-free run of the same case (same seeds, turbulence, flight
            point, plant and controller) for ``tracking_rmse_vs_fault_free_g``; for a
            fault-free ``result`` pass None (the value is then 0 by definition). Only its
            ``nz_true`` column is read.
        nz_tolerance_g: tolerance on the nz limits [g].

    Returns:
        statistic name -> value (None where undefined, e.g. a delay with no detection).
    """
    truth = fault_truth(result)
    ev = sorted(result.events, key=lambda e: e.t)
    faulted = truth.surfaces
    out: dict[str, Any] = {k: None for k in CASE_FIELDS}
    out["true_kind"] = truth.kind
    out["fault_surfaces"] = "+".join(faulted)
    out["fault_onset_s"] = truth.first_onset_s
    out["duration_s"] = float(result.meta.get("duration_s", float("nan")))

    # Detection and diagnosis on the faulted surfaces.
    det_times: dict[str, float] = {}
    diag: dict[str, tuple[float, str]] = {}
    for s in faulted:
        t0 = truth.onset_s[s]
        d = _first(ev, kinds=("detected",), surface=s, t_from=t0)
        if d is not None:
            det_times[s] = d.t
        g = _first(ev, kinds=_DIAGNOSIS_EVENTS, surface=s, t_from=t0)
        if g is not None:
            diag[s] = (g.t, _DIAGNOSIS_EVENTS[g.kind])
    if faulted:
        out["detected"] = bool(det_times)
        out["all_surfaces_detected"] = len(det_times) == len(faulted)
        if det_times:
            delays = [det_times[s] - truth.onset_s[s] for s in det_times]
            out["detection_time_s"] = min(det_times.values())
            out["detection_delay_s"] = min(delays)
            if len(det_times) == len(faulted):
                out["detection_delay_max_s"] = max(delays)
        kinds = {k for _, k in diag.values()}
        out["diagnosed_kind"] = "none" if not kinds else (kinds.pop() if len(kinds) == 1 else "mixed")
        out["diagnosis_correct"] = len(diag) == len(faulted) and all(
            k == truth.kind for _, k in diag.values()
        )
        if diag:
            first_s = min(diag, key=lambda s: diag[s][0])
            out["diagnosis_time_s"] = diag[first_s][0]
            out["diagnosis_delay_s"] = diag[first_s][0] - truth.onset_s[first_s]
    else:
        first_diag = next((e for e in ev if e.kind in _DIAGNOSIS_EVENTS), None)
        out["diagnosed_kind"] = "none" if first_diag is None else _DIAGNOSIS_EVENTS[first_diag.kind]
        if first_diag is not None:
            out["diagnosis_time_s"] = first_diag.t

    # Stall-load end (signed delay to the physical end).
    if truth.kind == "stall_load" and truth.end_s:
        ends = {s: truth.end_s[s] for s in faulted if s in truth.end_s}
        out["stall_end_s"] = min(ends.values())
        declared = {}
        for s in ends:
            e = _first(ev, kinds=("stall_load_ended",), surface=s, t_from=truth.onset_s[s])
            if e is not None:
                declared[s] = e.t - ends[s]
        out["stall_end_detected"] = bool(declared)
        if declared:
            out["stall_end_detection_delay_s"] = min(declared.values())

    # False alarms.
    false = [
        e
        for e in ev
        if e.kind == "detected" and (e.surface not in truth.onset_s or e.t < truth.onset_s[e.surface] - _EPS)
    ]
    out["false_alarms"] = len(false)
    out["false_alarm"] = bool(false)
    out["first_false_alarm_s"] = false[0].t if false else None
    out["false_alarm_surfaces"] = "+".join(s for s in SURFACES if any(e.surface == s for e in false))

    # nz and tracking.
    out["nz_violation_max_g"] = metrics.nz_violation_max_g(result)
    out["nz_time_outside_s"] = metrics.nz_time_outside_s(result, tolerance_g=nz_tolerance_g)
    out["nz_violated"] = out["nz_violation_max_g"] > nz_tolerance_g
    out["tracking_rmse_g"] = metrics.tracking_rmse_g(result)
    if fault_free is None:
        out["tracking_rmse_vs_fault_free_g"] = 0.0 if not faulted else None
    else:
        out["tracking_rmse_vs_fault_free_g"] = metrics.tracking_rmse_against(result, fault_free)
    out["plateau_error_max_g"] = metrics.plateau_error_max_g(result)
    out["plateau_error_vs_design_max_g"] = metrics.plateau_error_vs_design_max_g(result)
    out["nz_outside_fraction"] = metrics.nz_outside_fraction(result)
    counts = metrics.nz_outside_counts_when_active(result)
    out["nz_outside_active_samples"], out["nz_active_samples"] = counts if counts else (None, None)
    out["design_violation_probability"] = result.meta.get("nz_violation_probability")
    out["rate_limited_step_fraction"] = metrics.rate_limited_step_fraction(result)
    out["inner_rate_rms_dps"] = max(metrics.surface_rate_rms_dps(result, x) for x in ("li", "ri"))
    out["bank_max_deg"] = metrics.bank_max_deg(result)
    out["cas_drift_kt"] = metrics.cas_drift_kt(result)

    # eps_nl, solver, residual peaks.
    s = result.series
    eps = s["eps_nl"].to_numpy(dtype=float)
    out["eps_nl_max"] = _opt(float(np.nanmax(eps)))
    out["eps_nl_mean"] = _opt(float(np.nanmean(eps)))
    out["eps_nl_p95"] = _opt(float(np.nanpercentile(eps, 95)))
    out["eps_nl_g_max"] = _opt(float(np.nanmax(s["eps_nl_g"].to_numpy(dtype=float))))
    out["iterations_p50"] = float(np.percentile(s["iterations"], 50))
    out["iterations_max"] = int(s["iterations"].max())
    out["fallbacks"] = len(result.events_of("solver_fallback"))
    out["unsolved_steps"] = int((s["status"].astype(str) != "solved").sum())
    for x in SURFACES:
        out[f"J_peak_{x}"] = float(s[f"J_{x}"].max())
    # issue 8: per-surface scoring (ftmpc.scoring)
    out.update(case_scores(result))
    return out


def timing_statistics(result: RunResult) -> dict[str, float]:
    """The wall-clock statistics of :data:`TIMING_FIELDS` [s, ms, -]."""
    sol = metrics.solver_stats(result)
    return {
        "timing_wall_s": float(result.meta.get("wall_time_s", float("nan"))),
        "timing_real_time_factor": float(result.meta.get("real_time_factor", float("nan"))),
        "timing_step_p50_ms": sol["p50_ms"],
        "timing_step_p99_ms": sol["p99_ms"],
        "timing_solve_p50_ms": sol["solve_p50_ms"],
        "timing_solve_p99_ms": sol["solve_p99_ms"],
    }


# --- intervals --------------------------------------------------------------------------
@dataclass(frozen=True)
class Proportion:
    """``k`` successes out of ``n`` with two-sided intervals at ``confidence``.

    Attributes:
        k, n: counts.
        confidence: coverage of the intervals [-], e.g. 0.95.
    """

    k: int
    n: int
    confidence: float = 0.95

    def __post_init__(self) -> None:
        if not (0 <= self.k <= self.n):
            raise ValueError(f"Proportion needs 0 <= k <= n, got k={self.k}, n={self.n}")
        if not (0.0 < self.confidence < 1.0):
            raise ValueError(f"Proportion.confidence must be in (0, 1), got {self.confidence}")

    @property
    def value(self) -> float | None:
        """k / n, None if n = 0."""
        return self.k / self.n if self.n else None

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form with both intervals."""
        return {
            "value": self.value,
            "k": self.k,
            "n": self.n,
            "confidence": self.confidence,
            "wilson": wilson_interval(self.k, self.n, self.confidence),
            "clopper_pearson": clopper_pearson_interval(self.k, self.n, self.confidence),
        }


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> list[float] | None:
    """Wilson score interval for a binomial proportion ``k/n``; None if n = 0
    (``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``)."""
    return _proportion_ci(k, n, confidence, "wilson")


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> list[float] | None:
    """Exact (Clopper-Pearson) interval for a binomial proportion ``k/n``; None if n = 0
    (``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``)."""
    return _proportion_ci(k, n, confidence, "exact")


def _proportion_ci(k: int, n: int, confidence: float, method: str) -> list[float] | None:
    if n == 0:
        return None
    ci = sps.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method=method)
    return [max(0.0, float(ci.low)), min(1.0, float(ci.high))]


def quantile_interval(
    values: Sequence[float], q: float, confidence: float = 0.95
) -> list[float | None] | None:
    """Distribution-free interval for the ``q`` quantile from order statistics.

    The ranks ``l < u`` are the binomial ``B(n, q)`` quantiles at ``(1 - c)/2`` and
    ``(1 + c)/2``: ``P(x_(l) <= ξ_q < x_(u)) >= c``. A bound beyond the sample is None.
    """
    x = np.sort(np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float))
    n = len(x)
    if n == 0:
        return None
    a = 1 - confidence
    lo_rank = int(sps.binom.ppf(a / 2, n, q))  # 1-based rank of the lower bound
    hi_rank = int(sps.binom.ppf(1 - a / 2, n, q)) + 1
    lo = float(x[lo_rank - 1]) if lo_rank >= 1 else None
    hi = float(x[hi_rank - 1]) if hi_rank <= n else None
    return [lo, hi]


def distribution(values: Iterable[float | None], confidence: float = 0.95) -> dict[str, Any]:
    """Count, mean, percentiles p5/p50/p90/p95/p99, min/max and the median's interval."""
    x = np.asarray([v for v in values if v is not None and not pd.isna(v)], dtype=float)
    if len(x) == 0:
        return {"n": 0}
    pct = {
        f"p{p}": v
        for p, v in zip((5, 50, 90, 95, 99), metrics.percentiles(x, (5, 50, 90, 95, 99)), strict=True)
    }
    return {
        "n": len(x),
        "mean": float(np.mean(x)),
        "min": float(np.min(x)),
        "max": float(np.max(x)),
        **pct,
        "median_interval": quantile_interval(x.tolist(), 0.5, confidence),
    }


# --- per campaign -----------------------------------------------------------------------
def _bool_count(col: pd.Series) -> tuple[int, int]:
    v = col.dropna().astype(bool)
    return int(v.sum()), len(v)


def confusion_matrix(table: pd.DataFrame) -> dict[str, dict[str, int]]:
    """True kind -> diagnosed kind -> count, over the completed runs of ``table``.

    Rows are :data:`FAULT_KINDS` (plus ``mixed`` if present), columns
    :data:`DIAGNOSED_KINDS`; every cell is present (0 if empty).
    """
    ok = table[table["status"] == "ok"]
    rows = list(FAULT_KINDS) + (["mixed"] if (ok["true_kind"] == "mixed").any() else [])
    out = {r: dict.fromkeys(DIAGNOSED_KINDS, 0) for r in rows}
    for t, d in zip(ok["true_kind"], ok["diagnosed_kind"], strict=True):
        out[str(t)][str(d)] += 1
    return out


def _pooled_fraction(rows: pd.DataFrame, k_col: str, n_col: str, confidence: float) -> dict[str, Any]:
    """``sum(k) / sum(n)`` over ``rows`` as a :class:`Proportion` dict (samples pooled over
    runs: each sample weighs the same, as the designed per-sample probability does)."""
    if k_col not in rows or n_col not in rows:
        return Proportion(0, 0, confidence).as_dict()
    k = int(pd.to_numeric(rows[k_col], errors="coerce").fillna(0).sum())
    n = int(pd.to_numeric(rows[n_col], errors="coerce").fillna(0).sum())
    return Proportion(k, n, confidence).as_dict()


def _setting(col: pd.Series) -> float | None:
    """The one value of a controller setting over the runs (None: off / absent)."""
    vals = pd.to_numeric(col, errors="coerce").dropna().unique()
    if len(vals) > 1:
        raise ValueError(f"runs with different settings {sorted(vals)} in one statistics table")
    return float(vals[0]) if len(vals) else None


def campaign_statistics(table: pd.DataFrame, *, confidence: float = 0.95) -> dict[str, Any]:
    """Campaign statistics of one plant's rows of the results table (module docstring).

    Rates (each a :class:`Proportion` dict with Wilson and Clopper-Pearson intervals):

    * ``detection_rate``: faulted runs with a detection on a faulted surface / faulted runs;
      ``missed_detection_rate`` its complement;
    * ``false_alarm_rate``: runs with at least one false alarm / completed runs;
      ``false_alarm_rate_fault_free``: the same over fault-free runs only;
    * ``diagnosis_accuracy``: detected faulted runs with every faulted surface diagnosed
      with the true kind / detected faulted runs (a missed fault counts against the
      detection rate, not here);
    * ``nz_violation_rate``: runs whose nz leaves its limits by more than the tolerance;
      ``nz_violation_rate_by_tolerance_g`` the same at :data:`NZ_REPORT_TOLERANCES_G`.

    Also ``false_alarms_per_hour`` (all false alarms / flown time [1/h]), the confusion
    matrix, and distributions of the detection, diagnosis and stall-end delays [s], the nz
    peak violation [g] and time outside [s], the tracking error to the fault-free run [g],
    eps_nl and QP solver iterations, overall and by fault kind.

    Issue 9: ``nz_outside_fraction_when_active``, samples outside the nz limits while the
    MPC's backed-off steady bound is active (:func:`ftmpc.metrics.backoff_active_mask`)
    over active samples, pooled over the *fault-free* runs (the calibration of
    ``design_violation_probability`` is a fault-free property: a faulted run flies with
    less authority); ``plateau_error_vs_design_max_g`` (achieved plateau vs
    ``min(target, limit - b)``) over all completed runs; ``design_violation_probability``,
    the setting the runs used (None: off).
    """
    ok = table[table["status"] == "ok"]
    faulted = ok[ok["true_kind"] != "none"]
    fault_free = ok[ok["true_kind"] == "none"]
    detected = faulted[faulted["detected"].fillna(False).astype(bool)]

    def prop(col: pd.Series) -> dict[str, Any]:
        k, n = _bool_count(col)
        return Proportion(k, n, confidence).as_dict()

    det = prop(faulted["detected"])
    missed = Proportion(det["n"] - det["k"], det["n"], confidence).as_dict()
    flown_h = float(ok["duration_s"].sum()) / 3600.0
    n_false = int(ok["false_alarms"].fillna(0).sum())
    by_kind: dict[str, Any] = {}
    for kind in ("stuck", "stall_load"):
        sub = faulted[faulted["true_kind"] == kind]
        sub_det = sub[sub["detected"].fillna(False).astype(bool)]
        by_kind[kind] = {
            "runs": len(sub),
            "detection_rate": prop(sub["detected"]),
            "diagnosis_accuracy": prop(sub_det["diagnosis_correct"]),
            "detection_delay_s": distribution(sub["detection_delay_s"], confidence),
            "diagnosis_delay_s": distribution(sub["diagnosis_delay_s"], confidence),
            "nz_violation_rate": prop(sub["nz_violated"]),
            "tracking_rmse_vs_fault_free_g": distribution(sub["tracking_rmse_vs_fault_free_g"], confidence),
        }
    by_kind["none"] = {
        "runs": len(fault_free),
        "false_alarm_rate": prop(fault_free["false_alarm"]),
        "nz_violation_rate": prop(fault_free["nz_violated"]),
    }
    return {
        "runs": len(table),
        "completed": len(ok),
        "failed": int((table["status"] != "ok").sum()),
        "faulted_runs": len(faulted),
        "fault_free_runs": len(fault_free),
        "detection_rate": det,
        "missed_detection_rate": missed,
        "false_alarm_rate": prop(ok["false_alarm"]),
        "false_alarm_rate_fault_free": prop(fault_free["false_alarm"]),
        "false_alarms": n_false,
        "false_alarms_per_hour": n_false / flown_h if flown_h > 0 else None,
        "diagnosis_accuracy": prop(detected["diagnosis_correct"]),
        "confusion_matrix": confusion_matrix(table),
        "nz_violation_rate": prop(ok["nz_violated"]),
        "nz_violation_rate_by_tolerance_g": {
            f"{tol:g}": Proportion(
                int((ok["nz_violation_max_g"] > tol).sum()),
                int(ok["nz_violation_max_g"].notna().sum()),
                confidence,
            ).as_dict()
            for tol in NZ_REPORT_TOLERANCES_G
        },
        "detection_delay_s": distribution(faulted["detection_delay_s"], confidence),
        "diagnosis_delay_s": distribution(faulted["diagnosis_delay_s"], confidence),
        "stall_end_detection_delay_s": distribution(faulted["stall_end_detection_delay_s"], confidence),
        "nz_violation_max_g": distribution(ok["nz_violation_max_g"], confidence),
        "nz_time_outside_s": distribution(ok["nz_time_outside_s"], confidence),
        "tracking_rmse_vs_fault_free_g": distribution(faulted["tracking_rmse_vs_fault_free_g"], confidence),
        "tracking_rmse_g": distribution(ok["tracking_rmse_g"], confidence),
        "plateau_error_max_g": distribution(ok["plateau_error_max_g"], confidence),
        "plateau_error_vs_design_max_g": distribution(ok["plateau_error_vs_design_max_g"], confidence),
        "nz_outside_fraction_when_active": _pooled_fraction(
            fault_free, "nz_outside_active_samples", "nz_active_samples", confidence
        ),
        "design_violation_probability": _setting(ok["design_violation_probability"]),
        "nz_outside_fraction": distribution(ok["nz_outside_fraction"], confidence),
        "rate_limited_step_fraction": distribution(ok["rate_limited_step_fraction"], confidence),
        "inner_rate_rms_dps": distribution(ok["inner_rate_rms_dps"], confidence),
        "bank_max_deg": distribution(ok["bank_max_deg"], confidence),
        "cas_drift_kt": distribution(ok["cas_drift_kt"], confidence),
        "eps_nl_max": distribution(ok["eps_nl_max"], confidence),
        "iterations_max": distribution(ok["iterations_max"], confidence),
        "fallbacks": int(ok["fallbacks"].fillna(0).sum()),
        "runs_with_fallback": int((ok["fallbacks"].fillna(0) > 0).sum()),
        "by_kind": by_kind,
        "confidence": confidence,
        # issue 8: per-surface scoring (ftmpc.scoring); false_alarms_per_hour is above
        "scoring": campaign_scores(table, confidence=confidence),
    }


def headline(stats: Mapping[str, Any]) -> dict[str, Any]:
    """The flat numbers ``ftmpc campaign --json`` prints: rates as plain fractions (or None)."""
    return {
        "detection_rate": stats["detection_rate"]["value"],
        "false_alarm_rate": stats["false_alarm_rate"]["value"],
        "diagnosis_accuracy": stats["diagnosis_accuracy"]["value"],
        "nz_violation_rate": stats["nz_violation_rate"]["value"],
        "missed_detection_rate": stats["missed_detection_rate"]["value"],
        "false_alarm_rate_fault_free": stats["false_alarm_rate_fault_free"]["value"],
        "detection_delay_p50_s": stats["detection_delay_s"].get("p50"),
        "detection_delay_p95_s": stats["detection_delay_s"].get("p95"),
        # issue 8: per-surface scoring (ftmpc.scoring)
        "diagnosis_accuracy_final": stats.get("scoring", {}).get("diagnosis_accuracy_final"),
        "not_engaged": stats.get("scoring", {}).get("not_engaged"),
        "false_alarms_per_hour": stats.get("false_alarms_per_hour"),
        "stall_end_delay_p95_s": stats.get("scoring", {}).get("stall_end_delay_p95_s"),
        "detection_delay_from_engagement_p95_s": stats.get("scoring", {})
        .get("per_surface", {})
        .get("detection_delay_from_engagement_s", {})
        .get("p95"),
        # issues 9 and 12: absolute tracking (vs the limit-clipped reference), violation,
        # command smoothness, bank angle
        "tracking_rmse_abs_p50_g": stats["tracking_rmse_g"].get("p50"),
        "plateau_error_p95_g": stats["plateau_error_max_g"].get("p95"),
        "nz_violation_p95_g": stats["nz_violation_max_g"].get("p95"),
        "nz_time_outside_fraction": stats["nz_outside_fraction"].get("mean"),
        "plateau_error_vs_design_p95_g": stats["plateau_error_vs_design_max_g"].get("p95"),
        "nz_outside_fraction_when_active": stats["nz_outside_fraction_when_active"]["value"],
        "design_violation_probability": stats["design_violation_probability"],
        "rate_limited_step_fraction": stats["rate_limited_step_fraction"].get("mean"),
        "bank_max_deg_p95": stats["bank_max_deg"].get("p95"),
    }


__all__ = [
    "CASE_FIELDS",
    "DIAGNOSED_KINDS",
    "FAULT_KINDS",
    "NZ_REPORT_TOLERANCES_G",
    "TIMING_FIELDS",
    "FaultTruth",
    "Proportion",
    "campaign_statistics",
    "case_statistics",
    "clopper_pearson_interval",
    "confusion_matrix",
    "distribution",
    "fault_truth",
    "headline",
    "quantile_interval",
    "timing_statistics",
    "wilson_interval",
]
