"""Campaigns (issue 5): spec validation, derived seeds, execution, resume after SIGKILL,
failures recorded, 1 vs 2 workers, the Dask executor, statistics, reports, calibration.

The machinery is exercised on the linear plant with 8-s runs (a case costs ~0.4 s); the
JSBSim tests check that a turbulent JSBSim case gives the same result in a worker process
as alone in this process, and that a campaign on both plants produces its comparison.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ftmpc.campaign import (
    CampaignStore,
    calibrate_campaign,
    case_at,
    case_seed_sequence,
    deterministic_view,
    execute_case,
    generate_cases,
    holdout_split,
    load_campaign,
    parse_campaign,
    run_campaign,
)
from ftmpc.campaign.stats import (
    case_statistics,
    clopper_pearson_interval,
    quantile_interval,
    wilson_interval,
)
from ftmpc.errors import ConfigError
from ftmpc.results import Event, RunResult

TINY = """
[campaign]
name = "tiny"
cases = 10
seed = 20240611
duration_s = 8.0
plant = "linear"
realizations = 2

[reference]
doublets = [{ start_s = 0.04, half_s = 3.0, amplitude_g = 0.3 }]

[fault]
kind = { choice = ["none", "stuck", "stall_load"], weights = [1, 2, 2] }
surfaces = { choice = ["inner", "outer", "li", "ro"] }
time_s = { uniform = [1.5, 3.0] }
stall_duration_s = { uniform = [1.0, 3.0] }

