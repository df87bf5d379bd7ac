"""The README's figures for the FCS around the pitch channel (issue 12), one JSON line each.

    python examples/fcs_results.py bank     # bank with/without the lateral hold, 60 runs
    python examples/fcs_results.py long     # 600-s regulation with/without AP and autothrust
    python examples/fcs_results.py cas-floor  # the CAS the gust itself causes (long-regulation)

``bank``: the paper's reference in light turbulence, sensor noise as campaign_200,
turbulence seeds 2-6 x {no fault, li stuck at 2.65/31 s, ro stall load at 2.65/12/33 s}, the
lateral hold on and off (about 3 s of wall time per run on an idle core). ``long``: the
``long-regulation`` scenarios over seeds and with a fault at 400 s (about 1 min per run).
``cas-floor``: ``long-regulation`` (autothrust + altitude hold) seeds 1-4, and the same
turbulence with the thrust fixed: every controller period the CAS is split into the part
the gust itself causes, ``CAS(air-relative TAS) - CAS(earth-relative speed)`` (JSBSim's
``velocities/u-fps, v-fps, w-fps`` against ``velocities/vt-fps``, ISA CAS), and the rest,
the aircraft's own speed change, which is all a throttle law can act on. The 10-s means
(250 samples, centred) of each against the initial CAS.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from aircraft.faults import Fault, FaultKind, FaultSchedule
from aircraft.sensors import SensorConfig
from ftmpc.closed_loop import run_scenario
from ftmpc.metrics import bank_max_deg, cas_drift_kt
from ftmpc.results import RunResult
from ftmpc.scenarios import NZ_LIMITS_G, get_scenario
from trim import linearize

STALL = FaultKind.STALL_LOAD
STUCK = FaultKind.STUCK


def _events(r: RunResult) -> list[tuple[float, str, str]]:
    return [(round(e.t, 2), e.kind, e.surface) for e in r.events]


def bank() -> None:
    base = get_scenario("fault-free")
    model = linearize(base.flight_point)
    faults: dict[str, Fault | None] = {
        "none": None,
        "li stuck 2.65 s": Fault("li", STUCK, 2.65),
        "li stuck 31 s": Fault("li", STUCK, 31.0),
        "ro stall load 2.65 s": Fault("ro", STALL, 2.65, t_end_s=5.65),
        "ro stall load 12 s": Fault("ro", STALL, 12.0, t_end_s=15.0),
        "ro stall load 33 s": Fault("ro", STALL, 33.0, t_end_s=36.0),
    }
    for seed in (2, 3, 4, 5, 6):
        noise = SensorConfig(noise_std={"nz": 0.002, "q": 0.0002, "delta": 0.02}, seed=100 + seed)
        for name, f in faults.items():
            for hold in (True, False):
                s = base.with_(
                    name="bank-sweep",
                    turbulence="light",
                    seed=seed,
                    sensors=noise,
                    lateral_hold=hold,
                    faults=FaultSchedule(() if f is None else (f,)),
                )
                r = run_scenario(s, model=model)
                ser = r.series
                print(
                    json.dumps(
                        {
                            "seed": seed,
                            "fault": name,
                            "lateral_hold": hold,
                            "bank_max_deg": round(bank_max_deg(r), 2),
                            "aileron_max_deg": round(float(ser["aileron_deg"].abs().max()), 3),
                            "beta_max_deg": round(float(ser["beta_deg"].abs().max()), 3),
                            "rudder_max_deg": round(float(ser["rudder_deg"].abs().max()), 3),
                            "events": [e for e in _events(r) if not e[1].startswith("fault_")],
                        }
                    ),
                    flush=True,
                )


def _long_report(tag: str, r: RunResult) -> None:
    s = r.series
    c10 = s["cas_kt"].rolling(250, center=True).mean().dropna() - s["cas_kt"].iloc[0]
    h = s["h_ft"] - s["h_ft"].iloc[0]
    print(
        json.dumps(
            {
                "run": tag,
                "h_dev_ft": [round(h.min()), round(h.max())],
                "cas_kt": [round(s["cas_kt"].min(), 1), round(s["cas_kt"].max(), 1)],
                "cas_10s_mean_dev_kt": [round(c10.min(), 1), round(c10.max(), 1)],
                "cas_drift_kt": round(cas_drift_kt(r), 1),
                "bank_max_deg": round(bank_max_deg(r), 2),
                "throttle": [round(s["throttle"].min(), 3), round(s["throttle"].max(), 3)],
                "elevator_min_deg": round(min(s[f"pos_{x}"].min() for x in ("li", "ri", "lo", "ro")), 1),
                "eps_nl_mean": round(s["eps_nl"].mean(), 3),
                "eps_nl_p95": round(s["eps_nl"].quantile(0.95), 3),
                "events": _events(r),
            }
        ),
        flush=True,
    )


def long() -> None:
    fixed = get_scenario("long-regulation-fixed")
    _long_report(
        "before issue 12 (no lateral hold, fixed thrust, paper limits)",
        run_scenario(fixed.with_(nz_limits_g=NZ_LIMITS_G, lateral_hold=False)),
    )
    _long_report("long-regulation-fixed", run_scenario(fixed))
    for seed in (1, 2, 3, 4):
        _long_report(
            f"long-regulation seed {seed}", run_scenario(get_scenario("long-regulation").with_(seed=seed))
        )
    _long_report(
        "long-regulation, paper limits",
        run_scenario(get_scenario("long-regulation").with_(nz_limits_g=NZ_LIMITS_G)),
    )
    for name in ("long-regulation", "long-regulation-fixed"):
        for f in (Fault("li", STUCK, 400.0), Fault("ro", STALL, 400.0, t_end_s=403.0)):
            s = get_scenario(name).with_(faults=FaultSchedule((f,)))
            _long_report(f"{name} + {f.surface} {f.kind.value} at 400 s", run_scenario(s))


def cas_floor() -> None:
    import math

    import numpy as np

    from aircraft.parameters import CONTROL_PERIOD_S, AutothrustParams
    from ftmpc.closed_loop import controller_config_for, make_plant, simulate
    from ftmpc.control.model_schedule import cas_from_tas_kt
    from ftmpc.controller import FaultTolerantController

    base = get_scenario("long-regulation")
    model = linearize(base.flight_point)
    for seed in (1, 2, 3, 4):
        for tag, sc in (
            ("autothrust", base.with_(seed=seed)),
            ("thrust fixed", base.with_(seed=seed, autothrust=False)),
        ):
            plant = make_plant("jsbsim", sc, model)
            ctl = FaultTolerantController(model, controller_config_for(sc))
            gust: list[float] = []
            ac = plant.aircraft  # type: ignore[attr-defined]

            def record(_k: int, _n: int, ac: Any = ac, gust: list[float] = gust) -> None:
                h = ac.get("position/h-sl-ft")
                v_air = ac.get("velocities/vt-fps")
                v_earth = math.sqrt(sum(ac.get(f"velocities/{c}-fps") ** 2 for c in "uvw"))
                gust.append(cas_from_tas_kt(v_air, h) - cas_from_tas_kt(v_earth, h))

            r = simulate(scenario=sc, plant=plant, controller=ctl, progress=record)
            s = r.series
            cas = s["cas_kt"].to_numpy()
            g = np.concatenate(([0.0], gust))[: len(cas)]
            dev = cas - cas[0]

            def mean10(x: np.ndarray) -> list[float]:
                m = np.convolve(x, np.ones(250) / 250, mode="valid")
                return [round(float(m.min()), 2), round(float(m.max()), 2)]

            # The best any throttle law could do with the throttle's authority: the aircraft's
            # own speed v follows the gust's trailing 10-s mean (opposite sign) at once, its
            # rate limited to b (1 - throttle_trim) up and b throttle_trim down [kt/s].
            b = AutothrustParams().dv_dthrottle_kt_s
            thr0 = float(s["throttle"].iloc[0])
            dt = CONTROL_PERIOD_S
            trail = np.convolve(g, np.ones(250) / 250)[: len(g)] * (
                250 / np.minimum(np.arange(1, len(g) + 1), 250)
            )
            v = np.zeros(len(g))
            for k in range(1, len(g)):
                v[k] = v[k - 1] + min(max(-trail[k - 1] - v[k - 1], -b * thr0 * dt), b * (1 - thr0) * dt)
            print(
                json.dumps(
                    {
                        "seed": seed,
                        "run": tag,
                        "authority_kt_s": [round(-b * thr0, 2), round(b * (1 - thr0), 3)],
                        "ideal_rate_limited_10s_mean_kt": mean10(g + v),
                        "cas_dev_raw_kt": [round(float(dev.min()), 1), round(float(dev.max()), 1)],
                        "gust_cas_sigma_kt": round(float(g.std()), 2),
                        "gust_cas_raw_kt": [round(float(g.min()), 1), round(float(g.max()), 1)],
                        "cas_10s_mean_dev_kt": mean10(dev),
                        "gust_10s_mean_kt": mean10(g),
                        "own_speed_10s_mean_dev_kt": mean10(dev - g),
                        "throttle_at_full_fraction": round(float((s["throttle"] >= 0.999).mean()), 3),
                        "h_dev_ft": [
                            round(float((s["h_ft"] - s["h_ft"].iloc[0]).min())),
                            round(float((s["h_ft"] - s["h_ft"].iloc[0]).max())),
                        ],
                    }
                ),
                flush=True,
            )


if __name__ == "__main__":
    jobs = {"bank": bank, "long": long, "cas-floor": cas_floor}
    if len(sys.argv) != 2 or sys.argv[1] not in jobs:
        sys.exit(f"usage: python examples/fcs_results.py {{{'|'.join(jobs)}}}")
    jobs[sys.argv[1]]()
