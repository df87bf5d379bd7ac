"""The mismatch-corrected pair-mean test: fault-free residual law before/after, and h (issue 8).

On the fault-free calibration set of ``examples/campaign_calibration.toml`` only (the
cases ``holdout_split(spec, 100, 0.3)`` does not hold out; never validation or soak cases),
re-run on JSBSim through the campaign's case builder:

1. **Before / after.** Per pair the mean simulation error ``s = (s_a + s_b)/2`` (the
   residual whitened by the nominal observer's feedback, :mod:`ftmpc.mismatch_id`):
   before = ``s / std(s)``; after = the on-line innovation ``z = (s - θᵀφ) / sd`` of the
   identification from a zero prior (exactly what ``FaultDetector._mean_test`` computes).
   Std, lag-1 correlation and the |z| quantiles 0.999 / 0.9999 / max (Gaussian: 3.29 /
   3.89 / ~4.4 for ~10^5 samples).
2. **h.** The statistic max(S⁺, S⁻) per pair replayed with the default controller's FD
   settings (``FaultDetector`` itself, nobody supervised: exact for a fault-free run),
   its per-pair-run peaks, a Gumbel law fitted to them and its quantile at the run-level
   budget ``p = B_mean x 60 s / 3600 / 2 pairs``, ``B_mean`` the share of the 0.01/h
   budget the pair test (h = 14.4, k = 0.565) leaves; beside Siegmund's h for the same
   share (:data:`ftmpc.fault_detection.DEFAULT_MEAN_THRESHOLD` takes the larger).

Usage::

    python examples/mean_test_calibration.py --runs 70 > out/mean_test_calibration.md
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
from scipy import stats

from aircraft.parameters import SURFACES
from ftmpc.campaign.calibration import holdout_split
from ftmpc.campaign.cases import case_at
from ftmpc.campaign.run import make_runner
from ftmpc.campaign.spec import load_campaign
from ftmpc.controller import ControllerConfig, _apply_design
from ftmpc.fault_detection import FaultDetector, _bisect, siegmund_arl
from ftmpc.mismatch_id import PairMismatchIdentifier

HERE = Path(__file__).resolve().parent
TS = 0.04
PAIRS = ((0, 1), (2, 3))


def pair_traces(series, cfg) -> tuple[list[np.ndarray], list[np.ndarray], tuple[float, float]]:
    """Per pair (raw s, online z) and the peaks of max(S+, S-) of a recorded run."""
    E = series[[f"residual_{x}" for x in SURFACES]].to_numpy()
    Y = series[[f"pos_meas_{x}" for x in SURFACES]].to_numpy()
    U = series[[f"cmd_{x}" for x in SURFACES]].to_numpy()
    det = FaultDetector(
        dataclasses.replace(
            cfg,
            thresholds_deg=(1e300,) * 4,
            redundancy_check=False,
            partner_check=False,
            cusum_threshold=(1e300,) * 4,
            mean_threshold=(1e300, 1e300),
        )
    )
    obs = cfg.cusum_observer
    m = cfg.mismatch_id.n_taps
    ids = [PairMismatchIdentifier(cfg.mismatch_id) for _ in PAIRS]
    eps = np.zeros((4, 3))
    hist = np.zeros((4, m + 1))
    raw: list[list[float]] = [[], []]
    zs: list[list[float]] = [[], []]
    peaks = [0.0, 0.0]
    sw = cfg.cusum_sigma_deg[0] / math.sqrt(2.0)
    for t in range(len(E)):
        u = U[t - 1] if t > 0 else U[0]  # the command held over the period the residual saw
        det.update(E[t], measured_deg=Y[t], command_deg=u)
        hist[:, :-1] = hist[:, 1:]
        hist[:, -1] = u if t > 0 else U[0]
        dphi = hist[:, :0:-1] - hist[:, -2::-1]
        for q, (a, b) in enumerate(PAIRS):
            Phi = np.asarray(obs[q][:9]).reshape(3, 3)
            L = np.asarray(obs[q][9:])
            s = 0.5 * (E[t, a] + eps[a, 0] + E[t, b] + eps[b, 0])
            for i in (a, b):
                eps[i] = Phi @ (eps[i] + L * E[t, i])
            phi = 0.5 * (dphi[a] + dphi[b])
            pred, sd = ids[q].predict(phi, sw)
            v = s - pred
            if t >= cfg.n_eval:  # the FD decides on full windows only
                raw[q].append(s)
                zs[q].append(v / sd)
                if (
                    abs(v / sd) <= cfg.mean_freeze_sigma
                    and max(det.state.mean[q]) <= 0.5 * cfg.mean_threshold[q]
                ):
                    ids[q].learn(phi, v, sd)
            peaks[q] = max(peaks[q], *det.state.mean[q])
    return [np.array(x) for x in raw], [np.array(x) for x in zs], (peaks[0], peaks[1])


def law(x: np.ndarray, normalize: bool) -> str:
    z = x / x.std() if normalize else x
    a = np.abs(z)
    r1 = np.corrcoef(z[:-1], z[1:])[0, 1]
    q = np.quantile(a, [0.999, 0.9999])
    return f"{z.std():.3f} | {r1:+.2f} | {q[0]:.2f} / {q[1]:.2f} / {a.max():.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=70, help="calibration-set runs (not held out)")
    args = ap.parse_args(argv)
    spec = load_campaign(HERE / "campaign_calibration.toml")
    cal, _ = holdout_split(spec, int(spec.cases or 100), 0.3)
    idx = sorted(cal)[: args.runs]
    cfg = _apply_design(ControllerConfig()).fault_detection
    runner = make_runner()
    raws: list[list[np.ndarray]] = [[], []]
    zss: list[list[np.ndarray]] = [[], []]
    peaks = []
    for i in idx:
        raw, zs, pk = pair_traces(runner.run(case_at(spec, i), "jsbsim").series, cfg)
        for q in (0, 1):
            raws[q].append(raw[q])
            zss[q].append(zs[q])
        peaks.extend(pk)
    print(f"# Pair-mean test: calibration ({len(idx)} fault-free calibration-set runs)\n")
    print("| pair | signal | std | lag-1 corr. | abs quantiles 0.999 / 0.9999 / max [std] |")
    print("|---|---|---|---|---|")
    for q, name in enumerate(("inner", "outer")):
        r = np.concatenate(raws[q])
        z = np.concatenate(zss[q])
        print(f"| {name} | before: s (std {r.std():.4f} deg) | " + law(r, True) + " |")
        print(
            f"| {name} | after: z (on-line, σ_w = {cfg.cusum_sigma_deg[0] / math.sqrt(2):.4f} deg) | "
            + law(z, False)
            + " |"
        )
    p = np.array(peaks)
    used = 4 * 3600.0 / (siegmund_arl(-cfg.cusum_drift, cfg.cusum_threshold[0]) * TS)
    share = 0.01 - used
    arl0 = 4 * 3600.0 / (share * TS)
    k = cfg.mean_drift
    h_s = _bisect(lambda h: siegmund_arl(-k, h) - arl0, 0.0, 1e4)
    loc, scale = stats.gumbel_r.fit(p)
    p_run = share * 60.0 / 3600.0 / 2.0
    h_g = float(stats.gumbel_r.isf(p_run, loc, scale))
    print(
        f"\nPeaks of max(S+, S-) per pair-run (k = {k:g}): n {len(p)}, median {np.median(p):.2f}, "
        f"max {p.max():.2f}; Gumbel loc {loc:.3f} scale {scale:.4f}.\n"
        f"Budget: the pair test takes {used:.5f}/h, this test's share {share:.5f}/h "
        f"(ARL0 {arl0:.3g} samples per one-sided statistic): Siegmund h = {h_s:.2f}; "
        f"Gumbel quantile at p = {p_run:.3g} per pair-run: h = {h_g:.2f}; shipped "
        f"{cfg.mean_threshold[0]:g}."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
