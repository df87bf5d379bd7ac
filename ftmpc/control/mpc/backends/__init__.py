"""QP backends behind one interface (:class:`.base.Backend`): ``osqp`` (sparse, ADMM) and
``daqp`` (condensed, dual active set, exact). :func:`make_backend` sets one up."""

from __future__ import annotations

from ftmpc.control.mpc.backends.base import Backend, SolveResult, StepParameters
from ftmpc.control.mpc.qp import TrackingQP


def make_backend(name: str, qp: TrackingQP, p0: StepParameters) -> Backend:
    """Set up backend ``name`` (:data:`ftmpc.control.mpc.config.SOLVERS`) for ``qp``, with
    the vectors of ``p0`` (imports the solver package only here)."""
    if name == "osqp":
        from ftmpc.control.mpc.backends.osqp import OSQPBackend

        return OSQPBackend(qp, p0)
    if name == "daqp":
        from ftmpc.control.mpc.backends.daqp import DAQPBackend

        return DAQPBackend(qp, p0)
    from ftmpc.errors import ConfigError

    raise ConfigError(f"unknown MPC solver {name!r}; expected osqp or daqp")


__all__ = ["Backend", "SolveResult", "StepParameters", "make_backend"]
