"""The altitude hold (ftmpc.autopilot): sign, limits, the vertical channel's filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft.signals import Measurement
from ftmpc.autopilot import G0_FPS2, AltitudeHold, AltitudeHoldConfig
from ftmpc.errors import ConfigError

NZ_TRIM = 0.996
LIMITS = (0.8, 1.2)
TS = 0.04


def _hold(**cfg: float) -> AltitudeHold:
    return AltitudeHold(
        AltitudeHoldConfig(**cfg), h_ref_ft=12_500.0, nz_trim_g=NZ_TRIM, nz_limits_g=LIMITS, ts_s=TS
    )


def _meas(t: float, h: float, nz: float) -> Measurement:
    return Measurement(t=t, q=0.0, V=670.0, alpha=0.0, theta=0.0, h=h, nz=nz, delta=np.zeros(4))


def test_below_the_reference_it_asks_for_more_nz_and_above_for_less() -> None:
    ap = _hold()
    assert ap.nz_command(12_450.0, 0.0) > NZ_TRIM
    assert ap.nz_command(12_550.0, 0.0) < NZ_TRIM
    assert ap.nz_command(12_500.0, 0.0) == pytest.approx(NZ_TRIM)
    # climbing at the reference altitude: push over (damping term)
    assert ap.nz_command(12_500.0, 5.0) < NZ_TRIM


def test_small_errors_follow_the_linear_law() -> None:
    ap = _hold()
    k_h, k_hdot = ap.config.gains
    cfg = ap.config
    assert k_hdot * k_h == pytest.approx(cfg.omega_rad_s**2)
    assert k_hdot == pytest.approx(2 * cfg.zeta * cfg.omega_rad_s)
    nu = ap.nz_command(12_490.0, 0.5)
    assert nu - NZ_TRIM == pytest.approx(k_hdot * (k_h * 10.0 - 0.5) / G0_FPS2)


def test_vertical_speed_and_nz_commands_saturate() -> None:
    ap = _hold()
    # 5,000 ft low, not climbing: the vertical-speed command saturates at hdot_max, and
    # k_hdot * hdot_max / g0 ~ 0.25 g saturates at dnz_max
    assert ap.nz_command(7_500.0, 0.0) == pytest.approx(NZ_TRIM + ap.config.dnz_max_g)
    assert ap.nz_command(17_500.0, 0.0) == pytest.approx(NZ_TRIM - ap.config.dnz_max_g)
    # climbing at hdot_max: the command is back at trim (the V/S limit holds the climb)
    assert ap.nz_command(7_500.0, ap.config.hdot_max_fps) == pytest.approx(NZ_TRIM)


def test_the_sum_with_the_pilot_offset_is_clipped_to_the_nz_limits() -> None:
    ap = _hold(dnz_max_g=0.3)
    assert ap.nz_command(7_500.0, 0.0, pilot_offset_g=0.3) == LIMITS[1]
    assert ap.nz_command(17_500.0, 0.0, pilot_offset_g=-0.3) == LIMITS[0]
    for h in np.linspace(5_000.0, 20_000.0, 31):
        for hdot in (-50.0, 0.0, 50.0):
            assert LIMITS[0] <= ap.nz_command(float(h), hdot, 0.3) <= LIMITS[1]


def test_the_vertical_channel_estimates_a_steady_climb_rate() -> None:
    ap = _hold()
    climb = 8.0  # ft/s, level nz (a steady climb needs no extra nz)
    for k in range(1500):  # 60 s
        t = k * TS
        ap.step(_meas(t, 12_500.0 + climb * t, NZ_TRIM))
    assert ap.hdot_hat == pytest.approx(climb, rel=1e-3)
    assert ap.h_hat == pytest.approx(12_500.0 + climb * 1499 * TS, abs=0.5)


def test_closed_on_a_point_mass_it_returns_to_the_reference() -> None:
    """h'' = g0 (nu - nz_trim): from 150 ft low, back within 5 ft in 60 s without overshoot
    beyond 20 % (zeta 0.8), and nu always inside the limits."""
    ap = _hold()
    h, hdot, hddot = 12_350.0, 0.0, 0.0
    hs = []
    for k in range(1500):
        nu = ap.step(_meas(k * TS, h, NZ_TRIM + hddot / G0_FPS2))
        assert LIMITS[0] <= nu <= LIMITS[1]
        hddot = G0_FPS2 * (nu - NZ_TRIM)
        hdot += TS * hddot
        h += TS * hdot
        hs.append(h)
    assert abs(hs[-1] - 12_500.0) < 5.0
    assert max(hs) - 12_500.0 < 0.2 * 150.0


@pytest.mark.parametrize(
    "bad", [{"omega_rad_s": 0.0}, {"zeta": -1.0}, {"dnz_max_g": math.nan}, {"hdot_max_fps": True}]
)
def test_bad_config_is_rejected_naming_the_field(bad: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match=next(iter(bad))):
        AltitudeHoldConfig(**bad)


def test_bad_limits_are_rejected() -> None:
    with pytest.raises(ConfigError, match="nz limits"):
        AltitudeHold(AltitudeHoldConfig(), h_ref_ft=0.0, nz_trim_g=1.0, nz_limits_g=(1.2, 0.8), ts_s=TS)
