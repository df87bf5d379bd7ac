"""Exact condensed backend: the QP of :mod:`ftmpc.control.mpc.qp` with the states
eliminated, solved by DAQP (dual active set, hot-started). With :mod:`.osqp`, the only
module that imports a solver.

Condensing (done once, at set-up; no per-step dense rebuild). The rows (7h) and (7b) of
the sparse QP are ``A_x z_x + A_v v = b(p)`` with ``z_x = [x_0..x_N]`` and
``v = [u_0..u_{N-1}, θ, s, t]``; ``A_x`` is block lower-triangular with identity blocks, so
``z_x = Φ v + Ψ p + ψ`` exactly: the affine prediction map of the model (``x_k`` from
``x_init``, ``w`` and the inputs, eq. (6)). With ``z = T v + S p + s_0``:

* Hessian ``H = Tᵀ P T`` (dense, ~107 x 107 at N = 20), constant; entries of its diagonal
  below :attr:`DAQPSettings.regularization` are raised to it (the exact-offset variable
  ``t`` has only a linear cost; DAQP needs ``H`` positive definite);
* cost ``f(p) = f_0 + F p``; the constant ``½ (Sp+s_0)ᵀP(Sp+s_0) + q(p)ᵀ(Sp+s_0)`` is
  added back to DAQP's objective, which is then the sparse QP's;
* the command rows (7d) and the slack rows (7f) are DAQP *simple bounds* on ``v``; every
  other row (positions, rates, nz, (7e), offset) becomes a dense row ``A_I T v`` with bounds
  ``l_I(p) - A_I (S p + s_0)`` (affine in ``p``, precomputed maps).

The nz, rate and steady-nz constraints stay soft through their slack variables (the same
variables and penalties as the sparse QP, so both backends solve the same problem). Per
step: two dense products, ``Model.update(f=, bupper=, blower=)`` (the working set of the
previous solve is kept: a hot start), ``Model.solve()``.

Reproducible bit for bit. Every product of the condensing and of the step is a
:mod:`scipy.sparse` product or numpy's own summation, never BLAS/LAPACK: OpenBLAS splits
large products (``gemv``/``gemm`` above ~10⁴ entries, ``getrf``) over its threads, and the
summation order, hence the last bits (~1e-13), changed with the thread count (one thread
in campaign workers, :data:`ftmpc.campaign.pool.THREAD_VARIABLES`, the core count in a
user's process), so a case did not rerun alone bit for bit. DAQP itself is plain C
(no BLAS). Nothing global is set: the backend is reproducible whatever the process's BLAS
settings.

Statuses (DAQP's exit flags, :data:`DAQP_STATUS_MAP`): 1 -> solved; anything else is a
failed solve. With :attr:`DAQPSettings.cold_retry` a failed hot-started solve is repeated
once from an empty working set; if that fails too the step applies the same fallback as with
OSQP (recorded as ``solver_fallback``). Rows whose bounds coincide (a pinned ``g_θ`` or
command) are passed as DAQP equality constraints (the ``sense`` flags change only when that
set changes, which also restarts the working set).
"""

from __future__ import annotations

import math
from typing import Any, Final

import daqp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc.backends.base import SolveResult, StepParameters

try:  # the CSR kernel behind ``csr_array @ vector`` (see _Matvec)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy without it: the public product
    _csr_matvec = None
from ftmpc.control.mpc.qp import TrackingQP
from ftmpc.control.mpc.results import MPCStatus

Array = NDArray[np.float64]

DAQP_INF: Final[float] = 1e30
"""Bounds beyond this are "no bound" for DAQP."""

DAQP_STATUS_MAP: Final[dict[int, MPCStatus]] = {
    1: MPCStatus.SOLVED,
    2: MPCStatus.SOLVED_INACCURATE,  # soft optimum (no soft constraints are passed)
    -1: MPCStatus.PRIMAL_INFEASIBLE,
    -2: MPCStatus.UNSOLVED,  # cycling
    -3: MPCStatus.DUAL_INFEASIBLE,  # unbounded
    -4: MPCStatus.MAX_ITER_REACHED,
    -5: MPCStatus.NON_CONVEX,
    -6: MPCStatus.UNSOLVED,  # overdetermined initial working set
    -7: MPCStatus.TIME_LIMIT_REACHED,
}
"""DAQP exit flag -> :class:`MPCStatus` (unknown flags map to ``SOLVER_ERROR``)."""

_EQUALITY: Final[int] = 5  # DAQP sense flag: equality constraint (immutable + active)


def _csr(M: Array) -> sp.csr_array:
    """``M`` as a CSR matrix: its products (:mod:`scipy.sparse`, sequential C loops in a
    fixed order) give the same bits whatever the BLAS thread count (module docstring)."""
    return sp.csr_array(M)


