"""Metrics: pure functions of a :class:`ftmpc.results.RunResult`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ftmpc.results import RunResult


def nz_limits(result: RunResult) -> tuple[float, float]:
    """The run's nz limits ``(min, max)`` [g] (absolute)."""
    lo, hi = result.meta["nz_limits_g"]
    return float(lo), float(hi)


def nz_violation_max_g(result: RunResult, *, column: str = "nz_true") -> float:
    """Largest excursion of nz beyond its limits [g]; 0 if it never leaves them."""
    lo, hi = nz_limits(result)
    nz = result.series[column].to_numpy()
    return float(max(0.0, np.max(nz - hi), np.max(lo - nz)))


def nz_time_outside_s(result: RunResult, *, tolerance_g: float = 0.0) -> float:
    """Time [s] the true nz spends more than ``tolerance_g`` beyond its limits."""
    lo, hi = nz_limits(result)
    nz = result.series["nz_true"].to_numpy()
    dt = float(result.meta.get("ts", 0.04))
    return float(np.count_nonzero((nz > hi + tolerance_g) | (nz < lo - tolerance_g)) * dt)


def achievable_reference(result: RunResult) -> np.ndarray:
    """The pilot reference clipped to the nz limits: the best any admissible controller can do."""
    lo, hi = nz_limits(result)
    return np.clip(result.series["nz_ref"].to_numpy(), lo, hi)


def tracking_rmse_g(result: RunResult, *, t_from: float = 0.0, t_to: float | None = None) -> float:
    """RMS of true nz minus the achievable (limit-clipped) reference [g] over ``[t_from, t_to]``.

    The reference is clipped because the first doublet asks for more than the limits
    allow: the error beyond the limits is by design, not a tracking error.
    """
    t = result.series.index.to_numpy()
    mask = (t >= t_from) & (t <= (t[-1] if t_to is None else t_to))
    err = result.series["nz_true"].to_numpy()[mask] - achievable_reference(result)[mask]
    return float(np.sqrt(np.mean(err**2)))


def tracking_rmse_against(result: RunResult, baseline: RunResult) -> float:
    """RMS of the difference of true nz between two runs of the same scenario [g]."""
    a = result.series["nz_true"].to_numpy()
    b = baseline.series["nz_true"].to_numpy()
    n = min(len(a), len(b))
    return float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2)))


def steady_error_g(result: RunResult, t_from: float, t_to: float) -> float:
    """Mean |nz_true - achievable reference| over a window (e.g. a doublet's plateau) [g]."""
    t = result.series.index.to_numpy()
    mask = (t >= t_from) & (t <= t_to)
    return float(np.mean(np.abs(result.series["nz_true"].to_numpy()[mask]
                                - achievable_reference(result)[mask])))


def percentiles(values: Any, qs: Sequence[float]) -> tuple[float, ...]:
    """The one percentile helper: ``numpy.percentile`` (linear interpolation) of ``values``
    at each ``q`` in ``qs`` [0-100], as floats."""
    return tuple(float(v) for v in np.percentile(np.asarray(values, dtype=float), list(qs)))


def solver_stats(result: RunResult) -> dict[str, Any]:
    """Per-step MPC timing [ms] percentiles, iterations and the number of fallbacks."""
    s = result.series
    step50, step99 = percentiles(s["step_ms"], (50, 99))
    solve50, solve99 = percentiles(s["solve_ms"], (50, 99))
    return {
        "p50_ms": step50,
        "p99_ms": step99,
        "solve_p50_ms": solve50,
        "solve_p99_ms": solve99,
        "iterations_p50": percentiles(s["iterations"], (50,))[0],
        "iterations_max": int(s["iterations"].max()),
        "fallbacks": len(result.events_of("solver_fallback")),
    }


def summary(result: RunResult) -> dict[str, Any]:
    """The JSON summary printed by ``ftmpc run --json``."""
    s = result.series
    return {
        "scenario": result.scenario,
        "plant": result.plant,
        "baseline": result.meta.get("baseline", "none"),
        "nz_limits_g": list(nz_limits(result)),
        "nz_violation_max_g": nz_violation_max_g(result),
        "nz_time_outside_s": nz_time_outside_s(result, tolerance_g=0.01),
        "tracking_rmse_g": tracking_rmse_g(result),
        "eps_nl_max": float(s["eps_nl"].max()),
        "eps_nl_mean": float(s["eps_nl"].mean()),
        "cas_kt_range": [float(s["cas_kt"].min()), float(s["cas_kt"].max())],
        "altitude_ft_range": [float(s["h_ft"].min()), float(s["h_ft"].max())],
        "theta_deg_max": float(s["theta_deg"].max()),
        "events": [e.as_dict() for e in result.events],
        "solver": solver_stats(result),
        "wall_time_s": float(result.meta.get("wall_time_s", float("nan"))),
        "real_time_factor": float(result.meta.get("real_time_factor", float("nan"))),
    }
