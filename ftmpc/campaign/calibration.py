"""Threshold calibration at scale: FD thresholds from a fault-free campaign, with a
held-out false-alarm rate (paper, Section 3.3; :func:`calibrate_campaign`)."""

from __future__ import annotations

import concurrent.futures as cf
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.parameters import SURFACES
from ftmpc.calibration import DEFAULT_MARGIN
from ftmpc.campaign._json import jsonable
from ftmpc.campaign.cases import HOLDOUT_BRANCH
from ftmpc.campaign.run import run_campaign
from ftmpc.campaign.spec import CampaignSpec
from ftmpc.campaign.stats import Proportion
from ftmpc.campaign.store import CampaignStore, atomic_write_text
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.fault_detection import calibrate_thresholds


@dataclass(frozen=True)
class CampaignCalibration:
    """FD thresholds from a fault-free campaign, with a held-out false-alarm rate.

    Attributes:
        thresholds_deg: li, ri, lo, ro [deg RMS] = max(margin * peak J, floor).
        margin: the multiplier on the peak [-].
        peaks_deg: peak J per surface over the calibration cases [deg RMS].
        calibration_cases, holdout_cases: case indices of each set.
        holdout_threshold_exceedances: held-out cases whose peak J (no-reconfiguration
            runs) reaches a new threshold on some surface (test (5) alone).
        holdout_false_alarm_rate: :class:`~ftmpc.campaign.stats.Proportion` dict of the
            held-out cases rerun in the active scheme with the new thresholds that
            recorded any detection (test (5) and the redundancy check); None if not rerun.
        plant: the plant.
    """

    thresholds_deg: tuple[float, float, float, float]
    margin: float
    peaks_deg: tuple[float, float, float, float]
    calibration_cases: tuple[int, ...]
    holdout_cases: tuple[int, ...]
    holdout_threshold_exceedances: dict[str, Any]
    holdout_false_alarm_rate: dict[str, Any] | None
    plant: str
    budget: dict[str, Any] | None = None  # issue 8: thresholds from a false-alarm budget

    def as_dict(self) -> dict[str, Any]:
        """JSON form; ``thresholds_deg`` as in ``ftmpc/data/thresholds.json``."""
        return jsonable(
            {
                "thresholds_deg": list(self.thresholds_deg),
                "margin": self.margin,
                "method": "budget" if self.budget is not None else "peak_x_margin",
                "budget": self.budget,
                "peaks_deg": list(self.peaks_deg),
                "surfaces": list(SURFACES),
                "plant": self.plant,
                "calibration_cases": len(self.calibration_cases),
                "holdout_cases": len(self.holdout_cases),
                "holdout_threshold_exceedances": self.holdout_threshold_exceedances,
                "holdout_false_alarm_rate": self.holdout_false_alarm_rate,
            }
        )


def holdout_split(spec: CampaignSpec, n: int, fraction: float) -> tuple[list[int], list[int]]:
    """Split case indices ``0..n-1`` into calibration and held-out sets (seeded, stable).

    The held-out set is the first ``round(fraction * n)`` (at least 1 if ``fraction > 0``
    and ``n >= 2``) of a permutation drawn from ``SeedSequence(seed, spawn_key=(2**32+1,))``.
    """
    if not (0.0 <= fraction < 1.0):
        raise ConfigError(f"--holdout must be in [0, 1), got {fraction!r}")
    k = round(fraction * n)
    if fraction > 0 and n >= 2:
        k = min(max(k, 1), n - 1)
    ss = np.random.SeedSequence(spec.seed, spawn_key=(HOLDOUT_BRANCH,))
    perm = np.random.default_rng(ss).permutation(n)
    hold = sorted(int(i) for i in perm[:k])
    cal = sorted(int(i) for i in perm[k:])
    return cal, hold


