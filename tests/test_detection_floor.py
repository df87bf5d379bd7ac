"""The detection-floor analysis (examples/detection_floor.py): its counterfactual and bounds.

One JSBSim validation case (same builder as the campaign) checks that the healthy-actuator
replay reproduces the plant before the onset and sees the jam after it, and that the
information bounds are ordered as derived (model bound <= oracle bound, so t*_A <= t*_B).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("detection_floor", ROOT / "examples" / "detection_floor.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["detection_floor"] = mod
    spec.loader.exec_module(mod)
    return mod


DF = _load()
CAL = {"run_rms_min_deg": {"inner": 0.035, "outer": 0.030}, "cross_run_rms_min_deg": 0.028}


def test_information_bounds_are_ordered_and_match_the_gaussian_formulas() -> None:
    rng = np.random.default_rng(7)
    mu = rng.normal(0.0, 0.1, size=(500, 4))
    kl = DF.information(mu, CAL)
    a, b = kl["A"], kl["B"]
    assert np.all(b <= a + 1e-12) and np.all(b >= 0)
    np.testing.assert_allclose(a, mu**2 / (2 * DF.SIGMA_DEG**2))
    # one jammed surface, healthy partner: the pair bound lies between the pair difference
    # with white noise of std sqrt(2) sigma and the oracle's own residual
    single = np.zeros((1, 4))
    single[0, 0] = 0.1
    b1 = DF.information(single, CAL)["B"][0, 0]
    assert 0.1**2 / (4 * DF.SIGMA_DEG**2) <= b1 <= 0.1**2 / (2 * DF.SIGMA_DEG**2)


@pytest.mark.slow
def test_counterfactual_reproduces_the_plant_and_sees_the_jam() -> None:
    from ftmpc.campaign.cases import case_at
    from ftmpc.campaign.run import make_runner
    from ftmpc.campaign.spec import load_campaign

    spec = load_campaign(ROOT / "examples" / "campaign_validation.toml")
    case = case_at(spec, 6)  # stuck inner pair (a validation case; seeds from the campaign)
    assert case.fault_kind == "stuck"
    r = make_runner().run(case, "jsbsim")
    p, p0, err = DF.counterfactual(r)
    assert err < 1e-9  # the healthy replay is the plant's actuator map, frame for frame
    t = r.series.index.to_numpy()
    t0 = min(f["t_start_s"] for f in r.meta["faults"])
    mu = p - p0
    assert np.max(np.abs(mu[t < t0])) < 1e-9
    assert np.max(np.abs(mu[t >= t0][:, :2])) > 0.05  # the stuck inner pair leaves its path
    rows, _ = DF.analyse_run(r, CAL, DF.LN_ARL0_ONE)
    assert {x["surface"] for x in rows} == {"li", "ri"}
    for x in rows:
        assert x["t_A_s"] <= x["t_B_s"] + 1e-9
        assert x["t_A_group_s"] <= x["t_A_s"] + 1e-9
        assert x["detected"] and x["delay_s"] is not None and math.isfinite(x["t_A_s"])
        assert x["delay_s"] >= x["t_A_s"]  # no test beats the oracle's mean-information time here
