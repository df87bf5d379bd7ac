"""The envelope campaign (issue 12, item 4): flight-point grid, scheduled thresholds per
point, trim failures reported per point, per-point table and heat map in the report."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd
import pytest

from ftmpc.campaign import CampaignStore, parse_campaign, run_campaign
from ftmpc.campaign.report import ENVELOPE_TARGETS, flight_point_table, write_report
from ftmpc.campaign.spec import load_campaign
from ftmpc.fault_detection import shipped_thresholds

ROOT = Path(__file__).resolve().parents[1]

SMALL = """
[campaign]
name = "envelope_small"
cases = 6
seed = 4242
duration_s = 6.0
plant = "linear"

[flight]
point = { grid = [
    { altitude_ft = 12500, cas_kt = 335 },
    { altitude_ft = 5000, cas_kt = 300 },
    { altitude_ft = 12500, cas_kt = 80 },
] }

[reference]
doublets = [{ start_s = 0.04, half_s = 2.0, amplitude_g = 0.2 }]

[fault]
kind = { choice = ["none", "stuck"] }
surfaces = "li"
time_s = { uniform = [1.0, 3.0] }
"""


def test_the_shipped_envelope_campaign_spans_the_envelope() -> None:
    spec = load_campaign(ROOT / "examples" / "campaign_envelope.toml")
    pts = spec.flight_point.values
    assert spec.flight_point.kind == "grid" and spec.n_cases % len(pts) == 0
    alts = sorted({p.altitude_ft for p in pts})
    assert len(alts) >= 5 and alts[0] == 5_000 and alts[-1] == 35_000
    assert all(sum(p.altitude_ft == h for p in pts) == 3 for h in alts)
    assert set(spec.fault_kind.values) == {"none", "stuck", "stall_load"}
    assert set(spec.turbulence.values) == {"light"}
    load_campaign(ROOT / "examples" / "campaign_envelope_calibration.toml")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("env") / "campaign"
    run = run_campaign(parse_campaign(tomllib.loads(SMALL)), out, workers=0, progress=False)
    assert (run.completed, run.failed) == (4, 2)  # 80 kt does not trim
    return out


def test_records_carry_the_schedule_of_their_point(small_run: Path) -> None:
    by_point = {}
    for r in CampaignStore(small_run).records().values():
        if r["status"] != "ok":
            continue
        cs, sch = r["case_spec"], r["runs"]["linear"]["schedule"]
        assert (sch["altitude_ft"], sch["cas_kt"]) == (cs["altitude_ft"], cs["cas_kt"])
        by_point[cs["altitude_ft"]] = sch["thresholds_deg"]
    assert by_point[12500] == list(shipped_thresholds())
    assert by_point[5000] != by_point[12500]


def test_report_has_the_per_point_table_and_heat_map(small_run: Path, tmp_path: Path) -> None:
    rep = write_report(small_run, tmp_path / "rep")
    text = rep.markdown.read_text()
    assert "## By flight point" in text
    assert "12,500 ft / 80 kt | 0/2 |" in text and "did not run: TrimError" in text
    assert (tmp_path / "rep" / "envelope_heatmap.png").stat().st_size > 10_000
    pts = pd.read_csv(tmp_path / "rep" / "flight_points.csv")
    assert len(pts) == 3 and pts["cases"].sum() == 6
    ran = pts[pts["completed"] > 0]
    assert len(ran) == 2 and ran["meets_targets"].notna().all()


def test_flight_point_table_names_the_missed_target(small_run: Path) -> None:
    table = CampaignStore(small_run).table()
    ok = table["status"] == "ok"
    i = table.index[ok & (table["true_kind"] == "none")][0]
    table.loc[i, "false_alarm"] = True  # one run with a false alarm at that point
    pts = flight_point_table(table)
    bad = pts[pts["meets_targets"] == False]  # noqa: E712
    assert len(bad) == 1 and "false alarm" in bad.iloc[0]["misses"]
    assert ENVELOPE_TARGETS["diagnosis_accuracy_final"] == 0.98
