"""Fault detection (FD) of elevator jamming: residual evaluation and decision logic.

Paper, Section 3.3. The residual ``e_δi = δ_i^m - δ_i^p`` [deg] of each surface (measured
position minus the nominal elevator model's one-step prediction, computed by the
estimator, *not* here) is evaluated by its sliding-window RMS

    J_i(t) = sqrt( (1/N_eval) * sum_{k=t-N_eval+1}^{t} e_δi(k)^2 )          (4)

and compared with a per-surface threshold (5): ``J_i > J_i^th`` flags a jam on ``i``. The
redundancy check of Section 3.3 (numbers in Section 5: ``J_i >= 4 J_j``) also flags ``i``
when its residual stands out against the healthy surfaces of the *other* symmetric pair.

This module is a controller component: pure numpy, no plant, no solver. The detector's
state (the window of the last ``N_eval`` residuals) is an explicit, inspectable
:class:`FDState`.

Order of use in one controller step of ``Ts = 0.04 s`` (the closed loop wires it)::

    fd_out = detector.update(residual_deg, supervised=previous_decision.under_supervision)
    decision = supervisor.step(t, fd_out, measured_delta_deg)
    for i in np.flatnonzero(decision.clear_fd_window):
        detector.clear(i)

The ``supervised`` mask therefore lags the supervisor by one step; that is deliberate
(the supervisor needs this step's FD output to decide this step's mode).

Units: residuals, ``J`` and thresholds in degrees (of surface deflection; ``J`` is an RMS
in deg); time in samples of ``Ts`` unless stated.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import CONTROL_PERIOD_S, INNER, OUTER, SURFACES, surface_index
from ftmpc import _kernels
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.mismatch_id import MismatchBank, MismatchIdConfig, PairMismatchIdentifier

_K = _kernels.load("fd")
"""The compiled ``update`` (``ftmpc/_kernels/fd.pyx``, issue 10), or None: the Python path."""

N_SURFACES: Final[int] = len(SURFACES)

# The pair each surface belongs to, as indices into SURFACES: the redundancy check compares
# a surface with the healthy surfaces of the *other* pair only (see FaultDetectionConfig).
_INNER_IDX: Final[tuple[int, ...]] = tuple(surface_index(s) for s in INNER)
_OUTER_IDX: Final[tuple[int, ...]] = tuple(surface_index(s) for s in OUTER)
_SQRT2: Final[float] = math.sqrt(2.0)
_NAN4: Final[tuple[float, ...]] = (math.nan,) * N_SURFACES
_object_new = object.__new__
OTHER_PAIR: Final[tuple[tuple[int, ...], ...]] = tuple(
    _OUTER_IDX if i in _INNER_IDX else _INNER_IDX for i in range(N_SURFACES)
)
"""``OTHER_PAIR[i]``: indices of the redundancy comparators of surface ``i`` (other pair)."""

DEFAULT_N_EVAL: Final[int] = 10
"""Default RMS window N_eval [samples] = 0.4 s at Ts = 0.04 s (see FaultDetectionConfig)."""

PLACEHOLDER_THRESHOLDS_DEG: Final[tuple[float, float, float, float]] = (0.05, 0.05, 0.05, 0.05)
"""Placeholder thresholds [deg RMS], li, ri, lo, ro. NOT calibrated: to be replaced by
:func:`calibrate_thresholds` on fault-free JSBSim runs. 0.05 deg is the order of magnitude
of the prototype of NOTES-diagnosis.md. (The paper's 0.40 / 0.65 are in RECONFIGURE units.)"""

MIN_THRESHOLD_DEG: Final[float] = 0.02
"""Default floor of :func:`calibrate_thresholds` [deg RMS] (see there)."""

DEFAULT_CUSUM_SIGMA_DEG: Final[tuple[float, float, float, float]] = (0.02, 0.02, 0.02, 0.02)
"""Default normalization σ of the sequential test [deg], li, ri, lo, ro: the std of the
position-sensor noise (campaign_200's 0.02 deg; ``ftmpc.controller`` sets it from the
scenario's sensor, never below this design value)."""

DEFAULT_CUSUM_GATE_DEG: Final[float] = 0.05
"""Default gate of the sequential test [deg]: it runs on a pair only while the model's
own pair difference (the response to different commands) has stayed within this for a
window (see FaultDetector._cusum)."""

SEQUENTIAL_BUDGET_PER_HOUR: Final[float] = 0.01
"""False-alarm budget of the two sequential tests together [1/h] (the pair test and the
pair-mean test; one false alarm in 100 flight hours). Test (5)'s thresholds have their
own budget of the same size (:data:`DEFAULT_FALSE_ALARM_BUDGET_PER_HOUR`, the calibrated
file; they are also the bar of the stuck/stall-load decision)."""

PAIR_TEST_BUDGET_PER_HOUR: Final[float] = 0.005
"""The pair test's share of :data:`SEQUENTIAL_BUDGET_PER_HOUR` [1/h]: half.
:func:`budget_split` derives the split that minimizes the two tests' summed relative
delays (``ln D₁ + ln D₂`` at their design offsets): 0.515-0.517 of the budget to the pair
test, because a factor of budget buys the two tests almost the same relative delay
(``d ln D / d ln B = -1/(2 k b)``: 1/17.7 for the pair test, 1/18.8 for the pair-mean test).
The even split is 6e-5 off that optimum in ``ln D₁ + ln D₂`` (0.006 % of delay), and
simpler to audit. Until session 6 the pair test's h came from a Gumbel fit at the
*whole* budget (so it alone spent ~0.0097/h by its own law) and the pair-mean test got
what Siegmund's law said was left: 0.012/h together."""

MEAN_TEST_BUDGET_PER_HOUR: Final[float] = SEQUENTIAL_BUDGET_PER_HOUR - PAIR_TEST_BUDGET_PER_HOUR
"""The pair-mean test's share of :data:`SEQUENTIAL_BUDGET_PER_HOUR` [1/h]: 0.005."""

DEFAULT_CUSUM_DRIFT: Final[float] = 0.578
"""Default drift k of the sequential test [σ per sample]: ``cusum_design(0.005)`` (the
pair test's share :data:`PAIR_TEST_BUDGET_PER_HOUR`, the smallest offset worth detecting
in 1 s: μ₁ = 1.155 σ), rounded (0.565 at the whole 0.01/h until session 6)."""

DEFAULT_CUSUM_THRESHOLD: Final[tuple[float, float, float, float]] = (14.6, 14.6, 14.6, 14.6)
"""Default threshold h of the sequential test [σ], li, ri, lo, ro: the larger of Siegmund's
h at the pair test's share (14.14: ARL0 of 800 h per one-sided statistic at k = 0.578)
and the calibration check (:data:`CUSUM_CALIBRATION`: 14.59, the share's quantile of a
Gumbel law fitted to the per-pair-run peaks on the fault-free calibration set), rounded
up to 0.1. At h = 14.6 the test spends 0.00292/h by Siegmund's law and 0.00495/h by the
fitted Gumbel law: within its share by both (``examples/false_alarm_budget.md``)."""

CUSUM_CALIBRATION: Final[dict[str, float]] = {
    "runs": 70,
    "pair_runs": 140,
    "drift": 0.578,
    "peak_max": 8.72,
    "peak_median": 5.60,
    "gumbel_loc": 5.293,
    "gumbel_scale": 0.9219,
    "p_run_per_pair": 0.005 * 60.0 / 3600.0 / 2.0,
    "budget_quantile": 14.59,
    "siegmund_h": 14.14,
    "holdout_runs": 30,
    "holdout_peak_max": 8.22,
}
"""The calibration check of the sequential test's threshold (session 7,
``examples/mean_test_calibration.py`` -> ``examples/false_alarm_budget.md``): its statistic
replayed (:func:`pair_cusum_peaks`: it depends on no threshold, so the replay is exact; the
default controller's σ = 0.02 deg, whitening filter and gate, k = 0.578) on the 70
fault-free JSBSim runs of the calibration set of ``examples/campaign_calibration.toml``
(the indices ``holdout_split(spec, 100, 0.3)`` does not hold out; its held-out 30 and the
validation/soak cases unused; 60 s, light turbulence, the manoeuvre scaled 0.5-1.4x,
0.02-deg position noise). A Gumbel law fitted to the 140 per-pair-run peaks puts the
share's quantile (``p = 0.005/h x 60 s / 3600 / 2 pairs``) at 14.59, above Siegmund's
14.14 for the white-noise law. Held out: 30 runs, peaks max 8.22, none above h."""


class FDInputError(FtmpcError, ValueError):
    """A residual or mask passed to the detector has the wrong shape or is not finite."""


class FlagReason(StrEnum):
    """Why a surface is flagged this step (paper, Section 3.3)."""

    THRESHOLD = "threshold"
    """Test (5): ``J_i > J_i^th``."""
    REDUNDANCY = "redundancy"
    """Redundancy check: ``J_i >= ratio * J_j`` for every healthy ``j`` of the other pair."""
    PARTNER = "partner"
    """Partner check (issue 8): the RMS of ``(e_i - e_partner)/sqrt(2)`` over the window
    passes the noise floor and ``J_i² - J_partner² >= D²`` (see FaultDetector._partner)."""
    CUSUM = "cusum"
    """Sequential test (issue 8): a one-sided CUSUM of the pair's normalized position
    difference passed its threshold and the divergence is attributable to this surface
    (see FaultDetectionConfig.cusum_check)."""
    MEAN = "mean"
    """Mismatch-corrected pair-mean test (issue 8): a one-sided CUSUM of the pair's mean
    simulation error minus the on-line identified actuator mismatch passed its threshold
    and this surface carries at least half of it (see FaultDetectionConfig.mean_check)."""


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _finite_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return out


MEAN_CHECK: Final[bool] = True
"""The default controller runs the mismatch-corrected pair-mean test (issue 8, session 6:
:attr:`FaultDetectionConfig.mean_check`, the actuator mismatch
identified on line by :mod:`ftmpc.mismatch_id`): it sees a symmetric pair jamming
together, which the pair difference cannot. Evidence: docs/detection_floor.md. The
:class:`~ftmpc.FaultDetectionConfig` default stays off (the test needs the designed whitening
filter, ``cusum_observer``)."""

REDUNDANCY_CHECK: Final[str] = "noiseless"
"""The default controller's policy for the redundancy check of Section 3.3
(:attr:`FaultDetectionConfig.redundancy_check`, set by ``ftmpc.controller._apply_design``
from ``ControllerConfig.redundancy_check``): ``"noiseless"`` = on only when the position
sensor the design assumes has no noise (the paper's world); ``True`` / ``False`` force it.

Evidence (session 7, README issue 8). The check compares surfaces of *different* pairs,
whose commands differ by design, so it has no fault-free law and no designed margin:
over 379 fault-free noisy seeds its closest approach was 0.98 of its bar (seed 5202,
``examples/false_alarm_scan.py``), 6 runs above 0.8. With sensor noise it adds nothing the
pair test, the partner check and the pair-mean test do not give: of the 787 engaged
faulted surfaces of the validation (session-6 main) it made 31 first detections, and with
it off the same 26 cases re-run give 29 of them in the same step by another test, 2 later
by 0.04 s and 0.12 s (cases 299 lo, 371 li), none missed, every diagnosis the same. In
the noiseless paper scenarios it is the fastest test: inner-pair jam detected at +0.31 s
with it, +0.51 s without (pair-mean test), past the 0.5-s target. Hence on without noise,
off with noise."""

REDUNDANCY_POLICIES: Final[tuple[object, ...]] = (True, False, "noiseless")
"""The values ``ControllerConfig.redundancy_check`` (and the campaign key) accept."""


DEFAULT_MEAN_DRIFT: Final[float] = 1.0
"""Default drift k of the mismatch-corrected pair-mean test [σ_w per sample]: k = μ₁/2 for
a design offset μ₁ = 2 σ_w (0.028 deg of pair-mean offset at 0.02-deg sensor noise), about
a quarter of the smallest symmetric stall-load burst of the validation's tail (0.12 deg,
case 27, 8.5 σ_w, docs/detection_floor.md); a burst of 8.5 σ_w then needs 1.2 samples on
average (Siegmund). A robustness choice, not derived from a delay target like the pair
test's k = 0.578 (:func:`cusum_design`): the larger drift makes the statistic leak back to
0 faster (it grows only on samples with z > 1, 16 % of fault-free samples), which keeps it
less sensitive to the tails of an imperfect mismatch prediction, at the price of slower
detection of offsets below 2 σ_w."""

DEFAULT_MEAN_THRESHOLD: Final[tuple[float, float]] = (8.3, 8.3)
"""Default threshold h of the mismatch-corrected pair-mean test per pair [σ_w]: the larger
of Siegmund's h at this test's share (:data:`MEAN_TEST_BUDGET_PER_HOUR`, 0.005/h: ARL0 =
7.2e7 samples per one-sided statistic, h = 8.23 at k = 1, :func:`siegmund_arl`) and the
calibration check (:data:`MEAN_CALIBRATION`: 8.09, the same kind of law as the pair
test's: a Gumbel fit to the per-pair-run peaks on the calibration set), rounded up to
0.1. The same h as in session 6 (8.26 at the share Siegmund's law said the pair test left),
now from a stated split: at h = 8.3 the test spends 0.00432/h by Siegmund's law and
0.00322/h by its fitted Gumbel law; with the pair test the two spend at most
0.00495 + 0.00432 = 0.0093/h, each by its own larger law (``examples/false_alarm_budget.md``).

The threshold is a fixed point: the identification freezes while either sequential
statistic is above half its h (:meth:`FaultDetector._mean_test`), so the peaks depend on
h; they are replayed with the detector as shipped (:func:`pair_mean_peaks`) at the
candidate h. The session-6 replay put every threshold at 1e300 and with it the freeze;
re-measured on the same runs, the replay without the freeze gave the *higher* quantile,
8.10 against 8.09 (fault-free, the statistic passes h/2 = 4.15 in few runs, peaks median
3.41): a difference of +0.01 at the noise of the fit, not the low bias session 6
expected from the mechanism."""

MEAN_CALIBRATION: Final[dict[str, float]] = {
    "runs": 70,
    "pair_runs": 140,
    "peak_median": 3.41,
    "peak_max": 5.58,
    "gumbel_loc": 3.210,
    "gumbel_scale": 0.4835,
    "p_run_per_pair": 0.005 * 60.0 / 3600.0 / 2.0,
    "budget_quantile": 8.09,
    "siegmund_h": 8.23,
    "holdout_runs": 30,
    "holdout_peak_max": 5.16,
}
"""The calibration check of the pair-mean test's threshold (session 7,
``examples/mean_test_calibration.py``): the statistic replayed with the default
controller's detector as shipped (:func:`pair_mean_peaks`: σ = 0.02 deg, k = 1, the on-line
identification from a zero prior, its freeze at h/2 of both sequential tests with the
shipped h = 14.6 / 8.3) on the 70 fault-free runs of the calibration set of
``examples/campaign_calibration.toml`` (the indices ``holdout_split(spec, 100, 0.3)`` does
not hold out); a Gumbel law fitted to the 140 per-pair-run peaks puts the share's quantile
(``p = 0.005/h x 60 s / 3600 / 2 pairs``) at 8.09, below Siegmund's 8.23. Held out: 30
runs, peaks max 5.16, none above h."""

MEAN_ATTRIBUTION_SIGMA: Final[float] = 3.0
"""Significance [σ] of the pair-mean test's "one surface" attribution
(FaultDetector._mean_test, session 7): the leading surface alone only if its sum over its
own excursion exceeds the partner's by >= 3 σ of their difference (a symmetric jam
attributed to one surface first: 0.13 % per look)."""

MEAN_ATTRIBUTION_PARTNER_SIGMA: Final[float] = 3.5
"""Significance [σ] of the pair-mean test's "both surfaces" attribution: the partner is
flagged too only if its own sum over the leading surface's excursion is >= 3.5 sqrt(n).
An unselected look at 3 σ errs 0.13 % of the time, but the alarm selects its instant: it
comes early when the partner's noise pushed the pair statistic, and then the partner's sum
is biased up. Scripted white-noise design runs (600 single-surface jams of 2-4 σ, onsets
2-6 s; 300 symmetric jams of 0.9-2.5 σ per surface; seeds 0-599 / 10000-10299, not those of
the tests): at 3 σ the healthy partner was flagged in 2/600, at 3.5 and 4 σ in 0/600;
symmetric jams flagged both at once in 294/300 at every bar, mean delay 8.5 / 9.0 / 10.1
samples (3 / 3.5 / 4 σ; the stricter bar waits for the partner's evidence): 3.5 σ
(2.3e-4 per unselected look)."""

DEFAULT_MEAN_FREEZE_SIGMA: Final[float] = 4.0
"""Default outlier gate of the identification [σ] (FaultDetectionConfig.mean_freeze_sigma)."""


@dataclass(frozen=True)
class FaultDetectionConfig:
    """Settings of the FD module (paper, Section 3.3, eqs. (4)-(5)), validated on construction.

    Attributes:
        n_eval: length N_eval of the RMS window (4) [samples of Ts = 0.04 s]. The paper
            picks it "according to the slowest mode of the actuators": the slowest mode of
            our nominal actuator model is the outer position loop, k = 0.9 * 18 = 16.2 1/s
            (``aircraft.parameters.MODEL_ACTUATORS``), time constant ~1/16 s = 0.06 s; the
            servo valves (zeta*wn >= 20 1/s) are faster. A jam needs a few of these time
            constants to show in the residual, so the default window is 10 samples = 0.4 s
            (~6 time constants). It must be clearly shorter than the probe time
            tau = 20 samples of the supervisor (NOTES-diagnosis.md: with tau <= N_eval the
            window still holds the pre-probe residual at the diagnosis instant; the
            supervisor also has the window cleared when the probe starts);
            :func:`ftmpc.supervisor.check_timing` enforces ``n_eval <= n_probe_steps``.
        thresholds_deg: ``J_i^th`` per surface, li, ri, lo, ro [deg RMS]. Defaults are
            placeholders (:data:`PLACEHOLDER_THRESHOLDS_DEG`) until calibrated with
            :func:`calibrate_thresholds`.
        redundancy_check: apply the redundancy check of Section 3.3 besides test (5).
        redundancy_ratio: the ratio of the check (paper, Section 5: 4) [-]; must be > 1.
        redundancy_floor_deg: the check also needs ``J_i >= floor`` [deg RMS], so that
            residuals at noise level (or exactly zero comparators in noise-free runs)
            cannot trigger it. Default 0.025 deg (half the placeholder threshold); must be
            > 0 and should be re-chosen together with the thresholds.
        sign_from_window_mean: if False (paper, Section 4.2), :attr:`FDOutput.residual_sign`
            is the sign of ``e_δi`` at this step; if True, the sign of the window's mean
            residual (a noise-robust alternative). A sample of exactly 0 falls back to the
            newest nonzero sample in the window.
        partner_check: issue 8, off by default (not in the paper). The two surfaces of a
            symmetric pair get the same commands and have the same actuator (plant and
            model), so in fault-free flight their residuals differ only by the sensor
            noise, whatever the manoeuvre, gusts or model mismatch: the RMS ``D`` of
            ``(e_i - e_p)/sqrt(2)`` over the window has the noise law of one residual.
            ``D >= redundancy_floor_deg`` (the noise floor) flags one of the two: a jam of
            one surface of a pair shows against its partner long before its J clears a
            threshold sized for turbulent mismatch. Off while either is under supervision
            or not ready; blind to a symmetric pair fault (the other tests cover it).
            Of the two, the one with the larger J, once the divergence is attributable to
            it (``J_i² - J_p² >= D²``: see :meth:`FaultDetector._partner`).
        redundancy_min_comparators: the redundancy check needs at least this many healthy,
            ready comparators in the other pair (1 or 2; paper: all ``j != i``, i.e. 1 would
            do). Issue 8 ships 2 (``ftmpc.controller``): with one outer surface pinned the
            bar ``ratio * J_j`` rests on one noisy J instead of the max of two, and the
            validation campaign's false alarms included both inner surfaces flagged together
            against the one remaining outer comparator (the survivor of a pinned pair moves
            differently from the inner pair, so the scale-free ratio has no fault-free
            law there). With fewer comparators the check is off; test (5) and the partner
            check still run.
        cusum_check: issue 8, the sequential test beside the paper's RMS test, off by
            default here (``ftmpc.controller`` turns it on: ``CUSUM_CHECK``). Per
            symmetric pair, Page's one-sided CUSUMs of the pair's whitened residual
            difference (= measured position difference minus the model's response to a
            difference of the pair's commands), normalized by ``sqrt(2) σ``: white sensor
            noise in fault-free flight, whatever the manoeuvre, gusts or model mismatch,
            so its false-alarm rate follows from the noise law alone (:func:`cusum_design`).
            A jam of one surface shows as its partner's excursion into the jammed side.
            It only detects (reason ``cusum``, the side from the CUSUM that fired); the
            probe and the stuck / stall-load decision are the same as for the other
            tests. Blind to a symmetric pair fault (test (5) and the redundancy check
            cover it). Needs the measured positions (``FaultDetector.update(...,
            measured_deg=...)``). See :meth:`FaultDetector._cusum`.
        cusum_sigma_deg: σ, the position-sensor noise std per surface [deg] (default
            0.02; the controller sets it from the scenario's sensor, never below 0.02);
            equal within a pair (one statistic per pair).
        cusum_drift: k [σ per sample], >= 0 (default from :func:`cusum_design` at the
            pair test's share of the budget: 0.578).
        cusum_threshold: h per surface [σ], > 0, equal within a pair (default 14.6: the
            larger of Siegmund's 14.14 at the pair test's share, 0.005/h, and the
            calibration check :data:`CUSUM_CALIBRATION`, 14.59).
        cusum_observer: per pair (inner, outer) the nominal observer's Φ (row-major) and
            L, 12 numbers, for the whitening filter; None: the raw position difference
            (valid while the pair's commands are equal). The controller fills it in.
        cusum_gate_deg: the test runs on a pair only while the model's own pair
            difference has stayed within this for N_eval steps [deg] (default 0.05).
        mean_check: issue 8 (session 6), off by default here (``ftmpc.controller`` turns
            it on: ``MEAN_CHECK``). Per symmetric pair, Page's one-sided CUSUMs of the
            pair's *mean* simulation error minus the actuator mismatch identified on line
            (:mod:`ftmpc.mismatch_id`), normalized by its predicted std: white N(0, 1)
            in fault-free flight once the mismatch is predicted, so it sees what the pair
            difference cannot, a symmetric pair (or all four) jamming together. Needs
            ``cusum_observer`` (the whitening filter) and the commands
            (``FaultDetector.update(..., command_deg=...)``). See
            :meth:`FaultDetector._mean_test`; design of drift and threshold in
            :data:`DEFAULT_MEAN_DRIFT`, :data:`DEFAULT_MEAN_THRESHOLD`.
        mean_drift: k of that test [σ per sample], >= 0 (default 1).
        mean_threshold: h of that test per pair (inner, outer) [σ], > 0.
        mean_freeze_sigma: the identification skips a sample whose normalized innovation
            exceeds this [σ] (default 4: 6e-5 of fault-free samples), besides freezing
            while a statistic of the pair is above half its threshold, a surface of the
            pair is flagged, supervised or not ready.
        mismatch_id: settings of the identification (:class:`ftmpc.mismatch_id.MismatchIdConfig`).

    Note on the redundancy comparators: the paper (Section 5) writes ``J_i >= 4 J_j`` for all
    ``j != i``. Its faults are symmetric (Remark 9: both inner surfaces jam together), and a
    symmetric pair would mask itself in that test, so a surface is compared only with the
    healthy surfaces of the *other* pair (inner vs outer). "Healthy" = not under
    supervision (mask from the supervisor). With no healthy comparator the check is off.
    """

    n_eval: int = DEFAULT_N_EVAL
    thresholds_deg: tuple[float, float, float, float] = PLACEHOLDER_THRESHOLDS_DEG
    redundancy_check: bool = True
    redundancy_ratio: float = 4.0
    redundancy_floor_deg: float = 0.025
    sign_from_window_mean: bool = False
    partner_check: bool = False
    redundancy_min_comparators: int = 1
    cusum_check: bool = False
    cusum_sigma_deg: tuple[float, float, float, float] = DEFAULT_CUSUM_SIGMA_DEG
    cusum_drift: float = DEFAULT_CUSUM_DRIFT
    cusum_threshold: tuple[float, float, float, float] = DEFAULT_CUSUM_THRESHOLD
    cusum_observer: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    cusum_gate_deg: float = DEFAULT_CUSUM_GATE_DEG
    mean_check: bool = False
    mean_drift: float = DEFAULT_MEAN_DRIFT
    mean_threshold: tuple[float, float] = DEFAULT_MEAN_THRESHOLD
    mean_freeze_sigma: float = DEFAULT_MEAN_FREEZE_SIGMA
    mismatch_id: MismatchIdConfig = field(default_factory=MismatchIdConfig)

    def __post_init__(self) -> None:
        n_eval = _positive_int("FaultDetectionConfig.n_eval", self.n_eval)
        object.__setattr__(self, "n_eval", n_eval)
        th = self.thresholds_deg
        if isinstance(th, (str, bytes)) or not isinstance(th, Sequence) or len(th) != N_SURFACES:
            raise ConfigError(
                f"FaultDetectionConfig.thresholds_deg must be {N_SURFACES} numbers "
                f"({', '.join(SURFACES)}), got {th!r}"
            )
        values = tuple(
            _finite_float(f"FaultDetectionConfig.thresholds_deg[{s}]", v)
            for s, v in zip(SURFACES, th, strict=True)
        )
        for s, v in zip(SURFACES, values, strict=True):
            if v <= 0.0:
                raise ConfigError(f"FaultDetectionConfig.thresholds_deg[{s}] must be > 0, got {v}")
        object.__setattr__(self, "thresholds_deg", values)
        for name in ("redundancy_check", "sign_from_window_mean", "partner_check"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"FaultDetectionConfig.{name} must be a bool, got {getattr(self, name)!r}")
        ratio = _finite_float("FaultDetectionConfig.redundancy_ratio", self.redundancy_ratio)
        if ratio <= 1.0:
            raise ConfigError(
                f"FaultDetectionConfig.redundancy_ratio must be > 1 (with <= 1 the largest "
                f"residual always passes), got {ratio}"
            )
        object.__setattr__(self, "redundancy_ratio", ratio)
        floor = _finite_float("FaultDetectionConfig.redundancy_floor_deg", self.redundancy_floor_deg)
        if floor <= 0.0:
            raise ConfigError(f"FaultDetectionConfig.redundancy_floor_deg must be > 0, got {floor}")
        object.__setattr__(self, "redundancy_floor_deg", floor)
        m = _positive_int("FaultDetectionConfig.redundancy_min_comparators", self.redundancy_min_comparators)
        if m > 2:
            raise ConfigError(
                f"FaultDetectionConfig.redundancy_min_comparators must be 1 or 2 (the other pair "
                f"has two surfaces), got {m}"
            )
        object.__setattr__(self, "redundancy_min_comparators", m)
        if not isinstance(self.cusum_check, bool):
            raise ConfigError(f"FaultDetectionConfig.cusum_check must be a bool, got {self.cusum_check!r}")
        for name in ("cusum_sigma_deg", "cusum_threshold"):
            v = getattr(self, name)
            if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) != N_SURFACES:
                raise ConfigError(f"FaultDetectionConfig.{name} must be {N_SURFACES} numbers, got {v!r}")
            vals = tuple(
                _finite_float(f"FaultDetectionConfig.{name}[{x}]", y)
                for x, y in zip(SURFACES, v, strict=True)
            )
            if min(vals) <= 0.0:
                raise ConfigError(f"FaultDetectionConfig.{name} must be > 0, got {vals}")
            if vals[0] != vals[1] or vals[2] != vals[3]:  # one statistic per pair reads [a]
                raise ConfigError(
                    f"FaultDetectionConfig.{name}: the sequential test runs per pair, so both "
                    f"surfaces of a pair need the same value (li = ri, lo = ro), got {vals}"
                )
            object.__setattr__(self, name, vals)
        k = _finite_float("FaultDetectionConfig.cusum_drift", self.cusum_drift)
        if k < 0.0:
            raise ConfigError(f"FaultDetectionConfig.cusum_drift must be >= 0, got {k}")
        object.__setattr__(self, "cusum_drift", k)
        obs = self.cusum_observer
        if obs is not None:
            if isinstance(obs, (str, bytes)) or not isinstance(obs, Sequence) or len(obs) != 2:
                raise ConfigError(
                    "FaultDetectionConfig.cusum_observer must be None or, per pair (inner, outer), "
                    f"12 numbers (Φ row-major, then L), got {obs!r}"
                )
            rows = []
            for q, row in enumerate(obs):
                if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) != 12:
                    raise ConfigError(
                        f"FaultDetectionConfig.cusum_observer[{q}] must be 12 numbers, got {row!r}"
                    )
                rows.append(tuple(_finite_float(f"FaultDetectionConfig.cusum_observer[{q}]", v) for v in row))
            object.__setattr__(self, "cusum_observer", (rows[0], rows[1]))
        gate = _finite_float("FaultDetectionConfig.cusum_gate_deg", self.cusum_gate_deg)
        if gate <= 0.0:
            raise ConfigError(f"FaultDetectionConfig.cusum_gate_deg must be > 0, got {gate}")
        object.__setattr__(self, "cusum_gate_deg", gate)
        if not isinstance(self.mean_check, bool):
            raise ConfigError(f"FaultDetectionConfig.mean_check must be a bool, got {self.mean_check!r}")
        md = _finite_float("FaultDetectionConfig.mean_drift", self.mean_drift)
        if md < 0.0:
            raise ConfigError(f"FaultDetectionConfig.mean_drift must be >= 0, got {md}")
        object.__setattr__(self, "mean_drift", md)
        mt = self.mean_threshold
        if isinstance(mt, (str, bytes)) or not isinstance(mt, Sequence) or len(mt) != 2:
            raise ConfigError(
                f"FaultDetectionConfig.mean_threshold must be 2 numbers (inner, outer pair), got {mt!r}"
            )
        mtv = tuple(_finite_float(f"FaultDetectionConfig.mean_threshold[{q}]", v) for q, v in enumerate(mt))
        if min(mtv) <= 0.0:
            raise ConfigError(f"FaultDetectionConfig.mean_threshold must be > 0, got {mtv}")
        object.__setattr__(self, "mean_threshold", (mtv[0], mtv[1]))
        fz = _finite_float("FaultDetectionConfig.mean_freeze_sigma", self.mean_freeze_sigma)
        if fz <= 0.0:
            raise ConfigError(f"FaultDetectionConfig.mean_freeze_sigma must be > 0, got {fz}")
        object.__setattr__(self, "mean_freeze_sigma", fz)
        if isinstance(self.mismatch_id, Mapping):  # from_mapping / to_mapping round trip
            from ftmpc.config import from_mapping

            object.__setattr__(
                self,
                "mismatch_id",
                from_mapping(MismatchIdConfig, self.mismatch_id, where="FaultDetectionConfig.mismatch_id"),
            )
        if not isinstance(self.mismatch_id, MismatchIdConfig):
            raise ConfigError(
                f"FaultDetectionConfig.mismatch_id must be a MismatchIdConfig, got {self.mismatch_id!r}"
            )
        if abs(self.mismatch_id.ts_s - CONTROL_PERIOD_S) > 1e-12:
            raise ConfigError(
                f"FaultDetectionConfig.mismatch_id.ts_s must be the control period {CONTROL_PERIOD_S}, "
                f"got {self.mismatch_id.ts_s}"
            )

    @property
    def window_s(self) -> float:
        """Length of the RMS window [s]."""
        return self.n_eval * CONTROL_PERIOD_S

    @property
    def thresholds(self) -> NDArray[np.float64]:
        """``thresholds_deg`` as an array of shape (4,) [deg RMS]."""
        return np.array(self.thresholds_deg, dtype=float)


