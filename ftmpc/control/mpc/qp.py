"""The QP of the MPC for tracking, assembled once from the equation blocks of :mod:`.blocks`.

``min ½ zᵀPz + qᵀz  s.t.  l <= A z <= u`` with constant ``P``, ``A`` and vectors affine in
the named parameter vector ``p`` (:class:`~ftmpc.control.mpc.blocks.ParameterLayout`)::

    q = q_0 + G_q [w; ν (; u_prev)],    l = l_0 + G_l p,    u = u_0 + G_u p

(the command rows of ``l_0``/``u_0`` are replaced per step by the command bounds). Built
by :func:`build_qp`; per step :meth:`TrackingQP.vectors` evaluates the maps (one dense
product over the rows that depend on ``p``). Solver-neutral: backends take it from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc import blocks
from ftmpc.control.mpc.blocks import ParameterLayout, VariableLayout, slack_unit
from ftmpc.control.mpc.problem import TrackingProblem
from ftmpc.control.mpc.results import _SolutionMaps

Array = NDArray[np.float64]

NEGLIGIBLE_RTOL: Final[float] = 1e-12
"""Entries of ``P`` and ``A`` smaller than this times the largest entry of both their row and
their column are dropped (:func:`_drop_negligible`)."""


def _drop_negligible(
    M: sp.csc_matrix, *, symmetric: bool = False, rtol: float = NEGLIGIBLE_RTOL
) -> sp.csc_matrix:
    """``M`` without the entries that are rounding noise of its assembly.

    The steady-state basis has rows of ~1e-17 for the surface rates and accelerations (they
    are zero at any steady state), so ``E^T W E`` couples θ to every rate and acceleration
    of the horizon with entries of ~1e-16 (a third of ``P``'s nonzeros on the default
    problem), and the linearization's nz row has a ~1e-14 pitch-rate coefficient. As
    explicit nonzeros they only add fill to OSQP's KKT factor (8 % of it) and work to every
    product; dropping an entry ``|m_ij| < rtol * min(max_row_i, max_col_j)`` changes the
    solution at that relative level. ``symmetric``: ``M`` is the upper triangle of a
    symmetric matrix (row and column maxima taken over the whole matrix).
    """
    C = M.tocoo()
    a = np.abs(C.data)
    rmax = np.zeros(C.shape[0])
    cmax = np.zeros(C.shape[1])
    np.maximum.at(rmax, C.row, a)
    np.maximum.at(cmax, C.col, a)
    if symmetric:
        rmax = cmax = np.maximum(rmax, cmax)
    keep = a >= rtol * np.minimum(rmax[C.row], cmax[C.col])
    return sp.csc_matrix((C.data[keep], (C.row[keep], C.col[keep])), shape=C.shape)


@dataclass(frozen=True, eq=False)
class TrackingQP:
    """The assembled QP and the affine maps of its vectors (module docstring).

    Attributes:
        problem: the :class:`~ftmpc.control.mpc.problem.TrackingProblem`.
        variables, parameters: the layouts of ``z`` and ``p``.
        P: upper triangle of the Hessian (CSC); A: constraint matrix (CSC).
        q0, Gq: ``q = q0 + Gq [w; ν]`` (``[w; ν; u_prev]`` with command memory).
        l0, u0, Gl, Gu: ``l = l0 + Gl p``, ``u = u0 + Gu p`` (travel as command bounds).
        rows_l, rows_u, G_lu: the rows of ``Gl``/``Gu`` with nonzeros and their stacked
            dense map (what the per-step product evaluates).
        row_layout: block name -> rows; groups: (start, rows per stage, stages) of the
            staged blocks (dual warm-start shift); shift_x, shift_y: the one-stage shift
            maps of the primal and dual solutions.
        variable_scale: physical value = ``variable_scale * z``.
        slack_scale: physical size of one unit of ``s_nz`` [g], ``s_rate`` [deg/s],
            ``s_nz_steady`` [g].
        cmd_rows: per surface, the rows of its commands ``u_0..u_{N-1}``.
        solution_maps: turns a solution into the plan's and reference's arrays.
    """

    problem: TrackingProblem
    variables: VariableLayout
    parameters: ParameterLayout
    P: sp.csc_matrix
    A: sp.csc_matrix
    q0: Array
    Gq: Array
    l0: Array
    u0: Array
    Gl: Array
    Gu: Array
    rows_l: NDArray[np.intp]
    rows_u: NDArray[np.intp]
    G_lu: Array
    row_layout: dict[str, slice]
    groups: tuple[tuple[int, int, int], ...]
    shift_x: NDArray[np.intp]
    shift_y: NDArray[np.intp]
    variable_scale: Array
    slack_scale: tuple[float, float, float]
    cmd_rows: tuple[NDArray[np.intp], ...]
    solution_maps: _SolutionMaps

    @property
    def n_variables(self) -> int:
        return self.variables.n

    @property
    def n_constraints(self) -> int:
        return self.A.shape[0]

    def setup_vectors(self, p: Array, pq: Array) -> tuple[Array, Array, Array]:
        """``(q, l, u)`` by the full products (what the solvers are set up with)."""
        return self.q0 + self.Gq @ pq, self.l0 + self.Gl @ p, self.u0 + self.Gu @ p

    def vectors(self, p: Array, pq: Array, l_base: Array, u_base: Array) -> tuple[Array, Array, Array]:
        """``(q, l, u)`` for the parameters ``p`` (and ``pq = [w; ν]``), from the bases
        ``l_base``/``u_base`` (``l0``/``u0`` with the step's command bounds). New arrays."""
        q = self.q0 + self.Gq @ pq
        # = l0 + G_l p and u0 + G_u p (the other rows of G are zero)
        r = self.G_lu @ p
        nl = len(self.rows_l)
        lv = l_base.copy()
        lv[self.rows_l] += r[:nl]
        uv = u_base.copy()
        uv[self.rows_u] += r[nl:]
        return q, lv, uv


def build_qp(pr: TrackingProblem) -> TrackingQP:
    """Assemble (7a)-(7h), (8) from the block builders (:mod:`.blocks`), in row order."""
    cfg = pr.config
    N, nx, nu, nd = pr.N, pr.nx, pr.nu, pr.nd
    vl = VariableLayout(N, nx, nu, pr.n_theta)
    pl = ParameterLayout(
        nx, nd, nu, nu if pr.memory else 0, N if cfg.nz_violation_probability is not None else 0
    )
    sig = pr.sig

    # --- variable scale -----------------------------------------------------------------
    k_nz = slack_unit(cfg.nz_slack_linear)
    k_rate = slack_unit(cfg.rate_slack_linear)
    k_nzs = slack_unit(cfg.steady_nz_slack_linear)
    k_off = slack_unit(cfg.rho1_exact)
    vscale = np.ones(vl.n)
    vscale[vl.ox : vl.ou] = np.tile(pr.sx, N + 1)
    vscale[vl.ou : vl.oth] = np.tile(pr.su, N)
    vscale[vl.osn : vl.osr] = sig * k_nz
    vscale[vl.osr] = cfg.rate_scale_dps * k_rate
    vscale[vl.oss] = sig * k_nzs
    vscale[vl.oto] = sig * k_off
    maps = _SolutionMaps(
        N=N,
        nx=nx,
        nu=nu,
        offsets=(vl.ox, vl.ou, vl.oth, vl.osn),
        sx=pr.sx,
        su=pr.su,
        trim_delta_deg=pr.trim.delta_deg,
        trim_nz_g=pr.trim.nz_g,
        c_phys=pr.c_phys,
        c_d=pr.c_d,
        ipos=np.asarray(pr.ipos, dtype=np.intp),
        idd=np.asarray(pr.idd, dtype=np.intp),
        ML=np.block([[pr.Mx, pr.Lx], [pr.Mu, pr.Lu]]),
        s_xu=np.concatenate([pr.sx, pr.su]),
    )

    # --- cost: Σ rᵀWr with r = E z - F w - g ν (7a), (8) --------------------------------
    E_rows: list[sp.spmatrix] = []
    F_rows: list[Array] = []
    g_rows: list[Array] = []
    W_blocks: list[Array] = []
    H_rows: list[Array] = []
    for build in blocks.COST_BUILDERS:
        term = build(pr, vl)
        E_rows += term.E
        F_rows += term.F
        g_rows += term.g
        W_blocks += term.W
        H_rows += term.H or [np.zeros((len(gi), pl.n_memory)) for gi in term.g]
    E = sp.vstack(E_rows).tocsc()
    Fm = np.vstack(F_rows)
    gv = np.concatenate(g_rows)
    W = sp.block_diag(W_blocks, format="csc")
    EW = (E.T @ W).tocsc()
    Pq = (2.0 * (EW @ E)).tocsc()
    slack_quad, slack_lin = blocks.slack_penalties(pr, vl)
    Pq = (Pq + sp.diags(2.0 * slack_quad)).tocsc()
    P = _drop_negligible(sp.triu(Pq, format="csc"), symmetric=True)
    Gq = np.hstack([-2.0 * np.asarray(EW @ Fm), -2.0 * np.asarray(EW @ gv)[:, None]])
    if pl.n_memory:
        Gq = np.hstack([Gq, -2.0 * np.asarray(EW @ np.vstack(H_rows))])

    # --- constraints (7b)-(7h) ------------------------------------------------------------
    rows: list[blocks.RowBlock] = []
    for build_rows in blocks.CONSTRAINT_BUILDERS:
        rows += build_rows(pr, vl, pl)
    row_layout: dict[str, slice] = {}
    groups: list[tuple[int, int, int]] = []
    nrow = 0
    for b in rows:
        r = b.A.shape[0]
        row_layout[b.name] = slice(nrow, nrow + r)
        if b.stages:
            groups.append((nrow, b.per, b.stages))
        nrow += r
    A = _drop_negligible(sp.vstack([sp.csr_matrix(b.A) for b in rows], format="csc"))
    l0 = np.concatenate([b.l0 for b in rows])
    u0 = np.concatenate([b.u0 for b in rows])
    Gl = np.vstack([b.Gl for b in rows])
    Gu = np.vstack([b.Gu for b in rows])
    rows_l = np.flatnonzero(np.any(Gl != 0.0, axis=1))
    rows_u = np.flatnonzero(np.any(Gu != 0.0, axis=1))

    # --- warm-start shift maps ------------------------------------------------------------
    src = np.arange(vl.n)
    for start, per, stages in ((vl.ox, nx, N + 1), (vl.ou, nu, N), (vl.osn, 1, N)):
        for k in range(stages):
            kk = min(k + 1, stages - 1)
            src[start + k * per : start + (k + 1) * per] = np.arange(start + kk * per, start + (kk + 1) * per)
    srcy = np.arange(nrow)
    for start, per, stages in groups:
        for k in range(stages):
            kk = min(k + 1, stages - 1)
            srcy[start + k * per : start + (k + 1) * per] = np.arange(
                start + kk * per, start + (kk + 1) * per
            )
    cr = row_layout["command"]
    return TrackingQP(
        problem=pr,
        variables=vl,
        parameters=pl,
        P=P,
        A=A,
        q0=slack_lin,
        Gq=Gq,
        l0=l0,
        u0=u0,
        Gl=Gl,
        Gu=Gu,
        rows_l=rows_l,
        rows_u=rows_u,
        G_lu=np.vstack([Gl[rows_l], Gu[rows_u]]),
        row_layout=row_layout,
        groups=tuple(groups),
        shift_x=src,
        shift_y=srcy,
        variable_scale=vscale,
        slack_scale=(float(vscale[vl.osn]), float(vscale[vl.osr]), float(vscale[vl.oss])),
        cmd_rows=tuple(cr.start + np.arange(N) * nu + i for i in range(nu)),
        solution_maps=maps,
    )
