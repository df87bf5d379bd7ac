"""Figures equivalent to the paper's Fig. 4-7, from :class:`ftmpc.results.RunResult` data.

* :func:`plot_nz` (Fig. 4 / 6): true nz, the pilot reference, the nz limits, and the
  fault-free run for comparison.
* :func:`plot_elevators` (Fig. 5 / 7): inner, outer and total (share-weighted) elevator
  deflection against the fault-free run, the artificial-reference bounds g_θ of the inner
  and outer surfaces, the residuals J with their thresholds, and the supervisor's modes
  shaded over time. Each ``detected`` event is marked on the J panel with the test that
  fired, read from the event's detail (``reason`` = ``threshold`` (5) or ``redundancy``,
  ``statistic_deg``, ``threshold_deg``); a record without them is marked "test not
  recorded".

Every shading and line has a legend entry.

Matplotlib runs on the Agg backend (no screen needed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from aircraft.parameters import GEOMETRY, SURFACES
from ftmpc.results import Event, RunResult

_MODE_COLOURS = {"DIAGNOSIS": "tab:orange", "STALL_LOAD": "0.75", "STUCK": "tab:red"}


def _t(r: RunResult) -> np.ndarray:
    return r.series.index.to_numpy()


def plot_nz(result: RunResult, fault_free: RunResult | None = None) -> Figure:
    """Fig. 4/6: load-factor tracking with limits, against the fault-free run."""
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    t = _t(result)
    lo, hi = result.meta["nz_limits_g"]
    ax.plot(t, result.series["nz_ref"], "k--", lw=1, label="reference ν")
    ax.axhline(lo, color="r", lw=0.8, ls=":", label="nz limits")
    ax.axhline(hi, color="r", lw=0.8, ls=":")
    if fault_free is not None:
        ax.plot(
            _t(fault_free), fault_free.series["nz_true"], "-.", color="tab:green", lw=1.2, label="fault-free"
        )
    ax.plot(
        t, result.series["nz_true"], color="tab:blue", lw=1.2, label=f"{result.scenario} ({result.plant})"
    )
    shaded = _shade_modes(ax, result)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("nz [g]")
    _legend(ax, shaded, fontsize=8)
    ax.set_title(
        f"Vertical load factor: {result.scenario}, {result.plant} plant, "
        f"baseline {result.meta.get('baseline', 'none')}"
    )
    return fig


def _pair_mean(r: RunResult, prefix: str, pair: tuple[str, str]) -> np.ndarray:
    return np.mean([r.series[f"{prefix}_{s}"].to_numpy() for s in pair], axis=0)


def _total(r: RunResult) -> np.ndarray:
    return np.sum([GEOMETRY[s].share * r.series[f"pos_{s}"].to_numpy() for s in SURFACES], axis=0)


def _shade_modes(ax: plt.Axes, r: RunResult, surfaces: tuple[str, ...] = SURFACES) -> set[str]:
    """Shade the supervisor's modes of ``surfaces`` over time; the modes shaded."""
    t = _t(r)
    shaded: set[str] = set()
    for s in surfaces:
        col = f"mode_{s}"
        if col not in r.series:
            continue
        modes = r.series[col].to_numpy()
        for mode, colour in _MODE_COLOURS.items():
            on = modes == mode
            if not on.any():
                continue
            shaded.add(mode)
            edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.15, lw=0)
    return shaded


_MODE_LABELS = {
    "DIAGNOSIS": "shaded: diagnosis",
    "STALL_LOAD": "shaded: stall load",
    "STUCK": "shaded: stuck",
}


def _legend(ax: plt.Axes, shaded: set[str], extra: list[Line2D] | None = None, **kwargs: object) -> None:
    """The axes' legend plus one entry per shaded mode (and ``extra`` handles)."""
    handles, labels = ax.get_legend_handles_labels()
    for mode, colour in _MODE_COLOURS.items():
        if mode in shaded:
            handles.append(Patch(color=colour, alpha=0.3, lw=0))
            labels.append(_MODE_LABELS[mode])
    for h in extra or []:
        handles.append(h)
        labels.append(str(h.get_label()))
    ax.legend(handles, labels, loc="upper right", **kwargs)


def detail_fields(event: Event) -> dict[str, str]:
    """An event's detail as fields: a mapping as is, or ``"k=v k=v"`` text split."""
    d: object = event.detail
    if isinstance(d, dict):
        return {str(k): str(v) for k, v in d.items()}
    out = {}
    for part in str(d or "").replace(",", " ").split():
        if "=" in part:
            k, v = part.split("=", 1)
            out[k] = v
    return out


