"""The information floor of the detection delay: when could ANY test have detected each fault?

Issue 8 asks for a detection-delay p95 <= 1.0 s from the onset at a false-alarm budget of
0.01 per flight hour. This script decides whether that figure is reachable at all, per
engaged faulted surface of the validation campaign (``examples/campaign_validation.toml``),
by re-running each faulted case on JSBSim through the campaign's own case builder
(:func:`ftmpc.campaign.cases.case_at` + :class:`ftmpc.campaign.run.CaseRunner`: the same
seeds, turbulence and sensor noise, hence the campaign's very detection times, checked
against a stored ``results.parquet`` with ``--check``) and computing from the run what a
test could have known.

The signal a jam makes (exact, per surface)
-------------------------------------------
The plant's actuators are :class:`aircraft.actuator.ActuatorBank` frame for frame (the
same map as the JSBSim XML; ``tests/test_actuators.py``). Driving a healthy copy of the
bank with the run's recorded commands (held for the 4 frames of each 0.04-s step) over the
nominal travel reproduces the recorded true positions to 1e-15 deg before the onset (this
script checks it for every run: ``replay_error_deg``). After the onset it gives the
*counterfactual* position ``p0_i(k)`` the surface would have had without the fault under
the same commands; the fault's signal is ``mu_i(k) = p_i(k) - p0_i(k)`` [deg], zero until
the command asks for the jammed side. The commands themselves are taken as recorded
(including, after the first detection, the supervisor's probe: that only adds signal, see
"caveats").

Information bounds (Kullback-Leibler, nats per 0.04-s sample)
-------------------------------------------------------------
The measured position of surface i is ``y_i(k) = p_i(k - 1) + n_i(k)``, ``n_i`` white
Gaussian, std sigma = 0.02 deg, independent between surfaces and samples (the plant's
sensor model, :mod:`aircraft.sensors`; one 0.04-s delay). Both bounds ignore the delay
(optimistic by one sample) and give the test the jam's whole trajectory ``mu`` in advance
(a simple-versus-simple test: the KL between the two laws of the data is the most any test
can use; a test that must also cover unknown onset, side, size and grouping has less).

* **Oracle bound (A)**: the test knows the plant's actuators exactly (not the controller's
  10 %-off model), so the fault-free residual is the sensor noise alone. For independent
  Gaussian noise the KL of a mean shift is ``sum_i mu_i(k)^2 / (2 sigma^2)``. Any
  correlated mismatch added to the noise (covariance C + sigma^2 I) can only lower
  ``mu^T (C + sigma^2 I)^-1 mu`` below ``|mu|^2 / sigma^2``, so (A) bounds every test on the
  position channels, whatever model it uses.
* **Model bound (B)**: the test has the controller's nominal actuator model, so its own
  residual carries the model mismatch w besides the noise. Per pair, the larger of two
  mismatch structures, each white (an optimistic simplification, stated not proven):
  (i) common to the pair (identical actuators, equal commands: the pair difference cancels
  it), variance ``s_w^2`` per surface: ``KL = (|mu|^2 - s_w^2 (mu_a + mu_b)^2 /
  (sigma^2 + 2 s_w^2)) / (2 sigma^2)`` (a single jammed surface against its healthy partner
  gets ~``mu^2/(2 sigma^2) .. mu^2/(4 sigma^2)``: the pair difference with white noise of
  std sqrt(2) sigma, plus what the own residual adds); (ii) independent per surface, std
  ``s_own``: ``KL = (mu_a^2 + mu_b^2) / (2 s_own^2)`` (what a symmetric pair can use);
  plus (iii) the cross-pair statistic (inner-pair mean residual minus outer-pair mean
  residual), std ``s_cross``: ``KL = (mean mu_inner - mean mu_outer)^2 / (2 s_cross^2)``.
  ``s_own``, ``s_cross`` are the SMALLEST fault-free spreads measured on the calibration
  campaign (``examples/campaign_calibration.toml``, never on validation or soak cases):
  the RMS of the FD residual (``residual_<s>``) over a whole run (after the first N_eval
  samples), minimum over the runs and the surfaces of a class; ``s_w^2 = max(s_own^2 -
  sigma^2, 0)``. The script also reports the quietest ``--window``-sample window of any
  calibration run: it sits at the sensor noise itself (~0.02 deg), i.e. with that spread
  (B) coincides with (A), which therefore is also the "quiet flight" version of (B).
  (B) <= (A) by construction except through (iii) (never above it: B is capped by A).

The floor
---------
Lorden (1971): among all tests whose false-alarm run length is >= ARL0, the worst-case
mean delay is asymptotically ``ln(ARL0) / KL`` samples for a constant KL per sample; for
a time-varying signal the accumulated information since the onset must reach ~``ln ARL0``
(Lai 1998). The shipped budget is 0.01/h; the sequential test splits it over 4 one-sided
statistics (ARL0 = 400 h = 3.6e7 samples, ln = 17.4). Being optimistic for the detector,
the floor uses the whole budget on ONE statistic: ARL0 = 100 h = 9.0e6 samples,
``ln ARL0 = 16.01`` nats (``--nats`` to change). For each engaged faulted surface,
``t*`` = the earliest time after the onset at which the information accumulated since the
onset in the surface's own data (bound A: its own position; bound B: its pair's residuals,
its share of the cross-pair term) reaches ``ln ARL0`` (inf if never within the
run); ``t*_group`` (reported beside) pools the information of all faulted surfaces of the
case, as a test that knew the grouping in advance could (more optimistic still, and the
floor of record is given for both). The statement "t* > 1 s" then says no test at this
budget has a mean delay <= 1 s for that fault. Besides the drift-based t* the script
reports the *realized* genie detection ``t_genie``: the first time the exact
log-likelihood ratio of this very noise realization (``n = y - p`` delayed, known from
the run), summed since the onset under bound (A) over the case's faulted surfaces,
reaches ``ln ARL0``: what a genie test that knows onset and trajectory would do on this
realization.

Caveats: nz and q are not used. The direct feedthrough of one surface into nz is
0.0032 g/deg inner, 0.0025 outer (the linear model at 12,500 ft / 335 kt): a 0.1-deg jam
moves nz by 3e-4 g, 0.011 nats per sample even against the 0.002-g sensor noise alone
(1/1000 of the position channel's 12.5); the slower response through the pitch dynamics
must be told from the turbulence, whose unpredictable part is much larger (nz sample-to-
sample std 0.033 g in light turbulence, validation case 2): an assumption, not a proof;
after the project's first detection the commands carry the probe (more signal than the
manoeuvre alone: t* later than our detection is then optimistic); Lorden's bound is about
mean delay, a single realization can be luckier (t_genie shows by how much).

Usage (``--workers`` are not used: one process, run it under ``nice``; ``DIR`` is a run of
the validation campaign, ``ftmpc campaign examples/campaign_validation.toml --out DIR``)::

    python examples/detection_floor.py --limit 20 --check DIR/results.parquet
    python examples/detection_floor.py --check DIR/results.parquet \\
        --json out/detection_floor.json --md examples/detection_floor.md
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aircraft.actuator import ActuatorBank
from aircraft.parameters import FRAMES_PER_STEP, INNER, OUTER, PLANT_ACTUATORS, SURFACES
from ftmpc.campaign.cases import case_at
from ftmpc.campaign.run import make_runner
from ftmpc.campaign.spec import load_campaign
from ftmpc.results import RunResult
from ftmpc.scoring import score_surfaces

HERE = Path(__file__).resolve().parent
VALIDATION = HERE / "campaign_validation.toml"
CALIBRATION = HERE / "campaign_calibration.toml"
TS_S = 0.04
SIGMA_DEG = 0.02
BUDGET_PER_HOUR = 0.01
LN_ARL0_ONE = math.log(3600.0 / BUDGET_PER_HOUR / TS_S)  # 16.01: the whole budget on one test
LN_ARL0_SPLIT = math.log(4 * 3600.0 / BUDGET_PER_HOUR / TS_S)  # 17.40: the shipped split
N_EVAL = 10
BEHIND_S = 0.3


def counterfactual(r: RunResult) -> tuple[np.ndarray, np.ndarray, float]:
    """True positions p (n, 4), healthy counterfactual p0 (n, 4) [deg], and the replay error
    before the first onset [deg] (module docstring)."""
    s = r.series
    p = s[[f"pos_{x}" for x in SURFACES]].to_numpy()
    cmd = s[[f"cmd_{x}" for x in SURFACES]].to_numpy()
    lower = s[[f"travel_lower_{x}" for x in SURFACES]].to_numpy()[0]
    upper = s[[f"travel_upper_{x}" for x in SURFACES]].to_numpy()[0]
    bank = ActuatorBank(PLANT_ACTUATORS)
    bank.reset(p[0])
    p0 = np.empty_like(p)
    p0[0] = p[0]
    for k in range(1, len(p)):
        for _ in range(FRAMES_PER_STEP):
            q = bank.step(cmd[k - 1], lower, upper)
        p0[k] = q
    t = s.index.to_numpy()
    onsets = [f["t_start_s"] for f in r.meta.get("faults", [])]
    pre = t < (min(onsets) if onsets else math.inf)
    err = float(np.max(np.abs(p - p0)[pre])) if pre.any() else 0.0
    return p, p0, err


def calibration_spreads(n_runs: int, window: int) -> dict[str, Any]:
    """Smallest fault-free residual spreads on the calibration campaign (module docstring)."""
    spec = load_campaign(CALIBRATION)
    runner = make_runner()
    own: dict[str, list[float]] = {"inner": [], "outer": []}
    cross: list[float] = []
    cross_run: list[float] = []
    diff: dict[str, list[float]] = {"inner": [], "outer": []}
    run_rms: dict[str, list[float]] = {"inner": [], "outer": []}
    kern = np.ones(window) / window
    for i in range(n_runs):
        r = runner.run(case_at(spec, i), "jsbsim")
        e = {x: r.series[f"residual_{x}"].to_numpy()[N_EVAL:] for x in SURFACES}

        def wrms(v: np.ndarray) -> np.ndarray:
            return np.sqrt(np.convolve(v * v, kern, "valid"))

        for cls, pair in (("inner", INNER), ("outer", OUTER)):
            for x in pair:
                own[cls].append(float(wrms(e[x]).min()))
                run_rms[cls].append(float(np.sqrt(np.mean(e[x] ** 2))))
            diff[cls].append(float(wrms((e[pair[0]] - e[pair[1]]) / math.sqrt(2)).min()))
        c = (e["li"] + e["ri"]) / 2 - (e["lo"] + e["ro"]) / 2
        cross.append(float(wrms(c).min()))
        cross_run.append(float(np.sqrt(np.mean(c**2))))
    return {
        "runs": n_runs,
        "window_samples": window,
        "s_own_min_deg": {k: min(v) for k, v in own.items()},
        "s_own_window_min_median_deg": {k: float(np.median(v)) for k, v in own.items()},
        "run_rms_min_deg": {k: min(v) for k, v in run_rms.items()},
        "run_rms_median_deg": {k: float(np.median(v)) for k, v in run_rms.items()},
        "pair_diff_min_deg": {k: min(v) for k, v in diff.items()},
        "s_cross_min_deg": min(cross),
        "s_cross_window_min_median_deg": float(np.median(cross)),
        "cross_run_rms_min_deg": min(cross_run),
        "cross_run_rms_median_deg": float(np.median(cross_run)),
    }


def information(mu: np.ndarray, cal: dict[str, Any]) -> dict[str, np.ndarray]:
    """KL per sample [nats], shape (n, 4) per surface, for bounds A and B (module docstring).

    ``mu``: (n, 4) fault signal [deg]. Per surface: A_i = mu_i^2 / (2 sigma^2); B_i is the
    surface's share of the pair bound max(common, independent) (split in proportion to
    mu_i^2) plus its share of the cross-pair term, capped by A_i.
    """
    sig2 = SIGMA_DEG**2
    a = mu**2 / (2 * sig2)
    b = np.zeros_like(a)
    for cls, pair in (("inner", INNER), ("outer", OUTER)):
        ia, ib = SURFACES.index(pair[0]), SURFACES.index(pair[1])
        s_own = max(cal["run_rms_min_deg"][cls], SIGMA_DEG)
        sw2 = s_own**2 - sig2
        ma, mb = mu[:, ia], mu[:, ib]
        tot = ma**2 + mb**2
        common = (tot - sw2 * (ma + mb) ** 2 / (sig2 + 2 * sw2)) / (2 * sig2)
        indep = tot / (2 * s_own**2)
        pair_kl = np.maximum(common, indep)
        with np.errstate(invalid="ignore", divide="ignore"):
            share_a = np.where(tot > 0, ma**2 / tot, 0.5)
        b[:, ia] = pair_kl * share_a
        b[:, ib] = pair_kl * (1 - share_a)
    ii = [SURFACES.index(x) for x in INNER]
    oo = [SURFACES.index(x) for x in OUTER]
    s_cross = max(cal["cross_run_rms_min_deg"], SIGMA_DEG / math.sqrt(2))
    c = mu[:, ii].mean(axis=1) - mu[:, oo].mean(axis=1)
    cross_kl = c**2 / (2 * s_cross**2)
    m2 = mu**2
    tot4 = m2.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(tot4[:, None] > 0, m2 / tot4[:, None], 0.25)
    b = np.minimum(b + cross_kl[:, None] * share, a)
    return {"A": a, "B": b}


def first_reach(t: np.ndarray, cum: np.ndarray, level: float, t0: float) -> float:
    """First time after ``t0`` at which ``cum`` (accumulated since t0) reaches ``level``, minus t0."""
    idx = np.flatnonzero(cum >= level)
    return float(t[idx[0]] - t0) if idx.size else math.inf


def analyse_run(r: RunResult, cal: dict[str, Any], nats: float) -> tuple[list[dict[str, Any]], float]:
    """Per engaged faulted surface: t* (A, B; own and group), the genie time, our delay."""
    s = r.series
    t = s.index.to_numpy()
    p, p0, err = counterfactual(r)
    mu = p - p0
    y = s[[f"pos_meas_{x}" for x in SURFACES]].to_numpy()
    noise = np.zeros_like(y)
    noise[1:] = y[1:] - p[:-1]  # the sensor's one-step delay: y(k) = p(k-1) + n(k)
    kl = information(mu, cal)
    rows = []
    faulted = {f["surface"] for f in r.meta.get("faults", [])}
    fidx = [SURFACES.index(x) for x in SURFACES if x in faulted]
    for row in score_surfaces(r):
        if not row["engaged"]:
            continue
        x = row["surface"]
        i = SURFACES.index(x)
        t0 = float(row["onset_s"])
        after = t >= t0 - 1e-9
        out: dict[str, Any] = {
            "surface": x,
            "kind": row["kind"],
            "onset_s": t0,
            "detected": row["detected"],
            "delay_s": row["detection_delay_s"],
            "reason": row.get("detection_reason"),
            "engaged_delay_s": row.get("engaged_delay_s"),
            "engage_excess_deg": row.get("engage_excess_deg"),
        }
        for name, v in kl.items():
            own = np.where(after, v[:, i], 0.0).cumsum()
            grp = np.where(after[:, None], v[:, fidx], 0.0).sum(axis=1).cumsum()
            t_own = first_reach(t, own, nats, t0)
            t_grp = first_reach(t, grp, nats, t0)
            out[f"t_{name}_s"] = t_own
            out[f"t_{name}_group_s"] = min(t_own, t_grp)
            # information available by 1 s after the onset [nats], group
            k1 = np.flatnonzero(t <= t0 + 1.0 + 1e-9)
            out[f"I1_{name}"] = float(grp[k1[-1]]) if k1.size else 0.0
        # realized genie LLR under bound A (group): sum mu n / sigma^2 + mu^2 / (2 sigma^2)
        llr = np.where(after[:, None], mu * noise / SIGMA_DEG**2 + mu**2 / (2 * SIGMA_DEG**2), 0.0)
        out["t_genie_s"] = first_reach(t, llr[:, fidx].sum(axis=1).cumsum(), nats, t0)
        # pair position difference signal and the request into the jammed side, for the record
        out["mu_max_deg"] = float(np.max(np.abs(mu[after, i]))) if after.any() else 0.0
        rows.append(out)
    return rows, err


def _q(v: list[float], q: float) -> float:
    return float(np.quantile(np.asarray(v, dtype=float), q)) if v else math.nan


def _fmt(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.2f}"


def grouping(label: str) -> str:
    return {
        "inner": "symmetric pair",
        "outer": "symmetric pair",
        "all": "all four",
        "li+lo": "one of each pair",
        "ri+ro": "one of each pair",
    }.get(label, "single surface")


def summarize(rows: list[dict[str, Any]], meta: dict[str, Any]) -> dict[str, Any]:
    det = [r for r in rows if r["detected"]]
    out: dict[str, Any] = {"engaged": len(rows), "detected": len(det)}
    ours = [float(r["delay_s"]) for r in det]
    out["ours"] = {"p50": _q(ours, 0.5), "p95": _q(ours, 0.95), "max": max(ours) if ours else math.nan}
    for name in ("A", "B"):
        ts = [r[f"t_{name}_s"] for r in rows]
        fin = [x for x in ts if math.isfinite(x)]
        floor = [max(x, 0.0) for x in ts]
        gap = [float(r["delay_s"]) - r[f"t_{name}_s"] for r in det if math.isfinite(r[f"t_{name}_s"])]
        # the floor of any test's p95: each surface delayed by at least t* (inf never detects)
        out[name] = {
            "t_p50": _q(fin, 0.5),
            "t_p95": float(np.quantile(np.asarray(floor), 0.95)) if floor else math.nan,
            "t_max_finite": max(fin) if fin else math.nan,
            "never": len(ts) - len(fin),
            "above_1s": sum(x > 1.0 for x in ts),
            "floor_p95": float(np.quantile(np.asarray(floor), 0.95)) if floor else math.nan,
            "group_floor_p95": float(
                np.quantile(np.asarray([max(r[f"t_{name}_group_s"], 0.0) for r in rows]), 0.95)
            )
            if rows
            else math.nan,
            "group_above_1s": sum(r[f"t_{name}_group_s"] > 1.0 for r in rows),
            "gap_p50": _q(gap, 0.5),
            "gap_p95": _q(gap, 0.95),
            "gap_min": min(gap) if gap else math.nan,
            "gap_max": max(gap) if gap else math.nan,
            "behind": [r for r in det if float(r["delay_s"]) - r[f"t_{name}_s"] > BEHIND_S],
            "ahead": sum(float(r["delay_s"]) < r[f"t_{name}_s"] for r in det),
        }
        # what the p95 would be if every surface were detected at max(ours, t*) capped by t*:
        # a test matching t* wherever ours is behind
        best = [min(float(r["delay_s"]), max(r[f"t_{name}_s"], 0.0)) for r in det]
        out[name]["p95_if_behind_closed"] = _q(best, 0.95)
    g = [r["t_genie_s"] for r in rows]
    out["genie"] = {
        "p50": _q([x for x in g if math.isfinite(x)], 0.5),
        "floor_p95": float(np.quantile(np.asarray([max(x, 0.0) for x in g]), 0.95)) if g else math.nan,
        "above_1s": sum(x > 1.0 for x in g),
    }
    out["meta"] = meta
    return out


def render(rows: list[dict[str, Any]], summ: dict[str, Any], cal: dict[str, Any], cmd: str) -> str:
    m = summ["meta"]
    L = [
        "# Detection-delay floor: when could any test have detected each engaged fault?",
        "",
        f"Written by `{cmd}` (derivation: the docstring of `examples/detection_floor.py`).",
        f"{m['cases']} faulted validation cases re-run on JSBSim through the campaign's case builder "
        f"({m['wall_s']:.0f} s); the detection times reproduce the stored campaign "
        f"({m['check']}); healthy-actuator replay error before the onset: max "
        f"{m['replay_error_max_deg']:.1e} deg.",
        f"Information level ln ARL0 = {m['nats']:.2f} nats (false-alarm budget 0.01/h on one statistic; "
        f"the shipped split over 4 one-sided statistics would need {LN_ARL0_SPLIT:.2f}).",
        "",
        "Calibration spreads (fault-free `examples/campaign_calibration.toml`, "
        f"{cal['runs']} runs): bound B uses the smallest whole-run RMS of the own residual, inner "
        f"{cal['run_rms_min_deg']['inner']:.4f} / outer {cal['run_rms_min_deg']['outer']:.4f} deg, and "
        f"of the cross-pair mean difference {cal['cross_run_rms_min_deg']:.4f} deg. The quietest "
        f"{cal['window_samples']}-sample window of any run: own residual "
        f"inner {cal['s_own_min_deg']['inner']:.4f} / outer {cal['s_own_min_deg']['outer']:.4f} deg "
        f"(median over runs of each run's quietest window {cal['s_own_window_min_median_deg']['inner']:.4f}"
        f" / {cal['s_own_window_min_median_deg']['outer']:.4f}; whole-run RMS median "
        f"{cal['run_rms_median_deg']['inner']:.4f} / {cal['run_rms_median_deg']['outer']:.4f}); "
        f"cross-pair mean difference {cal['s_cross_min_deg']:.4f} deg (whole-run median "
        f"{cal['cross_run_rms_median_deg']:.4f}); pair difference/sqrt 2 "
        f"{cal['pair_diff_min_deg']['inner']:.4f} / {cal['pair_diff_min_deg']['outer']:.4f} deg "
        f"(sensor sigma {SIGMA_DEG} deg).",
        "",
        f"## All {summ['engaged']} engaged faulted surfaces ({summ['detected']} detected by the project)",
        "",
        "| figure | oracle bound A | model bound B |",
        "|---|---|---|",
    ]
    a, b = summ["A"], summ["B"]
    L += [
        f"| t* p50 / max (finite) [s] | {_fmt(a['t_p50'])} / {_fmt(a['t_max_finite'])} "
        f"| {_fmt(b['t_p50'])} / {_fmt(b['t_max_finite'])} |",
        f"| information never reaches ln ARL0 in the run | {a['never']} | {b['never']} |",
        f"| surfaces with t* > 1 s | {a['above_1s']} | {b['above_1s']} |",
        f"| **floor of any test's p95 delay** = p95 of max(t*, 0) [s] | **{_fmt(a['floor_p95'])}** "
        f"| **{_fmt(b['floor_p95'])}** |",
        f"| t*_group (grouping known): floor p95 [s]; surfaces > 1 s | {_fmt(a['group_floor_p95'])}; "
        f"{a['group_above_1s']} | {_fmt(b['group_floor_p95'])}; {b['group_above_1s']} |",
        f"| our delay - t*: p50 / p95 / min / max [s] | {_fmt(a['gap_p50'])} / {_fmt(a['gap_p95'])} / "
        f"{_fmt(a['gap_min'])} / {_fmt(a['gap_max'])} | {_fmt(b['gap_p50'])} / {_fmt(b['gap_p95'])} / "
        f"{_fmt(b['gap_min'])} / {_fmt(b['gap_max'])} |",
        f"| our test more than {BEHIND_S} s behind t* | {len(a['behind'])} | {len(b['behind'])} |",
        f"| our test earlier than t* (realization luckier than the mean) | {a['ahead']} | {b['ahead']} |",
        f"| our p95 if every surface > t* were detected at t* [s] | {_fmt(a['p95_if_behind_closed'])} "
        f"| {_fmt(b['p95_if_behind_closed'])} |",
        "",
        f"Our delay from onset p50 / p95 / max: {_fmt(summ['ours']['p50'])} / {_fmt(summ['ours']['p95'])} / "
        f"{_fmt(summ['ours']['max'])} s. Realized genie (bound A's exact LLR on this noise realization): "
        f"p50 {_fmt(summ['genie']['p50'])} s, p95 of max(t,0) {_fmt(summ['genie']['floor_p95'])} s, "
        f"{summ['genie']['above_1s']} surfaces above 1 s.",
        "",
        "## By grouping and kind (bound B; counts, t* > 1 s, our delay > 1 s)",
        "",
        "| grouping | kind | surfaces | t*_B > 1 s | t*_A > 1 s | ours > 1 s | ours > t*_B + 0.3 s |",
        "|---|---|---|---|---|---|---|",
    ]
    df = pd.DataFrame(rows)
    df["grouping"] = df["label"].map(grouping)
    for (g, k), d in df.groupby(["grouping", "kind"]):
        dd = d[d["detected"]]
        L.append(
            f"| {g} | {k} | {len(d)} | {(d['t_B_s'] > 1).sum()} | {(d['t_A_s'] > 1).sum()} "
            f"| {(dd['delay_s'] > 1).sum()} | {(dd['delay_s'] - dd['t_B_s'] > BEHIND_S).sum()} |"
        )
    L += [
        "",
        f"## Surfaces where our test is more than {BEHIND_S} s behind t* (bound B)",
        "",
        "| case | grouping | surface | kind | onset [s] | our delay [s] | reason | t*_B [s] | t*_A [s] "
        "| t_genie [s] | info by 1 s, all faulted surfaces, B / A [nats] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(b["behind"], key=lambda r: (r["case"], r["surface"])):
        L.append(
            f"| {r['case']} | {r['label']} | {r['surface']} | {r['kind']} | {r['onset_s']:.2f} "
            f"| {r['delay_s']:.2f} | {r['reason']} | {_fmt(r['t_B_s'])} | {_fmt(r['t_A_s'])} "
            f"| {_fmt(r['t_genie_s'])} | {r['I1_B']:.1f} / {r['I1_A']:.1f} |"
        )
    slow = df[(df["delay_s"] > 1.0)].sort_values("delay_s", ascending=False)
    L += [
        "",
        "## Every surface detected later than 1 s from the onset",
        "",
        "| case | grouping | surface | kind | our delay [s] | reason | t*_B [s] | t*_A [s] | t_genie [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in slow.iterrows():
        L.append(
            f"| {r['case']} | {r['label']} | {r['surface']} | {r['kind']} | {r['delay_s']:.2f} "
            f"| {r['reason']} | {_fmt(r['t_B_s'])} | {_fmt(r['t_A_s'])} | {_fmt(r['t_genie_s'])} |"
        )
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limit", type=int, default=None, help="first N validation cases (default all)")
    ap.add_argument("--cases", type=str, default=None, help="comma-separated case indices")
    ap.add_argument("--calibration-runs", type=int, default=40)
    ap.add_argument("--window", type=int, default=50, help="calibration spread window [samples]")
    ap.add_argument("--nats", type=float, default=LN_ARL0_ONE)
    ap.add_argument("--check", type=str, default=None, help="results.parquet of a stored run to compare")
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--md", type=str, default=None)
    ap.add_argument(
        "--render", type=str, default=None, help="re-render the report of a --json file (no runs)"
    )
    args = ap.parse_args(argv)
    cmd = "python examples/detection_floor.py " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.render:
        saved = json.loads(Path(args.render).read_text())
        inf = {"inf": math.inf, "Infinity": math.inf}
        rows = [{k: inf.get(v, v) if isinstance(v, str) else v for k, v in r.items()} for r in saved["rows"]]
        md = render(rows, summarize(rows, saved["summary"]["meta"]), saved["calibration"], saved["command"])
        if args.md:
            Path(args.md).write_text(md)
        print(md)
        return 0
    wall0 = time.perf_counter()
    cal = calibration_spreads(args.calibration_runs, args.window)
    print(json.dumps(cal), file=sys.stderr)
    spec = load_campaign(VALIDATION)
    if args.cases:
        idx = [int(c) for c in args.cases.split(",")]
    else:
        idx = list(range(int(args.limit if args.limit is not None else spec.cases or 0)))
    stored = pd.read_parquet(args.check).set_index("case") if args.check else None
    runner = make_runner()
    rows: list[dict[str, Any]] = []
    errs: list[float] = []
    mism: list[str] = []
    n_cases = 0
    for i in idx:
        case = case_at(spec, i)
        if case.fault_kind == "none":
            continue
        n_cases += 1
        r = runner.run(case, "jsbsim")
        case_rows, err = analyse_run(r, cal, args.nats)
        errs.append(err)
        for row in case_rows:
            row["case"] = i
            row["label"] = case.as_dict()["surfaces_label"]
            if stored is not None and i in stored.index:
                ref = stored.loc[i, f"sc_{row['surface']}_detection_delay_s"]
                mine = row["delay_s"]
                same = (pd.isna(ref) and mine is None) or (
                    mine is not None and not pd.isna(ref) and abs(float(ref) - mine) < 1e-6
                )
                if not same:
                    mism.append(f"{i}/{row['surface']}: stored {ref}, now {mine}")
        rows.extend(case_rows)
        print(
            f"case {i}: "
            + ", ".join(
                f"{r['surface']} ours {r['delay_s']} tB {_fmt(r['t_B_s'])} tA {_fmt(r['t_A_s'])}"
                for r in case_rows
            ),
            file=sys.stderr,
            flush=True,
        )
    check = (
        "not checked"
        if stored is None
        else f"{len(rows) - len(mism)}/{len(rows)} per-surface delays equal to `{args.check}`"
        + (f"; differ: {', '.join(mism[:20])}" if mism else "")
    )
    meta = {
        "cases": n_cases,
        "wall_s": time.perf_counter() - wall0,
        "check": check,
        "replay_error_max_deg": max(errs) if errs else 0.0,
        "nats": args.nats,
    }
    summ = summarize(rows, meta)
    md = render(rows, summ, cal, cmd)
    if args.md:
        Path(args.md).write_text(md)
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"command": cmd, "calibration": cal, "summary": summ, "rows": rows}, default=str, indent=1
            )
        )
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
