"""Command-line registrars for campaigns, reports, linear-vs-nonlinear comparison and
threshold calibration at scale (appended to ``ftmpc.cli._REGISTRARS``).

``ftmpc campaign CONFIG.toml --out DIR [--workers N] [--resume [--retry-failed]]
[--limit K] [--case I] [--scheduler ADDRESS] [--no-progress] [--json]``,
``ftmpc report DIR [--out OUT] [--json]``,
``ftmpc compare SCENARIO [--duration-s T] [--out DIR] [--json]``,
``ftmpc calibrate-campaign CONFIG.toml --out DIR [--margin M] [--holdout F] [--no-rerun]
[--workers N] [--resume] [--limit K] [--scheduler ADDRESS] [--no-progress] [--json]``.

Errors are :class:`~ftmpc.errors.FtmpcError` / ``ValueError`` subclasses, which
:func:`ftmpc.cli.main` prints as one line on stderr with exit status 2; a campaign with
failed cases exits with status 3 (:data:`EXIT_FAILED_CASES`) after listing them. This module
does not import :mod:`ftmpc.cli` (which imports it); what both share is in
:mod:`ftmpc.cli_common`.
"""

from __future__ import annotations

import argparse
import atexit
import concurrent.futures as cf
import functools
import gc
import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ftmpc.cli_common import (
    DEFAULT_MARGIN,
    DEFAULT_SOLVER,
    SCENARIO_NAMES,
    add_violation_probability_option,
    controller_config,
)
from ftmpc.cli_common import SOLVER_CHOICES as SOLVER_NAMES
from ftmpc.cli_common import add_json as _json
from ftmpc.cli_common import add_no_progress as _no_progress
from ftmpc.cli_common import emit as _emit
from ftmpc.cli_common import json_default as _default
from ftmpc.errors import ConfigError, FtmpcError

EXIT_FAILED_CASES = 3
"""Exit status of a campaign that finished with failed cases (``ftmpc.cli`` documents it)."""


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


