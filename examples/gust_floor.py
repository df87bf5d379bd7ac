"""The physical floor of elevator-only nz regulation in JSBSim's light turbulence.

Derivation (docs in ``docs/gust_floor.md``), at the paper's flight point:

1. **Right-half-plane zero.** Collective elevator -> nz at the CG has a zero at
   ``+z`` rad/s: trailing edge up first pushes the tail *down* (less lift, nz falls) before
   the pitch-up it causes raises the wing's lift. Any controller that cancels nz
   faster than ``~z`` has to pay for it with the inverse response.
2. **Open loop.** With the elevators fixed at trim, the Milspec gust (:mod:`trim.gust`)
   drives nz through the gust columns of the linearization; its stationary standard
   deviation follows from a Lyapunov equation, and is checked against JSBSim's own
   turbulence (same severity, elevators held) over several seeds.
3. **The elevator-only floor.** Full-information H2-optimal control (every aircraft,
   actuator *and gust* state known exactly; LQR on ``nz^2 + rho |u|^2``, ``rho -> 0``):
   the smallest nz standard deviation any causal controller of the four elevators can
   reach, continuous time, no delay, no rate limit. The gust lift acts on nz at once
   (``H``), while the elevator reaches nz only through the actuators and the RHP zero,
   so the floor is not zero. With the loop's real timing (ZOH at Ts = 0.04 s and one
   period of measurement delay, states predicted one step ahead exactly) the floor rises.
4. **Closed loop.** The shipped controller regulating 1 g in the same turbulence, on JSBSim.

Run: ``python examples/gust_floor.py [--seeds 6] [--out examples/gust_floor.md]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import (
    solve_continuous_are,
    solve_continuous_lyapunov,
    solve_discrete_are,
    solve_discrete_lyapunov,
)

from aircraft.parameters import CONTROL_PERIOD_S, PLANT_ACTUATORS, SURFACES
from trim import LinearModel, linearize
from trim.gust import GustModel, discrete_noise_covariance, gust_model

RHO_SWEEP = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
"""Control weights [g^2 per (deg)^2 of command] of the cheap-control sweep."""


def collective_zeros(model: LinearModel) -> np.ndarray:
    """Zeros [rad/s] of collective elevator (all four surfaces together, per deg) -> nz."""
    import control

    sys_ = model.continuous
    b = np.asarray(sys_.B).sum(axis=1, keepdims=True)
    c = np.asarray(sys_.C)[:1]
    d = np.asarray(sys_.D)[:1].sum(axis=1, keepdims=True)
    return np.asarray(control.ss(np.asarray(sys_.A), b, c, d).zeros())


def augmented(model: LinearModel, gust: GustModel) -> dict[str, np.ndarray]:
    """Aircraft (5) + four hardware actuators (3 each) + gust (3) as one linear system.

    Input: the four surface commands [deg]; noise: the gust drivers; output: nz [g].
    Also returns the rows giving each surface's rate [deg/s].
    """
    sys_ = model.continuous
    A, B = np.asarray(sys_.A), np.asarray(sys_.B)
    c_nz, d_nz = np.asarray(sys_.C)[0], np.asarray(sys_.D)[0]
    n_x, n_a, n_g = 5, 3 * len(SURFACES), gust.F.shape[0]
    n = n_x + n_a + n_g
    Az = np.zeros((n, n))
    Bz = np.zeros((n, len(SURFACES)))
    Gz = np.zeros((n, gust.G.shape[1]))
    Cz = np.zeros(n)
    rate_rows = np.zeros((len(SURFACES), n))
    Az[:n_x, :n_x] = A
    Az[:n_x, n_x + n_a :] = gust.E
    for i, s in enumerate(SURFACES):
        Aa, Ba = PLANT_ACTUATORS[s].continuous()
        sl = slice(n_x + 3 * i, n_x + 3 * i + 3)
        Az[sl, sl] = Aa
        Bz[sl, i] = Ba[:, 0]
        Az[:n_x, n_x + 3 * i] = B[:, i]  # position drives the aircraft
        Cz[n_x + 3 * i] = d_nz[i]
        rate_rows[i, n_x + 3 * i + 1] = 1.0
    Az[n_x + n_a :, n_x + n_a :] = gust.F
    Gz[n_x + n_a :] = gust.G
    Cz[:n_x] = c_nz
    Cz[n_x + n_a :] = gust.H
    return {"A": Az, "B": Bz, "G": Gz, "C": Cz, "rate_rows": rate_rows}


def open_loop_sigma_g(aug: dict[str, np.ndarray]) -> float:
    """nz standard deviation [g] with the commands held at trim."""
    S = solve_continuous_lyapunov(aug["A"], -aug["G"] @ aug["G"].T)
    return float(math.sqrt(aug["C"] @ S @ aug["C"]))


def full_information_floor(aug: dict[str, np.ndarray], rho: float) -> tuple[float, float]:
    """(nz sigma [g], inner-surface rate RMS [deg/s]) under continuous full-information LQR."""
    A, B, C = aug["A"], aug["B"], aug["C"]
    Q = np.outer(C, C) + 1e-12 * np.eye(A.shape[0])
    R = rho * np.eye(B.shape[1])
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    S = solve_continuous_lyapunov(A - B @ K, -aug["G"] @ aug["G"].T)
    rate = aug["rate_rows"][0]
    return float(math.sqrt(C @ S @ C)), float(math.sqrt(rate @ S @ rate))


def delayed_sampled_floor(
    aug: dict[str, np.ndarray], rho: float, ts: float = CONTROL_PERIOD_S, delay_steps: int = 1
) -> tuple[float, float]:
    """(nz sigma [g] at the samples, inner rate RMS [deg/s]) with ZOH at ``ts`` and the
    state known ``delay_steps`` periods late (predicted forward exactly with the known
    commands): the loop's real timing with perfect information otherwise."""
    A, B, C, Gw = aug["A"], aug["B"], aug["C"], aug["G"]
    n, m = B.shape
    Phi, Qd = discrete_noise_covariance(A, Gw, ts)
    # ZOH input matrix
    from scipy.linalg import expm

    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * ts, B * ts
    Gam = expm(M)[:n, n:]
    Q = np.outer(C, C) + 1e-12 * np.eye(n)
    R = rho * np.eye(m)
    P = solve_discrete_are(Phi, Gam, Q, R)
    K = np.linalg.solve(R + Gam.T @ P @ Gam, Gam.T @ P @ Phi)
    # state s = [x_k, x_{k-1}, ..., x_{k-d}] and the last d commands; u_k = -K xhat_k with
    # xhat_k = Phi^d x_{k-d} + sum Phi^(d-1-j) Gam u_{k-d+j}. Build it for general d.
    d = delay_steps
    ns = n * (d + 1) + m * d
    T = np.zeros((ns, ns))
    W = np.zeros((ns, n))

    def xs(j: int) -> slice:  # x_{k-j}
        return slice(j * n, (j + 1) * n)

    def us(j: int) -> slice:  # u_{k-j}, j = 1..d
        base = n * (d + 1)
        return slice(base + (j - 1) * m, base + j * m)

    # u_k as a row block over s
    U = np.zeros((m, ns))
    U[:, xs(d)] = -K @ np.linalg.matrix_power(Phi, d)
    for j in range(1, d + 1):  # u_{k-j} enters xhat with Phi^(j-1) Gam
        U[:, us(j)] = -K @ np.linalg.matrix_power(Phi, j - 1) @ Gam
    T[xs(0), xs(0)] = Phi
    T[xs(0), :] += Gam @ U
    W[xs(0), :] = np.eye(n)
    for j in range(1, d + 1):
        T[xs(j), xs(j - 1)] = np.eye(n)
    if d >= 1:
        T[us(1), :] = U
        for j in range(2, d + 1):
            T[us(j), us(j - 1)] = np.eye(m)
    S = solve_discrete_lyapunov(T, W @ Qd @ W.T)
    Sx = S[xs(0), xs(0)]
    rate = aug["rate_rows"][0]
    return float(math.sqrt(C @ Sx @ C)), float(math.sqrt(rate @ Sx @ rate))


