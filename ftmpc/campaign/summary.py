"""The campaign summary (``summary.json``, ``ftmpc campaign --json``): counts, headline
rates and statistics per plant, read from a campaign directory."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ftmpc.campaign._json import jsonable
from ftmpc.campaign.stats import campaign_statistics, distribution, headline
from ftmpc.campaign.store import CampaignStore, comparison_table, results_table

if TYPE_CHECKING:
    import pandas as pd

    from ftmpc.campaign.run import CampaignRun


def summarize(
    store: CampaignStore,
    run: CampaignRun | None = None,
    *,
    records: Mapping[int, Mapping[str, Any]] | None = None,
    table: pd.DataFrame | None = None,
) -> dict[str, Any]:
    """The campaign summary: counts, the headline rates, statistics per plant.

    The top-level rates are those of the JSBSim plant if the campaign ran on it, else of
    the linear plant; ``by_plant`` has the full statistics of each.

    ``records`` (every record of the directory, by index) and ``table`` (their
    :func:`~ftmpc.campaign.store.results_table`) are read from the directory when not
    given; :func:`ftmpc.campaign.run.run_campaign` passes the ones it has just written
    instead of reading them back (the records twice and the table rebuilt: ~0.13 s of a
    24-case campaign's serial end, session 10; the same summary, tested).
    """
    records = dict(sorted((store.records() if records is None else records).items()))
    table = results_table(records) if table is None else table
    spec = store.spec()
    by_plant = {}
    for plant in ("jsbsim", "linear"):
        sub = table[table["plant"] == plant]
        if len(sub):
            by_plant[plant] = campaign_statistics(sub, confidence=float(spec.get("confidence", 0.95)))
    n_total = int(spec["cases"])
    out: dict[str, Any] = {
        "campaign": spec["name"],
        "out": str(store.root),
        "cases": run.cases if run is not None else n_total,
        "campaign_cases": n_total,
        "finished": len(records),
        "completed": run.completed if run is not None else sum(r["status"] == "ok" for r in records.values()),
        "failed": run.failed if run is not None else sum(r["status"] != "ok" for r in records.values()),
    }
    primary = "jsbsim" if "jsbsim" in by_plant else ("linear" if "linear" in by_plant else None)
    empty = dict.fromkeys(("detection_rate", "false_alarm_rate", "diagnosis_accuracy", "nz_violation_rate"))
    out.update(headline(by_plant[primary]) if primary else empty)
    out["plant"] = primary
    if run is not None:
        out.update(
            {
                "ran": run.ran,
                "already_done": run.already_done,
                "lost": list(run.lost),
                "wall_time_s": run.wall_time_s,
                "workers": run.workers,
                "throughput_cases_per_min": run.throughput_cases_per_min,
                "twin_runs": run.twin_runs,
            }
        )
    out["failures"] = [
        {
            "case": r["case"],
            **{
                p: (x["error"] or {}).get("type", "") + ": " + (x["error"] or {}).get("message", "")
                for p, x in r["runs"].items()
                if x["status"] != "ok"
            },
        }
        for r in records.values()
        if r["status"] != "ok"
    ][:50]
    cmp = comparison_table(records)
    if len(cmp) and "nz_max_abs_diff_g" in cmp:
        out["comparison"] = {
            "cases": len(cmp),
            "nz_max_abs_diff_g": distribution(cmp["nz_max_abs_diff_g"]),
            "nz_rms_diff_g": distribution(cmp["nz_rms_diff_g"]),
            "eps_nl_max_jsbsim": distribution(cmp["eps_nl_max_jsbsim"]),
            "eps_nl_max_linear": distribution(cmp["eps_nl_max_linear"]),
            "tightening_max_g_jsbsim": distribution(cmp["eps_nl_tightening_max_g_jsbsim"]),
            "detection_dt_s": distribution(cmp["detection_dt_s"]),
        }
    out["by_plant"] = by_plant
    return jsonable(out)
