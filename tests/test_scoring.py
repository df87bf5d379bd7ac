"""Per-surface scoring (issue 8, :mod:`ftmpc.scoring`) on synthetic runs with known truth."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest

from ftmpc.results import Event, RunResult
from ftmpc.scoring import (
    ENGAGE_WINDOW_STEPS,
    campaign_scores,
    case_scores,
    detectability_margins_deg,
    false_alarms,
    score_surfaces,
)

SURFACES = ("li", "ri", "lo", "ro")
TH = (0.3, 0.3, 0.23, 0.23)


def _run(
    events: list[Event],
    faults: list[dict[str, Any]],
    request: dict[str, tuple[float, float, float]] | None = None,
) -> RunResult:
    """10-s run at 0.04 s. ``request[s] = (t0, t1, excess)``: between t0 and t1 the command
    of s exceeds the plant's (faulted) lower travel by ``excess`` deg."""
    t = np.round(np.arange(0, 10, 0.04), 6)
    n = len(t)
    cols: dict[str, Any] = {}
    for s in SURFACES:
        cols[f"cmd_{s}"] = np.zeros(n)
        cols[f"travel_lower_{s}"] = np.full(n, -30.0)
        cols[f"travel_upper_{s}"] = np.full(n, 17.0)
    for f in faults:
        s = f["surface"]
        on = (t >= f["t_start_s"]) & (t < (f["t_end_s"] or 1e9))
        cols[f"travel_lower_{s}"][on] = 0.0  # lower side lost at 0 deg
        if f["kind"] == "stuck":
            cols[f"travel_upper_{s}"][on] = 0.0
    for s, (t0, t1, excess) in (request or {}).items():
        cols[f"cmd_{s}"][(t >= t0) & (t < t1)] = -excess
    series = pd.DataFrame(cols, index=pd.Index(t, name="t"))
    return RunResult(series, events, {"duration_s": 10.0, "faults": faults, "thresholds_deg": list(TH)})


def _stall(s: str, t0: float = 2.0, t1: float | None = 5.0) -> dict[str, Any]:
    return {"surface": s, "kind": "stall_load", "t_start_s": t0, "t_end_s": t1, "side": "negative"}


def test_relapse_final_diagnosis_and_stall_end_per_surface() -> None:
    ev = [
        Event(2.0, "li", "fault_stall_load_start"),
        Event(2.3, "li", "detected", "reason=partner"),
        Event(3.1, "li", "diagnosed_stuck", "ratio=2.5"),  # wrong first ...
        Event(3.5, "li", "stall_load_ended"),  # ... early end (before the 5.0 release)
        Event(3.9, "li", "detected", "reason=threshold_relapse"),
        Event(4.7, "li", "diagnosed_stall_load", "ratio=0.1"),  # ... right at the end
        Event(5.0, "li", "fault_stall_load_end"),
        Event(5.4, "li", "stall_load_ended"),
    ]
    r = _run(ev, [_stall("li")], {"li": (2.0, 3.0, 1.0)})
    (row,) = score_surfaces(r)
    assert row["engaged"] and row["detected"]
    assert row["detection_delay_s"] == pytest.approx(0.3)
    assert row["detection_reason"] == "partner"
    assert (row["first_kind"], row["final_kind"]) == ("stuck", "stall_load")
    assert not row["first_correct"] and row["final_correct"]
    assert row["relapses"] == 1 and not row["relapse_final_stuck"]
    assert row["early_ends"] == 1
    assert row["stall_end_delay_s"] == pytest.approx(0.4)
    assert row["decision_ratios"] == [2.5, 0.1]
    sc = case_scores(r)
    assert (sc["surfaces_engaged_detected"], sc["surfaces_final_correct"], sc["surfaces_first_correct"]) == (
        1,
        1,
        0,
    )


def test_not_engaged_needs_a_request_beyond_the_detectability_amount_for_a_window() -> None:
    margin = detectability_margins_deg(TH)
    assert margin[0] == pytest.approx(0.3 / 0.5848, rel=1e-3)
    short = ENGAGE_WINDOW_STEPS - 2
    faults = [_stall("li"), _stall("lo")]
    r = _run(
        [Event(2.0, "li", "fault_stall_load_start"), Event(2.0, "lo", "fault_stall_load_start")],
        faults,
        {
            "li": (2.0, 2.0 + 0.04 * short, 2.0),  # large but too short
            "lo": (2.0, 3.0, margin[2] + 0.05),
        },
    )  # just over, for 1 s
    rows = {x["surface"]: x for x in score_surfaces(r)}
    assert not rows["li"]["engaged"] and rows["li"]["engaged_any"]
    assert rows["lo"]["engaged"] and not rows["lo"]["detected"]
    sc = case_scores(r)
    assert (sc["not_engaged"], sc["not_engaged_surfaces"]) == (1, "li")
    assert sc["surfaces_engaged"] == 1 and sc["surfaces_engaged_detected"] == 0


def test_a_detected_fault_counts_as_engaged() -> None:
    r = _run(
        [Event(2.0, "ri", "fault_stuck_start"), Event(2.2, "ri", "detected")],
        [{"surface": "ri", "kind": "stuck", "t_start_s": 2.0, "t_end_s": None, "side": "auto"}],
    )
    (row,) = score_surfaces(r)
    assert row["engaged"] and row["final_kind"] == "none" and not row["final_correct"]


