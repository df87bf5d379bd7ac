"""The realized regulation floor on JSBSim: reference LQG vs the MPC on the same seeds (issue 9).

Each run: fault-free, nz regulated at trim (no doublets, thrust fixed, the paper's setting),
light turbulence, campaign_200 sensor noise, one seed; the same scenario, plant, sensors and
turbulence seed for every controller. Figure: the standard deviation of the true nz after
the first 5 s. Controllers (``--controllers``):

* ``lqg``: :class:`examples.lqg_reference.LQGRegulator`, the H2-optimal regulator on
  aircraft + actuators + gust with the project's estimator and gust filter (``--rho``;
  ``lqg:1e-6`` sets rho in the name);
* ``lqg-true-gust``: the same with JSBSim's true gust in the state (a bound);
* ``mpc``: the default controller (``ControllerConfig()``); other ``mpc-*`` names are the
  one-thing-at-a-time variants of :data:`MPC_VARIANTS` (``mpc-no-gust-nz``: the gust state
  explicitly off, the default up to session 6; ``mpc-gust-nz-10``: the same as ``mpc``
  since session 7, when the gust nz feed-forward became the default).

The ratio MPC / LQG is formed per seed (paired), its mean and a 95 % t-interval over seeds.

Run: ``python examples/regulation_floor.py --seeds 10 --seed0 3000 --duration 120 --out
examples/regulation_floor.md`` (``--from-json`` re-renders).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from lqg_reference import LQGRegulator  # sibling module (examples/ is the script directory)
from scipy import stats

from aircraft.parameters import CONTROL_PERIOD_S
from ftmpc import metrics
from ftmpc.closed_loop import controller_config_for, make_plant, simulate
from ftmpc.controller import ControllerConfig, FaultTolerantController
from ftmpc.environments import in_environment
from ftmpc.estimation import EstimatorConfig
from ftmpc.scenarios import Reference, get_scenario
from trim import linearize

FLOOR_G = 0.0661
"""Computed elevator-only floor with ZOH + one-period delay (docs/gust_floor.md)."""
ISSUE_FLOOR_G = 0.069
"""The issue's ~0.069 g."""

SCENARIO_TEXT = {
    "autothrust": "autothrust on (speed held), no altitude hold, limits 0.796-1.196 g (centred on trim)",
    "regulation": "thrust fixed, no altitude hold, the paper's limits 0.8-1.2 g",
    "long-regulation": "autothrust and altitude hold (ν from the hold), limits 0.796-1.196 g",
}
"""How each ``--scenario`` flies (:func:`one`)."""

MPC_VARIANTS: dict[str, dict[str, Any]] = {
    "mpc": {},
    "mpc-paper": {"mpc": {"nz_violation_probability": None}},
    "mpc-no-tightening": {"mpc": {"nz_violation_probability": None, "tightening": False}},
    "mpc-nz-only": {"mpc": {"aircraft_weights": {"q": 0.0, "V": 0.0, "alpha": 0.0, "theta": 0.0, "h": 0.0}}},
    "mpc-nz-weight-30": {"mpc": {"nz_weight": 30.0}},
    "mpc-dist-nz-1": {"estimator": {"disturbance_gain_nz": 1.0}},
    "mpc-dist-nz-0.1": {"estimator": {"disturbance_gain_nz": 0.1}},
    "mpc-du-0": {"mpc": {"input_rate_weight": 0.0}},
    "mpc-input-0.1": {"mpc": {"input_weight": 0.1}},
    "mpc-el-weights-0.01": {
        "mpc": {"position_weight": 0.01, "rate_weight": 0.01, "acceleration_weight": 0.01}
    },
    "mpc-nz-weight-10": {"mpc": {"nz_weight": 10.0}},
    "mpc-nz-weight-100": {"mpc": {"nz_weight": 100.0}},
    "mpc-nz-weight-30-du-10": {"mpc": {"nz_weight": 30.0, "input_rate_weight": 10.0}},
    "mpc-gust-nz-10": {"estimator": {"gust_state": True, "gust_nz_stages": 10}},
    "mpc-no-gust-nz": {"estimator": {"gust_state": False, "gust_nz_stages": 0}},
    "mpc-gust-nz-5": {"estimator": {"gust_state": True, "gust_nz_stages": 5}},
    "mpc-gust-nz-20": {"estimator": {"gust_state": True, "gust_nz_stages": 20}},
    "mpc-gust-nz-10-paper": {
        "estimator": {"gust_state": True, "gust_nz_stages": 10},
        "mpc": {"nz_violation_probability": None},
    },
    "mpc-gust-nz-10-nz-weight-10": {
        "estimator": {"gust_state": True, "gust_nz_stages": 10},
        "mpc": {"nz_weight": 10.0},
    },
    "mpc-rho1-100": {"mpc": {"rho1": 100.0, "rho1_exact": 100.0}},
    "mpc-rho1-1000": {"mpc": {"rho1": 1000.0, "rho1_exact": 1000.0}},
    "mpc-rho1q-1000": {"mpc": {"rho1": 1000.0}},
}
"""One change at a time from the default ControllerConfig (sub-config field overrides)."""


