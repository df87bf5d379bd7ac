"""The prediction rows: (7h) ``x_0 = x_init`` and (7b) the model (6) over the horizon
(the equality rows the condensed backend eliminates, :mod:`..backends.daqp`)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc.blocks.layout import (
    ParameterLayout,
    RowBlock,
    VariableLayout,
    zeros_g,
)
from ftmpc.control.mpc.problem import TrackingProblem

Array = NDArray[np.float64]


def initial_state(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7h): ``x_0 = x_init`` (scaled)."""
    nx = pr.nx
    Ab = sp.lil_matrix((nx, vl.n))
    Ab[:, vl.x(0)] = sp.eye(nx)
    G = zeros_g(nx, pl)
    G[:, pl.x_init] = np.diag(1.0 / pr.sx)
    return [RowBlock("initial", Ab, np.zeros(nx), np.zeros(nx), G, G.copy())]


def dynamics(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7b): ``x_{k+1} - A x_k - B u_k = A_w w``, ``k = 0..N-1`` (eq. (6), ``w`` constant)."""
    N, nx = pr.N, pr.nx
    Ab = sp.lil_matrix((N * nx, vl.n))
    G = zeros_g(N * nx, pl)
    for k in range(N):
        r = slice(k * nx, (k + 1) * nx)
        Ab[r, vl.x(k + 1)] = sp.eye(nx)
        Ab[r, vl.x(k)] = -pr.At
        Ab[r, vl.u(k)] = -pr.Bt
        G[r, pl.w] = pr.Adt
    return [RowBlock("dynamics", Ab, np.zeros(N * nx), np.zeros(N * nx), G, G.copy(), nx, N)]
