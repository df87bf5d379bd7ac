"""(7e): the constraints on the artificial reference ``(x_s, u_s) = M_θ θ + L_d w``
((7c), (7g) substituted): reconfigured bounds ``g_θ`` on the effective steady positions,
the steady commands, the tightened steady nz interval (soft); and the epigraph rows of the
exact offset penalty of (8) (Ferramosca 2009)."""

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


def reference_positions(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), hard: ``g_θ,lo <= δ_eff,s = pos_s + d_δ <= g_θ,hi`` (the reconfigured bound)."""
    nu, ps = pr.nu, pr.config.position_scale_deg
    Ab = sp.lil_matrix((nu, vl.n))
    Glb = zeros_g(nu, pl)
    Gub = zeros_g(nu, pl)
    for i in range(nu):
        Ab[i, vl.theta] = pr.Mx[pr.ipos[i]]
        for G, ip in ((Glb, pl.g_lo), (Gub, pl.g_hi)):
            G[i, ip.start + i] = 1.0 / ps
            G[i, pl.w] -= pr.Lx[pr.ipos[i]]
            G[i, pl.w.start + pr.idd[i]] -= 1.0 / ps
    return [RowBlock("reference_position", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)]


def reference_commands(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), hard: steady commands within the travel (or within ``g_θ`` with
    ``steady_command_in_reference_bounds``)."""
    nu = pr.nu
    Ab = sp.lil_matrix((nu, vl.n))
    Ab[:, vl.theta] = pr.Mu
    Glb = zeros_g(nu, pl)
    Gub = zeros_g(nu, pl)
    Glb[:, pl.w] = -pr.Lu
    Gub[:, pl.w] = -pr.Lu
    if pr.config.steady_command_in_reference_bounds:
        Glb[:, pl.g_lo] = np.diag(1.0 / pr.su)
        Gub[:, pl.g_hi] = np.diag(1.0 / pr.su)
        return [RowBlock("reference_command", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)]
    return [RowBlock("reference_command", Ab, pr.travel_lo / pr.su, pr.travel_hi / pr.su, Glb, Gub)]


def reference_load_factor(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), soft: ``nz_s`` in the steady interval tightened by the margin and ``E ε_nl``
    (the interval is the parameter ``[nz_s_lo, nz_s_hi]``; own slack, heavily penalised)."""
    sig = pr.sig
    k_nzs = slack_unit(pr.config.steady_nz_slack_linear)
    out = []
    for name, sign in (("reference_nz_upper", -1.0), ("reference_nz_lower", 1.0)):
        Ab = sp.lil_matrix((1, vl.n))
        Ab[0, vl.theta] = pr.N_theta[0] / sig
        Ab[0, vl.oss] = sign * k_nzs
        G = zeros_g(1, pl)
        G[0, pl.w] = -pr.N_d[0] / sig
        if sign < 0:
            G[0, pl.nz_s_hi] += 1.0 / sig
            out.append(RowBlock(name, Ab, np.full(1, -np.inf), np.zeros(1), zeros_g(1, pl), G))
        else:
            G[0, pl.nz_s_lo] += 1.0 / sig
            out.append(RowBlock(name, Ab, np.zeros(1), np.full(1, np.inf), G, zeros_g(1, pl)))
    return out


def offset_epigraph(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """Exact offset penalty of (8) as an epigraph: ``t >= |nz_s - ν| / σ`` (the cost has
    ``ρ1e t``; Ferramosca et al. 2009)."""
    sig = pr.sig
    k_off = slack_unit(pr.config.rho1_exact)
    out = []
    for name, sign in (("offset_upper", 1.0), ("offset_lower", -1.0)):
        # sign * (nz_s - ν)/σ <= t  <=>  t*k - sign*Nθθ/σ >= sign*(N_d d - ν)/σ
        Ab = sp.lil_matrix((1, vl.n))
        Ab[0, vl.oto] = k_off
        Ab[0, vl.theta] = -sign * pr.N_theta[0] / sig
        G = zeros_g(1, pl)
        G[0, pl.w] = sign * pr.N_d[0] / sig
        G[0, pl.nu] = -sign / sig
        out.append(RowBlock(name, Ab, np.zeros(1), np.full(1, np.inf), G, zeros_g(1, pl)))
    return out
