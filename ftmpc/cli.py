"""The ftmpc command line. Every command has a library function behind it.

Exit status: 0 success; 2 an error (bad arguments, a file-system problem, trim failures,
bad scenario or campaign settings: one line on stderr, ``ftmpc: error: ...``); 3 a
campaign that finished with failed cases (listed on stderr; rerun them with
``--resume --retry-failed``); 130 interrupted (Ctrl-C: one line, no traceback, nothing
half-written is kept as a result). ``--json`` output is one JSON object on stdout.
Progress bars (with an ETA) go to stderr, only when it is a terminal, and ``--no-progress``
turns them off.

The module imports only the standard library and ``ftmpc.errors`` at start-up: each
command imports what it needs when it runs, so that ``ftmpc --help`` is fast. The choice
lists below are copies of the library's (``tests/test_cli_help.py`` checks they agree).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from ftmpc.baselines import BASELINES
from ftmpc.cli_common import (
    DEFAULT_MARGIN,
    DEFAULT_SOLVER,
    SCENARIO_NAMES,
    SOLVER_CHOICES,
    add_violation_probability_option,
    controller_config,
)
from ftmpc.cli_common import add_json as _add_json
from ftmpc.cli_common import add_no_progress as _add_no_progress
from ftmpc.cli_common import emit as _emit
from ftmpc.cli_common import json_default as _json_default
from ftmpc.errors import ConfigError, FtmpcError

EXIT_ERROR = 2
EXIT_FAILED_CASES = 3
EXIT_INTERRUPTED = 130

BASELINE_NAMES = BASELINES
"""``ftmpc.baselines.BASELINES`` (a standard-library module: the parser stays light)."""
TURBULENCE_NAMES = ("none", "light", "moderate", "severe")
"""``aircraft.plant.TURBULENCE_LEVELS``."""
PLANT_NAMES = ("jsbsim", "linear")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with every option's default shown, descriptions kept as written."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors on stderr and defaults in the help (subparsers too)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_ERROR, f"ftmpc: error: {message}\n")


def _fail(message: str) -> NoReturn:
    print(f"ftmpc: error: {' '.join(message.split())}", file=sys.stderr)
    raise SystemExit(EXIT_ERROR)


def add_solver_option(p: argparse.ArgumentParser) -> None:
    """``--solver osqp|daqp``: the MPC backend (:attr:`MPCConfig.solver`)."""
    p.add_argument(
        "--solver",
        choices=SOLVER_CHOICES,
        default=DEFAULT_SOLVER,
        help="MPC QP backend: osqp (sparse) or daqp (condensed, exact)",
    )


# --- shared checks and helpers -------------------------------------------------------------
def check_out_dir(path: str | Path, option: str = "--out") -> Path:
    """An output *directory* (created later by the command): refuse a file, before compute."""
    p = Path(path)
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                raise FtmpcError(f"{option} {p}: {'it' if q == p else q} is not a directory")
            if not os.access(q, os.W_OK | os.X_OK):
                raise FtmpcError(f"{option} {p}: {q} is not writable")
            break
    return p


def check_out_file(path: str | Path, option: str = "--out") -> Path:
    """An output *file*: its directory must exist (it is not created), before compute."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise FtmpcError(f"{option} {p}: is a directory; give a file name")
    if not parent.exists():
        raise FtmpcError(f"{option} {p}: directory {parent} does not exist (it is not created)")
    if not parent.is_dir():
        raise FtmpcError(f"{option} {p}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise FtmpcError(f"{option} {p}: not writable")
    return p


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars: on unless ``--no-progress`` or stderr is not a terminal."""
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()


@contextmanager
def progress_bar(enabled: bool, desc: str, unit: str) -> Iterator[Callable[[int, int], None] | None]:
    """A ``progress(done, total)`` callback drawing a tqdm bar with an ETA on stderr."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, mininterval=0.5)

    def update(done: int, total: int) -> None:
        if bar.total != total:
            bar.reset(total=total)
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        bar.close()


# --- trim --------------------------------------------------------------------------------
def cmd_trim(args: argparse.Namespace) -> int:
    """Trim and linearize; print the trim point and the longitudinal poles."""
    from aircraft.flight_point import FlightPoint
    from trim import linearize

    if args.save:
        check_out_file(args.save, "--save")
    model = linearize(FlightPoint(args.altitude_ft, args.cas_kt))
    op = model.operating_point
    poles = sorted(model.poles, key=lambda p: (p.real, p.imag))
    if args.save:
        model.save(args.save)
    from ftmpc.scheduling import fd_design_at

    fd = fd_design_at(model)  # the FD thresholds, gamma, alpha scheduled here (issue 12)
    if args.json:
        d = op.as_dict()
        d["poles"] = [[float(p.real), float(p.imag)] for p in poles]
        d["fd_schedule"] = fd
        _emit(d)
        return 0
    print(f"trim at {op.flight_point}: Mach {op.mach:.3f}, TAS {op.vt_fps:.1f} ft/s")
    print(f"  alpha    {math.degrees(op.alpha_rad):8.4f} deg")
    print(f"  theta    {math.degrees(op.theta_rad):8.4f} deg")
    print(f"  throttle {op.throttle:8.4f}")
    print(f"  nz       {op.nz_g:8.4f} g")
    print("  elevator " + "  ".join(f"{s} {v:.4f}" for s, v in op.elevator_deg.items()) + " deg")
    print("  residuals " + "  ".join(f"{k} {v:.2e}" for k, v in op.residuals.items()))
    print("poles of the longitudinal model [1/s]:")
    for p in poles:
        print(f"  {p.real:+.5f} {p.imag:+.5f}j")
    print(
        f"scheduled FD (ftmpc.scheduling; ratio inner {fd['ratio']['inner']:.3f}, outer "
        f"{fd['ratio']['outer']:.3f}; deflection {fd['deflection_per_g']:.2f} deg/g):"
    )
    for name, key in (("J_th ", "thresholds_deg"), ("gamma", "gamma_deg"), ("alpha", "alpha_deg")):
        print(
            f"  {name}    "
            + "  ".join(f"{s} {v:.4f}" for s, v in zip(op.elevator_deg, fd[key], strict=True))
            + " deg"
        )
    if args.save:
        print(f"wrote {args.save}")
    return 0


def _add_trim(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "trim",
        help="trim and linearize at a flight point",
        description="Trim the JSBSim A320 and linearize it (longitudinal model).",
    )
    p.add_argument("--altitude-ft", type=float, default=12_500.0, help="altitude [ft]")
    p.add_argument("--cas-kt", type=float, default=335.0, help="calibrated airspeed [kt]")
    p.add_argument(
        "--save", metavar="FILE", help="write the linear model (.npz) to FILE (its directory must exist)"
    )
    _add_json(p)
    p.set_defaults(func=cmd_trim)


# --- run ---------------------------------------------------------------------------------
DEFAULT_SCENARIO = "stall-load"
"""The README's main job: the paper's stall-load scenario on the JSBSim plant."""


def cmd_run(args: argparse.Namespace) -> int:
    """Run one scenario; write series, events and figures; print the outcome."""
    out_dir = check_out_dir(args.out) if args.out else None
    from ftmpc.closed_loop import run_scenario
    from ftmpc.environments import apply_run_options  # issue 9: turbulence, noise, seed
    from ftmpc.metrics import summary
    from ftmpc.results import SAVED_FILES
    from ftmpc.scenarios import get_scenario

    scenario = _at_point(apply_run_options(get_scenario(args.scenario), args), args)
    model = _linear_model(scenario)
    cfg = controller_config(args)  # --solver, --nz-violation-probability, --model-schedule, ...
    with progress_bar(progress_enabled(args), scenario.name, "step") as progress:
        if args.export_qp:
            from ftmpc.qp_export import run_and_export

            result = run_and_export(
                scenario, args.export_qp, plant=args.plant, baseline=args.baseline, config=cfg, model=model
            )
        else:
            result = run_scenario(
                scenario, plant=args.plant, baseline=args.baseline, model=model, config=cfg, progress=progress
            )
    fault_free = None
    if scenario.faults.faults and out_dir is not None and not args.no_reference_run:
        with progress_bar(progress_enabled(args), "fault-free", "step") as progress:
            fault_free = run_scenario(
                _at_point(apply_run_options(get_scenario("fault-free"), args), args),
                plant=args.plant,
                model=model,
                config=cfg,
                progress=progress,
            )
    out = summary(result)
    if out_dir is not None:
        from ftmpc.plots import save_figures

        d = out_dir
        result.save(d)
        files = [d / f for f in SAVED_FILES]
        if fault_free is not None:
            fault_free.save(d / "fault-free")
            files += [d / "fault-free" / f for f in SAVED_FILES]
        files += save_figures(result, d, fault_free)
        (d / "summary.json").write_text(json.dumps(out, indent=1, default=_json_default) + "\n")
        files.append(d / "summary.json")
        out["files"] = [str(p) for p in files]
    if args.export_qp:
        out.setdefault("files", []).append(str(args.export_qp))
    if args.json:
        _emit(out)
        return 0
    _print_summary(out)
    return 0


def _at_point(scenario: Any, args: argparse.Namespace) -> Any:
    """The scenario at ``--altitude-ft`` / ``--cas-kt`` (each defaults to the scenario's);
    the FD values are then the ones scheduled there (:mod:`ftmpc.scheduling`)."""
    alt, cas = getattr(args, "altitude_ft", None), getattr(args, "cas_kt", None)
    if alt is None and cas is None:
        return scenario
    import dataclasses

    from aircraft.errors import PlantError
    from aircraft.flight_point import FlightPoint

    fp = scenario.flight_point
    try:
        point = FlightPoint(fp.altitude_ft if alt is None else alt, fp.cas_kt if cas is None else cas)
    except PlantError as exc:
        raise ConfigError(str(exc)) from None
    return dataclasses.replace(scenario, flight_point=point)


def _linear_model(scenario: Any) -> Any:
    from trim import linearize

    return linearize(scenario.flight_point)


def _print_summary(out: dict[str, Any]) -> None:
    print(f"scenario {out['scenario']} on the {out['plant']} plant, baseline {out['baseline']}")
    lo, hi = out["nz_limits_g"]
    print(
        f"  nz limits [{lo:.3f}, {hi:.3f}] g: largest violation {out['nz_violation_max_g']:.4f} g, "
        f"{out['nz_time_outside_s']:.2f} s beyond +/-0.01 g"
    )
    print(f"  tracking RMSE (vs limit-clipped reference) {out['tracking_rmse_g']:.4f} g")
    print(f"  eps_nl max {out['eps_nl_max']:.3f}, mean {out['eps_nl_mean']:.3f}")
    print(
        f"  CAS {out['cas_kt_range'][0]:.1f}-{out['cas_kt_range'][1]:.1f} kt, altitude "
        f"{out['altitude_ft_range'][0]:.0f}-{out['altitude_ft_range'][1]:.0f} ft, "
        f"theta max {out['theta_deg_max']:.1f} deg"
    )
    sol = out["solver"]
    print(
        f"  MPC step p50 {sol['p50_ms']:.2f} ms, p99 {sol['p99_ms']:.2f} ms, "
        f"QP iterations p50 {sol['iterations_p50']:.0f}, fallbacks {sol['fallbacks']}; "
        f"real-time factor {out['real_time_factor']:.0f}"
    )
    print("  events:")
    for e in out["events"]:
        print(f"    {e['t']:7.2f} s  {e['surface'] or '-':3s} {e['kind']} {e['detail']}")
    for f in out.get("files", []):
        print(f"  wrote {f}")


def add_run_options(p: argparse.ArgumentParser) -> None:
    """``ftmpc run`` options ``--turbulence``, ``--sensor-noise``, ``--seed`` (issue 9,
    item 7): one scenario in the realistic world is one command
    (:func:`ftmpc.environments.apply_run_options` applies them)."""
    p.add_argument(
        "--turbulence",
        choices=TURBULENCE_NAMES,
        default=None,
        help="turbulence level (default: the scenario's own, 'none' for the paper's)",
    )
    p.add_argument(
        "--sensor-noise",
        action="store_true",
        help="campaign_200's sensor noise: nz 0.002 g, q 0.0002 rad/s, positions "
        "0.02 deg (default: the scenario's, none for the paper's)",
    )
    p.add_argument(
        "--seed", type=int, default=None, help="turbulence and sensor-noise seed (default: the scenario's, 0)"
    )


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run one closed-loop scenario",
        description="Run one of the paper's scenarios closed loop.",
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        choices=SCENARIO_NAMES,
        help="built-in scenario (stall-load: the paper's)",
    )
    p.add_argument("--plant", choices=PLANT_NAMES, default="jsbsim", help="plant to fly")
    p.add_argument(
        "--baseline", choices=BASELINE_NAMES, default="none", help="none = the active FD-MPC scheme"
    )
    p.add_argument(
        "--out", metavar="DIR", help="write series, events, meta, figures and summary.json into DIR (created)"
    )
    p.add_argument(
        "--no-reference-run",
        action="store_true",
        help="skip the fault-free run drawn for comparison in the figures",
    )
    add_solver_option(p)
    add_violation_probability_option(p)
    add_run_options(p)
    p.add_argument(
        "--altitude-ft",
        type=float,
        default=None,
        help="trim altitude [ft] (default: the scenario's, 12,500); FD values scheduled there",
    )
    p.add_argument(
        "--cas-kt",
        type=float,
        default=None,
        help="trim calibrated airspeed [kt] (default: the scenario's, 335)",
    )
    p.add_argument(
        "--model-schedule",
        action="store_true",
        help="switch the prediction model on the measured CAS over a 10-kt grid of "
        "linearizations (ftmpc.control.model_schedule; default: the fixed trim-point model)",
    )
    p.add_argument(
        "--gust-feed-forward",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="hand the MPC the estimated gust's predicted nz (EstimatorConfig gust_state, "
        "gust_nz_stages=10; issue 9, docs/gust_floor.md; default: on since session 7; "
        "--no-gust-feed-forward: the estimator without it)",
    )
    p.add_argument(
        "--redundancy-check",
        choices=("noiseless", "on", "off"),
        default=None,
        help="the redundancy check of Section 3.3 (ControllerConfig.redundancy_check): "
        "'noiseless' (default) = on only without position-sensor noise; 'on' / 'off' force it",
    )
    p.add_argument(
        "--export-qp",
        metavar="FILE",
        help="write the run's QP sequence (.npz, format in ftmpc.qp_export) to FILE",
    )
    _add_no_progress(p)
    _add_json(p)
    p.set_defaults(func=cmd_run)


