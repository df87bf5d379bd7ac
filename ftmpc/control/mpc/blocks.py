"""One builder per equation block of the MPC for tracking, paper eqs. (7a)-(7h) and (8).

The QP (:mod:`.qp`) is ``min ½ zᵀPz + qᵀz  s.t.  l <= A z <= u`` over the scaled variables
``z = [x_0..x_N, u_0..u_{N-1}, θ, s_nz (N), s_rate, s_nz_steady, t_offset]``
(:class:`VariableLayout`). Its vectors are affine in the parameter vector ``p``
(:class:`ParameterLayout`): ``q = q_0 + G_q [w; ν]``, ``l = l_0 + G_l p``, ``u = u_0 + G_u p``.

Cost (7a) with (8), as ``Σ rᵀWr`` with residuals ``r = E z - F w - g ν``
(:class:`CostTerm`), each term a builder:

=========================  ====================================================  =========
builder                    residual, weight                                      equation
=========================  ====================================================  =========
:func:`state_tracking`     ``x_k - x_s`` (``Q``, ``k < N``; ``P`` at ``k = N``)  (8), 7a
:func:`input_tracking`     ``u_k - u_s`` (``R``)                                 (8)
:func:`offset_cost`        ``(nz_s - ν)/σ`` (``ρ1``)                             (8)
:func:`allocation_cost`    ``Π δ_eff,s`` (``w_a``), module docstring of mpc      added
:func:`input_rate_cost`    ``u_k - u_{k-1}``, ``u_{-1} = u_prev`` (``S``)        added
:func:`slack_penalties`    linear and quadratic slack penalties, ``ρ1e t``       (7f), add.
=========================  ====================================================  =========

Constraints, one :class:`RowBlock` per builder (``row_layout`` names in quotes):

=================================  ==============================================  =====
builder                            rows                                            eq.
=================================  ==============================================  =====
:func:`initial_state`              "initial": ``x_0 = x_init``                     (7h)
:func:`dynamics`                   "dynamics": ``x_{k+1} = A x_k + B u_k + A_w w``  (7b)
:func:`effective_positions`        "position": travel on ``pos_k + d_δ``, hard      (7d)
:func:`commands`                   "command": travel (or command bounds) on u_k     (7d)
:func:`rates`                      "rate_upper/lower": soft, one shared slack       (7d)
:func:`command_rates`              "command_rate": ``|u_k - u_{k-1}| <= r Ts``, hard  (7d)+
:func:`load_factor`                "nz_upper/lower": soft, slack per stage          (7d)
:func:`slacks_nonnegative`         "slack": ``s >= 0``, ``t >= 0``                  (7f)
:func:`reference_positions`        "reference_position": ``g_θ`` on δ_eff,s         (7e)
:func:`reference_commands`         "reference_command": travel (or ``g_θ``) on u_s  (7e)
:func:`reference_load_factor`      "reference_nz_upper/lower": tightened, soft      (7e)
:func:`offset_epigraph`            "offset_upper/lower": ``t >= |nz_s - ν|/σ``      (8)+
=================================  ==============================================  =====

(7c) and (7g), the steady-state maps ``[x_s; u_s] = M_θ θ + L_d w``,
``ŷ_s = N_θ θ + N_d w``, are substituted into these blocks
(:class:`~ftmpc.control.mpc.problem.TrackingProblem`). Every builder is pure: problem data
and layouts in, matrices out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ftmpc.control.mpc.problem import TrackingProblem

Array = NDArray[np.float64]


def slack_unit(w: float) -> float:
    """Unit of a slack-type variable with linear penalty ``w``: ``1/sqrt(max(w, 1))`` of the
    constrained quantity's scale. OSQP's relative tolerances scale with ``||q||_inf`` (dual)
    and ``||z||_inf`` (primal); a 1000 in ``q`` made "solved" first moves wrong by degrees,
    units of ``1/w`` inflated ``||z||`` instead. The square root balances."""
    return 1.0 / math.sqrt(max(w, 1.0))


@dataclass(frozen=True)
class VariableLayout:
    """Offsets of the variable blocks in ``z`` (module docstring)."""

    N: int
    nx: int
    nu: int
    n_theta: int
    ox: int = field(init=False)
    ou: int = field(init=False)
    oth: int = field(init=False)
    osn: int = field(init=False)
    osr: int = field(init=False)
    oss: int = field(init=False)
    oto: int = field(init=False)
    n: int = field(init=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        N, nx, nu = self.N, self.nx, self.nu
        s(self, "ox", 0)
        s(self, "ou", (N + 1) * nx)
        s(self, "oth", self.ou + N * nu)
        s(self, "osn", self.oth + self.n_theta)
        s(self, "osr", self.osn + N)
        s(self, "oss", self.osr + 1)
        s(self, "oto", self.oss + 1)
        s(self, "n", self.oto + 1)

    def x(self, k: int) -> slice:
        """``x_k`` in ``z``."""
        return slice(self.ox + k * self.nx, self.ox + (k + 1) * self.nx)

    def u(self, k: int) -> slice:
        """``u_k`` in ``z``."""
        return slice(self.ou + k * self.nu, self.ou + (k + 1) * self.nu)

    @property
    def theta(self) -> slice:
        """θ in ``z``."""
        return slice(self.oth, self.osn)

    def slices(self) -> dict[str, slice]:
        """Block name -> slice of ``z`` (``ExportedQP.layout``)."""
        return {
            "x": slice(self.ox, self.ou),
            "u": slice(self.ou, self.oth),
            "theta": slice(self.oth, self.osn),
            "s_nz": slice(self.osn, self.osr),
            "s_rate": slice(self.osr, self.osr + 1),
            "s_nz_steady": slice(self.oss, self.oss + 1),
            "t_offset": slice(self.oto, self.oto + 1),
        }


@dataclass(frozen=True)
class ParameterLayout:
    """The named parameter vector ``p`` the QP vectors are affine in (deviations, scaled
    as stated): ``x_init`` (dynamic states, physical units), ``w`` (parametric states,
    physical), ``g_lo``, ``g_hi`` (``g_θ`` of (7e) per surface [deg]), ``nz_s_lo``,
    ``nz_s_hi`` (tightened steady nz interval of (7e) [g]), ``nu`` (ν [g], saturated) and,
    with command memory (``n_memory = n_surfaces``), ``u_prev`` (the previously applied
    command ``u_{-1}`` [deg], deviation from trim)."""

    nx: int
    nd: int
    n_surfaces: int = 4
    n_memory: int = 0
    n_backoff: int = 0

    @property
    def x_init(self) -> slice:
        return slice(0, self.nx)

    @property
    def w(self) -> slice:
        return slice(self.nx, self.nx + self.nd)

    @property
    def g_lo(self) -> slice:
        o = self.nx + self.nd
        return slice(o, o + self.n_surfaces)

    @property
    def g_hi(self) -> slice:
        o = self.nx + self.nd + self.n_surfaces
        return slice(o, o + self.n_surfaces)

    @property
    def g(self) -> slice:
        """``[g_lo; g_hi]``."""
        return slice(self.g_lo.start, self.g_hi.stop)

    @property
    def nz_s_lo(self) -> int:
        return self.nx + self.nd + 2 * self.n_surfaces

    @property
    def nz_s_hi(self) -> int:
        return self.nz_s_lo + 1

    @property
    def nu(self) -> int:
        return self.nz_s_lo + 2

    @property
    def u_prev(self) -> slice:
        """``u_{-1}`` (empty without command memory)."""
        o = self.nz_s_lo + 3
        return slice(o, o + self.n_memory)

    @property
    def nz_backoff(self) -> slice:
        """``b_1..b_N`` (empty without the chance constraint)."""
        o = self.nz_s_lo + 3 + self.n_memory
        return slice(o, o + self.n_backoff)

    @property
    def n(self) -> int:
        return self.nz_s_lo + 3 + self.n_memory + self.n_backoff

    def names(self) -> dict[str, slice]:
        """Name -> slice of ``p`` (documented in exported QP files)."""
        extra = {"u_prev": self.u_prev} if self.n_memory else {}
        if self.n_backoff:
            extra["nz_backoff"] = self.nz_backoff
        return {
            **extra,
            "x_init": self.x_init,
            "w": self.w,
            "g_lo": self.g_lo,
            "g_hi": self.g_hi,
            "nz_s_lo": slice(self.nz_s_lo, self.nz_s_lo + 1),
            "nz_s_hi": slice(self.nz_s_hi, self.nz_s_hi + 1),
            "nu": slice(self.nu, self.nu + 1),
        }


# --- cost (7a), (8) ------------------------------------------------------------------------
@dataclass(frozen=True)
class CostTerm:
    """Residual rows ``r = E z - F w - g ν - H u_prev`` with weight ``W`` (cost ``rᵀ W r``;
    ``H`` empty: no ``u_prev`` term)."""

    E: list[sp.spmatrix]
    F: list[Array]
    g: list[Array]
    W: list[Array]
    H: list[Array] = field(default_factory=list)


def state_tracking(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``||x_k - x_s||²_Q`` for ``k < N`` and the terminal ``||x_N - x_s||²_P``
    (``x_s = M_x θ + L_x w``, (7c)). With the Δu cost the terminal term is the augmented
    ``||[x_N - x_s; u_{N-1} - u_s]||²_{P_a}`` (:mod:`.problem`)."""
    t = CostTerm([], [], [], [])
    for k in range(pr.N + 1):
        if k == pr.N and pr.Pa is not None:
            nx, nu = pr.nx, pr.nu
            Ek = sp.lil_matrix((nx + nu, vl.n))
            Ek[:nx, vl.x(k)] = sp.eye(nx)
            Ek[:nx, vl.theta] = -pr.Mx
            Ek[nx:, vl.u(k - 1)] = sp.eye(nu)
            Ek[nx:, vl.theta] = -pr.Mu
            t.E.append(Ek)
            t.F.append(np.vstack([pr.Lx, pr.Lu]))
            t.g.append(np.zeros(nx + nu))
            t.W.append(pr.Pa)
            continue
        Ek = sp.lil_matrix((pr.nx, vl.n))
        Ek[:, vl.x(k)] = sp.eye(pr.nx)
        Ek[:, vl.theta] = -pr.Mx
        t.E.append(Ek)
        t.F.append(pr.Lx)
        t.g.append(np.zeros(pr.nx))
        t.W.append(pr.Qt if k < pr.N else pr.Pt)
    return t


