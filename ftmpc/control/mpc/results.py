"""What one MPC step returns: status, plan, artificial reference, and the exported QP.

Solver-neutral: statuses are this package's :class:`MPCStatus` (each backend maps its own
codes to it), plans and references are in physical units. The plan and reference arrays of
a solved step are computed from the solution when first read (:class:`_Deferred`): most
steps' plans are never read.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from enum import Enum
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.errors import FtmpcError


class MPCInputError(FtmpcError, ValueError):
    """Bad argument to the MPC (shape, unknown surface, inverted bounds)."""


class MPCStatus(Enum):
    """Outcome of one solve (each backend maps its numeric status codes to it, never strings)."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    PRIMAL_INFEASIBLE_INACCURATE = "primal_infeasible_inaccurate"
    DUAL_INFEASIBLE = "dual_infeasible"
    DUAL_INFEASIBLE_INACCURATE = "dual_infeasible_inaccurate"
    MAX_ITER_REACHED = "max_iter_reached"
    TIME_LIMIT_REACHED = "time_limit_reached"
    NON_CONVEX = "non_convex"
    INTERRUPTED = "interrupted"
    UNSOLVED = "unsolved"
    SOLVER_ERROR = "solver_error"
    """The solver raised, or returned a non-finite solution."""
    INVALID_INPUT = "invalid_input"
    """Non-finite x_init, reference or eps_nl: not solved, fallback applied."""

    @property
    def ok(self) -> bool:
        """True only for :attr:`SOLVED`."""
        return self is MPCStatus.SOLVED


class FallbackSource(Enum):
    """Where the applied command came from."""

    NONE = "none"
    """The solve succeeded; ``u0`` is its first move."""
    PREVIOUS_PLAN = "previous_plan"
    """The last good plan, shifted by the steps since it was computed."""
    HOLD_LAST = "hold_last"
    """No usable plan: the last applied command is held."""


@dataclass(frozen=True, eq=False)
class MPCPlan:
    """The predicted trajectory of one solve (deviations unless stated).

    Attributes:
        states: ``x_0..x_N`` of the dynamic states (N+1, n_x), in the order of
            :attr:`TrackingMPC.dynamic_state_names` (q [rad/s], alpha [rad], then per
            surface pos/vel/acc [deg, deg/s, deg/s^2] by default).
        inputs_deg: ``u_0..u_{N-1}`` absolute [deg] (N, 4).
        nz_g: predicted nz ``nz_0..nz_N`` absolute [g] (N+1,).
        effective_position_deg: ``pos_k + d_δ`` absolute [deg] (N+1, 4).
    """

    states: NDArray[np.float64]
    inputs_deg: NDArray[np.float64]
    nz_g: NDArray[np.float64]
    effective_position_deg: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ArtificialReference:
    """The artificial steady state of one solve.

    Attributes:
        theta: θ (n_θ,), scaled coordinates.
        x_s: steady dynamic state (n_x,), deviations (order as :class:`MPCPlan`).
        u_s_deg: steady commands, absolute [deg] (4,).
        nz_s_g: steady nz, absolute [g].
        delta_eff_s_deg: steady effective positions ``u_s + d_δ``, absolute [deg] (4,).
    """

    theta: NDArray[np.float64]
    x_s: NDArray[np.float64]
    u_s_deg: NDArray[np.float64]
    nz_s_g: float
    delta_eff_s_deg: NDArray[np.float64]


class _Deferred:
    """Mixin for the result dataclasses that :meth:`TrackingMPC.solve` builds once per step:
    the fields named in ``_deferred`` are computed from the QP solution when first read
    (most steps' plans are never read), then stored like ordinary fields. Copies and
    pickles are plain instances of the base class."""

    _deferred: ClassVar[tuple[str, ...]] = ()

    def __getattr__(self, name: str) -> Any:  # only for attributes not set yet
        compute = self.__dict__.get("_compute")
        if compute is None or name not in self._deferred:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        del self.__dict__["_compute"]
        self.__dict__.update(zip(self._deferred, compute(), strict=True))
        return self.__dict__[name]

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        base = type(self).__mro__[2]  # the dataclass after _Deferred
        return base, tuple(getattr(self, f.name) for f in fields(base))

    @classmethod
    def _deferred_from(cls, compute: Callable[[], tuple[Any, ...]], **now: Any) -> Any:
        obj = object.__new__(cls)
        obj.__dict__.update(now, _compute=compute)
        return obj


