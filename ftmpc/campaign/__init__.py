"""Campaigns: a TOML spec -> cases with derived seeds -> parallel, resumable execution.

One job per module, dependencies pointing down:

* :mod:`~ftmpc.campaign.spec`: the TOML grammar -> a validated :class:`CampaignSpec`
  (format: ``docs/campaign-format.md``);
* :mod:`~ftmpc.campaign.cases`: seeding and the cases (:class:`CaseSpec` holds a
  :class:`~ftmpc.scenarios.Scenario`);
* :mod:`~ftmpc.campaign.stats`: statistics per case and per campaign (pure functions);
* :mod:`~ftmpc.campaign.provenance`: a campaign's identity, the code and environment;
* :mod:`~ftmpc.campaign.store`: the campaign directory (records, tables, manifest);
* :mod:`~ftmpc.campaign.summary`: ``summary.json``;
* :mod:`~ftmpc.campaign.pool`: the worker processes' start method and environment;
* :mod:`~ftmpc.campaign.run`: the case runner (factory, caches passed in) and the
  orchestration over ``concurrent.futures`` executors;
* :mod:`~ftmpc.campaign.calibration`: FD thresholds from a fault-free campaign;
* :mod:`~ftmpc.campaign.report`: Markdown report and figures (imports matplotlib; not
  imported here).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ftmpc._lazy import lazy_exports

if TYPE_CHECKING:
    from ftmpc.campaign.calibration import CampaignCalibration, calibrate_campaign, holdout_split
    from ftmpc.campaign.cases import CaseSpec, case_at, case_seed_sequence, generate_cases
    from ftmpc.campaign.provenance import campaign_identity, code_version
    from ftmpc.campaign.run import (
        CampaignRun,
        CaseRunner,
        build_case_record,
        execute_case,
        make_runner,
        run_campaign,
        run_single_case,
    )
    from ftmpc.campaign.spec import (
        CampaignSpec,
        ControllerSpec,
        Dist,
        load_campaign,
        parse_campaign,
        resolve_surfaces,
    )
    from ftmpc.campaign.store import CampaignStore, comparison_table, deterministic_view, results_table
    from ftmpc.campaign.summary import summarize

_HOME: dict[str, str] = {
    "CampaignCalibration": "calibration",
    "calibrate_campaign": "calibration",
    "holdout_split": "calibration",
    "CaseSpec": "cases",
    "case_at": "cases",
    "case_seed_sequence": "cases",
    "generate_cases": "cases",
    "campaign_identity": "provenance",
    "code_version": "provenance",
    "CampaignRun": "run",
    "CaseRunner": "run",
    "build_case_record": "run",
    "execute_case": "run",
    "make_runner": "run",
    "run_campaign": "run",
    "run_single_case": "run",
    "CampaignSpec": "spec",
    "ControllerSpec": "spec",
    "Dist": "spec",
    "load_campaign": "spec",
    "parse_campaign": "spec",
    "resolve_surfaces": "spec",
    "CampaignStore": "store",
    "comparison_table": "store",
    "deterministic_view": "store",
    "results_table": "store",
    "summarize": "summary",
}
"""Where each public name lives. The names are loaded on first use (PEP 562), so that
:mod:`ftmpc.campaign.pool` (the worker server, started first thing by ``ftmpc campaign``)
imports without the rest of the package (pandas, scipy.stats)."""


__getattr__, __dir__ = lazy_exports(__name__, _HOME)


__all__ = [
    "CampaignCalibration",
    "CampaignRun",
    "CampaignSpec",
    "CampaignStore",
    "CaseRunner",
    "CaseSpec",
    "ControllerSpec",
    "Dist",
    "build_case_record",
    "calibrate_campaign",
    "campaign_identity",
    "case_at",
    "case_seed_sequence",
    "code_version",
    "comparison_table",
    "deterministic_view",
    "execute_case",
    "generate_cases",
    "holdout_split",
    "load_campaign",
    "make_runner",
    "parse_campaign",
    "resolve_surfaces",
    "results_table",
    "run_campaign",
    "run_single_case",
    "summarize",
]
