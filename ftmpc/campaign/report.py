"""Campaign reports: a Markdown summary and figures from a (finished or partial) campaign.

:func:`write_report` reads a campaign directory (:class:`ftmpc.campaign.CampaignStore`),
computes :func:`ftmpc.campaign.stats.campaign_statistics` per plant and writes
``report.md`` with the figures next to it:

* ``confusion_matrix.png``: true vs diagnosed fault kind (counts), per plant;
* ``delays.png``: histograms of the detection, diagnosis and stall-load end delays [s];
* ``nz_violation.png``: distribution of the peak nz violation [g] (with the tolerance);
* ``tracking_error.png``: box plots of the RMS nz difference to the fault-free run [g],
  by fault kind and surfaces;
* ``comparison.png`` (campaigns on both plants): nz difference JSBSim - linear and the
  eps_nl tightening, per case;
* ``envelope_heatmap.png`` (campaigns over several flight points, issue 12): flight point
  x detection rate, final diagnosis accuracy, false alarms, nz violation rate and plateau
  error, with the per-point table (:func:`flight_point_table`) in ``report.md`` and the
  points that miss a target (:data:`ENVELOPE_TARGETS`) named.

Matplotlib runs on the Agg backend (no screen needed).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from aircraft.parameters import SURFACES
from ftmpc.campaign.stats import DIAGNOSED_KINDS, campaign_statistics
from ftmpc.campaign.store import CampaignStore, comparison_table
from ftmpc.campaign.summary import summarize
from ftmpc.environment import format_environment
from ftmpc.errors import ConfigError
from ftmpc.results import RunResult

_KIND_COLOURS = {"none": "tab:green", "stuck": "tab:red", "stall_load": "tab:blue"}


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes:
        markdown: path of ``report.md``.
        figures: paths of the PNG figures.
        headline: the flat numbers of the summary (as ``ftmpc campaign --json``).
        statistics: plant -> full campaign statistics.
    """

    markdown: Path
    figures: tuple[Path, ...]
    headline: dict[str, Any] = field(default_factory=dict)
    statistics: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    """The manifest's ``code`` and ``environment`` (empty dicts if not recorded)."""

    def provenance_lines(self) -> list[str]:
        """Human-readable provenance: code, then environment."""
        code = self.provenance.get("code") or {}
        env = self.provenance.get("environment") or {}
        dirty = " (uncommitted changes)" if code.get("uncommitted_changes") else ""
        return [
            f"code: git {code.get('git_commit')}{dirty}, sources {code.get('source_sha256')}",
            f"environment: {format_environment(env)}"
            if env
            else "environment: not recorded in this campaign's manifest",
        ]


# --- figures ----------------------------------------------------------------------------
def plot_confusion(stats_by_plant: Mapping[str, Mapping[str, Any]]) -> Figure:
    """Confusion matrix (true vs diagnosed kind, counts) of each plant."""
    n = max(len(stats_by_plant), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.8 * n, 3.8), constrained_layout=True, squeeze=False)
    for ax, (plant, st) in zip(axes[0], stats_by_plant.items(), strict=False):
        cm = st["confusion_matrix"]
        rows = list(cm)
        m = np.array([[cm[r][c] for c in DIAGNOSED_KINDS] for r in rows], dtype=float)
        ax.imshow(m, cmap="Blues")
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                ax.text(
                    j,
                    i,
                    f"{int(m[i, j])}",
                    ha="center",
                    va="center",
                    color="white" if m[i, j] > 0.6 * max(m.max(), 1) else "black",
                )
        ax.set_xticks(range(len(DIAGNOSED_KINDS)), DIAGNOSED_KINDS)
        ax.set_yticks(range(len(rows)), rows)
        ax.set_xlabel("diagnosed")
        ax.set_ylabel("true")
        ax.set_title(f"{plant}: true vs diagnosed kind")
    return fig


