"""Could a cross-pair sequential statistic close the symmetric-pair tail? (issue 8, offline)

The shipped sequential test (``FaultDetectionConfig.cusum_check``) is blind to a symmetric
pair fault: both surfaces of the pair jam alike and their difference carries nothing. The
cheapest statistic that sees such a fault compares the pairs: the inner-pair mean residual
minus the outer-pair mean residual,

    c(k) = (e_li + e_ri) / 2 - (e_lo + e_ro) / 2        [deg]

normalized by its fault-free std ``s_c`` and run through Page's two-sided CUSUM with drift
``k`` [s_c per sample]. Unlike the pair difference, inner and outer actuators differ (and so
do their models), so c carries the model mismatch, not only the sensor noise: its false-
alarm law must be measured. Here:

1. on the fault-free calibration campaign (``examples/campaign_calibration.toml`` only):
   ``s_c``, lag-1 correlation and tail quantiles of ``c/s_c``, and per run the CUSUM peak;
   the threshold ``h`` = the quantile of a Gumbel law fitted to the per-run peaks at the
   run-level budget ``0.01/h x 60 s / 3600 / 3`` (the 0.01/h budget split over the two
   pair statistics and this one, as the shipped test's calibration does);
2. on validation cases (re-run on JSBSim through the campaign case builder): the first time
   after the onset at which the statistic, replayed on the run's recorded residuals, would
   have crossed ``h``, against the project's detection. The replay is exact up to the
   run's first detection (until the first flag the closed loop does not depend on the FD),
   so a crossing is only counted if it comes before the run's first detection.

Usage::

    python examples/detection_floor_cross.py --calibration-runs 45 --cases 125,313 > out.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from aircraft.parameters import SURFACES
from ftmpc.campaign.cases import case_at
from ftmpc.campaign.run import make_runner
from ftmpc.campaign.spec import load_campaign
from ftmpc.results import RunResult
from ftmpc.scoring import score_surfaces

HERE = Path(__file__).resolve().parent
N_EVAL = 10
RUN_BUDGET = 0.01 * 60.0 / 3600.0 / 3.0


def cross_residual(r: RunResult) -> np.ndarray:
    """c(k) [deg] of a run (module docstring)."""
    e = r.series[[f"residual_{x}" for x in SURFACES]].to_numpy()
    return (e[:, 0] + e[:, 1]) / 2 - (e[:, 2] + e[:, 3]) / 2


def cusum(z: np.ndarray, k: float) -> np.ndarray:
    """Two-sided Page CUSUM max(S+, S-) of ``z`` with drift ``k`` (reset at 0)."""
    sp = sm = 0.0
    out = np.empty(len(z))
    for i, x in enumerate(z):
        sp = max(0.0, sp + x - k)
        sm = max(0.0, sm - x - k)
        out[i] = max(sp, sm)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calibration-runs", type=int, default=45)
    ap.add_argument("--cases", type=str, required=True, help="comma-separated validation case indices")
    ap.add_argument("--drifts", type=str, default="0.565,1,2,3")
    args = ap.parse_args(argv)
    drifts = [float(x) for x in args.drifts.split(",")]
    runner = make_runner()
    cal_spec = load_campaign(HERE / "campaign_calibration.toml")
    cs = [
        cross_residual(runner.run(case_at(cal_spec, i), "jsbsim"))[N_EVAL:]
        for i in range(args.calibration_runs)
    ]
    allc = np.concatenate(cs)
    s_c = float(allc.std())
    z = allc / s_c
    print(f"# Cross-pair sequential statistic: calibration ({args.calibration_runs} fault-free runs)\n")
    print(
        f"s_c = {s_c:.4f} deg (sensor noise alone: 0.0200), lag-1 correlation "
        f"{np.corrcoef(allc[:-1], allc[1:])[0, 1]:+.3f}; |c|/s_c quantiles 0.99 / 0.999 / 0.9999 / max: "
        + " / ".join(f"{np.quantile(np.abs(z), q):.2f}" for q in (0.99, 0.999, 0.9999))
        + f" / {np.abs(z).max():.2f} (Gaussian: 2.58 / 3.29 / 3.89 / ~4.3 for {len(z)} samples)\n"
    )
    print("| drift k [s_c] | per-run peak median / max | h (Gumbel, 0.01/h split over 3) |")
    print("|---|---|---|")
    h: dict[float, float] = {}
    for k in drifts:
        peaks = np.array([cusum(c / s_c, k).max() for c in cs])
        loc, scale = stats.gumbel_r.fit(peaks)
        h[k] = float(stats.gumbel_r.isf(RUN_BUDGET, loc, scale))
        print(f"| {k:g} | {np.median(peaks):.1f} / {peaks.max():.1f} | {h[k]:.1f} |")
    spec = load_campaign(HERE / "campaign_validation.toml")
    print("\n## Validation cases: would the statistic have crossed h before the run's first detection?\n")
    head = " | ".join(f"k={k:g}: crossing [s] / peak" for k in drifts)
    print(f"| case | grouping | faulted surfaces | first detection from onset [s] | {head} |")
    print("|---|---|---|---|" + "---|" * len(drifts))
    for i in (int(x) for x in args.cases.split(",")):
        case = case_at(spec, i)
        r = runner.run(case, "jsbsim")
        t = r.series.index.to_numpy()
        t0 = min(f["t_start_s"] for f in r.meta["faults"])
        t_det = min(e.t for e in r.events if e.kind == "detected")
        rows = score_surfaces(r)
        z_run = cross_residual(r) / s_c
        cells = []
        for k in drifts:
            st = cusum(z_run, k)
            win = (t >= t0 - 1e-9) & (t < t_det + 1e-9)
            above = np.flatnonzero(win & (st >= h[k]))
            cross = "-" if not above.size else f"{t[above[0]] - t0:.2f}"
            cells.append(f"{cross} / {st[win].max():.1f}")
        label = case.as_dict()["surfaces_label"]
        faulted = "+".join(str(x["surface"]) for x in rows)
        print(f"| {i} | {label} | {faulted} | {t_det - t0:.2f} | " + " | ".join(cells) + " |")
        sys.stdout.flush()
    print(
        "\nA crossing before the first detection would be a faster detection (the replay is "
        "exact until then); '-' = none before the first detection; peak = the statistic's "
        "largest value between the onset and the first detection."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
