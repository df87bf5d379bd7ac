"""Offline replay of the issue-8 detection rules on saved JSBSim runs of the validation
campaign (``ftmpc campaign examples/campaign_validation.toml --case I --out DIR``).

Until the first flag of a run the closed loop does not depend on how the FD decides, so
the rules can be compared on one run's recorded residuals and J:

* **partner check** (``FaultDetector._partner``): at the first step where the pair's
  divergence ``D`` (RMS of ``(e_a - e_b)/sqrt(2)`` over the window) passes the noise floor,
  which surface the old rule (larger J) and the shipped rule (larger J, once
  ``J_i^2 - J_p^2 >= D^2``) flag, and the attribution statistic ``(J_i^2 - J_p^2)/D^2``;
* **one-comparator redundancy** (``redundancy_min_comparators``): while exactly one
  surface of the other pair is supervised, the largest ``J_i / J_comparator`` of a healthy
  monitoring surface above the floor (the old rule flagged at 4);
* **detection delay** from the physical onset and from the engagement
  (:func:`ftmpc.scoring.engagement_time`).

Usage::

    python examples/campaign_validation_replay.py DIR [DIR ...] > replay.md
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from ftmpc.results import RunResult
from ftmpc.scoring import score_surfaces

N_EVAL = 10
FLOOR_DEG = 0.0597202  # redundancy_floor_deg at 0.02 deg position noise (detection events)
RATIO = 4.0
PAIRS = (("li", "ri"), ("lo", "ro"))


def partner_events(r: RunResult) -> list[dict[str, Any]]:
    s = r.series
    t = s.index.to_numpy()
    faults = {f["surface"]: f for f in r.meta.get("faults", [])}
    dets = sorted(e.t for e in r.events if e.kind == "detected")
    t_first = dets[0] if dets else math.inf
    out = []
    for a, b in PAIRS:
        ea, eb = s[f"residual_{a}"].to_numpy(), s[f"residual_{b}"].to_numpy()
        ja, jb = s[f"J_{a}"].to_numpy(), s[f"J_{b}"].to_numpy()
        d2 = np.convolve((ea - eb) ** 2, np.ones(N_EVAL), "full")[: len(ea)] / (2 * N_EVAL)
        k_old = k_new = None
        for k in range(N_EVAL, len(t)):
            if t[k] > t_first + 1e-9:
                break
            if d2[k] < FLOOR_DEG**2:
                continue
            k_old = k if k_old is None else k_old
            hi, lo = max(ja[k], jb[k]), min(ja[k], jb[k])
            if hi * hi - lo * lo >= d2[k]:
                k_new = k
                break
        if k_old is None:
            continue
        jam = [x for x in (a, b) if x in faults and t[k_old] >= faults[x]["t_start_s"] - 1e-9]
        truth = jam[0] if len(jam) == 1 else None

        def pick(
            k: int | None, a: str = a, b: str = b, ja: np.ndarray = ja, jb: np.ndarray = jb
        ) -> str | None:
            return None if k is None else (a if ja[k] > jb[k] else b)

        hi, lo = max(ja[k_old], jb[k_old]), min(ja[k_old], jb[k_old])
        out.append(
            {
                "pair": a + "/" + b,
                "jammed": "+".join(jam) or "-",
                "t_old": float(t[k_old]),
                "old": pick(k_old),
                "t_new": None if k_new is None else float(t[k_new]),
                "new": pick(k_new),
                "stat": float((hi * hi - lo * lo) / d2[k_old]),
                "old_wrong": pick(k_old) != truth,
                "new_wrong": k_new is not None and pick(k_new) != truth,
            }
        )
    return out


def one_comparator_ratios(r: RunResult) -> list[float]:
    s = r.series
    t = s.index.to_numpy()
    faults = {f["surface"]: f for f in r.meta.get("faults", [])}
    mode = {x: s[f"mode_{x}"].astype(str).to_numpy() for pair in PAIRS for x in pair}
    J = {x: s[f"J_{x}"].to_numpy() for pair in PAIRS for x in pair}
    out = []
    for pair, other in ((PAIRS[0], PAIRS[1]), (PAIRS[1], PAIRS[0])):
        sup = [mode[o] != mode[o][0] for o in other]
        one = sup[0] ^ sup[1]
        comp = np.where(sup[0], J[other[1]], J[other[0]])
        for x in pair:
            healthy = t < faults[x]["t_start_s"] if x in faults else np.ones_like(t, dtype=bool)
            m = one & healthy & (mode[x] == mode[x][0]) & (J[x] >= FLOOR_DEG)
            if m.any():
                out.append(float(np.max(J[x][m] / np.maximum(comp[m], 1e-12))))
    return out


def main(dirs: list[str]) -> None:
    events: list[dict[str, Any]] = []
    ratios: list[float] = []
    delays: list[tuple[str, dict[str, Any]]] = []
    for d in dirs:
        try:
            r = RunResult.load(d.rstrip("/") + "/jsbsim")
        except (OSError, ValueError):
            continue
        name = d.rstrip("/").split("/")[-1]
        for e in partner_events(r):
            events.append({"case": name, **e})
        ratios += one_comparator_ratios(r)
        for row in score_surfaces(r):
            if row["engaged"] and row["detected"]:
                delays.append((name, row))
    print(f"# Replay of the issue-8 FD rules on {len(dirs)} saved validation runs\n")
    print("## Partner check: first floor crossing of each pair's divergence\n")
    print("| case | pair | jammed | old rule | shipped rule | (J_i²-J_p²)/D² at the crossing |")
    print("|---|---|---|---|---|---|")
    for e in events:
        new = "waits" if e["t_new"] is None else f"{e['t_new']:.2f} s -> {e['new']}"
        print(
            f"| {e['case']} | {e['pair']} | {e['jammed']} | {e['t_old']:.2f} s -> {e['old']} | {new} "
            f"| {e['stat']:.2f} |"
        )
    st = [float(e["stat"]) for e in events if not e["old_wrong"]]
    waits = [float(e["t_new"]) - float(e["t_old"]) for e in events if e["t_new"] is not None]
    print(
        f"\n{len(events)} crossings; old rule wrong {sum(bool(e['old_wrong']) for e in events)}, "
        f"shipped rule wrong {sum(bool(e['new_wrong']) for e in events)}; "
        "the jammed surface's statistic (correct picks): "
        + (
            f"min {min(st):.2f}, median {np.median(st):.2f}, max {max(st):.2f} (bar 1; the healthy "
            f"partner reads its negative, max {-min(st):.2f})"
            if st
            else "-"
        )
        + (
            f"; the shipped rule waited {sum(w > 0 for w in waits)} time(s), at most {max(waits):.2f} s"
            if waits
            else ""
        )
        + ".\n"
    )
    print("## Redundancy with one comparator (an outer or inner surface supervised)\n")
    if ratios:
        print(
            f"{len(ratios)} surface windows; largest J_i/J_comparator of a healthy surface above the floor: "
            f"median {np.median(ratios):.2f}, max {max(ratios):.2f} (the old rule flagged at {RATIO:g}; "
            "shipped: off with one comparator).\n"
        )
    else:
        print("none in these runs.\n")
    print("## Detection delay: from the onset (metric of record) and from the engagement\n")
    on = np.array([r["detection_delay_s"] for _, r in delays])
    en = np.array([r["engaged_delay_s"] for _, r in delays])
    if len(on):
        print(
            f"{len(on)} engaged, detected surfaces: onset-referenced p50 {np.median(on):.2f} s, "
            f"p95 {np.percentile(on, 95):.2f} s, max {on.max():.2f} s; engagement-referenced p50 "
            f"{np.median(en):.2f} s, p95 {np.percentile(en, 95):.2f} s, max {en.max():.2f} s, "
            f"min {en.min():.2f} s.\n"
        )
        print(
            "| case | surface | kind | onset [s] | engaged [s] | delay from onset [s] "
            "| from engagement [s] | reason |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for name, row in sorted(delays, key=lambda x: -x[1]["detection_delay_s"]):
            if row["detection_delay_s"] > 0.8:
                print(
                    f"| {name} | {row['surface']} | {row['kind']} | {row['onset_s']:.2f} | "
                    f"{row['engagement_s']} | {row['detection_delay_s']:.2f} | {row['engaged_delay_s']:.2f} "
                    f"| {row['detection_reason']} |"
                )


if __name__ == "__main__":
    main(sys.argv[1:])