@dataclass(frozen=True, eq=False)
class _SolutionMaps:
    """What turns a scaled solution ``z`` and ``w`` into the plan's and the reference's
    arrays (held apart from :class:`TrackingMPC` so that a plan does not keep it alive)."""

    N: int
    nx: int
    nu: int
    offsets: tuple[int, int, int, int]  # x, u, theta, end of theta in z
    sx: NDArray[np.float64]
    su: NDArray[np.float64]
    trim_delta_deg: NDArray[np.float64]
    trim_nz_g: float
    c_phys: NDArray[np.float64]
    c_d: NDArray[np.float64]
    ipos: NDArray[np.intp]
    idd: NDArray[np.intp]
    ML: NDArray[np.float64]  # [M_x L_x; M_u L_u]
    s_xu: NDArray[np.float64]  # [s_x; s_u]
    nz_cols: NDArray[np.intp] = field(init=False)  # the states nz depends on (c_phys != 0)
    nz_rows: NDArray[np.intp] = field(init=False)  # their entries of z, stage by stage
    _sx_nz: NDArray[np.float64] = field(init=False, repr=False)  # sx[nz_cols]
    _nz_flat: NDArray[np.intp] = field(init=False, repr=False)  # nz_rows in (N+1, nx) flat
    _sx_nz_all: NDArray[np.float64] = field(init=False, repr=False)  # sx[nz_cols], N+1 times
    _xs_size: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cols = np.flatnonzero(self.c_phys)
        rows = self.offsets[0] + (np.arange(self.N + 1)[:, None] * self.nx + cols[None, :]).ravel()
        object.__setattr__(self, "nz_cols", cols)
        object.__setattr__(self, "nz_rows", rows)
        object.__setattr__(self, "_sx_nz", self.sx[cols])
        object.__setattr__(self, "_nz_flat", rows - self.offsets[0])  # entries of xs.ravel()
        object.__setattr__(self, "_sx_nz_all", np.tile(self.sx[cols], self.N + 1))
        object.__setattr__(self, "_xs_size", (self.N + 1) * self.nx)

    def plan_arrays(self, z: NDArray[np.float64], d: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        N, nx, nu = self.N, self.nx, self.nu
        ox, ou, oth, _ = self.offsets
        xs = z[ox:ou].reshape(N + 1, nx) * self.sx
        us = z[ou:oth].reshape(N, nu) * self.su
        trim_d = self.trim_delta_deg
        nz = xs @ self.c_phys + float(self.c_d @ d) + self.trim_nz_g
        eff = xs[:, self.ipos] + d[self.idd] + trim_d
        return xs, us + trim_d, nz, eff

    def plan_nz(self, z_nz: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
        """The plan's nz [g, absolute] (eq. (6)'s output map ``c̃ x_k + c_d w`` per stage) from
        ``z_nz = z[nz_rows]``, the scaled states nz depends on, bit for bit
        :meth:`plan_arrays`' ``nz``.

        Why the same bits: the states are scaled element by element as there, into an
        ``(N + 1, nx)`` array of the same layout whose other columns are 0; the product with
        ``c_phys`` is then the same BLAS call on the same shapes, and the columns left out
        have ``c_phys = 0``: their terms are zero either way, and adding a zero term changes
        no partial sum (the states are finite: a solved step's). The other states (~60 % at
        N = 20) need not be reconstructed (:class:`~.backends.base.SolveResult`'s
        ``nz_states``)."""
        # the same products placed in the same entries as ``xs[:, cols] = z_nz.reshape(N + 1,
        # len(cols)) * sx[cols]``, by a flat scatter (a third of the 2-D fancy assignment's cost)
        xs = np.zeros(self._xs_size)
        xs[self._nz_flat] = z_nz * self._sx_nz_all
        return xs.reshape(self.N + 1, self.nx) @ self.c_phys + float(self.c_d @ d) + self.trim_nz_g

    def reference_arrays(
        self, z: NDArray[np.float64], d: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], ...]:
        nx = self.nx
        th = z[self.offsets[2] : self.offsets[3]].copy()
        # [x_s; u_s] = ([M_x L_x; M_u L_u] [θ; w]) * [s_x; s_u] in one product
        xu = (self.ML @ np.concatenate((th, d))) * self.s_xu
        x_s = xu[:nx]
        trim_d = self.trim_delta_deg
        return th, x_s, xu[nx:] + trim_d, x_s[self.ipos] + d[self.idd] + trim_d


class _SolvedPlan(_Deferred, MPCPlan):
    _deferred = ("states", "inputs_deg", "nz_g", "effective_position_deg")


class _SolvedPlanStates(_Deferred, MPCPlan):
    """A solved plan whose ``nz_g`` was computed up front (:meth:`_SolutionMaps.plan_nz`,
    the back-off's spread reads it every step); the other arrays are deferred."""

    _deferred = ("states", "inputs_deg", "effective_position_deg")


class _SolvedReference(_Deferred, ArtificialReference):
    _deferred = ("theta", "x_s", "u_s_deg", "delta_eff_s_deg")


@dataclass(frozen=True, eq=False)
class MPCStep:
    """What one :meth:`TrackingMPC.solve` decided.

    Attributes:
        u0_deg: command to apply now, absolute [deg] (4,).
        status: :class:`MPCStatus` of the solve.
        iterations: solver iterations (OSQP: ADMM iterations; DAQP: active-set changes).
        solve_time_s: wall time of the whole call (vector update, solve, bookkeeping) [s].
        plan: the predicted trajectory (on a fallback: the previous good plan shifted, or
            NaN when there is none).
        reference: the artificial steady state (on a fallback: NaN).
        nz_slack_max_g: largest nz violation the plan allows, (7d) [g].
        steady_nz_slack_g: violation of the steady nz bound (7e) [g].
        rate_slack_dps: violation of the rate limits the plan allows [deg/s].
        fallback_used: the solve did not succeed and :attr:`fallback_source` was applied.
        fallback_source: :class:`FallbackSource`.
        tightening_clamped: the tightened steady nz interval was empty and was clamped.
        steady_nz_bounds_g: the steady nz interval used, absolute [g].
        nu_used_g: the reference in the offset cost, ν saturated to that interval [g].
        objective: QP objective value (NaN on a fallback).
        nz_backoff_g: the chance-constraint back-off ``b_1..b_N`` used [g] (empty when
            off, :mod:`ftmpc.control.mpc.backoff`).
        steady_nz_backoff_g: the back-off of the steady interval (7e), ``z_{1-p} σ_∞`` [g].
    """

    u0_deg: NDArray[np.float64]
    status: MPCStatus
    iterations: int
    solve_time_s: float
    plan: MPCPlan
    reference: ArtificialReference
    nz_slack_max_g: float
    steady_nz_slack_g: float
    rate_slack_dps: float
    fallback_used: bool
    fallback_source: FallbackSource
    tightening_clamped: bool
    steady_nz_bounds_g: tuple[float, float]
    nu_used_g: float
    objective: float
    nz_backoff_g: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    steady_nz_backoff_g: float = 0.0

    @property
    def slack_max_g(self) -> float:
        """Largest nz slack, trajectory or steady [g]."""
        return max(self.nz_slack_max_g, self.steady_nz_slack_g)


class _SolvedStep(_Deferred, MPCStep):
    """A solved step: :attr:`MPCStep.objective` computed when first read (the backend's
    ``objective_of``), the other fields set at once (no per-field frozen ``__setattr__``)."""

    _deferred = ("objective",)


@dataclass(frozen=True, eq=False)
class ExportedQP:
    """The QP ``min ½ zᵀPz + qᵀz  s.t.  l <= A z <= u`` of the last solve (scaled variables).

    Attributes:
        P: upper triangle, ``scipy.sparse`` CSC (n_z x n_z).
        q, l, u: vectors (±inf where unbounded).
        A: constraint matrix, CSC (m x n_z).
        layout: variable block name -> slice of ``z`` (``x``, ``u``, ``theta``, ``s_nz``,
            ``s_rate``, ``s_nz_steady``).
        row_layout: constraint block name -> slice of the rows.
        variable_scale: physical value = ``variable_scale * z`` (n_z,).
    """

    P: sp.csc_matrix
    q: NDArray[np.float64]
    A: sp.csc_matrix
    l: NDArray[np.float64]  # noqa: E741 - OSQP's (and the brief's) name for the lower bound
    u: NDArray[np.float64]
    layout: dict[str, slice]
    row_layout: dict[str, slice]
    variable_scale: NDArray[np.float64]

    def save(self, path: str | Path) -> Path:
        """Write to ``path`` (``.npz``, no pickles)."""
        path = Path(path)
        meta = {
            "format": "ftmpc-qp-1",
            "layout": {k: [s.start, s.stop] for k, s in self.layout.items()},
            "row_layout": {k: [s.start, s.stop] for k, s in self.row_layout.items()},
        }
        np.savez(
            path,
            P_data=self.P.data,
            P_indices=self.P.indices,
            P_indptr=self.P.indptr,
            P_shape=np.array(self.P.shape),
            A_data=self.A.data,
            A_indices=self.A.indices,
            A_indptr=self.A.indptr,
            A_shape=np.array(self.A.shape),
            q=self.q,
            l=self.l,
            u=self.u,
            variable_scale=self.variable_scale,
            meta=json.dumps(meta),
        )
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> ExportedQP:
        """Read a file written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != "ftmpc-qp-1":
                raise FtmpcError(f"{path}: not an ftmpc QP file")
            P = sp.csc_matrix((f["P_data"], f["P_indices"], f["P_indptr"]), shape=tuple(f["P_shape"]))
            A = sp.csc_matrix((f["A_data"], f["A_indices"], f["A_indptr"]), shape=tuple(f["A_shape"]))
            return cls(
                P=P,
                q=f["q"].copy(),
                A=A,
                l=f["l"].copy(),
                u=f["u"].copy(),
                layout={k: slice(a, b) for k, (a, b) in meta["layout"].items()},
                row_layout={k: slice(a, b) for k, (a, b) in meta["row_layout"].items()},
                variable_scale=f["variable_scale"].copy(),
            )
