"""The nz violation / tracking trade-off curve on JSBSim (issue 9, item 6).

Fault-free 60-s runs of the paper's doublets (+-0.3 g at 0.04 s: beyond the limits, so the
controller flies at its backed-off bound; +-0.1 g at 30.04 s) in light turbulence with
campaign_200's sensor noise, one turbulence/noise seed per run (the same seeds for every
setting), for each setting of the nz protection:

* ``none``: no tightening of (7e) and no back-off (the bare margin ``steady_nz_margin_g``);
* ``paper``: the paper's eps_nl tightening of (7e), 1 g per unit of eps_nl (the default
  before session 4; ``MPCConfig(nz_violation_probability=None)``);
* ``p=...``: the chance-constrained back-off with that violation probability per sample
  (``MPCConfig.nz_violation_probability``, :mod:`ftmpc.control.mpc.backoff`).

Per setting, from the metrics of :mod:`ftmpc.metrics` (the ones ``ftmpc campaign --json``
reports): the fraction of samples outside [0.8, 1.2] g *while the backed-off bound is
active* (:func:`ftmpc.metrics.backoff_active_mask`), pooled over the runs, with a Wilson
95 % interval, against the designed ``p`` (calibrated: within [0.5 p, 2 p]); the p95 over
all plateaus of |achieved - design| (:func:`ftmpc.metrics.plateaus_vs_design`: design
``min(target, limit - b)``); the absolute tracking RMSE (vs the limit-clipped reference)
median with a bootstrap 95 % interval; the peak violation p95; the time outside; the
rate-limited step fraction and the inner-elevator rate RMS.

The figure draws violation (fraction of all samples outside, and peak violation p95)
against absolute tracking with the physical floor (``docs/gust_floor.md``): tracking RMSE
in turbulence cannot go below the nz spread a 1-g regulator leaves, the elevator-only floor
0.066 g (right-half-plane zero at +9.25 rad/s, ZOH and one period of delay), the shipped
closed loop's 0.0705 g, and the open-loop gust nz 0.109 g.

    python examples/tradeoff.py --runs 50 --out examples/tradeoff.md

``--samples`` also writes, per setting, the active samples' normalized deviation
``(nz - bound) / sigma_N`` (``sigma_N = b_N / z``; the item-3 calibration analysis,
``examples/tradeoff.md``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest, bootstrap, kurtosis, norm

from aircraft.parameters import CONTROL_PERIOD_S
from ftmpc import metrics
from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.control.mpc import MPCConfig
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.environments import in_environment
from ftmpc.scenarios import get_scenario
from trim import linearize

SETTINGS: tuple[str, ...] = ("none", "paper", "0.01", "0.03", "0.10")

FLOOR_G = 0.0661
"""Elevator-only full-information floor with ZOH + one period of delay [g] (examples/gust_floor.md)."""
FLOOR_10DPS_G = 0.0664
"""The same floor at <= 10 deg/s inner rate RMS [g] (examples/gust_floor.md, rho 1e-5)."""
REGULATION_G = 0.0705
"""The shipped controller regulating 1 g on JSBSim, 4 seeds x 60 s [g] (examples/gust_floor.md)."""
OPEN_LOOP_G = 0.1091
"""Elevators at trim, JSBSim, 4 seeds x 120 s [g] (examples/gust_floor.md)."""


def mpc_config(setting: str) -> MPCConfig:
    """The MPC settings of one curve point (module docstring)."""
    if setting == "none":
        return MPCConfig(tightening=False, nz_violation_probability=None)
    if setting == "paper":
        return MPCConfig(tightening=True, tightening_signal="eps_nl", nz_violation_probability=None)
    return MPCConfig(nz_violation_probability=float(setting))


def one(job: tuple[str, int]) -> dict[str, Any]:
    setting, seed = job
    sc = in_environment(get_scenario("fault-free"), turbulence="light", sensor_noise=True, seed=seed)
    model = linearize(sc.flight_point)
    cfg = controller_config_for(sc, ControllerConfig(mpc=mpc_config(setting)))
    ctl = FaultTolerantController(model, cfg)
    r = simulate(scenario=sc, plant=make_plant("jsbsim", sc, model), controller=ctl, meta={})
    s = r.series
    counts = metrics.nz_outside_counts_when_active(r)
    assert counts is not None
    active = metrics.backoff_active_mask(r)
    assert active is not None
    lo, hi = metrics.nz_limits(r)
    nz = s["nz_true"].to_numpy()
    clipped = metrics.achievable_reference(r)
    upper = clipped > 0.5 * (lo + hi)
    bound = np.where(upper, s["nz_s_hi"].to_numpy(), s["nz_s_lo"].to_numpy())
    b_n = s["nz_backoff_s"].to_numpy(dtype=float)
    # signed deviation beyond the designed plateau, toward the limit [g]
    dev = np.where(upper, nz - bound, bound - nz)[active]
    k5 = round(5.0 / CONTROL_PERIOD_S)
    return {
        "setting": setting,
        "seed": seed,
        "outside_active": counts[0],
        "active": counts[1],
        "outside_all": metrics.nz_outside_fraction(r),
        "tracking_abs": metrics.tracking_rmse_g(r),
        "violation": metrics.nz_violation_max_g(r),
        "time_outside_s": metrics.nz_time_outside_s(r),
        "plateau_errs": [abs(p["error_vs_design_g"]) for p in metrics.plateaus_vs_design(r)],
        "plateau_err_vs_design_max": metrics.plateau_error_vs_design_max_g(r),
        "rate_limited": metrics.rate_limited_step_fraction(r),
        "inner_rate_rms": max(metrics.surface_rate_rms_dps(r, x) for x in ("li", "ri")),
        "bN_mean": float(np.mean(b_n[k5:])),
        "dev_active": dev.tolist(),
        "bN_active": b_n[active].tolist(),
        "detection": any(e.kind == "detected" for e in r.events),
    }


def _median_ci(x: list[float]) -> tuple[float, float, float]:
    a = np.asarray(x, dtype=float)
    if a.size < 2:
        return float(np.median(a)), math.nan, math.nan
    ci = bootstrap(
        (a,), np.median, confidence_level=0.95, n_resamples=2000, random_state=0
    ).confidence_interval
    return float(np.median(a)), float(ci.low), float(ci.high)


def summarize(rows: list[dict[str, Any]], settings: tuple[str, ...]) -> list[dict[str, Any]]:
    out = []
    for st in settings:
        rs = [r for r in rows if r["setting"] == st]
        if not rs:
            continue
        n_act = sum(r["active"] for r in rs)
        n_out = sum(r["outside_active"] for r in rs)
        frac = n_out / n_act if n_act else math.nan
        ci = binomtest(n_out, n_act).proportion_ci(0.95, method="wilson") if n_act else None
        p = None if st in ("none", "paper") else float(st)
        errs = [e for r in rs for e in r["plateau_errs"]]
        trk = _median_ci([r["tracking_abs"] for r in rs])
        dev = np.concatenate([np.asarray(r["dev_active"], dtype=float) for r in rs])
        b_act = np.concatenate([np.asarray(r["bN_active"], dtype=float) for r in rs])
        sigma_used = float(np.mean(b_act)) / norm.ppf(1 - p) if p and b_act.size else math.nan
        all_out = [r["outside_all"] for r in rs]
        out.append(
            {
                "setting": st,
                "p": p,
                "runs": len(rs),
                "backoff_mean_g": float(np.mean([r["bN_mean"] for r in rs])),
                "active_samples": n_act,
                "outside_when_active": frac,
                "outside_when_active_ci": [ci.low, ci.high] if ci else None,
                "ratio_to_design": frac / p if p else None,
                # item 3: the sigma the steady back-off used (b_s / z) against the measured
                # spread of nz around the designed plateau on the active samples
                "sigma_used_g": sigma_used,
                "spread_active_g": float(np.std(dev)) if dev.size else math.nan,
                "excess_kurtosis_active": float(kurtosis(dev)) if dev.size > 3 else math.nan,
                "calibrated": None if p is None else bool(0.5 * p <= frac <= 2 * p),
                "plateau_err_vs_design_p95_g": float(np.percentile(errs, 95)) if errs else math.nan,
                "tracking_abs_p50_g": trk[0],
                "tracking_abs_p50_ci_g": [trk[1], trk[2]],
                "violation_p95_g": float(np.percentile([r["violation"] for r in rs], 95)),
                "time_outside_mean_s": float(np.mean([r["time_outside_s"] for r in rs])),
                "outside_all_mean": float(np.mean(all_out)),
                "outside_all_ci": list(_mean_ci(all_out)),
                "rate_limited_mean": float(np.mean([r["rate_limited"] for r in rs])),
                "inner_rate_rms_p50_dps": float(np.median([r["inner_rate_rms"] for r in rs])),
                "runs_with_detection": int(sum(r["detection"] for r in rs)),
            }
        )
    return out


def _mean_ci(x: list[float]) -> tuple[float, float]:
    a = np.asarray(x, dtype=float)
    if a.size < 2:
        return math.nan, math.nan
    ci = bootstrap((a,), np.mean, confidence_level=0.95, n_resamples=2000, random_state=0).confidence_interval
    return float(ci.low), float(ci.high)


def table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| setting | z | steady back-off mean [g] | samples active | outside while active [95 % CI] "
        "| / p | in [0.5p, 2p] | sigma used / spread while active [g] (excess kurtosis) "
        "| plateau err vs design p95 [g] | abs. tracking RMSE p50 [95 % CI] [g] "
        "| peak violation p95 [g] | time outside mean [s] | outside, all samples | rate-limited steps "
        "| inner rate RMS p50 [deg/s] | runs with a detection |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        p = s["p"]
        ci = s["outside_when_active_ci"]
        lo, hi = s["tracking_abs_p50_ci_g"]
        ratio = "-" if p is None else f"{s['ratio_to_design']:.2f}"
        spread = (
            f"- / {s['spread_active_g']:.4f} ({s['excess_kurtosis_active']:.2f})"
            if p is None
            else f"{s['sigma_used_g']:.4f} / {s['spread_active_g']:.4f} ({s['excess_kurtosis_active']:.2f})"
        )
        lines.append(
            f"| {s['setting']} | {'-' if p is None else f'{norm.ppf(1 - p):.2f}'} "
            f"| {s['backoff_mean_g']:.3f} | {s['active_samples']} "
            f"| {s['outside_when_active']:.4f} [{ci[0]:.4f}, {ci[1]:.4f}] "
            f"| {ratio} "
            f"| {'-' if p is None else ('yes' if s['calibrated'] else 'no')} | {spread} "
            f"| {s['plateau_err_vs_design_p95_g']:.3f} | {s['tracking_abs_p50_g']:.3f} [{lo:.3f}, {hi:.3f}] "
            f"| {s['violation_p95_g']:.3f} | {s['time_outside_mean_s']:.2f} | {s['outside_all_mean']:.4f} "
            f"| {100 * s['rate_limited_mean']:.1f} % | {s['inner_rate_rms_p50_dps']:.1f} "
            f"| {s['runs_with_detection']} / {s['runs']} |"
        )
    return "\n".join(lines)


def figure(summary: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5.2))
    for s in summary:
        x = s["tracking_abs_p50_g"]
        xe = [[x - s["tracking_abs_p50_ci_g"][0]], [s["tracking_abs_p50_ci_g"][1] - x]]
        y = s["outside_all_mean"]
        ye = [[y - s["outside_all_ci"][0]], [s["outside_all_ci"][1] - y]]
        label = s["setting"] if s["p"] is None else f"p = {s['p']:g}"
        ax1.errorbar(x, 100 * y, xerr=xe, yerr=100 * np.asarray(ye), fmt="o", capsize=3, label=label)
        ax2.errorbar(x, s["violation_p95_g"], xerr=xe, fmt="o", capsize=3, label=label)
    for ax in (ax1, ax2):
        ax.axvline(
            FLOOR_G,
            color="k",
            ls="--",
            lw=1,
            label=f"elevator-only floor {FLOOR_G} g (RHP zero, ZOH + delay)",
        )
        ax.axvline(
            REGULATION_G, color="0.4", ls=":", lw=1, label=f"closed-loop regulation sigma {REGULATION_G} g"
        )
        ax.axvline(OPEN_LOOP_G, color="0.6", ls="-.", lw=1, label=f"open-loop gust nz sigma {OPEN_LOOP_G} g")
        ax.set_xlabel("absolute tracking RMSE, median over runs [g]")
        ax.grid(alpha=0.3)
    ax1.set_ylabel("samples outside [0.8, 1.2] g, mean over runs [%]")
    ax2.set_ylabel("peak nz violation, p95 over runs [g]")
    ax1.set_title("time outside vs tracking")
    ax2.set_title("peak violation vs tracking")
    handles, labels = ax2.get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=4)
    fig.suptitle("Light turbulence, campaign_200 sensor noise, fault-free JSBSim, 60 s doublets (95 % CIs)")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--settings", nargs="*", default=list(SETTINGS))
    ap.add_argument("--out", type=Path, help="markdown report (the JSON and the figure beside it)")
    ap.add_argument("--rows", type=Path, help="per-run JSON lines (written as runs finish)")
    ap.add_argument("--from-rows", type=Path, help="only summarize a --rows file of an earlier run")
    a = ap.parse_args(argv)
    settings = tuple(a.settings)
    rows: list[dict[str, Any]] = []
    if a.from_rows:
        rows = [json.loads(line) for line in a.from_rows.read_text().splitlines() if line.strip()]
        a.runs = max(sum(r["setting"] == st for r in rows) for st in settings)
    else:
        jobs = [(st, a.seed0 + i) for i in range(a.runs) for st in settings]
        sink = a.rows.open("w") if a.rows else None
        with ProcessPoolExecutor(a.workers) as ex:
            for row in ex.map(one, jobs):
                rows.append(row)
                if sink:
                    sink.write(json.dumps(row) + "\n")
                    sink.flush()
    summary = summarize(rows, settings)
    text = (
        f"{a.runs} fault-free 60-s JSBSim runs per setting (seeds {a.seed0}..{a.seed0 + a.runs - 1}), "
        "light turbulence, campaign_200 sensor noise, the default controller otherwise.\n\n"
        + table(summary)
        + "\n"
    )
    print(text)
    if a.out:
        a.out.write_text(
            "# nz violation / tracking trade-off\n\nGenerated by "
            f"`python examples/tradeoff.py --runs {a.runs} --out {a.out}` (method: its docstring).\n\n"
            f"![trade-off]({a.out.stem}.png)\n\n" + text
        )
        a.out.with_suffix(".json").write_text(json.dumps(summary, indent=1) + "\n")
        figure(summary, a.out.with_suffix(".png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