def _config(name: str) -> ControllerConfig:
    over = MPC_VARIANTS[name]
    base = ControllerConfig()
    return dataclasses.replace(
        base,
        mpc=dataclasses.replace(base.mpc, **over.get("mpc", {})),
        estimator=dataclasses.replace(base.estimator, **over.get("estimator", {})),
    )


class _GustRecorder:
    """The plant, keeping JSBSim's true gust ``(w_g down [ft/s], q_g [rad/s])`` at each
    output: ``atmosphere/turb-down-fps`` and ``atmosphere/q-turb-rad_sec`` as they are
    (the sign that flies best in the oracle LQG, docs/gust_floor.md section 7). Reads only."""

    def __init__(self, plant: Any) -> None:
        self._p = plant
        self.last = (0.0, 0.0)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._p, name)

    def _read(self) -> None:
        fdm = self._p.aircraft.fdm
        self.last = (float(fdm["atmosphere/turb-down-fps"]), float(fdm["atmosphere/q-turb-rad_sec"]))

    def output(self) -> Any:
        out = self._p.output()
        self._read()
        return out

    def step(self, command: Any) -> Any:
        out = self._p.step(command)
        self._read()
        return out


def one(
    controller: str,
    seed: int,
    duration_s: float,
    model: Any,
    rho: float = 1e-4,
    scenario: str = "autothrust",
) -> dict[str, Any]:
    """One regulation run of ``scenario`` for ``duration_s``; sigma and the command figures.

    ``"autothrust"`` (default): the long-regulation scenario without its altitude hold --
    ν = trim nz, the autothrust holds the speed, limits centred on trim (0.796-1.196 g), so
    neither controller's flight condition drifts; ``"regulation"``: thrust fixed, ν = trim
    nz, the paper's limits (the MPC's back-off/tightening then pulls nz above trim and the
    aircraft climbs and slows, which lowers its gust response: not like for like);
    ``"long-regulation"``: with the altitude hold (its ν then dominates the MPC's nz
    spread)."""
    if scenario == "regulation":
        base = get_scenario("fault-free").with_(name="regulation", reference=Reference(()))
    elif scenario == "autothrust":
        base = get_scenario("long-regulation").with_(name="autothrust", altitude_hold=False)
    else:
        base = get_scenario(scenario)
    base = base.with_(duration_s=duration_s)
    sc = in_environment(base, turbulence="light", sensor_noise=True, seed=seed)
    plant = _GustRecorder(make_plant("jsbsim", sc, model))
    tic = time.perf_counter()
    kind, _, rho_s = controller.partition(":")
    rho = float(rho_s) if rho_s else rho
    if kind.startswith("lqg"):
        cfg = controller_config_for(sc, ControllerConfig(estimator=EstimatorConfig(gust_state=True)))
        ctrl: Any = LQGRegulator(
            model,
            cfg.estimator,
            cfg.actuators,
            rho=rho,
            gust={"lqg-true-gust": "true", "lqg-no-gust": "none"}.get(kind, "estimated"),
            true_gust=lambda: plant.last,
        )
    else:
        ctrl = FaultTolerantController(model, controller_config_for(sc, _config(controller)))
    r = simulate(scenario=sc, plant=plant, controller=ctrl, meta={})  # type: ignore[arg-type]
    nz = r.series["nz_true"].to_numpy()
    k5 = round(5.0 / CONTROL_PERIOD_S)
    cas, h = r.series["cas_kt"].to_numpy(), r.series["h_ft"].to_numpy()
    return {
        "controller": controller,
        "scenario": scenario,
        "seed": seed,
        "duration_s": duration_s,
        "cas_range_kt": float(cas[k5:].max() - cas[k5:].min()),
        "h_range_ft": float(h[k5:].max() - h[k5:].min()),
        "nz_sigma_g": float(np.std(nz[k5:])),
        "nz_mean_g": float(np.mean(nz[k5:])),
        "rate_limited_step_fraction": metrics.rate_limited_step_fraction(r),
        "inner_rate_rms_dps": max(metrics.surface_rate_rms_dps(r, s) for s in ("li", "ri")),
        "detections": sum(e.kind == "detected" for e in r.events),
        "wall_s": time.perf_counter() - tic,
    }