def _number(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def _mark_detections(ax: plt.Axes, r: RunResult, colours: dict[str, Any]) -> list[Line2D]:
    """Mark each ``detected`` event on the J panel with the test that fired."""
    markers = {"threshold": "v", "redundancy": "D"}
    seen: dict[str, Line2D] = {}
    for e in r.events_of("detected"):
        f = detail_fields(e)
        reason = f.get("reason", "test not recorded")
        colour = colours.get(e.surface, "k")
        ax.axvline(e.t, color=colour, lw=0.8, ls="-.", alpha=0.8)
        y = _number(f.get("statistic_deg"))
        if y is not None:
            ax.plot([e.t], [y], marker=markers.get(reason, "o"), color=colour, ms=6)
        ax.annotate(
            f"{e.surface} {reason}",
            (e.t, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -10),
            textcoords="offset points",
            fontsize=7,
            color=colour,
            rotation=90,
            va="top",
        )
        if reason not in seen:
            seen[reason] = Line2D(
                [],
                [],
                color="0.3",
                lw=0.8,
                ls="-.",
                marker=markers.get(reason, "o"),
                label=f"detected: {reason}"
                + (" test (5)" if reason == "threshold" else " check" if reason == "redundancy" else ""),
            )
    # (records written before the detected event carried its reason: "test not recorded")
    return list(seen.values())


def plot_elevators(result: RunResult, fault_free: RunResult | None = None) -> Figure:
    """Fig. 5/7: inner, outer, total deflection; residuals J with thresholds; modes shaded."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    t = _t(result)
    for ax, pair, name in ((axes[0], ("li", "ri"), "inner"), (axes[1], ("lo", "ro"), "outer")):
        if fault_free is not None:
            ax.plot(
                _t(fault_free),
                _pair_mean(fault_free, "pos", pair),
                "-.",
                color="tab:green",
                lw=1.2,
                label="fault-free",
            )
        for s in pair:
            ax.plot(t, result.series[f"pos_{s}"], lw=1.1, label=f"δ_{s}")
        if f"ref_lower_{pair[0]}" in result.series:
            ax.plot(t, result.series[f"ref_lower_{pair[0]}"], color="k", lw=0.7, ls=":", label="g_θ bounds")
            ax.plot(t, result.series[f"ref_upper_{pair[0]}"], color="k", lw=0.7, ls=":")
        lo = _pair_mean(result, "pos", pair).min()
        hi = _pair_mean(result, "pos", pair).max()
        pad = max(1.0, 0.3 * (hi - lo))
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"{name} [deg]")
        _legend(ax, _shade_modes(ax, result, pair), fontsize=7, ncol=4)
    ax = axes[2]
    if fault_free is not None:
        ax.plot(_t(fault_free), _total(fault_free), "-.", color="tab:green", lw=1.2, label="fault-free")
    ax.plot(t, _total(result), color="tab:blue", lw=1.1, label="total (share-weighted)")
    ax.set_ylabel("total [deg]")
    ax.legend(loc="upper right", fontsize=7)
    ax = axes[3]
    thresholds = result.meta.get("thresholds_deg")
    colours: dict[str, Any] = {}
    for i, s in enumerate(SURFACES):
        col = f"J_{s}"
        if col in result.series:
            (line,) = ax.plot(t, result.series[col], lw=1.0, label=f"J_{s}")
            colours[s] = line.get_color()
            if thresholds is not None:
                ax.axhline(thresholds[i], color=line.get_color(), lw=0.7, ls="--")
    extra = (
        [Line2D([], [], color="0.3", lw=0.7, ls="--", label="threshold J_th")]
        if thresholds is not None
        else []
    )
    extra += _mark_detections(ax, result, colours)
    shaded = _shade_modes(ax, result)
    ax.set_ylabel("J [deg RMS]")
    ax.set_xlabel("time [s]")
    _legend(ax, shaded, extra, fontsize=7, ncol=4)
    axes[0].set_title(
        f"Elevators and residuals: {result.scenario}, {result.plant} plant\n"
        "shaded: orange diagnosis, grey stall load, red stuck",
        fontsize=10,
    )
    return fig


def save_figures(result: RunResult, directory: str | Path, fault_free: RunResult | None = None) -> list[Path]:
    """Write ``nz.png`` and ``elevators.png`` into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in (
        ("nz.png", plot_nz(result, fault_free)),
        ("elevators.png", plot_elevators(result, fault_free)),
    ):
        fig.savefig(d / name, dpi=110)
        plt.close(fig)
        paths.append(d / name)
    return paths
