"""Fault-free scan behind ``docs/false_alarm_5005.md`` (issue 8): alarms, rate-limited command
reversals and the closest approach to each FD test, per seed, one JSON line per run.

    python examples/false_alarm_scan.py OUT.jsonl --seeds 5000 5400 [--turbulence light]
        [--paper-rows]

Each run is ``ftmpc run fault-free --turbulence LEVEL --sensor-noise --seed S`` (JSBSim,
campaign_200's sensor noise). ``--paper-rows``: the nz rows of (7d) on every stage
(``MPCConfig.nz_rows_after_inverse_response=False``, the QP before session 6).

Per run: ``reversals`` = steps whose command change and the previous one both exceed
1.2 deg (3/4 of the inner rate step) with opposite signs on some surface; ``near_limit_steps``
= command changes above 0.95 of the 1.6-deg rate step; ``red_max`` = the largest
``J_i / (4 max_j J_j)`` of the redundancy check (other pair, ``J_i >= 0.025`` deg) before the
first detection, full windows only (>= 1 would flag); ``thr_max`` = largest ``J_i / J_i^th``;
``cusum_max`` = largest sequential-test statistic (threshold h = 14.6).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from aircraft.parameters import SURFACES
from ftmpc import metrics
from ftmpc.closed_loop import run_scenario
from ftmpc.controller import ControllerConfig
from ftmpc.environments import in_environment
from ftmpc.scenarios import get_scenario


def scan_one(seed: int, turbulence: str, config: ControllerConfig | None) -> dict[str, object]:
    """One run's record (module docstring)."""
    t0 = time.time()
    scenario = in_environment(get_scenario("fault-free"), turbulence=turbulence, sensor_noise=True, seed=seed)
    r = run_scenario(scenario, config=config)
    det = [e for e in r.events if e.kind == "detected"]
    cmds = np.column_stack([r.series[f"cmd_{x}"].to_numpy() for x in SURFACES])
    dc = np.diff(cmds, axis=0)
    big = np.abs(dc) > 1.2
    rev = (big[1:] & big[:-1] & (np.sign(dc[1:]) != np.sign(dc[:-1]))).any(axis=1)
    near = (np.abs(dc) > 1.6 * 0.95).any(axis=1)
    J = np.column_stack([r.series[f"J_{x}"].to_numpy() for x in SURFACES])
    t = r.series.index.to_numpy()
    t_end = det[0].t - 1e-9 if det else np.inf
    ok = (np.arange(len(J)) >= 10) & (t < t_end)
    Jo = J[ok]
    th = np.array(r.meta["thresholds_deg"])
    inner_bar = 4.0 * Jo[:, 2:].max(axis=1)
    outer_bar = 4.0 * Jo[:, :2].max(axis=1)
    red = np.column_stack([Jo[:, :2] / inner_bar[:, None], Jo[:, 2:] / outer_bar[:, None]])
    red[Jo < 0.025] = 0.0
    cus = np.column_stack([r.series["cusum_inner"].to_numpy(), r.series["cusum_outer"].to_numpy()])[ok]
    return {
        "seed": seed,
        "turbulence": turbulence,
        "n_det": len(det),
        "det": [[round(e.t, 2), e.surface, e.detail.split()[0]] for e in det],
        "reversals": int(rev.sum()),
        "near_limit_steps": int(near.sum()),
        "red_max": float(red.max()),
        "thr_max": float((Jo / th).max()),
        "cusum_max": float(np.nanmax(cus)),
        "nz_out": metrics.nz_time_outside_s(r),
        "nz_viol": metrics.nz_violation_max_g(r),
        "rmse": metrics.tracking_rmse_g(r),
        "wall": round(time.time() - t0, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", help="JSON-lines file (appended)")
    ap.add_argument("--seeds", nargs=2, type=int, required=True, metavar=("FIRST", "STOP"))
    ap.add_argument("--turbulence", default="light")
    ap.add_argument("--paper-rows", action="store_true", help="nz rows on every stage (before session 6)")
    a = ap.parse_args()
    config = None
    if a.paper_rows:
        c = ControllerConfig()
        config = dataclasses.replace(c, mpc=dataclasses.replace(c.mpc, nz_rows_after_inverse_response=False))
    with open(a.out, "a") as f:
        for s in range(*a.seeds):
            f.write(json.dumps(scan_one(s, a.turbulence, config)) + "\n")
            f.flush()


if __name__ == "__main__":
    main()