@contextmanager
def dask_executor(address: str) -> Iterator[cf.Executor]:
    """A ``concurrent.futures`` executor on the Dask scheduler at ``address`` (extra ``dask``).

    Raises:
        ConfigError: dask.distributed is not installed.
        FtmpcError: the scheduler cannot be reached.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'ftmpc[dask]'") from None
    try:  # connect timeout: dask's distributed.comm.timeouts.connect (default 30 s)
        client = Client(address)
    except (OSError, TimeoutError, ValueError) as exc:
        raise FtmpcError(f"cannot connect to the Dask scheduler at {address!r}: {exc}") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


@contextmanager
def _executor(address: str | None) -> Iterator[cf.Executor | None]:
    if address is None:
        yield None
    else:
        with dask_executor(address) as ex:
            yield ex


# --- campaign ---------------------------------------------------------------------------
def _fmt_rate(stats: dict[str, Any], key: str) -> str:
    p = stats.get(key) or {}
    if not p.get("n"):
        return "n/a"
    lo, hi = p["wilson"]
    return f"{p['value']:.3f} ({p['k']}/{p['n']}; 95% CI {lo:.3f}-{hi:.3f})"


def print_summary(summary: dict[str, Any]) -> None:
    """Human-readable campaign summary."""
    print(
        f"campaign {summary['campaign']} in {summary['out']}: {summary['cases']} cases in scope "
        f"({summary['campaign_cases']} in the campaign), {summary['completed']} completed, "
        f"{summary['failed']} failed"
    )
    if summary.get("ran") is not None:
        tput = summary.get("throughput_cases_per_min")
        print(
            f"  ran {summary['ran']} now ({summary['already_done']} done before) in "
            f"{summary['wall_time_s']:.1f} s" + (f", {tput:.1f} cases/min" if tput else "")
        )
    for plant, st in summary.get("by_plant", {}).items():
        print(f"  {plant} plant ({st['completed']} runs):")
        for key in ("detection_rate", "false_alarm_rate", "diagnosis_accuracy", "nz_violation_rate"):
            print(f"    {key:20s} {_fmt_rate(st, key)}")
        d = st["detection_delay_s"]
        if d.get("n"):
            print(
                f"    detection delay      p50 {d['p50']:.3f} s, p95 {d['p95']:.3f} s, max {d['max']:.3f} s"
            )
    for f in summary.get("failures", [])[:10]:
        msg = "; ".join(f"{k}: {v}" for k, v in f.items() if k != "case")
        print(f"  case {f['case']} failed: {' '.join(msg.split())[:200]}")


@functools.cache
def skip_final_collection() -> None:
    """Let this process exit without the interpreter's final garbage collection.

    A campaign process holds numpy, pandas, scipy, python-control and matplotlib's
    objects (~150,000 tracked by the collector); the collections of the interpreter's
    shutdown took 0.2-0.5 s after the campaign had finished (session 10, measured on the
    2-core VM), the largest serial piece of the end. ``gc.freeze()`` registered with
    ``atexit`` moves everything still alive at exit into the collector's permanent
    generation, so the shutdown frees by reference count only (about 0.07 s). It runs at
    exit only, after the command's files are written and closed (nothing in a campaign
    relies on a finalizer at exit), so a long-lived process (a test session calling
    :func:`ftmpc.cli.main`) keeps its collector unchanged until it ends. Registered once
    (cached).
    """
    atexit.register(gc.freeze)


def cmd_campaign(args: argparse.Namespace) -> int:
    """Run (or resume) a campaign; print its summary."""
    skip_final_collection()
    if args.workers > 0 and args.scheduler is None and args.case is None:
        from ftmpc.campaign.pool import start_worker_server

        start_worker_server()  # its imports overlap with the ones below (ftmpc.campaign.pool)
    from ftmpc.campaign import load_campaign, run_campaign, run_single_case

    spec = load_campaign(args.config)
    if args.case is not None:
        if args.resume or args.retry_failed or args.limit is not None:
            raise ConfigError("--case runs one case alone; it takes no --resume, --retry-failed or --limit")
        rec = run_single_case(spec, args.case, args.out)
        if args.json:
            _emit(rec)
        else:
            for plant, run in rec["runs"].items():
                err = run["error"]
                print(
                    f"case {rec['case']} on {plant}: {run['status']}"
                    + (f" ({err['type']}: {err['message']})" if err else "")
                )
            print(f"wrote {args.out}")
        return 0
    with _executor(args.scheduler) as ex:
        run_campaign(
            spec,
            args.out,
            workers=args.workers,
            resume=args.resume or args.retry_failed,
            retry_failed=args.retry_failed,
            limit=args.limit,
            executor=ex,
            progress=_progress(args),
        )
    summary = json.loads((Path(args.out) / "summary.json").read_text())
    if args.json:
        _emit(summary)
    else:
        print_summary(summary)
        d = Path(args.out)
        n = len(list((d / "cases").glob("case-*.json")))
        for name in (
            "manifest.json",
            "campaign.json",
            f"cases/ ({n} records)",
            "results.parquet",
            "comparison.parquet",
            "baselines/",
            "summary.json",
        ):
            if (d / name.split(" ")[0]).exists():
                print(f"wrote {d / name}")
    return _failed_cases_status(summary, args.out)


def _progress(args: argparse.Namespace) -> bool:
    import sys

    return not args.no_progress and sys.stderr.isatty()


def _failed_cases_status(summary: dict[str, Any], out: str) -> int:
    """0, or :data:`EXIT_FAILED_CASES` after listing the failed cases on stderr."""
    import sys

    if not summary.get("failed"):
        return 0
    ids = [str(f["case"]) for f in summary.get("failures", [])]
    more = summary["failed"] - len(ids)
    print(
        f"ftmpc: {summary['failed']} case(s) failed: {', '.join(ids)}"
        + (f" and {more} more" if more > 0 else "")
        + f" (records in {out}/cases); rerun them "
        f"with --resume --retry-failed",
        file=sys.stderr,
    )
    return EXIT_FAILED_CASES


def add_campaign(sub: argparse._SubParsersAction) -> None:
    """Register ``ftmpc campaign``."""
    p = sub.add_parser("campaign", help="run a campaign of closed-loop cases (TOML spec)", allow_abbrev=False)
    p.add_argument("config", metavar="CONFIG.toml", help="campaign spec (format: docs/campaign-format.md)")
    p.add_argument(
        "--out", metavar="DIR", required=True, help="campaign directory (created; locked while a run owns it)"
    )
    p.add_argument(
        "--workers", type=_count, default=1, help="worker processes (0: in this process, for debugging)"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the campaign in DIR (corrupt records are set aside and rerun)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="with --resume (implied): also rerun the cases recorded as failed",
    )
    p.add_argument(
        "--limit",
        type=_positive_int,
        metavar="K",
        help="run only the first K cases (with their full-campaign seeds; default: all)",
    )
    p.add_argument(
        "--case",
        type=int,
        metavar="I",
        help="run case I alone and save its full time series into DIR (not a campaign directory)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a dask.distributed scheduler (extra 'dask') instead of --workers",
    )
    _no_progress(p)
    _json(p)
    p.set_defaults(func=cmd_campaign)


# --- report -----------------------------------------------------------------------------
def cmd_report(args: argparse.Namespace) -> int:
    """Markdown summary and figures of a finished or partial campaign."""
    from ftmpc.campaign.report import write_report

    if args.out:
        _check_out_dir(args.out)
    rep = write_report(args.dir, args.out)
    if args.json:
        _emit(
            {
                "markdown": str(rep.markdown),
                "figures": [str(f) for f in rep.figures],
                "provenance": rep.provenance,
                **rep.headline,
            }
        )
    else:
        for line in rep.provenance_lines():
            print(line)
        print(f"wrote {rep.markdown}")
        for f in rep.figures:
            print(f"wrote {f}")
    return 0


def _check_out_dir(path: str) -> None:
    from ftmpc.cli import check_out_dir

    check_out_dir(path)


def add_report(sub: argparse._SubParsersAction) -> None:
    """Register ``ftmpc report``."""
    p = sub.add_parser(
        "report", help="Markdown summary and figures of a campaign directory", allow_abbrev=False
    )
    p.add_argument("dir", metavar="DIR", help="campaign directory (finished or partial)")
    p.add_argument(
        "--out",
        metavar="OUT",
        help="directory to write report.md and the figures into (created; default: DIR/report)",
    )
    _json(p)
    p.set_defaults(func=cmd_report)


# --- compare ----------------------------------------------------------------------------
def cmd_compare(args: argparse.Namespace) -> int:
    """One scenario on the JSBSim and the linear plant, and their differences."""
    if args.out:
        _check_out_dir(args.out)
    from ftmpc.compare import compare_scenario, format_comparison
    from ftmpc.results import SAVED_FILES
    from ftmpc.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    if args.duration_s is not None:
        scenario = scenario.with_(duration_s=args.duration_s)
    config = controller_config(args)  # --solver, --nz-violation-probability
    comparison, nonlinear, linear = compare_scenario(scenario, config=config)
    out = comparison.as_dict()
    if args.out:
        d = Path(args.out)
        nonlinear.save(d / "jsbsim")
        linear.save(d / "linear")
        from ftmpc.campaign.report import plot_comparison

        fig = plot_comparison(nonlinear, linear)
        fig.savefig(d / "compare.png", dpi=110)
        (d / "comparison.json").write_text(json.dumps(out, indent=1, default=_default) + "\n")
        out["files"] = [str(d / plant / f) for plant in ("jsbsim", "linear") for f in SAVED_FILES]
        out["files"] += [str(d / "comparison.json"), str(d / "compare.png")]
    if args.json:
        _emit(out)
    else:
        print(format_comparison(comparison))
        for f in out.get("files", []):
            print(f"wrote {f}")
    return 0


def add_compare(sub: argparse._SubParsersAction) -> None:
    """Register ``ftmpc compare``."""
    p = sub.add_parser("compare", help="run one scenario on both plants and compare", allow_abbrev=False)
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        choices=SCENARIO_NAMES,
        help=f"built-in scenario: {', '.join(SCENARIO_NAMES)}",
    )
    p.add_argument(
        "--duration-s",
        type=float,
        metavar="T",
        help="shorten the run to T seconds (default: the scenario's, 60 s)",
    )
    p.add_argument(
        "--out", metavar="DIR", help="save both runs, comparison.json and compare.png into DIR (created)"
    )
    p.add_argument(
        "--solver",
        choices=SOLVER_NAMES,
        default=DEFAULT_SOLVER,
        help="MPC QP backend: osqp (sparse) or daqp (condensed, exact)",
    )
    add_violation_probability_option(p)
    _json(p)
    p.set_defaults(func=cmd_compare)


# --- calibrate-campaign -----------------------------------------------------------------
def cmd_calibrate_campaign(args: argparse.Namespace) -> int:
    """FD thresholds from a fault-free campaign, with a held-out false-alarm rate."""
    skip_final_collection()
    if args.workers > 0 and args.scheduler is None:
        from ftmpc.campaign.pool import start_worker_server

        start_worker_server()  # its imports overlap with the ones below (ftmpc.campaign.pool)
    from aircraft.parameters import SURFACES
    from ftmpc.campaign import calibrate_campaign, load_campaign

    _check_out_dir(args.out)
    spec = load_campaign(args.config)
    with _executor(args.scheduler) as ex:
        cal = calibrate_campaign(
            spec,
            args.out,
            margin=args.margin,
            holdout_fraction=args.holdout,
            rerun_holdout=not args.no_rerun,
            workers=args.workers,
            resume=args.resume,
            limit=args.limit,
            executor=ex,
            progress=_progress(args),
            budget_per_hour=args.budget_per_hour,
        )
    d = cal.as_dict()
    d["written"] = str(Path(args.out) / "thresholds.json")
    if args.install:  # issue 8: ship it as the FD layer's data
        from ftmpc.calibration import shipped_calibration_path
        from ftmpc.campaign.store import atomic_write_text

        atomic_write_text(shipped_calibration_path(), json.dumps(d, indent=1) + "\n")
        d["installed"] = str(shipped_calibration_path())
    if args.json:
        _emit(d)
        return 0
    print(
        f"thresholds [deg RMS] = max({cal.margin:g} x peak fault-free J, floor) over "
        f"{len(cal.calibration_cases)} cases on the {cal.plant} plant:"
    )
    print("  " + "  ".join(f"{s} {v:.4f}" for s, v in zip(SURFACES, cal.thresholds_deg, strict=True)))
    print("  peak J " + "  ".join(f"{s} {v:.4f}" for s, v in zip(SURFACES, cal.peaks_deg, strict=True)))
    ex_ = cal.holdout_threshold_exceedances
    print(f"held-out cases: {len(cal.holdout_cases)}; peak J reaching a threshold in {ex_['k']}/{ex_['n']}")
    fa = cal.holdout_false_alarm_rate
    if fa is not None and fa["n"]:
        lo, hi = fa["wilson"]
        print(
            f"held-out false-alarm rate (rerun, active scheme, new thresholds): "
            f"{fa['value']:.3f} ({fa['k']}/{fa['n']}; 95% CI {lo:.3f}-{hi:.3f})"
        )
    print(f"wrote {d['written']}")
    return 0


def add_calibrate_campaign(sub: argparse._SubParsersAction) -> None:
    """Register ``ftmpc calibrate-campaign``."""
    p = sub.add_parser(
        "calibrate-campaign",
        help="FD thresholds from a fault-free campaign, held-out false-alarm rate",
        allow_abbrev=False,
    )
    p.add_argument("config", metavar="CONFIG.toml", help="a fault-free campaign spec")
    p.add_argument("--out", metavar="DIR", required=True, help="directory for the runs and thresholds.json")
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN, help="multiplier on the peak fault-free J")
    p.add_argument("--holdout", type=float, default=0.3, metavar="F", help="fraction of cases held out")
    p.add_argument(
        "--no-rerun", action="store_true", help="skip rerunning the held-out cases with the new thresholds"
    )
    p.add_argument(
        "--budget-per-hour",
        type=float,
        default=None,
        metavar="B",
        help="thresholds from this false-alarm budget [1/h] (Gumbel fit of the "
        "peaks) instead of margin x peak (default: margin x peak)",
    )
    p.add_argument(
        "--install",
        action="store_true",
        help="also overwrite the shipped calibration (ftmpc/data/thresholds.json)",
    )
    p.add_argument("--workers", type=_count, default=1, help="worker processes (0: in this process)")
    p.add_argument("--resume", action="store_true", help="continue the calibration campaign in DIR")
    p.add_argument(
        "--limit", type=_positive_int, metavar="K", help="use only the first K cases (default: all)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a dask.distributed scheduler (extra 'dask') instead of --workers",
    )
    _no_progress(p)
    _json(p)
    p.set_defaults(func=cmd_calibrate_campaign)


REGISTRARS: list[Callable[[argparse._SubParsersAction], None]] = [
    add_campaign,
    add_report,
    add_compare,
    add_calibrate_campaign,
]
"""What :mod:`ftmpc.cli` appends to its ``_REGISTRARS``."""