def calibrate_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    margin: float = DEFAULT_MARGIN,
    holdout_fraction: float = 0.3,
    rerun_holdout: bool = True,
    workers: int = 1,
    resume: bool = False,
    limit: int | None = None,
    executor: cf.Executor | None = None,
    progress: bool = True,
    budget_per_hour: float | None = None,
) -> CampaignCalibration:
    """Set FD thresholds from a fault-free campaign and report a held-out false-alarm rate.

    Every case runs with the supervisor in ``no-reconfiguration`` mode (as
    :func:`ftmpc.calibration.calibrate`: a detection does not change the flight) into
    ``out_dir/calibration``; the thresholds are ``max(margin * peak J, floor)``
    (:func:`ftmpc.fault_detection.calibrate_thresholds`) over the calibration cases; the
    held-out cases are then rerun with the new thresholds in the active scheme into
    ``out_dir/holdout``, and any detection there is a false alarm. The result is written
    to ``out_dir/thresholds.json``. With ``budget_per_hour`` (issue 8) the thresholds come
    instead from a Gumbel fit of the calibration cases' peak J at that false-alarm budget
    (:func:`ftmpc.fault_detection.thresholds_from_budget`); ``margin`` is then unused.

    Raises:
        ConfigError: the campaign has faults or runs on both plants, or a bad argument.
    """
    if spec.fault_kind.values != ("none",):
        raise ConfigError(
            f"[fault] kind: a calibration campaign must be fault-free (kind = "
            f'"none"), got {list(spec.fault_kind.values)}'
        )
    if spec.plant == "both":
        raise ConfigError("[campaign] plant: calibrate on one plant (jsbsim or linear), not both")
    root = Path(out_dir)
    cal_spec = spec.with_controller(baseline="no-reconfiguration")
    n = min(spec.n_cases, limit) if limit is not None else spec.n_cases
    run_campaign(
        cal_spec,
        root / "calibration",
        workers=workers,
        resume=resume,
        limit=n,
        executor=executor,
        progress=progress,
    )
    table = CampaignStore(root / "calibration").table()
    table = table[(table["status"] == "ok") & (table["case"] < n)]
    cal_idx, hold_idx = holdout_split(spec, n, holdout_fraction)
    cols = [f"J_peak_{s}" for s in SURFACES]
    cal = table[table["case"].isin(cal_idx)]
    if cal.empty:
        raise FtmpcError(f"no calibration case finished; see the records in {root / 'calibration' / 'cases'}")
    peaks = cal[cols].to_numpy(dtype=float)
    budget = None
    if budget_per_hour is None:
        thresholds = calibrate_thresholds([peaks], margin)
    else:  # issue 8: from a stated false-alarm budget
        from ftmpc.fault_detection import thresholds_from_budget

        thresholds, budget = thresholds_from_budget(peaks, spec.duration_s, budget_per_hour=budget_per_hour)
    hold = table[table["case"].isin(hold_idx)]
    exceed = (hold[cols].to_numpy(dtype=float) >= np.asarray(thresholds)).any(axis=1)
    exceedances = Proportion(int(exceed.sum()), len(hold), spec.confidence).as_dict()
    fa: dict[str, Any] | None = None
    if rerun_holdout and hold_idx:
        h_spec = spec.with_controller(baseline="none", thresholds_deg=tuple(thresholds))
        run_campaign(
            h_spec,
            root / "holdout",
            workers=workers,
            resume=resume,
            indices=hold_idx,
            executor=executor,
            progress=progress,
        )
        ht = CampaignStore(root / "holdout").table()
        ht = ht[ht["status"] == "ok"]
        fa = Proportion(
            int(ht["false_alarm"].fillna(False).astype(bool).sum()), len(ht), spec.confidence
        ).as_dict()
    result = CampaignCalibration(
        thresholds_deg=thresholds,
        margin=float(margin),
        peaks_deg=tuple(float(v) for v in peaks.max(axis=0)),  # type: ignore[arg-type]
        calibration_cases=tuple(int(i) for i in cal["case"]),
        holdout_cases=tuple(int(i) for i in hold["case"]),
        holdout_threshold_exceedances=exceedances,
        holdout_false_alarm_rate=fa,
        plant=spec.plant,
        budget=budget,
    )
    atomic_write_text(root / "thresholds.json", json.dumps(result.as_dict(), indent=1) + "\n")
    return result
