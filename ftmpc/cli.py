"""The ``ftmpc`` command line. Every command has a library function behind it.

Errors (bad arguments, trim failures, bad scenario settings) exit with status 2 and one
line on stderr; ``--json`` output is one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from aircraft.errors import PlantError, TrimError
from ftmpc.errors import FtmpcError


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors on stderr (subparsers inherit the class)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"ftmpc: error: {message}\n")


def _fail(message: str) -> NoReturn:
    print(f"ftmpc: error: {' '.join(message.split())}", file=sys.stderr)
    raise SystemExit(2)


def _emit(obj: dict[str, Any]) -> None:
    print(json.dumps(obj, indent=None, sort_keys=False, default=_json_default))


def _json_default(o: object) -> object:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


SOLVER_CHOICES = ("osqp", "daqp")
"""= :data:`ftmpc.control.mpc.SOLVERS` (not imported here: ``--help`` stays light)."""


def add_solver_option(p: argparse.ArgumentParser) -> None:
    """``--solver osqp|daqp``: the MPC backend (:attr:`MPCConfig.solver`)."""
    p.add_argument("--solver", choices=SOLVER_CHOICES, default="osqp",
                   help="MPC QP backend: osqp (sparse) or daqp (condensed, exact); default osqp")


def solver_config(args: argparse.Namespace) -> Any:
    """The :class:`ControllerConfig` for ``--solver`` (``None``: the default one)."""
    solver = getattr(args, "solver", "osqp")
    if solver == "osqp":
        return None
    from ftmpc.control.mpc import MPCConfig
    from ftmpc.controller import ControllerConfig

    return ControllerConfig(mpc=MPCConfig(solver=solver))


# --- trim --------------------------------------------------------------------------------
def cmd_trim(args: argparse.Namespace) -> int:
    """Trim and linearize; print the trim point and the longitudinal poles."""
    from aircraft.flight_point import FlightPoint
    from trim import linearize

    model = linearize(FlightPoint(args.altitude_ft, args.cas_kt))
    op = model.operating_point
    poles = sorted(model.poles, key=lambda p: (p.real, p.imag))
    if args.save:
        model.save(args.save)
    if args.json:
        d = op.as_dict()
        d["poles"] = [[float(p.real), float(p.imag)] for p in poles]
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
    return 0


def _add_trim(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trim", help="trim and linearize at a flight point", allow_abbrev=False)
    p.add_argument("--altitude-ft", type=float, default=12_500.0, help="default 12500")
    p.add_argument("--cas-kt", type=float, default=335.0, help="default 335")
    p.add_argument("--save", metavar="FILE", help="write the linear model (.npz)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_trim)


# --- run ---------------------------------------------------------------------------------
DEFAULT_SCENARIO = "stall-load"
"""The README's main job: the paper's stall-load scenario on the JSBSim plant."""


def cmd_run(args: argparse.Namespace) -> int:
    """Run one scenario; write series, events and figures; print the outcome."""
    from pathlib import Path

    from ftmpc.closed_loop import run_scenario
    from ftmpc.environments import apply_run_options  # issue 9: turbulence, noise, seed
    from ftmpc.metrics import summary
    from ftmpc.plots import save_figures
    from ftmpc.scenarios import get_scenario

    scenario = apply_run_options(get_scenario(args.scenario), args)
    model = _linear_model(scenario)
    cfg = solver_config(args)
    if args.export_qp:
        from ftmpc.qp_export import run_and_export

        result = run_and_export(scenario, args.export_qp, plant=args.plant,
                                baseline=args.baseline, config=cfg, model=model)
    else:
        result = run_scenario(scenario, plant=args.plant, baseline=args.baseline, model=model,
                              config=cfg)
    fault_free = None
    if scenario.faults.faults and args.out and not args.no_reference_run:
        fault_free = run_scenario(apply_run_options(get_scenario("fault-free"), args),
                                  plant=args.plant, model=model, config=cfg)
    out = summary(result)
    if args.out:
        d = Path(args.out)
        result.save(d)
        if fault_free is not None:
            fault_free.save(d / "fault-free")
        figures = save_figures(result, d, fault_free)
        (d / "summary.json").write_text(json.dumps(out, indent=1, default=_json_default) + "\n")
        out["files"] = [str(p) for p in (d / "series.parquet", d / "events.json", *figures)]
    if args.export_qp:
        out.setdefault("files", []).append(str(args.export_qp))
    if args.json:
        _emit(out)
        return 0
    _print_summary(out)
    return 0


def _linear_model(scenario: Any) -> Any:
    from trim import linearize

    return linearize(scenario.flight_point)


def _print_summary(out: dict[str, Any]) -> None:
    print(f"scenario {out['scenario']} on the {out['plant']} plant, baseline {out['baseline']}")
    lo, hi = out["nz_limits_g"]
    print(f"  nz limits [{lo:.3f}, {hi:.3f}] g: largest violation {out['nz_violation_max_g']:.4f} g, "
          f"{out['nz_time_outside_s']:.2f} s beyond +/-0.01 g")
    print(f"  tracking RMSE (vs limit-clipped reference) {out['tracking_rmse_g']:.4f} g")
    print(f"  eps_nl max {out['eps_nl_max']:.3f}, mean {out['eps_nl_mean']:.3f}")
    print(f"  CAS {out['cas_kt_range'][0]:.1f}-{out['cas_kt_range'][1]:.1f} kt, altitude "
          f"{out['altitude_ft_range'][0]:.0f}-{out['altitude_ft_range'][1]:.0f} ft, "
          f"theta max {out['theta_deg_max']:.1f} deg")
    sol = out["solver"]
    print(f"  MPC step p50 {sol['p50_ms']:.2f} ms, p99 {sol['p99_ms']:.2f} ms, "
          f"OSQP iterations p50 {sol['iterations_p50']:.0f}, fallbacks {sol['fallbacks']}; "
          f"real-time factor {out['real_time_factor']:.0f}")
    print("  events:")
    for e in out["events"]:
        print(f"    {e['t']:7.2f} s  {e['surface'] or '-':3s} {e['kind']} {e['detail']}")
    for f in out.get("files", []):
        print(f"  wrote {f}")


def _add_run(sub: argparse._SubParsersAction) -> None:
    from ftmpc.controller import BASELINES
    from ftmpc.scenarios import SCENARIOS

    p = sub.add_parser("run", help="run one closed-loop scenario", allow_abbrev=False)
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, choices=list(SCENARIOS),
                   help=f"default {DEFAULT_SCENARIO} (the paper's scenario)")
    p.add_argument("--plant", choices=["jsbsim", "linear"], default="jsbsim")
    p.add_argument("--baseline", choices=list(BASELINES), default="none",
                   help="none = the active FD-MPC scheme")
    p.add_argument("--out", metavar="DIR", help="write series, events and figures here")
    p.add_argument("--no-reference-run", action="store_true",
                   help="skip the fault-free run drawn for comparison in the figures")
    add_solver_option(p)
    from ftmpc.environments import add_run_options  # issue 9: --turbulence/--sensor-noise/--seed

    add_run_options(p)
    p.add_argument("--export-qp", metavar="FILE",
                   help="write the run's QP sequence (.npz, format in ftmpc.qp_export)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_run)


# --- calibrate --------------------------------------------------------------------------
def cmd_calibrate(args: argparse.Namespace) -> int:
    """Set FD thresholds from fault-free dynamic manoeuvres (Section 3.3)."""
    from ftmpc.calibration import calibrate, calibration_manoeuvres, shipped_calibration_path

    levels = ("none",) if args.plant == "linear" else tuple(args.turbulence)
    cal = calibrate(calibration_manoeuvres(levels), margin=args.margin, plant=args.plant,
                    config=solver_config(args))
    path = shipped_calibration_path() if args.install else args.out
    if path:
        cal.save(path)
    if args.json:
        _emit({**cal.as_dict(), "written": str(path) if path else None})
        return 0
    print(f"thresholds [deg RMS] (peak fault-free J x {cal.margin:g}, {cal.plant} plant):")
    from aircraft.parameters import SURFACES

    print("  " + "  ".join(f"{s} {v:.4f}" for s, v in zip(SURFACES, cal.thresholds_deg, strict=True)))
    for name, peaks in cal.peaks_deg.items():
        print(f"  peak J in {name:22s}: " + " ".join(f"{v:.4f}" for v in peaks))
    if path:
        print(f"wrote {path}")
    return 0


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    from ftmpc.calibration import DEFAULT_MARGIN

    p = sub.add_parser("calibrate", help="calibrate FD thresholds on fault-free manoeuvres",
                       allow_abbrev=False)
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN)
    p.add_argument("--plant", choices=["jsbsim", "linear"], default="jsbsim")
    p.add_argument("--turbulence", choices=["none", "light", "moderate", "severe"], nargs="+",
                   default=["none", "light"], help="turbulence levels of the manoeuvres")
    p.add_argument("--out", metavar="FILE", help="write the calibration (JSON) here")
    p.add_argument("--install", action="store_true",
                   help="overwrite the shipped defaults (ftmpc/data/thresholds.json)")
    add_solver_option(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_calibrate)


# --- bench ------------------------------------------------------------------------------
def cmd_bench(args: argparse.Namespace) -> int:
    """MPC and closed-loop speed, with the exact-solver and cvxpy cross-checks."""
    from ftmpc.bench import bench_qp_file, format_report, run_benchmark

    if args.qp:
        b = bench_qp_file(args.qp, exact=not args.no_exact)
    else:
        b = run_benchmark(exact=not args.no_exact, cvxpy=not args.no_cvxpy, solver=args.solver,
                          horizons=tuple(args.horizon or ()))
    if args.json:
        _emit(b)
    else:
        print(format_report(b))
    return 0


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark the MPC step and the closed loop", allow_abbrev=False)
    p.add_argument("--no-exact", action="store_true", help="skip the Clarabel re-solve")
    p.add_argument("--no-cvxpy", action="store_true", help="skip the cvxpy comparison")
    add_solver_option(p)
    p.add_argument("--horizon", type=int, nargs="+", metavar="N",
                   help="also replay at these horizons (scaling table), e.g. 10 20 40")
    p.add_argument("--qp", metavar="FILE",
                   help="re-solve a QP sequence written by 'ftmpc run --export-qp'")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


_REGISTRARS: list[Callable[[argparse._SubParsersAction], None]] = [
    _add_trim, _add_run, _add_calibrate, _add_bench,
    *__import__("ftmpc.cli_campaign", fromlist=["REGISTRARS"]).REGISTRARS,
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="ftmpc", description=__doc__.splitlines()[0], allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True)
    for register in _REGISTRARS:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftmpc`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (TrimError, PlantError, FtmpcError, ValueError) as exc:
        _fail(str(exc))


if __name__ == "__main__":
    raise SystemExit(main())
