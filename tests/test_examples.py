"""The examples run (on the linear plant, to keep CI short) and write what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]


def test_paper_figures_example_writes_the_four_figures(tmp_path: Path) -> None:
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "paper_figures.py"),
            "--plant",
            "linear",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env={"MPLBACKEND": "Agg", **__import__("os").environ},
    )
    assert r.returncode == 0, r.stderr
    names = {p.name for p in tmp_path.glob("*.png")}
    assert names == {f"{s}_linear_{k}.png" for s in ("stall-load", "stuck") for k in ("nz", "elevators")}
    assert "diagnosed_stuck" in r.stdout and "diagnosed_stall_load" in r.stdout
