"""The closed loop's series log: its columnar build is the per-row table, bit for bit."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from ftmpc.closed_loop import _SeriesLog


def _out(rng: np.random.Generator, k: int) -> SimpleNamespace:
    def four() -> np.ndarray:
        return rng.normal(size=4)

    truth = SimpleNamespace(
        nz=1.0 + 0.1 * rng.normal(),
        cas_kt=300.0 + rng.normal(),
        h=12500.0 + rng.normal(),
        alpha=0.05 * rng.normal(),
        theta=0.05 * rng.normal(),
        q=0.01 * rng.normal(),
        phi=0.01 * rng.normal(),
        V=560.0 + rng.normal(),
        beta=1e-3 * rng.normal(),
        aileron_deg=rng.normal(),
        rudder_deg=rng.normal(),
        throttle=0.9 + 0.01 * rng.normal(),
        delta=four(),
        lower_deg=four(),
        upper_deg=four(),
    )
    return SimpleNamespace(truth=truth, measurement=SimpleNamespace(nz=1.0 + rng.normal(), delta=four()))


def test_columnar_frame_is_the_per_row_table() -> None:
    """Telemetry of every type the controller emits (floats, ints, bools, strings, a float
    column with an int or a None in it, a key the plant side also has): the frame equals
    the one pandas builds from per-row dicts, values, dtypes and column order."""
    rng = np.random.default_rng(4)
    log = _SeriesLog()
    telemetry = []
    rows = []
    for k in range(300):
        out = _out(rng, k)
        cmd = rng.normal(size=4)
        log.record(0.04 * k, 1.0 + 0.01 * k, out, cmd, 0.5 + 1e-3 * k)
        tel = {
            "nz_hat": float(rng.normal()),
            "iterations": int(rng.integers(0, 30)),
            "fallback": bool(k % 7 == 0),
            "status": "solved" if k % 5 else "max_iter",
            "mixed_int": 3 if k == 10 else float(k) / 3.0,
            "maybe": None if k % 11 == 0 else float(k),
            "h_ft": -1.0,  # overwrites the plant side's column, as dict.update
        }
        telemetry.append(tel)
        tr, m = out.truth, out.measurement
        row = {
            "t": round(0.04 * k, 6),
            "nz_ref": 1.0 + 0.01 * k,
            "nz_true": tr.nz,
            "nz_meas": m.nz,
            "cas_kt": tr.cas_kt,
            "h_ft": tr.h,
            "alpha_deg": np.degrees(tr.alpha),
            "theta_deg": np.degrees(tr.theta),
            "q_dps": np.degrees(tr.q),
            "phi_deg": np.degrees(tr.phi),
            "vt_fps": tr.V,
            "step_ms": 0.5 + 1e-3 * k,
            "beta_deg": np.degrees(tr.beta),
            "aileron_deg": tr.aileron_deg,
            "rudder_deg": tr.rudder_deg,
            "throttle": tr.throttle,
        }
        for i, s in enumerate(("li", "ri", "lo", "ro")):
            row |= {
                f"cmd_{s}": cmd[i],
                f"pos_{s}": tr.delta[i],
                f"pos_meas_{s}": m.delta[i],
                f"travel_lower_{s}": tr.lower_deg[i],
                f"travel_upper_{s}": tr.upper_deg[i],
            }
        rows.append({**row, **tel})
    got = log.frame(telemetry)
    want = pd.DataFrame(rows).set_index("t")
    assert list(got.columns) == list(want.columns)
    assert list(got.dtypes) == list(want.dtypes)
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert got["mixed_int"].dtype == np.float64 and got["maybe"].isna().sum() == 28


def test_np_degrees_is_math_degrees_bit_for_bit() -> None:
    """The frame converts its angle columns with np.degrees where the per-row log used
    math.degrees: the same product by 180/pi, on random, tiny, huge and special values."""
    import math

    rng = np.random.default_rng(9)
    x = np.concatenate(
        [rng.normal(size=20_000), rng.normal(size=2_000) * 1e-310, rng.normal(size=2_000) * 1e300]
    )
    x = np.concatenate([x, [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324]])
    a = np.degrees(x)
    b = np.array([math.degrees(v) for v in x.tolist()])
    assert np.array_equal(a.view(np.int64), b.view(np.int64))