class _Matvec:
    """``y = M x`` for a constant ``M`` by scipy's CSR kernel, called directly: the same
    kernel (same bits) as ``csr_array(M) @ x`` without its per-call dispatch, which cost
    ~3x the product itself at these sizes (three products a step). Falls back to
    ``csr_array @`` if a scipy release drops the kernel (``scipy.sparse._sparsetools``)."""

    __slots__ = ("_args", "_m", "_n", "csr")

    def __init__(self, M: Array) -> None:
        self.csr = _csr(M)
        self.csr.sort_indices()
        self._m, self._n = self.csr.shape
        self._args = (self.csr.indptr, self.csr.indices, np.ascontiguousarray(self.csr.data, dtype=float))

    def __matmul__(self, x: Array) -> Array:
        if _csr_matvec is None:
            return np.asarray(self.csr @ x)
        y = np.zeros(self._m)
        _csr_matvec(self._m, self._n, *self._args, np.ascontiguousarray(x, dtype=float), y)
        return y


def _fixed_dot(a: Array, b: Array) -> float:
    """``aᵀb`` by numpy's own (pairwise, fixed-order) summation, not BLAS."""
    return float(np.multiply(a, b).sum())


def _block_forward_substitution(L: sp.csr_array | sp.csr_matrix, R: Array, nx: int) -> Array:
    """``X = L⁻¹ R`` for the state rows of (7h), (7b): ``L`` is block lower-triangular with
    ``nx x nx`` identity blocks on its diagonal (``x_0 = ...``, ``x_{k+1} - A x_k - ... = ...``),
    so row ``i`` of ``X`` is ``R_i - Σ_j L_ij X_j`` over the earlier blocks' columns ``j``
    (eq. (6) unrolled), row by row, each sum numpy's in a fixed order (no LAPACK: its
    blocked, threaded kernels are not reproducible bit for bit; the same bits as the sparse
    block products this replaced, at a tenth of their set-up time).

    Raises:
        ValueError: ``L`` does not have that structure.
    """
    L = sp.csr_array(L)
    L.sum_duplicates()
    n = L.shape[0]
    if n % nx or L.shape[1] != n:
        raise ValueError(f"state rows: {L.shape} is not a square block matrix of {nx} x {nx} blocks")
    c = L.tocoo()
    keep = c.data != 0.0
    r, k, v = c.row[keep], c.col[keep], c.data[keep]
    br, bk = r // nx, k // nx
    diag = br == bk
    if (bk > br).any() or not (
        diag.sum() == n and np.array_equal(r[diag], k[diag]) and np.all(v[diag] == 1.0)
    ):
        raise ValueError(f"state rows: L is not block lower-triangular with {nx} x {nx} identity blocks")
    low = sp.csr_array((v[~diag], (r[~diag], k[~diag])), shape=L.shape)
    low.sort_indices()
    ip, ix, dv = low.indptr, low.indices, low.data
    X = np.array(R, dtype=float)
    for i in range(n):
        s, e = ip[i], ip[i + 1]
        if s < e:
            X[i] = R[i] - (dv[s:e, None] * X[ix[s:e]]).sum(axis=0)
    return X


