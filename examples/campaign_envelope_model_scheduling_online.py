"""Issue 12, item 3b, online: the controller with its prediction model scheduled on the
measured CAS (``ControllerConfig.model_schedule``, :mod:`ftmpc.control.model_schedule`)
against the fixed model, closed loop on JSBSim.

Runs (each fixed vs scheduled, same plant, turbulence and noise realization):

* calm air, the paper's five scenarios (fault-free, stuck and stall-load on the inner and
  the outer pair; CAS drifts 335 -> ~305 kt), deterministic: one run each;
* light turbulence + campaign_200's sensor noise (nz 0.002 g, q 0.0002 rad/s, positions
  0.02 deg), the paper's manoeuvre, fault-free, stuck inner and stall-load inner, seeds
  1..5 (turbulence seed s, noise seed 100 + s).

Per run: eps_nl mean / p95, tracking RMSE against the limit-clipped reference
(``ftmpc.metrics.tracking_rmse_g``), nz violation, false alarms (``ftmpc.scoring``), the
supervisor's diagnosis events on the faulted surfaces, the number of model switches.

    python examples/campaign_envelope_model_scheduling_online.py --out FILE.md [--p 0.03]
    python examples/campaign_envelope_model_scheduling_online.py --late-faults
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.sensors import SensorConfig
from ftmpc.closed_loop import run_scenario
from ftmpc.control.model_schedule import ModelScheduleConfig
from ftmpc.controller import ControllerConfig
from ftmpc.metrics import nz_violation_max_g, tracking_rmse_g
from ftmpc.results import RunResult
from ftmpc.scenarios import get_scenario
from ftmpc.scoring import false_alarms

CALM = ("fault-free", "stuck", "stall-load", "stuck-outer", "stall-load-outer")
TURBULENT = ("fault-free", "stuck", "stall-load")
SEEDS = (1, 2, 3, 4, 5)
NOISE = {"nz": 0.002, "q": 0.0002, "delta": 0.02}


def _diagnosis(r: RunResult) -> str:
    diag = [e for e in r.events if e.kind.startswith("diagnosed_")]
    kinds = [f"{e.surface}:{e.kind.removeprefix('diagnosed_')}@{e.t:.2f}s" for e in diag]
    return " ".join(kinds) or "-"


def _row(r: RunResult) -> dict[str, Any]:
    s = r.series
    return {
        "eps_mean": float(s["eps_nl"].mean()),
        "eps_p95": float(s["eps_nl"].quantile(0.95)),
        "rmse_g": tracking_rmse_g(r),
        "viol_g": nz_violation_max_g(r),
        "false_alarms": len(false_alarms(r)),
        "diagnosis": _diagnosis(r),
        "switches": sum(e.kind == "model_switch" for e in r.events),
        "cas_range": (float(s["cas_kt"].min()), float(s["cas_kt"].max())),
    }


def late_faults() -> None:
    """Faults after the model switches (paper manoeuvre, one surface, calm and light
    turbulence + noise seeds 1-3): FD events fixed vs scheduled, false alarms, switch times."""
    from aircraft.faults import Fault, FaultKind, FaultSchedule

    base = get_scenario("fault-free")
    kinds = ("detected", "diagnosed_stuck", "diagnosed_stall_load", "stall_load_ended")
    sched_cfg = ControllerConfig(model_schedule=ModelScheduleConfig())
    for fault in (
        Fault("li", FaultKind.STUCK, 31.0),
        Fault("ro", FaultKind.STALL_LOAD, 33.0, t_end_s=36.0),
        Fault("li", FaultKind.STUCK, 50.0),
        Fault("ro", FaultKind.STALL_LOAD, 50.0, t_end_s=53.0),
    ):
        for seed in (None, 1, 2, 3):
            sc = base.with_(faults=FaultSchedule((fault,)))
            if seed is not None:
                sc = sc.with_(
                    turbulence="light", seed=seed, sensors=SensorConfig(noise_std=NOISE, seed=100 + seed)
                )
            out = {}
            for label, cfg in (("fixed", None), ("scheduled", sched_cfg)):
                r = run_scenario(sc, plant="jsbsim", config=cfg)
                fd = [(round(e.t, 2), e.kind, e.surface) for e in r.events if e.kind in kinds]
                sw = [round(e.t, 2) for e in r.events if e.kind == "model_switch"]
                out[label] = (fd, len(false_alarms(r)), sw)
            same = out["fixed"][0] == out["scheduled"][0]
            print(
                f"- {fault.surface} {fault.kind.value} at {fault.t_start_s:g} s, "
                f"{'calm' if seed is None else f'light s{seed}'}: "
                f"FD events {'same' if same else 'DIFFERENT'} "
                f"({len(out['fixed'][0])} events), false alarms {out['fixed'][1]} / {out['scheduled'][1]}, "
                f"switches at {out['scheduled'][2]} s",
                flush=True,
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="write the Markdown tables here")
    ap.add_argument("--json", type=Path, default=None, help="write the per-run figures here")
    ap.add_argument("--p", type=float, default=None, help="MPC nz_violation_probability (default: package)")
    ap.add_argument("--late-faults", action="store_true", help="only the faults-after-the-switches check")
    args = ap.parse_args()
    if args.late_faults:
        late_faults()
        return
    base = ControllerConfig()
    if args.p is not None:
        base = dataclasses.replace(base, mpc=dataclasses.replace(base.mpc, nz_violation_probability=args.p))
    configs = {"fixed": base, "scheduled": dataclasses.replace(base, model_schedule=ModelScheduleConfig())}
    runs: list[dict[str, Any]] = []
    t0 = time.time()
    cases = [(name, "calm", None) for name in CALM] + [(n, "light", s) for n in TURBULENT for s in SEEDS]
    for name, env, seed in cases:
        sc = get_scenario(name)
        if seed is not None:
            sc = sc.with_(
                name=f"{name}-light-s{seed}",
                turbulence="light",
                seed=seed,
                sensors=SensorConfig(noise_std=NOISE, seed=100 + seed),
            )
        for label, cfg in configs.items():
            r = run_scenario(sc, plant="jsbsim", config=cfg)
            runs.append({"scenario": name, "env": env, "seed": seed, "model": label, **_row(r)})
            print(json.dumps(runs[-1]), flush=True)
    wall = time.time() - t0
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1))

    def pick(env: str, model: str, scen: str | None = None) -> list[dict[str, Any]]:
        out = [r for r in runs if r["env"] == env and r["model"] == model]
        return [r for r in out if scen is None or r["scenario"] == scen]

    p_txt = "package default" if args.p is None else f"{args.p:g}"
    lines = [
        f"### Online, closed loop on JSBSim (MPC nz_violation_probability: {p_txt})",
        "",
        "`python examples/campaign_envelope_model_scheduling_online.py"
        + ("" if args.p is None else f" --p {args.p:g}")
        + f"` ({len(runs)} runs, {wall / 60:.1f} min). Scheduled: `ControllerConfig(model_schedule="
        "ModelScheduleConfig())`, grid 295-345 kt every 10 kt at the run's altitude, CAS from the "
        "measured TAS and altitude low-passed 2 s, hysteresis 2 kt. eps_nl mean / p95 over the "
        "runs' samples pooled; RMSE and violation: mean and max over the runs.",
        "",
        "| air | scenarios | model | eps_nl mean | eps_nl p95 | tracking RMSE [g] mean (max) | "
        "nz violation max [g] | false alarms | model switches |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    groups = [("calm", None, "paper's 5"), ("light", None, "3 x 5 seeds")] + [
        ("light", n, f"{n} x 5 seeds") for n in TURBULENT
    ]
    summary: dict[str, dict[str, float]] = {}
    for env, scen, label in groups:
        for model in configs:
            rs = pick(env, model, scen)
            em = float(np.mean([r["eps_mean"] for r in rs]))
            ep = float(np.mean([r["eps_p95"] for r in rs]))
            summary[f"{env}/{scen}/{model}"] = {"mean": em, "p95": ep}
            rm = [r["rmse_g"] for r in rs]
            lines.append(
                f"| {env} | {label} | {model} | {em:.4f} | {ep:.4f} | {np.mean(rm):.4f} ({max(rm):.4f}) | "
                f"{max(r['viol_g'] for r in rs):.4f} | {sum(r['false_alarms'] for r in rs)} | "
                f"{sum(r['switches'] for r in rs)} |"
            )
    lines.append("")
    for env, scen, label in groups[:2]:
        f, s = summary[f"{env}/{scen}/fixed"], summary[f"{env}/{scen}/scheduled"]
        lines.append(
            f"- {env}, {label}: eps_nl mean {100 * (1 - s['mean'] / f['mean']):.1f} % lower, p95 "
            f"{100 * (1 - s['p95'] / f['p95']):.1f} % lower with the scheduled model."
        )
    lines += ["", "Diagnosis events (faulted surfaces), fixed -> scheduled:", ""]
    for r_f in [r for r in runs if r["model"] == "fixed" and r["scenario"] != "fault-free"]:
        r_s = next(
            r
            for r in runs
            if r["model"] == "scheduled" and r["scenario"] == r_f["scenario"] and r["seed"] == r_f["seed"]
        )
        tag = r_f["scenario"] + ("" if r_f["seed"] is None else f" s{r_f['seed']}")
        same = "same" if r_f["diagnosis"] == r_s["diagnosis"] else "DIFFERENT"
        lines.append(f"- {tag} ({r_f['env']}): {r_f['diagnosis']} -> {r_s['diagnosis']} ({same})")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
