"""Does a gust state in the estimator and the prediction help? (issue 9, item 2)

What it measures, on JSBSim in light turbulence with campaign_200's sensor noise (fault-free,
the default controller with ``EstimatorConfig(gust_state=True)``; the MPC itself is the
default one, so the closed loop is the default's):

1. **The gust estimate** (:class:`ftmpc.estimation.GustFilter`: the first-order vertical gust
   ``w_g`` and the pitch-rate gust ``q_g`` of JSBSim's Milspec model, from the one-period
   prediction error of the delay-compensated alpha, q, theta, h) against JSBSim's own
   ``atmosphere/turb-down-fps`` and ``atmosphere/q-turb-rad_sec``: correlation and RMS error.
2. **What it would add to the prediction.** The MPC's plan at ``t`` predicts nz at
   ``t + k Ts``; its error ``e_k = nz_true(t + k) - nz_plan_t[k]`` is what the back-off
   (:mod:`ftmpc.control.mpc.backoff`) covers. By superposition the gust's share of the
   predicted nz is ``Δnz_k = gain_k · ĝ_t`` (:func:`ftmpc.prediction.gust_nz_prediction`),
   whatever the commands. The script reports the spread of ``e_k`` as flown (no gust in
   the prediction), with ``Δnz_k`` of the *estimated* gust added, and with ``Δnz_k`` of
   JSBSim's *true* gust added (an oracle: the most any gust estimate could remove).
3. The closed loop's figures at the default (regulation nz sigma against the floor,
   rate-limited steps, inner rate RMS, absolute tracking, outside fraction while active).

Run: ``python examples/gust_state.py --seeds 10 --out examples/gust_state.md``
(about 1 min per 60-s run on a shared 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.parameters import CONTROL_PERIOD_S
from ftmpc import metrics
from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.environments import in_environment
from ftmpc.estimation import EstimatorConfig
from ftmpc.prediction import gust_nz_prediction
from ftmpc.scenarios import Reference, get_scenario
from trim import linearize

STAGES = (1, 5, 10, 20)
"""Prediction stages reported (k Ts = 0.04, 0.2, 0.4, 0.8 s)."""
FLOOR_G = 0.0661
"""Elevator-only floor with ZOH + 1-period delay (docs/gust_floor.md)."""


class _GustRecorder:
    """The plant, recording JSBSim's true gust ``[w_g (ft/s, down), q_g (rad/s)]`` at each
    output (a read of two JSBSim properties; nothing is written)."""

    def __init__(self, plant: Any) -> None:
        self._p = plant
        self.gust: list[tuple[float, float]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._p, name)

    def _read(self) -> None:
        fdm = self._p.aircraft.fdm
        self.gust.append((fdm["atmosphere/turb-down-fps"], fdm["atmosphere/q-turb-rad_sec"]))

    def output(self) -> Any:
        out = self._p.output()
        self._read()
        return out

    def step(self, command: Any) -> Any:
        out = self._p.step(command)
        self._read()
        return out


class _PlanRecorder:
    """The controller, recording each step's planned nz and gust estimate."""

    def __init__(self, controller: FaultTolerantController) -> None:
        self._c = controller
        self.plans: list[np.ndarray] = []
        self.gust: list[np.ndarray] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._c, name)

    def step(self, measurement: Any, nu: float) -> Any:
        out = self._c.step(measurement, nu)
        last = self._c.last_step
        assert last is not None  # set by every step
        self.plans.append(np.asarray(last.plan.nz_g, dtype=float).copy())
        g = self._c.estimator.state.gust
        self.gust.append(np.zeros(2) if g is None else np.asarray(g).copy())
        return out


