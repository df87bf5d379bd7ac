"""Sparse backend: OSQP (ADMM) on the sparse QP of :mod:`ftmpc.control.mpc.qp`, through
OSQP's public Python API only. The only module besides :mod:`.daqp` that imports a solver.

Set up once (``OSQP.setup`` with every :class:`~ftmpc.control.mpc.config.OSQPSettings`
passed explicitly); per step ``OSQP.update(q=, l=, u=)`` (vectors only: reconfiguration
never rebuilds the solver), a primal and dual warm start from the last good solution
shifted by one stage (or unshifted, ``MPCConfig.osqp_warm_start``),
``OSQP.solve(raise_error=False)``.

Statuses come from OSQP's numeric ``status_val`` (:data:`OSQP_STATUS_MAP`), never from
strings. Anything but ``solved`` (also ``solved inaccurate``: OSQP's "solved" is not an
accuracy certificate, an inaccurate one less so) is a failed solve and the step applies its
fallback. **Except an interruption**: OSQP catches SIGINT during a solve and returns
``OSQP_SIGINT``; that is re-raised here as ``KeyboardInterrupt`` so that Ctrl-C stops the
run and is never recorded as a solver fallback.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import osqp
from numpy.typing import NDArray

from ftmpc.control.mpc.backends.base import SolveResult, StepParameters
from ftmpc.control.mpc.qp import TrackingQP
from ftmpc.control.mpc.results import MPCStatus

Array = NDArray[np.float64]

_OSQP_NAMES: Final[dict[str, MPCStatus]] = {
    "OSQP_SOLVED": MPCStatus.SOLVED,
    "OSQP_SOLVED_INACCURATE": MPCStatus.SOLVED_INACCURATE,
    "OSQP_PRIMAL_INFEASIBLE": MPCStatus.PRIMAL_INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": MPCStatus.PRIMAL_INFEASIBLE_INACCURATE,
    "OSQP_DUAL_INFEASIBLE": MPCStatus.DUAL_INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": MPCStatus.DUAL_INFEASIBLE_INACCURATE,
    "OSQP_MAX_ITER_REACHED": MPCStatus.MAX_ITER_REACHED,
    "OSQP_TIME_LIMIT_REACHED": MPCStatus.TIME_LIMIT_REACHED,
    "OSQP_NON_CVX": MPCStatus.NON_CONVEX,
    "OSQP_SIGINT": MPCStatus.INTERRUPTED,
    "OSQP_UNSOLVED": MPCStatus.UNSOLVED,
}
OSQP_STATUS_MAP: Final[dict[int, MPCStatus]] = {
    int(v): _OSQP_NAMES[k] for k, v in osqp.SolverStatus.__members__.items() if k in _OSQP_NAMES
}
"""OSQP ``status_val`` -> :class:`MPCStatus` (unknown values map to ``SOLVER_ERROR``)."""


def map_status(status_val: int) -> MPCStatus:
    """:class:`MPCStatus` of an OSQP ``status_val``; raises ``KeyboardInterrupt`` for
    ``OSQP_SIGINT`` (module docstring)."""
    status = OSQP_STATUS_MAP.get(int(status_val), MPCStatus.SOLVER_ERROR)
    if status is MPCStatus.INTERRUPTED:
        raise KeyboardInterrupt("OSQP solve interrupted (SIGINT)")
    return status


class OSQPBackend:
    """OSQP on the sparse QP (module docstring). Inspectable: :attr:`solver` (the
    ``osqp.OSQP`` object), :attr:`setup_count`."""

    name = "osqp"

    def __init__(self, qp: TrackingQP, p0: StepParameters) -> None:
        self.qp = qp
        self.settings = qp.problem.config.osqp
        self.solver = osqp.OSQP()
        self._q, self._l, self._u = qp.setup_vectors(p0.p, p0.pq)
        self.solver.setup(P=qp.P, q=self._q, A=qp.A, l=self._l, u=self._u, **self.settings.as_osqp_kwargs())
        self.setup_count = 1
        self._last_z: Array | None = None
        self._last_y: Array | None = None
        self._update_error = False
        self._shift = qp.problem.config.osqp_warm_start == "shifted"

    def update(self, params: StepParameters) -> None:
        """Vectors only: ``OSQP.update(q=, l=, u=)``."""
        self._q, self._l, self._u = self.qp.vectors(params.p, params.pq, params.l_base, params.u_base)
        try:
            self.solver.update(q=self._q, l=self._l, u=self._u)
            self._update_error = False
        except (osqp.OSQPException, ValueError, RuntimeError):
            self._update_error = True

    def solve(self) -> SolveResult:
        """Warm-started solve; see the module docstring for the statuses."""
        if self._update_error:
            return SolveResult(MPCStatus.SOLVER_ERROR, 0, None, None, None)
        z_last, y_last = self._last_z, self._last_y
        solver = self.solver
        try:
            if z_last is not None and y_last is not None:
                if self._shift:
                    solver.warm_start(x=z_last[self.qp.shift_x], y=y_last[self.qp.shift_y])
                else:
                    solver.warm_start(x=z_last, y=y_last)
            res = solver.solve(raise_error=False)
            status_val, iters, obj = int(res.info.status_val), int(res.info.iter), res.info.obj_val
            z = np.asarray(res.x, dtype=float)
            y = np.asarray(res.y, dtype=float)
        except (osqp.OSQPException, ValueError, RuntimeError):
            return SolveResult(MPCStatus.SOLVER_ERROR, 0, None, None, None)
        status = map_status(status_val)
        # (a sum is finite iff every term is, short of overflowing 1.8e308)
        if status is MPCStatus.SOLVED and not math.isfinite(float(z.sum()) + float(y.sum())):
            status = MPCStatus.SOLVER_ERROR
        if not status.ok:
            return SolveResult(status, iters, None, None, None)
        self._last_z, self._last_y = z, y  # this solve's own arrays (read-only from here)
        obj = float(obj)
        return SolveResult.of(status, iters, lambda: obj, z[self.qp.variables.ou :], lambda: z)

    def reset(self) -> None:
        self._last_z = None
        self._last_y = None

    def qp_vectors(self) -> tuple[Array, Array, Array]:
        return self._q.copy(), self._l.copy(), self._u.copy()

    def last_solution(self) -> Array | None:
        """The scaled primal ``z`` of the last good solve."""
        return None if self._last_z is None else self._last_z.copy()
