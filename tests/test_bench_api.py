"""The bench's API defaults are the project's (issue 10 leftover)."""

from __future__ import annotations

import inspect

from ftmpc.bench import run_benchmark
from ftmpc.cli_common import DEFAULT_SOLVER
from ftmpc.control.mpc import MPCConfig


def test_run_benchmark_default_solver_is_the_project_default() -> None:
    # the API recorded OSQP by default while `ftmpc bench` records DAQP (MPCConfig's)
    default = inspect.signature(run_benchmark).parameters["solver"].default
    assert default == MPCConfig().solver == DEFAULT_SOLVER
