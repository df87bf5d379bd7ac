"""The controller's per-process design cache (issue 10, item 4; ftmpc.controller.DesignCache).

Controllers built from a :class:`DesignCache` (the first one building the designs, the
next ones taking them from it) must run bit for bit like a controller built without it,
and must not share state. On the linear plant (no JSBSim).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.controller import DesignCache, FaultTolerantController
from ftmpc.scenarios import get_scenario


def _run(model, cfg, sc, cache: DesignCache | None) -> pd.DataFrame:  # type: ignore[no-untyped-def]
    ctl = FaultTolerantController(model, cfg, design_cache=cache)
    res = simulate(scenario=sc, plant=make_plant("linear", sc, model), controller=ctl)
    return res.series.drop(
        columns=[c for c in res.series.columns if c in ("solve_ms", "step_ms")]
    )  # (wall times)


def _same_frame(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return False
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if x.dtype.kind == "f":
            if x.dtype != y.dtype or x.tobytes() != y.tobytes():
                return False
        elif not (x == y).all():
            return False
    return True


def test_cached_designs_run_bit_for_bit_like_fresh_ones(linear_model) -> None:  # type: ignore[no-untyped-def]
    """A stall load through detection, diagnosis and reconfiguration (the supervisor
    resets and freezes the estimator's disturbances): the fresh controller, the one that
    filled the cache and one served from it give the same series; the cache holds one
    entry per design and the second controller hit all three."""
    sc = dataclasses.replace(get_scenario("stall-load"), duration_s=7.0)
    cfg = controller_config_for(sc)
    fresh = _run(linear_model, cfg, sc, None)
    cache = DesignCache()
    first = _run(linear_model, cfg, sc, cache)
    assert (cache.misses, cache.hits, len(cache)) == (3, 0, 3)
    second = _run(linear_model, cfg, sc, cache)
    assert (cache.misses, cache.hits) == (3, 3)
    assert _same_frame(fresh, first) and _same_frame(fresh, second)
    assert any(m != "MONITORING" for m in fresh["mode_li"])  # the supervisor acted


def test_cached_estimators_do_not_share_state(linear_model) -> None:  # type: ignore[no-untyped-def]
    cache = DesignCache()
    a = FaultTolerantController(linear_model, design_cache=cache)
    b = FaultTolerantController(linear_model, design_cache=cache)
    assert a.estimator is not b.estimator and a.estimator._el_map is b.estimator._el_map
    assert a.config == b.config and a.prediction is b.prediction
    a.estimator.freeze_elevator_disturbance("li")
    a.estimator.reset_elevator_disturbance("ro", 0.5)
    assert not b.estimator.state.d_frozen.any() and not b.estimator.state.d.any()
    c = FaultTolerantController(linear_model, design_cache=cache)
    assert not c.estimator.state.d_frozen.any() and not c.estimator.state.d.any()
    # another configuration is another design
    other = dataclasses.replace(a.config.estimator, disturbance_gain_nz=0.5)
    d = FaultTolerantController(
        linear_model, dataclasses.replace(a.config, estimator=other), design_cache=cache
    )
    assert d.estimator._kd[0] == 0.5 and np.array_equal(a.estimator._kd[1:], d.estimator._kd[1:])


def test_cached_configuration_mappings_are_not_shared(linear_model) -> None:  # type: ignore[no-untyped-def]
    """Review C9: a controller served from the cache owns its configuration's dicts and
    its estimator's mappings; modifying one in place changes neither another controller's
    nor what the cache hands out next (they were the cached objects themselves)."""
    cache = DesignCache()
    a = FaultTolerantController(linear_model, design_cache=cache)
    b = FaultTolerantController(linear_model, design_cache=cache)
    assert a.config == b.config
    a.config.actuators.pop("li")  # type: ignore[attr-defined]
    a.config.mpc.aircraft_weights["q"] = -1.0  # type: ignore[index]
    a.config.estimator.eps_scale["q"] = -1.0  # type: ignore[index]
    a.estimator.config.gust_residual_std["q"] = -1.0  # type: ignore[index]
    a.estimator.delays_frames["q"] = 99
    a.estimator.observers.pop("li")
    c = FaultTolerantController(linear_model, design_cache=cache)
    for ctl in (b, c):
        assert "li" in ctl.config.actuators and ctl.config.mpc.aircraft_weights["q"] != -1.0
        assert ctl.config.estimator.eps_scale["q"] != -1.0
        assert ctl.estimator.config.gust_residual_std["q"] != -1.0
        assert ctl.estimator.config.eps_scale["q"] != -1.0  # the cached estimator's own config
        assert ctl.estimator.delays_frames["q"] != 99 and "li" in ctl.estimator.observers
    assert b.config == c.config and c.estimator._el_map is b.estimator._el_map  # arrays shared