# --- calibrate --------------------------------------------------------------------------
def cmd_calibrate(args: argparse.Namespace) -> int:
    """Set FD thresholds from fault-free dynamic manoeuvres (Section 3.3)."""
    if args.out:
        check_out_file(args.out)
    from ftmpc.calibration import calibrate, calibration_manoeuvres, shipped_calibration_path

    path = shipped_calibration_path() if args.install else (Path(args.out) if args.out else None)
    levels = ("none",) if args.plant == "linear" else tuple(args.turbulence)
    with progress_bar(progress_enabled(args), "calibrate", "run") as progress:
        cal = calibrate(
            calibration_manoeuvres(levels),
            margin=args.margin,
            plant=args.plant,
            config=controller_config(args),
            progress=progress,
        )
    if path:
        from ftmpc.campaign.store import atomic_write_text

        atomic_write_text(path, json.dumps(cal.as_dict(), indent=1) + "\n")
    if args.json:
        _emit({**cal.as_dict(), "written": str(path) if path else None})
        return 0
    print(f"thresholds [deg RMS] (peak fault-free J x {cal.margin:g}, {cal.plant} plant):")
    surfaces = ("li", "ri", "lo", "ro")
    print("  " + "  ".join(f"{s} {v:.4f}" for s, v in zip(surfaces, cal.thresholds_deg, strict=True)))
    for name, peaks in cal.peaks_deg.items():
        print(f"  peak J in {name:22s}: " + " ".join(f"{v:.4f}" for v in peaks))
    if path:
        print(f"wrote {path}")
    return 0


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate FD thresholds on fault-free manoeuvres",
        description="FD thresholds = margin x peak fault-free J over dynamic "
        "manoeuvres (paper, Section 3.3).",
    )
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN, help="multiplier on the peak fault-free J")
    p.add_argument("--plant", choices=PLANT_NAMES, default="jsbsim", help="plant to fly")
    p.add_argument(
        "--turbulence",
        choices=TURBULENCE_NAMES,
        nargs="+",
        default=["none", "light"],
        help="turbulence levels of the manoeuvres (JSBSim only; linear: none)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--out", metavar="FILE", help="write the calibration (JSON) to FILE (its directory must exist)"
    )
    where.add_argument(
        "--install", action="store_true", help="overwrite the shipped defaults (ftmpc/data/thresholds.json)"
    )
    add_solver_option(p)
    _add_no_progress(p)
    _add_json(p)
    p.set_defaults(func=cmd_calibrate)