def one(seed: int, regulation: bool, model: Any) -> dict[str, Any]:
    """One 60-s fault-free JSBSim run; the figures of the module docstring."""
    base = get_scenario("fault-free")
    if regulation:
        base = base.with_(name="regulation", reference=Reference(()))
    sc = in_environment(base, turbulence="light", sensor_noise=True, seed=seed)
    cfg = controller_config_for(sc, ControllerConfig(estimator=EstimatorConfig(gust_state=True)))
    controller = _PlanRecorder(FaultTolerantController(model, cfg))
    plant = _GustRecorder(make_plant("jsbsim", sc, model))
    r = simulate(scenario=sc, plant=plant, controller=controller, meta={})  # type: ignore[arg-type]
    gf = controller.estimator.gust_filter
    N = controller.mpc.config.horizon
    gp = gust_nz_prediction(controller.prediction, gf.gust, N, gf.P)
    nz = r.series["nz_true"].to_numpy()
    g_true = np.array(plant.gust[: len(nz)])
    g_hat = np.array(controller.gust)
    plans = np.array(controller.plans)
    skip = round(5.0 / CONTROL_PERIOD_S)
    n = len(nz)
    out: dict[str, Any] = {"seed": seed, "regulation": regulation}
    w_t, w_h = g_true[skip:, 0], g_hat[skip:, 0]
    out["w_true_std_fps"] = float(np.std(w_t))
    out["w_corr"] = float(np.corrcoef(w_t, w_h)[0, 1])
    out["w_rms_err_fps"] = float(np.sqrt(np.mean((w_h - w_t) ** 2)))
    out["qg_corr"] = float(np.corrcoef(g_true[skip:, 1], g_hat[skip:, 1])[0, 1])
    for k in STAGES:
        t = np.arange(skip, n - k)
        e = nz[t + k] - plans[t, k]
        d_hat = g_hat[t] @ gp.nz_gain[k - 1]
        d_true = g_true[t] @ gp.nz_gain[k - 1]
        out[f"e{k}_std_g"] = float(np.std(e))
        out[f"e{k}_gust_est_std_g"] = float(np.std(e - d_hat))
        out[f"e{k}_gust_true_std_g"] = float(np.std(e - d_true))
        out[f"pred_gust_sigma{k}_g"] = float(math.sqrt(gp.nz_var[k - 1]))
    out["nz_sigma_g"] = float(np.std(nz[skip:]))
    out["rate_limited_step_fraction"] = metrics.rate_limited_step_fraction(r)
    out["inner_rate_rms_dps"] = max(metrics.surface_rate_rms_dps(r, s) for s in ("li", "ri"))
    if not regulation:
        out["tracking_rmse_abs_g"] = metrics.tracking_rmse_g(r)
        cal = metrics.nz_outside_counts_when_active(r)
        out["outside_active"], out["active"] = cal if cal is not None else (0, 0)
    return out


def analyse(seeds: int, seed0: int) -> dict[str, Any]:
    model = linearize()
    rows = []
    for regulation in (True, False):
        for s in range(seed0, seed0 + seeds):
            t0 = time.perf_counter()
            rows.append(one(s, regulation, model))
            print(
                f"seed {s} {'regulation' if regulation else 'doublet'}: {time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
            )
    return {"rows": rows, "seeds": seeds, "seed0": seed0}


def _med(rows: list[dict[str, Any]], key: str) -> float:
    return float(np.median([r[key] for r in rows]))