@dataclass(frozen=True, eq=False)
class FDOutput:
    """What the FD module reports for one step (paper, Section 3.3 and 4.1).

    Attributes:
        residual_rms: J_i of eq. (4), shape (4,) [deg RMS].
        thresholds_deg: J_i^th used, shape (4,) [deg RMS] (the supervisor's diagnosis of
            Section 4.3 compares ``residual_rms`` with these, so both use one source).
        flagged: jam flagged on surface i this step, shape (4,) bool.
        reasons: per surface the :class:`FlagReason` of the flag, or None if not flagged
            (``THRESHOLD`` wins when both tests fire).
        residual_sign: sign of ``e_δi`` (-1, 0, +1), shape (4,) int: the sign the supervisor
            reads at the detection instant (Section 4.2); see
            :attr:`FaultDetectionConfig.sign_from_window_mean` (with the partner check on,
            a surface flagged alone in its pair takes the sign of the window mean of its
            residual minus its partner's).
        residual_deg: the residual ``e_δi`` fed in this step, shape (4,) [deg].
        redundancy_bar_deg: per surface the J the redundancy check asked for this step,
            ``max(floor, ratio * max_j J_j)`` over the healthy, ready comparators [deg RMS]
            (nan: no comparator); filled by :class:`FaultDetector` only on a step with a
            flag (it is the ``threshold_deg`` of a ``reason=redundancy`` detection event;
            for ``reason=partner`` it is the floor).
        partner_statistic_deg: the partner check's ``D`` where it flagged (else nan).
        cusum_statistic: the sequential test's statistic ``S`` [σ] where it flagged
            (else nan); its threshold is ``FaultDetectionConfig.cusum_threshold``.
    """

    residual_rms: NDArray[np.float64]
    thresholds_deg: NDArray[np.float64]
    flagged: NDArray[np.bool_]
    reasons: tuple[FlagReason | None, FlagReason | None, FlagReason | None, FlagReason | None]
    residual_sign: NDArray[np.int_]
    residual_deg: NDArray[np.float64]
    redundancy_bar_deg: tuple[float, ...] = (math.nan,) * N_SURFACES
    partner_statistic_deg: tuple[float, ...] = (math.nan,) * N_SURFACES
    cusum_statistic: tuple[float, ...] = (math.nan,) * N_SURFACES

    def __post_init__(self) -> None:
        for name in ("residual_rms", "thresholds_deg", "flagged", "residual_sign", "residual_deg"):
            arr: NDArray[np.generic] = np.array(getattr(self, name))
            if arr.shape != (N_SURFACES,):
                raise FDInputError(f"FDOutput.{name} must have shape (4,), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if len(self.reasons) != N_SURFACES:
            raise FDInputError(f"FDOutput.reasons must have 4 entries, got {len(self.reasons)}")

    @classmethod
    def _from_owned(
        cls,
        residual_rms: NDArray[np.float64],
        thresholds_deg: NDArray[np.float64],
        flagged: NDArray[np.bool_],
        reasons: tuple[FlagReason | None, FlagReason | None, FlagReason | None, FlagReason | None],
        residual_sign: NDArray[np.int_],
        residual_deg: NDArray[np.float64],
    ) -> FDOutput:
        """For :class:`FaultDetector`: arrays of shape (4,) that nothing else holds (or that
        are read-only already) are frozen in place instead of copied."""
        out = object.__new__(cls)
        for arr in (residual_rms, thresholds_deg, flagged, residual_sign, residual_deg):
            arr.setflags(write=False)
        # (= object.__setattr__ per field: a frozen dataclass's fields live in __dict__)
        out.__dict__.update(
            residual_rms=residual_rms,
            thresholds_deg=thresholds_deg,
            flagged=flagged,
            reasons=reasons,
            residual_sign=residual_sign,
            residual_deg=residual_deg,
            redundancy_bar_deg=_NAN4,
            partner_statistic_deg=_NAN4,
            cusum_statistic=_NAN4,
        )
        return out


@dataclass
class FDState:
    """The detector's state: the last ``n_eval`` residuals of each surface.

    Attributes:
        window: ring buffer of residuals, shape (n_eval, 4) [deg]; a cleared or not yet
            filled slot holds 0 (eq. (4) divides by N_eval, so a fresh window grows J
            gradually instead of overreacting to a single sample).
        next_row: the row the next residual is written to.
        n_updates: residuals received since construction.
        filled: per surface, real residuals in the window since construction or the last
            clear (capped at ``n_eval``), shape (4,) int. A surface decides (test (5), the
            redundancy check) and serves as a redundancy comparator only once its window is
            full (issue 8: every start-up false alarm of campaign_200 came from a
            zero-filled window; a cleared window reads low and would make the redundancy
            check flag the other pair against it).
        cusum: the sequential test's statistics ``[S⁺, S⁻]`` per symmetric pair (inner,
            outer) [-]: the one-sided CUSUMs of the normalized position difference
            ``(y_a - y_b) / (sqrt(2) σ)`` (a = li / lo) towards positive and negative
            values (FaultDetectionConfig.cusum_check); held at 0 while a surface of the
            pair is supervised or its window is not full.
        cusum_filter: per pair the state ``ε`` of the whitening filter [deg] (3 floats).
        cusum_quiet: per pair the steps since the model's own pair difference last left
            the gate (FaultDetectionConfig.cusum_gate_deg).
        cusum_sum_filter: per pair the whitening filter's state for the residual *sum*
            ``e_a + e_b`` [deg] (3 floats): it gives the commanded (model) position of the
            pair, ``C (m_a + m_b) / 2``, for the direction test of :meth:`FaultDetector._cusum`.
        cusum_prev: per pair the last ``[w, m]`` [deg] (NaN before the first step).
        cusum_corr: per pair ``[C⁺, C⁻]`` [deg²]: ``Σ Δw Δm`` over the current excursion of
            ``S⁺`` / ``S⁻`` (reset when the statistic returns to 0).
        mean_id: per pair the on-line mismatch identifier (FaultDetectionConfig.mean_check;
            None until the first step with it on).
        mean: per pair ``[S⁺, S⁻]`` of the mismatch-corrected pair-mean test [-].
        mean_acc: per pair 12 floats, per direction (``+``, then ``-``) and surface
            (``a``, then ``b``) ``[T, P, n]``: the surface's own one-sided CUSUM ``T`` of
            its normalized innovation, the partner's sum ``P`` over ``T``'s current
            excursion and that excursion's length ``n`` [samples] (attribution,
            :meth:`FaultDetector._mean_test`).
        mean_z: per pair the normalized pair-mean innovation ``z`` of the last step [-]
            (NaN while the test is held; telemetry).
        mean_hold: per surface the steps the pair-mean test stays held after the
            estimator's saturation rule last fired on it (``update(..., saturated=...)``).
        mean_filter: (property, a read-only copy) per surface the whitening filter's
            state ``ε`` [deg], shape (4, 3).
        mean_u: (property, a read-only copy) per surface the last ``n_taps + 1`` commands
            [deg], shape (4, n_taps + 1) (NaN until received; None until the first step
            with the test on).
    """

    window: NDArray[np.float64]
    next_row: int = 0
    n_updates: int = 0
    filled: NDArray[np.int_] = field(default_factory=lambda: np.zeros(N_SURFACES, dtype=int))
    cusum: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0], [0.0, 0.0]])
    cusum_filter: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    cusum_quiet: list[int] = field(default_factory=lambda: [0, 0])
    cusum_sum_filter: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    cusum_prev: list[list[float]] = field(
        default_factory=lambda: [[math.nan, math.nan], [math.nan, math.nan]]
    )
    cusum_corr: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0], [0.0, 0.0]])
    mean_id: list[PairMismatchIdentifier] | None = None
    mean: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0], [0.0, 0.0]])
    mean_acc: list[list[float]] = field(default_factory=lambda: [[0.0] * 12, [0.0] * 12])
    mean_z: list[float] = field(default_factory=lambda: [math.nan, math.nan])
    mean_hold: list[int] = field(default_factory=lambda: [0] * N_SURFACES)
    _mean_bank: MismatchBank | None = None
    _mean_eps: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0, 0.0] for _ in range(N_SURFACES)])
    _mean_u: list[list[float]] | None = None
    _mean_next: int = 0
    _mean_phi: list[list[float]] | None = None
    _mean_diff: list[list[float]] | None = None

    @property
    def mean_filter(self) -> NDArray[np.float64]:
        """Per surface the pair-mean test's whitening filter state ``ε`` [deg], shape (4, 3)
        (a read-only copy: the state is held as Python floats, issue 10)."""
        a = np.array(self._mean_eps)
        a.setflags(write=False)  # (a write to it would change nothing: raise instead)
        return a

    @property
    def mean_u(self) -> NDArray[np.float64] | None:
        """Per surface the last ``n_taps + 1`` commands [deg], oldest first, shape
        (4, n_taps + 1) (NaN until received; None until the first step with the test on; a
        read-only copy: the state is a ring of Python lists, issue 10)."""
        ring, k = self._mean_u, self._mean_next
        if ring is None:
            return None
        a = np.array(ring[k:] + ring[:k]).T.copy()
        a.setflags(write=False)  # (a write to it would change nothing: raise instead)
        return a

    def copy(self) -> FDState:
        """An independent copy."""
        bank = self._mean_bank
        if bank is not None and self.mean_id is bank.pairs:
            bank = bank.copy()
            ids: list[PairMismatchIdentifier] | None = bank.pairs
        else:
            bank = None
            ids = None if self.mean_id is None else [x.copy() for x in self.mean_id]
        return FDState(
            self.window.copy(),
            self.next_row,
            self.n_updates,
            self.filled.copy(),
            [list(self.cusum[0]), list(self.cusum[1])],
            [list(self.cusum_filter[0]), list(self.cusum_filter[1])],
            list(self.cusum_quiet),
            [list(self.cusum_sum_filter[0]), list(self.cusum_sum_filter[1])],
            [list(self.cusum_prev[0]), list(self.cusum_prev[1])],
            [list(self.cusum_corr[0]), list(self.cusum_corr[1])],
            ids,
            [list(self.mean[0]), list(self.mean[1])],
            [list(self.mean_acc[0]), list(self.mean_acc[1])],
            list(self.mean_z),
            list(self.mean_hold),
            bank,
            [list(r) for r in self._mean_eps],
            None if self._mean_u is None else [list(r) for r in self._mean_u],
            self._mean_next,
            None if self._mean_phi is None else [list(r) for r in self._mean_phi],
            None if self._mean_diff is None else [list(r) for r in self._mean_diff],
        )

    @property
    def ready(self) -> NDArray[np.bool_]:
        """Surfaces whose window holds ``n_eval`` real residuals, shape (4,) bool."""
        return self.filled >= self.window.shape[0]