[sensors]
noise_std = { nz = 0.002 }
noise_scale = { choice = [0.0, 1.0] }
"""


def _spec(text: str = TINY, **changes: Any) -> Any:
    data = tomllib.loads(text)
    for dotted, value in changes.items():
        table, key = dotted.split("__")
        data.setdefault(table, {})[key] = value
    return parse_campaign(data)


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("spec") / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, pd.DataFrame, float]:
    """The tiny campaign, uninterrupted, on one worker process (with its wall time)."""
    out = tmp_path_factory.mktemp("ref") / "campaign"
    run = run_campaign(_spec(), out, workers=1, progress=False)
    assert run.completed == 10 and run.failed == 0
    return out, pd.read_parquet(out / "results.parquet"), run.wall_time_s


# --- seeds ------------------------------------------------------------------------------
def test_case_seeds_are_spawn_children_of_the_campaign_seed() -> None:
    children = np.random.SeedSequence(20240611).spawn(10)
    for i, child in enumerate(children):
        assert np.array_equal(case_seed_sequence(20240611, i).generate_state(4), child.generate_state(4))


def test_derived_seeds_are_stable_and_independent_of_the_number_of_cases() -> None:
    full = generate_cases(_spec())
    # Pinned: a change of the derivation scheme would silently change every campaign.
    assert [(c.fault_kind, c.surfaces_label, c.realization) for c in full[:4]] == [
        ("stall_load", "li", 1),
        ("stuck", "ro", 1),
        ("stuck", "ro", 1),
        ("stuck", "inner", 0),
    ]
    assert (full[0].turbulence_seed, full[0].noise_seed) == (598836625, 89193107)
    assert full[0].fault_time_s == pytest.approx(2.469, abs=5e-4)
    bigger = _spec(campaign__cases=1000)
    assert all(case_at(bigger, i) == full[i] for i in range(10))
    assert generate_cases(_spec(), limit=3) == full[:3]


def test_per_case_seeds_without_shared_realizations_differ() -> None:
    cases = generate_cases(_spec(campaign__realizations=0))
    assert len({c.turbulence_seed for c in cases}) == len(cases)
    assert len({c.noise_seed for c in cases}) == len(cases)


def test_changing_one_dimension_leaves_the_draws_of_the_others() -> None:
    a = generate_cases(_spec())
    b = generate_cases(_spec(fault__side={"choice": ["positive", "negative"]}))
    assert [c.fault_time_s for c in a] == [c.fault_time_s for c in b]
    assert [c.surfaces for c in a] == [c.surfaces for c in b]


def test_grid_spans_the_product_and_sets_the_number_of_cases() -> None:
    data = tomllib.loads(TINY.replace("cases = 10\n", ""))
    data["fault"].update(kind={"grid": ["stuck", "stall_load"]}, surfaces={"grid": ["inner", "outer", "li"]})
    spec = parse_campaign(data)
    cases = generate_cases(spec)
    assert len(cases) == 6
    assert [(c.fault_kind, c.surfaces_label) for c in cases] == [
        ("stuck", "inner"),
        ("stuck", "outer"),
        ("stuck", "li"),
        ("stall_load", "inner"),
        ("stall_load", "outer"),
        ("stall_load", "li"),
    ]


# --- bad campaign files -----------------------------------------------------------------
def _c(campaign: dict[str, Any] | None = None, **tables: Any) -> dict[str, Any]:
    """A campaign document: seed 1, 2 cases, plus ``campaign`` keys and other tables."""
    return {"campaign": {"seed": 1, "cases": 2, **(campaign or {})}, **tables}


STUCK = {"kind": "stuck"}
BAD = [
    (_c({"worker": 3}), "unknown key(s) 'worker'"),
    (_c(faults={}), "unknown table(s) [faults]"),
    (_c(fault={"kind": {"choice": []}}), "[fault] kind: empty distribution"),
    (_c(fault={"kind": {"choise": ["stuck"]}}), "unknown key(s) 'choise'"),
    (
        _c({"duration_s": 10.0}, fault={**STUCK, "time_s": {"uniform": [1.0, 12.0]}}),
        "[fault] time_s: fault time 12 s is at or after the end of the run",
    ),
    (_c({"duration_s": 10.0}, fault={**STUCK, "time_s": 10.0}), "at or after the end of the run"),
    (_c(fault={**STUCK, "surfaces": {"choice": ["inner", "lx"]}}), "[fault] surfaces: unknown surface 'lx'"),
    (_c(fault={"surfaces": "li+ra"}), "unknown surface 'ra'"),
    (_c(fault={"kind": "jammed"}), "unknown fault kind 'jammed'"),
    (_c({"plant": "both"}, environment={"turbulence": "light"}), "the linear plant has no turbulence model"),
    (_c({"plant": "flightgear"}), "unknown plant 'flightgear'"),
    (
        _c({"duration_s": 10.0}, fault={"kind": "stall_load", "time_s": 8.0, "stall_duration_s": 5.0}),
        "ends at 13 s, after the end",
    ),
    (_c(fault={"kind": {"choice": ["stuck"], "weights": [1, 2]}}), "2 weights for 1 choices"),
    ({"campaign": {"cases": 2}}, "[campaign] seed is required"),
    ({"campaign": {"seed": 1}}, "cases is required"),
    (_c({"cases": 0}), "cases must be an integer"),
    (
        _c(sensors={"delay_frames": {"uniform": [1, 4]}}),
        "[sensors] delay_frames: a uniform distribution needs a continuous dimension",
    ),
    (_c(fault={"kind": ["stuck", "none"]}), "a list is ambiguous"),
    (_c(sensors={"noise_std": {"gyro": 0.1}}), "unknown channel 'gyro'"),
    (_c(controller={"thresholds_deg": [0.1, 0.1]}), "[controller] thresholds_deg must be 4 numbers"),
    (_c(flight={"point": {"altitude_ft": 1e6, "cas_kt": 300}}), "[flight] point: FlightPoint.altitude_ft"),
    (_c(flight={"point": {"altitude": 1000, "cas_kt": 300}}), "unknown key(s) 'altitude'"),
    (_c(reference={"doublets": [{"start_s": 0, "half_s": -1, "amplitude_g": 0.1}]}), "bad doublet"),
]


@pytest.mark.parametrize(("data", "needle"), BAD, ids=[b[1][:40] for b in BAD])
def test_bad_campaigns_are_rejected_naming_the_problem(data: dict[str, Any], needle: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_campaign(data)
    assert needle in str(exc.value)


def test_cli_rejects_a_bad_file_in_one_line_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ftmpc.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(
        TINY.replace(
            'surfaces = { choice = ["inner", "outer", "li", "ro"] }',
            'surfaces = { choice = ["inner", "rear"] }',
        )
    )
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["campaign", str(bad), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "bad.toml: [fault] surfaces: unknown surface 'rear'" in err
    assert not out.exists()
    bad.write_text("[campaign\nseed = 1")
    with pytest.raises(SystemExit):
        main(["campaign", str(bad), "--out", str(out)])
    assert "not valid TOML" in capsys.readouterr().err


# --- execution --------------------------------------------------------------------------
def test_records_table_and_summary(reference_run: tuple[Path, pd.DataFrame, float]) -> None:
    out, table, _ = reference_run
    assert list(table["case"]) == list(range(10))
    assert set(table["plant"]) == {"linear"}
    records = CampaignStore(out).records()
    assert sorted(records) == list(range(10))
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "cases",
        "completed",
        "failed",
        "detection_rate",
        "false_alarm_rate",
        "diagnosis_accuracy",
        "nz_violation_rate",
    ):
        assert key in summary
    assert summary["cases"] == summary["completed"] == 10
    ff = table[table["fault_kind"] == "none"]
    assert len(ff) == 3 and (ff["tracking_rmse_vs_fault_free_g"] == 0).all()
    faulted = table[table["fault_kind"] != "none"]
    assert faulted["tracking_rmse_vs_fault_free_g"].notna().all()
    # The fault-free twins were cached per unique configuration (2 realizations x 2 noise scales).
    assert len(list((out / "baselines").glob("*.parquet"))) <= 4


def test_a_case_reruns_alone_bit_for_bit(reference_run: tuple[Path, pd.DataFrame, float]) -> None:
    out, _, _ = reference_run
    records = CampaignStore(out).records()
    for i in (0, 7):  # a stall load on one surface, one on the inner pair
        alone = execute_case(case_at(_spec(), i))
        for key in ("status", "case_spec", "comparison"):
            assert alone[key] == records[i][key]
        for plant, run in alone["runs"].items():
            assert run["stats"] == records[i]["runs"][plant]["stats"]
            assert run["events"] == records[i]["runs"][plant]["events"]


def test_one_and_two_workers_give_identical_results(
    reference_run: tuple[Path, pd.DataFrame, float], tmp_path: Path
) -> None:
    _, one, t1 = reference_run
    run = run_campaign(_spec(), tmp_path / "two", workers=2, progress=False)
    two = pd.read_parquet(tmp_path / "two" / "results.parquet")
    pd.testing.assert_frame_equal(deterministic_view(one), deterministic_view(two))
    assert run.ran == 10
    print(f"tiny campaign: 1 worker {t1:.1f} s, 2 workers {run.wall_time_s:.1f} s")


def test_sigkill_mid_run_then_resume_loses_and_repeats_nothing(
    reference_run: tuple[Path, pd.DataFrame, float], tiny_file: Path, tmp_path: Path
) -> None:
    _, uninterrupted, _ = reference_run
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ftmpc.cli",
            "campaign",
            str(tiny_file),
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-progress",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "cases").glob("case-*.json"))) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the campaign finished before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its worker process
        proc.wait(timeout=30)
    before = {p.name: (p.stat().st_mtime_ns, p.read_text()) for p in (out / "cases").glob("case-*.json")}
    assert 3 <= len(before) < 10
    run = run_campaign(_spec(), out, workers=0, resume=True, progress=False)
    assert run.already_done == len(before) and run.ran == 10 - len(before)
    for name, (mtime, text) in before.items():  # finished cases were not rerun or rewritten
        p = out / "cases" / name
        assert p.stat().st_mtime_ns == mtime and p.read_text() == text
    final = pd.read_parquet(out / "results.parquet")
    assert sorted(final["case"]) == list(range(10))  # every case exactly once
    pd.testing.assert_frame_equal(deterministic_view(final), deterministic_view(uninterrupted))
    assert not list((out / "cases").glob(".*.tmp"))


def test_limit_runs_the_first_cases_and_resume_completes(
    reference_run: tuple[Path, pd.DataFrame, float], tmp_path: Path
) -> None:
    _, uninterrupted, _ = reference_run
    out = tmp_path / "limited"
    run = run_campaign(_spec(), out, workers=0, limit=2, progress=False)
    assert (run.cases, run.ran) == (2, 2)
    part = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(deterministic_view(part), deterministic_view(uninterrupted.iloc[:2]))
    from ftmpc.campaign.report import write_report

    rep = write_report(out)  # a partial campaign reports too
    assert "2 of 10 cases finished" in rep.markdown.read_text()


def test_a_directory_is_not_overwritten_or_resumed_with_another_spec(
    reference_run: tuple[Path, pd.DataFrame, float],
) -> None:
    out, _, _ = reference_run
    with pytest.raises(ConfigError, match="pass --resume"):
        run_campaign(_spec(), out, workers=0, progress=False)
    with pytest.raises(ConfigError, match="another spec or other FD thresholds"):
        run_campaign(_spec(campaign__seed=3), out, workers=0, resume=True, progress=False)
    with pytest.raises(ConfigError, match="another spec"):
        run_campaign(
            _spec().with_controller(thresholds_deg=(1.0, 1.0, 1.0, 1.0)),
            out,
            workers=0,
            resume=True,
            progress=False,
        )


def test_a_case_that_raises_is_recorded_and_the_others_run(tmp_path: Path) -> None:
    # 80 kt does not trim: aircraft.errors.TrimError in every other case of the grid.
    spec = _spec(
        campaign__cases=4,
        flight__point={"grid": [{"altitude_ft": 12500, "cas_kt": 335}, {"altitude_ft": 12500, "cas_kt": 80}]},
        fault__kind="stuck",
    )
    run = run_campaign(spec, tmp_path / "c", workers=0, progress=False)
    assert (run.completed, run.failed) == (2, 2)
    recs = CampaignStore(tmp_path / "c").records()
    for i in (1, 3):
        err = recs[i]["runs"]["linear"]["error"]
        assert err["type"] == "TrimError" and "80 kt" in err["message"]
        assert "Traceback" in err["traceback"] and "TrimError" in err["traceback"]
    assert recs[0]["status"] == recs[2]["status"] == "ok"
    table = pd.read_parquet(tmp_path / "c" / "results.parquet")
    assert list(table["status"]) == ["ok", "failed", "ok", "failed"]
    assert list(table["error_type"].fillna("")) == ["", "TrimError", "", "TrimError"]
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary["failed"] == 2 and len(summary["failures"]) == 2


def test_dask_executor_on_a_local_cluster(
    reference_run: tuple[Path, pd.DataFrame, float],
    tiny_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    distributed = pytest.importorskip("distributed")
    from ftmpc.cli import main

    _, uninterrupted, _ = reference_run
    with distributed.LocalCluster(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        assert (
            main(
                [
                    "campaign",
                    str(tiny_file),
                    "--out",
                    str(tmp_path / "d"),
                    "--limit",
                    "3",
                    "--scheduler",
                    cluster.scheduler_address,
                    "--no-progress",
                    "--json",
                ]
            )
            == 0
        )
    summary = json.loads(capsys.readouterr().out)
    assert (summary["cases"], summary["completed"], summary["workers"]) == (3, 3, None)
    table = pd.read_parquet(tmp_path / "d" / "results.parquet")
    pd.testing.assert_frame_equal(deterministic_view(table), deterministic_view(uninterrupted.iloc[:3]))


def test_scheduler_without_a_cluster_fails_in_one_line(
    tiny_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    from ftmpc.cli import main

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), pytest.raises(SystemExit) as exc:
        main(
            [
                "campaign",
                str(tiny_file),
                "--out",
                str(tmp_path / "x"),
                "--scheduler",
                "tcp://127.0.0.1:9",
                "--no-progress",
            ]
        )
    assert exc.value.code == 2
    assert "cannot connect to the Dask scheduler" in capsys.readouterr().err


def test_campaign_cli_json_and_report(
    reference_run: tuple[Path, pd.DataFrame, float], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ftmpc.cli import main

    out, _, _ = reference_run
    assert main(["report", str(out), "--out", str(tmp_path / "rep"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    names = {Path(f).name for f in d["figures"]}
    assert names == {"confusion_matrix.png", "delays.png", "nz_violation.png", "tracking_error.png"}
    assert all(Path(f).stat().st_size > 5000 for f in d["figures"])
    md = Path(d["markdown"]).read_text()
    for needle in ("detection rate", "Confusion matrix", "Wilson", "| stuck |", "detection delay"):
        assert needle in md
    with pytest.raises(SystemExit):
        main(["report", str(tmp_path)])
    assert "not a campaign directory" in capsys.readouterr().err


# --- statistics -------------------------------------------------------------------------
def test_binomial_intervals_match_known_values() -> None:
    assert wilson_interval(0, 10) == pytest.approx([0.0, 0.2775], abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx([0.2366, 0.7634], abs=1e-4)
    assert clopper_pearson_interval(0, 10) == pytest.approx([0.0, 1 - 0.025**0.1], abs=1e-9)
    assert clopper_pearson_interval(10, 10) == pytest.approx([0.025**0.1, 1.0], abs=1e-9)
    assert wilson_interval(0, 0) is None and clopper_pearson_interval(0, 0) is None


def test_median_interval_from_order_statistics() -> None:
    x = list(range(1, 21))  # n = 20: the 95 % interval of the median is [x_(6), x_(15)]
    assert quantile_interval(x, 0.5) == [6.0, 15.0]
    assert quantile_interval([1.0, 2.0], 0.5) == [None, None]


def _synthetic(events: list[Event], faults: list[dict[str, Any]]) -> RunResult:
    t = np.round(np.arange(0, 10, 0.04), 6)
    n = len(t)
    cols: dict[str, Any] = {
        "nz_ref": np.ones(n),
        "nz_true": np.ones(n),
        "eps_nl": np.zeros(n),
        "eps_nl_g": np.zeros(n),
        "iterations": np.full(n, 10),
        "status": ["solved"] * n,
        "step_ms": np.ones(n),
        "solve_ms": np.ones(n),
    }
    cols["nz_true"][100:110] = 1.25  # 0.05 g above the limit for 0.4 s
    for s in ("li", "ri", "lo", "ro"):
        cols[f"J_{s}"] = np.zeros(n)
        cols[f"cmd_{s}"] = np.zeros(n)
        cols[f"pos_{s}"] = np.zeros(n)
    cols["phi_deg"] = np.zeros(n)
    cols["cas_kt"] = np.full(n, 335.0)
    series = pd.DataFrame(cols, index=pd.Index(t, name="t"))
    return RunResult(
        series, events, {"nz_limits_g": [0.8, 1.2], "ts": 0.04, "duration_s": 10.0, "faults": faults}
    )


def test_case_statistics_on_a_synthetic_run() -> None:
    faults = [
        {"surface": s, "kind": "stall_load", "t_start_s": 2.0, "t_end_s": 5.0, "side": "auto"}
        for s in ("li", "ri")
    ]
    ev = [
        Event(1.0, "lo", "detected"),  # before the fault, on a healthy surface
        Event(2.0, "li", "fault_stall_load_start"),
        Event(2.0, "ri", "fault_stall_load_start"),
        Event(2.3, "li", "detected"),
        Event(2.5, "ri", "detected"),
        Event(3.1, "li", "diagnosed_stall_load"),
        Event(3.3, "ri", "diagnosed_stuck"),
        Event(4.8, "li", "stall_load_ended"),
        Event(5.0, "li", "fault_stall_load_end"),
        Event(5.0, "ri", "fault_stall_load_end"),
    ]
    st = case_statistics(_synthetic(ev, faults), fault_free=_synthetic([], []))
    assert st["true_kind"] == "stall_load" and st["fault_surfaces"] == "li+ri"
    assert st["detected"] and st["all_surfaces_detected"]
    assert st["detection_delay_s"] == pytest.approx(0.3)
    assert st["detection_delay_max_s"] == pytest.approx(0.5)
    assert st["nz_outside_fraction"] == pytest.approx(10 / 250)
    assert st["rate_limited_step_fraction"] == 0.0 and st["bank_max_deg"] == 0.0
    assert st["diagnosed_kind"] == "mixed" and st["diagnosis_correct"] is False
    assert st["diagnosis_delay_s"] == pytest.approx(1.1)
    assert st["stall_end_detection_delay_s"] == pytest.approx(-0.2)
    assert (st["false_alarms"], st["false_alarm_surfaces"]) == (1, "lo")
    assert st["nz_violation_max_g"] == pytest.approx(0.05)
    assert st["nz_time_outside_s"] == pytest.approx(0.4)
    assert st["nz_violated"]
    assert st["tracking_rmse_vs_fault_free_g"] == 0.0
    clean = case_statistics(_synthetic([], []))
    assert clean["true_kind"] == "none" and clean["detected"] is None
    assert clean["false_alarms"] == 0 and clean["diagnosed_kind"] == "none"


# --- calibration at scale ---------------------------------------------------------------
def test_calibration_campaign_with_held_out_false_alarm_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ftmpc.cli import main

    text = TINY.replace("cases = 10", "cases = 6").replace("realizations = 2", "realizations = 0")
    text = text.replace("duration_s = 8.0", "duration_s = 6.0").replace(
        'kind = { choice = ["none", "stuck", "stall_load"], weights = [1, 2, 2] }', 'kind = "none"'
    )
    cfg = tmp_path / "ff.toml"
    cfg.write_text(text)
    assert (
        main(
            [
                "calibrate-campaign",
                str(cfg),
                "--out",
                str(tmp_path / "cal"),
                "--margin",
                "1.5",
                "--holdout",
                "0.34",
                "--workers",
                "0",
                "--no-progress",
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    _, hold_idx = holdout_split(load_campaign(cfg), 6, 0.34)
    assert (d["calibration_cases"], d["holdout_cases"]) == (4, 2) and len(hold_idx) == 2
    for th, peak in zip(d["thresholds_deg"], d["peaks_deg"], strict=True):
        assert th >= 1.5 * peak - 1e-12
    fa = d["holdout_false_alarm_rate"]
    assert fa["n"] == 2 and fa["wilson"] is not None
    written = json.loads((tmp_path / "cal" / "thresholds.json").read_text())
    assert written["thresholds_deg"] == d["thresholds_deg"]
    held = pd.read_parquet(tmp_path / "cal" / "holdout" / "results.parquet")
    assert sorted(held["case"]) == hold_idx  # the held-out cases, rerun with the new thresholds
    with pytest.raises(ConfigError, match="must be fault-free"):
        calibrate_campaign(_spec(), tmp_path / "bad", workers=0, progress=False)


def test_one_case_alone_from_the_cli_keeps_its_time_series(
    reference_run: tuple[Path, pd.DataFrame, float],
    tiny_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from ftmpc.cli import main

    out, _, _ = reference_run
    assert main(["campaign", str(tiny_file), "--out", str(tmp_path / "c3"), "--case", "3", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["runs"]["linear"]["stats"] == CampaignStore(out).records()[3]["runs"]["linear"]["stats"]
    series = RunResult.load(tmp_path / "c3" / "linear").series
    assert series.index[-1] == pytest.approx(8.0 - 0.04)


# --- JSBSim -----------------------------------------------------------------------------
JSBSIM_TURBULENT = """
[campaign]
name = "turbulent"
cases = 1
seed = 5
duration_s = 8.0
plant = "jsbsim"

