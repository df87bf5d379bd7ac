"""The command line as users expect it (issue 11 item 5): usage with the command list,
--version, help text and default for every option, lazy imports behind --help."""

from __future__ import annotations

import argparse
import subprocess
import sys

from ftmpc import cli, cli_campaign


def _ftmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ftmpc.cli", *args], capture_output=True, text=True, timeout=120
    )


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("no subcommands")


def test_bare_ftmpc_prints_usage_and_every_command() -> None:
    r = _ftmpc()
    assert r.returncode == 2
    assert r.stdout.startswith("usage: ftmpc")
    for name in _subparsers(cli.build_parser()):
        assert f"    {name}" in r.stdout
    assert "``" not in r.stdout  # no raw markup


def test_version() -> None:
    from ftmpc import __version__

    r = _ftmpc("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"ftmpc {__version__}"


def test_every_option_has_help_text_and_shows_its_default() -> None:
    for name, sub in _subparsers(cli.build_parser()).items():
        text = sub.format_help()
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"ftmpc {name} {action.dest}: no help text"
            if action.option_strings:
                assert "(default:" in argparse.ArgumentDefaultsHelpFormatter(name)._get_help_string(
                    action
                ) % {"default": action.default}, f"ftmpc {name} {action.dest}"
        assert "usage: ftmpc" in text


def test_the_parser_imports_nothing_heavy() -> None:
    """--help stays fast (measured ~0.15 s): building the parser imports no numerical stack."""
    code = (
        "import sys, ftmpc.cli; ftmpc.cli.build_parser(); "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'numpy', 'pandas', 'scipy', "
        "'jsbsim', 'osqp', 'matplotlib', 'trim', 'aircraft'}))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_the_parser_choice_lists_match_the_library() -> None:
    from aircraft.plant import TURBULENCE_LEVELS
    from ftmpc.calibration import DEFAULT_MARGIN
    from ftmpc.controller import BASELINES
    from ftmpc.scenarios import SCENARIOS

    assert cli.SCENARIO_NAMES == cli_campaign.SCENARIO_NAMES == tuple(SCENARIOS)
    assert tuple(BASELINES) == cli.BASELINE_NAMES
    assert tuple(TURBULENCE_LEVELS) == cli.TURBULENCE_NAMES
    assert cli.DEFAULT_MARGIN == cli_campaign.DEFAULT_MARGIN == DEFAULT_MARGIN
    from ftmpc.control.mpc import SOLVERS

    assert cli.SOLVER_CHOICES == cli_campaign.SOLVER_NAMES == tuple(SOLVERS)
    from ftmpc.campaign.spec import PAPER_TIGHTENING
    from ftmpc.cli_common import PAPER_TIGHTENING as CLI_PAPER

    assert CLI_PAPER == PAPER_TIGHTENING


def test_violation_probability_and_solver_options_reach_the_controller_config() -> None:
    """``--nz-violation-probability P|paper`` (issue 9) on run and compare; ``--solver osqp``
    gives OSQP (it gave the DAQP default before session 4)."""
    import pytest

    from ftmpc.cli_common import controller_config
    from ftmpc.control.mpc import MPCConfig

    parser = cli.build_parser()
    for cmd in (["run"], ["compare", "stuck"]):
        args = parser.parse_args(cmd)
        assert args.nz_violation_probability is None and controller_config(args) is None
        paper = controller_config(parser.parse_args([*cmd, "--nz-violation-probability", "paper"]))
        assert paper.mpc.nz_violation_probability is None and paper.mpc.tightening
        p10 = controller_config(parser.parse_args([*cmd, "--nz-violation-probability", "0.1"]))
        assert p10.mpc.nz_violation_probability == 0.1 and p10.mpc.solver == MPCConfig().solver
        assert controller_config(parser.parse_args([*cmd, "--solver", "osqp"])).mpc.solver == "osqp"
        for bad in ("0", "0.5", "off", "nan"):
            with pytest.raises(SystemExit):
                parser.parse_args([*cmd, "--nz-violation-probability", bad])
