"""`ftmpc trim`: JSON keys, human output, one-line errors with a non-zero exit."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _ftmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ftmpc.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_trim_json_has_the_documented_keys() -> None:
    r = _ftmpc("trim", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("alpha_deg", "theta_deg", "throttle", "nz", "elevator_deg", "poles"):
        assert key in d
    assert set(d["elevator_deg"]) == {"li", "ri", "lo", "ro"}
    assert all(len(p) == 2 for p in d["poles"])
    assert any(p[1] == pytest.approx(3.26, abs=0.02) for p in d["poles"])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("trim", "--cas-kt", "90"), "trim failed at 12500 ft / 90 kt CAS"),
        (("trim", "--cas-kt", "fast"), "invalid float value"),
        (("trim", "--altitude", "1"), "unrecognized arguments"),
        (("trim", "--cas-kt", "-3"), "cas_kt"),
    ],
)
def test_bad_input_exits_nonzero_with_one_line(args: tuple[str, ...], needle: str) -> None:
    r = _ftmpc(*args)
    assert r.returncode != 0
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr
