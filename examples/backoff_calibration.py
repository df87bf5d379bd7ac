"""Calibration of the chance-constrained nz back-off on JSBSim (issue 9, item 3).

Fault-free 60-s runs of the paper's doublets (+-0.3 g at 0.04 s: beyond the limits; +-0.1 g
at 30.04 s) in light turbulence with campaign_200's sensor noise, one turbulence/noise seed
per run, for each violation probability ``p`` (``MPCConfig.nz_violation_probability``).
Per setting:

* measured fraction of samples outside [0.8, 1.2] g *while the backed-off bound is active*
  (the clipped reference beyond the backed-off steady bound ``nz_max - m - b_s`` (or below
  ``nz_min + m + b_s``), at least ``PLATEAU_SETTLE_S`` after a reference step), pooled over the
  runs, with a Wilson 95 % interval, against the designed ``p`` (calibrated: within
  [0.5 p, 2 p]);
* plateau error vs design, p95 over all plateaus: achieved mean nz minus
  ``min(target, limit - b)`` (``b`` the run's mean steady back-off ``z σ_s`` on the plateau);
* absolute tracking RMSE (vs the limit-clipped reference), median over runs; peak violation
  p95; time outside.

    python examples/backoff_calibration.py --runs 50 --workers 2 --out examples/backoff_calibration.md
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from aircraft.parameters import CONTROL_PERIOD_S
from ftmpc import metrics
from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.control.mpc import MPCConfig
from ftmpc.controller import ControllerConfig, ControllerOutput, FaultTolerantController
from ftmpc.environments import in_environment
from ftmpc.scenarios import get_scenario
from trim import linearize

PROBABILITIES: tuple[float | None, ...] = (None, 0.01, 0.03, 0.10)


class Recording:
    """The FD-MPC with the MPC's steady nz interval, back-off and nz_s in the telemetry."""

    def __init__(self, ctl: FaultTolerantController) -> None:
        self.ctl = ctl

    def step(self, measurement: Any, nu_g: float) -> ControllerOutput:
        out = self.ctl.step(measurement, nu_g)
        st = self.ctl.last_step
        assert st is not None
        b = st.nz_backoff_g
        out.telemetry["nz_s_lo_g"], out.telemetry["nz_s_hi_g"] = st.steady_nz_bounds_g
        out.telemetry["backoff_N_g"] = st.steady_nz_backoff_g
        out.telemetry["backoff_1_g"] = float(b[0]) if len(b) else 0.0
        return out


def one(job: tuple[float | None, int]) -> dict[str, Any]:
    p, seed = job
    sc = in_environment(get_scenario("fault-free"), turbulence="light", sensor_noise=True, seed=seed)
    model = linearize(sc.flight_point)
    cfg = controller_config_for(sc, ControllerConfig(mpc=MPCConfig(nz_violation_probability=p)))
    ctl = Recording(FaultTolerantController(model, cfg))
    r = simulate(scenario=sc, plant=make_plant("jsbsim", sc, model), controller=ctl, meta={})
    s = r.series
    lo, hi = metrics.nz_limits(r)
    ref = s["nz_ref"].to_numpy()
    clipped = np.clip(ref, lo, hi)
    nz = s["nz_true"].to_numpy()
    t = s.index.to_numpy()
    # time since the reference last changed
    last = np.zeros_like(t)
    for k in range(1, len(t)):
        last[k] = t[k] if ref[k] != ref[k - 1] else last[k - 1]
    settled = t - last >= metrics.PLATEAU_SETTLE_S
    s_lo, s_hi = s["nz_s_lo_g"].to_numpy(), s["nz_s_hi_g"].to_numpy()
    bN = s["backoff_N_g"].to_numpy()
    active = settled & ((clipped > s_hi + 1e-9) | (clipped < s_lo - 1e-9))
    outside = (nz > hi) | (nz < lo)
    plats = []
    for pl in metrics.plateaus(r):
        win = (t >= pl["t_start_s"] + metrics.PLATEAU_SETTLE_S) & (t <= pl["t_end_s"])
        b = float(np.mean(bN[win])) if win.any() else 0.0
        design = float(np.clip(pl["clipped_g"], lo + b, hi - b))
        plats.append(
            {**pl, "backoff_g": b, "design_bN_g": design, "err_vs_design_g": pl["achieved_g"] - design}
        )
    k5 = round(5.0 / CONTROL_PERIOD_S)
    return {
        "p": p,
        "seed": seed,
        "active": int(active.sum()),
        "outside_active": int((outside & active).sum()),
        "outside_all": float(outside.mean()),
        "tracking_abs": metrics.tracking_rmse_g(r),
        "violation": metrics.nz_violation_max_g(r),
        "time_outside_s": metrics.nz_time_outside_s(r),
        "plateaus": plats,
        "bN_mean": float(np.mean(bN[k5:])),
        "b1_mean": float(np.mean(s["backoff_1_g"].to_numpy()[k5:])),
        "false_alarm": any(e.kind == "detected" for e in r.events),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--probabilities", type=float, nargs="*", default=None)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    probs: tuple[float | None, ...] = PROBABILITIES if a.probabilities is None else (None, *a.probabilities)
    jobs = [(p, a.seed0 + i) for p in probs for i in range(a.runs)]
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(one, jobs))
    lines = [
        "| p (design) | z | steady back-off mean [g] | samples active | outside while active [95 % CI] "
        "| in [0.5p, 2p] | plateau err vs design p95 [g] | abs. tracking RMSE p50 [g] "
        "| peak violation p95 [g] | outside, all samples | runs with a detection |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in probs:
        rs = [r for r in rows if r["p"] == p]
        n_act = sum(r["active"] for r in rs)
        n_out = sum(r["outside_active"] for r in rs)
        frac = n_out / n_act if n_act else math.nan
        ci = binomtest(n_out, n_act).proportion_ci(0.95, method="wilson") if n_act else None
        errs = [abs(pl["err_vs_design_g"]) for r in rs for pl in r["plateaus"]]
        ok = "-" if p is None else ("yes" if 0.5 * p <= frac <= 2 * p else "no")
        from scipy.stats import norm

        lines.append(
            f"| {'off' if p is None else f'{p:.2f}'} | {'-' if p is None else f'{norm.ppf(1 - p):.2f}'} "
            f"| {np.mean([r['bN_mean'] for r in rs]):.3f} | {n_act} "
            f"| {frac:.3f} [{ci.low:.3f}, {ci.high:.3f}] | {ok} "
            if ci
            else f"| {frac} | {ok} "
        )
        lines[-1] += (
            f"| {np.percentile(errs, 95):.3f} | {np.median([r['tracking_abs'] for r in rs]):.3f} "
            f"| {np.percentile([r['violation'] for r in rs], 95):.3f} "
            f"| {np.mean([r['outside_all'] for r in rs]):.3f} "
            f"| {sum(r['false_alarm'] for r in rs)} / {len(rs)} |"
        )
    text = (
        f"{a.runs} fault-free 60-s JSBSim runs per setting (seeds {a.seed0}..{a.seed0 + a.runs - 1}), "
        "light turbulence, campaign_200 sensor noise, the branch's default controller otherwise.\n\n"
        + "\n".join(lines)
        + "\n"
    )
    print(text)
    if a.out:
        a.out.write_text(
            "# Chance-constrained nz back-off: calibration\n\nGenerated by "
            "`python examples/backoff_calibration.py` (method: its docstring, "
            "ftmpc/control/mpc/backoff.py).\n\n" + text
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
