"""What ``ftmpc.cli`` and ``ftmpc.cli_campaign`` share: the static choice lists (copies of
the library's, so that ``--help`` imports nothing heavy; ``tests/test_cli_help.py`` checks
them against the library), the common options and the JSON printer. Imports only the
standard library (numpy lazily, when a value needs it)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

DEFAULT_MARGIN = 2.0
"""``ftmpc.calibration.DEFAULT_MARGIN``."""
SCENARIO_NAMES = (
    "fault-free",
    "stall-load",
    "stuck",
    "stall-load-outer",
    "stuck-outer",
    "long-regulation",
    "long-regulation-fixed",
)
"""``ftmpc.scenarios.SCENARIOS``."""
SOLVER_CHOICES = ("osqp", "daqp")
"""= :data:`ftmpc.control.mpc.SOLVERS`."""
DEFAULT_SOLVER = "daqp"
"""= the default of :attr:`ftmpc.control.mpc.MPCConfig.solver` (a test checks)."""

PAPER_TIGHTENING = "paper"
"""= :data:`ftmpc.campaign.spec.PAPER_TIGHTENING` (a test checks)."""


def violation_probability(text: str) -> float | str:
    """``--nz-violation-probability`` value: a number in (0, 0.5) or ``paper``."""
    if text == PAPER_TIGHTENING:
        return PAPER_TIGHTENING
    try:
        p = float(text)
    except ValueError:
        p = float("nan")
    if not 0.0 < p < 0.5:
        raise argparse.ArgumentTypeError(
            f"expected a probability in (0, 0.5) or {PAPER_TIGHTENING!r}, got {text!r}"
        )
    return p


def add_violation_probability_option(p: argparse.ArgumentParser) -> None:
    """``--nz-violation-probability P|paper`` (issue 9): the chance-constrained nz back-off's
    designed probability per sample (:attr:`ftmpc.control.mpc.MPCConfig.nz_violation_probability`,
    default 0.03), or ``paper`` for the paper's eps_nl tightening without back-off."""
    p.add_argument(
        "--nz-violation-probability",
        type=violation_probability,
        default=None,
        metavar="P|paper",
        help="nz back-off: designed probability per sample of nz outside the band while the "
        "backed-off limit is active (default 0.03), or 'paper' for the paper's eps_nl "
        "tightening without back-off",
    )


def controller_config(args: argparse.Namespace) -> Any:
    """The :class:`ftmpc.controller.ControllerConfig` of ``--solver``,
    ``--nz-violation-probability``, ``--model-schedule``, ``--[no-]gust-feed-forward`` and
    ``--redundancy-check {noiseless,on,off}`` (``None`` when all are at their defaults):
    the campaign's :meth:`ControllerSpec.config <ftmpc.campaign.spec.ControllerSpec.config>`
    of the same settings, so a run and a campaign case with the same options get the same
    controller."""
    solver = getattr(args, "solver", DEFAULT_SOLVER)
    p = getattr(args, "nz_violation_probability", None)
    schedule = bool(getattr(args, "model_schedule", False))
    gust_arg = getattr(args, "gust_feed_forward", None)  # None: the default (on)
    gust = True if gust_arg is None else bool(gust_arg)
    red_arg = getattr(args, "redundancy_check", None)  # None: the package default
    redundancy = {None: None, "noiseless": "noiseless", "on": True, "off": False}[red_arg]
    if solver == DEFAULT_SOLVER and p is None and not schedule and gust_arg is None and red_arg is None:
        return None
    from ftmpc.campaign.spec import ControllerSpec

    return ControllerSpec(
        solver=solver,
        nz_violation_probability=p,
        model_schedule=schedule,
        gust_feed_forward=gust,
        redundancy_check=redundancy,
    ).config()


def json_default(o: object) -> object:
    """``json.dumps`` fallback: numpy scalars and arrays, paths."""
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def emit(obj: Any) -> None:
    """One JSON object on stdout (``--json``)."""
    print(json.dumps(obj, default=json_default))


def add_no_progress(p: argparse.ArgumentParser) -> None:
    """``--no-progress``."""
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar on stderr (off anyway when stderr is not a terminal)",
    )


def add_json(p: argparse.ArgumentParser) -> None:
    """``--json``."""
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
