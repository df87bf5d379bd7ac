"""Issue 12, item 3b, measured offline: how much of eps_nl a prediction model scheduled on
the current CAS would remove, against the fixed linearization at the trim point.

The paper's fault-free 60-s manoeuvre on JSBSim (12,500 ft / 335 kt, thrust fixed: CAS
falls ~35 kt). From the run's true states ``[q, V, alpha, theta, h]`` and surface
positions (every 0.04-s controller period) the one-period prediction error of the
aircraft states is recomputed with

* ``fixed``: the linearization at the trim point (what the controller uses);
* ``switched``: the linearization of a CAS grid (every 10 kt, same altitude) nearest the
  current CAS;
* ``interpolated``: A, B and the trim values interpolated linearly in CAS between the grid's
  linearizations (an LPV model);

each ``x(k+1) = x0 + Ad (x(k) - x0) + Bd (u - u0) + c`` with the surfaces' mean position over
the period, and nondimensionalised as eps_nl (1 deg/s, 1 kt, 1 deg over ``[q, V, alpha]``,
``ftmpc.estimation``). ``c`` is the drift of flying a grid point with the run's throttle
(fixed at the 335-kt trim value) instead of that point's trim throttle: JSBSim's
``FGLinearization`` throttle column x the throttle difference x Ts (zero for ``fixed``).
Without it the scheduled models are worse than the fixed one: 0.044 of throttle at
305 kt is 0.6 ft/s^2, 0.015 kt per period, twice the whole eps_nl of the run.

    python examples/campaign_envelope_model_scheduling.py --out FILE.md
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from aircraft.flight_point import FlightPoint
from aircraft.jsbsim_plant import JSBSimAircraft
from aircraft.parameters import CONTROL_PERIOD_S, SURFACES
from ftmpc.closed_loop import run_scenario
from ftmpc.estimation import DEFAULT_EPS_SCALE
from trim import linearize

GRID_CAS_KT = (285.0, 295.0, 305.0, 315.0, 325.0, 335.0, 345.0)
ALTITUDE_FT = 12_500.0


def _model(cas: float, throttle: float) -> tuple[np.ndarray, ...]:
    """Ad, Bd, x0, u0 at (ALTITUDE_FT, cas) and the drift per period of flying there with
    ``throttle`` instead of the trim throttle (JSBSim's FGLinearization throttle column)."""
    point = FlightPoint(ALTITUDE_FT, cas)
    m = linearize(point)
    op = m.operating_point
    x0 = np.array([0.0, op.vt_fps, op.alpha_rad, op.theta_rad, op.h_ft])
    u0 = np.array([op.elevator_deg[s] for s in SURFACES])
    ac = JSBSimAircraft()
    ac.trim(point)
    lin = ac.jsbsim_linearization()
    col = np.asarray(lin["B"])[:, list(lin["inputs"]).index("ThtlCmd")]
    rows = [list(lin["states"]).index(n) for n in ("Q", "Vt", "Alpha", "Theta", "Alt")]
    drift = col[rows] * (throttle - op.throttle) * CONTROL_PERIOD_S
    return np.asarray(m.discrete.A), np.asarray(m.discrete.B), x0, u0, drift


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="write the Markdown table here")
    args = ap.parse_args()
    r = run_scenario("fault-free", plant="jsbsim")
    s = r.series
    x = np.column_stack(
        [
            np.radians(s["q_dps"]),
            s["vt_fps"],
            np.radians(s["alpha_deg"]),
            np.radians(s["theta_deg"]),
            s["h_ft"],
        ]
    )
    u = np.column_stack([s[f"pos_{c}"] for c in SURFACES])
    cas = s["cas_kt"].to_numpy()
    throttle = float(s["throttle"].iloc[0])  # fixed over the run
    models = [_model(c, throttle) for c in GRID_CAS_KT]
    scale = np.array([DEFAULT_EPS_SCALE[k] for k in ("q", "V", "alpha")])

    def predict(k: int, mdl: tuple[np.ndarray, ...]) -> np.ndarray:
        a, b, x0, u0, drift = mdl
        um = 0.5 * (u[k] + u[k + 1])
        return x0 + a @ (x[k] - x0) + b @ (um - u0) + drift

    def interp(c: float) -> tuple[np.ndarray, ...]:
        c = min(max(c, GRID_CAS_KT[0]), GRID_CAS_KT[-1])
        j = min(int(np.searchsorted(GRID_CAS_KT, c)), len(GRID_CAS_KT) - 1)
        j = max(j, 1)
        w = (c - GRID_CAS_KT[j - 1]) / (GRID_CAS_KT[j] - GRID_CAS_KT[j - 1])
        return tuple((1 - w) * p + w * q for p, q in zip(models[j - 1], models[j], strict=True))

    fixed = models[GRID_CAS_KT.index(335.0)]
    eps: dict[str, list[float]] = {"fixed": [], "switched": [], "interpolated": []}
    for k in range(len(x) - 1):
        near = models[int(np.argmin([abs(cas[k] - c) for c in GRID_CAS_KT]))]
        for name, mdl in (("fixed", fixed), ("switched", near), ("interpolated", interp(cas[k]))):
            e = (x[k + 1] - predict(k, mdl))[:3] / scale
            eps[name].append(float(np.linalg.norm(e)))
    t = s.index.to_numpy() if "t" not in s else s["t"].to_numpy()
    late = t[:-1] >= 30.0
    lines = [
        "# Scheduled prediction model, measured offline (issue 12, item 3b)",
        "",
        f"`python examples/campaign_envelope_model_scheduling.py`: the paper's fault-free 60-s "
        f"run on JSBSim, CAS {cas[0]:.1f} -> {cas[-1]:.1f} kt (min {cas.min():.1f}), altitude "
        f"{s['h_ft'].min():.0f}-{s['h_ft'].max():.0f} ft; one-period prediction error of "
        f"[q, V, alpha] in eps_nl units, grid {', '.join(f'{c:g}' for c in GRID_CAS_KT)} kt at "
        f"{ALTITUDE_FT:,.0f} ft. The controller's own eps_nl in the run: mean "
        f"{s['eps_nl'].mean():.3f}, p95 {s['eps_nl'].quantile(0.95):.3f}.",
        "",
        "| model | mean | p95 | max | mean, t >= 30 s |",
        "|---|---|---|---|---|",
    ]
    for name, v in eps.items():
        a = np.asarray(v)
        lines.append(
            f"| {name} | {a.mean():.4f} | {np.quantile(a, 0.95):.4f} | {a.max():.4f} | {a[late].mean():.4f} |"
        )
    f0 = np.asarray(eps["fixed"])
    for name in ("switched", "interpolated"):
        a = np.asarray(eps[name])
        lines.append("")
        lines.append(
            f"{name}: the mean one-period error is {100 * (1 - a.mean() / f0.mean()):.1f} % lower "
            f"than the fixed model's ({100 * (1 - a[late].mean() / f0[late].mean()):.1f} % lower "
            f"for t >= 30 s)."
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        old = args.out.read_text() if args.out.exists() else ""
        keep = old[old.index("\n## Online") :] if "\n## Online" in old else ""  # the online tables
        args.out.write_text(text + keep)
    assert math.isfinite(f0.mean())


if __name__ == "__main__":
    main()
