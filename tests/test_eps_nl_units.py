"""eps_nl_g (issue 9, item 1): the one-step prediction error mapped to nz, in g."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aircraft.parameters import MODEL_ACTUATORS
from ftmpc.estimation import EstimatorConfig, StateEstimator
from tests.linear_fixtures import FIXTURE_TRIM, FramePlant, fixture_aircraft, fixture_model

TRIM_U = FIXTURE_TRIM.delta_deg


def test_eps_nl_g_is_the_nz_of_a_constructed_state_mismatch_in_g() -> None:
    """At rest the prediction is trim; a measurement off by Δ = (Δq, ΔV, Δα) is a one-step
    state error Δ, so eps_nl_g = |C_nz Δ| [g] and eps_nl = ||S Δ|| [-]. Changing the
    nondimensionalisation S changes eps_nl and leaves eps_nl_g alone."""
    model = fixture_model()
    names = model.aircraft_states
    delta = {"q": 0.01, "V": 3.0, "alpha": 0.004}  # rad/s, ft/s, rad
    d = np.array([delta.get(s, 0.0) for s in names])
    out = {}
    for label, scale in (("default", {}), ("coarse", {"q": 1.0, "V": 100.0, "alpha": 1.0})):
        est = StateEstimator(model, FIXTURE_TRIM, EstimatorConfig(eps_scale=scale))
        plant = FramePlant(fixture_aircraft(), actuators=dict(MODEL_ACTUATORS), clip_travel=False)
        meas = plant.measure()
        for _ in range(3):
            o = est.update(meas, TRIM_U)
            assert o.eps_nl == 0.0 and o.eps_nl_g == 0.0
            meas = plant.step(TRIM_U)
        off = replace(meas, **{k: getattr(meas, k) + v for k, v in delta.items()})
        out[label] = est.update(off, TRIM_U)
    expected_g = abs(float(np.asarray(model.C_nz) @ d))
    assert expected_g > 1e-3  # a visible nz error
    for o in out.values():
        np.testing.assert_allclose(o.eps_nl_g, expected_g, rtol=1e-6)
    assert out["coarse"].eps_nl < 0.1 * out["default"].eps_nl
