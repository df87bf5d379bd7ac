"""(7f): the slack variables' penalties (added to the cost (7a)) and their rows ``s >= 0``,
``t >= 0``."""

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


def slack_penalties(pr: TrackingProblem, vl: VariableLayout) -> tuple[Array, Array]:
    """(7f) penalties: per-variable quadratic (diagonal of ``P``/2) and linear (``q_0``)
    weights of the slacks, and the exact offset penalty ``ρ1e t`` (units:
    :func:`slack_unit`)."""
    cfg = pr.config
    k_nz, k_rate = slack_unit(cfg.nz_slack_linear), slack_unit(cfg.rate_slack_linear)
    k_nzs, k_off = slack_unit(cfg.steady_nz_slack_linear), slack_unit(cfg.rho1_exact)
    quad = np.zeros(vl.n)
    lin = np.zeros(vl.n)
    quad[vl.osn : vl.osr] = cfg.nz_slack_quadratic * k_nz**2
    lin[vl.osn : vl.osr] = cfg.nz_slack_linear * k_nz
    quad[vl.osr] = cfg.rate_slack_quadratic * k_rate**2
    lin[vl.osr] = cfg.rate_slack_linear * k_rate
    quad[vl.oss] = cfg.steady_nz_slack_quadratic * k_nzs**2
    lin[vl.oss] = cfg.steady_nz_slack_linear * k_nzs
    lin[vl.oto] = cfg.rho1_exact * k_off
    return quad, lin


def slacks_nonnegative(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7f): ``s >= 0`` (nz slacks, rate slack, steady nz slack) and ``t >= 0``."""
    n = pr.N + 3
    Ab = sp.lil_matrix((n, vl.n))
    Ab[:, vl.osn : vl.n] = sp.eye(n)
    return [RowBlock("slack", Ab, np.zeros(n), np.full(n, np.inf), zeros_g(n, pl), zeros_g(n, pl))]