_ZERO12: Final[tuple[float, ...]] = (0.0,) * 12


def _whiten(eps: Any, obs: Sequence[float], x: float) -> float:
    """One step of a pair's whitening filter (:meth:`FaultDetector._cusum`): returns
    ``x + C ε`` (C = [1, 0, 0]) and advances ``ε <- Φ (ε + L x)`` in place; ``obs`` is Φ
    row-major then L (``FaultDetectionConfig.cusum_observer``), ``eps`` 3 floats [deg].
    Shared by the pair difference, the pair sum and the per-surface pair-mean test."""
    e0, e1, e2 = float(eps[0]), float(eps[1]), float(eps[2])
    v0, v1, v2 = e0 + obs[9] * x, e1 + obs[10] * x, e2 + obs[11] * x
    eps[0] = obs[0] * v0 + obs[1] * v1 + obs[2] * v2
    eps[1] = obs[3] * v0 + obs[4] * v1 + obs[5] * v2
    eps[2] = obs[6] * v0 + obs[7] * v1 + obs[8] * v2
    return x + e0


def _whiten_pair(
    ea: list[float], eb: list[float], obs: Sequence[float], xa: float, xb: float
) -> tuple[float, float]:
    """:func:`_whiten` of two surfaces with the same filter (a pair's), in one call: the same
    operations in the same order on each (``eps`` lists of 3 floats, advanced in place)."""
    o0, o1, o2, o3, o4, o5, o6, o7, o8, l0, l1, l2 = obs
    a0, a1, a2 = ea
    v0, v1, v2 = a0 + l0 * xa, a1 + l1 * xa, a2 + l2 * xa
    ea[0] = o0 * v0 + o1 * v1 + o2 * v2
    ea[1] = o3 * v0 + o4 * v1 + o5 * v2
    ea[2] = o6 * v0 + o7 * v1 + o8 * v2
    b0, b1, b2 = eb
    v0, v1, v2 = b0 + l0 * xb, b1 + l1 * xb, b2 + l2 * xb
    eb[0] = o0 * v0 + o1 * v1 + o2 * v2
    eb[1] = o3 * v0 + o4 * v1 + o5 * v2
    eb[2] = o6 * v0 + o7 * v1 + o8 * v2
    return xa + a0, xb + b0