def plot_delays(table: pd.DataFrame) -> Figure:
    """Histograms of the detection, diagnosis and stall-load end delays [s], by true kind."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    for ax, (col, title) in zip(
        axes,
        (
            ("detection_delay_s", "detection delay (onset -> detected)"),
            ("diagnosis_delay_s", "diagnosis delay (onset -> diagnosed)"),
            ("stall_end_detection_delay_s", "stall-load end: declared - physical"),
        ),
        strict=True,
    ):
        data, labels, colours = [], [], []
        for kind in ("stuck", "stall_load"):
            x = table.loc[table["true_kind"] == kind, col].dropna().to_numpy(dtype=float)
            if len(x):
                data.append(x)
                labels.append(f"{kind} (n={len(x)})")
                colours.append(_KIND_COLOURS[kind])
        if data:
            ax.hist(data, bins=20, stacked=True, color=colours, label=labels)
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel("[s]")
        ax.set_ylabel("runs")
        ax.set_title(title, fontsize=10)
    return fig


def plot_nz_violation(table: pd.DataFrame, tolerance_g: float) -> Figure:
    """Distribution of the peak nz violation beyond the limits [g], by true kind."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
    for kind in ("none", "stuck", "stall_load"):
        x = np.sort(
            table.loc[table["true_kind"] == kind, "nz_violation_max_g"].dropna().to_numpy(dtype=float)
        )
        if len(x) == 0:
            continue
        ax.hist(x, bins=25, alpha=0.5, color=_KIND_COLOURS[kind], label=f"{kind} (n={len(x)})")
        ax2.step(x, np.arange(1, len(x) + 1) / len(x), where="post", color=_KIND_COLOURS[kind], label=kind)
    for a in (ax, ax2):
        a.axvline(tolerance_g, color="k", ls=":", lw=1, label=f"tolerance {tolerance_g:g} g")
        a.set_xlabel("peak nz beyond the limits [g]")
    ax.set_ylabel("runs")
    ax2.set_ylabel("fraction of runs <= x")
    ax.legend(fontsize=8)
    ax2.legend(fontsize=8)
    ax.set_title("nz violation: histogram")
    ax2.set_title("nz violation: empirical CDF")
    return fig


