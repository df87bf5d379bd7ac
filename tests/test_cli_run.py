"""`ftmpc run`: the JSON outcome, the files it writes, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ftmpc.results import RunResult

pytestmark = pytest.mark.slow


def _ftmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ftmpc.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_run_stall_load_json_and_files(tmp_path: Path) -> None:
    r = _ftmpc(
        "run", "stall-load", "--plant", "linear", "--out", str(tmp_path), "--json", "--no-reference-run"
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in (
        "scenario",
        "plant",
        "nz_violation_max_g",
        "tracking_rmse_g",
        "eps_nl_max",
        "events",
        "solver",
        "bank_max_deg",
        "cas_drift_kt",
    ):
        assert key in d
    assert d["bank_max_deg"] == 0.0 and d["cas_drift_kt"] > 0.0  # linear: no lateral axes
    assert d["scenario"] == "stall-load" and d["plant"] == "linear"
    assert {"p50_ms", "p99_ms", "fallbacks"} <= set(d["solver"])
    assert all({"t", "surface", "kind"} <= set(e) for e in d["events"])
    kinds = {e["kind"] for e in d["events"]}
    assert {"detected", "diagnosed_stall_load", "fault_stall_load_start"} <= kinds
    for name in ("series.parquet", "events.json", "meta.json", "nz.png", "elevators.png"):
        assert (tmp_path / name).stat().st_size > 0
    back = RunResult.load(tmp_path)
    assert len(back.series) == 1500
    assert back.series.index[-1] == pytest.approx(59.96)


def test_result_roundtrips_identically(tmp_path: Path) -> None:
    from ftmpc.closed_loop import run_scenario
    from ftmpc.scenarios import get_scenario

    r = run_scenario(get_scenario("stuck").with_(duration_s=6.0), plant="linear")
    r.save(tmp_path)
    back = RunResult.load(tmp_path)
    assert back.events == r.events
    assert back.meta["scenario"] == "stuck"
    import pandas as pd

    pd.testing.assert_frame_equal(back.series, r.series)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("run", "stal-load"), "invalid choice: 'stal-load'"),
        (("run", "fault-free", "--plant", "nonlinear"), "invalid choice: 'nonlinear'"),
        (("run", "fault-free", "--baseline", "off"), "invalid choice: 'off'"),
    ],
)
def test_bad_run_arguments_exit_nonzero_with_one_line(args: tuple[str, ...], needle: str) -> None:
    r = _ftmpc(*args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr


def test_the_j_panel_marks_which_test_fired() -> None:
    """Issue 11 item 6: a detected event's reason is drawn and named in the legend; an old
    record without it still plots."""
    import numpy as np
    import pandas as pd

    from ftmpc.plots import detail_fields, plot_elevators
    from ftmpc.results import Event

    t = np.arange(0, 2, 0.04)
    cols = {f"{k}_{s}": np.zeros_like(t) for k in ("pos", "J") for s in ("li", "ri", "lo", "ro")}
    r = RunResult(
        pd.DataFrame(cols, index=t),
        [
            Event(1.0, "lo", "detected", "reason=redundancy statistic_deg=0.05 threshold_deg=0.1"),
            Event(1.5, "li", "detected", ""),
        ],
        {"thresholds_deg": [0.3, 0.3, 0.2, 0.2]},
    )
    assert detail_fields(r.events[0])["reason"] == "redundancy"
    fig = plot_elevators(r)
    labels = [x.get_text() for x in fig.axes[3].get_legend().get_texts()]
    assert "detected: redundancy check" in labels
    assert "detected: test not recorded" in labels
    assert "threshold J_th" in labels
