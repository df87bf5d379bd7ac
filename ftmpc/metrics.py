"""Metrics: pure functions of a :class:`ftmpc.results.RunResult`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aircraft.parameters import PLANT_ACTUATORS, SURFACES
from ftmpc.results import RunResult

PLATEAU_SETTLE_S = 2.0
"""Time [s] skipped at the start of each reference plateau before its achieved nz is
averaged (:func:`plateaus`): the closed loop's nz settles in ~1 s (short period at
3.3 rad/s, MPC horizon 0.8 s); 2 s leaves the transient out with margin."""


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
    return float(
        np.mean(np.abs(result.series["nz_true"].to_numpy()[mask] - achievable_reference(result)[mask]))
    )


def nz_outside_fraction(
    result: RunResult, *, tolerance_g: float = 0.0, mask: np.ndarray | None = None
) -> float:
    """Fraction of samples whose true nz lies more than ``tolerance_g`` beyond its limits
    (the per-sample exceedance probability a campaign estimates) [-]; over ``mask`` if given."""
    lo, hi = nz_limits(result)
    nz = result.series["nz_true"].to_numpy()
    outside = (nz > hi + tolerance_g) | (nz < lo - tolerance_g)
    if mask is not None:
        outside = outside[mask]
    return float(np.mean(outside)) if outside.size else 0.0


def plateaus(
    result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S, backoff_g: float = 0.0
) -> list[dict[str, float]]:
    """The reference's plateaus and the nz the aircraft achieved on each (absolute metric).

    A plateau is a maximal run of samples with the same pilot reference ν away from the trim
    nz (a doublet half). For each: ``t_start_s``, ``t_end_s``, ``target_g`` (ν), ``clipped_g``
    (ν clipped to the nz limits: the best an admissible controller can fly), ``design_g``
    (``clipped_g`` pulled inside the limits by ``backoff_g``, what a controller with that
    back-off designs for), ``achieved_g`` (mean true nz from ``t_start + settle_s`` to the
    plateau's end), ``error_g`` (achieved - clipped) and ``error_vs_design_g``
    (achieved - design). Units g.
    """
    lo, hi = nz_limits(result)
    t = result.series.index.to_numpy()
    ref = result.series["nz_ref"].to_numpy()
    nz = result.series["nz_true"].to_numpy()
    trim = float(result.meta.get("nz_trim_g", ref[0] if ref.size else 1.0))
    out: list[dict[str, float]] = []
    if ref.size == 0:
        return out
    edges = np.flatnonzero(np.diff(ref) != 0.0) + 1
    for a, b in zip(np.r_[0, edges], np.r_[edges, ref.size], strict=True):
        target = float(ref[a])
        if abs(target - trim) < 1e-9:
            continue
        t0, t1 = float(t[a]), float(t[b - 1])
        sel = slice(a, b)
        window = t[sel] >= t0 + settle_s
        if not window.any():
            continue
        clipped = float(np.clip(target, lo, hi))
        design = float(np.clip(clipped, lo + backoff_g, hi - backoff_g))
        achieved = float(np.mean(nz[sel][window]))
        out.append(
            {
                "t_start_s": t0,
                "t_end_s": t1,
                "target_g": target,
                "clipped_g": clipped,
                "design_g": design,
                "achieved_g": achieved,
                "error_g": achieved - clipped,
                "error_vs_design_g": achieved - design,
            }
        )
    return out


def plateau_error_max_g(result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S) -> float:
    """Largest |achieved - clipped target| over the reference's plateaus [g] (0 if none)."""
    errs = [abs(p["error_g"]) for p in plateaus(result, settle_s=settle_s)]
    return float(max(errs)) if errs else 0.0


def settled_mask(result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S) -> np.ndarray:
    """Samples at least ``settle_s`` after the pilot reference last changed (bool array)."""
    t = result.series.index.to_numpy(dtype=float)
    ref = result.series["nz_ref"].to_numpy()
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    change = np.r_[True, np.diff(ref) != 0.0]
    last = np.maximum.accumulate(np.where(change, np.arange(t.size), 0))
    return np.asarray(t - t[last] >= settle_s - 1e-9)


def backoff_active_mask(result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S) -> np.ndarray | None:
    """Samples on which the controller's steady nz bound (7e) is *active* (bool array):
    settled (:func:`settled_mask`) and the limit-clipped reference beyond the steady nz
    interval the MPC used (telemetry ``nz_s_lo`` / ``nz_s_hi``, absolute [g]: the limits
    pulled in by the margin and the back-off or tightening). There the controller flies at
    its backed-off bound and the designed violation probability applies. ``None`` when the
    run has no such telemetry (a baseline controller)."""
    s = result.series
    if "nz_s_lo" not in s or "nz_s_hi" not in s:
        return None
    clipped = achievable_reference(result)
    lo = s["nz_s_lo"].to_numpy(dtype=float)
    hi = s["nz_s_hi"].to_numpy(dtype=float)
    with np.errstate(invalid="ignore"):
        beyond = (clipped > hi + 1e-9) | (clipped < lo - 1e-9)
    return np.asarray(settled_mask(result, settle_s=settle_s) & beyond)


def nz_outside_counts_when_active(result: RunResult) -> tuple[int, int] | None:
    """``(samples outside the nz limits while the bound is active, active samples)``
    (:func:`backoff_active_mask`); ``None`` without the MPC telemetry. Counts, so that a
    campaign pools them over runs before dividing."""
    active = backoff_active_mask(result)
    if active is None:
        return None
    lo, hi = nz_limits(result)
    nz = result.series["nz_true"].to_numpy()
    outside = (nz > hi) | (nz < lo)
    return int(np.count_nonzero(outside & active)), int(np.count_nonzero(active))


def nz_outside_fraction_when_active(result: RunResult) -> float | None:
    """Fraction of the active samples (:func:`backoff_active_mask`) whose true nz is beyond
    a limit [-]: what ``MPCConfig.nz_violation_probability`` designs. ``None`` without the
    MPC telemetry or without active samples."""
    c = nz_outside_counts_when_active(result)
    if c is None or c[1] == 0:
        return None
    return c[0] / c[1]


def plateaus_vs_design(result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S) -> list[dict[str, float]]:
    """:func:`plateaus` with each plateau's design nz from the run's own back-off: ``b`` the
    mean steady back-off (telemetry ``nz_backoff_s`` [g], ``z_{1-p} σ_N``; 0 when off or
    absent) over the plateau's settled window, design ``min(target, limit - b)`` (mirrored at
    the lower limit), ``backoff_g`` and ``error_vs_design_g`` = achieved - design [g]."""
    s = result.series
    if "nz_backoff_s" not in s:
        return plateaus(result, settle_s=settle_s)
    lo, hi = nz_limits(result)
    t = s.index.to_numpy(dtype=float)
    b_all = np.nan_to_num(s["nz_backoff_s"].to_numpy(dtype=float))
    out = []
    for pl in plateaus(result, settle_s=settle_s):
        win = (t >= pl["t_start_s"] + settle_s) & (t <= pl["t_end_s"])
        b = float(np.mean(b_all[win])) if win.any() else 0.0
        design = float(np.clip(pl["clipped_g"], lo + b, hi - b))
        out.append({**pl, "backoff_g": b, "design_g": design, "error_vs_design_g": pl["achieved_g"] - design})
    return out


def plateau_error_vs_design_max_g(result: RunResult, *, settle_s: float = PLATEAU_SETTLE_S) -> float:
    """Largest |achieved - design| over the plateaus [g] (:func:`plateaus_vs_design`; 0 if
    none): does the controller fly what it says it flies."""
    errs = [abs(p["error_vs_design_g"]) for p in plateaus_vs_design(result, settle_s=settle_s)]
    return float(max(errs)) if errs else 0.0


def rate_limited_step_fraction(result: RunResult) -> float:
    """Fraction of controller steps [-] whose command change on any surface asks for more
    than that surface's hardware rate limit can give in one period (|Δcmd| > rate·Ts):
    such a step is partly ignored by the actuator and only adds chatter."""
    ts = float(result.meta.get("ts", 0.04))
    cmds = np.column_stack([result.series[f"cmd_{s}"].to_numpy() for s in SURFACES])
    if cmds.shape[0] < 2:
        return 0.0
    limit = np.array([PLANT_ACTUATORS[s].rate_limit_dps * ts for s in SURFACES])
    over = np.abs(np.diff(cmds, axis=0)) > limit + 1e-9
    return float(np.mean(over.any(axis=1)))


def surface_rate_rms_dps(result: RunResult, surface: str) -> float:
    """RMS rate of a surface's true position [deg/s] (finite difference per period)."""
    ts = float(result.meta.get("ts", 0.04))
    pos = result.series[f"pos_{surface}"].to_numpy()
    if pos.size < 2:
        return 0.0
    return float(np.sqrt(np.mean((np.diff(pos) / ts) ** 2)))


def bank_max_deg(result: RunResult) -> float:
    """Largest |bank angle| over the run [deg] (0 on the linear plant: no lateral axes)."""
    return float(np.max(np.abs(result.series["phi_deg"].to_numpy())))


def cas_drift_kt(result: RunResult) -> float:
    """Largest |CAS(t) - CAS(0)| over the run [kt]: how far speed wandered from trim."""
    cas = result.series["cas_kt"].to_numpy()
    return float(np.max(np.abs(cas - cas[0])))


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
        "tracking_rmse_abs_g": tracking_rmse_g(result),
        "plateau_error_max_g": plateau_error_max_g(result),
        "plateau_error_vs_design_max_g": plateau_error_vs_design_max_g(result),
        "plateaus": plateaus_vs_design(result),
        "nz_outside_fraction_when_active": nz_outside_fraction_when_active(result),
        "design_violation_probability": result.meta.get("nz_violation_probability"),
        "nz_outside_fraction": nz_outside_fraction(result),
        "rate_limited_step_fraction": rate_limited_step_fraction(result),
        "inner_rate_rms_dps": max(surface_rate_rms_dps(result, s) for s in ("li", "ri")),
        "eps_nl_max": float(s["eps_nl"].max()),
        "eps_nl_mean": float(s["eps_nl"].mean()),
        "cas_kt_range": [float(s["cas_kt"].min()), float(s["cas_kt"].max())],
        "altitude_ft_range": [float(s["h_ft"].min()), float(s["h_ft"].max())],
        "theta_deg_max": float(s["theta_deg"].max()),
        "bank_max_deg": bank_max_deg(result),
        "cas_drift_kt": cas_drift_kt(result),
        # issue 12: the FD values in force at the run's flight point (ftmpc.scheduling)
        "fd_schedule": {
            k: result.meta.get(k)
            for k in ("thresholds_deg", "gamma_per_surface_deg", "alpha_per_surface_deg", "schedule")
        },
        "events": [e.as_dict() for e in result.events],
        "solver": solver_stats(result),
        "wall_time_s": float(result.meta.get("wall_time_s", float("nan"))),
        "real_time_factor": float(result.meta.get("real_time_factor", float("nan"))),
    }
