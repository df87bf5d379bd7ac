"""ftmpc run's realistic world (issue 9, item 7): turbulence, campaign_200 noise, seed."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from ftmpc.cli import add_run_options
from ftmpc.environments import CAMPAIGN_200_NOISE_STD, apply_run_options, in_environment
from ftmpc.errors import ConfigError
from ftmpc.scenarios import get_scenario


def test_in_environment_sets_turbulence_noise_and_seed() -> None:
    sc = in_environment(get_scenario("fault-free"), turbulence="light", sensor_noise=True, seed=7)
    assert sc.turbulence == "light" and sc.seed == 7 and sc.sensors.seed == 7
    assert dict(sc.sensors.noise_std) == CAMPAIGN_200_NOISE_STD
    same = in_environment(get_scenario("fault-free"))
    assert same == get_scenario("fault-free")
    with pytest.raises(ConfigError, match="turbulence"):
        in_environment(get_scenario("fault-free"), turbulence="stormy")


def test_run_options_parse_and_the_linear_plant_refuses_turbulence() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--plant", default="jsbsim")
    add_run_options(p)
    args = p.parse_args(["--turbulence", "moderate", "--sensor-noise", "--seed", "3"])
    sc = apply_run_options(get_scenario("stuck"), args)
    assert (sc.turbulence, sc.seed, sc.faults) == ("moderate", 3, get_scenario("stuck").faults)
    with pytest.raises(ConfigError, match="linear"):
        apply_run_options(get_scenario("stuck"), p.parse_args(["--plant", "linear", "--turbulence", "light"]))


@pytest.mark.slow
def test_ftmpc_run_in_light_turbulence_is_one_command() -> None:
    exe = str(Path(sys.executable).parent / "ftmpc")

    def run(*extra: str) -> dict[str, Any]:
        r = subprocess.run(
            [exe, "run", "fault-free", "--json", *extra],
            capture_output=True,
            text=True,
            timeout=600,
            check=True,
        )
        return dict(json.loads(r.stdout))

    calm, turb = run(), run("--turbulence", "light", "--sensor-noise", "--seed", "3")
    assert turb["rate_limited_step_fraction"] == 0.0
    assert turb["eps_nl_mean"] > 3 * calm["eps_nl_mean"]  # the gusts reached the run