def plot_tracking(table: pd.DataFrame) -> Figure:
    """Box plots of the RMS nz difference to the fault-free run [g], by kind and surfaces."""
    fig, ax = plt.subplots(figsize=(11, 4), constrained_layout=True)
    faulted = table[(table["true_kind"] != "none") & table["tracking_rmse_vs_fault_free_g"].notna()]
    groups = []
    for (kind, surf), sub in faulted.groupby(["true_kind", "surfaces"], sort=True):
        groups.append(
            (
                f"{kind}\n{surf}",
                sub["tracking_rmse_vs_fault_free_g"].to_numpy(dtype=float),
                _KIND_COLOURS.get(str(kind), "0.5"),
            )
        )
    if groups:
        bp = ax.boxplot([g[1] for g in groups], patch_artist=True)
        ax.set_xticks(range(1, len(groups) + 1), [g[0] for g in groups], fontsize=8)
        for patch, g in zip(bp["boxes"], groups, strict=True):
            patch.set_facecolor(g[2])
            patch.set_alpha(0.5)
    else:
        ax.text(0.5, 0.5, "no faulted runs", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel("RMS nz difference to the fault-free run [g]")
    ax.set_title("Tracking error against the fault-free run of the same case")
    return fig


ENVELOPE_TARGETS = {"false_alarm_runs": 0, "diagnosis_accuracy_final": 0.98}
"""Issue 12's targets at every flight point that trims: no run with a false alarm, and
final diagnosis accuracy (finally correct / detected engaged faulted surfaces) >= 0.98."""


def flight_point_table(table: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """One row per flight point (``altitude_ft``, ``cas_kt``) of one plant's results table.

    Columns: ``cases``, ``completed``, ``failed``, ``error`` (the first failure's type and
    message, e.g. a trim failure), ``faulted``, ``fault_free``, ``detection_rate``,
    ``diagnosis_accuracy`` (first diagnosis, per run, as :func:`campaign_statistics`),
    ``diagnosis_accuracy_final`` (per surface, :func:`ftmpc.scoring.campaign_scores`),
    ``false_alarm_runs``, ``nz_violation_rate``, ``plateau_error_max_g`` (max over the runs),
    ``J_peak_fault_free_max_deg`` (the largest fault-free peak J), ``bank_max_deg``,
    ``cas_drift_max_kt`` (max over the runs), ``meets_targets`` (None where nothing
    completed) and ``misses`` (which target, with the value).
    """
    rows = []
    for (h, v), g in table.groupby(["altitude_ft", "cas_kt"], sort=True):
        ok = g[g["status"] == "ok"]
        bad = g[g["status"] != "ok"]
        err = None
        if len(bad):
            b = bad.iloc[0]
            err = f"{b.get('error_type')}: {' '.join(str(b.get('error_message')).split())[:160]}"
        row: dict[str, Any] = {
            "altitude_ft": float(h),
            "cas_kt": float(v),
            "cases": len(g),
            "completed": len(ok),
            "failed": len(bad),
            "error": err,
        }
        if len(ok):
            st = campaign_statistics(ok, confidence=confidence)
            jcols = [f"J_peak_{s}" for s in SURFACES]
            ff = ok[ok["true_kind"] == "none"]
            row |= {
                "faulted": st["faulted_runs"],
                "fault_free": st["fault_free_runs"],
                "detection_rate": st["detection_rate"]["value"],
                "diagnosis_accuracy": st["diagnosis_accuracy"]["value"],
                "diagnosis_accuracy_final": st["scoring"].get("diagnosis_accuracy_final"),
                "false_alarm_runs": int(ok["false_alarm"].fillna(False).astype(bool).sum()),
                "nz_violation_rate": st["nz_violation_rate"]["value"],
                "plateau_error_max_g": _max(ok["plateau_error_max_g"]),
                "J_peak_fault_free_max_deg": _max(ff[jcols].stack()) if len(ff) else None,
                "bank_max_deg": _max(ok["bank_max_deg"]),
                "cas_drift_max_kt": _max(ok["cas_drift_kt"].abs()),
            }
            misses = []
            if row["false_alarm_runs"] > ENVELOPE_TARGETS["false_alarm_runs"]:
                misses.append(f"{row['false_alarm_runs']} run(s) with a false alarm")
            acc = row["diagnosis_accuracy_final"]
            if acc is not None and acc < ENVELOPE_TARGETS["diagnosis_accuracy_final"]:
                misses.append(f"final diagnosis accuracy {acc:.3f}")
            row["meets_targets"] = not misses
            row["misses"] = "; ".join(misses) or None
        else:
            row["meets_targets"] = None
            row["misses"] = None
        rows.append(row)
    return pd.DataFrame(rows)


def _max(col: pd.Series) -> float | None:
    x = pd.to_numeric(col, errors="coerce").dropna()
    return float(x.max()) if len(x) else None


_HEATMAP_COLUMNS = (  # column, label, the value coloured green, the value coloured red
    ("detection_rate", "detection", 1.0, 0.9),
    ("diagnosis_accuracy_final", "final diag.\naccuracy", 1.0, 0.9),
    ("false_alarm_runs", "false-alarm\nruns", 0.0, 1.0),
    ("nz_violation_rate", "nz violation\nrate", 0.0, 1.0),
    ("plateau_error_max_g", "plateau error\nmax [g]", 0.0, 0.3),
)


def plot_envelope_heatmap(points: pd.DataFrame) -> Figure:
    """Flight point x metric, each column on a fixed scale (green at the column's good value,
    red at its bad one: detection and accuracy 1 -> 0.9, false-alarm runs 0 -> 1, nz
    violation rate 0 -> 1, plateau error 0 -> 0.3 g); values written in the cells, points
    that did not run (e.g. trim failed) in grey."""
    n = len(points)
    fig, ax = plt.subplots(figsize=(8.5, 0.42 * n + 1.6), constrained_layout=True)
    data = np.full((n, len(_HEATMAP_COLUMNS)), np.nan)
    for j, (col, _, _, _) in enumerate(_HEATMAP_COLUMNS):
        if col in points:
            data[:, j] = pd.to_numeric(points[col], errors="coerce").to_numpy(dtype=float)
    score = np.full_like(data, np.nan)
    for j, (_, _, good, bad) in enumerate(_HEATMAP_COLUMNS):
        score[:, j] = np.clip((data[:, j] - bad) / (good - bad), 0, 1)
    cmap = plt.get_cmap("RdYlGn").with_extremes(bad="0.8")
    ax.imshow(np.ma.masked_invalid(score), cmap=cmap, vmin=0, vmax=1, aspect="auto")
    for i in range(n):
        for j in range(len(_HEATMAP_COLUMNS)):
            x = data[i, j]
            if np.isnan(x):
                row = points.iloc[i]
                txt = "-"
                if j == 0 and row["completed"] == 0:
                    txt = "trim failed" if "TrimError" in str(row["error"]) else "failed"
            else:
                txt = f"{int(x)}" if _HEATMAP_COLUMNS[j][0] == "false_alarm_runs" else f"{x:.3g}"
            ax.text(j, i, txt, ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(_HEATMAP_COLUMNS)), [c[1] for c in _HEATMAP_COLUMNS], fontsize=8)
    labels = [
        f"{r.altitude_ft:,.0f} ft / {r.cas_kt:.0f} kt ({int(r.completed)}/{int(r.cases)})"
        for r in points.itertuples()
    ]
    ax.set_yticks(range(n), labels, fontsize=8)
    ax.set_title("By flight point (completed/cases); each column on its own fixed scale")
    return fig


def _point_lines(points: pd.DataFrame) -> list[str]:
    def f(x: Any, fmt: str) -> str:
        return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, fmt)

    lines = [
        "## By flight point",
        "",
        f"Targets at every point that trims: {ENVELOPE_TARGETS['false_alarm_runs']} runs with a "
        f"false alarm, final diagnosis accuracy >= {ENVELOPE_TARGETS['diagnosis_accuracy_final']:g}.",
        "",
        "| point | cases (ok/failed) | faulted / fault-free | detection | diag. acc. first / final "
        "| false-alarm runs | nz viol. rate | plateau err. max [g] | fault-free J peak max [deg] "
        "| bank max [deg] | CAS drift max [kt] | targets |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in points.to_dict("records"):
        pt = f"{r['altitude_ft']:,.0f} ft / {r['cas_kt']:.0f} kt"
        if not r["completed"]:
            lines.append(
                f"| {pt} | 0/{int(r['failed'])} | - | - | - | - | - | - | - | - | - "
                f"| did not run: {r['error']} |"
            )
            continue
        tgt = "met" if r["meets_targets"] else f"**missed**: {r['misses']}"
        lines.append(
            f"| {pt} | {int(r['completed'])}/{int(r['failed'])} "
            f"| {int(r['faulted'])} / {int(r['fault_free'])} "
            f"| {f(r['detection_rate'], '.3f')} | {f(r['diagnosis_accuracy'], '.3f')} / "
            f"{f(r['diagnosis_accuracy_final'], '.3f')} | {int(r['false_alarm_runs'])} "
            f"| {f(r['nz_violation_rate'], '.3f')} | {f(r['plateau_error_max_g'], '.3f')} "
            f"| {f(r['J_peak_fault_free_max_deg'], '.3f')} | {f(r['bank_max_deg'], '.2f')} "
            f"| {f(r['cas_drift_max_kt'], '.1f')} | {tgt} |"
        )
    missed = points[points["meets_targets"] == False]  # noqa: E712  (None: did not run)
    lines.append("")
    if len(missed):
        lines.append(
            "Points that miss a target: "
            + "; ".join(
                f"{r.altitude_ft:,.0f} ft / {r.cas_kt:.0f} kt ({r.misses})" for r in missed.itertuples()
            )
            + "."
        )
    else:
        lines.append("Every point that ran meets the targets.")
    lines.append("")
    return lines


def plot_campaign_comparison(cmp: pd.DataFrame) -> Figure:
    """Per case on both plants: nz difference and eps_nl tightening [g]."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
    ax.hist(cmp["nz_max_abs_diff_g"].dropna(), bins=20, alpha=0.6, label="max |diff|")
    ax.hist(cmp["nz_rms_diff_g"].dropna(), bins=20, alpha=0.6, label="RMS diff")
    ax.set_xlabel("nz JSBSim - linear [g]")
    ax.set_ylabel("cases")
    ax.legend(fontsize=8)
    ax.set_title("nz difference between the plants")
    x = cmp["nz_max_abs_diff_g"].to_numpy(dtype=float)
    y = cmp["eps_nl_tightening_max_g_jsbsim"].to_numpy(dtype=float)
    ax2.scatter(x, y, s=12)
    lim = float(np.nanmax(np.concatenate([x, y, [1e-3]])))
    ax2.plot([0, lim], [0, lim], "k:", lw=1, label="equal")
    ax2.set_xlabel("max |nz JSBSim - linear| [g]")
    ax2.set_ylabel("max eps_nl tightening on JSBSim [g]")
    ax2.legend(fontsize=8)
    ax2.set_title("Is the tightening the size of the mismatch?")
    return fig


def plot_comparison(nonlinear: RunResult, linear: RunResult) -> Figure:
    """One scenario on both plants: nz, its difference, and the surface positions."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    t = nonlinear.series.index.intersection(linear.series.index)
    a, b = nonlinear.series.loc[t], linear.series.loc[t]
    axes[0].plot(t, a["nz_ref"], "k--", lw=1, label="reference ν")
    axes[0].plot(t, a["nz_true"], label="JSBSim")
    axes[0].plot(t, b["nz_true"], label="linear")
    lo, hi = nonlinear.meta["nz_limits_g"]
    for v in (lo, hi):
        axes[0].axhline(v, color="r", ls=":", lw=0.8)
    axes[0].set_ylabel("nz [g]")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, a["nz_true"] - b["nz_true"], color="tab:purple")
    axes[1].set_ylabel("nz JSBSim - linear [g]")
    for s in SURFACES:
        (line,) = axes[2].plot(t, a[f"pos_{s}"], lw=1, label=f"{s} JSBSim")
        axes[2].plot(t, b[f"pos_{s}"], lw=1, ls="--", color=line.get_color(), label=f"{s} linear")
    axes[2].set_ylabel("surface position [deg]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=7, ncol=4)
    axes[0].set_title(f"{nonlinear.scenario}: JSBSim vs linear plant")
    return fig


# --- Markdown ---------------------------------------------------------------------------
def _rate_row(name: str, p: Mapping[str, Any]) -> str:
    if not p.get("n"):
        return f"| {name} | n/a | 0/0 | | |"
    w, cp = p["wilson"], p["clopper_pearson"]
    return (
        f"| {name} | {p['value']:.3f} | {p['k']}/{p['n']} | {w[0]:.3f} to {w[1]:.3f} | "
        f"{cp[0]:.3f} to {cp[1]:.3f} |"
    )


def _num(x: Any, fmt: str | None = None) -> str:
    if x is None:
        return "-"
    return format(x, fmt or (".0f" if abs(x) >= 100 else ".3f"))


def _dist_row(name: str, d: Mapping[str, Any], unit: str) -> str:
    if not d.get("n"):
        return f"| {name} [{unit}] | 0 | | | | | | |"
    ci = d.get("median_interval") or [None, None]
    ci_text = "n/a" if ci[0] is None and ci[1] is None else f"{_num(ci[0])} to {_num(ci[1])}"
    return (
        f"| {name} [{unit}] | {d['n']} | {_num(d['p50'])} | {ci_text} | "
        f"{_num(d['p90'])} | {_num(d['p95'])} | {_num(d['max'])} | {_num(d['mean'])} |"
    )


def _spec_lines(spec: Mapping[str, Any]) -> list[str]:
    def dist(d: Mapping[str, Any]) -> str:
        vals = d["values"]
        if d["kind"] == "fixed":
            return json.dumps(vals[0])
        if d["kind"] == "uniform":
            return f"uniform [{vals[0]:g}, {vals[1]:g}]"
        w = f", weights {d['weights']}" if d.get("weights") else ""
        return f"{d['kind']} {json.dumps(vals)}{w}"

    th = spec["controller"].get("thresholds_deg")
    th_text = ", ".join(f"{v:.4f}" for v in th) if th else "shipped"
    out = [
        f"- seed {spec['seed']}, {spec['cases']} cases of {spec['duration_s']:g} s, plant "
        f"`{spec['plant']}`, realizations {spec['realizations'] or 'per case'}",
        f"- FD thresholds li, ri, lo, ro [deg RMS]: {th_text}; "
        f"baseline `{spec['controller']['baseline']}`; OSQP time limit "
        f"{spec['controller']['osqp_time_limit_s']:g} s (0 = off)",
    ]
    for key in (
        "flight_point",
        "amplitude_scale",
        "fault_kind",
        "surfaces",
        "fault_time_s",
        "stall_duration_s",
        "side",
        "turbulence",
        "delay_frames",
        "noise_scale",
    ):
        out.append(f"- `{key}`: {dist(spec[key])}")
    return out


def render_markdown(
    summary: Mapping[str, Any],
    spec: Mapping[str, Any],
    figures: list[str],
    manifest: Mapping[str, Any],
    points: pd.DataFrame | None = None,
) -> str:
    """The Markdown report of a campaign summary (:func:`ftmpc.campaign.summarize`);
    ``points``: the per-flight-point table (:func:`flight_point_table`), when several."""
    lines = [f"# Campaign `{summary['campaign']}`", ""]
    lines += [
        f"{summary['finished']} of {summary['campaign_cases']} cases finished: "
        f"{summary['completed']} completed, {summary['failed']} failed"
        + ("" if summary["finished"] == summary["campaign_cases"] else " (partial campaign)")
        + f". Spec hash `{manifest.get('spec_hash')}`, created {manifest.get('created_utc')}, "
        f"ftmpc {manifest.get('ftmpc_version')}.",
        "",
    ]
    code = manifest.get("code") or {}
    if code:
        dirty = " with uncommitted changes" if code.get("uncommitted_changes") else ""
        src = f", sources `{code['source_sha256']}`" if code.get("source_sha256") else ""
        lines += [f"Code: git `{str(code.get('git_commit'))[:10]}`{dirty}{src}.", ""]
    env = manifest.get("environment")
    lines += [
        f"Environment: {format_environment(env)}."
        if env
        else "Environment: not recorded (campaign started before provenance was recorded).",
        "",
    ]
    last = summary.get("last_run")
    if last and last.get("wall_time_s") is not None:
        tput = last.get("throughput_cases_per_min")
        workers = last.get("workers")
        lines += [
            f"Last run: {last['ran']} cases in {last['wall_time_s']:.0f} s "
            f"({'an external executor' if workers is None else f'{workers} worker(s)'}"
            + (f", {tput:.1f} cases/min" if tput else "")
            + ").",
            "",
        ]
    lines += ["## Campaign definition", "", *_spec_lines(spec), ""]
    conf = round(100 * float(spec.get("confidence", 0.95)))
    for plant, st in summary["by_plant"].items():
        lines += [
            f"## {plant} plant ({st['completed']} runs, {st['faulted_runs']} faulted, "
            f"{st['fault_free_runs']} fault-free, {st['failed']} failed)",
            "",
        ]
        lines += [
            f"| rate | value | k/n | Wilson {conf}% | Clopper-Pearson {conf}% |",
            "|---|---|---|---|---|",
            _rate_row("detection rate (faulted runs)", st["detection_rate"]),
            _rate_row("missed detection rate", st["missed_detection_rate"]),
            _rate_row("false-alarm rate (all runs)", st["false_alarm_rate"]),
            _rate_row("false-alarm rate (fault-free runs)", st["false_alarm_rate_fault_free"]),
            _rate_row("diagnosis accuracy (detected faults)", st["diagnosis_accuracy"]),
            _rate_row("nz violation rate", st["nz_violation_rate"]),
        ]
        for kind in ("stuck", "stall_load"):
            k = st["by_kind"][kind]
            lines += [
                _rate_row(f"{kind}: detection rate", k["detection_rate"]),
                _rate_row(f"{kind}: diagnosis accuracy", k["diagnosis_accuracy"]),
                _rate_row(f"{kind}: nz violation rate", k["nz_violation_rate"]),
            ]
        by_tol = st.get("nz_violation_rate_by_tolerance_g", {})
        if by_tol:
            lines += [
                "",
                f"nz-violation rate at other tolerances (from each run's peak violation; "
                f"the campaign's tolerance is {spec['nz_tolerance_g']:g} g):",
                "",
                f"| tolerance [g] | value | k/n | Wilson {conf}% | Clopper-Pearson {conf}% |",
                "|---|---|---|---|---|",
            ]
            lines += [_rate_row(tol, p) for tol, p in by_tol.items()]
        fph = st.get("false_alarms_per_hour")
        lines += [
            "",
            f"False alarms: {st['false_alarms']} in all "
            f"({_num(fph, '.1f')} per flight hour). Solver fallbacks: {st['fallbacks']} "
            f"in {st['runs_with_fallback']} runs.",
            "",
        ]
        lines += [
            f"| distribution | n | median | median {conf}% CI | p90 | p95 | max | mean |",
            "|---|---|---|---|---|---|---|---|",
            _dist_row("detection delay", st["detection_delay_s"], "s"),
            _dist_row("diagnosis delay", st["diagnosis_delay_s"], "s"),
            _dist_row("stall-load end: declared - physical", st["stall_end_detection_delay_s"], "s"),
            _dist_row("peak nz violation", st["nz_violation_max_g"], "g"),
            _dist_row("time outside nz limits", st["nz_time_outside_s"], "s"),
            _dist_row("tracking RMS vs fault-free (faulted)", st["tracking_rmse_vs_fault_free_g"], "g"),
            _dist_row("eps_nl max", st["eps_nl_max"], "-"),
            _dist_row("QP solver iterations max", st["iterations_max"], "-"),
        ]
        for kind in ("stuck", "stall_load"):
            k = st["by_kind"][kind]
            lines += [
                _dist_row(f"{kind}: detection delay", k["detection_delay_s"], "s"),
                _dist_row(f"{kind}: diagnosis delay", k["diagnosis_delay_s"], "s"),
                _dist_row(f"{kind}: tracking RMS vs fault-free", k["tracking_rmse_vs_fault_free_g"], "g"),
            ]
        lines += [
            "",
            "Confusion matrix (rows: true kind, columns: diagnosed kind):",
            "",
            "| true \\ diagnosed | " + " | ".join(DIAGNOSED_KINDS) + " |",
            "|---|" + "---|" * len(DIAGNOSED_KINDS),
        ]
        for t, row in st["confusion_matrix"].items():
            lines.append(f"| {t} | " + " | ".join(str(row[d]) for d in DIAGNOSED_KINDS) + " |")
        lines.append("")
    if summary.get("comparison"):
        c = summary["comparison"]
        lines += [
            "## JSBSim vs linear plant",
            "",
            f"{c['cases']} cases ran on both plants.",
            "",
            "| distribution | n | median | median CI | p90 | p95 | max | mean |",
            "|---|---|---|---|---|---|---|---|",
            _dist_row("max nz diff", c["nz_max_abs_diff_g"], "g"),
            _dist_row("RMS nz diff", c["nz_rms_diff_g"], "g"),
            _dist_row("eps_nl max, JSBSim", c["eps_nl_max_jsbsim"], "-"),
            _dist_row("eps_nl max, linear", c["eps_nl_max_linear"], "-"),
            _dist_row("tightening max, JSBSim", c["tightening_max_g_jsbsim"], "g"),
            _dist_row("first detection dt (JSBSim - linear)", c["detection_dt_s"], "s"),
            "",
        ]
    if points is not None and len(points) > 1:
        lines += _point_lines(points)
    if summary.get("failures"):
        lines += ["## Failed cases", ""]
        for f in summary["failures"]:
            msg = "; ".join(f"{k}: {v}" for k, v in f.items() if k != "case")
            lines.append(f"- case {f['case']}: {' '.join(msg.split())[:300]}")
        lines.append("")
    lines += ["## Figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in figures] + [""]
    lines += [
        "## Definitions",
        "",
        "- *Detected*: a `detected` event on a faulted surface at or after its physical "
        "onset; delays are from the physical onset (first 0.01-s frame at or after the "
        "scheduled time).",
        "- *False alarm*: a `detected` event on a surface without a fault, or on a faulted "
        "surface before its onset. The false-alarm rate counts runs with at least one.",
        "- *Diagnosis accuracy*: detected faulted runs whose every faulted surface got the "
        "true kind as its first diagnosis; `mixed` = the surfaces disagree.",
        "- *Stall-load end*: first `stall_load_ended` minus the physical end; negative when "
        "the supervisor declares the end while the surface is commanded back out of the jam.",
        f"- *nz violation*: peak nz beyond the limits above {spec['nz_tolerance_g']:g} g.",
        "- Intervals: Wilson and Clopper-Pearson for rates; distribution-free "
        "(order-statistic) interval for medians.",
        "",
    ]
    return "\n".join(lines)


def write_report(campaign_dir: str | Path, out_dir: str | Path | None = None) -> Report:
    """Write ``report.md`` and the figures of a campaign (default into ``DIR/report``).

    Raises:
        ConfigError: ``campaign_dir`` is not a campaign directory.
    """
    store = CampaignStore(campaign_dir)
    if not store.manifest_path.exists():
        raise ConfigError(f"{campaign_dir} is not a campaign directory (no manifest.json)")
    out = Path(out_dir) if out_dir is not None else store.root / "report"
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(store)
    if store.summary_path.exists():  # the wall time of the run that wrote it
        prev = json.loads(store.summary_path.read_text())
        summary["last_run"] = {
            k: prev.get(k) for k in ("ran", "wall_time_s", "workers", "throughput_cases_per_min")
        }
    spec = store.spec()
    table = store.table()
    ok = table[table["status"] == "ok"]
    primary = summary["plant"]
    figures: list[Path] = []

    def save(fig: Figure, name: str) -> None:
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        figures.append(p)

    by_plant = {
        p: campaign_statistics(ok[ok["plant"] == p], confidence=float(spec["confidence"]))
        for p in summary["by_plant"]
    }
    if by_plant:
        save(plot_confusion(by_plant), "confusion_matrix.png")
    main = ok[ok["plant"] == primary] if primary else ok
    save(plot_delays(main), "delays.png")
    save(plot_nz_violation(main, float(spec["nz_tolerance_g"])), "nz_violation.png")
    save(plot_tracking(main), "tracking_error.png")
    cmp = comparison_table(store.records())
    if len(cmp) and "nz_max_abs_diff_g" in cmp:
        save(plot_campaign_comparison(cmp), "comparison.png")
    points = None
    if len(table) and table[["altitude_ft", "cas_kt"]].drop_duplicates().shape[0] > 1:
        rows = table[table["plant"] == primary] if primary else table
        points = flight_point_table(rows, float(spec["confidence"]))
        save(plot_envelope_heatmap(points), "envelope_heatmap.png")
        points.to_csv(out / "flight_points.csv", index=False)
    md = render_markdown(summary, spec, [str(f) for f in figures], store.manifest(), points)
    path = out / "report.md"
    path.write_text(md)
    head = {
        k: summary[k]
        for k in (
            "campaign",
            "cases",
            "campaign_cases",
            "finished",
            "completed",
            "failed",
            "detection_rate",
            "false_alarm_rate",
            "diagnosis_accuracy",
            "nz_violation_rate",
        )
    }
    manifest = store.manifest()
    prov = {"code": manifest.get("code") or {}, "environment": manifest.get("environment") or {}}
    return Report(path, tuple(figures), head, summary["by_plant"], prov)


__all__ = [
    "ENVELOPE_TARGETS",
    "Report",
    "flight_point_table",
    "plot_campaign_comparison",
    "plot_comparison",
    "plot_confusion",
    "plot_delays",
    "plot_envelope_heatmap",
    "plot_nz_violation",
    "plot_tracking",
    "render_markdown",
    "write_report",
]