_SHAPE4: Final[tuple[int]] = (N_SURFACES,)
_KERNEL_REASONS: Final[tuple[FlagReason, ...]] = (
    FlagReason.THRESHOLD,
    FlagReason.REDUNDANCY,
    FlagReason.PARTNER,
    FlagReason.CUSUM,
    FlagReason.MEAN,
)
"""The reasons in the order of the compiled kernel's codes 1-5 (``ftmpc/_kernels/fd.pyx``)."""


def _check_shape(name: str, arr: NDArray[np.generic]) -> None:
    if arr.shape != (N_SURFACES,):
        raise FDInputError(f"{name} must have shape (4,) in order {SURFACES}, got {arr.shape}")


def _kernel_output(det: FaultDetector, res: tuple[Any, ...], e: NDArray[np.float64]) -> FDOutput:
    """The :class:`FDOutput` of a compiled step (``FDKernel.step``'s tuple ``(J, flagged,
    reasons, signs, any_flag, bars, stats, cus)``), as :meth:`FaultDetector._update_python`
    builds it; ``e`` is the step's own residual array. Both compiled paths use it."""
    J, flagged, reasons, signs, any_flag, bars, stats, cus = res
    # FDOutput._from_owned inlined (two call frames a step fewer, issue 10): the same
    # fields in the same order, the same five arrays frozen
    thr = det._thresholds if det._thresholds_of is det.config else det._shared_thresholds()
    J.setflags(write=False)
    thr.setflags(write=False)
    flagged.setflags(write=False)
    signs.setflags(write=False)
    e.setflags(write=False)
    if not any_flag:
        bars = stats = cus = _NAN4
    out = _object_new(FDOutput)
    out.__dict__.update(
        residual_rms=J, thresholds_deg=thr, flagged=flagged, reasons=reasons, residual_sign=signs,
        residual_deg=e, redundancy_bar_deg=bars, partner_statistic_deg=stats, cusum_statistic=cus,
    )  # fmt: skip
    return out


