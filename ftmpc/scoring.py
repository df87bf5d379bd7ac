"""Per-surface scoring of a run against its fault schedule (issue 8): pure functions.

A campaign case used to be scored as a whole: only the first diagnosis counted (a relapse
misdiagnosed later was invisible), a schedule with different kinds on different surfaces
was "mixed" and so always wrong, and a fault the manoeuvre never exercised counted as a
miss. Here each surface is scored on its own, from the :class:`~ftmpc.results.RunResult`
alone (``meta["faults"]``, the plant's ``fault_*`` events and travel columns, the
supervisor's events and the command column):

* **engaged**: a jam can only show when the surface is asked to move into its jammed
  side. The plant logs the travel available now (``travel_lower_<s>``, ``travel_upper_<s>``:
  both at δf for a stuck surface, one of them for a stall load). The fault is *engaged*
  if, while it is active, the command leaves that travel by more than the surface's
  detectability amount for at least one FD window (N_eval = 10 consecutive samples):
  ``J_i^th / g_stuck,i`` [deg], the command offset whose steady residual reaches the
  threshold of test (5) (:func:`ftmpc.fault_detection.stuck_residual_gain`; 0.53 deg
  inner, 0.48 deg outer with the shipped thresholds); a detected fault has shown itself
  and counts as engaged whatever its request (detection often comes within a window,
  and the probe then stops the request). A fault that never engages is
  ``not_engaged``: test (5) cannot see it; it is reported, counted and listed, never
  silently dropped, and does not count against detection or diagnosis.
  ``engage_excess_deg`` is the largest request into the jammed side; ``engaged_any``
  uses the loose :data:`ENGAGE_MARGIN_DEG` instead (reported alongside).
* **detection**: the first ``detected`` event on the surface at or after the onset;
  ``detection_delay_s`` counts from the physical onset (the metric of record).
  ``engaged_delay_s`` counts from the *engagement* (:func:`engagement_time`: the first
  instant the command leaves the available travel into the jammed side by more than
  :data:`ENGAGE_MARGIN_DEG`; the onset if it never does): a jam that sets in while the
  surface is held still shows in no residual until the manoeuvre asks for the jammed side,
  and the onset-referenced tail of the validation campaign is made of such cases
  (symmetric stall loads in the level flight between the doublets). Both are reported.
  Only requests up to the detection count (afterwards the supervisor's probe and checks
  ask for the jammed side themselves); a fault detected before any window of requests
  reached the margin is referenced to its onset (the two delays are then equal).
* **first / final diagnosis**: the first and the last ``diagnosed_*`` event on the surface
  at or after the onset. ``final_kind`` is what the surface is left with.
* **relapses**: detections on the surface after a declared ``stall_load_ended``;
  ``relapse_final_stuck``: the surface ends diagnosed stuck after such a relapse (for a
  true stall load: the failure the issue forbids).
* **stall-load end**: ``stall_end_delay_s`` = first ``stall_load_ended`` at or after the
  physical end (``fault_stall_load_end``) minus that end; ``early_ends``: ends declared
  while the stall load was still active.
* **false alarms** (per run): ``detected`` events on a surface without a fault, or before
  its onset, start-up included; ``false_alarms_per_hour`` = count / flown time.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Final

import numpy as np

from aircraft.parameters import SURFACES
from ftmpc.results import RunResult

ENGAGE_MARGIN_DEG: Final[float] = 0.2
"""How far the command must leave the travel available now, into the jammed side, for the
fault to count as engaged [deg]: 10x the campaign's position-noise std (0.02 deg) and
~0.1 deg of residual through the stuck-residual gain (0.5-0.585 deg/deg), about the
noise-level J; a smaller request cannot be told from noise by any residual test."""

_DIAG = {"diagnosed_stuck": "stuck", "diagnosed_stall_load": "stall_load"}
_EPS = 1e-9


def _fault_windows(result: RunResult) -> dict[str, dict[str, Any]]:
    """Surface -> {kind, onset_s, end_s} from the schedule and the plant's events (first
    fault per surface)."""
    out: dict[str, dict[str, Any]] = {}
    for f in sorted(result.meta.get("faults", []), key=lambda f: float(f["t_start_s"])):
        s = str(f["surface"])
        if s in out:
            continue
        started = [
            e.t
            for e in result.events
            if e.surface == s and e.kind in ("fault_stuck_start", "fault_stall_load_start")
        ]
        ended = [e.t for e in result.events if e.surface == s and e.kind == "fault_stall_load_end"]
        end = float(ended[0]) if ended else (None if f.get("t_end_s") is None else float(f["t_end_s"]))
        out[s] = {
            "kind": str(f["kind"]),
            "onset_s": float(started[0]) if started else float(f["t_start_s"]),
            "end_s": end,
        }
    return out


ENGAGE_WINDOW_STEPS: Final[int] = 10
"""Consecutive samples the request must last (one FD window, N_eval)."""


def detectability_margins_deg(thresholds_deg: Any) -> tuple[float, ...]:
    """``J_i^th / g_stuck,i`` per surface [deg] (module docstring)."""
    from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS
    from ftmpc.estimation import ElevatorObserver
    from ftmpc.fault_detection import stuck_residual_gain

    out = []
    for s, th in zip(SURFACES, thresholds_deg, strict=True):
        o = ElevatorObserver.design(s, MODEL_ACTUATORS[s], CONTROL_PERIOD_S, 1.5)
        out.append(float(th) / stuck_residual_gain(o.Phi, o.L, o.Gamma))
    return tuple(out)


def engaged(
    result: RunResult,
    surface: str,
    onset_s: float,
    end_s: float | None,
    margin_deg: float = ENGAGE_MARGIN_DEG,
    min_steps: int = 1,
) -> tuple[bool, float]:
    """Whether the fault on ``surface`` engaged, and the largest request into its jammed
    side while active [deg] (module docstring). A run without the command and travel
    columns cannot tell: it counts as engaged (against detection, never dropped), with
    an excess of nan."""
    s = result.series
    if not {f"cmd_{surface}", f"travel_lower_{surface}", f"travel_upper_{surface}"} <= set(s.columns):
        return True, math.nan
    t = s.index.to_numpy(dtype=float)
    active = t >= onset_s - _EPS
    if end_s is not None:
        active &= t < end_s - _EPS
    if not active.any():
        return False, 0.0
    cmd = s[f"cmd_{surface}"].to_numpy(dtype=float)[active]
    lo = s[f"travel_lower_{surface}"].to_numpy(dtype=float)[active]
    hi = s[f"travel_upper_{surface}"].to_numpy(dtype=float)[active]
    excess = np.maximum(lo - cmd, cmd - hi)
    worst = float(excess.max())
    over = excess > margin_deg
    if min_steps <= 1:
        return bool(over.any()), worst
    run = best = 0
    for v in over.tolist():
        run = run + 1 if v else 0
        best = max(best, run)
    return best >= min_steps, worst


def engagement_time(
    result: RunResult,
    surface: str,
    onset_s: float,
    end_s: float | None,
    margin_deg: float = ENGAGE_MARGIN_DEG,
    until_s: float | None = None,
) -> float | None:
    """When the fault on ``surface`` first engaged [s], the reference of the
    engagement-referenced detection delay (module docstring); None if it never did (or
    the run lacks the columns).

    The request into the jammed side, ``x = max(0, excess)`` with ``excess`` the command's
    distance beyond the travel available now, is measured as test (4) measures a residual:
    its RMS over an FD window of :data:`ENGAGE_WINDOW_STEPS` samples. The first window (all
    samples at or after the onset, before the end) whose RMS reaches ``margin_deg``
    (:data:`ENGAGE_MARGIN_DEG`: below it no residual test can tell the jam from noise)
    marks the engagement; the time returned is that window's first sample with ``x > 0``,
    i.e. when the request it holds began. A single-sample excursion (turbulence rejection
    commands cross δf for 0.04 s many times in level flight) is not an engagement.
    ``until_s``: only windows ending by then count (the detection time: after it the
    supervisor's own probe and stall-end checks ask for the jammed side)."""
    s = result.series
    if not {f"cmd_{surface}", f"travel_lower_{surface}", f"travel_upper_{surface}"} <= set(s.columns):
        return None
    t = s.index.to_numpy(dtype=float)
    active = t >= onset_s - _EPS
    if end_s is not None:
        active &= t < end_s - _EPS
    if until_s is not None:
        active &= t <= until_s + _EPS
    cmd = s[f"cmd_{surface}"].to_numpy(dtype=float)
    excess = np.maximum(
        s[f"travel_lower_{surface}"].to_numpy(dtype=float) - cmd,
        cmd - s[f"travel_upper_{surface}"].to_numpy(dtype=float),
    )
    x = np.where(active, np.maximum(excess, 0.0), 0.0)
    n = ENGAGE_WINDOW_STEPS
    if x.size < n:
        return None
    ms = np.convolve(x * x, np.ones(n), mode="valid") / n  # window ending at sample k + n - 1
    full = np.convolve(active.astype(float), np.ones(n), mode="valid") >= n
    hit = np.flatnonzero(full & (ms >= margin_deg**2))
    if not hit.size:
        return None
    k = int(hit[0])
    first = k + int(np.flatnonzero(x[k : k + n] > 0.0)[0])
    return float(t[first])


def _detail_value(detail: str, key: str) -> str | None:
    for part in detail.split():
        k, _, v = part.partition("=")
        if k == key:
            return v
    return None


def score_surfaces(result: RunResult, margins_deg: Any = None) -> list[dict[str, Any]]:
    """One outcome dict per faulted surface, in :data:`SURFACES` order (module docstring).

    Keys: ``surface``, ``kind``, ``onset_s``, ``end_s``, ``engaged``, ``engage_excess_deg``,
    ``detected``, ``detection_delay_s``, ``detection_reason``, ``first_kind``,
    ``final_kind`` (``none`` if never diagnosed), ``first_correct``, ``final_correct``,
    ``diagnoses``, ``relapses``, ``relapse_final_stuck``, ``stall_end_delay_s``,
    ``early_ends``, ``decision_ratios`` (J/J^th of each diagnosis, from the events).
    """
    windows = _fault_windows(result)
    ev = sorted(result.events, key=lambda e: e.t)
    if margins_deg is None:
        th = result.meta.get("thresholds_deg")
        if th is None:
            from ftmpc.fault_detection import shipped_thresholds

            th = shipped_thresholds()
        margins_deg = detectability_margins_deg(th)
    out = []
    for s in SURFACES:
        if s not in windows:
            continue
        w = windows[s]
        t0, t_end, kind = w["onset_s"], w["end_s"], w["kind"]
        mine = [e for e in ev if e.surface == s and e.t >= t0 - _EPS]
        k = SURFACES.index(s)
        is_eng, excess = engaged(result, s, t0, t_end, margins_deg[k], ENGAGE_WINDOW_STEPS)
        eng_any, _ = engaged(result, s, t0, t_end, ENGAGE_MARGIN_DEG)
        dets = [e for e in mine if e.kind == "detected"]
        t_eng = engagement_time(result, s, t0, t_end, until_s=dets[0].t if dets else None)
        is_eng = is_eng or bool(dets)  # a detection shows the fault engaged
        diags = [e for e in mine if e.kind in _DIAG]
        ends = [e for e in mine if e.kind == "stall_load_ended"]
        first_end = ends[0].t if ends else None
        relapses = [e for e in dets if first_end is not None and e.t > first_end + _EPS]
        final_kind = _DIAG[diags[-1].kind] if diags else "none"
        first_kind = _DIAG[diags[0].kind] if diags else "none"
        ratios = []
        for e in diags:
            r = _detail_value(e.detail, "ratio")
            if r is not None:
                ratios.append(float(r))
        stall_delay = None
        early = 0
        if kind == "stall_load" and t_end is not None:
            early = sum(1 for e in ends if e.t < t_end - _EPS)
            after = [e.t for e in ends if e.t >= t_end - _EPS]
            if after:
                stall_delay = after[0] - t_end
        out.append(
            {
                "surface": s,
                "kind": kind,
                "onset_s": t0,
                "end_s": t_end,
                "engaged": is_eng,
                "engaged_any": eng_any,
                "engage_excess_deg": excess,
                "detected": bool(dets),
                "detection_delay_s": dets[0].t - t0 if dets else None,
                "engagement_s": t_eng,
                "engaged_delay_s": (dets[0].t - (t0 if t_eng is None else t_eng)) if dets else None,
                "detection_reason": _detail_value(dets[0].detail, "reason") if dets else None,
                "first_kind": first_kind,
                "final_kind": final_kind,
                "first_correct": first_kind == kind,
                "final_correct": final_kind == kind,
                "diagnoses": len(diags),
                "relapses": len(relapses),
                "relapse_final_stuck": bool(relapses) and final_kind == "stuck",
                "stall_end_delay_s": stall_delay,
                "early_ends": early,
                "decision_ratios": ratios,
            }
        )
    return out


def false_alarms(result: RunResult) -> list[dict[str, Any]]:
    """``detected`` events on a surface without a fault, or before its onset (start-up
    included): ``t``, ``surface``, ``detail``."""
    windows = _fault_windows(result)
    return [
        {"t": e.t, "surface": e.surface, "detail": e.detail}
        for e in result.events
        if e.kind == "detected" and (e.surface not in windows or e.t < windows[e.surface]["onset_s"] - _EPS)
    ]


SCORE_FIELDS: Final[dict[str, str]] = {
    "surfaces_faulted": "Int64",
    "surfaces_engaged": "Int64",
    "surfaces_engaged_detected": "Int64",
    "surfaces_final_correct": "Int64",
    "surfaces_first_correct": "Int64",
    "not_engaged": "Int64",
    "not_engaged_surfaces": "string",
    "not_engaged_any": "Int64",
    "relapses": "Int64",
    "relapse_final_stuck": "Int64",
    "stall_end_delay_max_s": "float64",
    "stall_ends_missing": "Int64",
    "early_stall_ends": "Int64",
    "engaged_detection_delay_max_s": "float64",
    "stuck_ratio_min": "float64",
    "stall_ratio_max": "float64",
    "cusum_peak_inner": "float64",
    "cusum_peak_outer": "float64",
    "mean_peak_inner": "float64",
    "mean_peak_outer": "float64",
    **{
        f"sc_{s}_{k}": t
        for s in SURFACES
        for k, t in (
            ("engaged", "boolean"),
            ("detection_delay_s", "float64"),
            ("engaged_delay_s", "float64"),
            ("final_kind", "string"),
            ("stall_end_delay_s", "float64"),
        )
    },
}
"""Per-case columns :func:`case_scores` adds to the campaign's results table."""


@functools.cache
def _default_fd_config() -> Any:
    """The default controller's FD settings with the designed σ (0.02 deg) and whitening
    filter of the sequential test (built once; the MPC is not built)."""
    from ftmpc.controller import ControllerConfig, _apply_design

    return _apply_design(ControllerConfig()).fault_detection


def cusum_peaks(result: RunResult) -> tuple[float, float] | None:
    """Peak of the sequential test's statistic per pair (inner, outer) [-] before the
    run's first detection (the whole run if none): the fault-free side of its
    distribution (``cusum_peak_inner`` / ``_outer``; threshold h =
    ``FaultDetectionConfig.cusum_threshold``), replayed with the default controller's
    settings (:func:`ftmpc.fault_detection.pair_cusum_peaks`). For a faulted run it is
    the statistic reached by the first detection. None without the columns.

    A run whose controller recorded the statistic (telemetry ``cusum_inner`` /
    ``cusum_outer``, finite: the test was on) is read directly, no replay: until the first
    detection nobody is supervised, so the recorded statistic is the replay's, to the bit
    (``tests/test_sequential_test.py``); the replay remains for older results."""
    from ftmpc.fault_detection import pair_cusum_peaks

    s = result.series
    t = s.index.to_numpy(dtype=float)
    dets = [e.t for e in result.events if e.kind == "detected"]
    until = int(np.searchsorted(t, min(dets) + _EPS, side="right")) if dets else None
    rec = ["cusum_inner", "cusum_outer"]
    if set(rec) <= set(s.columns):
        v = s[rec].to_numpy(dtype=float)[:until]
        if v.size and np.isfinite(v).all():
            return float(v[:, 0].max()), float(v[:, 1].max())
        if not v.size:
            return 0.0, 0.0
    res = [f"residual_{x}" for x in SURFACES]
    pos = [f"pos_meas_{x}" for x in SURFACES]
    if not set(res + pos) <= set(s.columns):
        return None
    return pair_cusum_peaks(
        s[res].to_numpy(dtype=float), s[pos].to_numpy(dtype=float), _default_fd_config(), until
    )


def mean_peaks(result: RunResult) -> tuple[float, float] | None:
    """Peak of the pair-mean test's statistic ``max(S⁺, S⁻)`` per pair (inner, outer) [-]
    up to and including the first detection's step (the whole run if none): the
    fault-free side of its distribution (``mean_peak_inner`` / ``_outer``; threshold h =
    ``FaultDetectionConfig.mean_threshold``), read from the telemetry the controller
    records (``mean_up_*`` / ``mean_dn_*``, :class:`ftmpc.controller.FaultTolerantController`).
    For a faulted run it is the statistic reached by the first detection. Until the first
    detection nobody is supervised, so the recorded statistic is the detector's. None
    without the columns (older results; no replay: the identification would need the
    commands' history the series does not hold at full precision) or when the test was
    off (NaN)."""
    s = result.series
    rec = ["mean_up_inner", "mean_dn_inner", "mean_up_outer", "mean_dn_outer"]
    if not set(rec) <= set(s.columns):
        return None
    t = s.index.to_numpy(dtype=float)
    dets = [e.t for e in result.events if e.kind == "detected"]
    until = int(np.searchsorted(t, min(dets) + _EPS, side="right")) if dets else None
    v = s[rec].to_numpy(dtype=float)[:until]
    if not v.size:
        return 0.0, 0.0
    if not np.isfinite(v).all():
        return None
    return float(v[:, :2].max()), float(v[:, 2:].max())


def case_scores(result: RunResult, margins_deg: Any = None) -> dict[str, Any]:
    """The :data:`SCORE_FIELDS` of one run (aggregates of :func:`score_surfaces`).

    ``stuck_ratio_min`` / ``stall_ratio_max``: the smallest J/J^th of a diagnosis on a
    truly stuck surface and the largest on a truly stall-loaded one (the measured margins
    of the designed separation; None where there is none)."""
    rows = score_surfaces(result, margins_deg)
    out: dict[str, Any] = dict.fromkeys(SCORE_FIELDS)
    eng = [r for r in rows if r["engaged"]]
    eng_det = [r for r in eng if r["detected"]]
    out["surfaces_faulted"] = len(rows)
    out["surfaces_engaged"] = len(eng)
    out["surfaces_engaged_detected"] = len(eng_det)
    out["surfaces_final_correct"] = sum(r["final_correct"] for r in eng_det)
    out["surfaces_first_correct"] = sum(r["first_correct"] for r in eng_det)
    out["not_engaged"] = len(rows) - len(eng)
    out["not_engaged_surfaces"] = "+".join(r["surface"] for r in rows if not r["engaged"])
    out["not_engaged_any"] = sum(1 for r in rows if not r["engaged_any"])
    out["relapses"] = sum(r["relapses"] for r in rows)
    out["relapse_final_stuck"] = sum(
        1 for r in rows if r["relapse_final_stuck"] and r["kind"] == "stall_load"
    )
    stall = [r for r in eng_det if r["kind"] == "stall_load" and r["end_s"] is not None]
    delays = [r["stall_end_delay_s"] for r in stall if r["stall_end_delay_s"] is not None]
    out["stall_end_delay_max_s"] = max(delays) if delays else None
    out["stall_ends_missing"] = sum(
        1
        for r in stall
        if r["stall_end_delay_s"] is None
        and r["end_s"] < float(result.meta.get("duration_s", math.inf)) - 1.0
    )
    out["early_stall_ends"] = sum(r["early_ends"] for r in rows)
    dd = [r["detection_delay_s"] for r in eng_det]
    out["engaged_detection_delay_max_s"] = max(dd) if dd else None
    st = [x for r in rows if r["kind"] == "stuck" for x in r["decision_ratios"]]
    sl = [x for r in rows if r["kind"] == "stall_load" for x in r["decision_ratios"]]
    out["stuck_ratio_min"] = min(st) if st else None
    out["stall_ratio_max"] = max(sl) if sl else None
    peaks = cusum_peaks(result)
    out["cusum_peak_inner"], out["cusum_peak_outer"] = peaks if peaks else (None, None)
    mp = mean_peaks(result)
    out["mean_peak_inner"], out["mean_peak_outer"] = mp if mp else (None, None)
    for r in rows:
        s = r["surface"]
        out[f"sc_{s}_engaged"] = r["engaged"]
        out[f"sc_{s}_detection_delay_s"] = r["detection_delay_s"]
        out[f"sc_{s}_engaged_delay_s"] = r["engaged_delay_s"]
        out[f"sc_{s}_final_kind"] = r["final_kind"]
        out[f"sc_{s}_stall_end_delay_s"] = r["stall_end_delay_s"]
    return out


def campaign_scores(table: Any, *, confidence: float = 0.95) -> dict[str, Any]:
    """Campaign-level per-surface figures over the completed rows of a results table with
    :data:`SCORE_FIELDS` (pandas DataFrame). New ``ftmpc campaign --json`` keys:
    ``diagnosis_accuracy_final`` (finally correct / detected engaged faulted surfaces),
    ``not_engaged`` (count), ``false_alarms_per_hour``, ``stall_end_delay_p95_s``; plus the
    per-surface detection rate and delays, relapses and the measured decision margins."""
    import pandas as pd

    from ftmpc.campaign.stats import Proportion, distribution

    ok = table[table["status"] == "ok"]
    if "surfaces_faulted" not in ok:
        return {}

    def total(col: str) -> int:
        return int(pd.to_numeric(ok[col], errors="coerce").fillna(0).sum())

    eng, eng_det = total("surfaces_engaged"), total("surfaces_engaged_detected")
    final_ok, first_ok = total("surfaces_final_correct"), total("surfaces_first_correct")
    det_delays: list[float] = []
    eng_delays: list[float] = []
    stall_delays: list[float] = []
    for s in SURFACES:
        e = ok[f"sc_{s}_engaged"].fillna(False).astype(bool)
        det_delays += [float(v) for v in ok.loc[e, f"sc_{s}_detection_delay_s"].dropna()]
        if f"sc_{s}_engaged_delay_s" in ok:
            eng_delays += [float(v) for v in ok.loc[e, f"sc_{s}_engaged_delay_s"].dropna()]
        stall_delays += [float(v) for v in ok[f"sc_{s}_stall_end_delay_s"].dropna()]
    flown_h = float(ok["duration_s"].sum()) / 3600.0
    n_false = int(ok["false_alarms"].fillna(0).sum())
    stall_in_1s = sum(1 for d in stall_delays if d <= 1.0)
    ne = ok[pd.to_numeric(ok["not_engaged"], errors="coerce").fillna(0) > 0]
    listed = [
        {"case": int(c), "surfaces": str(x), "kind": str(k)}
        for c, x, k in zip(ne["case"], ne["not_engaged_surfaces"], ne["true_kind"], strict=True)
    ]
    sd = distribution(stall_delays, confidence)
    st_r = pd.to_numeric(ok["stuck_ratio_min"], errors="coerce").dropna()
    sl_r = pd.to_numeric(ok["stall_ratio_max"], errors="coerce").dropna()
    return {
        "diagnosis_accuracy_final": final_ok / eng_det if eng_det else None,
        "diagnosis_accuracy_first_per_surface": first_ok / eng_det if eng_det else None,
        "not_engaged": total("not_engaged"),
        "not_engaged_cases": listed,
        "not_engaged_any": total("not_engaged_any"),
        "false_alarms_per_hour": n_false / flown_h if flown_h > 0 else None,
        "stall_end_delay_p95_s": sd.get("p95"),
        "per_surface": {
            "faulted": total("surfaces_faulted"),
            "engaged": eng,
            "engaged_detected": eng_det,
            "final_correct": final_ok,
            "first_correct": first_ok,
            "detection_rate_engaged": Proportion(eng_det, eng, confidence).as_dict(),
            "diagnosis_accuracy_final": Proportion(final_ok, eng_det, confidence).as_dict(),
            "detection_delay_s": distribution(det_delays, confidence),
            "detection_delay_from_engagement_s": distribution(eng_delays, confidence),
            "stall_end_delay_s": sd,
            "stall_end_within_1s": Proportion(stall_in_1s, len(stall_delays), confidence).as_dict(),
            "stall_ends_missing": total("stall_ends_missing"),
            "early_stall_ends": total("early_stall_ends"),
            "relapses": total("relapses"),
            "relapse_final_stuck": total("relapse_final_stuck"),
        },
        "decision_margins": {
            "stuck_ratio_min": float(st_r.min()) if len(st_r) else None,
            "stuck_ratio_p5": float(np.percentile(st_r, 5)) if len(st_r) else None,
            "stall_ratio_max": float(sl_r.max()) if len(sl_r) else None,
            "stall_ratio_p95": float(np.percentile(sl_r, 95)) if len(sl_r) else None,
        },
    }


__all__ = [
    "ENGAGE_MARGIN_DEG",
    "ENGAGE_WINDOW_STEPS",
    "SCORE_FIELDS",
    "campaign_scores",
    "case_scores",
    "detectability_margins_deg",
    "engaged",
    "engagement_time",
    "false_alarms",
    "score_surfaces",
    "scoring_markdown",
    "write_scoring_report",
]


def _peak_rows(table: Any) -> list[str]:
    """Rows of :func:`scoring_markdown`: the sequential tests' fault-free peaks (max over
    the fault-free runs of ``cusum_peak_*`` / ``mean_peak_*``) against the default
    thresholds h, i.e. the margin the soak shows (skipped for columns no run recorded)."""
    from ftmpc.fault_detection import DEFAULT_CUSUM_THRESHOLD, DEFAULT_MEAN_THRESHOLD

    ff = table[(table["status"] == "ok") & (table["true_kind"] == "none")]
    rows = []
    for name, test, h in (
        ("cusum", "pair difference", (DEFAULT_CUSUM_THRESHOLD[0], DEFAULT_CUSUM_THRESHOLD[2])),
        ("mean", "pair mean", DEFAULT_MEAN_THRESHOLD),
    ):
        for q, pair in enumerate(("inner", "outer")):
            col = f"{name}_peak_{pair}"
            v = ff[col].dropna().astype(float) if col in ff.columns else ff.iloc[:0, :0]
            if len(v) == 0:
                continue
            rows.append(
                f"| {test} test, {pair} pair: fault-free peak (max, p99 over {len(v)} runs) / h | "
                f"{v.max():.2f}, {v.quantile(0.99):.2f} / {h[q]:g} (margin x{h[q] / v.max():.2f}) |"
            )
    return rows


def scoring_markdown(campaign_dir: str, plant: str = "jsbsim") -> str:
    """Markdown of the per-surface scoring of a campaign directory (its case records):
    the issue-8 figures, next to ``ftmpc report``'s. ``python -c "from ftmpc.scoring
    import write_scoring_report as w; w('DIR', 'OUT/scoring.md')"``."""
    from ftmpc.campaign import CampaignStore, results_table
    from ftmpc.campaign.stats import campaign_statistics

    store = CampaignStore(campaign_dir)
    table = results_table(store.records())
    table = table[table["plant"] == plant]
    stats = campaign_statistics(table)
    sc = stats["scoring"]
    ps = sc["per_surface"]

    def prop(d: dict[str, Any]) -> str:
        if not d or d.get("n", 0) == 0:
            return "n/a"
        lo, hi = d["clopper_pearson"]
        return f"{d['value']:.4f} ({d['k']}/{d['n']}; Clopper-Pearson 95 % {lo:.4f}-{hi:.4f})"

    def dist(d: dict[str, Any], unit: str) -> str:
        if not d or d.get("n", 0) == 0:
            return "n/a"
        return (
            f"n {d['n']}, median {d['p50']:.3f} {unit}, p95 {d['p95']:.3f} {unit}, max {d['max']:.3f} {unit}"
        )

    m = sc["decision_margins"]
    lines = [
        f"# Per-surface scoring (issue 8): `{store.spec()['name']}`",
        "",
        f"{len(table)} runs on the {plant} plant ({stats['faulted_runs']} faulted, "
        f"{stats['fault_free_runs']} fault-free), {ps['faulted']} faulted surfaces, "
        f"{ps['engaged']} engaged (`ftmpc.scoring`), {sc['not_engaged']} not engaged.",
        "",
        "| figure | value |",
        "|---|---|",
        f"| detection of engaged faulted surfaces | {prop(ps['detection_rate_engaged'])} |",
        f"| detection delay (engaged surfaces) | {dist(ps['detection_delay_s'], 's')} |",
        f"| detection delay from engagement (engaged surfaces) | "
        f"{dist(ps.get('detection_delay_from_engagement_s', {}), 's')} |",
        f"| final diagnosis accuracy (detected engaged surfaces) | {prop(ps['diagnosis_accuracy_final'])} |",
        f"| first diagnosis correct | {ps['first_correct']}/{ps['engaged_detected']} |",
        f"| stall-load end within 1.0 s of the release | {prop(ps['stall_end_within_1s'])} |",
        f"| stall-load end delay | {dist(ps['stall_end_delay_s'], 's')} |",
        f"| stall loads whose end was never declared | {ps['stall_ends_missing']} |",
        f"| ends declared while the stall load was active | {ps['early_stall_ends']} |",
        f"| relapses (detections after a declared end) | {ps['relapses']} |",
        f"| relapses ending stuck (true stall loads) | {ps['relapse_final_stuck']} |",
        f"| false alarms (all runs, start-up included) | {stats['false_alarms']} in "
        f"{float(table['duration_s'].sum()) / 3600:.2f} flight hours = "
        f"{sc['false_alarms_per_hour']:.3f} per hour |",
        f"| runs with a false alarm | {prop(stats['false_alarm_rate'])} |",
        f"| stuck J/J^th at the diagnosis: min, p5 | {m['stuck_ratio_min']}, {m['stuck_ratio_p5']} |",
        f"| stall-load J/J^th at the diagnosis: max, p95 | {m['stall_ratio_max']}, {m['stall_ratio_p95']} |",
        f"| not engaged (loose 0.2-deg criterion) | {sc['not_engaged_any']} |",
        *_peak_rows(table),
        "",
        "Not-engaged faulted surfaces (case, surfaces, kind):",
        "",
    ]
    lines += [f"- case {x['case']}: {x['surfaces']} ({x['kind']})" for x in sc["not_engaged_cases"]] or [
        "- none"
    ]
    return "\n".join(lines) + "\n"


def write_scoring_report(campaign_dir: str, out_path: str, plant: str = "jsbsim") -> str:
    """Write :func:`scoring_markdown` to ``out_path``; returns the path."""
    from pathlib import Path

    p = Path(out_path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(scoring_markdown(campaign_dir, plant))
    return str(p)