def jsbsim_open_loop_sigma(model: LinearModel, seeds: range, duration_s: float = 120.0) -> list[float]:
    """nz standard deviation [g] on JSBSim in light turbulence, elevators held at trim."""
    from aircraft.jsbsim_plant import JSBSimPlant
    from aircraft.plant import PlantConfig

    out = []
    for seed in seeds:
        plant = JSBSimPlant(
            PlantConfig(
                flight_point=model.operating_point.flight_point,
                duration_s=duration_s,
                turbulence="light",
                turbulence_seed=seed,
            )
        )
        cmd = np.array([plant.operating_point.elevator_deg[s] for s in SURFACES])
        nz = [plant.step(cmd).truth.nz for _ in range(round(duration_s / CONTROL_PERIOD_S) - 1)]
        out.append(float(np.std(nz)))
    return out


def closed_loop_regulation_sigma(seeds: range, duration_s: float = 60.0) -> list[float]:
    """nz standard deviation [g] of the shipped controller regulating 1 g on JSBSim."""
    from ftmpc.closed_loop import run_scenario
    from ftmpc.scenarios import Reference, Scenario

    out = []
    for seed in seeds:
        sc = Scenario(
            "regulation", duration_s=duration_s, reference=Reference(()), turbulence="light", seed=seed
        )
        r = run_scenario(sc, plant="jsbsim")
        nz = r.series["nz_true"].to_numpy()
        out.append(float(np.std(nz[round(5.0 / CONTROL_PERIOD_S) :])))
    return out


