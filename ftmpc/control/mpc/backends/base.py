"""The interface every QP backend implements: set up once, update vectors, solve, status,
solution. Only the backend modules import a solver package."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from ftmpc.control.mpc.qp import TrackingQP
from ftmpc.control.mpc.results import MPCStatus

Array = NDArray[np.float64]

_T = TypeVar("_T")


def _frozen_new(cls: type[_T], names: tuple[str, ...], values: tuple[Any, ...]) -> _T:
    """An instance of the frozen dataclass ``cls`` with these field values, without its
    ``__init__`` (which sets each field through ``object.__setattr__``: ~0.4 µs a field, and
    two of these are built every MPC step). The instance is the same as ``cls(*values)``:
    same fields, still frozen (``tests/test_mpc_structure.py``)."""
    obj = object.__new__(cls)
    obj.__dict__.update(zip(names, values, strict=True))
    return obj


@dataclass(frozen=True, eq=False)
class StepParameters:
    """What changes per step (all built by :func:`ftmpc.control.mpc.step.mpc_step`).

    Attributes:
        p: the parameter vector (:class:`~ftmpc.control.mpc.blocks.ParameterLayout`).
        pq: ``[w; ν]`` (the part of ``p`` the cost vector depends on; ``[w; ν; u_prev]``
            with command memory).
        l_base, u_base: ``l0``/``u0`` with the command rows set to the command bounds.
        bounds_version: :attr:`SurfaceBounds.version` they were built from.
    """

    p: Array
    pq: Array
    l_base: Array
    u_base: Array
    bounds_version: int

    @classmethod
    def of(cls, p: Array, pq: Array, l_base: Array, u_base: Array, bounds_version: int) -> StepParameters:
        """``StepParameters(p, pq, l_base, u_base, bounds_version)``, built faster
        (:func:`_frozen_new`)."""
        return _frozen_new(cls, _STEP_PARAMETER_FIELDS, (p, pq, l_base, u_base, bounds_version))


@dataclass(frozen=True, eq=False)
class SolveResult:
    """What a backend's :meth:`Backend.solve` returns.

    Attributes:
        status: mapped status; only :attr:`MPCStatus.SOLVED` counts as a solution.
        iterations: solver iterations.
        objective_of: returns ``½ zᵀPz + qᵀz`` of the sparse QP at the solution, computed
            when called (most steps' objectives are never read); ``None`` if not solved.
        tail: ``z[ou:]`` (inputs, θ, slacks, t), scaled; ``None`` if not solved.
        full: returns the whole scaled ``z`` (computed when called: the condensed backend
            reconstructs the states then); ``None`` if not solved.
        nz_states: returns ``z[qp.solution_maps.nz_rows]``, the scaled states the plan's nz
            depends on, bit for bit ``full()``'s (the condensed backend reconstructs only
            those rows); ``None``: take them from ``full()``.
    """

    status: MPCStatus
    iterations: int
    objective_of: Callable[[], float] | None
    tail: Array | None
    full: Callable[[], Array] | None
    nz_states: Callable[[], Array] | None = None

    @classmethod
    def of(
        cls,
        status: MPCStatus,
        iterations: int,
        objective_of: Callable[[], float] | None,
        tail: Array | None,
        full: Callable[[], Array] | None,
        nz_states: Callable[[], Array] | None = None,
    ) -> SolveResult:
        """``SolveResult(...)``, built faster (:func:`_frozen_new`)."""
        values = (status, iterations, objective_of, tail, full, nz_states)
        return _frozen_new(cls, _SOLVE_RESULT_FIELDS, values)

    @property
    def objective(self) -> float:
        """The objective (NaN if not solved)."""
        return math.nan if self.objective_of is None else self.objective_of()


_STEP_PARAMETER_FIELDS = tuple(f.name for f in fields(StepParameters))
_SOLVE_RESULT_FIELDS = tuple(f.name for f in fields(SolveResult))


class Backend(Protocol):
    """A QP backend for :class:`~ftmpc.control.mpc.qp.TrackingQP` (set up in ``__init__``).

    Attributes:
        name: ``"osqp"`` or ``"daqp"``.
        setup_count: how many times the solver was set up (1: never rebuilt).
    """

    name: str
    setup_count: int
    qp: TrackingQP

    def update(self, params: StepParameters) -> None:
        """Load the step's vectors (never the matrices)."""

    def solve(self) -> SolveResult:
        """Solve with the vectors of the last :meth:`update`. Raises ``KeyboardInterrupt``
        when the solve was interrupted by SIGINT; never raises on solver trouble."""

    def reset(self) -> None:
        """Forget the warm/hot start (a new run)."""

    def qp_vectors(self) -> tuple[Array, Array, Array]:
        """``(q, l, u)`` of the sparse QP of the last :meth:`update` (copies)."""
