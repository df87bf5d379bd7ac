"""Structure rules of the MPC package (issue 10): module size, one module per equation."""

from __future__ import annotations

from pathlib import Path

import ftmpc.control.mpc as mpc_pkg
from ftmpc.control.mpc import blocks

MAX_LINES = 500


def test_no_mpc_module_over_500_lines() -> None:
    root = Path(mpc_pkg.__file__).parent
    sizes = {str(p.relative_to(root)): len(p.read_text().splitlines()) for p in root.rglob("*.py")}
    assert sizes, root
    over = {k: v for k, v in sizes.items() if v > MAX_LINES}
    assert not over, f"MPC modules over {MAX_LINES} lines: {over}"


def test_each_equation_block_has_its_builder_module() -> None:
    """The paper-to-code table (README, blocks/__init__): each builder in its equation's module."""
    where = {f.__name__: f.__module__.rsplit(".", 1)[-1] for f in blocks.CONSTRAINT_BUILDERS}
    where |= {f.__name__: f.__module__.rsplit(".", 1)[-1] for f in blocks.COST_BUILDERS}
    where["slack_penalties"] = blocks.slack_penalties.__module__.rsplit(".", 1)[-1]
    assert where == {
        "initial_state": "prediction",  # (7h)
        "dynamics": "prediction",  # (7b)
        "effective_positions": "trajectory",  # (7d)
        "commands": "trajectory",
        "rates": "trajectory",
        "command_rates": "trajectory",
        "load_factor": "trajectory",
        "slacks_nonnegative": "slacks",  # (7f)
        "slack_penalties": "slacks",
        "reference_positions": "reference",  # (7e)
        "reference_commands": "reference",
        "reference_load_factor": "reference",
        "offset_epigraph": "reference",  # (8), exact offset
        "state_tracking": "cost",  # (7a), (8)
        "input_tracking": "cost",
        "offset_cost": "cost",
        "allocation_cost": "cost",
        "input_rate_cost": "cost",
    }
    names = [f.__name__ for f in blocks.CONSTRAINT_BUILDERS]
    assert names[:2] == ["initial_state", "dynamics"]  # the equality rows the condensing eliminates