[reference]
doublets = [{ start_s = 0.04, half_s = 3.0, amplitude_g = 0.3 }]

[fault]
kind = "stuck"
surfaces = "inner"
time_s = 2.0

[environment]
turbulence = "light"
"""


@pytest.mark.jsbsim
def test_turbulent_jsbsim_case_in_a_worker_equals_the_case_alone(tmp_path: Path) -> None:
    spec = parse_campaign(tomllib.loads(JSBSIM_TURBULENT))
    run_campaign(spec, tmp_path / "t", workers=1, progress=False)
    rec = CampaignStore(tmp_path / "t").records()[0]
    alone = execute_case(case_at(spec, 0))
    assert rec["status"] == alone["status"] == "ok"
    assert rec["runs"]["jsbsim"]["stats"] == alone["runs"]["jsbsim"]["stats"]
    assert rec["runs"]["jsbsim"]["events"] == alone["runs"]["jsbsim"]["events"]
    assert rec["runs"]["jsbsim"]["stats"]["tracking_rmse_vs_fault_free_g"] > 0


@pytest.mark.jsbsim
def test_campaign_on_both_plants_compares_every_case(tmp_path: Path) -> None:
    text = (
        JSBSIM_TURBULENT.replace('plant = "jsbsim"', 'plant = "both"')
        .replace('turbulence = "light"', 'turbulence = "none"')
        .replace("cases = 1", "cases = 2")
        .replace('kind = "stuck"', 'kind = { grid = ["stuck", "none"] }')
    )
    spec = parse_campaign(tomllib.loads(text))
    run_campaign(spec, tmp_path / "b", workers=0, progress=False)
    table = pd.read_parquet(tmp_path / "b" / "results.parquet")
    assert sorted(zip(table["case"], table["plant"], strict=True)) == [
        (0, "jsbsim"),
        (0, "linear"),
        (1, "jsbsim"),
        (1, "linear"),
    ]
    cmp = pd.read_parquet(tmp_path / "b" / "comparison.parquet")
    assert list(cmp["case"]) == [0, 1]
    assert (cmp["nz_max_abs_diff_g"] > 0).all()
    assert (cmp["nz_rms_diff_g"] <= cmp["nz_max_abs_diff_g"]).all()
    rec = CampaignStore(tmp_path / "b").records()[0]
    kinds = {(p["surface"], p["kind"]) for p in rec["comparison"]["events"]}
    assert ("li", "fault_stuck_start") in kinds
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["plant"] == "jsbsim" and set(summary["by_plant"]) == {"jsbsim", "linear"}
    assert summary["comparison"]["cases"] == 2
    from ftmpc.campaign.report import write_report

    rep = write_report(tmp_path / "b")
    assert "comparison.png" in {f.name for f in rep.figures}
    assert "## JSBSim vs linear plant" in rep.markdown.read_text()


def test_example_campaigns_are_valid() -> None:
    root = Path(__file__).resolve().parents[1] / "examples"
    small = load_campaign(root / "campaign_small.toml")
    big = load_campaign(root / "campaign_200.toml")
    assert big.n_cases >= 200 and big.plant == "jsbsim"
    cases = generate_cases(big)
    kinds = {c.fault_kind for c in cases}
    assert kinds == {"none", "stuck", "stall_load"}
    assert {c.turbulence for c in cases} == {"light"}
    assert len({c.surfaces_label for c in cases if c.surfaces_label}) >= 3
    assert small.n_cases >= 1


def test_each_fault_free_twin_runs_once_whatever_the_worker_count(tmp_path: Path) -> None:
    """Issue 10 item 4: with shared realizations, every twin is run exactly once, by one
    worker, however many workers ask for it; and the results equal the in-process ones."""
    spec = parse_campaign(tomllib.loads(TINY.replace("cases = 10", "cases = 6")))
    cases = generate_cases(spec)
    keys = {c.baseline_key("linear") for c in cases if c.fault_kind != "none"}
    provided = {c.baseline_key("linear") for c in cases if c.fault_kind == "none"}
    expected = len(keys - provided)
    assert expected >= 1  # the check needs twins that no fault-free case provides
    two = run_campaign(spec, tmp_path / "two", workers=2, progress=False)
    here = run_campaign(spec, tmp_path / "here", workers=0, progress=False)
    assert two.twin_runs == here.twin_runs == expected
    pd.testing.assert_frame_equal(
        deterministic_view(CampaignStore(tmp_path / "two").table()),
        deterministic_view(CampaignStore(tmp_path / "here").table()),
    )


@pytest.mark.jsbsim
def test_distinct_turbulence_seeds_give_distinct_turbulence() -> None:
    """Issue 11 item 10: JSBSim's generator folds seeds 0 and 1 (and 2**31 - 1) into one
    state; through :func:`aircraft.plant.jsbsim_seed` every seed gives its own gusts."""
    from aircraft.flight_point import FlightPoint
    from aircraft.jsbsim_plant import JSBSimAircraft
    from aircraft.plant import MAX_TURBULENCE_SEED, PlantConfig

    def gusts(seed: int) -> tuple[float, ...]:
        a = JSBSimAircraft(turbulence="light", seed=seed)
        a.trim(FlightPoint())
        out = []
        for _ in range(60):
            a.fdm.run()
            out.append(a.get("atmosphere/total-wind-down-fps"))
        return tuple(out)

    seeds = (0, 1, 2, MAX_TURBULENCE_SEED)
    series = {s: gusts(s) for s in seeds}
    assert len(set(series.values())) == len(seeds)
    assert gusts(1) == series[1]  # and a seed still reproduces its turbulence
    with pytest.raises(Exception, match="turbulence_seed"):
        PlantConfig(turbulence_seed=MAX_TURBULENCE_SEED + 1)


def test_cases_meant_to_differ_never_share_a_turbulence_seed() -> None:
    from aircraft.plant import jsbsim_seed
    from ftmpc.campaign.cases import check_distinct_turbulence

    root = Path(__file__).resolve().parent.parent
    spec = load_campaign(root / "examples" / "campaign_small.toml")  # 6 shared realizations
    cases = generate_cases(spec)
    by_realization = {c.realization: c.turbulence_seed for c in cases}
    assert len(set(by_realization.values())) == len(by_realization)
    assert len({jsbsim_seed(s) for s in by_realization.values()}) == len(by_realization)
    a, b = (c for c in cases if c.realization != cases[0].realization).__next__(), cases[0]
    clash = dataclasses.replace(a, scenario=a.scenario.with_(seed=b.turbulence_seed))
    with pytest.raises(ConfigError, match="would share a turbulence realization"):
        check_distinct_turbulence([b, clash])


def test_the_number_validator_names_the_value_and_the_rule() -> None:
    from ftmpc.config import check_number

    assert check_number(3, "x", low=0) == 3.0 and check_number(3, "n", integer=True) == 3
    assert check_number(float("inf"), "t", low=0, low_open=True, finite=False) == float("inf")
    for value, kw, needle in (
        (True, {}, "a finite number, got True"),
        (float("nan"), {"finite": False}, "got nan"),
        (0, {"low": 0, "low_open": True}, "> 0, got 0"),
        (1.5, {"integer": True}, "an integer, got 1.5"),
        (2, {"high": 1}, "<= 1, got 2"),
    ):
        with pytest.raises(ConfigError, match=needle):
            check_number(value, "[t] v", **kw)


def test_campaign_solver_key_selects_the_mpc_backend_and_is_part_of_the_identity() -> None:
    from ftmpc.campaign.spec import parse_campaign
    from ftmpc.control.mpc import MPCConfig
    from ftmpc.errors import ConfigError

    base = {
        "campaign": {"seed": 1, "cases": 2, "plant": "linear", "duration_s": 5.0},
        "fault": {"kind": "none"},
    }
    spec = parse_campaign({**base, "controller": {"solver": "daqp"}})
    assert spec.controller.config().mpc.solver == "daqp"
    # unset: the package default, filled in when the campaign starts
    default = parse_campaign(base).controller
    assert default.solver is None and default.resolved().solver == MPCConfig().solver
    from ftmpc.campaign.provenance import campaign_identity

    other = parse_campaign({**base, "controller": {"solver": "osqp"}})
    assert campaign_identity(spec)["spec_hash"] != campaign_identity(other)["spec_hash"]
    with pytest.raises(ConfigError, match="solver: unknown MPC backend 'qpoases'"):
        parse_campaign({**base, "controller": {"solver": "qpoases"}})


def test_headline_has_the_absolute_tracking_smoothness_and_bank_keys(
    reference_run: tuple[Path, pd.DataFrame, float],
) -> None:
    from ftmpc.campaign.stats import campaign_statistics, headline

    _, table, _ = reference_run
    h = headline(campaign_statistics(table))
    for key in (
        "tracking_rmse_abs_p50_g",
        "plateau_error_p95_g",
        "nz_violation_p95_g",
        "nz_time_outside_fraction",
        "rate_limited_step_fraction",
        "bank_max_deg_p95",
    ):
        assert h[key] is not None and np.isfinite(h[key]), key
    ok = table[table["status"] == "ok"]
    assert h["tracking_rmse_abs_p50_g"] == pytest.approx(np.percentile(ok["tracking_rmse_g"], 50))
    assert 0.0 <= h["nz_time_outside_fraction"] <= 1.0


def test_campaign_violation_probability_key_reaches_the_mpc_and_the_identity() -> None:
    from ftmpc.campaign.provenance import campaign_identity
    from ftmpc.campaign.spec import parse_campaign
    from ftmpc.control.mpc import MPCConfig
    from ftmpc.errors import ConfigError

    base = {
        "campaign": {"seed": 1, "cases": 2, "plant": "linear", "duration_s": 5.0},
        "fault": {"kind": "none"},
    }
    spec = parse_campaign({**base, "controller": {"nz_violation_probability": 0.1}})
    assert spec.controller.config().mpc.nz_violation_probability == 0.1
    default = parse_campaign(base)
    # unset: the spec's dictionary is unchanged, the identity records the resolved default
    assert "nz_violation_probability" not in default.as_dict()["controller"]
    assert default.controller.resolved().nz_violation_probability == MPCConfig().nz_violation_probability
    assert default.controller.config().mpc.nz_violation_probability == MPCConfig().nz_violation_probability
    explicit = parse_campaign({**base, "controller": {"nz_violation_probability": 0.03}})
    assert campaign_identity(explicit)["spec_hash"] == campaign_identity(default)["spec_hash"]
    assert campaign_identity(spec)["spec_hash"] != campaign_identity(default)["spec_hash"]
    # "paper": no back-off, the paper's eps_nl tightening (TOML has no null)
    paper = parse_campaign({**base, "controller": {"nz_violation_probability": "paper"}})
    mpc = paper.controller.config().mpc
    assert mpc.nz_violation_probability is None and mpc.tightening
    assert paper.controller.resolved().nz_violation_probability == "paper"
    assert campaign_identity(paper)["spec_hash"] not in (
        campaign_identity(spec)["spec_hash"],
        campaign_identity(default)["spec_hash"],
    )
    for bad in (0.0, 0.5, True, "3 %", "off"):
        with pytest.raises(ConfigError, match="nz_violation_probability must be a number in"):
            parse_campaign({**base, "controller": {"nz_violation_probability": bad}})


def test_headline_has_the_design_plateau_and_calibration_keys(
    reference_run: tuple[Path, pd.DataFrame, float],
) -> None:
    from ftmpc.campaign.stats import campaign_statistics, headline

    _, table, _ = reference_run
    h = headline(campaign_statistics(table))
    from ftmpc.control.mpc import MPCConfig

    # the reference campaign: the package default (p = 3 % since session 4)
    assert h["design_violation_probability"] == MPCConfig().nz_violation_probability
    assert h["plateau_error_vs_design_p95_g"] is not None and h["plateau_error_vs_design_p95_g"] >= 0.0
    ok = table[(table["status"] == "ok") & (table["true_kind"] == "none")]
    k, n = int(ok["nz_outside_active_samples"].sum()), int(ok["nz_active_samples"].sum())
    expected = k / n if n else None
    assert h["nz_outside_fraction_when_active"] == expected


def test_spawned_and_forked_workers_give_identical_results(
    reference_run: tuple[Path, pd.DataFrame, float], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 10 item 4: workers forked from the preloading forkserver (the default on
    Linux) and spawned ones record the same results."""
    from ftmpc.campaign import pool

    _, default, _ = reference_run
    assert pool.start_method() == "forkserver"  # Linux: the reference run was forked
    monkeypatch.setattr(pool, "start_method", lambda: "spawn")
    run_campaign(_spec(), tmp_path / "spawned", workers=1, progress=False)
    spawned = pd.read_parquet(tmp_path / "spawned" / "results.parquet")
    pd.testing.assert_frame_equal(deterministic_view(default), deterministic_view(spawned))


