"""bank_max_deg and cas_drift_kt: pure functions of a result's series."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ftmpc.metrics import bank_max_deg, cas_drift_kt
from ftmpc.results import RunResult


def _result(phi: list[float], cas: list[float]) -> RunResult:
    t = np.arange(len(phi)) * 0.04
    series = pd.DataFrame({"t": t, "phi_deg": phi, "cas_kt": cas}).set_index("t")
    return RunResult(series, [], {"scenario": "synthetic", "plant": "none"})


def test_bank_max_is_the_largest_absolute_bank() -> None:
    assert bank_max_deg(_result([0.0, 1.5, -3.2, 2.0], [335.0] * 4)) == pytest.approx(3.2)


def test_cas_drift_is_the_largest_departure_from_the_initial_cas_either_way() -> None:
    assert cas_drift_kt(_result([0.0] * 4, [335.0, 330.0, 341.0, 336.0])) == pytest.approx(6.0)
    assert cas_drift_kt(_result([0.0] * 3, [300.0, 300.0, 300.0])) == 0.0
