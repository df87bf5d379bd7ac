"""JSBSim's Milspec (Dryden, MIL-F-8785C / MIL-STD-1797A) turbulence as linear gust states.

What JSBSim 1.3.3 computes (``FGWinds::Turbulence``, turbulence type 3 "Milspec", one
update per 0.01-s frame ``T``), above 2,000 ft:

* scale lengths ``L_u = L_w = 1750 ft``; intensities ``sigma_u = sigma_w`` from the
  probability-of-exceedance table of MIL-F-8785C Fig. 7 at the severity index (the
  20-ft wind speed is ignored up there): light (index 3) gives 6.7 ft/s at 7,500 ft and
  4.6 ft/s at 15,000 ft, linearly interpolated: 5.3 ft/s at 12,500 ft;
* vertical gust (NED down, eq. (32) of Yeager 1998):
  ``w_k = (1 - 2T/tau_w) w_{k-1} + sigma_w sqrt(4T/tau_w) nu``, ``tau_w = L_w/V``: a
  first-order Gauss-Markov process with time constant ``L_w/(2V)`` (1.29 s at 335 kt CAS,
  12,500 ft) and standard deviation ``sigma_w``;
* longitudinal gust (eq. (30)): first order, time constant ``tau_u = L_u/V``, ``sigma_u``;
* pitch-rate gust (eq. (34)): ``q_k = (1 - T/tau_q) q_{k-1} + pi/(4 b) (w_k - w_{k-1})``,
  ``tau_q = 4b/(pi V)`` (b the wingspan): ``q_g`` is ``dw_g/dt / V`` low-passed at
  ``1/tau_q``.

The aircraft feels the gust through its air-relative state: ``alpha_air = alpha - w_g/V``,
``V_air = V - u_g``, ``q_air = q - q_g`` (JSBSim's aerodynamics use ``vAeroPQR = PQR -
TurbPQR``). In the linearization (:mod:`trim.linearize`) the columns of ``A`` for alpha, V
and q mix the aerodynamic effect with kinematics and gravity; the gust input column is the
*aerodynamic* part alone, obtained by removing the known kinematic terms at a wings-level,
zero-flight-path trim: ``dh/dt = V sin(theta - alpha)`` (alpha column ``-V``, V column 0),
``dtheta/dt = q`` (q column 1), ``dalpha/dt = q + ...`` (q column 1) and the gravity term of
``dV/dt = ... - g sin(theta - alpha)`` (alpha column ``+g``). Neglected, and why: the
rotation of the (body-fixed) thrust relative to the velocity, ``-T/(mV)`` in the alpha
column of ``dalpha/dt`` (T/m ~ g/15: 0.3 % of that entry), and the air-relative
``alphadot`` seen by ``Cmadot`` (below 1 % of the gust's alpha at the gust bandwidth).
:func:`tests.test_gust.test_open_loop_nz_sigma_matches_jsbsim` checks the result against
JSBSim's own turbulence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from aircraft.parameters import CONTROL_PERIOD_S
from trim.linearize import LinearModel

G_FPS2 = 32.174
"""Standard gravity [ft/s^2] (the value JSBSim uses)."""

SCALE_LENGTH_FT = 1750.0
"""MIL-F-8785C Sec. 3.7.2.1: L_u = L_v = L_w above 2,000 ft [ft]."""

WINGSPAN_FT = 111.3
"""The A320's span in the JSBSim model (``<wingspan>``), JSBSim's ``b_w`` [ft]."""

_POE_ALTITUDES_FT = (
    500.0,
    1750.0,
    3750.0,
    7500.0,
    15000.0,
    25000.0,
    35000.0,
    45000.0,
    55000.0,
    65000.0,
    75000.0,
    80000.0,
)
_POE_SIGMA_FPS = {  # MIL-F-8785C Fig. 7, as tabulated in JSBSim's FGWinds [ft/s]
    1: (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    2: (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    3: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    4: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    5: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    6: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    7: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}


def milspec_sigma_fps(severity: int, altitude_ft: float) -> float:
    """Gust intensity sigma_u = sigma_w [ft/s] of JSBSim's Milspec model above 2,000 ft."""
    if severity not in _POE_SIGMA_FPS:
        raise ValueError(f"severity index must be 1-7, got {severity!r}")
    if altitude_ft <= 2000.0:
        raise ValueError(
            f"the linear gust model covers the high-altitude model only (> 2,000 ft), got {altitude_ft} ft"
        )
    return float(np.interp(altitude_ft, _POE_ALTITUDES_FT, _POE_SIGMA_FPS[severity]))


