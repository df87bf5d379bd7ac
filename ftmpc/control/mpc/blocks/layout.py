"""The layouts the block builders share: the scaled variable vector ``z``
(:class:`VariableLayout`), the named parameter vector ``p`` (:class:`ParameterLayout`),
the slack unit (:func:`slack_unit`), and what a builder returns: residual rows of the cost
(:class:`CostTerm`) or constraint rows (:class:`RowBlock`). Package docstring: the
equation-to-builder table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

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


@dataclass(frozen=True)
class CostTerm:
    """Residual rows ``r = E z - F w - g ν - H u_prev`` with weight ``W`` (cost ``rᵀ W r``;
    ``H`` empty: no ``u_prev`` term)."""

    E: list[sp.spmatrix]
    F: list[Array]
    g: list[Array]
    W: list[Array]
    H: list[Array] = field(default_factory=list)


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


def zeros_g(r: int, pl: ParameterLayout) -> Array:
    """``r`` rows of a parameter map that are all zero (``G_l``/``G_u`` of rows with constant bounds)."""
    return np.zeros((r, pl.n))
