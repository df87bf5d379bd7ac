"""Cost (7a) with (8): the tracking, offset and added penalty terms, one builder each
(:class:`~.layout.CostTerm` residual rows ``r = E z - F w - g ν - H u_prev``, cost
``rᵀ W r``). The slack penalties of (7f) are in :mod:`.slacks`."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc.blocks.layout import (
    CostTerm,
    VariableLayout,
)
from ftmpc.control.mpc.problem import TrackingProblem

Array = NDArray[np.float64]


def state_tracking(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``||x_k - x_s||²_Q`` for ``k < N`` and the terminal ``||x_N - x_s||²_P``
    (``x_s = M_x θ + L_x w``, (7c)). With the Δu cost the terminal term is the augmented
    ``||[x_N - x_s; u_{N-1} - u_s]||²_{P_a}`` (:mod:`.problem`)."""
    t = CostTerm([], [], [], [])
    for k in range(pr.N + 1):
        if k == pr.N and pr.Pa is not None:
            nx, nu = pr.nx, pr.nu
            Ek = sp.lil_matrix((nx + nu, vl.n))
            Ek[:nx, vl.x(k)] = sp.eye(nx)
            Ek[:nx, vl.theta] = -pr.Mx
            Ek[nx:, vl.u(k - 1)] = sp.eye(nu)
            Ek[nx:, vl.theta] = -pr.Mu
            t.E.append(Ek)
            t.F.append(np.vstack([pr.Lx, pr.Lu]))
            t.g.append(np.zeros(nx + nu))
            t.W.append(pr.Pa)
            continue
        Ek = sp.lil_matrix((pr.nx, vl.n))
        Ek[:, vl.x(k)] = sp.eye(pr.nx)
        Ek[:, vl.theta] = -pr.Mx
        t.E.append(Ek)
        t.F.append(pr.Lx)
        t.g.append(np.zeros(pr.nx))
        t.W.append(pr.Qt if k < pr.N else pr.Pt)
    return t


def input_tracking(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``||u_k - u_s||²_R``, ``k < N`` (``u_s = M_u θ + L_u w``, (7c))."""
    t = CostTerm([], [], [], [])
    for k in range(pr.N):
        Ek = sp.lil_matrix((pr.nu, vl.n))
        Ek[:, vl.u(k)] = sp.eye(pr.nu)
        Ek[:, vl.theta] = -pr.Mu
        t.E.append(Ek)
        t.F.append(pr.Lu)
        t.g.append(np.zeros(pr.nu))
        t.W.append(pr.Rt)
    return t


def input_rate_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """Command-change penalty added to (8): ``||ũ_k - ũ_{k-1}||²_S``, ``k = 0..N-1``, with
    ``ũ_{-1} = u_prev / s_u`` (a parameter). No rows without ``input_rate_weight``."""
    t = CostTerm([], [], [], [], [])
    if pr.St is None:
        return t
    nu = pr.nu
    for k in range(pr.N):
        Ek = sp.lil_matrix((nu, vl.n))
        Ek[:, vl.u(k)] = sp.eye(nu)
        if k > 0:
            Ek[:, vl.u(k - 1)] = -sp.eye(nu)
        t.E.append(Ek)
        t.F.append(np.zeros((nu, pr.nd)))
        t.g.append(np.zeros(nu))
        t.H.append(np.diag(1.0 / pr.su) if k == 0 else np.zeros((nu, nu)))
        t.W.append(pr.St)
    return t


def offset_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``ρ1 ((nz_s - ν)/σ)²`` with ``nz_s = N_θ θ + N_d w`` (7g)."""
    Ek = sp.lil_matrix((1, vl.n))
    Ek[0, vl.theta] = pr.N_theta[0] / pr.sig
    return CostTerm(
        [Ek], [-(pr.N_d[0] / pr.sig)[None, :]], [np.array([1.0 / pr.sig])], [np.array([[pr.config.rho1]])]
    )


def allocation_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """Allocation preference ``w_a ||Π δ_eff,s||²`` on the non-collective part of the
    effective steady positions (``Π = I - 11ᵀ/4``; not in the paper, see
    :mod:`ftmpc.control.mpc`)."""
    nu, cfg = pr.nu, pr.config
    Pi = np.eye(nu) - np.full((nu, nu), 1.0 / nu)
    Sdd = np.zeros((nu, pr.nd))
    Sdd[:, pr.idd] = np.eye(nu) / cfg.position_scale_deg
    Ek = sp.lil_matrix((nu, vl.n))
    Ek[:, vl.theta] = Pi @ pr.Mx[pr.ipos]
    return CostTerm(
        [Ek], [-Pi @ (pr.Lx[pr.ipos] + Sdd)], [np.zeros(nu)], [cfg.allocation_weight * np.eye(nu)]
    )
