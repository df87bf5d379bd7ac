"""On-line identification of the actuator-model mismatch of a symmetric elevator pair (issue 8).

The FD residual (paper, Section 3.3; :mod:`ftmpc.estimation`) is measured minus predicted
position of the controller's *nominal* actuator model, which is 10 % slow in ``wn`` and
``k`` against the hardware (``aircraft.parameters.MODEL_ACTUATORS``). Whitened by the
observer's own feedback (``s = r + C ε``, ``ε ← Φ (ε + L r)``: see
:meth:`ftmpc.fault_detection.FaultDetector._cusum`), the residual becomes the *simulation
error* ``s = y - C m``: measured position minus the nominal model driven by the commands
alone. In fault-free flight

    s(k) = (G_plant - G_model)(q) u(k) + n(k)

with ``n`` the (white) position-sensor noise. Both actuators have unit DC gain, so the
mismatch filter vanishes at DC and ``(G_plant - G_model) u = H(q) Δu`` with ``H`` the
difference of the two step responses, which decays within the slower actuator's settling
time (outer: k = 18 1/s, ~0.25 s; the observer delay adds one sample): a finite impulse
response of ``n_taps`` command increments ``Δu(k-1) .. Δu(k-n_taps)`` (default 10 = 0.4 s)
captures it. Pair-averaged: both surfaces of a pair have the same actuator, so one ``θ``
per pair, regressed on the pair's mean simulation error (noise std ``σ/sqrt 2``).

Estimator: a Kalman filter on the constant-parameter model ``θ(k+1) = θ(k)`` with
exponential forgetting (recursive least squares with ``λ = 1 - Ts / T_f``)::

    v   = s - θᵀφ                    innovation [deg]
    S   = σ_w² + φᵀ P φ               its predicted variance [deg²]
    K   = P φ / S;  θ ← θ + K v;  P ← (P - K φᵀ P) / λ      (only when learning)

prior ``θ = 0`` (the nominal model), ``P0 = s0² I`` (``s0``: prior std of each tap [deg per
deg of command step]); ``trace P`` is capped at ``trace P0`` so that forgetting in quiet
flight cannot wind the covariance up. ``v / sqrt(S)`` is N(0, 1) in fault-free flight
whether or not ``θ`` has converged (``φᵀPφ`` carries the remaining parameter uncertainty):
the test of :mod:`ftmpc.fault_detection` built on it needs no separate arming time.

Measured on the 35 calibration-set runs 0-44 of ``examples/campaign_calibration.toml``
(light turbulence, 0.02-deg noise; batch least squares on half, evaluated on the other half):
the pair-mean simulation error's std falls from 0.046 / 0.040 deg (inner / outer) to
0.0142 / 0.0145 deg = ``0.02 / sqrt 2`` (the sensor noise alone), lag-1 correlation 0.01 /
0.03, and ``|z|`` quantiles 0.999 / 0.9999 from 4.7 / 5.1-7.6 to 3.30 / 3.97 and 3.32 / 3.61
(Gaussian 3.29 / 3.89): the heavy-tailed mismatch is predicted away.

The caller decides when to learn: never while a surface of the pair is supervised, flagged
or its FD statistic elevated, so that a jam is never learned as mismatch (the forgetting
time ``T_f`` = 60 s >> a fault's burst of 0.04-0.5 s).

Pure numpy, a controller component: no plant, no solver.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftmpc.errors import ConfigError


@dataclass(frozen=True)
class MismatchIdConfig:
    """Settings of :class:`PairMismatchIdentifier` (module docstring), validated.

    Attributes:
        n_taps: FIR length [samples of Ts] (>= 1); default 10 = 0.4 s.
        forgetting_s: forgetting time ``T_f`` [s] (> 0); ``λ = 1 - Ts / T_f``.
        prior_std: ``s0``, prior std of each tap [deg/deg] (> 0); default 0.1 (the largest
            tap identified on the calibration runs is 0.08).
        ts_s: control period [s] (> 0).
    """

    n_taps: int = 10
    forgetting_s: float = 60.0
    prior_std: float = 0.1
    ts_s: float = 0.04

    def __post_init__(self) -> None:
        if isinstance(self.n_taps, bool) or not isinstance(self.n_taps, int) or self.n_taps < 1:
            raise ConfigError(f"MismatchIdConfig.n_taps must be an int >= 1, got {self.n_taps!r}")
        for name in ("forgetting_s", "prior_std", "ts_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"MismatchIdConfig.{name} must be a finite number > 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.forgetting_s <= self.ts_s:
            raise ConfigError(
                f"MismatchIdConfig.forgetting_s must exceed ts_s (λ = 1 - Ts/T_f in (0, 1)), "
                f"got {self.forgetting_s} <= {self.ts_s}"
            )

    @property
    def forgetting_factor(self) -> float:
        """``λ = 1 - Ts / T_f`` [-]."""
        return 1.0 - self.ts_s / self.forgetting_s


class PairMismatchIdentifier:
    """The FIR mismatch model of one pair and its covariance (module docstring). The
    regressor ``φ = [Δu(k-1) .. Δu(k-n_taps)]`` (newest command increment first) is the
    caller's (:meth:`ftmpc.fault_detection.FaultDetector._mean_test` keeps the commands).

    Reproducible bit for bit: every sum is sequential, in a fixed order, never numpy's
    BLAS (a BLAS dot product's rounding can depend on the arrays' memory alignment and
    threads, and a campaign case must rerun alone bit for bit). The covariance update is
    elementwise numpy on the (n_taps, n_taps) array (each entry one IEEE operation, the
    same bits as the scalar loop it replaced, issue 10); ``P φ`` is numpy's reduction over
    the leading axis with ``initial=0.0``, which adds the rows one after the other
    (``((0 + P[i,0] φ_0) + P[i,1] φ_1) + ...``, the order of a scalar loop, signed zeros
    included); ``θᵀφ`` and ``trace P`` are scalar loops. ``tests/test_mismatch_id.py``
    checks every output against the scalar reference to the last bit.

    Attributes:
        config: the settings.
        theta: the taps [deg per deg of command increment], shape (n_taps,) (a copy).
        P: their covariance [deg²/deg²], shape (n_taps, n_taps) (a copy).
        n_learned: updates applied.
    """

    def __init__(self, config: MismatchIdConfig | None = None) -> None:
        self.config = config if config is not None else MismatchIdConfig()
        m = self.config.n_taps
        p0 = self.config.prior_std**2
        self._theta = [0.0] * m
        self._P = np.diag(np.full(m, p0))  # exactly symmetric, always (learn_with)
        self._trace0 = float(m) * p0
        self._inv_lambda = 1.0 / self.config.forgetting_factor
        self.n_learned = 0

    @property
    def theta(self) -> NDArray[np.float64]:
        return np.array(self._theta)

    @property
    def P(self) -> NDArray[np.float64]:
        return self._P.copy()

    def copy(self) -> PairMismatchIdentifier:
        """An independent copy."""
        c = PairMismatchIdentifier(self.config)
        c._theta = list(self._theta)
        c._P = self._P.copy()
        c.n_learned = self.n_learned
        return c

    def dot_theta(self, phi: Sequence[float]) -> float:
        """``θᵀφ`` [deg]."""
        acc = 0.0
        for t, f in zip(self._theta, phi, strict=True):
            acc += t * f
        return acc

    def p_phi(self, phi: Sequence[float]) -> list[float]:
        """``P φ`` (row ``i``: ``Σ_j P[i, j] φ_j`` summed in order ``j = 0, 1, ..``; class
        docstring)."""
        f = np.asarray(phi, dtype=float)
        if f.shape != (self._P.shape[0],):
            raise ValueError(f"phi must have {self._P.shape[0]} taps, got shape {f.shape}")
        # M[j, i] = P[i, j] φ_j, C-ordered: the reduction over j (axis 0, the outer loop)
        # adds the rows in order (over a contiguous axis numpy would sum pairwise)
        M = np.multiply(self._P.T, f[:, None], order="C")
        out: list[float] = np.add.reduce(M, axis=0, initial=0.0).tolist()
        return out

    def predict(self, phi: Sequence[float], sigma_w_deg: float) -> tuple[float, float]:
        """``(θᵀφ, sqrt(σ_w² + φᵀPφ))`` [deg]: the predicted mismatch and the std of the
        innovation."""
        Pphi = self.p_phi(phi)
        q = 0.0
        for f, x in zip(phi, Pphi, strict=True):
            q += f * x
        return self.dot_theta(phi), math.sqrt(sigma_w_deg * sigma_w_deg + q)

    def learn(self, phi: Sequence[float], innovation_deg: float, sd_deg: float) -> None:
        """One Kalman / RLS update with the innovation ``v`` and its std from :meth:`predict`."""
        self.learn_with(self.p_phi(phi), innovation_deg, sd_deg * sd_deg)

    def learn_with(self, Pphi: Sequence[float], innovation_deg: float, var_deg2: float) -> None:
        """:meth:`learn` from ``P φ`` and the innovation's variance ``σ_w² + φᵀPφ`` already
        computed by the caller (the FD's hot path).

        ``K = Pφ / S``; ``θ ← θ + K v``; ``P ← sym((P - K (Pφ)ᵀ) / λ)`` with
        ``sym(A) = (A + Aᵀ) / 2`` (exact on the diagonal), scaled by ``trace P0 / trace P``
        when the trace exceeds ``trace P0`` (the cap, module docstring)."""
        pp = np.asarray(Pphi, dtype=float)
        K = pp / var_deg2
        self._theta = [t + k * innovation_deg for t, k in zip(self._theta, K.tolist(), strict=True)]
        new = self._P - K[:, None] * pp  # [i, j] = P[i, j] - K_i (Pφ)_j
        new *= self._inv_lambda
        tr = 0.0
        for d in new.diagonal().tolist():
            tr += d
        sym = new + new.T  # symmetrize: [i, j] = (A_ij + A_ji) / 2, then the cap
        sym *= 0.5
        if tr > self._trace0:
            sym *= self._trace0 / tr
        self._P = sym
        self.n_learned += 1


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    """``Σ a_j b_j`` summed in order from 0.0 (``((0 + a_0 b_0) + a_1 b_1) + ..``) [-]."""
    acc = 0.0
    for x, y in zip(a, b, strict=True):
        acc += x * y
    return acc


def _dot10(a: Sequence[float], b: Sequence[float]) -> float:
    """:func:`_dot` written out for 10 entries (the default ``n_taps``): the same
    operations in the same order (Python evaluates ``+`` left to right), ~3x faster."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = b
    acc = 0.0 + a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 + a4 * b4
    return acc + a5 * b5 + a6 * b6 + a7 * b7 + a8 * b8 + a9 * b9


def _axpy(t: Sequence[float], k: Sequence[float], v: float) -> list[float]:
    """``[t_i + k_i v]`` [-]: the taps' update ``θ + K v``."""
    return [x + y * v for x, y in zip(t, k, strict=True)]


def _axpy10(t: Sequence[float], k: Sequence[float], v: float) -> list[float]:
    """:func:`_axpy` written out for 10 entries (same operations)."""
    t0, t1, t2, t3, t4, t5, t6, t7, t8, t9 = t
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9 = k
    return [t0 + k0 * v, t1 + k1 * v, t2 + k2 * v, t3 + k3 * v, t4 + k4 * v, t5 + k5 * v, t6 + k6 * v,
            t7 + k7 * v, t8 + k8 * v, t9 + k9 * v]  # fmt: skip


def _sum(a: Sequence[float]) -> float:
    """``Σ a_j`` in order from 0.0 [-]."""
    acc = 0.0
    for x in a:
        acc += x
    return acc


def _sum10(a: Sequence[float]) -> float:
    """:func:`_sum` written out for 10 entries (same operations, same order)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = a
    return 0.0 + a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9


class MismatchBank:
    """The identifiers of the FD's two pairs (inner, outer), updated together: each step's
    numbers come from a few batched numpy operations on their stacked covariances
    (issue 10) with the bits of the two :class:`PairMismatchIdentifier` computed one after
    the other: every product is the same IEEE product, every sum the same sequential sum
    from 0.0 in tap order (numpy's reduction over a C-ordered array's leading axis with
    ``initial=0.0`` adds its rows in order), every covariance entry the same elementwise
    operations. ``tests/test_fd_fast_path.py`` pins it to the scalar reference bit for bit.

    Storage: two preallocated (2, n_taps, n_taps) buffers, the current one holding both
    covariances (the identifiers' ``P`` are views of it) while :meth:`learn` writes the
    next one; scratch arrays for every intermediate (``out=``), so a step allocates almost
    nothing. An identifier updated on its own (``learn_with``) gets a new array of its own;
    the next step copies it back into the current buffer.

    Attributes:
        pairs: the two identifiers (inner, outer).
    """

    def __init__(self, config: MismatchIdConfig | None = None) -> None:
        cfg = config if config is not None else MismatchIdConfig()
        m = cfg.n_taps
        self.config = cfg
        self.pairs = [PairMismatchIdentifier(cfg), PairMismatchIdentifier(cfg)]
        self._buf = (np.empty((2, m, m)), np.empty((2, m, m)))
        self._views = tuple((B[0], B[1]) for B in self._buf)
        self._bufT = tuple(B.transpose(2, 0, 1) for B in self._buf)  # [j, q, i] = P_q[i, j]
        self._cur = 0
        self._M = np.empty((m, 2, m))  # predict: [j, q, i] = P_q[i, j] φ_q,j
        self._M2 = self._M.reshape(m, 2 * m)
        self._R = np.empty(2 * m)  # predict's P φ, both pairs (valid until the next predict)
        self._R2 = self._R.reshape(2, m)
        self._R3 = self._R2[:, None, :]
        self._var = np.empty((2, 1))
        self._K = np.empty((2, m))
        self._K3 = self._K[:, :, None]
        self._O = np.empty((2, m, m))
        self._OT = self._O.transpose(0, 2, 1)
        self._dot = _dot10 if m == 10 else _dot
        self._sum = _sum10 if m == 10 else _sum
        self._axpy = _axpy10 if m == 10 else _axpy
        self._stacked()

    def _stacked(self) -> NDArray[np.float64]:
        """The current buffer, with both identifiers' ``P`` in it (copied back if not)."""
        a, b = self.pairs
        v = self._views[self._cur]
        if a._P is not v[0] or b._P is not v[1]:
            B = self._buf[self._cur]
            B[0] = a._P
            B[1] = b._P
            a._P, b._P = v
        return self._buf[self._cur]

    def predict(
        self, phis: Sequence[Sequence[float]], diffs: Sequence[Sequence[float]]
    ) -> tuple[NDArray[np.float64], list[list[float]], list[float], list[float], list[float]]:
        """Per pair ``q`` (inner, outer) from its regressor ``φ_q = (φ_a + φ_b) / 2`` and
        ``d_q = φ_a - φ_b`` (n_taps floats each, newest first):

        Returns:
            ``(Pφ, Pφ as lists, φᵀPφ, θᵀφ, θᵀd)``: ``Pφ`` shape (2, n_taps), a scratch
            array valid until the next call (for :meth:`learn`), the others per pair.
            ``Pφ`` is :meth:`PairMismatchIdentifier.p_phi` bit for bit (``M[j, q, i] =
            P_q[i, j] φ_q,j`` C-ordered, reduced over ``j`` with ``initial=0.0``); the dot
            products are sequential from 0.0 in tap order (``dot_theta``, ``Σ φ_j (Pφ)_j``).
        """
        self._stacked()
        m = self._M.shape[0]
        f = np.array(phis, dtype=float)
        if f.shape != (2, m) or len(diffs[0]) != m or len(diffs[1]) != m:
            raise ValueError(f"phis and diffs must have {m} taps per pair, got {f.shape}")
        np.multiply(self._bufT[self._cur], f.T[:, :, None], out=self._M)
        np.add.reduce(self._M2, axis=0, initial=0.0, out=self._R)
        flat: list[float] = self._R.tolist()
        Pl = [flat[:m], flat[m:]]
        dot = self._dot
        t0, t1 = self.pairs[0]._theta, self.pairs[1]._theta
        quad = [dot(phis[0], Pl[0]), dot(phis[1], Pl[1])]
        pred = [dot(t0, phis[0]), dot(t1, phis[1])]
        pdif = [dot(t0, diffs[0]), dot(t1, diffs[1])]
        return self._R2, Pl, quad, pred, pdif

    def learn(
        self,
        Pphi: NDArray[np.float64],
        learn: tuple[bool, bool],
        innovations_deg: tuple[float, float],
        vars_deg2: tuple[float, float],
    ) -> None:
        """:meth:`PairMismatchIdentifier.learn_with` of the pairs with ``learn[q]`` True
        (``Pφ`` of the last :meth:`predict`, shape (2, n_taps)), both in one batched pass,
        bit for bit the single updates (elementwise IEEE operations per entry; the traces
        and ``θ`` as there). A pair with ``learn[q]`` False is left untouched."""
        if not (learn[0] or learn[1]):
            return
        S = self._stacked()
        if Pphi is not self._R2:
            self._R2[...] = Pphi
        a = self.pairs[0]
        var = self._var
        var[0, 0] = vars_deg2[0] if learn[0] else 1.0
        var[1, 0] = vars_deg2[1] if learn[1] else 1.0
        K = np.divide(self._R2, var, out=self._K)
        k0, k1 = K.tolist()
        b = self.pairs[1]
        if learn[0]:
            a._theta = self._axpy(a._theta, k0, innovations_deg[0])
        if learn[1]:
            b._theta = self._axpy(b._theta, k1, innovations_deg[1])
        new = np.multiply(self._K3, self._R3, out=self._O)  # K_qi (Pφ)_qj
        np.subtract(S, new, out=new)  # [q, i, j] = P_q[i, j] - K_qi (Pφ)_qj
        new *= a._inv_lambda
        nxt = self._buf[1 - self._cur]
        np.add(new, self._OT, out=nxt)  # [q, i, j] = (A_ij + A_ji) / 2, then the cap
        nxt *= 0.5
        trace0 = a._trace0
        for q, diag in enumerate(new.diagonal(axis1=1, axis2=2).tolist()):
            if not learn[q]:
                continue
            tr = self._sum(diag)
            if tr > trace0:
                nxt[q] *= trace0 / tr
            self.pairs[q].n_learned += 1
        if learn[0] and learn[1]:
            self._cur = 1 - self._cur
            a._P, b._P = self._views[self._cur]
        else:
            q = 0 if learn[0] else 1
            S[q] = nxt[q]  # in place: both views stay the current buffer's

    def copy(self) -> MismatchBank:
        """An independent copy."""
        c = MismatchBank(self.config)
        c.pairs = [x.copy() for x in self.pairs]
        c._stacked()
        return c

    def __getstate__(self) -> dict[str, object]:
        # the scratch arrays are views of one another: a pickle or deepcopy would detach
        # them, so only the config and the identifiers travel and the rest is rebuilt
        return {"config": self.config, "pairs": self.pairs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["config"])  # type: ignore[misc]
        self.pairs = state["pairs"]  # (the same list: FDState.mean_id is bank.pairs)
        self._stacked()
