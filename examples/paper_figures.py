"""Reproduce the paper's Fig. 4-7 on the JSBSim plant (or the linear one).

    python examples/paper_figures.py [--plant jsbsim|linear] [--out examples/figures]

Runs the fault-free, stall-load and stuck scenarios (faults on both inner elevators at
2.65 s) and writes, per fault scenario, ``<scenario>_nz.png`` (Fig. 4 / 6: nz, reference,
limits, fault-free run) and ``<scenario>_elevators.png`` (Fig. 5 / 7: inner, outer and
total deflection against the fault-free run, residuals J with thresholds, supervisor
modes shaded). Prints each run's outcome.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt

from ftmpc.closed_loop import run_scenario
from ftmpc.metrics import nz_violation_max_g, tracking_rmse_g
from ftmpc.plots import plot_elevators, plot_nz
from ftmpc.scenarios import get_scenario
from trim import linearize


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=["jsbsim", "linear"], default="jsbsim")
    ap.add_argument("--out", default="examples/figures")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = linearize(get_scenario("fault-free").flight_point)
    ff = run_scenario("fault-free", plant=args.plant, model=model)
    for name in ("stall-load", "stuck"):
        r = run_scenario(name, plant=args.plant, model=model)
        for suffix, fig in (("nz", plot_nz(r, ff)), ("elevators", plot_elevators(r, ff))):
            path = out / f"{name}_{args.plant}_{suffix}.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            print(f"wrote {path}")
        events = ", ".join(
            f"{e.t:.2f} s {e.surface} {e.kind}" for e in r.events if not e.kind.startswith("bounds")
        )
        print(
            f"{name} ({args.plant}): nz violation {nz_violation_max_g(r):.4f} g, tracking RMSE "
            f"{tracking_rmse_g(r):.4f} g (fault-free {tracking_rmse_g(ff):.4f} g); {events}"
        )


if __name__ == "__main__":
    main()
