"""Trim and linearization against the nonlinear model and JSBSim's own FGLinearization."""

from __future__ import annotations

import numpy as np
import pytest

from aircraft.errors import TrimError
from aircraft.flight_point import FlightPoint
from aircraft.jsbsim_plant import JSBSimAircraft
from aircraft.parameters import SURFACES
from aircraft.plant import PlantConfig
from tests.plants import make
from trim import LinearModel, linearize, trim


def test_default_trim_is_balanced(linear_model) -> None:  # type: ignore[no-untyped-def]
    op = linear_model.operating_point
    assert abs(op.residuals["udot"]) < 1e-3 and abs(op.residuals["wdot"]) < 1e-3
    assert abs(op.residuals["qdot"]) < 1e-6
    assert op.nz_g == pytest.approx(1.0, abs=0.01)
    assert len(set(op.elevator_deg.values())) == 1
    assert 0.8 < op.throttle < 1.0
    assert np.degrees(op.theta_rad - op.alpha_rad) == pytest.approx(0.0, abs=1e-6)  # gamma = 0


@pytest.mark.parametrize("point", [FlightPoint(10_000, 300), FlightPoint(20_000, 280)])
def test_other_flight_points_trim(point: FlightPoint) -> None:
    op = trim(point)
    assert op.flight_point == point
    assert op.nz_g == pytest.approx(1.0, abs=0.01)
    assert abs(op.residuals["wdot"]) < 1e-2


@pytest.mark.parametrize("point", [FlightPoint(12_500, 90), FlightPoint(35_000, 480)])
def test_impossible_flight_point_fails_with_its_name(point: FlightPoint) -> None:
    with pytest.raises(TrimError, match=str(point)):
        trim(point)


def test_jacobian_predicts_nonlinear_derivatives(linear_model) -> None:  # type: ignore[no-untyped-def]
    """The finite-difference Jacobian against fresh nonlinear evaluations at seeded points."""
    op = linear_model.operating_point
    ac = JSBSimAircraft()
    ac.trim(op.flight_point)
    x0 = np.array([0.0, op.vt_fps, op.alpha_rad, op.theta_rad, op.h_ft])
    d0 = np.array([op.elevator_deg[s] for s in SURFACES])
    A, B = np.asarray(linear_model.continuous.A), np.asarray(linear_model.continuous.B)
    c_nz, d_nz = np.asarray(linear_model.continuous.C)[0], np.asarray(linear_model.continuous.D)[0]

    def f(x, d):  # type: ignore[no-untyped-def]
        r = ac.derivatives_at(x, d)
        return np.array([r.qdot, r.vdot, r.alphadot, r.thetadot, r.hdot]), r.nz

    f0, nz0 = f(x0, d0)
    rng = np.random.default_rng(11)
    scale = np.array([2e-3, 1.0, 2e-4, 2e-4, 20.0])
    for _ in range(5):
        dx, dd = scale * rng.uniform(-1, 1, 5), 0.1 * rng.uniform(-1, 1, 4)
        f1, nz1 = f(x0 + dx, d0 + dd)
        lin = A @ dx + B @ dd
        np.testing.assert_allclose(f1 - f0, lin, rtol=2e-2, atol=1e-7)
        assert nz1 - nz0 == pytest.approx(c_nz @ dx + d_nz @ dd, rel=2e-2, abs=1e-7)


def test_collective_column_and_poles_match_fglinearization(linear_model) -> None:  # type: ignore[no-untyped-def]
    ac = JSBSimAircraft()
    ac.trim(linear_model.operating_point.flight_point)
    ref = ac.jsbsim_linearization()
    names = ref["states"]
    rows = [names.index(n) for n in ("Q", "Vt", "Alpha", "Theta", "Alt")]
    col = ref["B"][rows, ref["inputs"].index("DeCmd")] / ref["elevator_deg_per_unit"]
    ours = np.asarray(linear_model.continuous.B).sum(axis=1)
    np.testing.assert_allclose(ours, col, rtol=1e-3, atol=1e-9)
    # Longitudinal poles: short period and phugoid are among JSBSim's 12-state poles.
    theirs = np.linalg.eigvals(ref["A"])
    for p in linear_model.poles:
        if abs(p) > 1e-3:
            assert np.min(np.abs(theirs - p)) < 1e-3 * max(1.0, abs(p)), p
    sp = [p for p in linear_model.poles if p.imag > 1]
    assert sp and sp[0] == pytest.approx(-0.72 + 3.26j, abs=0.02)


@pytest.mark.parametrize("surface", SURFACES)
def test_linear_model_follows_nonlinear_step_per_surface(surface: str, linear_model) -> None:  # type: ignore[no-untyped-def]
    """1-deg step on one surface, 4 s: q, alpha, nz within 5 % of their peak excursion."""
    cfg = PlantConfig(duration_s=4.0)
    nl, lin = make("jsbsim", cfg, linear_model), make("linear", cfg, linear_model)
    c = nl.command_deg.copy()
    c[SURFACES.index(surface)] += 1.0
    a = np.array([[s.q, s.alpha, s.nz] for s in (nl.step(c).truth for _ in range(100))])
    b = np.array([[s.q, s.alpha, s.nz] for s in (lin.step(c).truth for _ in range(100))])
    peak = np.abs(a - a[0]).max(axis=0)
    err = np.abs(a - b).max(axis=0)
    assert np.all(err <= 0.05 * peak), err / peak


def test_discrete_model_is_zoh_at_ts(linear_model) -> None:  # type: ignore[no-untyped-def]
    from scipy.signal import cont2discrete

    sys = linear_model.continuous
    Ad, Bd, *_ = cont2discrete((sys.A, sys.B, sys.C, sys.D), 0.04, method="zoh")
    np.testing.assert_allclose(linear_model.discrete.A, Ad, atol=1e-12)
    np.testing.assert_allclose(linear_model.discrete.B, Bd, atol=1e-12)
    assert linear_model.discrete.dt == 0.04
    assert linear_model.continuous.output_labels[0] == "nz"
    assert set(linear_model.actuators) == set(SURFACES)


def test_linear_model_saves_and_loads_identically(linear_model, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = linear_model.save(tmp_path / "model.npz")
    back = LinearModel.load(path)
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(back.continuous, m), getattr(linear_model.continuous, m))
    assert back.operating_point == linear_model.operating_point
    assert list(back.continuous.state_labels) == list(linear_model.continuous.state_labels)
    assert back.ts == linear_model.ts


def test_linearize_twice_is_bitwise_reproducible(linear_model) -> None:  # type: ignore[no-untyped-def]
    again = linearize()
    np.testing.assert_array_equal(again.continuous.A, linear_model.continuous.A)
