"""The estimator step of main 3be5fa6 (session 7), kept verbatim as the plain formula the
fast :meth:`ftmpc.estimation.StateEstimator.step` is pinned to, bit for bit
(tests/test_estimation.py::test_step_bitwise_equal_to_reference; issue 10). Only ``self``
became the first argument; private precomputed maps of the estimator are read from it."""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import SURFACES
from aircraft.signals import Measurement
from ftmpc.estimation import (
    N_SURFACES,
    EstimatorInputError,
    EstimatorOutput,
    EstimatorState,
    GustFilter,
    StateEstimator,
    measurement_longitudinal,
)


def reference_step(
    self: StateEstimator, state: EstimatorState, measurement: Measurement, last_command_deg: ArrayLike
) -> tuple[EstimatorState, EstimatorOutput]:
    """One controller period: ``(state, measurement at t, command held over
    [t - Ts, t)) -> (next state, output)``. Pure: ``state`` is not modified."""
    F = self.frames_per_step
    ne = 3 * N_SURFACES
    trim = self.trim
    u_dev = _reference_command_dev(self, last_command_deg)
    delta_m = np.asarray(measurement.delta, dtype=float)
    if delta_m.shape != (N_SURFACES,):
        raise EstimatorInputError(f"measurement.delta must have shape (4,) ({SURFACES}), got {delta_m.shape}")

    u_hist = np.empty_like(state.u_hist)
    u_hist[:-F] = state.u_hist[F:]
    u_hist[-F:] = u_dev
    el_hist = np.empty_like(state.el_hist)
    el_hist[:-F] = state.el_hist[F:]
    # (the last F rows are all written below: observer, a-posteriori, forward frames)

    # --- elevators (Section 3.1): observer frames t_δ - F .. t_δ (t_δ = t - D_δ),
    # correction at t_δ, forward frames to t with the commands already sent ----------
    y_delta = delta_m - trim.delta_deg
    frames = self._el_map @ np.concatenate((state.x_el_post, u_hist[self._el_u].ravel(), y_delta))
    n_rows = self._el_rows.stop - self._el_rows.start  # F + D_δ
    post = slice((F - 1) * ne, F * ne)
    x_post = frames[post]
    prior_pos = frames[n_rows * ne :: 3]
    residual = y_delta - prior_pos
    tol = self._tol_sat
    at = [
        abs(m - lo) <= tol or abs(m - hi) <= tol
        for m, lo, hi in zip(delta_m.tolist(), self._lower_l, self._upper_l, strict=True)
    ]
    at_limit = np.array(at, dtype=bool)
    if any(at):  # saturation rule, then the forward frames from the reset estimate
        x_post = x_post.copy()
        for js in np.flatnonzero(at_limit).tolist():
            x_post[3 * js : 3 * js + 3] = (y_delta[js], 0.0, 0.0)
        frames[post] = x_post
        if self._fw_psi.size:
            frames[F * ne : n_rows * ne] = self._fw_psi @ x_post + self._fw_theta @ u_hist[self._fw_u].ravel()
    el_hist[self._el_rows] = frames[: n_rows * ne].reshape(n_rows, ne)
    d = state.d.copy()
    e_delta = y_delta - (x_post[0::3] + d[1:])
    if True not in state.d_frozen.tolist():  # (= (~d_frozen).all(), faster on 4)
        d[1:] += self._kd[1:] * e_delta
    else:
        upd = ~state.d_frozen
        d[1:][upd] += self._kd[1:][upd] * e_delta[upd]
    x_el = el_hist[-1]
    d_delta = d[1:]

    # --- aircraft states at t from the delayed channels, nz model, eps_nl prediction -
    y_dev = measurement_longitudinal(measurement) - self._trim_long
    x_init_prev, x_ac_prev = state.x_init_prev, state.x_ac_prev
    if x_ac_prev is None:  # first step: no prediction to compare with (eps_nl = 0)
        x_ac_prev = self._zeros_ac
    out = self._ac_map @ np.concatenate(
        (y_dev, el_hist[self._ac_el].ravel(), u_hist[self._ac_u].ravel(), d_delta, x_ac_prev)
    )
    if self._ac_offset is not None:  # known constant input (set_aircraft_drift)
        out = out + self._ac_offset
    nf = self._nf
    x_ac = out[:nf]
    nz_model = float(out[nf])

    # --- nz disturbance, eq. (3) -------------------------------------------------------
    e_nz = float(measurement.nz - trim.nz_g) - (nz_model + d[0])
    d[0] += self._kd[0] * e_nz

    # --- MPC initial state and eps_nl -----------------------------------------------
    kept = self._kept_idx
    x_init = np.concatenate((x_ac[kept], x_el, d))
    # one-period prediction error of the full aircraft state (eps_nl, the gust filter)
    pred_err = None if state.x_ac_prev is None else x_ac - out[nf + 1 :]
    if x_init_prev is None or pred_err is None:
        eps, eps_g = 0.0, 0.0
    else:
        if self.config.eps_model == "full":
            diff = pred_err[kept]
        else:
            x_pred = self._A_ts @ x_init_prev + self._B_ts @ u_dev
            lay = self._lay
            diff = x_init[lay.aircraft] - x_pred[lay.aircraft]
        sd = self._S * diff
        eps = math.sqrt(float(sd.dot(sd)))
        eps_g = abs(float(self.model.C_nz @ diff))

    gust = state.gust
    if self.gust_filter is not None and gust is not None:
        gust = gust.copy() if pred_err is None else _reference_gust_update(self.gust_filter, gust, pred_err)

    x_init_mpc, gust_nz = x_init.copy(), 0.0
    if self._gust_nz_row is not None and gust is not None:
        gust_nz = float(self._gust_nz_row @ gust)
        x_init_mpc[self._lay.d_nz] += gust_nz

    new_state = _new_frozen(
        EstimatorState,
        step=state.step + 1,
        x_el_post=x_post,
        d=d,
        d_frozen=state.d_frozen.copy(),
        el_hist=el_hist,
        u_hist=u_hist,
        x_init_prev=x_init,
        x_ac_prev=x_ac,
        gust=gust,
    )
    out_ = _new_frozen(
        EstimatorOutput,
        t=float(measurement.t),
        x_init=x_init_mpc,
        residual_deg=residual,
        e_nz=e_nz,
        e_delta_deg=e_delta,
        eps_nl=eps,
        eps_nl_g=eps_g,
        predicted_position_deg=prior_pos + trim.delta_deg,
        effective_position_deg=x_el[0::3] + d_delta + trim.delta_deg,
        disturbance=d.copy(),
        aircraft_state=x_ac,
        saturation_reset=at_limit,
        gust_estimate=None if gust is None else gust.copy(),
        gust_nz_offset_g=gust_nz,
    )
    return new_state, out_


def _reference_command_dev(self: StateEstimator, command_deg: ArrayLike) -> NDArray[np.float64]:
    u = np.asarray(command_deg, dtype=float)
    if u.shape != (N_SURFACES,):
        raise EstimatorInputError(f"command must have shape (4,) ({SURFACES}) [deg], got {u.shape}")
    return u - self.trim.delta_deg


def _reference_gust_update(
    gf: GustFilter, g_prev: NDArray[np.float64], r: NDArray[np.float64]
) -> NDArray[np.float64]:
    return np.asarray(gf.Phi_gg @ g_prev + gf.K @ (r - gf.Phi_xg @ g_prev))


_T = TypeVar("_T")


def _new_frozen(cls: type[_T], **fields: object) -> _T:
    """``cls(**fields)`` for a frozen dataclass given every field, through ``__dict__`` (the
    session-7 helper of :mod:`ftmpc.estimation`)."""
    o = object.__new__(cls)
    o.__dict__.update(fields)
    return o