def test_campaign_parent_imports_no_controller_plant_or_plotting() -> None:
    """Issue 10 item 4: loading a campaign and importing the runner, as the parent of a
    pool does, loads neither python-control, matplotlib, JSBSim nor a QP solver (they are
    the workers' imports, done once in the forkserver)."""
    root = Path(__file__).resolve().parents[1]
    code = (
        "import sys\n"
        "from ftmpc.campaign.run import run_campaign\n"
        "from ftmpc.campaign import generate_cases, load_campaign, summarize\n"
        f"generate_cases(load_campaign({str(root / 'examples' / 'campaign_small.toml')!r}))\n"
        "heavy = ('control', 'matplotlib', 'jsbsim', 'osqp', 'daqp', 'ftmpc.controller')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_an_option_left_at_its_default_keeps_the_campaign_identity() -> None:
    """A campaign made before ``gust_feed_forward`` existed (it ran without the
    feed-forward) must still resume: its identity (the hash ``--resume`` compares) is the
    one without the key while the key is off (``gust_feed_forward = false``, since
    session 7 no longer the default), and changes when it is on (the default)."""
    import dataclasses
    import hashlib
    import json
    from pathlib import Path

    from ftmpc.campaign._json import jsonable
    from ftmpc.campaign.provenance import campaign_identity

    text = (Path(__file__).resolve().parents[1] / "examples" / "campaign_200.toml").read_text()
    off = text.replace("[controller]", "[controller]\ngust_feed_forward = false")
    spec = parse_campaign(tomllib.loads(off))
    before = spec.as_dict()  # the identity as computed before the key existed
    controller = dataclasses.asdict(spec.controller.resolved())
    del controller["gust_feed_forward"]
    before["controller"] = jsonable(controller)
    digest = hashlib.sha256(json.dumps(before, sort_keys=True).encode()).hexdigest()[:16]
    assert campaign_identity(spec)["spec_hash"] == digest
    on = parse_campaign(tomllib.loads(text.replace("[controller]", "[controller]\ngust_feed_forward = true")))
    assert campaign_identity(on)["spec_hash"] != digest
    default = parse_campaign(tomllib.loads(text))  # the key left out: on, since session 7
    assert campaign_identity(default)["spec_hash"] == campaign_identity(on)["spec_hash"]


def test_a_changed_default_changes_the_campaign_identity() -> None:
    """Session 6 changed default results (the nz rows after the inverse response, the
    pair-mean test): both are resolved into the identity, so a campaign begun before
    refuses ``--resume`` on this code; the spec as written (and so every case's seeds)
    keeps them out, and a TOML can ask for the earlier behaviour."""
    import hashlib
    import json
    from pathlib import Path

    from ftmpc.campaign._json import jsonable
    from ftmpc.campaign.provenance import campaign_identity

    text = (Path(__file__).resolve().parents[1] / "examples" / "campaign_200.toml").read_text()
    spec = parse_campaign(tomllib.loads(text))
    assert "mean_check" not in spec.as_dict()["controller"]
    # The session-5 campaign with the session-7 keys at their old behaviour (gust
    # feed-forward off, redundancy check on: both then left out of the identity), so that
    # only the two session-6 keys can make the identities differ.
    keys7 = "[controller]\ngust_feed_forward = false\nredundancy_check = true"
    spec7 = parse_campaign(tomllib.loads(text.replace("[controller]", keys7)))
    session5 = spec7.as_dict()
    controller = spec7.controller.resolved().as_dict(keep=("model_schedule",))  # as the identity
    assert "gust_feed_forward" not in controller and "redundancy_check" not in controller
    for key in ("nz_rows_after_inverse_response", "mean_check"):
        controller.pop(key, None)
    session5["controller"] = jsonable(controller)
    digest = hashlib.sha256(json.dumps(session5, sort_keys=True).encode()).hexdigest()[:16]
    assert campaign_identity(spec7)["spec_hash"] != digest
    before = "[controller]\nnz_rows_after_inverse_response = false\nmean_check = false"
    old = parse_campaign(tomllib.loads(text.replace("[controller]", before)))
    cfg = old.controller.config()
    assert not cfg.mpc.nz_rows_after_inverse_response and not cfg.fault_detection.mean_check
    assert campaign_identity(old)["spec_hash"] != campaign_identity(spec)["spec_hash"]


def test_the_pre_session_7_identity_is_pinned() -> None:
    """``examples/campaign_200.toml`` with the session-7 keys at their earlier behaviour
    (``gust_feed_forward = false``, ``redundancy_check = true``) has the identity that main
    a184325 (session 6) gives the file as written: 54d5ce8f22a05a54, measured there with
    ``git archive a184325``. A campaign begun before session 7 resumes with those two keys."""
    from pathlib import Path

    from ftmpc.campaign.provenance import campaign_identity

    text = (Path(__file__).resolve().parents[1] / "examples" / "campaign_200.toml").read_text()
    keys7 = "[controller]\ngust_feed_forward = false\nredundancy_check = true"
    old = parse_campaign(tomllib.loads(text.replace("[controller]", keys7)))
    assert campaign_identity(old)["spec_hash"] == "54d5ce8f22a05a54"
    assert campaign_identity(parse_campaign(tomllib.loads(text)))["spec_hash"] != "54d5ce8f22a05a54"


def test_worker_context_follows_the_start_method(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pool's context is :func:`pool.start_method`'s (no parameter to disagree with it);
    an unsupported method is refused with its name."""
    from ftmpc.campaign import pool

    assert pool.worker_context().get_start_method() == pool.start_method()
    monkeypatch.setattr(pool, "start_method", lambda: "spawn")
    assert pool.worker_context().get_start_method() == "spawn"
    monkeypatch.setattr(pool, "start_method", lambda: "fork")
    with pytest.raises(ValueError, match="'fork'"):
        pool.worker_context()


@pytest.mark.jsbsim
def test_a_runner_builds_each_controller_design_once() -> None:
    """A worker's runner builds the controller's designs (diagnosis design, prediction
    model, estimator) once per flight point and config, and a cached case is the same
    run as one built from scratch (issue 10; the bitwise check of a cached controller is
    ``tests/test_controller_design_cache.py``)."""
    from ftmpc.campaign.cases import case_at
    from ftmpc.campaign.run import make_runner
    from ftmpc.campaign.spec import load_campaign

    spec = load_campaign(Path(__file__).resolve().parent.parent / "examples" / "campaign_small.toml")
    runner = make_runner()
    runner.run(case_at(spec, 0), "jsbsim")
    built = runner.design_cache.misses
    assert built > 0 and runner.design_cache.hits == 0
    second = runner.run(case_at(spec, 1), "jsbsim")
    assert runner.design_cache.misses == built
    assert runner.design_cache.hits == built
    fresh = make_runner().run(case_at(spec, 1), "jsbsim")
    pd.testing.assert_frame_equal(
        second.series.drop(columns=["step_ms", "solve_ms"], errors="ignore"),
        fresh.series.drop(columns=["step_ms", "solve_ms"], errors="ignore"),
        check_exact=True,
    )


def test_workers_import_the_parents_code_whatever_the_current_directory(tmp_path: Path) -> None:
    """A campaign started from inside another checkout: its workers must still import the
    parent's ``ftmpc`` (the one the manifest records), not the current directory's (found
    in session 9: the forkserver starts as ``python -c``, which put the cwd first on
    sys.path). A fresh process, so that it starts its own forkserver in that directory."""
    from ftmpc.campaign.run import _package_dir

    (tmp_path / "ftmpc").mkdir()
    (tmp_path / "ftmpc" / "__init__.py").write_text("DECOY = True\n")
    script = tmp_path / "probe" / "check.py"
    script.parent.mkdir()
    script.write_text(
        "from ftmpc.campaign import pool\n"
        "if __name__ == '__main__':\n"
        "    ctx = pool.worker_context()\n"
        "    with pool.worker_environment():\n"
        "        pool.start_worker_server()\n"
        "        with ctx.Pool(1) as workers:\n"
        "            print(workers.apply(eval, (\"__import__('ftmpc').__file__\",)))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSAFEPATH"}
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert Path(done.stdout.strip().splitlines()[-1]).resolve().parent == Path(_package_dir())