@dataclass(frozen=True)
class GustModel:
    """The gust as a linear stochastic system driving the linearized aircraft.

    Gust state ``g = [u_g (ft/s), w_g (ft/s, down), q_g (rad/s)]``,
    ``dg/dt = F g + G xi`` with ``xi`` unit-intensity white noise (2 channels: the u and
    w drivers; q_g has none of its own, it is driven through ``dw_g/dt``); the aircraft's
    ``dx/dt = A x + B delta + E g`` (``x = [q, V, alpha, theta, h]``) and
    ``nz = C_nz x + D_nz delta + H g`` [g].

    Attributes:
        sigma_fps: sigma_u = sigma_w [ft/s].
        tau_w_s: time constant of w_g, L/(2V) [s]; tau_u_s of u_g, L/V; tau_q_s of q_g.
        F, G: gust dynamics and noise input.
        E: gust columns of the aircraft's state derivative (aerodynamic parts, module doc).
        H: gust row of nz [g per gust unit].
    """

    sigma_fps: float
    tau_u_s: float
    tau_w_s: float
    tau_q_s: float
    F: NDArray[np.float64]
    G: NDArray[np.float64]
    E: NDArray[np.float64]
    H: NDArray[np.float64]

    def stationary_covariance(self) -> NDArray[np.float64]:
        """Covariance of the gust state alone [(ft/s)^2, ...] (continuous Lyapunov)."""
        from scipy.linalg import solve_continuous_lyapunov

        return np.asarray(solve_continuous_lyapunov(self.F, -self.G @ self.G.T))


def gust_model(model: LinearModel, *, severity: int = 3) -> GustModel:
    """The Milspec gust at ``model``'s operating point (module doc); ``severity`` 3 = light."""
    op = model.operating_point
    V = op.vt_fps
    sigma = milspec_sigma_fps(severity, op.h_ft)
    tau_u = SCALE_LENGTH_FT / V
    tau_w = SCALE_LENGTH_FT / (2.0 * V)
    tau_q = 4.0 * WINGSPAN_FT / (math.pi * V)
    k_q = math.pi / (4.0 * WINGSPAN_FT)
    F = np.array([[-1.0 / tau_u, 0.0, 0.0], [0.0, -1.0 / tau_w, 0.0], [0.0, -k_q / tau_w, -1.0 / tau_q]])
    b_w = sigma * math.sqrt(2.0 / tau_w)
    G = np.array([[sigma * math.sqrt(2.0 / tau_u), 0.0], [0.0, b_w], [0.0, k_q * b_w]])
    sys = model.continuous
    A = np.asarray(sys.A)
    C_nz = np.asarray(sys.C)[0]
    iq, iV, ia, ith, ih = range(5)
    gamma = op.theta_rad - op.alpha_rad
    aero_alpha = A[:, ia].copy()
    aero_alpha[iV] -= G_FPS2 * math.cos(gamma)  # gravity along the path
    aero_alpha[ih] = 0.0  # dh/dt = V sin(theta - alpha): kinematic
    aero_alpha[ith] = 0.0
    aero_V = A[:, iV].copy()
    aero_V[ih] = 0.0  # dh/dt = V sin(gamma): kinematic (0 at gamma = 0)
    aero_V[ith] = 0.0
    aero_q = A[:, iq].copy()
    aero_q[ia] -= 1.0  # dalpha/dt = q + ...: kinematic
    aero_q[ith] = 0.0  # dtheta/dt = q
    aero_q[ih] = 0.0
    # air-relative: alpha_air = alpha - w_g/V, V_air = V - u_g, q_air = q - q_g
    E = np.column_stack([-aero_V, -aero_alpha / V, -aero_q])
    H = np.array([-C_nz[iV], -C_nz[ia] / V, -C_nz[iq]])
    return GustModel(sigma, tau_u, tau_w, tau_q, F, G, E, H)


