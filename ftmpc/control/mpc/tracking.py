""":class:`TrackingMPC`: the MPC for tracking as one object (problem, QP, backend, bounds,
run-time state), for the controller and for users; the work is done by the pure parts
(:mod:`.problem`, :mod:`.qp`, :mod:`.backends`, :mod:`.step`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import SURFACES
from ftmpc._blas import one_blas_thread
from ftmpc.control.mpc.backends import Backend, make_backend
from ftmpc.control.mpc.bounds import SurfaceBounds
from ftmpc.control.mpc.cache import QPCache
from ftmpc.control.mpc.config import MPCConfig
from ftmpc.control.mpc.problem import build_problem
from ftmpc.control.mpc.qp import build_qp
from ftmpc.control.mpc.results import ExportedQP, MPCStep
from ftmpc.control.mpc.step import (
    mpc_step,
    new_state,
    parameters,
    steady_nz_bounds,
    sync_bounds,
)
from ftmpc.prediction import PredictionModel, TrimValues

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint

Array = NDArray[np.float64]


class TrackingMPC:
    """MPC for tracking of the load factor, eqs. (7)-(8) (:mod:`ftmpc.control.mpc`).

    Args:
        model: the prediction model of eq. (6).
        trim: operating point (surface positions [deg], nz [g]).
        config: :class:`MPCConfig` (its ``solver`` picks the backend).
        cache: a :class:`~ftmpc.control.mpc.cache.QPCache` to take the problem and QP from
            (built there once for equal model, trim and config; default: built here).

    Public matrices (physical units, deviations; ``x`` = the dynamic states
    :attr:`dynamic_state_names`, ``w`` = the parametric ones :attr:`parametric_state_names`):
    :attr:`M_theta` and :attr:`L_d` map ``θ`` and ``w`` to ``[x_s; u_s]``; :attr:`N_theta`,
    :attr:`N_d` to ``[nz_s; δ_eff,s]`` [g, deg]; :attr:`K` the LQR gain
    (``u - u_s = -K (x - x_s)``, deg per state unit); :attr:`P_terminal` (scaled units).
    Parts: :attr:`problem`, :attr:`qp`, :attr:`backend`, :attr:`bounds` (the one place the
    surface bounds are held), :attr:`state`. Inspectable: :attr:`setup_count` (1: the solver
    is set up once), :attr:`layout`, :attr:`row_layout`, :attr:`n_variables`,
    :attr:`n_constraints`.
    """

    @one_blas_thread
    def __init__(
        self,
        model: PredictionModel,
        trim: TrimValues | OperatingPoint,
        config: MPCConfig | None = None,
        *,
        cache: QPCache | None = None,
    ) -> None:
        if cache is not None:  # the same problem and QP as built here (.cache)
            pr, qp = cache.get(model, trim, config)
        else:
            pr = build_problem(model, trim, config)
            qp = build_qp(pr)
        self.problem = pr
        self.model = model
        self.trim = pr.trim
        self.config = pr.config
        self.N = pr.N
        self.n_theta = pr.n_theta
        self.M_theta, self.L_d = pr.M_theta, pr.L_d
        self.N_theta, self.N_d = pr.N_theta, pr.N_d
        self.K, self.P_terminal = pr.K, pr.Pt
        self.K_prev = pr.K_prev  # LQR gain on u_{-1} - u_s (zeros without the Δu cost)
        self.dynamic_state_names = pr.dynamic_state_names
        self.parametric_state_names = pr.parametric_state_names
        self.qp = qp
        self.layout: dict[str, slice] = qp.variables.slices()
        self.row_layout: dict[str, slice] = dict(qp.row_layout)
        self.n_variables = qp.n_variables
        self.n_constraints = qp.n_constraints
        self.bounds = SurfaceBounds(pr.travel_abs)
        self.state = new_state(qp)
        sync_bounds(qp, self.state, self.bounds)
        lo, hi, _ = steady_nz_bounds(qp, 0.0)
        x0 = np.zeros(model.layout.n)
        self.backend: Backend = make_backend(
            pr.config.solver, qp, parameters(qp, self.state, x0, lo, hi, 0.0)
        )

    @property
    def setup_count(self) -> int:
        """How many times the solver was set up (1: never rebuilt)."""
        return self.backend.setup_count

    @property
    def solver(self) -> Any:
        """The solver object: ``osqp.OSQP`` or ``daqp.Model`` (set up once)."""
        b: Any = self.backend
        return b.solver if self.config.solver == "osqp" else b.model

    def solver_settings(self) -> dict[str, Any]:
        """OSQP backend: the settings as read back from the OSQP object; DAQP: its settings."""
        from dataclasses import fields

        from ftmpc.control.mpc.config import OSQPSettings

        if self.config.solver == "osqp":
            s = self.solver.settings
            return {f.name: getattr(s, f.name) for f in fields(OSQPSettings)}
        return dict(self.solver.settings)

    # --- bounds (vectors only) -------------------------------------------------------------
    @property
    def reference_bounds(self) -> dict[str, tuple[float, float]]:
        """``g_θ`` per surface, absolute [deg]."""
        b = self.bounds.reference_view()
        return {s: (float(lo), float(hi)) for s, (lo, hi) in zip(SURFACES, b, strict=True)}

    def set_reference_bounds(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Set ``g_θ`` of one surface (effective steady position), absolute [deg]; changes
        only the vectors of the next solve (:meth:`SurfaceBounds.set_reference`)."""
        self.bounds.set_reference(surface, lower_deg, upper_deg)

    def set_all_reference_bounds(self, bounds_deg: ArrayLike) -> None:
        """Set ``g_θ`` of all surfaces from an array (4, 2) of (lower, upper) [deg]."""
        self.bounds.set_all_reference(bounds_deg)

    def reset_reference_bounds(self) -> None:
        """Restore ``g_θ = g`` (the full travel) for every surface."""
        self.bounds.reset_reference()

    @property
    def command_bounds(self) -> dict[str, tuple[float, float]]:
        """Bounds of the predicted commands ``u_0..u_{N-1}`` per surface, absolute [deg]."""
        b = self.bounds.command_view()
        return {s: (float(lo), float(hi)) for s, (lo, hi) in zip(SURFACES, b, strict=True)}

    def set_command_bounds(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Bound the predicted commands of one surface (7d), absolute [deg], vectors only.

        **Not part of the paper's scheme** (Remark 10 reconfigures only ``g_θ``): an option
        for a surface diagnosed *stuck* (the prediction model still moves a stuck surface
        when commanded; pinning its commands at δf removed an nz undershoot of 0.026 g in
        the paper's stuck scenario on the fixture) and for an active-diagnosis probe. The
        steady command ``u_s`` stays bounded by the travel only.

        Raises:
            MPCInputError: unknown surface, non-finite values, ``lower > upper``, or
                bounds outside the travel.
        """
        self.bounds.set_command(surface, lower_deg, upper_deg)

    def reset_command_bounds(self) -> None:
        """Restore the command bounds of every surface to the travel."""
        self.bounds.reset_command()

    def reset(self) -> None:
        """Forget the warm start, the last plan and the last command (a new run)."""
        self.state = new_state(self.qp)
        self.backend.reset()

    # --- the step ----------------------------------------------------------------------------
    def solve(
        self, x_init: ArrayLike, nu_nz_abs_g: float, eps_nl: float = 0.0, forecast_nz_g: float = 0.0
    ) -> MPCStep:
        """Solve (7)-(8) for the current estimate and reference (:func:`.step.mpc_step`).

        Args:
            x_init: augmented state of eq. (6), deviations (n,) (:class:`StateEstimator`'s
                ``x_init``).
            nu_nz_abs_g: reference ν = nz_ref, absolute [g].
            eps_nl: mismatch bound ε_nl (units: see :attr:`MPCConfig.k_eps_g`).
            forecast_nz_g: the part of ``x_init``'s ``d_nz`` that forecasts nz rather than
                estimating it now (``EstimatorOutput.gust_nz_offset_g``) [g]; only the
                back-off's spread estimate uses it (:func:`.step.mpc_step`).

        Returns:
            :class:`MPCStep`. Never raises on solver trouble (fallback instead); raises
            :class:`MPCInputError` on a wrong shape and ``KeyboardInterrupt`` when the solve
            was interrupted.
        """
        return mpc_step(
            self.qp, self.backend, self.state, self.bounds, x_init, nu_nz_abs_g, eps_nl, forecast_nz_g
        )

    # --- export ----------------------------------------------------------------------------
    def export_qp(self) -> ExportedQP:
        """The sparse QP of the last :meth:`solve` (or of the nominal parameters before any)."""
        q, lv, uv = self.backend.qp_vectors()
        return ExportedQP(
            P=self.qp.P.copy(),
            q=q,
            A=self.qp.A.copy(),
            l=lv,
            u=uv,
            layout=dict(self.layout),
            row_layout=dict(self.row_layout),
            variable_scale=self.qp.variable_scale.copy(),
        )

    def qp_vectors(self) -> tuple[Array, Array, Array]:
        """Copies of ``(q, l, u)`` of the last :meth:`solve` (what :meth:`export_qp` gives,
        without copying the constant ``P`` and ``A``)."""
        return self.backend.qp_vectors()

    def last_solution(self) -> Array | None:
        """The scaled primal solution ``z`` of the last successful solve (or ``None``)."""
        f = self.state.last_solution
        return None if f is None else np.array(f(), dtype=float)
