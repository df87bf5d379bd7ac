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


class MismatchBank:
    """The identifiers of the FD's two pairs (inner, outer), updated together: each step's
    numbers come from a few batched numpy operations on their stacked covariances
    (issue 10) with the bits of the two :class:`PairMismatchIdentifier` computed one after
    the other: every product is the same IEEE product, every sum the same sequential sum
    from 0.0 in tap order (numpy's reduction over a C-ordered array's leading axis with
    ``initial=0.0`` adds its rows in order), every covariance entry the same elementwise
    operations. ``tests/test_mismatch_id.py`` pins it to the scalar reference bit for bit.

    The stacked (2, n_taps, n_taps) array is a cache: after :meth:`learn` both identifiers'
    ``P`` are views of it; an identifier updated on its own (``learn_with``) gets a new
    array, and the next step stacks again.

    Attributes:
        pairs: the two identifiers (inner, outer).
    """

    def __init__(self, config: MismatchIdConfig | None = None) -> None:
        cfg = config if config is not None else MismatchIdConfig()
        self.config = cfg
        self.pairs = [PairMismatchIdentifier(cfg), PairMismatchIdentifier(cfg)]
        self._S: NDArray[np.float64] | None = None
        self._views: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def _stacked(self) -> NDArray[np.float64]:
        a, b = self.pairs
        v = self._views
        if self._S is None or v is None or a._P is not v[0] or b._P is not v[1]:
            S = np.stack((a._P, b._P))
            self._S, self._views = S, (S[0], S[1])
            a._P, b._P = self._views
            return S
        return self._S

    def predict(
        self, phis: Sequence[Sequence[float]], diffs: Sequence[Sequence[float]]
    ) -> tuple[NDArray[np.float64], list[list[float]], list[float], list[float], list[float]]:
        """Per pair ``q`` (inner, outer) from its regressor ``φ_q = (φ_a + φ_b) / 2`` and
        ``d_q = φ_a - φ_b`` (n_taps floats each, newest first):

        Returns:
            ``(Pφ, Pφ as lists, φᵀPφ, θᵀφ, θᵀd)``: ``Pφ`` shape (2, n_taps) (for
            :meth:`learn`), the others per pair. ``Pφ`` is
            :meth:`PairMismatchIdentifier.p_phi` bit for bit (``M[j, q, i] = P_q[i, j]
            φ_q,j`` C-ordered, reduced over ``j`` with ``initial=0.0``); the dot products
            are scalar loops from 0.0 in tap order (``dot_theta``, ``Σ φ_j (Pφ)_j``).
        """
        S = self._stacked()
        m = S.shape[1]
        f = np.array(phis, dtype=float)
        if f.shape != (2, m):
            raise ValueError(f"phis must have shape (2, {m}), got {f.shape}")
        M = np.multiply(S.transpose(2, 0, 1), f.T[:, :, None], order="C")
        R = np.add.reduce(M.reshape(m, 2 * m), axis=0, initial=0.0)
        flat: list[float] = R.tolist()
        Pl = [flat[:m], flat[m:]]
        quad = [0.0, 0.0]
        pred = [0.0, 0.0]
        pdif = [0.0, 0.0]
        for q, (ident, phi, d, Pphi) in enumerate(zip(self.pairs, phis, diffs, Pl, strict=True)):
            acc = 0.0
            for x, y in zip(phi, Pphi, strict=True):
                acc += x * y
            quad[q] = acc
            acc = 0.0
            for t, x in zip(ident._theta, phi, strict=True):
                acc += t * x
            pred[q] = acc
            acc = 0.0
            for t, x in zip(ident._theta, d, strict=True):
                acc += t * x
            pdif[q] = acc
        return R.reshape(2, m), Pl, quad, pred, pdif

    def learn(
        self,
        Pphi: NDArray[np.float64],
        learn: tuple[bool, bool],
        innovations_deg: tuple[float, float],
        vars_deg2: tuple[float, float],
    ) -> None:
        """:meth:`PairMismatchIdentifier.learn_with` of the pairs with ``learn[q]`` True
        (``Pφ`` from :meth:`predict`), both in one batched pass, bit for bit the single
        updates (elementwise IEEE operations per entry; the traces and ``θ`` as there). A
        pair with ``learn[q]`` False is left untouched."""
        if not (learn[0] or learn[1]):
            return
        S = self._stacked()
        a = self.pairs[0]
        var = np.array((vars_deg2[0] if learn[0] else 1.0, vars_deg2[1] if learn[1] else 1.0))
        K = Pphi / var[:, None]
        for q, (ident, kq) in enumerate(zip(self.pairs, K.tolist(), strict=True)):
            if learn[q]:
                v = innovations_deg[q]
                ident._theta = [t + k * v for t, k in zip(ident._theta, kq, strict=True)]
        new = S - K[:, :, None] * Pphi[:, None, :]  # [q, i, j] = P_q[i, j] - K_qi (Pφ)_qj
        new *= a._inv_lambda
        sym = new + new.transpose(0, 2, 1)  # [q, i, j] = (A_ij + A_ji) / 2, then the cap
        sym *= 0.5
        trace0 = a._trace0
        for q, diag in enumerate(new.diagonal(axis1=1, axis2=2).tolist()):
            if not learn[q]:
                continue
            tr = 0.0
            for d in diag:
                tr += d
            if tr > trace0:
                sym[q] *= trace0 / tr
            self.pairs[q].n_learned += 1
        if learn[0] and learn[1]:
            self._S, self._views = sym, (sym[0], sym[1])
            a._P, self.pairs[1]._P = self._views
        else:
            q = 0 if learn[0] else 1
            S[q] = sym[q]  # in place: both views stay the stack's

    def copy(self) -> MismatchBank:
        """An independent copy."""
        c = MismatchBank(self.config)
        c.pairs = [x.copy() for x in self.pairs]
        return c