@dataclass
class FaultDetector:
    """FD module of Section 3.3 over an explicit :class:`FDState`.

    Args:
        config: the settings.

    Attributes:
        state: the window (starts all zero); inspect it, or ``state.copy()`` to snapshot.
    """

    config: FaultDetectionConfig = field(default_factory=FaultDetectionConfig)
    state: FDState = field(init=False)

    def __post_init__(self) -> None:
        if self.config.mean_check and self.config.cusum_observer is None:
            raise ConfigError(
                "FaultDetectionConfig.mean_check needs cusum_observer (the whitening filter): "
                "set it, or mean_check=False (ControllerConfig fills it in only with designed=True)"
            )
        self.state = FDState(window=np.zeros((self.config.n_eval, N_SURFACES)))
        self._thresholds_of: FaultDetectionConfig | None = None
        self._thresholds = self.config.thresholds
        self._wbuf: NDArray[np.float64] | None = None  # update's [window, window²] scratch
        self._kern: Any = None  # the compiled kernel's buffers (_update_compiled)

    def _shared_thresholds(self) -> NDArray[np.float64]:
        """``config.thresholds``, one read-only array shared by the outputs (per config)."""
        if self._thresholds_of is not self.config:
            self._thresholds = self.config.thresholds
            self._thresholds.setflags(write=False)
            self._thresholds_of = self.config
        return self._thresholds

    def reset(self) -> None:
        """Empty the window of every surface."""
        self.state = FDState(window=np.zeros((self.config.n_eval, N_SURFACES)))

    def clear(self, surface: int | str) -> None:
        """Empty the window of one surface (index or name), e.g. at probe start or after a
        declared stall-load end (NOTES-diagnosis.md: an old residual left in the window
        caused a spurious re-probe)."""
        i = surface_index(surface) if isinstance(surface, str) else int(surface)
        if not 0 <= i < N_SURFACES:
            raise FDInputError(f"surface index must be in 0..3, got {surface!r}")
        self.state.window[:, i] = 0.0
        self.state.filled[i] = 0
        q = 0 if i in _INNER_IDX else 1
        self.state.cusum[q][0] = self.state.cusum[q][1] = 0.0
        self.state.cusum_corr[q][0] = self.state.cusum_corr[q][1] = 0.0
        self.state.mean[q][0] = self.state.mean[q][1] = 0.0
        self.state.mean_acc[q][:] = [0.0] * 12

    def residual_rms(self) -> NDArray[np.float64]:
        """J_i of eq. (4) over the current window, shape (4,) [deg RMS]; no side effect,
        no flagging."""
        return rms_of_window(self.state.window)

    def update(
        self,
        residual_deg: ArrayLike,
        supervised: ArrayLike | None = None,
        measured_deg: ArrayLike | None = None,
        command_deg: ArrayLike | None = None,
        saturated: ArrayLike | None = None,
    ) -> FDOutput:
        """Push this step's residuals and evaluate (4)-(5) and the redundancy check.

        Args:
            residual_deg: ``e_δi = δ_i^m - δ_i^p`` per surface, shape (4,) [deg].
            supervised: surfaces currently under supervision (not in monitoring mode),
                shape (4,) bool; they are not used as redundancy comparators. Default:
                none.
            measured_deg: the measured surface positions ``δ_m`` of this step, shape (4,)
                [deg]; needed by the sequential test only (``cusum_check``).
            command_deg: the commands held over the last period (the ones the estimator
                received with this residual), shape (4,) [deg]; needed by the
                mismatch-corrected pair-mean test only (``mean_check``).
            saturated: surfaces the estimator's saturation rule reset this step (the
                measured position at a travel limit: ``EstimatorOutput.saturation_reset``),
                shape (4,) bool; the pair-mean test holds a pair for ``n_taps + 1`` steps
                after it fired on one of its surfaces (:meth:`_mean_test`). Default: none.

        Returns:
            the :class:`FDOutput` of this step.

        Raises:
            FDInputError: wrong shape, or a residual that is not finite.
        """
        if _K is not None:  # the controller's inputs, all in the compiled kernel (same bits)
            kern = self.__dict__.get("_kern")  # (= self._kernel(), without its call once made)
            out = (kern if kern is not None else self._kernel()).update(
                self, residual_deg, supervised, measured_deg, command_deg, saturated, _kernel_output
            )
            if out is not None:
                return out
        e = np.array(residual_deg, dtype=float)
        if e.shape != _SHAPE4:  # (the check inline: a call a step saved)
            _check_shape("residual_deg", e)
        e_l = e.tolist()
        if not all(map(math.isfinite, e_l)):  # (= np.isfinite(e).all(), faster on 4)
            raise FDInputError(f"residual_deg must be finite, got {e}")
        if supervised is None:
            sup = [False] * N_SURFACES
        else:
            raw = np.asarray(supervised)
            if raw.shape != _SHAPE4:  # (the check inline: a call a step saved)
                _check_shape("supervised", raw)
            if raw.dtype != np.bool_:
                raise FDInputError(f"supervised must be a bool mask, got dtype {raw.dtype}")
            sup = raw.tolist()
        # the other inputs, checked once for both paths before either touches the state
        # (a bad input raises the same error and leaves the same state; review C7)
        y_l, sat_l, u_l = self._checked_inputs(measured_deg, command_deg, saturated)
        if _K is not None:
            out = self._update_compiled(e, e_l, sup, y_l, sat_l, u_l)
            if out is not None:
                return out
        return self._update_python(e, e_l, sup, y_l, sat_l, u_l)

    def _update_compiled(
        self,
        e: NDArray[np.float64],
        e_l: list[float],
        sup: list[bool],
        y_l: list[float] | None,
        sat_l: list[bool] | None,
        u_l: list[float] | None,
    ) -> FDOutput | None:
        """:meth:`update` after its input checks (:meth:`_checked_inputs`), in the compiled
        kernel (``ftmpc/_kernels/fd.pyx``: the operations of :meth:`_update_python` in the
        same order, the same bits; ``tests/test_fd_kernel.py``). None: a state the kernel
        does not handle (e.g. a window replaced by an array of another layout), nothing
        done; the caller then runs the Python path on the same checked inputs."""
        if u_l is not None:
            self._mean_setup()
        res = self._kernel().step(self, e_l, sup, y_l, u_l, sat_l)
        if res is None:
            return None
        return _kernel_output(self, res, e)

    def _checked_inputs(
        self, measured_deg: ArrayLike | None, command_deg: ArrayLike | None, saturated: ArrayLike | None
    ) -> tuple[list[float] | None, list[bool] | None, list[float] | None]:
        """The positions (when the sequential test runs), the saturation mask (when given)
        and the commands (when the pair-mean test runs) as lists, checked before either
        path touches the state, so that a bad input raises the same error and leaves the
        same state on both paths."""
        cfg = self.config
        y_l = None
        if cfg.cusum_check:
            if measured_deg is None:
                raise FDInputError("FaultDetectionConfig.cusum_check needs measured_deg (the positions)")
            y = np.asarray(measured_deg, dtype=float)
            if y.shape != _SHAPE4:  # (the check inline: a call a step saved)
                _check_shape("measured_deg", y)
            y_l = y.tolist()
        sat_l: list[bool] | None = None
        if saturated is not None:  # checked whether or not the pair-mean test runs
            sat = np.asarray(saturated)
            if sat.shape != _SHAPE4:
                _check_shape("saturated", sat)
            if sat.dtype != np.bool_:
                raise FDInputError(f"saturated must be a bool mask, got dtype {sat.dtype}")
            sat_l = sat.tolist()
        u_l = None
        if cfg.mean_check:
            if command_deg is None:
                raise FDInputError("FaultDetectionConfig.mean_check needs command_deg (the commands)")
            uc = np.asarray(command_deg, dtype=float)
            if uc.shape != _SHAPE4:
                _check_shape("command_deg", uc)
            u_l = uc.tolist()
            if not all(map(math.isfinite, u_l)):  # (= np.isfinite(uc).all(), faster on 4)
                raise FDInputError(f"command_deg must be finite, got {uc}")
        return y_l, sat_l, u_l

    def _kernel(self) -> Any:
        """This detector's :class:`ftmpc._kernels.fd.FDKernel` (its buffers), made on first use."""
        kern = getattr(self, "_kern", None)  # (a detector pickled before the kernel had none)
        if kern is None:
            assert _K is not None  # (update calls this only with the kernel loaded)
            kern = self._kern = _K.FDKernel(
                _KERNEL_REASONS,
                (_INNER_IDX, _OUTER_IDX),
                MEAN_ATTRIBUTION_SIGMA,
                MEAN_ATTRIBUTION_PARTNER_SIGMA,
            )
        return kern

    def _update_python(
        self,
        e: NDArray[np.float64],
        e_l: list[float],
        sup: list[bool],
        y_l: list[float] | None,
        sat_l: list[bool] | None,
        u_l: list[float] | None,
    ) -> FDOutput:
        """:meth:`update` after its input checks (the residual, the mask and
        :meth:`_checked_inputs`' lists): the Python reference."""
        st = self.state
        st.window[st.next_row, :] = e
        st.next_row = (st.next_row + 1) % self.config.n_eval
        st.n_updates += 1
        n = self.config.n_eval
        filled = st.filled
        if min(filled.tolist()) < n:  # (= filled.min() < n, faster on 4)
            np.minimum(filled + 1, n, out=filled)
            ready = (filled >= n).tolist()
        else:
            ready = [True] * N_SURFACES
        # eq. (4) and the window mean from one reduction over [window, window²] (each
        # column summed over the rows in order, as rms_of_window / _window_mean do); the
        # division and the square root on Python floats: the same IEEE operations
        W = st.window
        nw = W.shape[0]
        buf = self._wbuf
        if buf is None or buf.shape[0] != nw:
            buf = self._wbuf = np.empty((nw, 2 * N_SURFACES))
        buf[:, :N_SURFACES] = W
        np.square(W, out=buf[:, N_SURFACES:])
        s0, s1, s2, s3, q0, q1, q2, q3 = np.add.reduce(buf, axis=0).tolist()
        sqrt = math.sqrt
        J_l = [sqrt(q0 / nw), sqrt(q1 / nw), sqrt(q2 / nw), sqrt(q3 / nw)]
        J = np.array(J_l)
        signs = self._signs(e, [s0 / nw, s1 / nw, s2 / nw, s3 / nw])
        bars = [math.nan] * N_SURFACES
        flagged, reasons = _decide(self.config, J_l, sup, ready, bars)
        stats = [math.nan] * N_SURFACES
        if self.config.partner_check:
            self._partner(flagged, reasons_l := list(reasons), J_l, sup, ready, bars, stats)
            reasons = (reasons_l[0], reasons_l[1], reasons_l[2], reasons_l[3])
        if any(flagged) and self.config.partner_check and self.config.sign_from_window_mean:
            self._partner_signs(signs, flagged, sup, ready, J_l)
        cus = [math.nan] * N_SURFACES
        if self.config.cusum_check:
            reasons_c = list(reasons)
            assert y_l is not None  # (_checked_inputs: given whenever the test runs)
            self._cusum(e_l, y_l, J_l, sup, ready, flagged, reasons_c, signs, cus)
            reasons = (reasons_c[0], reasons_c[1], reasons_c[2], reasons_c[3])
        if self.config.mean_check:
            assert u_l is not None  # (_checked_inputs: given whenever the test runs)
            hold = st.mean_hold  # steps each surface stays held; counts down every step
            m1 = self.config.mismatch_id.n_taps + 1
            if (sat_l is not None and True in sat_l) or any(hold):  # (else nothing to count)
                for i in range(N_SURFACES):
                    if sat_l is not None and sat_l[i]:
                        hold[i] = m1
                    elif hold[i]:
                        hold[i] -= 1
            reasons_m = list(reasons)
            self._mean_test(e_l, u_l, sup, ready, flagged, reasons_m, signs, cus)
            reasons = (reasons_m[0], reasons_m[1], reasons_m[2], reasons_m[3])
        # (= evaluate(self.config, J, e, mask, signs); J, e, signs are this call's own arrays)
        out = FDOutput._from_owned(
            J, self._shared_thresholds(), np.array(flagged, dtype=bool), reasons, signs, e
        )
        if any(flagged):
            object.__setattr__(out, "redundancy_bar_deg", tuple(bars))
            object.__setattr__(out, "partner_statistic_deg", tuple(stats))
            object.__setattr__(out, "cusum_statistic", tuple(cus))
        return out

    def _cusum(
        self,
        e: list[float],
        y: list[float],
        J: list[float],
        sup: list[bool],
        ready: list[bool],
        flagged: list[bool],
        reasons: list[FlagReason | None],
        signs: NDArray[np.int_],
        stats: list[float],
    ) -> None:
        """The sequential test (FaultDetectionConfig.cusum_check), in place.

        **Statistic.** Per symmetric pair ``(a, b)`` the whitened residual difference
        ``w = (e_a - e_b) + C ε``, ``ε ← Φ (ε + L (e_a - e_b))`` (Φ, L: the pair's nominal
        observer, ``cusum_observer``), normalized ``z = w / (sqrt(2) σ)``, and Page's two
        one-sided CUSUMs with drift ``k``: ``S⁺ = max(0, S⁺ + z - k)``,
        ``S⁻ = max(0, S⁻ - z - k)``. ``S± > h`` says one surface of the pair diverges.

        Why ``w``: the residual is ``r = y - C x⁻`` of the observer ``x⁻_{k+1} =
        Φ (x⁻ + L r) + Γ u``. With ``m`` the model driven by the commands alone
        (``m_{k+1} = Φ m + Γ u``), ``ε = x⁻ - m`` obeys ``ε_{k+1} = Φ (ε + L r)`` and
        ``y - C m = r + C ε``: the filter undoes the observer's feedback. For the pair,
        ``w = (y_a - y_b) - C (m_a - m_b)``: the measured position difference minus what
        the model expects from the commands' difference. The two surfaces of a pair have
        the same actuator, so in fault-free flight ``w`` is the sensor noise: white, std
        ``sqrt(2) σ`` (measured on fault-free JSBSim runs with light turbulence: std
        0.99-1.02 of that, lag-1 correlation |ρ| < 0.05; the residual itself is coloured,
        ρ₁ = -0.44, and carries the turbulent model mismatch, which cancels here). A jam
        of one surface makes ``w`` the partner's excursion into the jammed side: what any
        test can see of it. Without ``cusum_observer``, ``w = y_a - y_b`` (valid while the
        pair's commands are equal).

        **Gate.** The model mismatch cancels only as far as the commands are equal: after
        a supervision episode the pair's commands differ (the MPC's per-surface
        disturbance estimates and bounds) and ``w`` holds ~10 % of the commanded
        difference's transient (the nominal actuators are 10 % slow). The test runs on a
        pair only while both surfaces monitor with full windows and the model difference
        ``|C (m_a - m_b)| = |(y_a - y_b) - w|`` has stayed within ``cusum_gate_deg``
        (0.05 deg: mismatch below 0.005 deg, 0.2 of the drift) for ``n_eval`` steps;
        otherwise the statistics are held at 0.

        **Which surface.** ``S⁺`` (``w > 0``) is ``a`` held above its jam (lower side
        lost, residual > 0, sign +1) or ``b`` held below (upper side lost, sign -1),
        ``S⁻`` the converse. The partner check's attribution on the residual window
        decides (the larger J, once ``J_i² - J_p² >= D²``, :meth:`_partner`), and it must
        agree with the **direction test**: a jam shows only while the command drives the
        pair into the jammed side, so ``w`` follows the commanded position ``m`` (the
        model driven by the commands, from the whitened residual sum) with the sign of
        the jammed surface: ``Δw = -Δm`` for ``a`` (``w = δf_a - m``, > 0 on ``S⁺``, < 0 on
        ``S⁻``), ``Δw = +Δm`` for ``b`` (``w = m - δf_b``). ``C± = Σ Δw Δm`` over the statistic's current
        excursion (from its last zero, the CUSUM's estimate of the change time) is < 0
        for ``a``, > 0 for ``b``; the common-mode model mismatch cancels in ``w`` but not
        in the residual energies, which is why ``J`` alone can pick the healthy partner
        while the jam's own residual is still small (campaign_200 case 124: ri jammed high
        while the commands rose, li picked by J, 0.037 vs its partner's). Until both agree
        the test waits (the statistic stays above ``h``; the other tests still run). A
        surface flagged by another test keeps that test's reason and sign."""
        cfg = self.config
        k = cfg.cusum_drift
        st = self.state
        gate = cfg.cusum_gate_deg
        n = cfg.n_eval
        for q, (a, b) in enumerate((_INNER_IDX, _OUTER_IDX)):
            d = e[a] - e[b]
            eps = st.cusum_filter[q]
            obs = None if cfg.cusum_observer is None else cfg.cusum_observer[q]
            # the pair's commanded position: (y_a + y_b - (e_a + e_b) - C ε_sum) / 2
            es = st.cusum_sum_filter[q]
            sm = e[a] + e[b]
            if obs is None:
                w = y[a] - y[b]
                m = 0.5 * (y[a] + y[b] - (sm + es[0]))
            else:  # (= _whiten(eps, obs, d), then _whiten(es, obs, sm))
                w, ws = _whiten_pair(eps, es, obs, d, sm)
                m = 0.5 * (y[a] + y[b] - ws)
            prev = st.cusum_prev[q]
            dwdm = (w - prev[0]) * (m - prev[1]) if prev[0] == prev[0] else 0.0
            prev[0], prev[1] = w, m
            st.cusum_quiet[q] = st.cusum_quiet[q] + 1 if abs(y[a] - y[b] - w) <= gate else 0
            S = st.cusum[q]
            corr = st.cusum_corr[q]
            if sup[a] or sup[b] or not (ready[a] and ready[b]) or st.cusum_quiet[q] < n:
                S[0] = S[1] = 0.0
                corr[0] = corr[1] = 0.0
                continue
            z = w / (_SQRT2 * cfg.cusum_sigma_deg[a])
            up = S[0] + z - k
            dn = S[1] - z - k
            S[0] = up if up > 0.0 else 0.0
            S[1] = dn if dn > 0.0 else 0.0
            corr[0] = corr[0] + dwdm if S[0] > 0.0 else 0.0
            corr[1] = corr[1] + dwdm if S[1] > 0.0 else 0.0
            h = cfg.cusum_threshold[a]
            if S[0] <= h and S[1] <= h:
                continue
            i, p = (a, b) if J[a] > J[b] else (b, a)
            win = st.window
            dd = win[:, a] - win[:, b]
            dist2 = float(dd.dot(dd)) / (2.0 * dd.shape[0])
            if J[i] * J[i] - J[p] * J[p] < dist2:
                continue  # not yet attributable to one surface: wait
            positive = S[0] >= S[1]  # w > 0: y_a above y_b
            c = corr[0] if positive else corr[1]
            if not ((c < 0.0 and i == a) or (c > 0.0 and i == b)):
                continue  # the direction test disagrees (or cannot tell): wait
            sign = (1 if positive else -1) * (1 if i == a else -1)
            if not flagged[i]:
                flagged[i] = True
                reasons[i] = FlagReason.CUSUM
                signs[i] = sign
                stats[i] = S[0] if positive else S[1]

    def _mean_test(
        self,
        e: list[float],
        u: list[float],
        sup: list[bool],
        ready: list[bool],
        flagged: list[bool],
        reasons: list[FlagReason | None],
        signs: NDArray[np.int_],
        stats: list[float],
    ) -> None:
        """The mismatch-corrected pair-mean test (FaultDetectionConfig.mean_check), in place.

        **Statistic.** Per surface the whitened residual ``s_i = e_i + C ε_i``,
        ``ε_i ← Φ (ε_i + L e_i)`` (the simulation error ``y_i - C m_i``, see :meth:`_cusum`),
        and the regressor ``φ_i`` of its last command increments; per pair the mean
        ``s = (s_a + s_b)/2``, ``φ = (φ_a + φ_b)/2``, the identified mismatch ``θᵀφ`` and
        the innovation ``v = s - θᵀφ`` with its predicted std ``sd = sqrt(σ_w² + φᵀPφ)``,
        ``σ_w = σ/sqrt 2`` (:mod:`ftmpc.mismatch_id`); ``z = v / sd`` is N(0, 1) in
        fault-free flight. Page's one-sided CUSUMs ``S± = max(0, S± ± z - k)``. A jam of
        both surfaces of a pair (the blind spot of the pair difference) shows in ``v`` at
        its full size: the stall load's burst ``p - p0`` of docs/detection_floor.md,
        against the sensor noise instead of the 10 %-off model's mismatch.

        **Identification** (``θ``, ``P``: :class:`ftmpc.mismatch_id.PairMismatchIdentifier`)
        only while both surfaces monitor with full windows, neither is flagged this step,
        ``|z| <= mean_freeze_sigma``, both ``S±`` <= h/2 and (with ``cusum_check``) the pair
        test's statistics <= its h/2: a jam is never learned as mismatch.

        **Which surface** (session 7; the session-6 rule summed ``v_a - v_b`` over the
        *pair's* excursion, from the pair statistic's last zero: in level flight that zero
        can lie before the onset, and the healthy partner's noise there, 3.2 σ in
        tests/test_noisy_scenarios.py's ``ro`` stall at 22 s, seed 3, got it flagged too).
        Per surface the normalized innovation ``x_i = (v_i / sd) / sqrt 2``, i.e.
        ``x_a = (z + dz/2)/sqrt 2``, ``x_b = (z - dz/2)/sqrt 2`` with ``dz = (v_a - v_b)/sd``
        (unit variance fault-free: each surface's noise is ``sqrt 2`` times the pair
        mean's; measured 1.00-1.04, lag-1 |ρ| < 0.05 on that run), and per direction its
        own Page CUSUM ``T_i = max(0, T_i ± x_i - k/sqrt 2)``, the same design scaled to
        one surface: since ``z = (x_a + x_b)/sqrt 2``, ``T_a + T_b >= sqrt 2 S`` at every
        step (induction), so at an alarm ``S > h`` the leading surface ``i`` (larger
        ``T``) has ``T_i >= h/sqrt 2 > 0``: it always has an excursion of ``n >= 1``
        samples (its own change-time estimate, after the onset of its jam rather than the
        pair's). Over it, the leading surface's sum is ``T_i + n k/sqrt 2``, the
        partner's ``P`` (recorded). Two one-sided tests: ``P >= 3.5 sqrt(n)``
        (:data:`MEAN_ATTRIBUTION_PARTNER_SIGMA`: the partner is jammed too) flags both;
        else ``T_i + n k/sqrt 2 - P >= 3 sqrt(2n)`` (:data:`MEAN_ATTRIBUTION_SIGMA`: the
        partner is not jammed like the leading surface) flags the leading surface alone;
        else the test waits for the next sample (the statistic stays above ``h``; a
        single jam's difference grows like ``n``, its noise like ``sqrt n``, so the wait
        is short). Sign of the flag:
        ``+1`` for ``S⁺`` (measured above the model: held above its jam, lower side
        lost), ``-1`` for ``S⁻``. A surface flagged by another test keeps that test's
        reason and sign.

        **Holds** (statistics and attribution at 0, no learning): while a surface of the
        pair is supervised or its window is not full; and on the step the estimator's
        saturation rule fires on one of its surfaces and the ``n_taps`` steps after it
        (``n_taps + 1`` = 11 steps held; the test runs again 0.44 s after the last reset;
        ``update(...,
        saturated=...)``; envelope cases 108 and 219, the outer pair held at its -30 deg
        stop for an inner pair's stuck: 17-44 s later the test flagged the healthy outer
        pair). The rule resets the observer's estimate to the measurement, which breaks
        the whitening identity ``s = y - C m`` (``ε = x⁻ - m`` no longer holds), and at
        the stop the plant's velocity is zeroed, which the linear mismatch model cannot
        predict. After the last reset the error ``(x⁻ - m) - ε`` decays as ``Φⁿ``: at
        n = 11 its effect on the residual, ``C Φ¹¹``, is 1.8e-3 (outer) / 8e-5 (inner) of
        a position jump and 1e-4 per deg/s of a velocity jump (Φ is not normal: the
        slowest pole alone, 16.2 1/s outer, would say 8e-4), and the regressor forgets
        the stop after ``n_taps``. The rate limit needs no hold: the MPC's hard command-rate rows
        (``MPCConfig.command_rate_limit``, default on) keep ``|Δu| <= r Ts`` (1.6 / 1.4
        deg per step), and the plant actuator's step response is monotone (no overshoot:
        a non-negative impulse response), so its velocity stays within ``r`` (a single
        step reaches the rate limit only above 40/11.2 = 3.6 deg inner, 35/7.9 = 4.4 deg
        outer: the peak step-response rates 11.2 / 7.9 deg/s per deg)."""
        cfg = self.config
        obs_all = cfg.cusum_observer
        assert obs_all is not None  # checked when the detector is built (__post_init__)
        st = self.state
        m = cfg.mismatch_id.n_taps
        bank, ring, phis, diffs = self._mean_setup()
        # the last m+1 commands, a ring of rows (st.mean_u orders it); per pair the
        # regressor φ = (φ_a + φ_b)/2 and φ_a - φ_b, newest increment first, shifted by one
        # entry a step (every entry the same IEEE operations on the same two commands as
        # on the whole (4, m+1) history, which is how main computed it)
        ptr = st._mean_next
        prev = ring[ptr - 1]
        ring[ptr] = u
        st._mean_next = ptr + 1 if ptr < m else 0
        for q, (a, b) in enumerate((_INNER_IDX, _OUTER_IDX)):
            xa, xb = u[a] - prev[a], u[b] - prev[b]
            phis[q].pop()
            phis[q].insert(0, 0.5 * (xa + xb))
            diffs[q].pop()
            diffs[q].insert(0, xa - xb)
        if st.n_updates <= m + 1:  # the start: a missing command's increment counts 0
            hist = ring[st._mean_next :] + ring[: st._mean_next]  # oldest first
            dl = [[hist[m - j][i] - hist[m - 1 - j][i] for j in range(m)] for i in range(N_SURFACES)]
            dl = [[x if math.isfinite(x) else 0.0 for x in d] for d in dl]
            phis = [
                [0.5 * (x + y) for x, y in zip(dl[a], dl[b], strict=True)]
                for a, b in (_INNER_IDX, _OUTER_IDX)
            ]
            diffs = [[x - y for x, y in zip(dl[a], dl[b], strict=True)] for a, b in (_INNER_IDX, _OUTER_IDX)]
        k = cfg.mean_drift
        ks = k / _SQRT2
        hold = st.mean_hold
        filt = st._mean_eps
        sv: list[tuple[float, float]] = [(0.0, 0.0), (0.0, 0.0)]
        active = [False, False]
        for q, (a, b) in enumerate((_INNER_IDX, _OUTER_IDX)):
            o = obs_all[q]  # s_i = e_i + C ε_i;  ε_i <- Φ (ε_i + L e_i)
            sv[q] = _whiten_pair(filt[a], filt[b], o, e[a], e[b])
            if sup[a] or sup[b] or not (ready[a] and ready[b]) or hold[a] or hold[b]:
                S = st.mean[q]
                S[0] = S[1] = 0.0
                st.mean_acc[q][:] = _ZERO12
                st.mean_z[q] = math.nan
            else:
                active[q] = True
        if not (active[0] or active[1]):
            return
        # both pairs' P φ, φᵀPφ, θᵀφ, θᵀ(φ_a - φ_b) in one batched pass (the bits of the
        # sequential sums, ftmpc.mismatch_id.MismatchBank)
        Pphi, _, quads, preds, pdifs = bank.predict(phis, diffs)
        learn = [False, False]
        lv = [0.0, 0.0]
        lvar = [1.0, 1.0]
        for q, (a, b) in enumerate((_INNER_IDX, _OUTER_IDX)):
            if not active[q]:
                continue
            sw = cfg.cusum_sigma_deg[a] / _SQRT2
            var = sw * sw + quads[q]
            sd = math.sqrt(var)
            pred, pdif = preds[q], pdifs[q]
            sa, sb = sv[q]
            v = 0.5 * (sa + sb) - pred
            z = v / sd
            st.mean_z[q] = z
            dz = (sa - sb - pdif) / sd
            S = st.mean[q]
            acc = st.mean_acc[q]
            up = S[0] + z - k
            dn = S[1] - z - k
            S[0] = up if up > 0.0 else 0.0
            S[1] = dn if dn > 0.0 else 0.0
            xa = (z + 0.5 * dz) / _SQRT2
            xb = (z - 0.5 * dz) / _SQRT2
            # per direction and surface [T, P, n]: T <- T + x_s - k/sqrt 2; on T > 0 the
            # partner's P += x_p and n += 1, else all three restart at 0 (written out for
            # the four (+a, +b, -a, -b); x + (-y) is x - y bit for bit)
            ta, pa, na, tb, pb, nb, tc, pc, nc, td, pd, nd = acc
            t = ta + xa - ks
            ta, pa, na = (t, pa + xb, na + 1.0) if t > 0.0 else (0.0, 0.0, 0.0)
            t = tb + xb - ks
            tb, pb, nb = (t, pb + xa, nb + 1.0) if t > 0.0 else (0.0, 0.0, 0.0)
            t = tc - xa - ks
            tc, pc, nc = (t, pc - xb, nc + 1.0) if t > 0.0 else (0.0, 0.0, 0.0)
            t = td - xb - ks
            td, pd, nd = (t, pd - xa, nd + 1.0) if t > 0.0 else (0.0, 0.0, 0.0)
            acc[:] = (ta, pa, na, tb, pb, nb, tc, pc, nc, td, pd, nd)
            h = cfg.mean_threshold[q]
            calm = abs(z) <= cfg.mean_freeze_sigma and S[0] <= 0.5 * h and S[1] <= 0.5 * h
            if calm and cfg.cusum_check:
                hc = 0.5 * cfg.cusum_threshold[a]
                calm = st.cusum[q][0] <= hc and st.cusum[q][1] <= hc
            if calm and not (flagged[a] or flagged[b]):  # applied below (independent pairs)
                learn[q] = True
                lv[q] = v
                lvar[q] = var
            if S[0] <= h and S[1] <= h:
                continue
            positive = S[0] >= S[1]
            d0 = 0 if positive else 6
            j = d0 if acc[d0] >= acc[d0 + 3] else d0 + 3  # the leading surface's [T, P, n]
            lead = a if j == d0 else b
            t_lead, p_sum, n_exc = acc[j], acc[j + 1], acc[j + 2]
            assert n_exc >= 1.0  # T_a + T_b >= sqrt 2 S > 0: the leader has an excursion
            root = math.sqrt(n_exc)
            if p_sum >= MEAN_ATTRIBUTION_PARTNER_SIGMA * root:  # the partner is jammed too
                pick: tuple[int, ...] = (a, b)
            elif t_lead + n_exc * ks - p_sum >= MEAN_ATTRIBUTION_SIGMA * _SQRT2 * root:
                pick = (lead,)  # the partner is not jammed like the leading surface
            else:
                continue  # cannot tell yet: wait for the next sample
            for i in pick:
                if not flagged[i]:
                    flagged[i] = True
                    reasons[i] = FlagReason.MEAN
                    signs[i] = 1 if positive else -1
                    stats[i] = S[0] if positive else S[1]
        bank.learn(Pphi, (learn[0], learn[1]), (lv[0], lv[1]), (lvar[0], lvar[1]))

    def _mean_setup(
        self,
    ) -> tuple[MismatchBank, list[list[float]], list[list[float]], list[list[float]]]:
        """The pair-mean test's identifiers (one :class:`MismatchBank`, whose pairs are
        ``state.mean_id``), its command ring and its regressors, created on first use."""
        st = self.state
        m = self.config.mismatch_id.n_taps
        bank = st._mean_bank
        if bank is None or st.mean_id is not bank.pairs:
            bank = st._mean_bank = MismatchBank(self.config.mismatch_id)
            if st.mean_id is not None:  # identifiers set from outside: carried over
                bank.pairs = list(st.mean_id)
            st.mean_id = bank.pairs
        ring, phis, diffs = st._mean_u, st._mean_phi, st._mean_diff
        if ring is None or phis is None or diffs is None:
            ring = st._mean_u = [[math.nan] * N_SURFACES for _ in range(m + 1)]
            st._mean_next = 0
            phis = st._mean_phi = [[math.nan] * m, [math.nan] * m]
            diffs = st._mean_diff = [[math.nan] * m, [math.nan] * m]
        return bank, ring, phis, diffs

    def _partner(
        self,
        flagged: list[bool],
        reasons: list[FlagReason | None],
        J: list[float],
        sup: list[bool],
        ready: list[bool],
        bars: list[float],
        stats: list[float],
    ) -> None:
        """The partner check (FaultDetectionConfig.partner_check), in place.

        Which surface of the pair, and when (issue 8). Write the residuals over the window
        as ``e_i = c + f + n_i`` (jammed) and ``e_p = c + n_p`` (healthy): ``c`` the pair's
        common mode (model mismatch under the shared command, turbulence), ``f`` the jam's
        own residual, ``n`` sensor noise of variance ``σ²`` (means over the window below).
        Then ``2 D² ≈ mean(f²) + 2σ²`` and ``J_i² - J_p² ≈ mean(f²) + 2 mean(c f)``. Picking
        the larger J alone flags the healthy partner whenever ``mean(c f) < -mean(f²)/2``,
        possible as soon as ``rms(c) >= rms(f)/2``: early in a jam ``f`` is small, and in the
        validation campaign the healthy partner was flagged one step before the jammed one
        (false alarms). The flag therefore also needs the divergence to be *attributable*:
        ``J_i² - J_p² >= D²``, at least half of the divergence energy ``2 D²`` shows as
        extra energy of ``i``. The healthy partner can then pass only if
        ``mean(c f) <= -(3/4) mean(f²) - σ²/2``, i.e. (Cauchy-Schwarz) ``rms(c) >= (3/4)
        rms(f)`` *and* ``c`` nearly opposite to ``f``; while the command keeps driving into
        the jam ``f`` grows and the jammed surface passes. Otherwise the check waits (the
        other tests still run). With ``c = 0`` the jammed surface passes as soon as
        ``D² >= 2σ²``, i.e. at the floor (``floor >= sqrt(2) σ``), so no delay there."""
        w = self.state.window
        floor = self.config.redundancy_floor_deg
        for a, b in (_INNER_IDX, _OUTER_IDX):
            if sup[a] or sup[b] or not (ready[a] and ready[b]):
                continue
            d = w[:, a] - w[:, b]
            dist = math.sqrt(float(d.dot(d)) / (2.0 * d.shape[0]))
            if dist < floor:
                continue
            i, p = (a, b) if J[a] > J[b] else (b, a)
            if J[i] * J[i] - J[p] * J[p] < dist * dist:
                continue  # not yet attributable to one surface (docstring): wait
            if not flagged[i]:
                flagged[i] = True
                reasons[i] = FlagReason.PARTNER
                bars[i] = floor
                stats[i] = dist

    def _partner_signs(
        self,
        signs: NDArray[np.int_],
        flagged: list[bool],
        sup: list[bool],
        ready: list[bool],
        J: Sequence[float],
    ) -> None:
        """The side of a jam flagged on one surface of a pair, in place: the sign of the
        window mean of ``e_i - e_partner`` when the partner is healthy (not supervised,
        ready, not flagged itself) and the divergence is attributable to ``i``
        (``J_i² - J_p² >= D²``, the partner check's criterion, :meth:`_partner`). The
        pair's common mode (turbulent model mismatch under fast commands) cancels; the
        window mean of ``e_i`` alone was dominated by it once (validation case 2: mean
        -0.0005 deg over a window whose last sample, the jam, was +0.255; the wrong side
        put the probe into the jam).

        Why the conditions (validation case 397, a stall load on all four surfaces):
        "not flagged" does not make the partner healthy. With ``e_i = c + f_i + n_i`` and
        ``e_p = c + f_p + n_p`` the difference's mean is ``mean(f_i - f_p)``: the jam's
        side only if ``f_p ≈ 0``. In case 397 both inner surfaces jammed at the same
        instant and place (δf 0.093 deg); li's J crossed the threshold one step before
        ri's (0.297 vs 0.295 deg, residuals 0.573/0.721 vs 0.575/0.723 deg), so li was
        "flagged alone"; the window mean of ``e_li - e_ri`` was -0.00016 deg, pure noise,
        and gave li the wrong side: δf 0.67 deg, the probe pushed li into its jam and it
        was diagnosed stuck (J/J^th 1.37). The difference says which side only when it
        carries a jam: its RMS ``D`` passes the noise floor (``redundancy_floor_deg``, the
        partner check's bar; 0.023 deg in case 397 against 0.060) and is attributable
        to ``i`` (``J_i² - J_p² >= D²``, :meth:`_partner`). Otherwise ``i`` keeps the sign
        of its own window mean (+0.129 deg in case 397: the right side)."""
        w = self.state.window
        for a, b in (_INNER_IDX, _OUTER_IDX):
            for i, p in ((a, b), (b, a)):
                if flagged[i] and not flagged[p] and not sup[p] and ready[p]:
                    d = w[:, i] - w[:, p]
                    dist2 = float(d.dot(d)) / (2.0 * d.shape[0])
                    floor = self.config.redundancy_floor_deg
                    if dist2 < floor * floor or float(J[i]) ** 2 - float(J[p]) ** 2 < dist2:
                        continue  # partner not evidently healthy: own window mean
                    m = float(np.add.reduce(d))
                    if m != 0.0:
                        signs[i] = 1 if m > 0 else -1

    def _signs(self, e: NDArray[np.float64], window_mean: list[float] | None = None) -> NDArray[np.int_]:
        """Sign per surface (see FaultDetectionConfig.sign_from_window_mean);
        ``window_mean``: the window's column means if the caller has them (same bits as
        :func:`_window_mean`)."""
        st = self.state
        n = self.config.n_eval
        if self.config.sign_from_window_mean:
            base = _window_mean(st.window).tolist() if window_mean is None else window_mean
        else:
            base = e.tolist()
        # (= np.sign(base).astype(int) on finite values, faster on 4)
        sl = [1 if v > 0.0 else -1 if v < 0.0 else 0 for v in base]
        if 0 in sl:
            newest_first = [(st.next_row - 1 - k) % n for k in range(n)]
            for i in range(N_SURFACES):
                if sl[i]:
                    continue
                for row in newest_first:
                    v = st.window[row, i]
                    if v != 0.0:
                        sl[i] = 1 if v > 0 else -1
                        break
        return np.array(sl, dtype=int)


