"""Figures equivalent to the paper's Fig. 4-7, from :class:`ftmpc.results.RunResult` data.

* :func:`plot_nz` (Fig. 4 / 6): true nz, the pilot reference, the nz limits, and the
  fault-free run for comparison.
* :func:`plot_elevators` (Fig. 5 / 7): inner, outer and total (share-weighted) elevator
  deflection against the fault-free run, the artificial-reference bounds g_θ of the inner
  and outer surfaces, the residuals J with their thresholds, and the supervisor's modes
  shaded over time.

Matplotlib runs on the Agg backend (no screen needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from aircraft.parameters import GEOMETRY, SURFACES
from ftmpc.results import RunResult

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
        ax.plot(_t(fault_free), fault_free.series["nz_true"], "-.", color="tab:green", lw=1.2,
                label="fault-free")
    ax.plot(t, result.series["nz_true"], color="tab:blue", lw=1.2,
            label=f"{result.scenario} ({result.plant})")
    _shade_modes(ax, result)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("nz [g]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"Vertical load factor: {result.scenario}, {result.plant} plant, "
                 f"baseline {result.meta.get('baseline', 'none')}")
    return fig


def _pair_mean(r: RunResult, prefix: str, pair: tuple[str, str]) -> np.ndarray:
    return np.mean([r.series[f"{prefix}_{s}"].to_numpy() for s in pair], axis=0)


def _total(r: RunResult) -> np.ndarray:
    return np.sum([GEOMETRY[s].share * r.series[f"pos_{s}"].to_numpy() for s in SURFACES], axis=0)


def _shade_modes(ax: plt.Axes, r: RunResult, surfaces: tuple[str, ...] = SURFACES) -> None:
    t = _t(r)
    for s in surfaces:
        col = f"mode_{s}"
        if col not in r.series:
            continue
        modes = r.series[col].to_numpy()
        for mode, colour in _MODE_COLOURS.items():
            on = modes == mode
            if not on.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.15, lw=0)


def plot_elevators(result: RunResult, fault_free: RunResult | None = None) -> Figure:
    """Fig. 5/7: inner, outer, total deflection; residuals J with thresholds; modes shaded."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    t = _t(result)
    for ax, pair, name in ((axes[0], ("li", "ri"), "inner"), (axes[1], ("lo", "ro"), "outer")):
        if fault_free is not None:
            ax.plot(_t(fault_free), _pair_mean(fault_free, "pos", pair), "-.", color="tab:green",
                    lw=1.2, label="fault-free")
        for s in pair:
            ax.plot(t, result.series[f"pos_{s}"], lw=1.1, label=f"δ_{s}")
        if f"ref_lower_{pair[0]}" in result.series:
            ax.plot(t, result.series[f"ref_lower_{pair[0]}"], color="k", lw=0.7, ls=":",
                    label="g_θ bounds")
            ax.plot(t, result.series[f"ref_upper_{pair[0]}"], color="k", lw=0.7, ls=":")
        lo = _pair_mean(result, "pos", pair).min()
        hi = _pair_mean(result, "pos", pair).max()
        pad = max(1.0, 0.3 * (hi - lo))
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"{name} [deg]")
        ax.legend(loc="upper right", fontsize=7, ncol=4)
        _shade_modes(ax, result, pair)
    ax = axes[2]
    if fault_free is not None:
        ax.plot(_t(fault_free), _total(fault_free), "-.", color="tab:green", lw=1.2, label="fault-free")
    ax.plot(t, _total(result), color="tab:blue", lw=1.1, label="total (share-weighted)")
    ax.set_ylabel("total [deg]")
    ax.legend(loc="upper right", fontsize=7)
    ax = axes[3]
    thresholds = result.meta.get("thresholds_deg")
    for i, s in enumerate(SURFACES):
        col = f"J_{s}"
        if col in result.series:
            (line,) = ax.plot(t, result.series[col], lw=1.0, label=f"J_{s}")
            if thresholds is not None:
                ax.axhline(thresholds[i], color=line.get_color(), lw=0.7, ls="--")
    _shade_modes(ax, result)
    ax.set_ylabel("J [deg RMS]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=7, ncol=4)
    axes[0].set_title(f"Elevators and residuals: {result.scenario}, {result.plant} plant\n"
                      "shaded: orange diagnosis, grey stall load, red stuck", fontsize=10)
    return fig


def save_figures(result: RunResult, directory: str | Path,
                 fault_free: RunResult | None = None) -> list[Path]:
    """Write ``nz.png`` and ``elevators.png`` into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in (("nz.png", plot_nz(result, fault_free)),
                      ("elevators.png", plot_elevators(result, fault_free))):
        fig.savefig(d / name, dpi=110)
        plt.close(fig)
        paths.append(d / name)
    return paths
