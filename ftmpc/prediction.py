"""The MPC's augmented prediction model, paper eq. (6): aircraft + elevators + disturbances.

Design (decided for this project; see also :mod:`ftmpc.control.mpc`)
-------------------------------------------------------------
**Aircraft subset.** The linearized aircraft (paper eq. (1), from :mod:`trim`) has the
states ``[q, V, alpha, theta, h]`` (rad/s, ft/s, rad, rad, ft; deviations from trim). The
prediction keeps the subset ``x̄_AC = [q, V, alpha]`` (the paper, too, keeps "a subset of
the longitudinal states", Section 3.4, and drops theta). Reason: theta and h are kinematic
integrators (``theta' = q``, ``h' = V0 (theta - alpha)``); with them in the model every
steady state has ``q = 0`` and ``gamma' = 0``, i.e. ``nz = 1 g``, so the steady-state
manifold of the MPC for tracking (Limon et al. 2008) could not hold an ``nz`` reference
other than trim. The subset is a *truncation*: the rows and columns of theta and h are
deleted (the gravity term ``-g theta`` of ``V'`` is lost; the estimator measures what that
costs as ``eps_nl``). Any subset may be asked for with ``states=...``; the MPC checks that
the result can still hold an ``nz`` offset.

**Held states.** By default V is *held* over the horizon (``V' = 0`` in the prediction;
``held_states=()`` restores its truncated dynamics). V is still a state of ``x̄_AC``, is
measured every step and drives ``alpha'`` and ``nz`` through ``Z_V``, but it enters the
MPC like ``d``: as a known constant, not as a decision-dependent state. Reason (measured on
the fixture, ``tests/linear_fixtures.py``): in the truncated model V is a nearly
integrating mode (pole ~ -0.0075 1/s) whose steady value is tied to ``nz_s`` (about
-12 ft/s per deg of elevator), so the MPC-for-tracking cost (terminal cost ``(x - x_s)ᵀ P
(x - x_s)``) pulled the artificial reference ``nz_s`` away from ``ν`` to stay near the
current speed: 0.02-0.12 g short of the nz limit (growing with R) and a 0.03-0.05 g
tracking offset on the gravity-coupled plant for a 0.1 g step; with V held: < 0.002 g
and the constant steady-state margin. Over the 0.8-s horizon V changes by well under
1 ft/s either way, and the truncated V dynamics are wrong anyway (they lack ``-g theta``).

**Augmented state** (n = 20 with the default subset)::

    x = [ x̄_AC (3) | x_el (12): per surface li, ri, lo, ro: pos [deg], vel [deg/s],
                                 acc [deg/s^2] | d (5): d_nz [g], d_δ li..ro [deg] ]

input ``u`` = the four surface *commands* [deg] (deviations from the trim positions).
Each elevator is the third-order model of eq. (2) (:meth:`ActuatorParams.continuous`).
The aircraft is driven by the **effective** surface positions ``δ_eff,i = pos_i + d_δi``;
the outputs (eq. (6b)) are::

    y = [ nz_pred ; δ_eff (4) ],   nz_pred = C_nz x̄_AC + D_nz δ_eff + d_nz   [g, deg]

``d`` is constant (``d(t+1) = d(t)``; it is re-estimated by eq. (3) in
:mod:`ftmpc.estimation`). ``D`` of eq. (6b) is zero: the outputs depend on positions,
which are states, not on the commands.

**Discretization.** Exact zero-order hold of the continuous augmented model (so the
command is held over each period and the elevator-to-aircraft coupling inside a period is
exact): ``A = expm(Ac ts)``, ``B = ∫ expm(Ac s) ds Bc``. :meth:`PredictionModel.discretize`
gives the same model at any step (the estimator uses 0.01 s for delay compensation), and
the continuous matrices are kept in :attr:`PredictionModel.Ac` etc.

Units everywhere: q [rad/s], V [ft/s], alpha/theta [rad], h [ft], nz [g], surfaces [deg],
time [s]; all states are deviations from the trim in :class:`TrimValues`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Final

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from aircraft.parameters import CONTROL_PERIOD_S, SURFACES, ActuatorParams
from ftmpc.errors import ConfigError

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint
    from trim.gust import MeasuredGust

N_SURFACES: Final[int] = len(SURFACES)
N_EL_PER_SURFACE: Final[int] = 3
DEFAULT_STATES: Final[tuple[str, ...]] = ("q", "V", "alpha")
"""The aircraft states kept by the prediction (module docstring: why theta, h are dropped)."""
DEFAULT_HELD: Final[tuple[str, ...]] = ("V",)
"""Kept states held constant over the horizon (module docstring, "Held states")."""
INPUT_NAMES: Final[tuple[str, ...]] = tuple(f"delta_{s}" for s in SURFACES)
"""Input labels expected on the aircraft model (surface positions [deg], SURFACES order)."""
OUTPUT_NAMES: Final[tuple[str, ...]] = ("nz", *(f"delta_eff_{s}" for s in SURFACES))


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class TrimValues:
    """The operating point every deviation is taken from.

    Attributes:
        delta_deg: trim surface positions [deg], shape (4,), SURFACES order.
        nz_g: trim load factor [g].
        q: trim pitch rate [rad/s] (0 in a trimmed level flight).
        V: trim true airspeed [ft/s].
        alpha: trim angle of attack [rad].
        theta: trim pitch angle [rad].
        h: trim altitude [ft].
    """

    delta_deg: NDArray[np.float64]
    nz_g: float
    V: float
    alpha: float
    q: float = 0.0
    theta: float = 0.0
    h: float = 0.0

    def __post_init__(self) -> None:
        d = _frozen(self.delta_deg)
        if d.shape != (N_SURFACES,) or not np.all(np.isfinite(d)):
            raise ConfigError(
                f"TrimValues.delta_deg must be 4 finite positions [deg] ({SURFACES}), got {d!r}"
            )
        object.__setattr__(self, "delta_deg", d)
        for name in ("nz_g", "V", "alpha", "q", "theta", "h"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ConfigError(f"TrimValues.{name} must be finite, got {v!r}")
            object.__setattr__(self, name, float(v))

    def longitudinal(self) -> NDArray[np.float64]:
        """Trim ``[q, V, alpha, theta, h]`` (rad/s, ft/s, rad, rad, ft)."""
        return np.array([self.q, self.V, self.alpha, self.theta, self.h])

    @classmethod
    def from_operating_point(cls, op: OperatingPoint) -> TrimValues:
        """From :class:`aircraft.flight_point.OperatingPoint` (what :mod:`trim` returns)."""
        return cls(
            delta_deg=np.array([op.elevator_deg[s] for s in SURFACES]),
            nz_g=op.nz_g,
            V=op.vt_fps,
            alpha=op.alpha_rad,
            q=0.0,
            theta=op.theta_rad,
            h=op.h_ft,
        )


def as_trim_values(trim: TrimValues | OperatingPoint) -> TrimValues:
    """Accept either :class:`TrimValues` or an :class:`aircraft.flight_point.OperatingPoint`."""
    if isinstance(trim, TrimValues):
        return trim
    return TrimValues.from_operating_point(trim)


@dataclass(frozen=True)
class StateLayout:
    """Index sets of the augmented state ``x`` (see the module docstring).

    Attributes:
        n_aircraft: number of kept aircraft states.
        held: positions (within ``x̄_AC``) of the aircraft states held constant over the
            horizon (module docstring, "Held states").
        aircraft: slice of ``x̄_AC``.
        elevator: slice of ``x_el`` (12).
        physical: slice of ``[x̄_AC, x_el]`` (the non-disturbance part).
        disturbance: slice of ``d`` (5).
        d_nz: index of ``d_nz``.
        d_delta: slice of ``d_δ`` (4).
        position, rate, acceleration: indices (4,) of each surface's pos/vel/acc in ``x``.
        dynamic: indices of the states that evolve with the inputs (aircraft states not
            held, then ``x_el``): the MPC's decision states.
        parametric: indices of the states constant over the horizon (held aircraft
            states, then ``d``): they enter the MPC as known affine offsets.
    """

    n_aircraft: int
    held: tuple[int, ...] = ()
    aircraft: slice = field(init=False)
    elevator: slice = field(init=False)
    physical: slice = field(init=False)
    disturbance: slice = field(init=False)
    d_nz: int = field(init=False)
    d_delta: slice = field(init=False)
    position: NDArray[np.intp] = field(init=False)
    rate: NDArray[np.intp] = field(init=False)
    acceleration: NDArray[np.intp] = field(init=False)
    dynamic: NDArray[np.intp] = field(init=False)
    parametric: NDArray[np.intp] = field(init=False)

    def __post_init__(self) -> None:
        na = self.n_aircraft
        ne = N_SURFACES * N_EL_PER_SURFACE
        s = object.__setattr__
        s(self, "aircraft", slice(0, na))
        s(self, "elevator", slice(na, na + ne))
        s(self, "physical", slice(0, na + ne))
        s(self, "disturbance", slice(na + ne, na + ne + 1 + N_SURFACES))
        s(self, "d_nz", na + ne)
        s(self, "d_delta", slice(na + ne + 1, na + ne + 1 + N_SURFACES))
        for name, off in (("position", 0), ("rate", 1), ("acceleration", 2)):
            idx = np.array([na + N_EL_PER_SURFACE * i + off for i in range(N_SURFACES)])
            idx.setflags(write=False)
            s(self, name, idx)
        held = sorted(set(self.held))
        s(self, "held", tuple(held))
        dyn = np.array([i for i in range(na) if i not in held] + list(range(na, na + ne)), dtype=np.intp)
        par = np.array(held + list(range(na + ne, na + ne + 1 + N_SURFACES)), dtype=np.intp)
        for name, idx in (("dynamic", dyn), ("parametric", par)):
            idx.setflags(write=False)
            s(self, name, idx)

    @property
    def n(self) -> int:
        """Augmented state dimension."""
        return self.n_aircraft + N_SURFACES * N_EL_PER_SURFACE + 1 + N_SURFACES

    @property
    def n_physical(self) -> int:
        """Dimension of ``[x̄_AC, x_el]``."""
        return self.n_aircraft + N_SURFACES * N_EL_PER_SURFACE

    @property
    def n_dynamic(self) -> int:
        """Number of :attr:`dynamic` states."""
        return len(self.dynamic)

    def local(self, indices: ArrayLike, within: NDArray[np.intp]) -> NDArray[np.intp]:
        """Positions of the ``x`` indices ``indices`` inside the index set ``within``."""
        where = {int(j): k for k, j in enumerate(within)}
        return np.array([where[int(i)] for i in np.atleast_1d(indices)], dtype=np.intp)


@dataclass(frozen=True)
class DiscreteModel:
    """``x(t+1) = A x(t) + B u(t)``, ``y = C x + D u`` at step ``dt`` [s]."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    dt: float


