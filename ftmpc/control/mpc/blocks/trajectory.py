"""(7d): the constraints on the predicted trajectory, ``k`` over the horizon: travel on
the effective positions and on the commands (hard), surface rates and load factor (soft,
through the slacks of (7f)), and the added command-rate rows (hard)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc.blocks.layout import (
    ParameterLayout,
    RowBlock,
    VariableLayout,
    slack_unit,
    zeros_g,
)
from ftmpc.control.mpc.problem import TrackingProblem

Array = NDArray[np.float64]


def effective_positions(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard: travel on the effective positions ``pos_k + d_δ``, ``k = 1..N``."""
    N, nu, ps = pr.N, pr.nu, pr.config.position_scale_deg
    Ab = sp.lil_matrix((N * nu, vl.n))
    Glb = zeros_g(N * nu, pl)
    for k in range(N):
        for i in range(nu):
            row = k * nu + i
            Ab[row, vl.ox + (k + 1) * pr.nx + pr.ipos[i]] = 1.0
            Glb[row, pl.w.start + pr.idd[i]] = -1.0 / ps
    return [
        RowBlock(
            "position",
            Ab,
            np.tile(pr.travel_lo, N) / ps,
            np.tile(pr.travel_hi, N) / ps,
            Glb,
            Glb.copy(),
            nu,
            N,
        )
    ]


def commands(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard: travel on the commands ``u_k``, ``k = 0..N-1`` (the step replaces these
    bounds by the command bounds of :class:`~ftmpc.control.mpc.bounds.SurfaceBounds`)."""
    N, nu = pr.N, pr.nu
    Ab = sp.lil_matrix((N * nu, vl.n))
    for k in range(N):
        Ab[k * nu : (k + 1) * nu, vl.u(k)] = sp.eye(nu)
    return [
        RowBlock(
            "command",
            Ab,
            np.tile(pr.travel_lo / pr.su, N),
            np.tile(pr.travel_hi / pr.su, N),
            zeros_g(N * nu, pl),
            zeros_g(N * nu, pl),
            nu,
            N,
        )
    ]


def rates(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), soft: ``|vel_k| <= rate_limit + s_rate``, ``k = 1..N``, one shared slack (none
    with ``rate_constraints=False``)."""
    if not pr.config.rate_constraints:
        return []
    N, nu = pr.N, pr.nu
    k_rate = slack_unit(pr.config.rate_slack_linear)
    lim = np.tile(pr.rate, N) / pr.config.rate_scale_dps
    out = []
    for name, sign in (("rate_upper", -1.0), ("rate_lower", 1.0)):
        Ab = sp.lil_matrix((N * nu, vl.n))
        for k in range(N):
            for i in range(nu):
                row = k * nu + i
                Ab[row, vl.ox + (k + 1) * pr.nx + pr.irate[i]] = 1.0
                Ab[row, vl.osr] = sign * k_rate
        if sign < 0:
            out.append(
                RowBlock(
                    name, Ab, np.full(N * nu, -np.inf), lim, zeros_g(N * nu, pl), zeros_g(N * nu, pl), nu, N
                )
            )
        else:
            out.append(
                RowBlock(
                    name, Ab, -lim, np.full(N * nu, np.inf), zeros_g(N * nu, pl), zeros_g(N * nu, pl), nu, N
                )
            )
    return out


def command_rates(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard, added: ``|u_k - u_{k-1}| <= rate_limit Ts``, ``k = 0..N-1``, with
    ``u_{-1} = u_prev`` (the applied command, a parameter): no command step asks for more
    than the actuator can follow in one period. Feasible whenever ``u_prev`` is within the
    command bounds (the step clips it there: holding it is then a feasible plan). None
    with ``command_rate_limit=False``."""
    if not pr.config.command_rate_limit:
        return []
    N, nu = pr.N, pr.nu
    Ab = sp.lil_matrix((N * nu, vl.n))
    G = zeros_g(N * nu, pl)
    for k in range(N):
        r = slice(k * nu, (k + 1) * nu)
        Ab[r, vl.u(k)] = sp.eye(nu)
        if k > 0:
            Ab[r, vl.u(k - 1)] = -sp.eye(nu)
    G[:nu, pl.u_prev] = np.diag(1.0 / pr.su)
    lim = np.tile(pr.rate_step / pr.su, N)
    return [RowBlock("command_rate", Ab, -lim, lim, G, G.copy(), nu, N)]


def load_factor(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), soft: ``nz_min + b_k - s_k <= nz_k <= nz_max - b_k + s_k``, ``k = k_0..N``
    (``b_k`` the chance-constraint back-off, a parameter; none without it). ``k_0 =``
    ``pr.nz_first_stage``: 1 (the paper), or the first stage after the elevator's inverse
    response (:func:`~ftmpc.control.mpc.problem.inverse_response_stages`); the slacks of
    the stages before it stay in ``z``, unconstrained but penalised, hence 0."""
    N, sig = pr.N, pr.sig
    k_nz = slack_unit(pr.config.nz_slack_linear)
    nzmin, nzmax = pr.nz_dev_bounds
    first = pr.nz_first_stage - 1  # index of stage k_0 among the N stages 1..N
    n = N - first
    out = []
    for name, sign in (("nz_upper", -1.0), ("nz_lower", 1.0)):
        Ab = sp.lil_matrix((n, vl.n))
        G = zeros_g(n, pl)
        for r, k in enumerate(range(first, N)):
            Ab[r, vl.x(k + 1)] = pr.ct
            Ab[r, vl.osn + k] = sign * k_nz
            G[r, pl.w] = -pr.c_d / sig
            if pl.n_backoff:
                G[r, pl.nz_backoff.start + k] = sign / sig
        if sign < 0:
            out.append(
                RowBlock(name, Ab, np.full(n, -np.inf), np.full(n, nzmax / sig), zeros_g(n, pl), G, 1, n)
            )
        else:
            out.append(
                RowBlock(name, Ab, np.full(n, nzmin / sig), np.full(n, np.inf), G, zeros_g(n, pl), 1, n)
            )
    return out
