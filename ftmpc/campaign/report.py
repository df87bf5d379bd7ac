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
  eps_nl tightening, per case.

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
    summary: Mapping[str, Any], spec: Mapping[str, Any], figures: list[str], manifest: Mapping[str, Any]
) -> str:
    """The Markdown report of a campaign summary (:func:`ftmpc.campaign.summarize`)."""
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
            _dist_row("OSQP iterations max", st["iterations_max"], "-"),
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
    md = render_markdown(summary, spec, [str(f) for f in figures], store.manifest())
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
    "Report",
    "plot_campaign_comparison",
    "plot_comparison",
    "plot_confusion",
    "plot_delays",
    "plot_nz_violation",
    "plot_tracking",
    "render_markdown",
    "write_report",
]