def paired_ratio(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of a_i / b_i and its 95 % t-interval."""
    r = np.asarray(a) / np.asarray(b)
    m = float(r.mean())
    if r.size < 2:
        return m, math.nan, math.nan
    h = float(stats.t.ppf(0.975, r.size - 1) * r.std(ddof=1) / math.sqrt(r.size))
    return m, m - h, m + h


def markdown(a: dict[str, Any]) -> str:
    rows = a["rows"]
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    seeds = sorted({r["seed"] for r in rows})
    by = {(r["controller"], r["seed"]): r for r in rows}
    ref = ctrls[0]  # the reference: the first controller given (the LQG)
    lines = [
        "# The realized regulation floor on JSBSim (issue 9)",
        "",
        f"Generated by `{a['command']}`. Fault-free regulation at trim nz, "
        f"{SCENARIO_TEXT[rows[0].get('scenario', 'regulation')]}, light turbulence, campaign_200 "
        f"sensor noise, {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}) x {rows[0]['duration_s']:.0f} s, "
        "nz sigma after the first 5 s. Same seeds for every controller; the ratio column is "
        "the mean over seeds of sigma / the reference's sigma on the same seed, with a 95 % "
        "t-interval.",
        "",
        "## Per seed: nz sigma [g]",
        "",
        "| seed | " + " | ".join(ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    for s in seeds:
        cells = [f"{by[(c, s)]['nz_sigma_g']:.4f}" if (c, s) in by else "-" for c in ctrls]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Summary",
        "",
        f"| controller | nz sigma mean [g] | / {ref} (paired mean, 95 % CI) | / 0.0661 g | / 0.069 g "
        "| mean nz [g] | altitude range mean [ft] | rate-limited steps (max) | inner rate RMS max [deg/s] "
        "| detections |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in ctrls:
        rs = [by[(c, s)] for s in seeds if (c, s) in by]
        sig = [r["nz_sigma_g"] for r in rs]
        common = [s for s in seeds if (c, s) in by and (ref, s) in by]
        if common and c != ref:
            m, lo, hi = paired_ratio(
                [by[(c, s)]["nz_sigma_g"] for s in common], [by[(ref, s)]["nz_sigma_g"] for s in common]
            )
            ratio = f"{m:.3f} [{lo:.3f}, {hi:.3f}]"
        else:
            ratio = "1 (reference)" if c == ref else "-"
        mean = float(np.mean(sig))
        lines.append(
            f"| {c} | {mean:.4f} | {ratio} | {mean / FLOOR_G:.3f} | {mean / ISSUE_FLOOR_G:.3f} "
            f"| {np.mean([r['nz_mean_g'] for r in rs]):.4f} | {np.mean([r['h_range_ft'] for r in rs]):.0f} "
            f"| {max(r['rate_limited_step_fraction'] for r in rs):.4f} "
            f"| {max(r['inner_rate_rms_dps'] for r in rs):.1f} | {sum(r['detections'] for r in rs)} |"
        )
    lines += ["", "Reading and method: `docs/gust_floor.md`, section 4.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed0", type=int, default=3000)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument(
        "--scenario", choices=["autothrust", "regulation", "long-regulation"], default="autothrust"
    )
    ap.add_argument("--rho", type=float, default=1e-4)
    ap.add_argument("--controllers", nargs="+", default=["lqg", "mpc"])
    ap.add_argument("--out", type=Path, default=None, help="Markdown here, .json beside")
    ap.add_argument("--from-json", type=Path, nargs="+", default=None, help="re-render (merge) runs")
    args = ap.parse_args(argv)
    if args.from_json:
        parts = [json.loads(p.read_text()) for p in args.from_json]
        a = {"command": parts[0]["command"], "rows": [r for p in parts for r in p["rows"]]}
    else:
        model = linearize(get_scenario("fault-free").flight_point)
        rows = []
        for c in args.controllers:
            for s in range(args.seed0, args.seed0 + args.seeds):
                row = one(c, s, args.duration, model, args.rho, args.scenario)
                print(json.dumps(row), file=sys.stderr, flush=True)
                rows.append(row)
        cmd = "python examples/regulation_floor.py " + " ".join(argv if argv is not None else sys.argv[1:])
        a = {"command": cmd, "rows": rows}
    text = markdown(a)
    print(text)
    if args.out is not None:
        args.out.write_text(text)
        if not args.from_json and args.out.suffix == ".md":
            args.out.with_suffix(".json").write_text(json.dumps(a, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
