"""The compiled MPC step (issue 10): :func:`.step.mpc_step` with the DAQP backend, the
chance-constraint back-off and command memory (the default configuration) run by the Cython
kernel :mod:`ftmpc._kernels.mpc`, bit for bit the Python step's (the kernel's docstring says
what is compiled and what stays a NumPy/BLAS or DAQP call; ``tests/test_mpc_kernel.py``
pins it). ``FTMPC_KERNELS=python``, or a build without a C compiler: :data:`KERNEL` is None
and :func:`.step.mpc_step` runs its Python code."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aircraft._kernels import KernelLimitError
from ftmpc import _kernels
from ftmpc.control.mpc import step as _step
from ftmpc.control.mpc.backends.base import StepParameters
from ftmpc.control.mpc.backoff import stationary_factor, z_quantile
from ftmpc.control.mpc.bounds import SurfaceBounds
from ftmpc.control.mpc.qp import TrackingQP
from ftmpc.control.mpc.results import (
    FallbackSource,
    MPCInputError,
    MPCStatus,
    MPCStep,
    _SolvedPlanStates,
    _SolvedReference,
    _SolvedStep,
)

Array = NDArray[np.float64]

KERNEL = _kernels.load("mpc")
"""The compiled kernel module, or None (the Python step runs)."""


def kernel_for(qp: TrackingQP, backend: Any) -> Any:
    """The compiled step for ``backend`` (built once, kept on the backend: its arrays are
    the backend's and the QP's constants; copies rebuild it from them). With DAQP the whole
    solved step; with another backend (OSQP) the part up to ``p``, the same for both."""
    k = backend.__dict__.get("_mpc_kernel")
    if k is not None:
        return k
    assert KERNEL is not None
    pr, vl, pl = qp.problem, qp.variables, qp.parameters
    cfg = pr.config
    p = cfg.nz_violation_probability
    assert p is not None and pr.memory
    if not (vl.osr == vl.osn + pr.N and vl.oss == vl.osr + 1 and pl.n_backoff == pr.N):
        raise KernelLimitError("the compiled MPC step needs the slack layout s_nz (N), s_rate, s_nz_steady")
    ip = np.intp

    daqp = backend.name == "daqp"
    n_nz = len(qp.solution_maps.nz_rows)

    def csr(mv: Any, rows: int = 0) -> tuple[Array, ...]:
        if not daqp:  # (not used: an empty matrix of the right row count)
            return (np.zeros(rows + 1, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))
        c = mv.csr
        if c.nnz >= 2**31:
            raise KernelLimitError("the compiled MPC step takes 32-bit CSR indices")
        return (
            np.ascontiguousarray(c.indptr, dtype=np.int32),
            np.ascontiguousarray(c.indices, dtype=np.int32),
            np.ascontiguousarray(c.data, dtype=float),
        )

    zq = z_quantile(p)
    maps = qp.solution_maps
    f64 = np.ascontiguousarray
    b: Any = backend if daqp else None
    none = np.zeros(0)
    nones = np.zeros(0, dtype=ip)
    args = (
        (
            pr.N,
            pr.nx,
            pr.nu,
            pr.nd,
            vl.n - vl.ou,
            b._m if daqp else 0,
            b._cuts[0] if daqp else 0,
            vl.osn - vl.oth,
            vl.oth - vl.ou,
            vl.osn - vl.ou,
            daqp,
        ),
        f64(pr.dy, dtype=ip),
        f64(pr.pa, dtype=ip),
        (
            float(pr.trim.nz_g),
            zq,
            zq * stationary_factor(pr.N * pr.ts, cfg.nz_spread_correlation_s),
            float(pr.nz_dev_bounds[0]),
            float(pr.nz_dev_bounds[1]),
            float(cfg.steady_nz_margin_g),
            0.5 * pr.sig,
            *qp.slack_scale,
        ),
        f64(pr.trim.delta_deg, dtype=float),
        f64(pr.su, dtype=float),
        f64(np.broadcast_to(pr.rate_step, (pr.nu,)), dtype=float),
        bool(cfg.command_rate_limit),
        csr(b and b._G_all),
        f64(b._b_all, dtype=float) if daqp else none,
        f64(b._idx_l, dtype=ip) if daqp else nones,
        f64(b._idx_u, dtype=ip) if daqp else nones,
        csr(b and b._Phi_nz, n_nz),
        csr(b and b._Psi_nz, n_nz),
        f64(b._psi_nz, dtype=float) if daqp else np.zeros(n_nz),
        f64(maps._nz_flat, dtype=ip),
        f64(maps._sx_nz_all, dtype=float),
        maps.c_phys,
        maps.c_d,
        pr.N_theta[0],
        pr.N_d[0],
        (
            StepParameters,
            _step._Once,
            _SolvedStep,
            _SolvedPlanStates,
            _SolvedReference,
            MPCStatus.SOLVED,
            FallbackSource.NONE,
            time.perf_counter,
        ),
    )
    k = KERNEL.DaqpStep(args)
    assert k.daqp == daqp
    if k.npar != pl.n:
        raise ValueError(f"the compiled MPC step's p has {k.npar} entries, its layout {pl.n}")
    backend._mpc_kernel = k
    return k


def compiled_step(
    qp: TrackingQP,
    backend: Any,
    state: _step.StepState,
    bounds: SurfaceBounds,
    x_init: Any,
    nu_nz_abs_g: float,
    eps_nl: float,
    forecast_nz_g: float,
) -> MPCStep | None:
    """:func:`mpc_step` by the compiled kernel (:mod:`ftmpc._kernels.mpc`), the same bits;
    ``None`` when the kernel declines before changing anything (non-finite input, arrays of
    another dtype or layout, a problem beyond the kernel's limits): the Python step then
    runs."""
    t0 = time.perf_counter()
    k = backend.__dict__.get("_mpc_kernel")
    if k is None:
        try:
            k = kernel_for(qp, backend)
        except KernelLimitError:  # a problem beyond the kernel's limits: the Python step,
            backend._mpc_kernel = k = False  # which has none, from now on (reviews B6, C1)
    if k is False:
        return None
    out = k.step(x_init, nu_nz_abs_g, eps_nl, forecast_nz_g, state, bounds, backend, t0)
    if out is None or isinstance(out, MPCStep):
        return out
    if out == 2:  # not a contiguous float64 vector
        x = np.asarray(x_init, dtype=float)
        n = qp.problem.model.layout.n
        if x.shape != (n,):
            raise MPCInputError(f"x_init must have shape ({n},), got {x.shape}")
        x_init = np.ascontiguousarray(x)
        out = k.step(x_init, nu_nz_abs_g, eps_nl, forecast_nz_g, state, bounds, backend, t0)
        if out == 2:  # still not what the kernel reads (review B7): the Python step
            return None
    if out is False:  # the bounds changed: the Python refresh, then the step
        _step.sync_bounds(qp, state, bounds)
        out = k.step(x_init, nu_nz_abs_g, eps_nl, forecast_nz_g, state, bounds, backend, t0)
    if out is None or isinstance(out, MPCStep):
        return out
    if out[0] == 3:  # another backend (OSQP): its update and solve and the rest in Python
        _, p, pq, backoff, b_s, clamped, lo_abs, hi_abs, nu_dev, u_prev = out
        params = StepParameters.of(p, pq, state.l_base, state.u_base, state.bounds_version)
        backend.update(params)
        res = backend.solve()
        bounds_abs = (lo_abs, hi_abs)
        if not res.status.ok or res.tail is None or res.full is None:
            return _step.fallback(qp, state, res.status, res.iterations, t0, clamped, bounds_abs, backoff)
        return _step._solved_step(
            qp, state, bounds, params, res, t0, nu_nz_abs_g, nu_dev, u_prev, clamped, bounds_abs, backoff, b_s
        )
    # DAQP's first solve failed or was not finite: the Python code from there
    _, first, p, pq, _f, backoff, b_s, clamped, lo_abs, hi_abs, nu_dev, u_prev = out
    params = StepParameters.of(p, pq, state.l_base, state.u_base, state.bounds_version)
    backend._params = params
    res = backend._result(first)
    bounds_abs = (lo_abs, hi_abs)
    if not res.status.ok or res.tail is None or res.full is None:
        return _step.fallback(qp, state, res.status, res.iterations, t0, clamped, bounds_abs, backoff)
    return _step._solved_step(
        qp, state, bounds, params, res, t0, nu_nz_abs_g, nu_dev, u_prev, clamped, bounds_abs, backoff, b_s
    )