def test_false_alarms_include_start_up_and_pre_onset() -> None:
    ev = [
        Event(0.0, "lo", "detected"),
        Event(1.0, "li", "detected"),
        Event(2.0, "li", "fault_stall_load_start"),
        Event(2.2, "li", "detected"),
    ]
    fa = false_alarms(_run(ev, [_stall("li")]))
    assert [(x["t"], x["surface"]) for x in fa] == [(0.0, "lo"), (1.0, "li")]


def test_campaign_scores_aggregate_per_surface() -> None:
    from ftmpc.campaign.stats import case_statistics

    ok = _run(
        [
            Event(2.0, "li", "fault_stall_load_start"),
            Event(2.3, "li", "detected"),
            Event(3.1, "li", "diagnosed_stall_load", "ratio=0.1"),
            Event(5.0, "li", "fault_stall_load_end"),
            Event(5.3, "li", "stall_load_ended"),
        ],
        [_stall("li")],
        {"li": (2.0, 3.0, 1.0)},
    )
    ff = _run([Event(4.0, "ro", "detected")], [])
    rows = []
    for k, r in enumerate((ok, ff)):
        st = case_statistics(
            r.__class__(
                r.series.assign(
                    nz_ref=1.0,
                    nz_true=1.0,
                    eps_nl=0.0,
                    eps_nl_g=0.0,
                    iterations=10,
                    status="solved",
                    phi_deg=0.0,
                    cas_kt=335.0,
                    **{f"J_{s}": 0.0 for s in SURFACES},
                    **{f"pos_{s}": 0.0 for s in SURFACES},
                ),
                r.events,
                {**r.meta, "nz_limits_g": [0.8, 1.2]},
            )
        )
        rows.append({"case": k, "status": "ok", **st})
    out = campaign_scores(pd.DataFrame(rows))
    assert out["diagnosis_accuracy_final"] == 1.0
    assert out["not_engaged"] == 0
    assert out["false_alarms_per_hour"] == pytest.approx(1 / (20.0 / 3600.0))
    assert out["stall_end_delay_p95_s"] == pytest.approx(0.3)


def test_engagement_time_ignores_single_sample_crossings_and_references_the_delay() -> None:
    """A jam set in at 2.0 s while the command only crosses δf for single samples (level
    flight, turbulence rejection) engages when a window of requests reaches the margin:
    at 3.0 s here. The onset-referenced delay (metric of record) stays 1.3 s; the
    engagement-referenced one is 0.3 s."""
    r = _run(
        [Event(2.0, "li", "fault_stall_load_start"), Event(3.3, "li", "detected", "reason=threshold")],
        [_stall("li")],
        {"li": (3.0, 4.0, 0.5)},
    )
    series = r.series.copy()
    t = series.index.to_numpy()
    for tk in (2.1, 2.5):  # single 0.5-deg requests, 0.4 s apart: RMS over 10 = 0.16 < 0.2
        series.iloc[int(np.argmin(abs(t - tk))), series.columns.get_loc("cmd_li")] = -0.5
    r = RunResult(series, r.events, r.meta)
    (row,) = score_surfaces(r)
    assert row["engagement_s"] == pytest.approx(3.0)
    assert row["detection_delay_s"] == pytest.approx(1.3)
    assert row["engaged_delay_s"] == pytest.approx(0.3)
    assert case_scores(r)["sc_li_engaged_delay_s"] == pytest.approx(0.3)


def test_requests_after_the_detection_do_not_set_the_engagement() -> None:
    """Detected at 2.3 s on a small request; the probe asks for the jammed side at 3 s.
    The engagement reference falls back to the onset: both delays are 0.3 s."""
    r = _run(
        [Event(2.0, "li", "fault_stall_load_start"), Event(2.3, "li", "detected", "reason=partner")],
        [_stall("li")],
        {"li": (3.0, 4.0, 0.5)},
    )
    (row,) = score_surfaces(r)
    assert row["engagement_s"] is None
    assert row["engaged_delay_s"] == pytest.approx(row["detection_delay_s"]) == pytest.approx(0.3)


def test_mean_peaks_reads_the_recorded_pair_mean_statistic_until_the_first_detection() -> None:
    """``mean_peaks`` (issue 8, session 7) is a pure function of the recorded telemetry:
    the max of S+ and S- per pair up to and including the first detection's step, the
    whole run without one; None without the columns (older results) or with the test
    off (NaN). (case_scores carries it as mean_peak_inner / mean_peak_outer.)"""
    from ftmpc.scoring import SCORE_FIELDS, mean_peaks

    t = np.round(np.arange(6) * 0.04, 2)
    cols = {
        "mean_up_inner": [0.0, 1.0, 2.0, 0.0, 9.0, 0.0],
        "mean_dn_inner": [0.5, 0.0, 0.0, 3.0, 0.0, 0.0],
        "mean_up_outer": [0.0, 0.2, 0.0, 0.0, 0.0, 7.0],
        "mean_dn_outer": [0.0, 0.0, 0.4, 0.0, 0.0, 0.0],
    }
    s = pd.DataFrame(cols, index=t)
    assert mean_peaks(RunResult(s)) == (9.0, 7.0)
    det = [Event(0.12, "li", "detected", "reason=mean")]
    assert mean_peaks(RunResult(s, det)) == (3.0, 0.4)  # up to the detection's step
    assert mean_peaks(RunResult(s.drop(columns=["mean_up_outer"]))) is None
    assert mean_peaks(RunResult(s * np.nan)) is None
    assert {"mean_peak_inner", "mean_peak_outer"} <= set(SCORE_FIELDS)
