"""The compiled controller glue (``ftmpc/_kernels/glue.pyx``, issue 10, session 10) against
the Python code of :meth:`ftmpc.controller.FaultTolerantController.step`, row by row.

The same JSBSim slice (stall load of the inner pair from 2.65 s to 5.65 s, light turbulence
and sensor noise, seed 3: detection, reconfiguration, bounds changes, restoration) runs with
the kernel and with ``ftmpc.controller._KG`` set to None (the path ``FTMPC_KERNELS=python``
runs); every step's telemetry must have the same keys in the same order and values of the
same type with the same bits (NaN included), and the same commands and events. Also with
the sequential tests off (the NaN statistics). Skipped when the kernel is not built."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from ftmpc import _kernels
from ftmpc import controller as ctl
from ftmpc.closed_loop import controller_config_for, run_scenario
from ftmpc.environments import in_environment
from ftmpc.scenarios import get_scenario

_KG = _kernels.load("glue")
pytestmark = pytest.mark.skipif(_KG is None, reason="the glue kernel is not built, or FTMPC_KERNELS=python")


@contextmanager
def _python_path() -> Iterator[None]:
    saved = ctl._KG
    ctl._KG = None
    try:
        yield
    finally:
        ctl._KG = saved


def _bits(v: Any) -> Any:
    """A value as its type and exact bits (floats by ``float.hex``: NaN and -0.0 kept)."""
    if isinstance(v, float):
        return (type(v), v.hex())
    return (type(v), v)


def _outputs(config: Any) -> list[Any]:
    """Every controller output of the slice: commands (bytes), telemetry (key, bits), events."""
    sc = in_environment(get_scenario("stall-load"), turbulence="light", sensor_noise=True, seed=3)
    sc = dataclasses.replace(sc, duration_s=9.0)
    rows: list[Any] = []
    orig = ctl.FaultTolerantController.step

    def spy(self: ctl.FaultTolerantController, *a: Any) -> ctl.ControllerOutput:
        out = orig(self, *a)
        # solve_ms is a wall time (differs between runs): its type and its arithmetic,
        # the only arithmetic in the row, checked per row instead of compared
        solve_ms = out.telemetry["solve_ms"]
        assert type(solve_ms) is float and solve_ms == 1e3 * self.last_step.solve_time_s
        tel = [(k, _bits(v)) for k, v in out.telemetry.items() if k != "solve_ms"]
        events = [(e.t, e.surface, e.kind, e.detail) for e in out.events]
        rows.append((out.command_deg.tobytes(), tel, events))
        return out

    ctl.FaultTolerantController.step = spy  # type: ignore[method-assign]
    try:
        run_scenario(sc, config=controller_config_for(sc, config))
    finally:
        ctl.FaultTolerantController.step = orig  # type: ignore[method-assign]
    return rows


def _compare(config: Any) -> list[Any]:
    a = _outputs(config)
    with _python_path():
        b = _outputs(config)
    assert len(a) == len(b) > 200
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x == y, f"step {k}"
    return a


def test_telemetry_is_the_python_rows_bit_for_bit() -> None:
    rows = _compare(None)
    modes = {v[1] for _, tel, _ in rows for key, v in tel if key.startswith("mode_")}
    assert len(modes) > 1, modes  # the slice leaves monitoring (the comparison covers it)
    assert any(ev for _, _, ev in rows)
    # the sequential statistics are numbers here, not the NaN of a test that is off
    z = [float.fromhex(v[1]) for _, tel, _ in rows for key, v in tel if key == "mean_z_inner"]
    assert any(not math.isnan(x) for x in z)


def test_sequential_tests_off_give_the_python_nans() -> None:
    base = ctl.ControllerConfig()
    fd = dataclasses.replace(base.fault_detection, cusum_check=False, mean_check=False)
    rows = _compare(dataclasses.replace(base, fault_detection=fd))
    cus = [v for _, tel, _ in rows for key, v in tel if key in ("cusum_inner", "mean_up_outer")]
    assert cus and all(math.isnan(float.fromhex(v[1])) for v in cus)


def test_a_column_count_it_does_not_write_raises() -> None:
    """The Python code's ``zip(strict=True)``: a column tuple of another length is an error."""
    assert _KG is not None
    assert len(ctl._TELEMETRY_COLUMNS) == _KG.N_COLUMNS
    with pytest.raises(ValueError, match="columns"):
        _KG.telemetry(ctl._TELEMETRY_ROW, ctl._TELEMETRY_COLUMNS[:-1], None, None, None, (), [], (0.0,) * 8)
    with pytest.raises(ValueError, match="statistics"):
        _KG.telemetry(ctl._TELEMETRY_ROW, ctl._TELEMETRY_COLUMNS, None, None, None, (), [], (0.0,) * 7)
    assert np.isnan(_KG.sequential(None, False, False)[0])
