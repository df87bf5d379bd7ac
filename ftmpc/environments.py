"""The realistic world of a scenario: turbulence level, sensor noise and seed (issue 9, item 7).

One place for the sensor noise the 200-case campaign flies (``examples/campaign_200.toml``
``[sensors]``), so that ``ftmpc run --sensor-noise``, the examples and the tests use the
same figures, and one function that puts a scenario into that world.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Final

from ftmpc.errors import ConfigError
from ftmpc.scenarios import TURBULENCE_LEVELS, Scenario

CAMPAIGN_200_NOISE_STD: Final[dict[str, float]] = {"nz": 0.002, "q": 0.0002, "delta": 0.02}
"""White sensor noise of campaign_200 per channel: nz [g], q [rad/s], surface positions
[deg] (``examples/campaign_200.toml``)."""


def in_environment(
    scenario: Scenario,
    *,
    turbulence: str | None = None,
    sensor_noise: bool = False,
    seed: int | None = None,
) -> Scenario:
    """``scenario`` with the turbulence level (``None``: keep), campaign_200's sensor noise
    (``sensor_noise``; keeps the scenario's delays) and ``seed`` (turbulence and noise
    seed; ``None``: keep). Raises :class:`ConfigError` on an unknown level."""
    if turbulence is not None and turbulence not in TURBULENCE_LEVELS:
        raise ConfigError(
            f"unknown turbulence level {turbulence!r}; expected one of {', '.join(TURBULENCE_LEVELS)}"
        )
    s = scenario.seed if seed is None else int(seed)
    sensors = scenario.sensors
    if sensor_noise or seed is not None:
        noise = dict(CAMPAIGN_200_NOISE_STD) if sensor_noise else dict(sensors.noise_std)
        sensors = dataclasses.replace(sensors, noise_std=noise, seed=s)
    return scenario.with_(
        turbulence=scenario.turbulence if turbulence is None else turbulence, seed=s, sensors=sensors
    )


def apply_run_options(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    """The scenario of ``ftmpc run`` with its ``--turbulence``, ``--sensor-noise`` and
    ``--seed`` options applied (:func:`ftmpc.cli.add_run_options`). The linear plant has
    no turbulence: asking for it there is an error, not ignored."""
    turb = getattr(args, "turbulence", None)
    if getattr(args, "plant", "jsbsim") == "linear" and turb not in (None, "none"):
        raise ConfigError("--turbulence needs the JSBSim plant (the linear plant has no gust model)")
    return in_environment(
        scenario,
        turbulence=turb,
        sensor_noise=bool(getattr(args, "sensor_noise", False)),
        seed=getattr(args, "seed", None),
    )
