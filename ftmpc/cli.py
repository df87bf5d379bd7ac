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


_REGISTRARS: list[Callable[[argparse._SubParsersAction], None]] = [_add_trim]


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
