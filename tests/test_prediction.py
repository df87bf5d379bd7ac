"""The augmented prediction model of eq. (6) (ftmpc.prediction), on the synthetic fixture."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import expm

from aircraft.parameters import MODEL_ACTUATORS, SURFACES
from ftmpc.errors import ConfigError
from ftmpc.prediction import TrimValues, build_prediction_model, zoh
from tests.linear_fixtures import (
    FIXTURE_TRIM,
    SHARES,
    fixture_aircraft,
    fixture_model,
)


def test_fixture_is_a320_like() -> None:
    ac = fixture_aircraft()
    poles = np.linalg.eigvals(np.asarray(ac.A))
    sp = poles[np.argmax(np.abs(poles.imag))]
    assert sp.real == pytest.approx(-0.72, abs=0.01)
    assert abs(sp.imag) == pytest.approx(3.26, abs=0.01)
    phugoid = [p for p in poles if 0.01 < abs(p.imag) < 0.2]
    assert phugoid and all(-0.01 < p.real < 0 for p in phugoid)  # lightly damped
    # About -0.1 g per deg of collective elevator at short-period steady state (V fixed).
    A = np.asarray(ac.A)[np.ix_([0, 2], [0, 2])]
    b = np.asarray(ac.B)[[0, 2]].sum(axis=1)
    xs = -np.linalg.solve(A, b)
    c = np.asarray(ac.C)[0, [0, 2]]
    gain = float(c @ xs + np.asarray(ac.D)[0].sum())
    assert -0.12 < gain < -0.08


def test_layout_and_dimensions() -> None:
    m = fixture_model()
    lay = m.layout
    assert m.n == 20 and m.m == 4
    assert m.aircraft_states == ("q", "V", "alpha") and m.held_states == ("V",)
    assert lay.aircraft == slice(0, 3) and lay.elevator == slice(3, 15)
    assert lay.disturbance == slice(15, 20) and lay.d_nz == 15 and lay.d_delta == slice(16, 20)
    assert list(lay.position) == [3, 6, 9, 12] and list(lay.rate) == [4, 7, 10, 13]
    assert list(lay.acceleration) == [5, 8, 11, 14]
    assert list(lay.dynamic) == [0, 2, *range(3, 15)]
    assert list(lay.parametric) == [1, *range(15, 20)]
    assert m.state_names[lay.position[1]] == "ri_pos"
    assert m.A.shape == (20, 20) and m.B.shape == (20, 4) and m.C.shape == (5, 20)
    assert not np.any(m.D)


def test_exact_zoh_and_any_step() -> None:
    m = fixture_model()
    n = m.n
    M = np.zeros((n + 4, n + 4))
    M[:n, :n] = m.Ac * m.ts
    M[:n, n:] = m.Bc * m.ts
    E = expm(M)
    np.testing.assert_allclose(m.A, E[:n, :n], atol=1e-12)
    np.testing.assert_allclose(m.B, E[:n, n:], atol=1e-12)
    # Four 0.01-s steps with the command held are one 0.04-s step, exactly.
    f = m.discretize(0.01)
    A4 = np.linalg.matrix_power(f.A, 4)
    B4 = sum(np.linalg.matrix_power(f.A, i) @ f.B for i in range(4))
    np.testing.assert_allclose(A4, m.A, atol=1e-10)
    np.testing.assert_allclose(B4, m.B, atol=1e-10)
    np.testing.assert_allclose(m.discretize(0.04).A, m.A, atol=1e-12)
    sys = m.to_statespace(0.01)
    assert sys.dt == 0.01 and list(sys.state_labels) == list(m.state_names)
    with pytest.raises(ConfigError, match="dt"):
        m.discretize(0.0)


def test_structure_effective_position_disturbance_and_outputs() -> None:
    m = fixture_model()
    lay = m.layout
    ac = fixture_aircraft()
    B_full = np.asarray(ac.B)
    # The aircraft sees pos_i + d_δi: identical columns; V is held (zero row).
    for i in range(4):
        np.testing.assert_allclose(m.Ac[[0, 2], lay.position[i]], B_full[[0, 2], i])
        np.testing.assert_allclose(
            m.Ac[lay.aircraft, lay.d_delta.start + i], m.Ac[lay.aircraft, lay.position[i]]
        )
        assert not np.any(m.Ac[lay.elevator, lay.d_delta.start + i])
    assert not np.any(m.Ac[1])
    assert np.any(m.Ac[[0, 2], 1])  # V still drives alpha (Z_V) and q
    # d is constant.
    np.testing.assert_allclose(m.A[lay.disturbance, lay.disturbance], np.eye(5), atol=1e-14)
    assert not np.any(m.A[lay.disturbance, :15]) and not np.any(m.B[lay.disturbance])
    # Outputs: nz = C_nz x̄ + D_nz δ_eff + d_nz; y_i = pos_i + d_δi.
    rng = np.random.default_rng(1)
    x = rng.normal(size=20)
    y = m.C @ x
    eff = x[lay.position] + x[lay.d_delta]
    c = np.asarray(ac.C)[0]
    nz = c[[0, 1, 2]] @ x[:3] + np.asarray(ac.D)[0] @ eff + x[lay.d_nz]
    assert y[0] == pytest.approx(nz)
    np.testing.assert_allclose(y[1:], eff)
    np.testing.assert_allclose(m.D_nz, np.asarray(ac.D)[0])
    assert m.D_nz == pytest.approx(m.D_nz[0] / SHARES[0] * SHARES)


def test_elevator_blocks_are_the_nominal_actuators() -> None:
    m = fixture_model()
    for i, s in enumerate(SURFACES):
        blk = slice(3 + 3 * i, 6 + 3 * i)
        Phi, Gam = MODEL_ACTUATORS[s].discrete(m.ts)
        np.testing.assert_allclose(m.A[blk, blk], Phi, atol=1e-12)
        np.testing.assert_allclose(m.B[blk, i], Gam[:, 0], atol=1e-12)
        others = [j for j in range(4) if j != i]
        assert not np.any(m.B[blk][:, others])


def test_fully_dynamic_and_other_subsets() -> None:
    m = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS, held_states=())
    assert m.held_states == () and list(m.layout.parametric) == list(range(15, 20))
    assert np.any(m.Ac[1, [0, 2]])
    m2 = build_prediction_model(fixture_aircraft(), MODEL_ACTUATORS, states=("q", "alpha"), held_states=())
    assert m2.n == 19 and m2.layout.d_nz == 14
    lhs, rhs = m2.steady_state_equations()
    assert lhs.shape == (14, 18) and rhs.shape == (14, 5)


def test_validation_errors_name_the_problem() -> None:
    ac = fixture_aircraft()
    with pytest.raises(ConfigError, match="'theta_dot'"):
        build_prediction_model(ac, MODEL_ACTUATORS, states=("q", "theta_dot"))
    with pytest.raises(ConfigError, match="held state 'V'"):
        build_prediction_model(ac, MODEL_ACTUATORS, states=("q", "alpha"), held_states=("V",))
    with pytest.raises(ConfigError, match="continuous"):
        build_prediction_model(control.c2d(ac, 0.04), MODEL_ACTUATORS)
    with pytest.raises(ConfigError, match="'ro'"):
        build_prediction_model(ac, {s: MODEL_ACTUATORS[s] for s in ("li", "ri", "lo")})
    unnamed = control.ss(ac.A, ac.B, ac.C, ac.D)
    with pytest.raises(ConfigError, match="delta_li"):
        build_prediction_model(unnamed, MODEL_ACTUATORS)
    with pytest.raises(ConfigError, match=r"TrimValues\.delta_deg"):
        TrimValues(delta_deg=np.zeros(3), nz_g=1.0, V=600.0, alpha=0.0)


def test_zoh_matches_python_control() -> None:
    ac = fixture_aircraft()
    d = control.c2d(ac, 0.01, method="zoh")
    A, B = zoh(np.asarray(ac.A), np.asarray(ac.B), 0.01)
    np.testing.assert_allclose(A, d.A, atol=1e-12)
    np.testing.assert_allclose(B, d.B, atol=1e-12)


def test_trim_values_from_operating_point() -> None:
    from aircraft.flight_point import FlightPoint, OperatingPoint

    op = OperatingPoint(
        flight_point=FlightPoint(),
        vt_fps=680.0,
        alpha_rad=0.007,
        theta_rad=0.007,
        h_ft=12_500.0,
        throttle=0.95,
        elevator_deg=dict(zip(SURFACES, (-1.0, -1.1, -1.2, -1.3), strict=True)),
        nz_g=0.996,
        mach=0.6,
    )
    t = TrimValues.from_operating_point(op)
    np.testing.assert_allclose(t.delta_deg, [-1.0, -1.1, -1.2, -1.3])
    assert (t.V, t.alpha, t.nz_g, t.q) == (680.0, 0.007, 0.996, 0.0)
    np.testing.assert_allclose(t.longitudinal(), [0.0, 680.0, 0.007, 0.007, 12_500.0])
    assert FIXTURE_TRIM.delta_deg.flags.writeable is False


def test_gust_nz_prediction_is_the_free_response_of_the_prediction_model() -> None:
    """ftmpc.prediction.gust_nz_prediction (issue 9, item 2): Δnz_k = gain_k · ĝ is the nz of
    the prediction model's aircraft part (V held) driven by the decaying gust, simulated
    here step by step; its variance grows with k from the estimate's P."""
    from scipy.linalg import expm

    from ftmpc.estimation import DEFAULT_GUST_RESIDUAL_STD, GustFilter
    from ftmpc.prediction import gust_nz_prediction
    from tests.linear_fixtures import FIXTURE_TRIM, fixture_model

    model = fixture_model()
    gf = GustFilter.design(
        np.asarray(model.A_full),
        np.asarray(model.C_nz_full),
        FIXTURE_TRIM,
        model.ts,
        DEFAULT_GUST_RESIDUAL_STD,
    )
    gp = gust_nz_prediction(model, gf.gust, 20, gf.P)
    g0 = np.array([3.0, 0.002])
    lay, kept = model.layout, list(model.kept)
    na = len(kept)
    E = gf.gust.E[kept].copy()
    E[[model.aircraft_states.index(s) for s in model.held_states]] = 0.0
    Az = np.zeros((na + 2, na + 2))
    Az[:na, :na] = model.Ac[lay.aircraft, lay.aircraft]
    Az[:na, na:] = E
    Az[na:, na:] = gf.gust.F
    Phi = expm(Az * model.ts)
    z = np.concatenate([np.zeros(na), g0])
    c = np.concatenate([model.C_nz, gf.gust.H])
    for k in range(20):
        z = Phi @ z
        assert gp.nz(g0)[k] == pytest.approx(c @ z, rel=1e-9, abs=1e-12)
    assert np.all(np.diff(gp.nz_var[:10]) > 0) and gp.nz_var[0] > 0
    assert np.all(gust_nz_prediction(model, gf.gust, 20).nz_var < gp.nz_var)  # P adds to it


def test_actuator_discrete_is_memoized_but_returns_new_arrays_of_the_same_bits() -> None:
    """``ActuatorParams.discrete`` computes each (parameters, dt) once: later calls give the
    same bits as the direct ``expm`` and new arrays each time (a caller that writes into its
    ``Phi`` changes no one else's)."""
    from aircraft.parameters import ActuatorParams

    p = ActuatorParams(wn=37.0, zeta=0.66, k=21.0, rate_limit_dps=40.0, min_deg=-30.0, max_deg=17.0)
    A, B = p.continuous()
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3:] = A * 0.04, B * 0.04
    E = expm(M)
    Phi1, _ = p.discrete(0.04)
    Phi1[0, 0] = 123.0
    Phi2, Gam2 = p.discrete(0.04)
    assert Phi2.tobytes() == E[:3, :3].copy().tobytes() and Gam2.tobytes() == E[:3, 3:].copy().tobytes()
    assert Phi2 is not Phi1 and Phi2.flags.writeable
    assert not np.shares_memory(Phi2, p.discrete(0.04)[0])
    assert p.discrete(0.02)[0].tobytes() != Phi2.tobytes()  # dt is part of the key
