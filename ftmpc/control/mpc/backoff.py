"""Chance-constrained back-off of the nz constraints (7d), (7e) (issue 9, item 3).

With a stated violation probability ``p`` per sample (:attr:`MPCConfig.nz_violation_probability`)
the predicted nz at stage ``k`` is kept ``b_k = z_{1-p} σ_k`` inside the limits, and the
steady nz interval of (7e) by ``b_s = z_{1-p} σ_∞`` (below), so that the artificial
reference (what the plateau is flown at) sits where the true nz leaves the band with
probability ``p``:

    nz_min + b_k <= nz_{k|t} <= nz_max - b_k   (soft),   k = 1..N
    nz_min + m + b_s <= nz_s <= nz_max - m - b_s

``σ_k`` is the spread of the true nz around what the loop predicted ``k`` periods earlier:
the closed loop's ``k``-step nz prediction error, which in turbulence is the gust response
no elevator can remove (docs/gust_floor.md: ~0.07 g in light turbulence, the floor being
0.066 g) and in calm air the model mismatch. It is estimated online, per stage, from the
MPC's own plans: ``e_k(t) = nz_hat(t) - nz_{t|t-k}`` with ``nz_hat`` the estimator's nz of
``x_init`` (delay-compensated, with the nz disturbance ``d``), an exponentially weighted mean
of ``e_k²`` over :attr:`MPCConfig.nz_spread_window_s`. Samples whose plan was made under a
different reference ν (a doublet step) or by the fallback are skipped: those errors are the
pilot's, not the uncertainty. The estimate starts at :attr:`MPCConfig.nz_spread_prior_g`.
Why online, not from the gust model: the controller does not know the turbulence level, and
the same estimate covers calm-air mismatch; ``trim/gust.py``'s propagated closed-loop value
(0.0705 g regulating in light turbulence) is the check (``examples/backoff_calibration.md``).
For (7e) the plateau is held for longer than the horizon, so its back-off needs the
*stationary* spread ``σ_∞`` of nz around the plateau, not the spread ``σ_N`` of an error made
``N Ts = 0.8 s`` ahead. Derivation (issue 9, item 3): when the prediction error is driven by
a first-order Markov disturbance with correlation time ``τ`` (JSBSim's Milspec vertical gust,
``τ_w = L_w/(2V)`` = 1.30 s here, :mod:`trim.gust`), what the loop knows at ``t - k`` about
the disturbance at ``t`` is its decayed value, and the unpredictable part has variance
``σ_k² = σ_∞² (1 - exp(-2 k Ts / τ))``; hence
``σ_∞ = σ_N / sqrt(1 - exp(-2 N Ts / τ))`` (:func:`stationary_factor`, 1.19 for N Ts = 0.8 s,
τ = 1.3 s) and ``b_s = z σ_∞``. Measured (``examples/tradeoff.md``): with ``b_s = z σ_N`` the
active samples' spread around the design plateau was 0.068 g against σ_N 0.057 g (ratio
1.20, tails Gaussian: excess kurtosis 0.1-0.2), which put the outside fraction at 2.6x the
design at p = 1 % (a fixed under-estimate of σ costs more at a deeper quantile); the
factor predicts 0.0677 g. The trajectory rows (7d) keep ``b_k = z σ_k``: stage ``k`` *is*
``k`` steps ahead. Measured alternative, kept as a diagnostic only
(:attr:`NzSpread.sigma_steady`): the RMS of ``nz_hat(t) - nz_s(t-1)`` on settled samples,
~0.049 g against σ_N ~0.061 g and the true closed-loop spread ~0.072 g (the artificial
reference follows the disturbance estimate, so it hides part of the spread); with it the
outside fractions were 1.5-3x the designed ``p`` (10 runs per setting), with σ_N 1.3-2.6x
over 50 runs (``examples/backoff_calibration.md``).

Gust feed-forward (``EstimatorConfig.gust_nz_stages``, issue 9): the estimator then adds the
gust's *predicted* nz share ``g_t`` (its nz over the next stages) to ``d_nz`` of ``x_init``,
so the model's nz of ``x_init`` is ``nz_hat_t + g_t``, a forecast, not the nz now. The plans
made from it predict the physical nz (``g`` is the nz the gust will add), and the plateau's
true nz scatters around ``nz_s`` by the physical spread; but an error measured against
``nz_hat_t + g_t`` is ``e_k + g_t``, and since the loop regulates that sum to the plateau it
under-states both the k-step error and the plateau spread (measured on JSBSim: ``σ_N``
0.043 g with, 0.053 g without; ``nz_hat + g`` around the bound 0.045 g against the true
spread 0.060 g). Hence the spread observes ``nz_hat_t = (x_init's nz) - g_t``
(``mpc_step(..., forecast_nz_g=g_t)``, the controller passes
``EstimatorOutput.gust_nz_offset_g``; 0 without the feed-forward: nothing changes), and the
extrapolation above applies unchanged. Measured: ``σ_∞`` 0.061-0.067 g against the true
plateau spread 0.062-0.070 g (3 seeds; ``examples/gust_nz_check_50*.md`` for 50).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm

Array = NDArray[np.float64]


@functools.lru_cache(maxsize=64)
def stationary_factor(horizon_s: float, correlation_s: float | None) -> float:
    """``σ_∞ / σ_N = 1 / sqrt(1 - exp(-2 H / τ))`` for a first-order Markov prediction error
    (module docstring) with correlation time ``τ = correlation_s`` [s], ``H = N Ts`` [s]
    the horizon; 1 when ``correlation_s`` is None (no extrapolation). Memoized (a pure
    function, asked every MPC step)."""
    if correlation_s is None:
        return 1.0
    if not (horizon_s > 0 and correlation_s > 0):
        raise ValueError(f"horizon_s and correlation_s must be > 0, got {horizon_s!r}, {correlation_s!r}")
    return float(1.0 / np.sqrt(-np.expm1(-2.0 * horizon_s / correlation_s)))


@functools.lru_cache(maxsize=64)
def z_quantile(p: float) -> float:
    """``z_{1-p}``: the standard normal quantile a one-sided probability ``p`` needs.

    Memoized (a pure function of ``p``, asked twice per MPC step): ``scipy.stats.norm.ppf``
    costs ~0.13 ms a call, which was ~20 % of a 60-s closed-loop run's time."""
    return float(norm.ppf(1.0 - p))


