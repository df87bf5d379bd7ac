"""Issue 8 follow-up: calm air, noiseless sensors (the paper's world), a single-surface
stall load late in the paper's manoeuvre (33-36 s, JSBSim).

Before the fix the released outer surface relapsed every 1.44 s to the end of the run and
the healthy partner was flagged at 51 s: the supervisor's own steps (the stall-end check's
1-deg push, the return after an end, the MPC rebalancing the pair) leave an actuator-model
mismatch in the residual of the surface it moves (J up to 0.048 deg, calibration
manoeuvres) that the scale-free redundancy and partner checks read as a fault above the
noiseless floor of 0.006 deg (README, issue 8). Checked: no false alarm, at most one
relapse, the end declared within 1 s of the release, the diagnosis a stall load.
"""

from __future__ import annotations

import pytest

from aircraft.faults import Fault, FaultKind, FaultSchedule
from ftmpc.closed_loop import run_scenario
from ftmpc.scenarios import get_scenario
from ftmpc.scoring import false_alarms, score_surfaces

T0, T1 = 33.0, 36.0


@pytest.mark.slow
@pytest.mark.parametrize("surface", ["ro", "li"])
def test_calm_noiseless_late_single_surface_stall_load_has_no_relapse_loop(surface: str) -> None:
    base = get_scenario("fault-free")
    assert base.turbulence == "none" and not any(base.sensors.noise_std.values())
    fault = Fault(surface, FaultKind.STALL_LOAD, T0, t_end_s=T1)
    r = run_scenario(base.with_(faults=FaultSchedule((fault,))), plant="jsbsim")
    assert false_alarms(r) == []
    detected = r.events_of("detected")
    assert {e.surface for e in detected} == {surface}
    relapses = [e for e in detected if "_relapse" in e.detail.split()[0]]
    assert len(relapses) <= 1, [(e.t, e.detail) for e in detected]
    ends = r.events_of("stall_load_ended", surface)
    assert ends and T1 <= ends[0].t <= T1 + 1.0, [(e.t, e.kind) for e in r.events]
    (row,) = score_surfaces(r)
    assert row["detected"] and row["final_kind"] == "stall_load", row
    assert row["stall_end_delay_s"] is not None and row["stall_end_delay_s"] <= 1.0, row
    # After the end the surface is back in MONITORING with its full travel to the end.
    assert r.series[f"mode_{surface}"].iloc[-1] == "MONITORING"