def zoh(
    Ac: NDArray[np.float64], Bc: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold discretization ``(expm(Ac dt), ∫_0^dt expm(Ac s) ds Bc)``."""
    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Ac * dt
    M[:n, n:] = Bc * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class PredictionModel:
    """The augmented prediction model of eq. (6), continuous and discretized at ``ts``.

    Build it with :func:`build_prediction_model`. All arrays are read-only.

    Attributes:
        aircraft_states: names of the kept aircraft states (``x̄_AC``).
        held_states: those held constant over the horizon (module docstring).
        state_names: names of all ``n`` augmented states.
        output_names: ``("nz", "delta_eff_li", ...)``.
        layout: index sets (:class:`StateLayout`).
        ts: sampling time of ``A, B`` [s].
        Ac, Bc, Cc, Dc: continuous eq. (6) (``Dc = 0``).
        A, B, C, D: exact ZOH at ``ts`` (``C = Cc``, ``D = 0``).
        C_nz: nz row over ``x̄_AC`` [g per state unit]; D_nz: nz per deg of effective
            position (4,) [g/deg].
        actuators: the nominal actuator models used (eq. (2)).
        full_states: all states of the aircraft model given (e.g. q, V, alpha, theta, h).
        A_full, B_full: its continuous ``A`` (n_f x n_f) and ``B`` (n_f x 4, per deg).
        C_nz_full, D_nz_full: its nz row (n_f,) and nz feedthrough (4,).
        kept: indices of ``aircraft_states`` in ``full_states``.
    """

    aircraft_states: tuple[str, ...]
    held_states: tuple[str, ...]
    state_names: tuple[str, ...]
    layout: StateLayout
    ts: float
    Ac: NDArray[np.float64]
    Bc: NDArray[np.float64]
    Cc: NDArray[np.float64]
    Dc: NDArray[np.float64]
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    C_nz: NDArray[np.float64]
    D_nz: NDArray[np.float64]
    actuators: Mapping[str, ActuatorParams]
    full_states: tuple[str, ...]
    A_full: NDArray[np.float64]
    B_full: NDArray[np.float64]
    C_nz_full: NDArray[np.float64]
    D_nz_full: NDArray[np.float64]
    kept: tuple[int, ...]
    output_names: tuple[str, ...] = OUTPUT_NAMES

    @property
    def n(self) -> int:
        """Augmented state dimension (20 with the default subset)."""
        return self.layout.n

    @property
    def m(self) -> int:
        """Number of inputs (4 surface commands)."""
        return N_SURFACES

    def discretize(self, dt: float) -> DiscreteModel:
        """The augmented model by exact ZOH at step ``dt`` [s] (e.g. 0.01 s frames)."""
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"discretize: dt must be finite and > 0 s, got {dt!r}")
        A, B = zoh(self.Ac, self.Bc, dt)
        return DiscreteModel(_frozen(A), _frozen(B), self.C, self.D, float(dt))

    def to_statespace(self, dt: float | None = None) -> control.StateSpace:
        """The model as a named ``control.StateSpace`` (discrete at ``dt``, default ``ts``)."""
        d = self.discretize(self.ts if dt is None else dt)
        return control.ss(
            d.A,
            d.B,
            d.C,
            d.D,
            d.dt,
            states=list(self.state_names),
            inputs=[f"cmd_{s}" for s in SURFACES],
            outputs=list(self.output_names),
        )

    def steady_state_equations(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``([A_xx - I, B_x], A_xw)`` at ``ts``: steady states satisfy
        ``[A_xx - I, B_x] [x; u] = -A_xw w`` (``x`` = :attr:`StateLayout.dynamic` states,
        ``w`` = :attr:`StateLayout.parametric` states: held aircraft states and ``d``)."""
        lay = self.layout
        dy, pa = lay.dynamic, lay.parametric
        A_xx = self.A[np.ix_(dy, dy)]
        lhs = np.hstack([A_xx - np.eye(len(dy)), self.B[dy]])
        return lhs, np.array(self.A[np.ix_(dy, pa)])


def _labels(sys: control.StateSpace, kind: str) -> list[str]:
    return list(getattr(sys, f"{kind}_labels"))


def build_prediction_model(
    aircraft: control.StateSpace,
    actuators: Mapping[str, ActuatorParams],
    ts: float = CONTROL_PERIOD_S,
    states: Sequence[str] = DEFAULT_STATES,
    held_states: Sequence[str] = DEFAULT_HELD,
) -> PredictionModel:
    """Build eq. (6) from the continuous aircraft model and the nominal actuators.

    Args:
        aircraft: continuous ``control.StateSpace`` with named states (at least
            ``states``), inputs ``delta_li, delta_ri, delta_lo, delta_ro`` (surface
            positions, deviations [deg]) and an output named ``nz`` [g]. Units as in the
            module docstring.
        actuators: surface -> :class:`ActuatorParams` (the controller's nominal eq. (2),
            e.g. :data:`aircraft.parameters.MODEL_ACTUATORS`).
        ts: sampling time [s] (paper: 0.04 s).
        states: aircraft states kept in ``x̄_AC`` (default ``q, V, alpha``).
        held_states: kept states held constant over the horizon (default ``V``; ``()``
            keeps every kept state dynamic). Module docstring, "Held states".

    Raises:
        ConfigError: naming the missing label, surface or bad value.
    """
    if not control.isctime(aircraft, strict=True):
        raise ConfigError("build_prediction_model: the aircraft model must be continuous (dt=0)")
    if not (math.isfinite(ts) and ts > 0):
        raise ConfigError(f"build_prediction_model: ts must be finite and > 0 s, got {ts!r}")
    missing = sorted(set(SURFACES) - set(actuators))
    if missing:
        raise ConfigError(f"build_prediction_model: actuators missing surface(s) {missing}")
    xs, us, ys = _labels(aircraft, "state"), _labels(aircraft, "input"), _labels(aircraft, "output")
    for name in INPUT_NAMES:
        if name not in us:
            raise ConfigError(f"build_prediction_model: aircraft input {name!r} not found; inputs are {us}")
    if "nz" not in ys:
        raise ConfigError(f"build_prediction_model: aircraft output 'nz' not found; outputs {ys}")
    states = tuple(states)
    if len(states) == 0 or len(set(states)) != len(states):
        raise ConfigError(f"build_prediction_model: states must be distinct names, got {states}")
    for s in states:
        if s not in xs:
            raise ConfigError(f"build_prediction_model: state {s!r} not in the aircraft's {xs}")

    A_full = np.asarray(aircraft.A, dtype=float)
    B_full = np.asarray(aircraft.B, dtype=float)[:, [us.index(n) for n in INPUT_NAMES]]
    iy = ys.index("nz")
    C_nz_full = np.asarray(aircraft.C, dtype=float)[iy]
    D_nz_full = np.asarray(aircraft.D, dtype=float)[iy, [us.index(n) for n in INPUT_NAMES]]
    if not (np.all(np.isfinite(A_full)) and np.all(np.isfinite(B_full))):
        raise ConfigError("build_prediction_model: the aircraft model has non-finite entries")
    kept = tuple(xs.index(s) for s in states)
    held_states = tuple(held_states)
    for s in held_states:
        if s not in states:
            raise ConfigError(f"build_prediction_model: held state {s!r} is not among the kept {states}")
    held = tuple(states.index(s) for s in held_states)
    if len(held) == len(states):
        raise ConfigError("build_prediction_model: at least one kept state must be dynamic")

    lay = StateLayout(len(states), held)
    n = lay.n
    A_r = A_full[np.ix_(kept, kept)]
    B_r = B_full[list(kept)]
    Ac = np.zeros((n, n))
    Bc = np.zeros((n, N_SURFACES))
    ac = lay.aircraft
    Ac[ac, ac] = A_r
    for i, s in enumerate(SURFACES):
        Ael, Bel = actuators[s].continuous()
        blk = slice(lay.n_aircraft + 3 * i, lay.n_aircraft + 3 * i + 3)
        Ac[blk, blk] = Ael
        Bc[blk, i] = Bel[:, 0]
        Ac[ac, lay.position[i]] = B_r[:, i]  # aircraft driven by pos_i ...
        Ac[ac, lay.d_delta.start + i] = B_r[:, i]  # ... + d_δi (effective position)
    for j in held:  # held: x' = 0 over the horizon (it still drives the others)
        Ac[j, :] = 0.0
    C_nz = C_nz_full[list(kept)]
    Cc = np.zeros((1 + N_SURFACES, n))
    Cc[0, ac] = C_nz
    Cc[0, lay.d_nz] = 1.0
    for i in range(N_SURFACES):
        Cc[0, lay.position[i]] = D_nz_full[i]
        Cc[0, lay.d_delta.start + i] = D_nz_full[i]
        Cc[1 + i, lay.position[i]] = 1.0
        Cc[1 + i, lay.d_delta.start + i] = 1.0
    Dc = np.zeros((1 + N_SURFACES, N_SURFACES))
    A, B = zoh(Ac, Bc, ts)

    names = (
        *states,
        *(f"{s}_{k}" for s in SURFACES for k in ("pos", "vel", "acc")),
        "d_nz",
        *(f"d_delta_{s}" for s in SURFACES),
    )
    return PredictionModel(
        aircraft_states=states,
        held_states=tuple(states[j] for j in held),
        state_names=names,
        layout=lay,
        ts=float(ts),
        Ac=_frozen(Ac),
        Bc=_frozen(Bc),
        Cc=_frozen(Cc),
        Dc=_frozen(Dc),
        A=_frozen(A),
        B=_frozen(B),
        C=_frozen(Cc),
        D=_frozen(Dc),
        C_nz=_frozen(C_nz),
        D_nz=_frozen(D_nz_full),
        actuators={s: actuators[s] for s in SURFACES},
        full_states=tuple(xs),
        A_full=_frozen(A_full),
        B_full=_frozen(B_full),
        C_nz_full=_frozen(C_nz_full),
        D_nz_full=_frozen(D_nz_full),
        kept=kept,
    )


@dataclass(frozen=True, eq=False)
class GustPrediction:
    """What the estimated vertical gust adds to the MPC's nz prediction (issue 9, item 2).

    By superposition (the prediction (6) is linear), the gust's share of the predicted nz
    at stage ``k`` is ``Δnz_k = nz_gain[k-1] @ ĝ_t`` whatever the commands: the free
    response of the prediction model's aircraft part (kept states, held states held) to
    the gust input ``E_m g`` (:class:`trim.gust.MeasuredGust`, restricted to the kept
    states) with ``g_{t+j} = Φ_gg^j ĝ_t``, plus the direct ``H_m g``. Its uncertainty per
    stage, ``nz_var[k-1]`` [g²], is the variance of the same response to the gust's
    estimation error (``P`` of :class:`ftmpc.estimation.GustFilter`) and to the gust
    innovations over the ``k`` steps (open loop: what the elevators do about it is not
    counted), i.e. what a chance constraint could use per horizon step.

    Attributes:
        nz_gain (N, 2): [g per (ft/s), g per (rad/s)].
        nz_var (N,): [g²].
    """

    nz_gain: NDArray[np.float64]
    nz_var: NDArray[np.float64]

    def nz(self, gust: ArrayLike) -> NDArray[np.float64]:
        """``Δnz_1..N`` [g] for the estimate ``gust = [w_g, q_g]``."""
        return np.asarray(self.nz_gain @ np.asarray(gust, dtype=float))


def gust_nz_prediction(
    model: PredictionModel, gust: MeasuredGust, horizon: int, P: ArrayLike | None = None
) -> GustPrediction:
    """:class:`GustPrediction` of ``gust`` (a :class:`trim.gust.MeasuredGust` over the full
    states) through ``model`` over ``horizon`` steps of ``model.ts``; ``P`` (2, 2) the
    gust estimate's covariance (default 0)."""
    from trim.gust import MeasuredGust, discrete_noise_covariance

    if not isinstance(gust, MeasuredGust):
        raise ConfigError(f"gust_nz_prediction: expected a trim.gust.MeasuredGust, got {type(gust).__name__}")
    kept = list(model.kept)
    na = len(kept)
    lay = model.layout
    A = np.array(model.Ac[lay.aircraft, lay.aircraft])  # held states: zero rows already
    E = np.asarray(gust.E)[kept].copy()
    for j, name in enumerate(model.aircraft_states):
        if name in model.held_states:
            E[j] = 0.0
    Az = np.zeros((na + 2, na + 2))
    Az[:na, :na] = A
    Az[:na, na:] = E
    Az[na:, na:] = gust.F
    Bn = np.zeros((na + 2, 1))
    Bn[:na] = (np.asarray(gust.M) @ np.asarray(gust.G))[kept]  # alpha_air jumps with w_g
    Bn[na:] = gust.G
    Phi, Q = discrete_noise_covariance(Az, Bn, model.ts)
    c = np.concatenate([np.asarray(model.C_nz), np.asarray(gust.H)])
    Pz = np.zeros((na + 2, na + 2))
    if P is not None:
        Pz[na:, na:] = np.asarray(P, dtype=float)
    T = np.eye(na + 2)
    gain = np.zeros((horizon, 2))
    var = np.zeros(horizon)
    for k in range(horizon):
        T = Phi @ T
        Pz = Phi @ Pz @ Phi.T + Q
        gain[k] = c @ T[:, na:]
        var[k] = float(c @ Pz @ c)
    return GustPrediction(_frozen(gain), _frozen(var))


__all__ = [
    "DEFAULT_STATES",
    "DiscreteModel",
    "GustPrediction",
    "PredictionModel",
    "StateLayout",
    "TrimValues",
    "as_trim_values",
    "build_prediction_model",
    "gust_nz_prediction",
    "zoh",
]