@dataclass
class NzSpread:
    """Online per-stage spread of the closed-loop nz prediction error (module docstring).

    The last ``N`` plans are kept in a ring buffer (:attr:`plans_nz` row ``c mod N`` holds
    the plan of push ``c``), so that :meth:`observe` gathers the ``N`` predictions it
    compares with (plan made ``j`` steps ago, stage ``j``) in one indexing operation and
    updates every stage with one elementwise expression: the same IEEE operations, in the
    same order per stage, as the plain loop (``tests/test_mpc_backoff.py`` pins it bit for
    bit), at a fifth of its cost (it runs every step).

    Attributes:
        var: ``E[e_k²]`` per stage ``k = 1..N`` [g²].
        alpha: EWMA weight per sample (``Ts / window``).
        samples: updates per stage so far.
        var_s: ``E[(nz_hat - nz_s)²]`` on settled samples [g²] (diagnostic, not used).
        plans_nz: ``(N, N + 1)`` the last ``N`` plans' predicted nz (absolute [g]), ring.
        plans_nu: ``(N,)`` the ν each was planned for (``nan``: fallback, skipped).
        plans_nz_s: ``(N,)`` their artificial reference's nz [g].
        count: plans pushed so far.
        run, run_nu: the newest plans' common finite ν and how many in a row had it (the
            settled test without an array pass).
        skipped: observations not made because the current nz estimate was not finite
            (e.g. a NaN gust forecast: one NaN would have made every later back-off NaN;
            the MPC step skips it and counts it here, its documented fallback).
    """

    var: Array
    alpha: float
    samples: Array = field(default_factory=lambda: np.zeros(0))
    var_s: float = 0.0
    plans_nz: Array = field(default_factory=lambda: np.zeros((0, 1)))
    plans_nu: Array = field(default_factory=lambda: np.zeros(0))
    plans_nz_s: Array = field(default_factory=lambda: np.zeros(0))
    count: int = 0
    run: int = 0
    run_nu: float = math.nan
    skipped: int = 0

    def __post_init__(self) -> None:
        N = len(self.var)
        if self.plans_nz.shape != (N, N + 1):
            self.plans_nz = np.full((N, N + 1), np.nan)
            self.plans_nu = np.full(N, np.nan)
            self.plans_nz_s = np.full(N, np.nan)
        if self.samples.shape != (N,):
            self.samples = np.zeros(N)
        j = np.arange(1, N + 1)
        # _rows[c mod N][j - 1]: the ring row of the plan made j steps before push count c
        self._rows = (np.arange(N)[:, None] - j[None, :]) % max(N, 1)
        self._flat = self._rows * (N + 1) + j[None, :]  # the same entries of plans_nz.ravel()

    @classmethod
    def new(cls, horizon: int, prior_g: float, ts: float, window_s: float) -> NzSpread:
        return cls(
            var=np.full(horizon, prior_g**2),
            alpha=min(1.0, ts / window_s),
            samples=np.zeros(horizon),
            var_s=prior_g**2,
        )

    @property
    def sigma(self) -> Array:
        """``σ_k`` [g], ``k = 1..N``."""
        return np.sqrt(self.var)

    @property
    def sigma_steady(self) -> float:
        """``sqrt(var_s)`` [g] (diagnostic: it under-covers, module docstring)."""
        return float(np.sqrt(self.var_s))

    @property
    def history(self) -> list[tuple[float, Array]]:
        """The kept plans as ``(ν, predicted nz)``, oldest first (copies)."""
        N = len(self.var)
        k = min(self.count, N)
        return [
            (float(self.plans_nu[c % N]), self.plans_nz[c % N].copy())
            for c in range(self.count - k, self.count)
        ]

    @property
    def nz_s_history(self) -> list[float]:
        """The kept plans' steady nz [g], oldest first."""
        N = len(self.var)
        k = min(self.count, N)
        return [float(self.plans_nz_s[c % N]) for c in range(self.count - k, self.count)]

    def observe(self, nz_now_g: float, nu_g: float) -> None:
        """Update with the current nz estimate against the plans made ``k`` steps ago.

        Per stage ``j`` whose plan (made ``j`` steps ago) was for this finite ν:
        ``e = nz_now - nz_plan[j]``, ``var[j-1] <- var[j-1] + α (e² - var[j-1])``; once the
        last ``N`` plans all had this ν (settled), the same update of :attr:`var_s` with
        ``e = nz_now - nz_s`` of the newest plan."""
        N = len(self.var)
        k = min(self.count, N)
        if k == 0:
            return
        a = self.alpha
        c = self.count % N
        if self.run >= N and self.run_nu == nu_g:  # settled (the common case): every stage
            settled = True
            e = nz_now_g - self.plans_nz.take(self._flat[c])
            v = self.var
            self.var[:] = v + a * (e * e - v)
            self.samples += 1.0
        else:
            rows = self._rows[c]
            nu_p = self.plans_nu[rows]  # the ν of the plans made 1..N steps ago
            same = nu_p == nu_g
            settled = k == N and bool(same.all())
            ok = same & np.isfinite(nu_p)
            ok[k:] = False  # no plan that old yet
            if ok.any():
                idx = np.flatnonzero(ok)
                e = nz_now_g - self.plans_nz.take(self._flat[c][idx])
                v = self.var[idx]
                self.var[idx] = v + a * (e * e - v)
                self.samples[idx] += 1.0
        if settled:  # settled on this reference: the steady spread
            e_s = nz_now_g - float(self.plans_nz_s[(self.count - 1) % N])
            if math.isfinite(e_s):
                self.var_s += a * (e_s * e_s - self.var_s)

    def push(self, nu_g: float, nz_plan_g: Array, nz_s_g: float = float("nan")) -> None:
        """Remember this step's plan and its steady nz (``nu_g = nan`` for a fallback)."""
        N = len(self.var)
        if N == 0:
            return
        i = self.count % N
        self.plans_nz[i] = nz_plan_g
        self.plans_nu[i] = nu_g
        self.plans_nz_s[i] = nz_s_g
        self.count += 1
        nu = float(nu_g)
        if not math.isfinite(nu):
            self.run = 0
        elif self.run and nu == self.run_nu:
            self.run += 1
        else:
            self.run, self.run_nu = 1, nu
