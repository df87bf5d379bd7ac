"""The redundancy check's default policy (issue 8, session 7): on only without position
noise, selectable per controller and per campaign, old campaign identities kept
(ftmpc.fault_detection.REDUNDANCY_CHECK, ControllerConfig.redundancy_check, the campaign
key ``redundancy_check``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from ftmpc.campaign import parse_campaign
from ftmpc.campaign.provenance import campaign_identity
from ftmpc.campaign.spec import ControllerSpec
from ftmpc.controller import ControllerConfig, _apply_design
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import REDUNDANCY_CHECK

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    ("noise", "policy", "on"),
    [
        (0.0, "noiseless", True),
        (0.02, "noiseless", False),
        (None, "noiseless", False),  # the design noise (0.02 deg)
        (0.02, True, True),
        (0.0, False, False),
    ],
)
def test_the_design_applies_the_policy(noise: float | None, policy: bool | str, on: bool) -> None:
    cfg = _apply_design(ControllerConfig(position_noise_std_deg=noise, redundancy_check=policy))
    assert cfg.fault_detection.redundancy_check is on


def test_default_is_off_with_noise_and_bad_values_are_refused() -> None:
    assert REDUNDANCY_CHECK == "noiseless"
    assert ControllerConfig().redundancy_check == "noiseless"
    with pytest.raises(ConfigError, match="redundancy_check"):
        ControllerConfig(redundancy_check="sometimes")
    with pytest.raises(ConfigError, match="redundancy_check"):
        ControllerSpec(redundancy_check="sometimes")
    with pytest.raises(ConfigError, match="redundancy_check"):
        ControllerSpec(redundancy_check=1)  # type: ignore[arg-type]


def test_campaign_key_and_identity() -> None:
    """Absent or true, the key stays out of the spec as written; resolved, the default
    policy enters the identity (so a campaign begun with the check on refuses to resume
    under the new default) and ``redundancy_check = true`` gives back the old identity."""
    text = (EXAMPLES / "campaign_200.toml").read_text()
    spec = parse_campaign(tomllib.loads(text))
    assert "redundancy_check" not in spec.as_dict()["controller"]
    assert spec.controller.resolved().redundancy_check == "noiseless"
    on = parse_campaign(tomllib.loads(text.replace("[controller]", "[controller]\nredundancy_check = true")))
    assert "redundancy_check" not in on.controller.resolved().as_dict()
    assert on.controller.config().redundancy_check is True
    assert campaign_identity(on)["spec_hash"] != campaign_identity(spec)["spec_hash"]
    off = parse_campaign(
        tomllib.loads(text.replace("[controller]", "[controller]\nredundancy_check = false"))
    )
    assert off.controller.config().redundancy_check is False
    assert campaign_identity(off)["spec_hash"] != campaign_identity(spec)["spec_hash"]


def test_run_option_redundancy_check() -> None:
    """``ftmpc run --redundancy-check {noiseless,on,off}`` sets
    ``ControllerConfig.redundancy_check`` as the campaign key does; left out: the default
    controller (None)."""
    from ftmpc.cli import build_parser
    from ftmpc.cli_common import controller_config

    parser = build_parser()
    assert controller_config(parser.parse_args(["run"])) is None
    for flag, policy in (("noiseless", "noiseless"), ("on", True), ("off", False)):
        cfg = controller_config(parser.parse_args(["run", "--redundancy-check", flag]))
        assert cfg.redundancy_check == policy and type(cfg.redundancy_check) is type(policy)
        assert cfg == ControllerSpec(redundancy_check=policy).config()
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "--redundancy-check", "sometimes"])


def test_a_policy_the_fault_detection_contradicts_is_an_error() -> None:
    """``ControllerConfig.redundancy_check`` and ``fault_detection.redundancy_check`` may
    not disagree silently: with ``designed=True`` an FD ``False`` the policy would
    overwrite, with ``designed=False`` (FD as given) a forced policy the FD contradicts,
    are :class:`ConfigError` naming both; agreeing settings are accepted."""
    from dataclasses import replace

    fd = ControllerConfig().fault_detection
    fd_off = replace(fd, redundancy_check=False)
    for policy in (True, "noiseless"):
        with pytest.raises(
            ConfigError, match=r"fault_detection\.redundancy_check.*ControllerConfig\.redundancy_check"
        ):
            ControllerConfig(fault_detection=fd_off, redundancy_check=policy)
    assert ControllerConfig(fault_detection=fd_off, redundancy_check=False).redundancy_check is False
    with pytest.raises(
        ConfigError, match=r"ControllerConfig\.redundancy_check.*fault_detection\.redundancy_check"
    ):
        ControllerConfig(designed=False, redundancy_check=False)  # the FD's default is on
    with pytest.raises(
        ConfigError, match=r"ControllerConfig\.redundancy_check.*fault_detection\.redundancy_check"
    ):
        ControllerConfig(designed=False, fault_detection=fd_off, redundancy_check=True)
    assert ControllerConfig(designed=False, fault_detection=fd_off, redundancy_check=False)
    assert ControllerConfig(designed=False, fault_detection=fd_off)  # default policy: FD as given
    for noise, policy in (
        (0.0, True),
        (0.02, False),
        (0.02, "noiseless"),
    ):  # the design's output is consistent
        _apply_design(ControllerConfig(position_noise_std_deg=noise, redundancy_check=policy))