def input_tracking(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``||u_k - u_s||²_R``, ``k < N`` (``u_s = M_u θ + L_u w``, (7c))."""
    t = CostTerm([], [], [], [])
    for k in range(pr.N):
        Ek = sp.lil_matrix((pr.nu, vl.n))
        Ek[:, vl.u(k)] = sp.eye(pr.nu)
        Ek[:, vl.theta] = -pr.Mu
        t.E.append(Ek)
        t.F.append(pr.Lu)
        t.g.append(np.zeros(pr.nu))
        t.W.append(pr.Rt)
    return t


def input_rate_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """Command-change penalty added to (8): ``||ũ_k - ũ_{k-1}||²_S``, ``k = 0..N-1``, with
    ``ũ_{-1} = u_prev / s_u`` (a parameter). No rows without ``input_rate_weight``."""
    t = CostTerm([], [], [], [], [])
    if pr.St is None:
        return t
    nu = pr.nu
    for k in range(pr.N):
        Ek = sp.lil_matrix((nu, vl.n))
        Ek[:, vl.u(k)] = sp.eye(nu)
        if k > 0:
            Ek[:, vl.u(k - 1)] = -sp.eye(nu)
        t.E.append(Ek)
        t.F.append(np.zeros((nu, pr.nd)))
        t.g.append(np.zeros(nu))
        t.H.append(np.diag(1.0 / pr.su) if k == 0 else np.zeros((nu, nu)))
        t.W.append(pr.St)
    return t


def offset_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """(8): ``ρ1 ((nz_s - ν)/σ)²`` with ``nz_s = N_θ θ + N_d w`` (7g)."""
    Ek = sp.lil_matrix((1, vl.n))
    Ek[0, vl.theta] = pr.N_theta[0] / pr.sig
    return CostTerm(
        [Ek], [-(pr.N_d[0] / pr.sig)[None, :]], [np.array([1.0 / pr.sig])], [np.array([[pr.config.rho1]])]
    )


def allocation_cost(pr: TrackingProblem, vl: VariableLayout) -> CostTerm:
    """Allocation preference ``w_a ||Π δ_eff,s||²`` on the non-collective part of the
    effective steady positions (``Π = I - 11ᵀ/4``; not in the paper, see
    :mod:`ftmpc.control.mpc`)."""
    nu, cfg = pr.nu, pr.config
    Pi = np.eye(nu) - np.full((nu, nu), 1.0 / nu)
    Sdd = np.zeros((nu, pr.nd))
    Sdd[:, pr.idd] = np.eye(nu) / cfg.position_scale_deg
    Ek = sp.lil_matrix((nu, vl.n))
    Ek[:, vl.theta] = Pi @ pr.Mx[pr.ipos]
    return CostTerm(
        [Ek], [-Pi @ (pr.Lx[pr.ipos] + Sdd)], [np.zeros(nu)], [cfg.allocation_weight * np.eye(nu)]
    )


def slack_penalties(pr: TrackingProblem, vl: VariableLayout) -> tuple[Array, Array]:
    """(7f) penalties: per-variable quadratic (diagonal of ``P``/2) and linear (``q_0``)
    weights of the slacks, and the exact offset penalty ``ρ1e t`` (units:
    :func:`slack_unit`)."""
    cfg = pr.config
    k_nz, k_rate = slack_unit(cfg.nz_slack_linear), slack_unit(cfg.rate_slack_linear)
    k_nzs, k_off = slack_unit(cfg.steady_nz_slack_linear), slack_unit(cfg.rho1_exact)
    quad = np.zeros(vl.n)
    lin = np.zeros(vl.n)
    quad[vl.osn : vl.osr] = cfg.nz_slack_quadratic * k_nz**2
    lin[vl.osn : vl.osr] = cfg.nz_slack_linear * k_nz
    quad[vl.osr] = cfg.rate_slack_quadratic * k_rate**2
    lin[vl.osr] = cfg.rate_slack_linear * k_rate
    quad[vl.oss] = cfg.steady_nz_slack_quadratic * k_nzs**2
    lin[vl.oss] = cfg.steady_nz_slack_linear * k_nzs
    lin[vl.oto] = cfg.rho1_exact * k_off
    return quad, lin


# --- constraints (7b)-(7h) ------------------------------------------------------------------
@dataclass(frozen=True)
class RowBlock:
    """Rows ``l_0 + G_l p <= A z <= u_0 + G_u p`` of one equation block.

    ``per``/``stages``: rows per horizon stage and number of stages (0: not staged), used to
    shift the dual warm start by one stage."""

    name: str
    A: sp.spmatrix
    l0: Array
    u0: Array
    Gl: Array
    Gu: Array
    per: int = 0
    stages: int = 0


def _zeros_g(r: int, pl: ParameterLayout) -> Array:
    return np.zeros((r, pl.n))


def initial_state(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7h): ``x_0 = x_init`` (scaled)."""
    nx = pr.nx
    Ab = sp.lil_matrix((nx, vl.n))
    Ab[:, vl.x(0)] = sp.eye(nx)
    G = _zeros_g(nx, pl)
    G[:, pl.x_init] = np.diag(1.0 / pr.sx)
    return [RowBlock("initial", Ab, np.zeros(nx), np.zeros(nx), G, G.copy())]


def dynamics(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7b): ``x_{k+1} - A x_k - B u_k = A_w w``, ``k = 0..N-1`` (eq. (6), ``w`` constant)."""
    N, nx = pr.N, pr.nx
    Ab = sp.lil_matrix((N * nx, vl.n))
    G = _zeros_g(N * nx, pl)
    for k in range(N):
        r = slice(k * nx, (k + 1) * nx)
        Ab[r, vl.x(k + 1)] = sp.eye(nx)
        Ab[r, vl.x(k)] = -pr.At
        Ab[r, vl.u(k)] = -pr.Bt
        G[r, pl.w] = pr.Adt
    return [RowBlock("dynamics", Ab, np.zeros(N * nx), np.zeros(N * nx), G, G.copy(), nx, N)]


def effective_positions(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard: travel on the effective positions ``pos_k + d_δ``, ``k = 1..N``."""
    N, nu, ps = pr.N, pr.nu, pr.config.position_scale_deg
    Ab = sp.lil_matrix((N * nu, vl.n))
    Glb = _zeros_g(N * nu, pl)
    for k in range(N):
        for i in range(nu):
            row = k * nu + i
            Ab[row, vl.ox + (k + 1) * pr.nx + pr.ipos[i]] = 1.0
            Glb[row, pl.w.start + pr.idd[i]] = -1.0 / ps
    return [
        RowBlock(
            "position",
            Ab,
            np.tile(pr.travel_lo, N) / ps,
            np.tile(pr.travel_hi, N) / ps,
            Glb,
            Glb.copy(),
            nu,
            N,
        )
    ]


def commands(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard: travel on the commands ``u_k``, ``k = 0..N-1`` (the step replaces these
    bounds by the command bounds of :class:`~ftmpc.control.mpc.bounds.SurfaceBounds`)."""
    N, nu = pr.N, pr.nu
    Ab = sp.lil_matrix((N * nu, vl.n))
    for k in range(N):
        Ab[k * nu : (k + 1) * nu, vl.u(k)] = sp.eye(nu)
    return [
        RowBlock(
            "command",
            Ab,
            np.tile(pr.travel_lo / pr.su, N),
            np.tile(pr.travel_hi / pr.su, N),
            _zeros_g(N * nu, pl),
            _zeros_g(N * nu, pl),
            nu,
            N,
        )
    ]


def rates(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), soft: ``|vel_k| <= rate_limit + s_rate``, ``k = 1..N``, one shared slack (none
    with ``rate_constraints=False``)."""
    if not pr.config.rate_constraints:
        return []
    N, nu = pr.N, pr.nu
    k_rate = slack_unit(pr.config.rate_slack_linear)
    lim = np.tile(pr.rate, N) / pr.config.rate_scale_dps
    out = []
    for name, sign in (("rate_upper", -1.0), ("rate_lower", 1.0)):
        Ab = sp.lil_matrix((N * nu, vl.n))
        for k in range(N):
            for i in range(nu):
                row = k * nu + i
                Ab[row, vl.ox + (k + 1) * pr.nx + pr.irate[i]] = 1.0
                Ab[row, vl.osr] = sign * k_rate
        if sign < 0:
            out.append(
                RowBlock(
                    name, Ab, np.full(N * nu, -np.inf), lim, _zeros_g(N * nu, pl), _zeros_g(N * nu, pl), nu, N
                )
            )
        else:
            out.append(
                RowBlock(
                    name, Ab, -lim, np.full(N * nu, np.inf), _zeros_g(N * nu, pl), _zeros_g(N * nu, pl), nu, N
                )
            )
    return out


def command_rates(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), hard, added: ``|u_k - u_{k-1}| <= rate_limit Ts``, ``k = 0..N-1``, with
    ``u_{-1} = u_prev`` (the applied command, a parameter): no command step asks for more
    than the actuator can follow in one period. Feasible whenever ``u_prev`` is within the
    command bounds (the step clips it there: holding it is then a feasible plan). None
    with ``command_rate_limit=False``."""
    if not pr.config.command_rate_limit:
        return []
    N, nu = pr.N, pr.nu
    Ab = sp.lil_matrix((N * nu, vl.n))
    G = _zeros_g(N * nu, pl)
    for k in range(N):
        r = slice(k * nu, (k + 1) * nu)
        Ab[r, vl.u(k)] = sp.eye(nu)
        if k > 0:
            Ab[r, vl.u(k - 1)] = -sp.eye(nu)
    G[:nu, pl.u_prev] = np.diag(1.0 / pr.su)
    lim = np.tile(pr.rate_step / pr.su, N)
    return [RowBlock("command_rate", Ab, -lim, lim, G, G.copy(), nu, N)]


def load_factor(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7d), soft: ``nz_min + b_k - s_k <= nz_k <= nz_max - b_k + s_k``, ``k = k_0..N``
    (``b_k`` the chance-constraint back-off, a parameter; none without it). ``k_0 =``
    ``pr.nz_first_stage``: 1 (the paper), or the first stage after the elevator's inverse
    response (:func:`~ftmpc.control.mpc.problem.inverse_response_stages`); the slacks of
    the stages before it stay in ``z``, unconstrained but penalised, hence 0."""
    N, sig = pr.N, pr.sig
    k_nz = slack_unit(pr.config.nz_slack_linear)
    nzmin, nzmax = pr.nz_dev_bounds
    first = pr.nz_first_stage - 1  # index of stage k_0 among the N stages 1..N
    n = N - first
    out = []
    for name, sign in (("nz_upper", -1.0), ("nz_lower", 1.0)):
        Ab = sp.lil_matrix((n, vl.n))
        G = _zeros_g(n, pl)
        for r, k in enumerate(range(first, N)):
            Ab[r, vl.x(k + 1)] = pr.ct
            Ab[r, vl.osn + k] = sign * k_nz
            G[r, pl.w] = -pr.c_d / sig
            if pl.n_backoff:
                G[r, pl.nz_backoff.start + k] = sign / sig
        if sign < 0:
            out.append(
                RowBlock(name, Ab, np.full(n, -np.inf), np.full(n, nzmax / sig), _zeros_g(n, pl), G, 1, n)
            )
        else:
            out.append(
                RowBlock(name, Ab, np.full(n, nzmin / sig), np.full(n, np.inf), G, _zeros_g(n, pl), 1, n)
            )
    return out


def slacks_nonnegative(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7f): ``s >= 0`` (nz slacks, rate slack, steady nz slack) and ``t >= 0``."""
    n = pr.N + 3
    Ab = sp.lil_matrix((n, vl.n))
    Ab[:, vl.osn : vl.n] = sp.eye(n)
    return [RowBlock("slack", Ab, np.zeros(n), np.full(n, np.inf), _zeros_g(n, pl), _zeros_g(n, pl))]


def reference_positions(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), hard: ``g_θ,lo <= δ_eff,s = pos_s + d_δ <= g_θ,hi`` (the reconfigured bound)."""
    nu, ps = pr.nu, pr.config.position_scale_deg
    Ab = sp.lil_matrix((nu, vl.n))
    Glb = _zeros_g(nu, pl)
    Gub = _zeros_g(nu, pl)
    for i in range(nu):
        Ab[i, vl.theta] = pr.Mx[pr.ipos[i]]
        for G, ip in ((Glb, pl.g_lo), (Gub, pl.g_hi)):
            G[i, ip.start + i] = 1.0 / ps
            G[i, pl.w] -= pr.Lx[pr.ipos[i]]
            G[i, pl.w.start + pr.idd[i]] -= 1.0 / ps
    return [RowBlock("reference_position", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)]


def reference_commands(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), hard: steady commands within the travel (or within ``g_θ`` with
    ``steady_command_in_reference_bounds``)."""
    nu = pr.nu
    Ab = sp.lil_matrix((nu, vl.n))
    Ab[:, vl.theta] = pr.Mu
    Glb = _zeros_g(nu, pl)
    Gub = _zeros_g(nu, pl)
    Glb[:, pl.w] = -pr.Lu
    Gub[:, pl.w] = -pr.Lu
    if pr.config.steady_command_in_reference_bounds:
        Glb[:, pl.g_lo] = np.diag(1.0 / pr.su)
        Gub[:, pl.g_hi] = np.diag(1.0 / pr.su)
        return [RowBlock("reference_command", Ab, np.zeros(nu), np.zeros(nu), Glb, Gub)]
    return [RowBlock("reference_command", Ab, pr.travel_lo / pr.su, pr.travel_hi / pr.su, Glb, Gub)]


def reference_load_factor(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """(7e), soft: ``nz_s`` in the steady interval tightened by the margin and ``E ε_nl``
    (the interval is the parameter ``[nz_s_lo, nz_s_hi]``; own slack, heavily penalised)."""
    sig = pr.sig
    k_nzs = slack_unit(pr.config.steady_nz_slack_linear)
    out = []
    for name, sign in (("reference_nz_upper", -1.0), ("reference_nz_lower", 1.0)):
        Ab = sp.lil_matrix((1, vl.n))
        Ab[0, vl.theta] = pr.N_theta[0] / sig
        Ab[0, vl.oss] = sign * k_nzs
        G = _zeros_g(1, pl)
        G[0, pl.w] = -pr.N_d[0] / sig
        if sign < 0:
            G[0, pl.nz_s_hi] += 1.0 / sig
            out.append(RowBlock(name, Ab, np.full(1, -np.inf), np.zeros(1), _zeros_g(1, pl), G))
        else:
            G[0, pl.nz_s_lo] += 1.0 / sig
            out.append(RowBlock(name, Ab, np.zeros(1), np.full(1, np.inf), G, _zeros_g(1, pl)))
    return out


def offset_epigraph(pr: TrackingProblem, vl: VariableLayout, pl: ParameterLayout) -> list[RowBlock]:
    """Exact offset penalty of (8) as an epigraph: ``t >= |nz_s - ν| / σ`` (the cost has
    ``ρ1e t``; Ferramosca et al. 2009)."""
    sig = pr.sig
    k_off = slack_unit(pr.config.rho1_exact)
    out = []
    for name, sign in (("offset_upper", 1.0), ("offset_lower", -1.0)):
        # sign * (nz_s - ν)/σ <= t  <=>  t*k - sign*Nθθ/σ >= sign*(N_d d - ν)/σ
        Ab = sp.lil_matrix((1, vl.n))
        Ab[0, vl.oto] = k_off
        Ab[0, vl.theta] = -sign * pr.N_theta[0] / sig
        G = _zeros_g(1, pl)
        G[0, pl.w] = sign * pr.N_d[0] / sig
        G[0, pl.nu] = -sign / sig
        out.append(RowBlock(name, Ab, np.zeros(1), np.full(1, np.inf), G, _zeros_g(1, pl)))
    return out


CONSTRAINT_BUILDERS = (
    initial_state,
    dynamics,
    effective_positions,
    commands,
    rates,
    command_rates,
    load_factor,
    slacks_nonnegative,
    reference_positions,
    reference_commands,
    reference_load_factor,
    offset_epigraph,
)
"""The constraint builders in row order."""

COST_BUILDERS = (state_tracking, input_tracking, offset_cost, allocation_cost, input_rate_cost)
"""The cost terms in residual order (then :func:`slack_penalties`)."""
