"""Faults on both plants: stuck holds, stall load loses one side and recovers; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from aircraft.errors import PlantError
from aircraft.faults import Fault, FaultSchedule
from aircraft.plant import PlantConfig
from tests.plants import PLANT_KINDS, make


def _run(plant, commands):  # type: ignore[no-untyped-def]
    return [plant.step(c).truth for c in commands]


@pytest.mark.parametrize("kind", PLANT_KINDS)
def test_stuck_surface_holds_its_position_whatever_it_is_commanded(kind, linear_model) -> None:  # type: ignore[no-untyped-def]
    cfg = PlantConfig(duration_s=6.0, faults=FaultSchedule((Fault("ri", "stuck", 1.01),)))
    plant = make(kind, cfg, linear_model)
    trim = plant.command_deg.copy()
    cmds = [trim + np.array([0, -3.0, 0, 0])] * 30  # moving when it jams (1.01 s, mid-period)
    cmds += [trim + np.array([0, a, 0, 0]) for a in np.linspace(-10, 10, 100)]
    truth = _run(plant, cmds)
    event = plant.fault_events[0]
    assert event.kind == "stuck_start" and event.t == pytest.approx(1.01)
    after = np.array([s.delta[1] for s in truth if s.t > 1.01])
    np.testing.assert_array_equal(after, event.delta_f_deg)
    assert event.delta_f_deg < trim[1] - 0.5  # it jammed on the move, not at trim
    others = np.array([s.delta[0] for s in truth])
    assert others.max() - others.min() < 1e-9  # li untouched


@pytest.mark.parametrize("kind", PLANT_KINDS)
def test_stall_load_blocks_one_side_follows_inside_and_recovers(kind, linear_model) -> None:  # type: ignore[no-untyped-def]
    cfg = PlantConfig(duration_s=8.0, faults=FaultSchedule((Fault("li", "stall_load", 0.1, t_end_s=4.0),)))
    plant = make(kind, cfg, linear_model, log_frames=True)
    trim = plant.command_deg.copy()
    up = trim + np.array([-6.0, 0, 0, 0])  # trailing edge up: moving negative at onset
    truth = _run(plant, [up] * 40)  # 0-1.6 s
    ev = plant.fault_events[0]
    assert ev.kind == "stall_load_start" and ev.side == "negative"
    df = ev.delta_f_deg
    assert trim[0] - 5.0 < df < trim[0] - 0.5
    assert all(s.delta[0] >= df - 1e-12 for s in truth)  # cannot pass the jam
    # Commanded back inside: leaves the jam on the very next frame.
    frame0 = plant.frame
    back = trim + np.array([2.0, 0, 0, 0])
    truth += _run(plant, [back] * 20)  # 1.6-2.4 s
    log = np.array(plant.frame_log)[:, 6]
    assert log[frame0 + 1] > df
    assert truth[-1].delta[0] == pytest.approx(back[0], abs=0.05)
    truth += _run(plant, [up] * 20)  # 2.4-3.2 s: blocked again at the same jam position
    assert min(s.delta[0] for s in truth[-5:]) == pytest.approx(df, abs=1e-12)
    truth += _run(plant, [up] * 40)  # 3.2-4.8 s: the stall load ends at 4.0 s
    assert plant.fault_events[-1].kind == "stall_load_end"
    assert truth[-1].delta[0] == pytest.approx(up[0], abs=0.05)
    assert truth[-1].lower_deg[0] == -30.0


def test_bad_fault_inputs_raise_naming_them() -> None:
    with pytest.raises(PlantError, match="'lx'"):
        Fault("lx", "stuck", 1.0)
    with pytest.raises(PlantError, match="'jammed'"):
        Fault("li", "jammed", 1.0)
    with pytest.raises(PlantError, match="after the end of the run"):
        PlantConfig(duration_s=10.0, faults=FaultSchedule((Fault("li", "stuck", 12.0),)))
    with pytest.raises(PlantError, match="ends at 11"):
        PlantConfig(duration_s=10.0, faults=FaultSchedule((Fault("li", "stall_load", 2.0, t_end_s=11.0),)))
    with pytest.raises(PlantError, match="overlap"):
        FaultSchedule((Fault("li", "stuck", 1.0), Fault("li", "stall_load", 2.0)))
    with pytest.raises(PlantError, match="t_end_s"):
        Fault("li", "stall_load", 2.0, t_end_s=1.0)
    with pytest.raises(PlantError, match="side"):
        Fault("li", "stall_load", 2.0, side="up")
