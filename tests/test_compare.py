"""Linear vs nonlinear comparison (issue 5): event pairing, invariants, `ftmpc compare`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ftmpc.compare import compare_results, pair_events
from ftmpc.results import Event, RunResult


def test_events_are_paired_by_surface_kind_and_occurrence() -> None:
    a = [
        Event(2.0, "li", "detected"),
        Event(2.8, "li", "diagnosed_stuck"),
        Event(5.0, "li", "detected"),
        Event(0.5, "", "solver_fallback"),
    ]
    b = [Event(2.1, "li", "detected"), Event(3.0, "li", "diagnosed_stall_load")]
    pairs = {(p.surface, p.kind, p.occurrence): p for p in pair_events(a, b)}
    assert pairs[("li", "detected", 0)].dt_s == pytest.approx(-0.1)
    assert pairs[("li", "detected", 1)].t_linear is None
    assert pairs[("li", "detected", 1)].dt_s is None
    assert pairs[("li", "diagnosed_stuck", 0)].t_linear is None
    assert pairs[("li", "diagnosed_stall_load", 0)].t_jsbsim is None
    times = [min(x for x in (p.t_jsbsim, p.t_linear) if x is not None) for p in pair_events(a, b)]
    assert times == sorted(times)


@pytest.fixture(scope="module")
def linear_stuck() -> RunResult:
    from ftmpc.closed_loop import run_scenario
    from ftmpc.scenarios import get_scenario

    return run_scenario(get_scenario("stuck").with_(duration_s=6.0), plant="linear")


def test_a_run_compared_with_itself_differs_by_nothing(linear_stuck: RunResult) -> None:
    c = compare_results(linear_stuck, linear_stuck)
    assert c.nz_max_abs_diff_g == 0.0 and c.nz_rms_diff_g == 0.0
    assert all(v == 0.0 for v in c.position_max_abs_diff_deg.values())
    assert c.unmatched_events == 0
    assert all(p.dt_s == 0.0 for p in c.events)
    assert c.eps_nl["jsbsim"] == c.eps_nl["linear"]
    flat = c.flat()
    assert flat["events_matched"] == len(linear_stuck.events)
    assert json.loads(json.dumps(c.as_dict()))["scenario"] == linear_stuck.scenario


def _ftmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ftmpc.cli", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.jsbsim
def test_compare_cli_on_both_plants(tmp_path: Path) -> None:
    r = _ftmpc("compare", "stuck", "--duration-s", "8", "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in (
        "nz_max_abs_diff_g",
        "nz_rms_diff_g",
        "position_max_abs_diff_deg",
        "position_rms_diff_deg",
        "events",
        "eps_nl",
    ):
        assert key in d
    assert 0 < d["nz_rms_diff_g"] <= d["nz_max_abs_diff_g"] < 0.2
    assert set(d["position_max_abs_diff_deg"]) == {"li", "ri", "lo", "ro"}
    assert set(d["eps_nl"]) == {"jsbsim", "linear"}
    kinds = {(e["surface"], e["kind"]) for e in d["events"]}
    assert {("li", "fault_stuck_start"), ("ri", "fault_stuck_start")} <= kinds
    starts = [e for e in d["events"] if e["kind"] == "fault_stuck_start"]
    assert all(e["dt_s"] == 0.0 for e in starts)  # ground truth: same frame on both plants
    assert (tmp_path / "compare.png").stat().st_size > 5000
    assert (tmp_path / "jsbsim" / "series.parquet").exists()
    assert (tmp_path / "linear" / "series.parquet").exists()


def test_compare_rejects_an_unknown_scenario_in_one_line() -> None:
    r = _ftmpc("compare", "jammed")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "invalid choice: 'jammed'" in r.stderr