# --- bench ------------------------------------------------------------------------------
def cmd_bench(args: argparse.Namespace) -> int:
    """MPC and closed-loop speed, with the exact-solver and cvxpy cross-checks."""
    from ftmpc.bench import bench_qp_file, format_report, run_benchmark

    if args.qp:
        b = bench_qp_file(args.qp, exact=not args.no_exact)
    else:
        b = run_benchmark(
            exact=not args.no_exact,
            cvxpy=not args.no_cvxpy,
            solver=args.solver,
            horizons=tuple(args.horizon or ()),
        )
    if args.json:
        _emit(b)
    else:
        print(format_report(b))
    return 0


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmark the MPC step and the closed loop",
        description="MPC step time, closed-loop real-time factor, solver checks.",
    )
    p.add_argument("--no-exact", action="store_true", help="skip the Clarabel re-solve")
    p.add_argument("--no-cvxpy", action="store_true", help="skip the cvxpy comparison")
    add_solver_option(p)
    p.add_argument(
        "--horizon",
        type=int,
        nargs="+",
        metavar="N",
        help="also replay at these horizons (scaling table), e.g. 10 20 40 (default: none)",
    )
    p.add_argument(
        "--qp",
        metavar="FILE",
        help="re-solve a QP sequence written by 'ftmpc run --export-qp' (default: none)",
    )
    _add_json(p)
    p.set_defaults(func=cmd_bench)


_REGISTRARS: list[Callable[[argparse._SubParsersAction], None]] = [
    _add_trim,
    _add_run,
    _add_calibrate,
    _add_bench,
    *__import__("ftmpc.cli_campaign", fromlist=["REGISTRARS"]).REGISTRARS,
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from ftmpc import __version__

    parser = _Parser(
        prog="ftmpc",
        description=__doc__.split("\n\n")[0].replace("\n", " "),
        epilog="Exit status: 0 ok, 2 error, 3 campaign with failed cases, "
        "130 interrupted. 'ftmpc COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"ftmpc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands", parser_class=_Parser)
    for register in _REGISTRARS:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftmpc`` console script (exit status: module docstring)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_ERROR
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("ftmpc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        where = exc.filename if exc.filename is not None else ""
        _fail(f"{where}: {exc.strerror or exc}" if where else str(exc))
    except (FtmpcError, ValueError) as exc:
        _fail(str(exc))
    except Exception as exc:
        from aircraft.errors import PlantError, TrimError

        if isinstance(exc, TrimError | PlantError):
            _fail(str(exc))
        raise


if __name__ == "__main__":
    raise SystemExit(main())
