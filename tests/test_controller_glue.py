"""The controller's own per-step work around its components (issue 10): the telemetry row's
columns and values, and the bounds it forwards to the MPC when the supervisor reuses its
quiet-step arrays. On the linear plant (no JSBSim)."""

from __future__ import annotations

import dataclasses

import numpy as np

from aircraft.parameters import SURFACES
from ftmpc.closed_loop import make_plant, simulate
from ftmpc.controller import FaultTolerantController
from ftmpc.scenarios import get_scenario

SCALARS = [
    "nz_hat",
    "eps_nl",
    "eps_nl_g",
    "status",
    "iterations",
    "solve_ms",
    "slack_max",
    "fallback",
    "d_nz",
    "nz_s_lo",
    "nz_s_hi",
    "nz_backoff_s",
]
PER_SURFACE = ["residual", "J", "mode", "ref_lower", "ref_upper", "d_delta"]
SEQUENTIAL = [
    "cusum_inner",
    "cusum_outer",
    "mean_up_inner",
    "mean_dn_inner",
    "mean_z_inner",
    "mean_up_outer",
    "mean_dn_outer",
    "mean_z_outer",
]


def test_telemetry_columns_values_and_forwarded_bounds(linear_model) -> None:  # type: ignore[no-untyped-def]
    """Every step: the telemetry keys in the fixed column order (scalars; per surface
    residual, J, mode, ref_lower, ref_upper, d_delta; the sequential tests), each value
    from its source, and the MPC's reference and command bounds equal to the supervisor's
    decision, through a stall load's detection, diagnosis and reconfiguration (the bounds
    change) and the quiet steps between (the supervisor hands back the same arrays)."""
    expected = SCALARS + [f"{n}_{s}" for s in SURFACES for n in PER_SURFACE] + SEQUENTIAL
    sc = dataclasses.replace(get_scenario("stall-load"), duration_s=8.0)  # stall load 2.65-5.65 s
    ctl = FaultTolerantController(linear_model)
    est_out, sup_out, fd_out = [], [], []
    ue, us, uf = ctl.estimator.update, ctl.supervisor.step, ctl.detector.update
    ctl.estimator.update = lambda *a, **k: est_out.append(ue(*a, **k)) or est_out[-1]  # type: ignore[method-assign]
    ctl.supervisor.step = lambda *a, **k: sup_out.append(us(*a, **k)) or sup_out[-1]  # type: ignore[method-assign]
    ctl.detector.update = lambda *a, **k: fd_out.append(uf(*a, **k)) or fd_out[-1]  # type: ignore[method-assign]
    step = ctl.step
    n_changed = 0

    def checked(meas, nu):  # type: ignore[no-untyped-def]
        nonlocal n_changed
        out = step(meas, nu)
        tel = out.telemetry
        assert list(tel) == expected
        e, d, f = est_out[-1], sup_out[-1], fd_out[-1]
        for i, s in enumerate(SURFACES):
            assert tel[f"residual_{s}"] == e.residual_deg[i]
            assert tel[f"J_{s}"] == f.residual_rms[i]
            assert tel[f"mode_{s}"] == d.modes[i].name
            assert tel[f"ref_lower_{s}"] == d.reference_bounds[i, 0]
            assert tel[f"ref_upper_{s}"] == d.reference_bounds[i, 1]
            assert tel[f"d_delta_{s}"] == e.disturbance[1 + i]
        assert tel["d_nz"] == e.disturbance[0] and tel["eps_nl"] == e.eps_nl
        ref, cmd = ctl.mpc.reference_bounds, ctl.mpc.command_bounds
        assert [list(ref[s]) for s in SURFACES] == d.reference_bounds.tolist()
        assert [list(cmd[s]) for s in SURFACES] == d.command_bounds.tolist()
        if len(sup_out) > 1:
            n_changed += not np.array_equal(d.reference_bounds, sup_out[-2].reference_bounds)
        return out

    ctl.step = checked  # type: ignore[method-assign]
    simulate(scenario=sc, plant=make_plant("linear", sc, linear_model), controller=ctl)
    assert n_changed >= 2  # the bounds were reconfigured (diagnosis and stall load)


def test_a_skipped_nz_observation_is_an_event(linear_model) -> None:  # type: ignore[no-untyped-def]
    """Review R11 #8: when the MPC skips the chance constraint's spread update (a non-finite
    nz estimate, e.g. a NaN gust forecast: ``NzSpread.skipped``), the controller records one
    ``nz_observation_skipped`` event per skip, not a silent counter."""
    sc = dataclasses.replace(get_scenario("fault-free"), duration_s=1.0)
    ctl = FaultTolerantController(linear_model)
    spread = ctl.mpc.state.spread
    assert spread is not None  # the default has the chance constraint
    orig = ctl.step
    kinds: list[list[str]] = []

    def stepped(measurement, nu_g):  # type: ignore[no-untyped-def]
        if len(kinds) == 10:
            spread.skipped += 1  # as the MPC does for a non-finite nz estimate
        out = orig(measurement, nu_g)
        kinds.append([e.kind for e in out.events])
        return out

    ctl.step = stepped  # type: ignore[method-assign]
    result = simulate(scenario=sc, plant=make_plant("linear", sc, linear_model), controller=ctl)
    flat = [k for row in kinds for k in row]
    assert flat.count("nz_observation_skipped") == 1 and "nz_observation_skipped" in kinds[10]
    assert len(result.events_of("nz_observation_skipped")) == 1
