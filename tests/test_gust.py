"""The linear Milspec gust model (trim/gust.py) against its definition and against JSBSim,
and the elevator-only floor analysis (examples/gust_floor.py) against control theory."""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from trim import linearize
from trim.gust import discrete_noise_covariance, gust_model, milspec_sigma_fps

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def floor():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("gust_floor", ROOT / "examples" / "gust_floor.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return linearize()


def test_milspec_intensity_interpolates_jsbsims_table() -> None:
    # light (severity 3): 6.7 ft/s at 7,500 ft, 4.6 at 15,000 ft
    assert milspec_sigma_fps(3, 12500.0) == pytest.approx(6.7 + (5000 / 7500) * (4.6 - 6.7))
    with pytest.raises(ValueError, match="severity"):
        milspec_sigma_fps(9, 12500.0)
    with pytest.raises(ValueError, match="2,000 ft"):
        milspec_sigma_fps(3, 1500.0)


def test_gust_states_have_the_milspec_intensity_and_time_constants(model) -> None:  # type: ignore[no-untyped-def]
    g = gust_model(model)
    S = g.stationary_covariance()
    assert math.sqrt(S[0, 0]) == pytest.approx(g.sigma_fps, rel=1e-9)  # u_g
    assert math.sqrt(S[1, 1]) == pytest.approx(g.sigma_fps, rel=1e-9)  # w_g
    assert g.tau_w_s == pytest.approx(1750.0 / (2 * model.operating_point.vt_fps))
    assert np.all(np.linalg.eigvals(g.F).real < 0)


def test_van_loan_sampling_matches_the_integral(model) -> None:  # type: ignore[no-untyped-def]
    g = gust_model(model)
    Phi, Qd = discrete_noise_covariance(g.F, g.G, 0.04)
    assert np.allclose(Phi, expm(g.F * 0.04), atol=1e-12)
    taus = np.linspace(0.0, 0.04, 2001)
    integrand = [expm(g.F * t) @ g.G @ g.G.T @ expm(g.F.T * t) for t in taus]
    assert np.allclose(Qd, np.trapezoid(integrand, taus, axis=0), rtol=1e-5, atol=1e-12)


def test_collective_elevator_to_nz_has_the_right_half_plane_zero(floor, model) -> None:  # type: ignore[no-untyped-def]
    fast = [z.real for z in floor.collective_zeros(model) if z.real > 1.0 and abs(z.imag) < 1e-9]
    assert fast == [pytest.approx(9.25, abs=0.5)]


def test_floor_lies_between_zero_and_open_loop_and_delay_costs(floor, model) -> None:  # type: ignore[no-untyped-def]
    aug = floor.augmented(model, gust_model(model))
    ol = floor.open_loop_sigma_g(aug)
    fi = [floor.full_information_floor(aug, rho)[0] for rho in floor.RHO_SWEEP]
    dl = [floor.delayed_sampled_floor(aug, rho)[0] for rho in floor.RHO_SWEEP]
    assert all(0.0 < s < ol for s in fi + dl)
    assert all(a >= b - 1e-6 for a, b in itertools.pairwise(fi))  # cheaper control, lower
    assert all(d >= f - 1e-6 for f, d in zip(fi, dl, strict=True))  # information late costs
    assert fi[-1] > 0.5 * ol  # the RHP zero and the direct gust lift keep a floor


@pytest.mark.jsbsim
def test_open_loop_nz_sigma_matches_jsbsim(floor, model) -> None:  # type: ignore[no-untyped-def]
    aug = floor.augmented(model, gust_model(model))
    predicted = floor.open_loop_sigma_g(aug)
    measured = np.mean(floor.jsbsim_open_loop_sigma(model, range(1, 5, 2), duration_s=300.0))
    # 2 x 300 s ~ 460 gust correlation times: ~3 % sampling error on sigma
    assert measured == pytest.approx(predicted, rel=0.10)


def test_measured_gust_is_the_inertial_model_in_air_relative_coordinates(model) -> None:  # type: ignore[no-untyped-def]
    """trim.gust.measured_vertical_gust (issue 9, item 2) is gust_model's [w_g, q_g] part with
    the state x_m = x + M g (alpha air-relative): E_m = E - A M + M F, H_m = H - C M; the
    gust's lift is then in alpha_air (H_m[0] = 0), dh/dt gains -w_g, alpha_air relaxes with
    the gust, +w_g / (V tau_w)."""
    from trim.gust import measured_vertical_gust

    op = model.operating_point
    A, C = np.asarray(model.continuous.A), np.asarray(model.continuous.C)[0]
    full = gust_model(model)
    mg = measured_vertical_gust(A, C, vt_fps=op.vt_fps, h_ft=op.h_ft, gamma_rad=op.theta_rad - op.alpha_rad)
    M = np.zeros((5, 2))
    M[2, 0] = -1.0 / op.vt_fps
    np.testing.assert_allclose(mg.M, M)
    np.testing.assert_allclose(mg.F, full.F[1:, 1:])
    np.testing.assert_allclose(mg.E, full.E[:, 1:] - A @ M + M @ mg.F, atol=1e-12)
    np.testing.assert_allclose(mg.H, full.H[1:] - C @ M, atol=1e-12)
    assert abs(mg.H[0]) < 1e-9
    assert mg.E[4, 0] == pytest.approx(-1.0, rel=1e-6)
    assert mg.E[2, 0] == pytest.approx(1.0 / (op.vt_fps * mg.tau_w_s), rel=1e-6)