def analyse(seeds: int = 6) -> dict[str, Any]:
    model = linearize()
    gust = gust_model(model, severity=3)
    aug = augmented(model, gust)
    zeros = collective_zeros(model)
    rhp = sorted(float(z.real) for z in zeros if z.real > 0 and abs(z.imag) < 1e-9)
    fi = {rho: full_information_floor(aug, rho) for rho in RHO_SWEEP}
    dl = {rho: delayed_sampled_floor(aug, rho) for rho in RHO_SWEEP}
    return {
        "operating_point": model.operating_point.as_dict(),
        "sigma_w_fps": gust.sigma_fps,
        "tau_w_s": gust.tau_w_s,
        "tau_q_s": gust.tau_q_s,
        "rhp_zeros_rad_s": rhp,
        "open_loop_sigma_g": open_loop_sigma_g(aug),
        "jsbsim_open_loop_sigma_g": jsbsim_open_loop_sigma(model, range(1, 2 * seeds, 2)),
        "full_information": fi,
        "delayed_sampled": dl,
        "closed_loop_sigma_g": closed_loop_regulation_sigma(range(1, 2 * seeds, 2)),
    }


def markdown(a: dict[str, Any]) -> str:
    jol = np.array(a["jsbsim_open_loop_sigma_g"])
    cl = np.array(a["closed_loop_sigma_g"])
    lines = [
        "# Elevator-only nz regulation in light turbulence: the physical floor",
        "",
        "Generated by `python examples/gust_floor.py` (derivation: `docs/gust_floor.md`).",
        f"Flight point {a['operating_point']['altitude_ft']:.0f} ft / "
        f"{a['operating_point']['cas_kt']:.0f} kt CAS; Milspec light (severity 3): "
        f"sigma_w = {a['sigma_w_fps']:.2f} ft/s, w_g time constant {a['tau_w_s']:.2f} s, "
        f"q_g time constant {a['tau_q_s']:.3f} s.",
        "",
        f"- Right-half-plane zero(s) of collective elevator -> nz: "
        f"{', '.join(f'+{z:.4g}' for z in a['rhp_zeros_rad_s'])} rad/s (the slow one is the speed mode's)",
        f"- Open loop (elevators at trim), linear gust model: nz sigma {a['open_loop_sigma_g']:.4f} g; "
        f"JSBSim, {jol.size} seeds x 120 s: {jol.mean():.4f} g (min {jol.min():.4f}, max {jol.max():.4f})",
        f"- Shipped controller regulating 1 g on JSBSim, {cl.size} seeds x 60 s (after 5 s): "
        f"{cl.mean():.4f} g (min {cl.min():.4f}, max {cl.max():.4f})",
        "",
        "| rho | full information, continuous: nz sigma [g] | inner rate RMS [deg/s] "
        "| ZOH 0.04 s + 1 period delay: nz sigma [g] | inner rate RMS [deg/s] |",
        "|---|---|---|---|---|",
    ]
    for rho in RHO_SWEEP:
        s1, r1 = a["full_information"][rho]
        s2, r2 = a["delayed_sampled"][rho]
        lines.append(f"| {rho:.0e} | {s1:.4f} | {r1:.1f} | {s2:.4f} | {r2:.1f} |")
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=6, help="JSBSim seeds per measurement (default 6)")
    p.add_argument("--out", type=Path, default=None, help="write the Markdown table here")
    args = p.parse_args(argv)
    text = markdown(analyse(args.seeds))
    print(text)
    if args.out is not None:
        args.out.write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
