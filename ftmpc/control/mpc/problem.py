"""Validated problem data of the MPC for tracking (paper eqs. (6)-(8)), in scaled units.

:func:`build_problem` turns the prediction model of eq. (6), the trim and
:class:`~ftmpc.control.mpc.config.MPCConfig` into :class:`TrackingProblem`: the scaled
dynamics of the decision states, the weights ``Q``, ``R``, the terminal cost ``P`` (discrete
Riccati equation) and LQR gain, the steady-state maps of (7c)/(7g) and the physical limits.
Everything the QP blocks (:mod:`.blocks`) need, computed once, validated, read-only.

``x`` are the *dynamic* states (:attr:`StateLayout.dynamic`), ``w`` the *parametric* ones
(held aircraft states and ``d``), constant over the horizon. Scaling: ``x = s_x x̃``,
``u = s_u ũ`` (NOTES-qp.md: unscaled, OSQP returned wrong "solved" answers).

**Command memory** (issue 9, item 4). With ``MPCConfig.input_rate_weight = w_Δ > 0`` the
cost has ``Σ_{k<N} ||ũ_k - ũ_{k-1}||²_S`` (``S = w_Δ I``, ``u_{-1}`` the applied command).
The terminal cost then belongs to the augmented state ``x_a = [x̃; ũ_{k-1}]``::

    x_a+ = [[A, 0], [0, 0]] x_a + [[B], [I]] ũ,
    l(x_a, ũ) = x̃ᵀQx̃ + ũᵀ(R + S)ũ + ũ_{k-1}ᵀ S ũ_{k-1} - 2 ũ_{k-1}ᵀ S ũ

(deviations from the steady state, where ``Δu = 0``): ``P_a`` solves its Riccati equation
(cross term ``-S``) and weighs ``[x̃_N - x̃_s; ũ_{N-1} - ũ_s]``, so the unconstrained MPC
is the infinite-horizon LQR ``u - u_s = -K (x - x_s) - K_prev (u_{-1} - u_s)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import null_space, solve_discrete_are

from aircraft.parameters import SURFACES
from ftmpc.control.mpc.config import MPCConfig
from ftmpc.errors import ConfigError, SolverError
from ftmpc.prediction import PredictionModel, TrimValues, as_trim_values

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint

N_SURFACES: Final[int] = len(SURFACES)

Array = NDArray[np.float64]
Index = NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class TrackingProblem:
    """The data of (7)-(8) for one prediction model, trim and configuration.

    Attributes (scaled units unless stated; ``x`` dynamic states, ``w`` parametric):
        model, trim, config: what it was built from.
        N: horizon; nx, nu, nd: numbers of dynamic states, inputs, parametric states.
        dy, pa: indices of the dynamic / parametric states in the augmented state.
        ipos, irate, iacc: positions of each surface's pos/vel/acc inside ``x``.
        idd: positions of ``d_δ`` inside ``w``.
        sx, su: scale of one scaled unit of each dynamic state / input (physical units).
        sig: scale of nz [g] (``nz_scale_g``).
        At, Bt: ``x̃_{k+1} = At x̃_k + Bt ũ_k + Adt w`` (7b); Adt per *physical* ``w``.
        c_phys, c_d: nz row over the physical ``x`` and over ``w`` [g per unit].
        ct: nz row in scaled units (scaled nz per scaled state).
        Qt, Rt, Pt: stage weights and terminal cost (Riccati), scaled.
        Kt: scaled LQR gain; K: physical gain (``u - u_s = -K (x - x_s)``, deg per unit).
        Mx, Mu, Lx, Lu: ``[x̃_s; ũ_s] = [Mx; Mu] θ + [Lx; Lu] w`` (7c).
        n_theta: dimension of θ.
        M_theta, L_d: the same in physical units; N_theta, N_d: ``[nz_s; δ_eff,s]`` (7g).
        travel_lo, travel_hi: surface travel, deviations from trim [deg] (4,).
        travel_abs: travel, absolute [deg] (4, 2).
        rate: rate limits [deg/s] (4,).
        nz_dev_bounds: nz limits, deviations from trim [g].
        ts: controller period [s]; rate_step: ``rate * ts``, the largest command change per
            period the actuator can follow [deg] (4,).
        memory: the QP has the previous command as a parameter (Δu cost or rate rows).
        St: scaled Δu weight (``None`` without the Δu cost); Pa: augmented terminal cost
            over ``[x̃_N - x̃_s; ũ_{N-1} - ũ_s]`` (``None`` without it).
        K_prev: physical LQR gain on ``u_{-1} - u_s`` (zeros without the Δu cost).
        dynamic_state_names, parametric_state_names: names of ``x`` and ``w``.
        nz_first_stage: the first stage ``k`` whose nz the trajectory rows (7d) bound
            (1, every stage, unless ``MPCConfig.nz_rows_after_inverse_response``:
            :func:`inverse_response_stages` + 1).
    """

    model: PredictionModel
    trim: TrimValues
    config: MPCConfig
    N: int
    nx: int
    nu: int
    nd: int
    dy: Index
    pa: Index
    ipos: Index
    irate: Index
    iacc: Index
    idd: Index
    sx: Array
    su: Array
    sig: float
    At: Array
    Bt: Array
    Adt: Array
    c_phys: Array
    c_d: Array
    ct: Array
    Qt: Array
    Rt: Array
    Pt: Array
    Kt: Array
    K: Array
    Mx: Array
    Mu: Array
    Lx: Array
    Lu: Array
    n_theta: int
    M_theta: Array
    L_d: Array
    N_theta: Array
    N_d: Array
    travel_lo: Array
    travel_hi: Array
    travel_abs: Array
    rate: Array
    nz_dev_bounds: tuple[float, float]
    ts: float
    rate_step: Array
    memory: bool
    St: Array | None
    Pa: Array | None
    K_prev: Array
    dynamic_state_names: tuple[str, ...]
    parametric_state_names: tuple[str, ...]
    nz_first_stage: int = 1


def build_problem(
    model: PredictionModel, trim: TrimValues | OperatingPoint, config: MPCConfig | None = None
) -> TrackingProblem:
    """Validate and compute the problem data (module docstring).

    Raises:
        ConfigError: a kept aircraft state without weight or scale; a model with no steady
            state other than the origin, or none with nz different from trim.
        SolverError: the Riccati equation of the terminal cost has no solution.
    """
    trim = as_trim_values(trim)
    cfg = config or MPCConfig()
    lay = model.layout
    N = cfg.horizon
    dy, pa = lay.dynamic, lay.parametric
    nx, nu = len(dy), N_SURFACES
    A_pp = np.asarray(model.A)[np.ix_(dy, dy)]
    B_p = np.asarray(model.B)[dy]
    A_pd = np.asarray(model.A)[np.ix_(dy, pa)]
    nd = len(pa)
    ipos = lay.local(lay.position, dy)
    irate = lay.local(lay.rate, dy)
    iacc = lay.local(lay.acceleration, dy)
    idd = lay.local(np.arange(lay.d_delta.start, lay.d_delta.stop), pa)  # d_δ inside w
    dyn_ac = [model.aircraft_states[j] for j in range(lay.n_aircraft) if j not in lay.held]

    # --- scaling --------------------------------------------------------------------
    missing = [s for s in dyn_ac if s not in cfg.aircraft_weights or s not in cfg.aircraft_scales]
    if missing:
        raise ConfigError(f"MPCConfig.aircraft_weights/aircraft_scales need the state(s) {missing}")
    sx = np.empty(nx)
    qd = np.empty(nx)
    for j, s in enumerate(dyn_ac):
        sx[j] = cfg.aircraft_scales[s]
        qd[j] = cfg.aircraft_weights[s]
    sx[ipos] = cfg.position_scale_deg
    sx[irate] = cfg.rate_scale_dps
    sx[iacc] = cfg.acceleration_scale_dps2
    qd[ipos] = cfg.position_weight
    qd[irate] = cfg.rate_weight
    qd[iacc] = cfg.acceleration_weight
    su = np.full(nu, cfg.input_scale_deg)
    sig = cfg.nz_scale_g
    At = A_pp * sx[None, :] / sx[:, None]
    Bt = B_p * su[None, :] / sx[:, None]
    Adt = A_pd / sx[:, None]  # per physical w
    c_phys = np.asarray(model.C)[0, dy]
    c_d = np.asarray(model.C)[0, pa]
    ct = c_phys * sx / sig  # scaled nz per scaled state
    Qt = np.diag(qd) + cfg.nz_weight * np.outer(ct, ct)
    Rt = cfg.input_weight * np.eye(nu)

    # --- terminal cost and LQR ----------------------------------------------------------
    try:
        Pt = solve_discrete_are(At, Bt, Qt, Rt)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise SolverError(f"TrackingMPC: the Riccati equation has no solution: {exc}") from exc
    Kt = np.linalg.solve(Rt + Bt.T @ Pt @ Bt, Bt.T @ Pt @ At)
    St: Array | None = None
    Pa: Array | None = None
    K_prev = np.zeros((nu, nu))
    if cfg.input_rate_weight > 0:
        St = cfg.input_rate_weight * np.eye(nu)
        Aa = np.zeros((nx + nu, nx + nu))
        Aa[:nx, :nx] = At
        Ba = np.vstack([Bt, np.eye(nu)])
        Qa = np.zeros((nx + nu, nx + nu))
        Qa[:nx, :nx] = Qt
        Qa[nx:, nx:] = St
        Sa = np.vstack([np.zeros((nx, nu)), -St])
        try:
            Pa = solve_discrete_are(Aa, Ba, Qa, Rt + St, s=Sa)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"TrackingMPC: the augmented Riccati equation has no solution: {exc}") from exc
        Ka = np.linalg.solve(Rt + St + Ba.T @ Pa @ Ba, Ba.T @ Pa @ Aa + Sa.T)
        Kt = Ka[:, :nx]
        K_prev = Ka[:, nx:]  # scaled per scaled = physical (same input scale on every surface)
        K_prev = su[:, None] * K_prev / su[None, :]
    K = su[:, None] * Kt / sx[None, :]  # physical: u - u_s = -K (x - x_s) [- K_prev (u_-1 - u_s)]

    # --- steady-state manifold (7c), (7g) ----------------------------------------------
    Ess = np.hstack([At - np.eye(nx), Bt])
    Mt = null_space(Ess)
    nth = Mt.shape[1]
    if nth == 0:
        raise ConfigError("TrackingMPC: the model has no steady state other than the origin")
    Lt = -np.linalg.pinv(Ess) @ Adt
    Mx, Mu, Lx, Lu = Mt[:nx], Mt[nx:], Lt[:nx], Lt[nx:]
    scale_xu = np.concatenate([sx, su])
    Cp = np.asarray(model.C)[:, dy]
    Cd = np.asarray(model.C)[:, pa]
    N_theta = Cp @ (Mx * sx[:, None])
    N_d = Cp @ (Lx * sx[:, None]) + Cd
    if np.linalg.norm(N_theta[0]) < 1e-9:
        raise ConfigError(
            f"TrackingMPC: with the aircraft states {model.aircraft_states} no steady "
            f"state has nz different from trim (drop the integrators theta, h)"
        )

    # --- limits (deviations from trim) --------------------------------------------------
    travel_lo = np.array([model.actuators[s].min_deg for s in SURFACES]) - trim.delta_deg
    travel_hi = np.array([model.actuators[s].max_deg for s in SURFACES]) - trim.delta_deg
    rate = np.array([model.actuators[s].rate_limit_dps for s in SURFACES])
    ts = float(model.ts)
    nz_dev = (cfg.nz_min_g - trim.nz_g, cfg.nz_max_g - trim.nz_g)
    travel_abs = np.column_stack([travel_lo, travel_hi]) + trim.delta_deg[:, None]

    return TrackingProblem(
        model=model,
        trim=trim,
        config=cfg,
        N=N,
        nx=nx,
        nu=nu,
        nd=nd,
        dy=dy,
        pa=pa,
        ipos=ipos,
        irate=irate,
        iacc=iacc,
        idd=idd,
        sx=sx,
        su=su,
        sig=sig,
        At=At,
        Bt=Bt,
        Adt=Adt,
        c_phys=c_phys,
        c_d=c_d,
        ct=ct,
        Qt=Qt,
        Rt=Rt,
        Pt=Pt,
        Kt=Kt,
        K=K,
        Mx=Mx,
        Mu=Mu,
        Lx=Lx,
        Lu=Lu,
        n_theta=nth,
        M_theta=Mt * scale_xu[:, None],
        L_d=Lt * scale_xu[:, None],
        N_theta=N_theta,
        N_d=N_d,
        travel_lo=travel_lo,
        travel_hi=travel_hi,
        travel_abs=travel_abs,
        rate=rate,
        nz_dev_bounds=nz_dev,
        ts=ts,
        rate_step=rate * ts,
        memory=bool(cfg.input_rate_weight > 0 or cfg.command_rate_limit),
        St=St,
        Pa=Pa,
        K_prev=K_prev,
        dynamic_state_names=tuple(model.state_names[i] for i in dy),
        parametric_state_names=tuple(model.state_names[i] for i in pa),
        nz_first_stage=(nz_first_stage(At, Bt, ct, N) if cfg.nz_rows_after_inverse_response else 1),
    )


INVERSE_RESPONSE_GROUPS: Final[tuple[tuple[int, ...], ...]] = ((0, 1, 2, 3), (0, 1), (2, 3))
"""Input groups whose step response :func:`inverse_response_stages` checks: collective,
inner pair, outer pair (indices into SURFACES; the allocation cost moves a pair together)."""


def inverse_response_stages(At: Array, Bt: Array, ct: Array, N: int) -> int:
    """The stages of the elevator -> nz inverse response within the horizon [stages].

    Collective elevator -> nz has a right-half-plane zero (+9.25 rad/s at the paper's
    point, ``docs/gust_floor.md``): after a step of the elevator command at stage 0, the
    predicted nz ``y_k = c̃ x̃_k`` (eq. (7b) with ``x̃_0 = 0``, ``ũ_k = 1`` on a group)
    first moves *against* the sign it settles to (the tail load), and crosses over
    only after a few stages. On those stages any command the plan can make moves nz the
    wrong way for as long as it is held; a plan can lower their nz only with the inverse
    response of a move it must reverse a few stages later (the rate-limited bang-bang
    commands of issue 8's false alarm, ``docs/false_alarm_5005.md``). Returns the last
    stage ``k`` in ``1..N`` at which ``y_k`` does not have the sign it settles to, the
    largest over :data:`INVERSE_RESPONSE_GROUPS` (0: no inverse response). The settled
    sign is read at stage ``max(N, SETTLE_STAGES)`` (4 s at 0.04 s, many short-period time
    constants; the horizon's last stage alone can still be inside the inverse response
    on a short horizon). ``N``: the inverse response fills the whole horizon (the caller
    then falls back to every stage). Scaled units (the sign is scale-free)."""
    last = 0
    n_sim = max(N, SETTLE_STAGES)
    for group in INVERSE_RESPONSE_GROUPS:
        u = np.zeros(Bt.shape[1])
        u[list(group)] = 1.0
        b = Bt @ u
        x = np.zeros(At.shape[0])
        y = np.empty(n_sim)
        for k in range(n_sim):
            x = At @ x + b
            y[k] = float(ct @ x)
        if y[-1] == 0.0:
            continue
        wrong = np.flatnonzero(np.sign(y[:N]) != np.sign(y[-1]))
        if wrong.size:
            last = max(last, int(wrong[-1]) + 1)
    return last


SETTLE_STAGES: Final[int] = 100
"""Stage at which :func:`inverse_response_stages` reads the settled sign of the step
response [stages] (4 s at the 0.04-s control period)."""


def nz_first_stage(At: Array, Bt: Array, ct: Array, N: int) -> int:
    """First stage ``k_0`` of the soft nz rows of (7d) with
    ``MPCConfig.nz_rows_after_inverse_response``: the stage after the inverse response
    (:func:`inverse_response_stages`). Documented fallback: 1 (every stage, the paper's
    rows) when the inverse response fills the horizon, so no stage would be left; the
    stage used is in the MPC's :attr:`Problem.nz_first_stage` and the run's meta."""
    last = inverse_response_stages(At, Bt, ct, N)
    return 1 if last >= N else last + 1
