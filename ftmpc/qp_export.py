"""The QP sequence of a run, written to a file and read back (``ftmpc run --export-qp``,
``ftmpc bench --qp``).

File format ``ftmpc-qp-sequence-1``: one ``.npz`` (no pickles), arrays by name. ``K`` steps,
``n`` QP variables, ``m`` rows, ``n_x`` augmented states (eq. (6)). Every step's QP is
``min ½ zᵀPz + q_kᵀz  s.t.  l_k <= A z <= u_k`` in the scaled variables of
:mod:`ftmpc.control.mpc.qp` (``P``, ``A`` constant over the run).

==========================  ===========  ===================================================
name                        shape        meaning
==========================  ===========  ===================================================
``P_data/indices/indptr``   CSC          upper triangle of ``P``; ``P_shape`` (2,)
``A_data/indices/indptr``   CSC          ``A``; ``A_shape`` (2,)
``q``, ``l``, ``u``         (K, n/m/m)   the step's vectors (±inf: no bound)
``variable_scale``          (n,)         physical value = ``variable_scale * z``
``x_init``                  (K, n_x)     the MPC's input: estimate, deviations from trim
``nu_g``                    (K,)         reference ν, absolute [g]
``eps_nl``                  (K,)         mismatch bound ε_nl of (7e)
``forecast_nz_g``           (K,)         forecast share of ``d_nz`` (gust feed-forward, the
                                         MPC's ``forecast_nz_g`` [g]; absent: zeros)
``reference_bounds_deg``    (K, 4, 2)    ``g_θ`` (lower, upper) per surface li, ri, lo, ro
``command_bounds_deg``      (K, 4, 2)    command bounds per surface
``u0_deg``                  (K, 4)       the command the run applied
``fallback``                (K,)         the step used the fallback
``meta``                    JSON string  format, variable ``layout`` and ``row_layout``
                                         (name -> [start, stop]), ``parameter_layout``,
                                         ``mpc_config`` (MPCConfig fields), ``solver``,
                                         ``scenario``, ``plant``, ``flight_point``
                                         (altitude_ft, cas_kt), ``trim_delta_deg``,
                                         ``trim_nz_g``
==========================  ===========  ===================================================

The inputs let the MPC be rebuilt (linearized at the flight point with the recorded
config) and every step replayed through any backend; the vectors let any QP solver re-solve
the steps without ftmpc.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from ftmpc.errors import FtmpcError

FORMAT = "ftmpc-qp-sequence-1"


class RecordingMPC:
    """Forwards to a :class:`~ftmpc.control.mpc.TrackingMPC`; keeps each solve's inputs,
    bounds and (``vectors=True``) QP vectors. Recording copies; it changes no result."""

    def __init__(self, inner: Any, *, vectors: bool = False) -> None:
        self._inner = inner
        self._vectors = vectors
        self.inputs: list[tuple[np.ndarray, float, float, np.ndarray, np.ndarray, float]] = []
        self.qps: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.steps: list[Any] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def solve(self, x_init: Any, nu: float, eps_nl: float = 0.0, forecast_nz_g: float = 0.0) -> Any:
        b = self._inner.bounds
        self.inputs.append(
            (
                np.array(x_init, dtype=float),
                float(nu),
                float(eps_nl),
                b.reference,
                b.command,
                float(forecast_nz_g),
            )
        )
        st = self._inner.solve(x_init, nu, eps_nl, forecast_nz_g)
        if self._vectors:
            self.qps.append(self._inner.qp_vectors())
            self.steps.append((np.array(st.u0_deg, dtype=float), bool(st.fallback_used)))
        return st


def run_and_export(
    scenario: Any,
    path: str | Path,
    *,
    plant: str = "jsbsim",
    baseline: str | None = None,
    config: Any = None,
    model: Any = None,
) -> Any:
    """Run ``scenario`` as :func:`ftmpc.closed_loop.run_scenario` does and write its QP
    sequence to ``path`` (module docstring). Returns the run's result (identical to a run
    without the export)."""
    from ftmpc.closed_loop import controller_config_for, make_plant, simulate
    from ftmpc.control.mpc.config import MPCConfig
    from ftmpc.controller import FaultTolerantController
    from ftmpc.scenarios import get_scenario
    from trim import linearize

    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    model = model or linearize(scenario.flight_point)
    cfg = controller_config_for(scenario, config, baseline)
    ctrl = FaultTolerantController(model, cfg)
    rec = RecordingMPC(ctrl.mpc, vectors=True)
    ctrl.mpc = rec  # type: ignore[assignment]
    meta = {
        "baseline": cfg.baseline,
        "thresholds_deg": list(cfg.fault_detection.thresholds_deg),
        "gamma_deg": cfg.supervisor.gamma_deg,
        "tightening": cfg.mpc.tightening,
    }
    result = simulate(scenario=scenario, plant=make_plant(plant, scenario, model), controller=ctrl, meta=meta)
    mpc = rec._inner
    mcfg = {f.name: getattr(cfg.mpc, f.name) for f in dataclasses.fields(MPCConfig)}
    mcfg["osqp"] = dataclasses.asdict(cfg.mpc.osqp)
    mcfg["daqp"] = dataclasses.asdict(cfg.mpc.daqp)
    mcfg["aircraft_weights"] = dict(cfg.mpc.aircraft_weights)
    mcfg["aircraft_scales"] = dict(cfg.mpc.aircraft_scales)
    fp = scenario.flight_point
    info = {
        "format": FORMAT,
        "layout": {k: [s.start, s.stop] for k, s in mpc.layout.items()},
        "row_layout": {k: [s.start, s.stop] for k, s in mpc.row_layout.items()},
        "parameter_layout": {k: [s.start, s.stop] for k, s in mpc.qp.parameters.names().items()},
        "mpc_config": mcfg,
        "solver": cfg.mpc.solver,
        "scenario": scenario.name,
        "plant": plant,
        "flight_point": {"altitude_ft": fp.altitude_ft, "cas_kt": fp.cas_kt},
        "trim_delta_deg": mpc.trim.delta_deg.tolist(),
        "trim_nz_g": mpc.trim.nz_g,
    }
    P, A = mpc.qp.P, mpc.qp.A
    x, nu, eps, ref, cmd, fc = (list(c) for c in zip(*rec.inputs, strict=True))
    q, lo, hi = (np.array(c) for c in zip(*rec.qps, strict=True))
    path = Path(path)
    with path.open("wb") as fh:
        np.savez(
            fh,
            P_data=P.data,
            P_indices=P.indices,
            P_indptr=P.indptr,
            P_shape=np.array(P.shape),
            A_data=A.data,
            A_indices=A.indices,
            A_indptr=A.indptr,
            A_shape=np.array(A.shape),
            q=q,
            l=lo,
            u=hi,
            variable_scale=mpc.qp.variable_scale,
            x_init=np.array(x),
            nu_g=np.array(nu),
            eps_nl=np.array(eps),
            forecast_nz_g=np.array(fc),
            reference_bounds_deg=np.array(ref),
            command_bounds_deg=np.array(cmd),
            u0_deg=np.array([s[0] for s in rec.steps]),
            fallback=np.array([s[1] for s in rec.steps]),
            meta=json.dumps(info, default=float),
        )
    return result


@dataclass(frozen=True, eq=False)
class QPSequence:
    """A file of :data:`FORMAT` read back (module docstring for the fields)."""

    P: sp.csc_matrix
    A: sp.csc_matrix
    q: np.ndarray
    l: np.ndarray  # noqa: E741 - OSQP's name for the lower bound
    u: np.ndarray
    variable_scale: np.ndarray
    x_init: np.ndarray
    nu_g: np.ndarray
    eps_nl: np.ndarray
    forecast_nz_g: np.ndarray
    reference_bounds_deg: np.ndarray
    command_bounds_deg: np.ndarray
    u0_deg: np.ndarray
    fallback: np.ndarray
    meta: dict[str, Any]

    @property
    def config(self) -> dict[str, Any]:
        """The recorded :class:`MPCConfig` fields."""
        return dict(self.meta["mpc_config"])

    def inputs(self) -> Iterator[tuple[np.ndarray, float, float, np.ndarray, np.ndarray, float]]:
        """Per step ``(x_init, nu, eps_nl, reference bounds, command bounds, forecast_nz_g)``."""
        for k in range(len(self.nu_g)):
            yield (
                self.x_init[k],
                float(self.nu_g[k]),
                float(self.eps_nl[k]),
                self.reference_bounds_deg[k],
                self.command_bounds_deg[k],
                float(self.forecast_nz_g[k]),
            )

    def linear_model(self) -> Any:
        """The linearization at the recorded flight point (what the run's MPC used)."""
        from aircraft.flight_point import FlightPoint
        from trim import linearize

        fp = self.meta["flight_point"]
        return linearize(FlightPoint(fp["altitude_ft"], fp["cas_kt"]))


def load_qp_sequence(path: str | Path) -> QPSequence:
    """Read a file written by :func:`run_and_export`.

    Raises:
        FtmpcError: not such a file (naming it).
    """
    path = Path(path)
    try:
        f = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise FtmpcError(f"{path}: cannot read a QP sequence ({exc})") from exc
    with f:
        try:
            meta = json.loads(str(f["meta"]))
        except KeyError:
            raise FtmpcError(f"{path}: not an ftmpc QP sequence file (no meta)") from None
        if meta.get("format") != FORMAT:
            raise FtmpcError(f"{path}: not an {FORMAT} file (format {meta.get('format')!r})")
        P = sp.csc_matrix((f["P_data"], f["P_indices"], f["P_indptr"]), shape=tuple(f["P_shape"]))
        A = sp.csc_matrix((f["A_data"], f["A_indices"], f["A_indptr"]), shape=tuple(f["A_shape"]))
        arrays = {
            k: f[k].copy()
            for k in (
                "q",
                "l",
                "u",
                "variable_scale",
                "x_init",
                "nu_g",
                "eps_nl",
                "reference_bounds_deg",
                "command_bounds_deg",
                "u0_deg",
                "fallback",
            )
        }
        # files written before the gust feed-forward reached the MPC: no forecast
        fc = f["forecast_nz_g"].copy() if "forecast_nz_g" in f.files else np.zeros(len(arrays["nu_g"]))
    return QPSequence(P=P, A=A, meta=meta, forecast_nz_g=fc, **arrays)
