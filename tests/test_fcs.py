"""The FCS around the pitch channel (aircraft.fcs): design basis, switches, physics on JSBSim.

Fast tests check the pole placement and that the design numbers in
:mod:`aircraft.parameters` are still those of the model's linearization; the slow ones run
short closed loops on JSBSim (each 20-60 s of flight, a few seconds of wall time).
"""

from __future__ import annotations

import numpy as np
import pytest

from aircraft.faults import Fault, FaultKind, FaultSchedule
from aircraft.fcs import ROLL_CMD, YAW_DAMPER_ENABLE, FcsConfig
from aircraft.flight_point import FlightPoint
from aircraft.jsbsim_plant import JSBSimAircraft
from aircraft.parameters import (
    AUTOTHRUST_DV_DTHROTTLE_KT_S,
    GEOMETRY,
    STOCK_CL_DE,
    STOCK_DUTCH_ROLL,
    STOCK_ROLL_LDA_PER_S2,
    STOCK_ROLL_LP_PER_S,
    SURFACES,
    AutothrustParams,
    RollHoldParams,
)
from aircraft.sensors import SensorConfig
from ftmpc.closed_loop import run_scenario
from ftmpc.errors import ConfigError
from ftmpc.metrics import bank_max_deg, cas_drift_kt
from ftmpc.results import RunResult
from ftmpc.scenarios import Doublet, Reference, Scenario, get_scenario

CAMPAIGN_NOISE = SensorConfig(noise_std={"nz": 0.002, "q": 0.0002, "delta": 0.02}, seed=5)
"""Sensor noise as in examples/campaign_200.toml."""


def test_roll_hold_gains_place_the_design_poles() -> None:
    p = RollHoldParams()
    k_phi, k_p, k_i = p.gains
    poles = np.roots([1.0, -p.l_p + p.l_da * k_p, p.l_da * k_phi, p.l_da * k_i])
    w, z, a = p.omega_rad_s, p.zeta, p.integral_ratio * p.omega_rad_s
    want = np.roots(np.polymul([1.0, a], [1.0, 2 * z * w, w * w]))
    assert np.allclose(np.sort_complex(poles), np.sort_complex(want))
    assert all(g > 0 for g in (k_phi, k_p, k_i))


def test_autothrust_gains_place_the_design_poles() -> None:
    p = AutothrustParams()
    k_v, k_i = p.gains
    b = p.dv_dthrottle_kt_s
    assert b * k_v == pytest.approx(2 * p.zeta * p.omega_rad_s)
    assert b * k_i == pytest.approx(p.omega_rad_s**2)


def test_fcs_switches_must_be_bools() -> None:
    with pytest.raises(ValueError, match="lateral_hold"):
        FcsConfig(lateral_hold=1)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="autothrust"):
        Scenario("x", autothrust="yes")  # type: ignore[arg-type]


def test_design_numbers_are_those_of_the_linearized_model() -> None:
    """L_p, L_da, the Dutch roll and the throttle's speed authority in parameters.py are
    re-measured on JSBSim's FGLinearization at the design point."""
    ac = JSBSimAircraft()
    op = ac.trim(FlightPoint())
    lin = ac.jsbsim_linearization()
    states, inputs = list(lin["states"]), list(lin["inputs"])  # type: ignore[call-overload]
    A, B = lin["A"], lin["B"]
    assert isinstance(A, np.ndarray) and isinstance(B, np.ndarray)
    p, da = states.index("P"), inputs.index("DaCmd")
    assert A[p, p] == pytest.approx(STOCK_ROLL_LP_PER_S, rel=0.01)
    assert B[p, da] == pytest.approx(STOCK_ROLL_LDA_PER_S2, rel=0.01)
    lat = [states.index(s) for s in ("Beta", "Phi", "P", "R")]
    eig = np.linalg.eigvals(A[np.ix_(lat, lat)])
    dutch = max(eig, key=lambda e: abs(e.imag))
    assert abs(dutch) == pytest.approx(STOCK_DUTCH_ROLL[0], rel=0.03)
    assert -dutch.real / abs(dutch) == pytest.approx(STOCK_DUTCH_ROLL[1], rel=0.03)
    cas_per_tas = op.flight_point.cas_kt / (op.vt_fps * 3600 / 6076.11549)
    dv = B[states.index("Vt"), inputs.index("ThtlCmd")] * 3600 / 6076.11549 * cas_per_tas
    assert dv == pytest.approx(AUTOTHRUST_DV_DTHROTTLE_KT_S, rel=0.02)


def test_laws_are_inert_in_trim() -> None:
    ac = JSBSimAircraft()
    ac.trim(FlightPoint())
    assert ac.get(ROLL_CMD) == 0.0
    assert ac.get("fcs/autothrust/delta") == 0.0
    assert ac.get("fcs/throttle-pos-norm[0]") == ac.get("fcs/throttle-cmd-norm[0]")


@pytest.fixture(scope="module")
def stuck_li_turbulent() -> dict[bool, RunResult]:
    """20 s of the paper's first doublet in light turbulence, sensor noise as campaign_200,
    ``li`` stuck at 2.65 s, the lateral hold on and off."""
    s = get_scenario("fault-free").with_(
        name="stuck-li-turbulent",
        duration_s=20.0,
        turbulence="light",
        seed=3,
        sensors=CAMPAIGN_NOISE,
        faults=FaultSchedule((Fault("li", FaultKind.STUCK, 2.65),)),
    )
    return {hold: run_scenario(s.with_(lateral_hold=hold)) for hold in (True, False)}