def discrete_noise_covariance(
    A: NDArray[np.float64], Bw: NDArray[np.float64], ts: float = CONTROL_PERIOD_S
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Phi, Qd)`` of ``dx/dt = A x + Bw xi`` sampled at ``ts`` (Van Loan's method)."""
    from scipy.linalg import expm

    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Bw @ Bw.T
    M[n:, n:] = A.T
    E = expm(M * ts)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


@dataclass(frozen=True)
class MeasuredGust:
    """The vertical gust ``g = [w_g (ft/s, down), q_g (rad/s)]`` in the coordinates the
    controller measures (issue 9, item 2): ``x_m = [q, V_air, alpha_air, theta, h]`` (JSBSim's
    ``velocities/q-rad_sec`` is the inertial body rate, ``velocities/vt-fps`` and
    ``aero/alpha-rad`` are air-relative), ``x_m = x + M g`` with ``M`` putting ``-w_g/V`` on
    alpha (the longitudinal gust ``u_g`` is left out: V is held in the MPC's prediction and
    ``u_g`` barely moves nz).

    With ``dx/dt = A x + B delta + E g`` (:class:`GustModel`, inertial ``x``)::

        dx_m/dt = A x_m + B delta + E_m g + (noise),   E_m = E - A M + M F
        nz      = C_nz x_m + D_nz delta + H_m g,        H_m = H - C_nz M

    ``E - A M`` leaves the *kinematic* terms the gust adds (``dh/dt`` gains ``-w_g``, the
    gravity along the path ``g cos(gamma) w_g / V``; ``dalpha/dt = q + ...`` and the
    aerodynamic moments see ``q - q_g``: ``-(aero q column) q_g``), and ``M F`` the gust's own
    decay seen in ``alpha_air`` (``+w_g / (V tau_w)``). In these coordinates the gust's
    direct lift is already in the measured ``alpha_air``: ``H_m = [0, -C_q]`` (only the
    pitch-rate gust's share of nz through ``C_q``). So the measured nz adds almost no
    information about ``g`` beyond alpha, q, theta and h; what reveals the gust is the
    one-period prediction error of those states (:class:`ftmpc.estimation.GustFilter`).

    Attributes:
        F (2, 2), G (2, 1): ``dg/dt = F g + G xi`` (unit white noise), from :class:`GustModel`.
        E (5, 2): ``E_m`` over ``[q, V, alpha, theta, h]``.
        H (2,): ``H_m`` [g per gust unit].
        tau_w_s, sigma_fps: the gust's time constant [s] and ``sigma_w`` [ft/s].
        M (5, 2): ``x_m - x`` per gust unit; ``M G`` is the gust noise's direct input on
            the measured states (alpha_air jumps with ``w_g``).
    """

    F: NDArray[np.float64]
    G: NDArray[np.float64]
    E: NDArray[np.float64]
    H: NDArray[np.float64]
    tau_w_s: float
    sigma_fps: float
    M: NDArray[np.float64]


def measured_vertical_gust(
    A: NDArray[np.float64],
    C_nz: NDArray[np.float64],
    *,
    vt_fps: float,
    h_ft: float,
    gamma_rad: float = 0.0,
    severity: int = 3,
) -> MeasuredGust:
    """:class:`MeasuredGust` for the continuous aircraft ``A`` (5 x 5 over ``[q, V, alpha,
    theta, h]``, deviations) and nz row ``C_nz`` (5,) at true airspeed ``vt_fps`` and
    altitude ``h_ft`` (the Milspec intensity there), ``gamma_rad`` the trim flight-path angle.
    Same aerodynamic/kinematic split of the columns as :func:`gust_model`."""
    A = np.asarray(A, dtype=float)
    C_nz = np.asarray(C_nz, dtype=float)
    if A.shape != (5, 5) or C_nz.shape != (5,):
        raise ValueError(
            f"A must be 5 x 5 and C_nz (5,) over q, V, alpha, theta, h; got {A.shape}, {C_nz.shape}"
        )
    V = float(vt_fps)
    sigma = milspec_sigma_fps(severity, h_ft)
    tau_w = SCALE_LENGTH_FT / (2.0 * V)
    tau_q = 4.0 * WINGSPAN_FT / (math.pi * V)
    k_q = math.pi / (4.0 * WINGSPAN_FT)
    F = np.array([[-1.0 / tau_w, 0.0], [-k_q / tau_w, -1.0 / tau_q]])
    b_w = sigma * math.sqrt(2.0 / tau_w)
    G = np.array([[b_w], [k_q * b_w]])
    iq, iV, ia, ith, ih = range(5)
    aero_alpha = A[:, ia].copy()
    aero_alpha[iV] -= G_FPS2 * math.cos(gamma_rad)
    aero_alpha[ih] = 0.0
    aero_alpha[ith] = 0.0
    aero_q = A[:, iq].copy()
    aero_q[ia] -= 1.0
    aero_q[ith] = 0.0
    aero_q[ih] = 0.0
    E = np.column_stack([-aero_alpha / V, -aero_q])  # inertial x, gust [w_g, q_g]
    H = np.array([-C_nz[ia] / V, -C_nz[iq]])
    M = np.zeros((5, 2))
    M[ia, 0] = -1.0 / V
    E_m = E - A @ M + M @ F
    H_m = H - C_nz @ M
    return MeasuredGust(F, G, E_m, H_m, tau_w, sigma, M)