class DAQPBackend:
    """DAQP on the condensed QP (module docstring). Inspectable: :attr:`H`, :attr:`C`
    (dense constraint rows), :attr:`n_simple` (simple bounds), :attr:`setup_count`."""

    name = "daqp"

    def __init__(self, qp: TrackingQP, p0: StepParameters) -> None:
        self.qp = qp
        self.settings = st = qp.problem.config.daqp
        vl, pl = qp.variables, qp.parameters
        ou, n = vl.ou, vl.n
        nv = n - ou
        Pu = qp.P.tocsc()
        Pf = (Pu + sp.triu(Pu, 1).T).tocsr()  # the full symmetric P (sparse)
        A = qp.A.tocsr()
        rl = qp.row_layout
        eq_rows = np.r_[rl["initial"], rl["dynamics"]]
        Gq_p = np.zeros((n, pl.n))
        nd = pl.w.stop - pl.w.start
        Gq_p[:, pl.w] = qp.Gq[:, :nd]
        Gq_p[:, pl.nu] = qp.Gq[:, nd]
        Gq_p[:, pl.u_prev] = qp.Gq[:, nd + 1 :]  # command memory (empty without)
        Gq_s = _csr(Gq_p)
        # z_x = Φ v + Ψ p + ψ from the equality rows (7h), (7b)
        Aeq = A[eq_rows]
        A_x, A_v = Aeq[:, :ou], Aeq[:, ou:]
        rhs = np.hstack([-A_v.toarray(), qp.Gl[eq_rows], qp.l0[eq_rows][:, None]])
        sol = _block_forward_substitution(A_x, rhs, vl.nx)
        Phi, Psi, psi = sol[:, :nv], sol[:, nv : nv + pl.n], sol[:, -1]
        T = np.vstack([Phi, np.eye(nv)])
        S = np.vstack([Psi, np.zeros((nv, pl.n))])
        s0 = np.concatenate([psi, np.zeros(nv)])
        Tt, St = _csr(T.T), _csr(S.T)
        self._Phi_s, self._Psi_s, self._psi = _Matvec(Phi), _Matvec(Psi), psi
        # the state rows the plan's nz depends on (SolveResult.nz_states): the same rows
        # of the same CSR kernels, so the same bits as _full's
        nz_rows = qp.solution_maps.nz_rows - vl.ox
        self._Phi_nz, self._Psi_nz = _Matvec(Phi[nz_rows]), _Matvec(Psi[nz_rows])
        self._psi_nz = psi[nz_rows]
        H = Tt @ (Pf @ T)
        H = 0.5 * (H + H.T)
        d = np.diag(H).copy()
        small = d < st.regularization
        H[np.flatnonzero(small), np.flatnonzero(small)] = st.regularization
        self.H = np.ascontiguousarray(H)
        self._H_s = _Matvec(self.H)
        PfS = Pf @ S + Gq_p
        Pfs0 = Pf @ s0
        self._f0 = Tt @ (Pfs0 + qp.q0)
        self._F = Tt @ PfS
        # objective constant: ½ wᵀ Pf w + q(p)ᵀ w with w = S p + s0
        self._Cpp_s = _Matvec(0.5 * (St @ (Pf @ S)) + Gq_s.T @ S)
        self._cp = St @ Pfs0 + St @ qp.q0 + Gq_s.T @ s0
        self._c0 = float(0.5 * _fixed_dot(s0, Pfs0) + _fixed_dot(qp.q0, s0))
        # simple bounds on v: command rows (7d) -> u, slack rows (7f) -> s, t; θ free
        cmd, slk = rl["command"], rl["slack"]
        self._cmd_rows = np.arange(cmd.start, cmd.stop)
        assert cmd.stop - cmd.start == vl.oth - ou
        self._slack_l = qp.l0[slk]
        self._slack_u = qp.u0[slk]
        self.n_simple = nv
        # dense rows: everything else
        skip = np.zeros(qp.n_constraints, dtype=bool)
        for name in ("initial", "dynamics", "command", "slack"):
            skip[rl[name]] = True
        ineq = np.flatnonzero(~skip)
        AI = A[ineq]
        self.C = np.ascontiguousarray(AI @ T)
        Cp = AI @ S
        c0 = AI @ s0
        lo0, hi0 = qp.l0[ineq], qp.u0[ineq]
        self._fin_l = np.flatnonzero(np.isfinite(lo0))
        self._fin_u = np.flatnonzero(np.isfinite(hi0))
        self._bl0 = (lo0 - c0)[self._fin_l]
        self._bu0 = (hi0 - c0)[self._fin_u]
        self._Gbl = np.ascontiguousarray((qp.Gl[ineq] - Cp)[self._fin_l])
        self._Gbu = np.ascontiguousarray((qp.Gu[ineq] - Cp)[self._fin_u])
        # one dense product per step: [f; finite lower bounds; finite upper bounds]
        self._G_all = _Matvec(np.vstack([self._F, self._Gbl, self._Gbu]))
        self._b_all = np.concatenate([self._f0, self._bl0, self._bu0])
        n_l = len(self._fin_l)
        self._cuts = (nv, nv + n_l)
        self._idx_l = nv + self._fin_l
        self._idx_u = nv + self._fin_u
        m = nv + len(ineq)
        self._bl = np.full(m, -DAQP_INF)
        self._bu = np.full(m, DAQP_INF)
        self._bl[vl.osn - ou : nv] = np.maximum(self._slack_l, -DAQP_INF)
        self._bu[vl.osn - ou : nv] = np.minimum(self._slack_u, DAQP_INF)
        self._m = m
        self._sense = np.zeros(m, dtype=np.int32)
        self._params: StepParameters | None = None
        self._bounds_version = -1
        self._p = p0.p
        self._fill(p0)
        self.model = daqp.Model()
        self.model.settings = {
            "primal_tol": st.primal_tol,
            "dual_tol": st.dual_tol,
            "iter_limit": st.iter_limit,
            "zero_tol": st.zero_tol,
            "refactor_tol": st.refactor_tol,
        }
        self._eq = self._bl == self._bu
        self._eq_key = self._eq.tobytes()
        self._sense = np.where(self._eq, _EQUALITY, 0).astype(np.int32)
        flag, _ = self.model.setup(self.H, self._f, self.C, self._bu, self._bl, self._sense)
        if flag < 0:
            from ftmpc.errors import SolverError

            raise SolverError(f"DAQP set-up failed (exit flag {flag})")
        self.setup_count = 1
        self._cold = False

    # --- vectors ----------------------------------------------------------------------------
    def _fill(self, params: StepParameters) -> None:
        p = params.p
        r = self._b_all + self._G_all @ p
        c1, c2 = self._cuts
        self._f = r[:c1]
        bl, bu = self._bl, self._bu
        if params.bounds_version != self._bounds_version:  # command bounds -> simple bounds
            nu_rows = len(self._cmd_rows)
            bl[:nu_rows] = params.l_base[self._cmd_rows]
            bu[:nu_rows] = params.u_base[self._cmd_rows]
            self._bounds_version = params.bounds_version
        bl[self._idx_l] = r[c1:c2]
        bu[self._idx_u] = r[c2:]
        self._params = params
        self._p = p

    def update(self, params: StepParameters) -> None:
        """Vectors only: ``Model.update(f=, bupper=, blower=)`` (``sense`` only when the set
        of coinciding bounds changes)."""
        self._fill(params)
        eq = self._bl == self._bu
        key = eq.tobytes()  # (a bytes comparison: a tenth of the cost of (eq != _eq).any())
        if key != self._eq_key:
            self._eq, self._eq_key = eq, key
            self._sense = np.where(eq, _EQUALITY, 0).astype(np.int32)
            self.model.update(f=self._f, bupper=self._bu, blower=self._bl, sense=self._sense)
        else:
            self.model.update(f=self._f, bupper=self._bu, blower=self._bl)

    def solve(self) -> SolveResult:
        """Hot-started solve (cold retry on failure, module docstring)."""
        return self._result(self.model.solve())

    def _result(self, first: tuple[Any, ...]) -> SolveResult:
        """The :class:`SolveResult` of the hot-started solve whose ``Model.solve()`` output is
        ``first`` (the compiled step, :mod:`ftmpc._kernels.mpc`, calls ``Model.solve`` itself
        and hands a failed or non-finite one over here)."""
        x, _fval, flag, info = first
        iters = int(info["iterations"])
        status = DAQP_STATUS_MAP.get(int(flag), MPCStatus.SOLVER_ERROR)
        if not status.ok and self.settings.cold_retry:
            self.reset()
            x, _fval, flag, info = self.model.solve()
            iters += int(info["iterations"])
            status = DAQP_STATUS_MAP.get(int(flag), MPCStatus.SOLVER_ERROR)
        v = np.asarray(x, dtype=float)
        if status.ok and not math.isfinite(float(v.sum())):
            status = MPCStatus.SOLVER_ERROR
        if not status.ok:
            self.reset()  # do not hot-start from a failed working set
            return SolveResult(status, iters, None, None, None)
        p, f = self._p, self._f  # this step's (the next update replaces, never mutates, them)
        return SolveResult.of(
            status,
            iters,
            lambda: self._objective(v, f, p),
            v,
            lambda: self._full(v, p),
            lambda: self._Phi_nz @ v + self._Psi_nz @ p + self._psi_nz,
        )

    def _objective(self, v: Array, f: Array, p: Array) -> float:
        """The sparse QP's objective at the condensed solution ``v`` of the step whose cost
        vector was ``f`` and parameters ``p`` (computed when asked: most steps' never are)."""
        # primal objective at the returned v (DAQP's fval differed from it by up to ~1e-6 once
        # the command-rate rows were active: its tolerance, not the QP's value)
        fv = 0.5 * _fixed_dot(v, self._H_s @ v) + _fixed_dot(f, v)
        return fv + _fixed_dot(p, self._Cpp_s @ p) + _fixed_dot(self._cp, p) + self._c0

    def _full(self, v: Array, p: Array) -> Array:
        return np.concatenate([self._Phi_s @ v + self._Psi_s @ p + self._psi, v])

    def reset(self) -> None:
        """Empty working set for the next solve (equalities kept)."""
        self.model.update(
            f=self._f,
            bupper=self._bu,
            blower=self._bl,
            sense=np.where(self._eq, _EQUALITY, 0).astype(np.int32),
        )

    def qp_vectors(self) -> tuple[Array, Array, Array]:
        prm = self._params
        assert prm is not None
        return self.qp.vectors(prm.p, prm.pq, prm.l_base, prm.u_base)
