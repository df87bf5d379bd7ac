"""The sequential tests' false-alarm budget: the split and both thresholds (issue 8).

The detector's two sequential tests, the pair test (pair difference, k = 0.578) and the
mismatch-corrected pair-mean test (k = 1), share 0.01 false alarms per flight hour. The
split and both h are derived here the same way (session-7 fix of the session-6 review,
which found them counted twice):

1. **Split.** :func:`ftmpc.fault_detection.budget_split` (minimum of the summed relative
   delays): 0.515 of the budget to the pair test; shipped 0.005/h each.
2. **h per test** = the larger of (a) Siegmund's law at its share (white-noise ARL0 of
   ``4 x 3600 / (B_i Ts)`` samples per one-sided statistic) and (b) the quantile at the
   run-level budget ``p = B_i x 60 s / 3600 / 2 pairs`` of a Gumbel law fitted to the
   statistic's per-pair-run peaks on the fault-free **calibration set** of
   ``examples/campaign_calibration.toml`` (the cases ``holdout_split(spec, 100, 0.3)``
   does not hold out; never validation, soak or test scenarios), rounded up to 0.1.
   The pair test's k is re-derived at its share (:func:`ftmpc.fault_detection.cusum_design`).
3. **Replay.** The pair test's statistic does not depend on any threshold
   (:func:`ftmpc.fault_detection.pair_cusum_peaks`). The pair-mean test's does: its
   identification freezes while either sequential statistic is above half its h, so it is
   replayed with the detector *as shipped* (every test and threshold in place,
   :func:`ftmpc.fault_detection.pair_mean_peaks`) and h is the fixed point
   ``h = max(Siegmund, Gumbel(peaks replayed with h))``. The session-6 replay set every
   threshold to 1e300, which also disabled the freeze: shown beside, for the bias.
4. **Held-out check**: the 30 held-out runs, replayed with the shipped settings: peaks,
   and the count above h against the budget's expectation.

Usage::

    python examples/mean_test_calibration.py > examples/false_alarm_budget.md
    python examples/mean_test_calibration.py --cache DIR   # reuse/record the runs' series
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
from scipy import stats

from aircraft.parameters import SURFACES
from ftmpc.campaign.calibration import holdout_split
from ftmpc.campaign.cases import case_at
from ftmpc.campaign.run import make_runner
from ftmpc.campaign.spec import load_campaign
from ftmpc.controller import ControllerConfig, _apply_design
from ftmpc.fault_detection import (
    DEFAULT_FALSE_ALARM_BUDGET_PER_HOUR,
    FaultDetectionConfig,
    _bisect,
    budget_split,
    cusum_design,
    pair_cusum_peaks,
    pair_mean_peaks,
    siegmund_arl,
)

HERE = Path(__file__).resolve().parent
TS = 0.04
RUN_S = 60.0


def series_of(spec, idx: list[int], cache: Path | None, name: str) -> list[tuple[np.ndarray, ...]]:
    """(residuals, measured positions, commands) per run, JSBSim (cached if asked)."""
    f = None if cache is None else cache / f"{name}.pkl"
    if f is not None and f.exists():
        runs = pickle.load(f.open("rb"))
    else:
        runner = make_runner()
        runs = {}
        for i in idx:
            r = runner.run(case_at(spec, i), "jsbsim")
            runs[i] = (r.series, r.events)
        if f is not None:
            f.parent.mkdir(parents=True, exist_ok=True)
            pickle.dump(runs, f.open("wb"))
    out = []
    for i in idx:
        s, events = runs[i]
        assert not [e for e in events if e.kind == "detected"], f"case {i}: a fault-free run alarmed"
        out.append(
            tuple(
                s[[f"{c}_{x}" for x in SURFACES]].to_numpy(dtype=float)
                for c in ("residual", "pos_meas", "cmd")
            )
        )
    return out


def siegmund_h(k: float, share: float) -> float:
    arl0 = 4 * 3600.0 / (share * TS)
    return _bisect(lambda h: siegmund_arl(-k, h) - arl0, 0.0, 1e4)


def gumbel_h(peaks: np.ndarray, share: float) -> tuple[float, float, float]:
    loc, scale = stats.gumbel_r.fit(peaks)
    p_run = share * RUN_S / 3600.0 / 2.0
    return float(stats.gumbel_r.isf(p_run, loc, scale)), float(loc), float(scale)


def up(x: float) -> float:
    return math.ceil(10.0 * x - 1e-9) / 10.0


def mean_peaks(runs, cfg: FaultDetectionConfig) -> np.ndarray:
    return np.array([pk for E, Y, U in runs for pk in pair_mean_peaks(E, Y, U, cfg)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None, help="directory for the runs' series")
    args = ap.parse_args(argv)
    spec = load_campaign(HERE / "campaign_calibration.toml")
    cal_idx, ho_idx = holdout_split(spec, int(spec.cases or 100), 0.3)
    cal = series_of(spec, cal_idx, args.cache, "cal")
    B = DEFAULT_FALSE_ALARM_BUDGET_PER_HOUR
    f_opt = budget_split(B)
    share = 0.5 * B
    base = _apply_design(ControllerConfig()).fault_detection
    d = cusum_design(share)
    k1 = round(d.drift, 3)
    h1_s = siegmund_h(k1, share)
    cfg1 = dataclasses.replace(base, cusum_drift=k1)
    p1 = np.array([pk for E, Y, _ in cal for pk in pair_cusum_peaks(E, Y, cfg1)])
    h1_g, loc1, sc1 = gumbel_h(p1, share)
    h1 = up(max(h1_s, h1_g))
    k2 = base.mean_drift
    h2_s = siegmund_h(k2, share)
    cfg2 = dataclasses.replace(cfg1, cusum_threshold=(h1,) * 4)
    h2 = up(h2_s)
    rows = []
    for _ in range(6):  # fixed point h = max(Siegmund, Gumbel(peaks replayed with h))
        p2 = mean_peaks(cal, dataclasses.replace(cfg2, mean_threshold=(h2, h2)))
        h2_g, loc2, sc2 = gumbel_h(p2, share)
        rows.append((h2, float(np.median(p2)), float(p2.max()), loc2, sc2, h2_g))
        new = up(max(h2_s, h2_g))
        if new == h2:
            break
        h2 = new
    biased = mean_peaks(
        cal,
        dataclasses.replace(
            cfg2,
            thresholds_deg=(1e300,) * 4,
            cusum_threshold=(1e300,) * 4,
            mean_threshold=(1e300, 1e300),
            redundancy_check=False,
            partner_check=False,
        ),
    )
    hb_g, locb, scb = gumbel_h(biased, share)

    print("# Sequential tests: the false-alarm budget split and both thresholds\n")
    print(
        f"`python examples/mean_test_calibration.py`: {len(cal)} fault-free calibration-set runs of "
        f"`examples/campaign_calibration.toml` (60 s, JSBSim, light turbulence, 0.02-deg position noise), "
        f"{len(ho_idx)} held out.\n"
    )
    print(
        f"**Split** of {B}/h (`budget_split`, minimum of ln D1 + ln D2): pair test {f_opt:.3f}; "
        f"shipped 0.5 / 0.5, {share:g}/h each.\n"
    )
    print(
        "| test | k | Siegmund h at its share | Gumbel on calibration peaks: loc / scale / quantile "
        "| peaks median / max | shipped h |"
    )
    print("|---|---|---|---|---|---|")
    print(
        f"| pair (difference) | {k1:g} | {h1_s:.2f} | {loc1:.3f} / {sc1:.4f} / {h1_g:.2f} | "
        f"{np.median(p1):.2f} / {p1.max():.2f} | **{h1:g}** |"
    )
    last = rows[-1]
    print(
        f"| pair mean | {k2:g} | {h2_s:.2f} | {last[3]:.3f} / {last[4]:.4f} / {last[5]:.2f} | "
        f"{last[1]:.2f} / {last[2]:.2f} | **{h2:g}** |"
    )
    print("\nPair-mean test, fixed-point iteration (replayed with the detector as shipped, freeze at h/2):\n")
    print("| h replayed | peaks median | max | Gumbel loc | scale | quantile |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]:g} | {r[1]:.2f} | {r[2]:.2f} | {r[3]:.3f} | {r[4]:.4f} | {r[5]:.2f} |")
    print(
        "\nThe session-6 replay (every threshold 1e300, so no freeze): "
        f"peaks median {np.median(biased):.2f}, "
        f"max {biased.max():.2f}, Gumbel loc {locb:.3f} scale {scb:.4f}, quantile at {share:g}/h {hb_g:.2f} "
        f"(biased low by {last[5] - hb_g:+.2f})."
    )
    # budget actually spent by each test's own laws at the shipped h
    for name, k, h, loc, sc in (("pair", k1, h1, loc1, sc1), ("pair mean", k2, h2, last[3], last[4])):
        s_rate = 4 * 3600.0 / (siegmund_arl(-k, h) * TS)
        g_rate = float(stats.gumbel_r.sf(h, loc, sc)) * 2 * 3600.0 / RUN_S
        print(
            f"\n{name}: at h = {h:g} Siegmund's law spends {s_rate:.5f}/h, "
            f"the fitted Gumbel law {g_rate:.5f}/h."
        )
    ho = series_of(spec, ho_idx, args.cache, "ho")
    final = dataclasses.replace(cfg2, mean_threshold=(h2, h2))
    hp1 = np.array([pk for E, Y, _ in ho for pk in pair_cusum_peaks(E, Y, final)])
    hp2 = mean_peaks(ho, final)
    exp = share * len(ho) * RUN_S / 3600.0
    print(
        f"\n**Held-out check** ({len(ho)} runs, {len(ho) * RUN_S / 3600.0:.2f} h; "
        f"expected alarms per test at its share {exp:.4f}): "
        f"pair test peaks median {np.median(hp1):.2f} max {hp1.max():.2f}, "
        f"{int((hp1 > h1).sum())} above h = {h1:g}; pair-mean test peaks median {np.median(hp2):.2f} "
        f"max {hp2.max():.2f}, {int((hp2 > h2).sum())} above h = {h2:g}."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