def markdown(a: dict[str, Any], command: str) -> str:
    rows = a["rows"]
    reg = [r for r in rows if r["regulation"]]
    dbl = [r for r in rows if not r["regulation"]]
    lines = [
        "# A gust state in the estimator and the prediction (issue 9, item 2)",
        "",
        f"Generated by `{command}`. Method: the script's docstring. {a['seeds']} seeds "
        f"({a['seed0']}..{a['seed0'] + a['seeds'] - 1}) per scenario, 60-s fault-free JSBSim runs, "
        "light turbulence, campaign_200 sensor noise, first 5 s dropped; medians over seeds.",
        "",
        "## 1. The gust estimate against JSBSim's gust",
        "",
        "| scenario | w_g std (JSBSim) [ft/s] | corr(w_hat, w_g) | RMS(w_hat - w_g) [ft/s] "
        "| corr(q_hat, q_g) |",
        "|---|---|---|---|---|",
    ]
    for name, rr in (("regulation", reg), ("doublet", dbl)):
        lines.append(
            f"| {name} | {_med(rr, 'w_true_std_fps'):.2f} | {_med(rr, 'w_corr'):.3f} | "
            f"{_med(rr, 'w_rms_err_fps'):.2f} | {_med(rr, 'qg_corr'):.3f} |"
        )
    lines += [
        "",
        "## 2. The MPC's k-step nz prediction error, std [g]",
        "",
        "As flown (the default prediction: constant nz disturbance, no gust), with the estimated",
        "gust's share `gain_k · ĝ` added, with JSBSim's true gust's share added (oracle), and the",
        "open-loop gust nz sigma the prediction model propagates (`GustPrediction.nz_var`).",
        "",
        "| scenario | k (k Ts) | as flown | + estimated gust | + true gust (oracle) "
        "| model's gust sigma (open loop) |",
        "|---|---|---|---|---|---|",
    ]
    for name, rr in (("regulation", reg), ("doublet", dbl)):
        for k in STAGES:
            lines.append(
                f"| {name} | {k} ({k * CONTROL_PERIOD_S:.2f} s) | {_med(rr, f'e{k}_std_g'):.4f} | "
                f"{_med(rr, f'e{k}_gust_est_std_g'):.4f} | {_med(rr, f'e{k}_gust_true_std_g'):.4f} | "
                f"{_med(rr, f'pred_gust_sigma{k}_g'):.4f} |"
            )
    n_act = sum(r["active"] for r in dbl)
    frac = sum(r["outside_active"] for r in dbl) / n_act if n_act else float("nan")
    lines += [
        "",
        "## 3. The closed loop (the default controller; the gust state does not change it)",
        "",
        "| figure | value |",
        "|---|---|",
        f"| regulation nz sigma, median [min, max] [g] | {_med(reg, 'nz_sigma_g'):.4f} "
        f"[{min(r['nz_sigma_g'] for r in reg):.4f}, {max(r['nz_sigma_g'] for r in reg):.4f}] |",
        f"| ... / the floor {FLOOR_G} g (ZOH + delay) | {_med(reg, 'nz_sigma_g') / FLOOR_G:.3f} |",
        f"| ... / the issue's ~0.069 g | {_med(reg, 'nz_sigma_g') / 0.069:.3f} |",
        "| rate-limited command steps, max over runs | "
        f"{max(r['rate_limited_step_fraction'] for r in rows):.4f} |",
        f"| inner rate RMS, max over runs [deg/s] | {max(r['inner_rate_rms_dps'] for r in rows):.1f} |",
        f"| doublet: absolute tracking RMSE, median [g] | {_med(dbl, 'tracking_rmse_abs_g'):.4f} |",
        f"| doublet: outside while active (p = 3 %), pooled | {frac:.4f} "
        f"({frac / 0.03:.2f} x p, {n_act} samples) |",
        "",
        "## Reading",
        "",
        "* The filter knows the vertical gust (section 1): the estimate is what JSBSim flies, to",
        "  a fraction of sigma_w. `q_g` correlates *negatively* with JSBSim's",
        "  `atmosphere/q-turb-rad_sec`: the property's sign convention is the opposite of the",
        "  model's `q_g` (`q_air = q - q_g`, `trim/gust.py`); the magnitude of the correlation is",
        "  what counts here. (Not resolved further in this session.)",
        "* Knowing it does not make the future nz predictable (section 2): the estimated gust's",
        "  share removes a few per cent of the plans' k-step error, the true gust's no more, and",
        "  at the end of the horizon (the error the steady back-off is made of) about 1-2 %. The",
        "  rest is the gust's innovations over the horizon: a first-order Markov gust has a",
        "  white-noise derivative and the air-relative alpha follows it at once.",
        "* So a gust state in the MPC's prediction would shrink the back-off by about as much",
        "  (~0.002 g of tracking) and cannot close the regulation gap to the floor (section 3;",
        "  the floor already assumes the gust known). `EstimatorConfig.gust_state` stays off by",
        "  default and the QP does not carry the gust.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed0", type=int, default=3000)
    ap.add_argument("--out", type=Path, default=None, help="write the markdown here (and .json beside)")
    ap.add_argument("--from-json", type=Path, default=None, help="only re-render an earlier run's .json")
    args = ap.parse_args(argv)
    a = json.loads(args.from_json.read_text()) if args.from_json else analyse(args.seeds, args.seed0)
    cmd = f"python examples/gust_state.py --seeds {a['seeds']} --seed0 {a['seed0']}"
    if args.out:
        cmd += f" --out {args.out}"
    md = markdown(a, cmd.strip())
    if args.out:
        args.out.write_text(md)
        args.out.with_suffix(".json").write_text(json.dumps(a, indent=1) + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
