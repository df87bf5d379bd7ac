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
