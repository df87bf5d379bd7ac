"""The derived aircraft: generated XML is current, aerodynamic split reproduces the stock."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from aircraft.build_model import render
from aircraft.errors import PlantError
from aircraft.jsbsim_plant import JSBSimAircraft
from aircraft.parameters import GEOMETRY, STOCK_CD_DE, STOCK_CL_DE, STOCK_CM_DE, SURFACES
from aircraft.paths import model_xml_path

_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def test_committed_xml_is_generated_from_parameters() -> None:
    """The committed XML is what :mod:`aircraft.build_model` renders: the same text around
    the numbers and the same numbers to 1e-12 relative. Not byte-equal: the actuator
    coefficients come from a matrix exponential whose last digit differs between CPUs'
    libm/LAPACK (seen on an AMD EPYC: 0.31627780715 against 0.3162778071); a stale file
    differs by far more (any parameter edit moves a coefficient beyond 1e-6)."""
    committed, rendered = model_xml_path().read_text(), render()
    stale = "aircraft/A320-split/A320-split.xml is stale: run `python -m aircraft.build_model`"
    assert _NUMBER.split(committed) == _NUMBER.split(rendered), stale
    a = np.array([float(x) for x in _NUMBER.findall(committed)])
    b = np.array([float(x) for x in _NUMBER.findall(rendered)])
    assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-300), stale


def _trimmed() -> JSBSimAircraft:
    ac = JSBSimAircraft()
    ac.trim(ac_point())
    return ac


def ac_point():  # type: ignore[no-untyped-def]
    from aircraft.flight_point import FlightPoint

    return FlightPoint()


@pytest.mark.parametrize("deflection_deg", [-8.0, 0.0, 5.0])
def test_equal_deflection_reproduces_stock_totals(deflection_deg: float) -> None:
    ac = _trimmed()
    op = ac.operating_point
    assert op is not None
    x = np.array([0.0, op.vt_fps, op.alpha_rad, op.theta_rad, op.h_ft])
    ac.derivatives_at(x, np.full(4, deflection_deg))
    qs = ac.get("aero/qbar-psf") * ac.get("metrics/Sw-sqft")
    rad = math.radians(deflection_deg)
    lift = sum(ac.get(f"aero/coefficient/CLDe-{s}") for s in SURFACES)
    pitch = sum(ac.get(f"aero/coefficient/CmDe-{s}") for s in SURFACES)
    drag = sum(ac.get(f"aero/coefficient/CDde-{s}") for s in SURFACES)
    roll = sum(ac.get(f"aero/coefficient/Clde-{s}") for s in SURFACES)
    assert lift == pytest.approx(qs * STOCK_CL_DE * rad, rel=1e-12, abs=1e-9)
    assert pitch == pytest.approx(qs * ac.get("metrics/cbarw-ft") * STOCK_CM_DE * rad, rel=1e-12, abs=1e-9)
    assert drag == pytest.approx(qs * STOCK_CD_DE * abs(rad), rel=1e-12, abs=1e-9)
    assert roll == pytest.approx(0.0, abs=1e-6)


def test_inner_and_outer_effectiveness_differ_and_asymmetry_rolls() -> None:
    assert GEOMETRY["li"].share != GEOMETRY["lo"].share
    ac = _trimmed()
    op = ac.operating_point
    assert op is not None
    x = np.array([0.0, op.vt_fps, op.alpha_rad, op.theta_rad, op.h_ft])
    # Right surfaces trailing edge down: more lift on the right -> rolls left (negative).
    ac.derivatives_at(x, np.array([0.0, 5.0, 0.0, 5.0]))
    assert sum(ac.get(f"aero/coefficient/Clde-{s}") for s in SURFACES) < 0
    ac.derivatives_at(x, np.array([5.0, 0.0, 5.0, 0.0]))
    assert sum(ac.get(f"aero/coefficient/Clde-{s}") for s in SURFACES) > 0


def test_misspelled_property_is_refused() -> None:
    ac = JSBSimAircraft()
    with pytest.raises(PlantError, match="fcs/elevator-li/cmd-dgs"):
        ac.set("fcs/elevator-li/cmd-dgs", 1.0)
    with pytest.raises(PlantError, match="no JSBSim property named 'fcs/elevator-xx/pos-deg'"):
        ac.get("fcs/elevator-xx/pos-deg")