@pytest.mark.slow
def test_lateral_hold_keeps_wings_level_with_a_single_surface_fault(
    stuck_li_turbulent: dict[bool, RunResult],
) -> None:
    on, off = stuck_li_turbulent[True], stuck_li_turbulent[False]
    assert bank_max_deg(on) < 2.5
    assert bank_max_deg(off) > 1.5 * bank_max_deg(on)
    assert on.series["aileron_deg"].abs().max() > 0.05  # the hold works the ailerons
    # the diagnosis is unchanged by the lateral hold
    assert [(e.kind, e.surface) for e in on.events] == [(e.kind, e.surface) for e in off.events]
    assert on.meta["fcs"]["lateral_hold"] is True


@pytest.mark.slow
def test_lateral_hold_off_leaves_the_ailerons_at_trim(
    stuck_li_turbulent: dict[bool, RunResult],
) -> None:
    """Switched off the hold adds an exact zero: the aileron never leaves its trim value
    (and a run is bit for bit that of the model without the hold: checked against
    ab3b1ba, see the README)."""
    ail = stuck_li_turbulent[False].series["aileron_deg"].to_numpy()
    assert np.all(ail == ail[0])
    assert abs(ail[0]) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("surface", ["li", "ro"])
def test_aileron_balances_the_rolling_moment_of_a_stuck_elevator(surface: str) -> None:
    """Calm air, one surface stuck at 2.65 s in the first doublet's up half: in its down half
    (10-15 s, the others ~4 deg away from the stuck one) the aileron the hold spends equals
    the elevators' asymmetric rolling moment over the aileron's (stock Clda = 0.2 per rad on
    the span, left aileron only, 0.02 rad per deg), sign included. Measured: li 0.039 deg,
    ro -0.073 deg (the elevators' arm is small against the ailerons')."""
    r = run_scenario(
        get_scenario("fault-free").with_(
            name=f"stuck-{surface}",
            duration_s=20.0,
            faults=FaultSchedule((Fault(surface, FaultKind.STUCK, 2.65),)),
        )
    )
    s = r.series[(r.series.index >= 10.0) & (r.series.index < 15.0)]
    span_ft = 111.3
    moment = sum(
        -STOCK_CL_DE * GEOMETRY[x].share * GEOMETRY[x].y_ft * np.radians(s[f"pos_{x}"].to_numpy())
        for x in SURFACES
    )
    predicted = float(np.mean(-moment / (0.2 * span_ft * 0.02)))
    assert abs(predicted) > 0.02  # the fault leaves a real asymmetry
    assert float(s["aileron_deg"].mean()) == pytest.approx(predicted, rel=0.1)
    assert bank_max_deg(r) < 0.5


@pytest.mark.slow
def test_autothrust_holds_cas_through_a_doublet() -> None:
    """Calm air at 12,500 ft / 300 kt (trim throttle 0.90: some margin), a 0.1-g doublet:
    with the autothrust CAS stays within 6 kt and ends within 3 kt of 300 (measured 5.1 and
    +1.4); with thrust fixed it ends ~10 kt slow."""
    base = get_scenario("fault-free").with_(
        name="doublet-300kt",
        duration_s=40.0,
        reference=Reference((Doublet(0.04, 10.0, 0.1),)),
        flight_point=FlightPoint(altitude_ft=12_500.0, cas_kt=300.0),
    )
    on, off = (run_scenario(base.with_(autothrust=a)) for a in (True, False))
    assert cas_drift_kt(on) < 6.0
    assert abs(on.series["cas_kt"].iloc[-1] - 300.0) < 3.0
    assert off.series["cas_kt"].iloc[-1] - 300.0 < -7.0
    thr = on.series["throttle"]
    assert thr.max() <= 1.0 and thr.max() > on.meta["operating_point"]["throttle"] + 0.05
    assert off.series["throttle"].nunique() == 1


def test_scenario_switches_and_defaults() -> None:
    """The lateral hold is on everywhere; autothrust and altitude hold only in the long
    regulation scenario (the paper's scenarios stay as the paper)."""
    for name in ("fault-free", "stall-load", "stuck", "stall-load-outer", "stuck-outer"):
        s = get_scenario(name)
        assert s.plant_config().fcs == FcsConfig(lateral_hold=True, yaw_damper=True, autothrust=False)
        assert not s.altitude_hold
    long = get_scenario("long-regulation")
    assert long.plant_config().fcs.autothrust and long.altitude_hold
    assert long.duration_s == 600.0 and long.turbulence == "light"
    fixed = get_scenario("long-regulation-fixed")
    assert not fixed.autothrust and not fixed.altitude_hold


@pytest.mark.parametrize(("on", "zeta_range"), [(True, (0.7, 0.77)), (False, (0.05, 0.1))])
def test_yaw_damper_switch_sets_the_dutch_roll_damping(on: bool, zeta_range: tuple[float, float]) -> None:
    """The switch really removes the rudder feedback: Dutch roll zeta 0.73 with the stock
    damper, 0.075 without (JSBSim's linearization of the lateral states at the trim)."""
    ac = JSBSimAircraft()
    ac.set(YAW_DAMPER_ENABLE, float(on))
    ac.trim(FlightPoint())
    lin = ac.jsbsim_linearization()
    states = list(lin["states"])  # type: ignore[call-overload]
    A = lin["A"]
    assert isinstance(A, np.ndarray)
    lat = [states.index(s) for s in ("Beta", "Phi", "P", "R")]
    dutch = max(np.linalg.eigvals(A[np.ix_(lat, lat)]), key=lambda e: abs(e.imag))
    assert zeta_range[0] < -dutch.real / abs(dutch) < zeta_range[1]