def rms_of_window(window: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. (4) on a window of shape (N_eval, 4): ``sqrt(mean(e^2))`` per column [deg RMS]."""
    # = np.sqrt(np.mean(np.square(window), axis=0)), bit for bit, without np.mean's overhead
    return np.sqrt(np.add.reduce(np.square(window), axis=0) / window.shape[0])


def _window_mean(window: NDArray[np.float64]) -> NDArray[np.float64]:
    """Column mean of a window (= ``window.mean(axis=0)``, bit for bit, faster)."""
    return np.add.reduce(window, axis=0) / window.shape[0]


def evaluate(
    config: FaultDetectionConfig,
    residual_rms: NDArray[np.float64],
    residual_deg: NDArray[np.float64],
    supervised: NDArray[np.bool_],
    residual_sign: NDArray[np.int_],
) -> FDOutput:
    """Decision logic of Section 3.3 on given J values (pure).

    Test (5): ``J_i > J_i^th``. Redundancy check: ``J_i >= floor`` and
    ``J_i >= ratio * J_j`` for every healthy ``j`` of the other pair, with at least one such
    ``j``.

    Args:
        config: the settings.
        residual_rms: J per surface, shape (4,) [deg RMS].
        residual_deg: this step's residual, shape (4,) [deg] (reported only).
        supervised: surfaces excluded as redundancy comparators, shape (4,) bool.
        residual_sign: sign to report, shape (4,).
    """
    J = np.asarray(residual_rms, dtype=float)
    flagged, reasons = _decide(config, J.tolist(), np.asarray(supervised).tolist())
    return FDOutput(
        residual_rms=J,
        thresholds_deg=config.thresholds,
        flagged=np.array(flagged, dtype=bool),
        reasons=reasons,
        residual_sign=np.asarray(residual_sign, dtype=int),
        residual_deg=np.asarray(residual_deg, dtype=float),
    )


def _decide(
    config: FaultDetectionConfig,
    J: list[float],
    supervised: list[bool],
    ready: list[bool] | None = None,
    bars: list[float] | None = None,
) -> tuple[list[bool], tuple[FlagReason | None, FlagReason | None, FlagReason | None, FlagReason | None]]:
    """Test (5) and the redundancy check on J (4 floats): flags and reasons (see evaluate).

    ``ready`` (default all): surfaces whose window is full; only they decide or serve as
    comparators (:attr:`FDState.filled`).

    Written as plain loops over Python floats (it runs at every step, issue 10); the
    comparisons and products are those of the definition: ``J_i > J_i^th``,
    ``J_i >= ratio * J_j`` per comparator, the bar ``max(floor, ratio * max_j J_j)``."""
    rd = [True] * N_SURFACES if ready is None else ready
    if bars is None:
        bars = [math.nan] * N_SURFACES
    else:
        bars[:] = [math.nan] * N_SURFACES
    thr = config.thresholds_deg
    check = config.redundancy_check
    if not check:  # test (5) alone (the same comparisons, without the comparator loops)
        t0, t1, t2, t3 = thr
        j0, j1, j2, j3 = J
        r0, r1, r2, r3 = rd
        fl = [r0 and j0 > t0, r1 and j1 > t1, r2 and j2 > t2, r3 and j3 > t3]
        if True not in fl:
            return fl, (None, None, None, None)
        th = FlagReason.THRESHOLD
        f0, f1, f2, f3 = fl
        return fl, (th if f0 else None, th if f1 else None, th if f2 else None, th if f3 else None)
    floor, ratio = config.redundancy_floor_deg, config.redundancy_ratio
    min_comparators = config.redundancy_min_comparators
    flagged = [False] * N_SURFACES
    reasons: list[FlagReason | None] = [None] * N_SURFACES
    for i in range(N_SURFACES):
        if not rd[i]:
            continue
        j_i = J[i]
        if j_i > thr[i]:
            flagged[i] = True
            reasons[i] = FlagReason.THRESHOLD
        n_comp = 0
        top = 0.0
        above_all = True
        for j in OTHER_PAIR[i]:
            if supervised[j] or not rd[j]:
                continue
            j_j = J[j]
            if n_comp == 0 or j_j > top:  # (= max() over the comparators)
                top = j_j
            n_comp += 1
            if not j_i >= ratio * j_j:
                above_all = False
        if n_comp:
            bars[i] = max(floor, ratio * top)
        if reasons[i] is None and n_comp >= min_comparators and j_i >= floor and above_all:
            flagged[i] = True
            reasons[i] = FlagReason.REDUNDANCY
    return flagged, (reasons[0], reasons[1], reasons[2], reasons[3])


def sliding_rms(residuals_deg: ArrayLike, n_eval: int) -> NDArray[np.float64]:
    """J(t) of eq. (4) for a whole residual trace, as :class:`FaultDetector` computes it.

    Args:
        residuals_deg: residual trace, shape (T, 4) [deg].
        n_eval: window length [samples].

    Returns:
        J, shape (T, 4) [deg RMS]; the first ``n_eval - 1`` rows use a zero-filled window,
        exactly like a fresh detector.
    """
    n = _positive_int("n_eval", n_eval)
    e = np.asarray(residuals_deg, dtype=float)
    if e.ndim != 2 or e.shape[1] != N_SURFACES:
        raise FDInputError(f"residuals_deg must have shape (T, 4), got {e.shape}")
    sq = np.vstack([np.zeros((n, N_SURFACES)), np.square(e)])
    csum = np.cumsum(sq, axis=0)
    # Sum over rows k-n+1..k of the padded array, for k = n..n+T-1.
    window_sum = csum[n:] - csum[:-n]
    return np.sqrt(np.maximum(window_sum, 0.0) / n)


def calibrate_thresholds(
    J_traces: Sequence[ArrayLike],
    margin: float,
    *,
    min_threshold_deg: float = MIN_THRESHOLD_DEG,
    pool_pairs: bool = False,
) -> tuple[float, float, float, float]:
    """Thresholds J_i^th as the peak of J over fault-free runs times a margin (Section 3.3).

    ``J_i^th = max(margin * max_{runs, t} J_i(t), min_threshold_deg)``.

    The floor exists because the fault-free J can be (near) zero where the plant actuator
    matches the nominal model, which would make any noise a detection (NOTES-diagnosis.md);
    the default 0.02 deg RMS is below the placeholder thresholds and above float noise.

    Args:
        J_traces: J traces of fault-free runs, each of shape (T, 4) [deg RMS]
            (e.g. from :func:`sliding_rms`), computed with the same residual definition and
            N_eval as the detector that will use the thresholds.
        margin: multiplier on the peak, >= 1 [-] (the paper takes the peak itself, i.e. 1;
            NOTES-diagnosis.md found 3 removed false alarms on the healthy outer surfaces).
        min_threshold_deg: floor on every threshold, > 0 [deg RMS].
        pool_pairs: if True, one threshold per symmetric pair (the max of the pair), as
            the paper's one inner / one outer value.

    Returns:
        thresholds li, ri, lo, ro [deg RMS], usable as ``FaultDetectionConfig.thresholds_deg``.

    Raises:
        ConfigError: bad margin or floor, no traces, wrong shape, non-finite or negative J.
    """
    m = _finite_float("margin", margin)
    if m < 1.0:
        raise ConfigError(f"margin must be >= 1 (below the fault-free peak), got {m}")
    floor = _finite_float("min_threshold_deg", min_threshold_deg)
    if floor <= 0.0:
        raise ConfigError(f"min_threshold_deg must be > 0, got {floor}")
    if len(J_traces) == 0:
        raise ConfigError("J_traces: at least one fault-free trace is needed")
    peak = np.zeros(N_SURFACES)
    for k, trace in enumerate(J_traces):
        J = np.asarray(trace, dtype=float)
        if J.ndim != 2 or J.shape[1] != N_SURFACES or J.shape[0] == 0:
            raise ConfigError(f"J_traces[{k}] must have shape (T>0, 4), got {J.shape}")
        if not np.all(np.isfinite(J)) or np.any(J < 0):
            raise ConfigError(f"J_traces[{k}] must be finite and >= 0")
        peak = np.maximum(peak, J.max(axis=0))
    if pool_pairs:
        for pair in (_INNER_IDX, _OUTER_IDX):
            peak[list(pair)] = peak[list(pair)].max()
    th = np.maximum(m * peak, floor)
    return (float(th[0]), float(th[1]), float(th[2]), float(th[3]))


# --- design from the observer and the noise (issue 8) -------------------------------------
def _observer_error_model(Phi: ArrayLike, L: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """``(C, A, B, P)`` of the observer's prediction error under unit white position noise:
    ``e_{k+1} = A e_k - B n_k`` with ``A = Φ (I - L C)``, ``B = Φ L``, ``C = [1, 0, 0]`` and
    ``P`` the stationary covariance, ``P = A P Aᵀ + B Bᵀ`` (scipy)."""
    from scipy.linalg import solve_discrete_lyapunov

    Phi_ = np.asarray(Phi, dtype=float)
    L_ = np.asarray(L, dtype=float).reshape(-1, 1)
    n = Phi_.shape[0]
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    A = Phi_ @ (np.eye(n) - L_ @ C)
    B = Phi_ @ L_
    return C, A, B, np.asarray(solve_discrete_lyapunov(A, B @ B.T))


def residual_noise_gain(Phi: ArrayLike, L: ArrayLike) -> float:
    """Std of the residual per unit std of white position-sensor noise [-].

    The residual is ``r_k = y_k - C x⁻_k`` of the filter-form observer of
    :mod:`ftmpc.estimation` (``x⁺ = x⁻ + L r``, ``x⁻_{k+1} = Φ x⁺_k + Γ u_k``). With the
    model exact and ``y = C x + n``, ``n`` white of variance σ², the prior error
    ``e = x - x⁻`` obeys ``e_{k+1} = Φ (I - L C) e_k - Φ L n_k`` and ``r_k = C e_k + n_k``,
    so in steady state ``var r = σ² (1 + C P Cᵀ)`` with ``P`` the solution of the discrete
    Lyapunov equation ``P = A P Aᵀ + Φ L Lᵀ Φᵀ``, ``A = Φ (I - L C)`` (scipy). The noise
    seen by the window is *larger* than the sensor's: the prediction carries the noise of
    the past corrections.
    """
    C, _, _, P = _observer_error_model(Phi, L)
    return float(math.sqrt(1.0 + (C @ P @ C.T)[0, 0]))


def stuck_residual_gain(Phi: ArrayLike, L: ArrayLike, Gamma: ArrayLike | None = None) -> float:
    """Steady residual of a stuck surface per deg of command offset [deg/deg].

    A surface stuck at ``p`` while the command is held at ``u`` = (the command that would
    hold the model at ``p``) + Δu: in steady state ``x⁻ = Φ (x⁻ + L r) + Γ u`` and
    ``r = p - C x⁻``; subtracting the model's own steady state at ``p`` gives
    ``r (1 + C (I - Φ)⁻¹ Φ L) = -C (I - Φ)⁻¹ Γ Δu``. With a unit DC gain
    (``C (I - Φ)⁻¹ Γ = 1``, the position loop) and ``h = C (I - Φ)⁻¹ L``
    (NOTES-diagnosis.md: 1.477 inner, 1.672 outer), ``(I - Φ)⁻¹ Φ = (I - Φ)⁻¹ - I`` gives

        |r| / |Δu| = g_stuck = dc / (1 + h - C L)

    (0.585 inner, 0.50 outer: the figures of NOTES-diagnosis.md). ``Gamma`` gives the DC
    gain ``dc`` (default 1). The probe's J of a stuck surface settles at ``g_stuck · γ``
    when its commands are held γ off δf (:mod:`ftmpc.supervisor`).
    """
    Phi_ = np.asarray(Phi, dtype=float)
    L_ = np.asarray(L, dtype=float).reshape(-1)
    n = Phi_.shape[0]
    inv = np.linalg.inv(np.eye(n) - Phi_)
    h = float((inv @ L_)[0])
    dc = 1.0 if Gamma is None else float((inv @ np.asarray(Gamma, dtype=float).reshape(-1))[0])
    return dc / (1.0 + h - float(L_[0]))


def residual_autocorrelation(Phi: ArrayLike, L: ArrayLike, n_lags: int) -> NDArray[np.float64]:
    """Autocorrelation ρ_0..ρ_{n_lags-1} of the residual under white position noise [-].

    Same model as :func:`residual_noise_gain`: ``r_k = C e_k + n_k``,
    ``e_{k+1} = A e_k - B n_k`` (``A = Φ (I - L C)``, ``B = Φ L``), so for ``m >= 1``
    ``cov(r_{k+m}, r_k) = C A^m P Cᵀ - C A^{m-1} B σ²``. The observer colours the noise:
    the window's samples are not independent (the first version of the floor assumed
    they were and a fault-free validation run passed it by 2 %).
    """
    C, A, B, P = _observer_error_model(Phi, L)
    g = np.empty(n_lags)
    g[0] = 1.0 + float((C @ P @ C.T)[0, 0])
    Am = np.eye(A.shape[0])
    for m in range(1, n_lags):
        prev = Am
        Am = Am @ A
        g[m] = float((C @ Am @ P @ C.T)[0, 0] - (C @ prev @ B)[0, 0])
    return g / g[0]


def noise_level_floor_deg(
    sigma_residual_deg: float, n_eval: int, p_step: float, rho: ArrayLike | None = None
) -> float:
    """Redundancy floor: the J that the noise alone exceeds with probability ``p_step``.

    With ``r`` Gaussian of std σ_r (:func:`residual_noise_gain` times the sensor's std)
    and independent samples, ``N_eval J² / σ_r²`` is χ² with N_eval degrees of freedom.
    The residual is coloured by the observer (autocorrelation ``rho``,
    :func:`residual_autocorrelation`), so the sum of squares is approximated by a scaled
    χ² with Satterthwaite's effective degrees of freedom
    ``ν = N² / Σ_{j,k} ρ_{j-k}²`` (same mean, same variance; ν = N for white noise):

        floor = σ_r sqrt(χ²_ν(1 - p_step) / ν)       [deg RMS] (scipy).

    The redundancy ratio then only has to separate a fault from what both pairs see
    together (manoeuvre, gusts, model mismatch); its own noise-only exceedance is
    ``P(F(N, N) >= ratio²)`` (:func:`ratio_noise_exceedance`).
    """
    from scipy.stats import chi2

    n = _positive_int("n_eval", n_eval)
    if not 0.0 < p_step < 1.0:
        raise ConfigError(f"p_step must be in (0, 1), got {p_step!r}")
    nu = float(n)
    if rho is not None:
        r = np.asarray(rho, dtype=float)
        lags = np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
        full = np.where(lags < r.size, r[np.minimum(lags, r.size - 1)], 0.0)
        nu = n * n / float(np.sum(full**2))
    return float(sigma_residual_deg * math.sqrt(chi2.ppf(1.0 - p_step, nu) / nu))


def ratio_noise_exceedance(ratio: float, n_eval: int) -> float:
    """``P(J_i >= ratio J_j)`` for two independent noise-only windows: ``P(F(N, N) >= ratio²)``."""
    from scipy.stats import f as f_dist

    n = _positive_int("n_eval", n_eval)
    return float(f_dist.sf(ratio * ratio, n, n))


# --- the shipped calibration (data owned by this layer, loaded once) -----------------------
SHIPPED_CALIBRATION: Final[str] = "data/thresholds.json"
"""The shipped FD calibration inside the package (written by ``ftmpc calibrate
--install`` / ``ftmpc calibrate-campaign --install``)."""


@functools.cache
def shipped_calibration() -> dict[str, object]:
    """The shipped calibration (``ftmpc/data/thresholds.json``), parsed once per process."""
    from importlib import resources

    text = resources.files("ftmpc").joinpath(SHIPPED_CALIBRATION).read_text()
    data = json.loads(text)
    values = data.get("thresholds_deg")
    if not isinstance(values, list) or len(values) != N_SURFACES:
        raise ConfigError(f"ftmpc/{SHIPPED_CALIBRATION}: expected {N_SURFACES} thresholds, got {values!r}")
    return dict(data)


def shipped_thresholds() -> tuple[float, float, float, float]:
    """The calibrated default thresholds J_i^th shipped with the package [deg RMS]."""
    v = shipped_calibration()["thresholds_deg"]
    assert isinstance(v, list)
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


DEFAULT_FALSE_ALARM_BUDGET_PER_HOUR: Final[float] = 0.01
"""Default false-alarm budget of test (5): expected threshold crossings per flight hour,
all surfaces together, in fault-free flight like the calibration set (one false alarm in
100 flight hours; a soak of 10 h should then show 0 with probability ~0.9)."""


def thresholds_from_budget(
    run_peaks_deg: ArrayLike,
    run_duration_s: float,
    *,
    budget_per_hour: float = DEFAULT_FALSE_ALARM_BUDGET_PER_HOUR,
    pool_pairs: bool = True,
    min_threshold_deg: float = MIN_THRESHOLD_DEG,
) -> tuple[tuple[float, float, float, float], dict[str, object]]:
    """Thresholds J_i^th from a stated false-alarm budget (extreme-value fit, issue 8).

    The peak of J over one fault-free run of ``run_duration_s`` is a maximum of many
    weakly dependent values, so across runs it follows an extreme-value law; a Gumbel
    law (scipy ``gumbel_r``) is fitted to the per-run peaks of each surface (pooled per
    symmetric pair when ``pool_pairs``). A threshold crossed by a run's peak with
    probability ``p_run`` gives ``p_run x 4 surfaces x runs per hour`` false alarms per
    hour at most (a crossing by several surfaces in the same run counts once or more), so

        p_run = budget_per_hour x (run_duration_s / 3600) / 4,   J^th = F⁻¹(1 - p_run).

    Unlike "peak x margin" the threshold follows the budget and the spread of the peaks,
    not a hand-picked factor; it is an extrapolation beyond the sample (check it on
    held-out runs and a long soak).

    Args:
        run_peaks_deg: per-run peak J, shape (runs, 4) [deg RMS] (runs >= 10).
        run_duration_s: flight time of one run [s].
        budget_per_hour: expected false alarms per flight hour [1/h], > 0.
        pool_pairs: one threshold per symmetric pair.
        min_threshold_deg: floor [deg RMS].

    Returns:
        (thresholds li, ri, lo, ro [deg RMS], a report: p_run, Gumbel parameters per
        surface/pair, sample peaks).
    """
    from scipy.stats import gumbel_r

    P = np.asarray(run_peaks_deg, dtype=float)
    if P.ndim != 2 or P.shape[1] != N_SURFACES or P.shape[0] < 10:
        raise ConfigError(f"run_peaks_deg must have shape (runs >= 10, 4), got {P.shape}")
    if not np.isfinite(P).all():
        raise ConfigError("run_peaks_deg must be finite")
    if not (budget_per_hour > 0 and run_duration_s > 0):
        raise ConfigError("budget_per_hour and run_duration_s must be > 0")
    p_run = budget_per_hour * (run_duration_s / 3600.0) / N_SURFACES
    groups = [list(_INNER_IDX), list(_OUTER_IDX)] if pool_pairs else [[i] for i in range(N_SURFACES)]
    th = np.zeros(N_SURFACES)
    fits: dict[str, object] = {}
    for g in groups:
        sample = P[:, g].ravel()
        loc, scale = gumbel_r.fit(sample)
        value = max(float(gumbel_r.ppf(1.0 - p_run, loc, scale)), min_threshold_deg)
        th[g] = value
        fits["+".join(SURFACES[i] for i in g)] = {
            "loc_deg": float(loc),
            "scale_deg": float(scale),
            "threshold_deg": value,
            "sample_max_deg": float(sample.max()),
            "sample_median_deg": float(np.median(sample)),
            "threshold_over_sample_max": value / float(sample.max()),
        }
    report = {
        "budget_per_hour": budget_per_hour,
        "p_run_per_surface": p_run,
        "runs": int(P.shape[0]),
        "run_duration_s": run_duration_s,
        "fits": fits,
    }
    return (float(th[0]), float(th[1]), float(th[2]), float(th[3])), report


# --- the sequential test (issue 8) ----------------------------------------------------------
SIEGMUND_OVERSHOOT: Final[float] = 1.166
"""Siegmund's correction of the CUSUM threshold for Gaussian increments, ``b = h + 1.166``
(``2 * 0.583``, 0.583 = -ζ(1/2)/sqrt(2π): the expected overshoot of a Gaussian random walk)."""


def siegmund_arl(delta: float, h: float) -> float:
    """Siegmund's approximation of the average run length of a one-sided CUSUM [samples].

    Increments ``z - k`` Gaussian of mean ``delta`` (``= μ - k``) and unit variance,
    threshold ``h``, ``b = h + 1.166`` (:data:`SIEGMUND_OVERSHOOT`):

        ARL(δ) = (exp(-2 δ b) + 2 δ b - 1) / (2 δ²)     (δ = 0: b²)

    Under no change ``δ = -k`` (the in-control ARL0), after a change to mean ``μ``
    ``δ = μ - k`` (the mean detection delay from a CUSUM at 0).
    """
    b = h + SIEGMUND_OVERSHOOT
    if abs(delta) < 1e-12:
        return b * b
    x = -2.0 * delta * b
    if x > 700.0:  # beyond float range: no alarm within any horizon of interest
        return math.inf
    return (math.exp(x) - x - 1.0) / (2.0 * delta * delta)


def _bisect(f: object, lo: float, hi: float, n: int = 100) -> float:
    """Root of an increasing function on [lo, hi] by bisection (f(lo) < 0 < f(hi))."""
    assert callable(f)
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class CusumDesign:
    """Drift, threshold and sensitivity of the sequential test (:func:`cusum_design`).

    Attributes:
        budget_per_hour: false alarms per flight hour of the test, all statistics [1/h].
        arl0_steps: in-control average run length of one one-sided CUSUM [samples].
        detect_within_s: the mean delay the smallest offset worth detecting gets [s].
        offset_sigma: that offset μ₁ [σ of the normalized pair difference].
        drift: k = μ₁ / 2 [σ per sample].
        threshold: h [σ].
    """

    budget_per_hour: float
    arl0_steps: float
    detect_within_s: float
    offset_sigma: float
    drift: float
    threshold: float


def cusum_design(
    budget_per_hour: float = PAIR_TEST_BUDGET_PER_HOUR,
    detect_within_s: float = 1.0,
    *,
    n_statistics: int = 4,
    ts_s: float = CONTROL_PERIOD_S,
) -> CusumDesign:
    """Drift k and threshold h of the sequential test from a false-alarm budget (issue 8).

    The statistic (FaultDetectionConfig.cusum_check, :meth:`FaultDetector._cusum`) is the
    whitened residual difference of the two surfaces of a symmetric pair, normalized by
    ``sqrt(2) σ`` (σ: the position sensor's std). The two surfaces get the same commands
    and have the same actuator (plant and model), so in fault-free flight it is the
    sensor noise, white and N(0, 1) per sample, whatever the manoeuvre, gusts and model
    mismatch (measured on fault-free JSBSim runs with noise and light turbulence: std
    0.99-1.02, lag-1 correlation |ρ| < 0.05). A jam of one surface adds a one-sided,
    intermittent offset: the partner's excursion into the jammed side, shown only while
    the command asks for that side. Page's CUSUM is the optimal test for a change in mean
    (Lorden): among all tests with the same in-control run length ARL0 it minimizes the
    worst-case mean delay, which tends to ``ln(ARL0) / (μ²/2)`` samples for an offset
    ``μ`` [σ] (the minimum-detectable-delay argument of the README).

    * **ARL0 from the budget**: ``n_statistics`` one-sided CUSUMs (2 pairs x 2 sides) share
      ``budget_per_hour``: each may alarm once per ``n_statistics / budget`` hours,
      ``ARL0 = n_statistics x 3600 / (budget x Ts)`` samples (the pair test's share
      :data:`PAIR_TEST_BUDGET_PER_HOUR`, 0.005/h, Ts = 0.04 s: 7.2e7 samples = 800 h).
    * **k from the smallest offset worth detecting in ``detect_within_s``**: for a
      target offset μ₁ the optimal drift is ``k = μ₁/2``; μ₁ is the offset whose mean
      delay (:func:`siegmund_arl` with ``δ = μ₁ - k``) equals ``detect_within_s`` at the
      threshold that gives ARL0 (found by bisection): 1 s gives μ₁ = 1.155 (a mean
      position difference of 0.033 deg at 0.02-deg sensor noise; the RMS test needs a
      residual of J^th = 0.23-0.30 deg), k = 0.578.
    * **h from Siegmund's approximation**: ``ARL0 = siegmund_arl(-k, h)``: h = 14.14.
      The shipped default (:data:`DEFAULT_CUSUM_THRESHOLD`, 14.6) is the larger of this
      and the calibration check on the fault-free calibration campaign
      (:data:`CUSUM_CALIBRATION`, 14.59).
    """
    if not (budget_per_hour > 0 and math.isfinite(budget_per_hour)):
        raise ConfigError(f"budget_per_hour must be > 0, got {budget_per_hour!r}")
    if not (detect_within_s > 0 and math.isfinite(detect_within_s)):
        raise ConfigError(f"detect_within_s must be > 0, got {detect_within_s!r}")
    n = _positive_int("n_statistics", n_statistics)
    arl0 = n * 3600.0 / (budget_per_hour * ts_s)
    target = detect_within_s / ts_s

    def h_for(k: float) -> float:
        return _bisect(lambda h: siegmund_arl(-k, h) - arl0, 0.0, 1e4)

    def delay_excess(mu: float) -> float:  # decreasing in mu: negate for _bisect
        k = 0.5 * mu
        return target - siegmund_arl(mu - k, h_for(k))

    mu1 = _bisect(delay_excess, 1e-3, 50.0, 60)
    k = 0.5 * mu1
    return CusumDesign(budget_per_hour, arl0, detect_within_s, mu1, k, h_for(k))


def pair_cusum_peaks(
    residuals_deg: ArrayLike, measured_deg: ArrayLike, config: FaultDetectionConfig, until: int | None = None
) -> tuple[float, float]:
    """Peak of the sequential test's statistic ``max(S⁺, S⁻)`` per pair (inner, outer) [-]
    over a recorded run, replayed with ``config``'s drift, σ, whitening filter and gate
    (:meth:`FaultDetector._cusum`) and nobody supervised: exact up to the run's first
    detection (afterwards the closed loop holds a supervised pair's statistic at 0).

    Args:
        residuals_deg: residual trace, shape (T, 4) [deg].
        measured_deg: measured positions, shape (T, 4) [deg].
        config: the detector's settings (``cusum_check`` need not be on).
        until: replay samples ``0..until-1`` only (default all).
    """
    E = np.asarray(residuals_deg, dtype=float)
    Y = np.asarray(measured_deg, dtype=float)
    if E.ndim != 2 or E.shape[1] != N_SURFACES or Y.shape != E.shape:
        raise FDInputError(
            f"residuals_deg and measured_deg must have the same shape (T, 4), got {E.shape}, {Y.shape}"
        )
    import dataclasses

    cfg = dataclasses.replace(
        config,
        cusum_check=True,
        redundancy_check=False,
        partner_check=False,
        mean_check=False,
        thresholds_deg=(1e300, 1e300, 1e300, 1e300),
    )
    det = FaultDetector(cfg)
    peak = [0.0, 0.0]
    n = E.shape[0] if until is None else max(0, min(int(until), E.shape[0]))
    for k in range(n):
        det.update(E[k], measured_deg=Y[k])
        for q in (0, 1):
            peak[q] = max(peak[q], *det.state.cusum[q])
    return peak[0], peak[1]


def pair_mean_peaks(
    residuals_deg: ArrayLike,
    measured_deg: ArrayLike,
    commands_deg: ArrayLike,
    config: FaultDetectionConfig,
    until: int | None = None,
) -> tuple[float, float]:
    """Peak of the pair-mean test's statistic ``max(S⁺, S⁻)`` per pair (inner, outer) [-]
    over a recorded run, replayed with ``config`` *as it is* (every test, its thresholds,
    and so the identification's freeze at ``h/2`` of both sequential tests,
    :meth:`FaultDetector._mean_test`) and nobody supervised (the command held over the
    first period is taken as the first recorded one; the statistic is held at 0 until the
    windows are full). Two limits: no ``saturated`` mask is replayed (the hold after the
    estimator's saturation rule does not act; the calibration runs fly inside the travel),
    and nothing stops at a flag: the caller's ``until`` ends the replay (at the run's first
    detection for the closed loop's fault-free statistic).

    Replaying with the thresholds out of reach (the session-6 calibration set them to
    1e300) also moves the freeze out of reach: the identification then learns the
    excursions the statistic is made of, which biases the peaks low (issue 8, session 7).

    Args:
        residuals_deg, measured_deg, commands_deg: residual, measured position and command
            traces, shape (T, 4) [deg]; ``commands_deg[t]`` is the command decided at step
            ``t`` (the detector at ``t`` gets ``commands_deg[t - 1]``, held over the period).
        config: the detector's settings (``mean_check`` on, ``cusum_observer`` set).
        until: replay samples ``0..until-1`` only (default all).
    """
    E = np.asarray(residuals_deg, dtype=float)
    Y = np.asarray(measured_deg, dtype=float)
    U = np.asarray(commands_deg, dtype=float)
    if E.ndim != 2 or E.shape[1] != N_SURFACES or Y.shape != E.shape or U.shape != E.shape:
        raise FDInputError(
            f"residuals_deg, measured_deg and commands_deg must have the same shape (T, 4), "
            f"got {E.shape}, {Y.shape}, {U.shape}"
        )
    if not config.mean_check:
        raise ConfigError("pair_mean_peaks needs FaultDetectionConfig.mean_check = True")
    det = FaultDetector(config)
    peak = [0.0, 0.0]
    n = E.shape[0] if until is None else max(0, min(int(until), E.shape[0]))
    for k in range(n):
        det.update(E[k], measured_deg=Y[k], command_deg=U[k - 1] if k > 0 else U[0])
        for q in (0, 1):
            peak[q] = max(peak[q], *det.state.mean[q])
    return peak[0], peak[1]


def budget_split(
    budget_per_hour: float = SEQUENTIAL_BUDGET_PER_HOUR,
    drifts: tuple[float, float] = (DEFAULT_CUSUM_DRIFT, DEFAULT_MEAN_DRIFT),
    *,
    n_statistics: int = 4,
    ts_s: float = CONTROL_PERIOD_S,
    n_grid: int = 1000,
) -> float:
    """Share of the false-alarm budget that minimizes the sequential tests' delays [-].

    Two sequential tests share the budget ``B`` [1/h]: the pair test (drift ``k₁``, a jam
    of one surface) and the pair-mean test (``k₂``, a symmetric jam of a pair), each with
    ``n_statistics`` one-sided CUSUMs. With a share ``f``, test 1 may spend ``f B`` and test
    2 ``(1 - f) B``; each one's h then follows from its ARL0 (``n 3600 / (B_i Ts)``
    samples, :func:`siegmund_arl` at ``δ = -k``) and its mean delay at its design offset
    ``μ = 2k`` is ``D_i = siegmund_arl(k, h_i)``. The two tests watch different fault
    classes, so neither delay may be bought with the other's: the split minimizes the
    sum of the *relative* delays, ``ln D₁ + ln D₂`` (scale-free). Asymptotically
    ``h ≈ ln(2 k² ARL0) / (2k) - 1.166`` and ``D ≈ b / k``, so
    ``d ln D_i / d ln B_i = -1 / (2 k_i b_i)`` and the optimum is
    ``B_i ∝ 1 / (2 k_i b_i)``: each test gets a share in proportion to how much a factor
    of budget buys it. For the shipped drifts (``k₁ = 0.578``, ``b₁ ≈ 15.3``; ``k₂ = 1``,
    ``b₂ ≈ 9.4``) the two weights are nearly equal: ``f ≈ 0.515`` asymptotically (the
    grid optimum of the exact delays is 0.517), and the split
    0.005/h + 0.005/h is 6e-5 off the optimum in ``ln D₁ + ln D₂`` (0.006 % of delay).
    Returns the optimal ``f`` on a grid of ``n_grid`` steps.
    """
    if not (budget_per_hour > 0 and math.isfinite(budget_per_hour)):
        raise ConfigError(f"budget_per_hour must be > 0, got {budget_per_hour!r}")
    n = _positive_int("n_statistics", n_statistics)
    if len(drifts) != 2 or not all(math.isfinite(k) and k > 0 for k in drifts):
        raise ConfigError(f"drifts must be two finite values > 0, got {drifts!r}")
    if _positive_int("n_grid", n_grid) < 2:
        raise ConfigError(f"n_grid must be >= 2, got {n_grid}")

    def cost(f: float) -> float:
        total = 0.0
        for k, share in zip(drifts, (f, 1.0 - f), strict=True):
            arl0 = n * 3600.0 / (share * budget_per_hour * ts_s)
            h = _bisect(lambda x, k=k, arl0=arl0: siegmund_arl(-k, x) - arl0, 0.0, 1e4)
            total += math.log(siegmund_arl(k, h))
        return total

    grid = [i / n_grid for i in range(1, n_grid)]
    return min(grid, key=cost)
