"""FD-MPC supervisor: detection, active diagnosis and reconfiguration (paper, Section 4, Fig. 3).

One explicit state machine per elevator surface (li, ri, lo, ro), driven by the FD output
(:class:`ftmpc.fault_detection.FDOutput`) and the measured surface positions. Its only
lever on the MPC is ``g_θ``, the bounds of the *artificial* reference of each surface,
returned as :attr:`SupervisorDecision.reference_bounds` (absolute, deg). It never touches
the constraints on predicted states and actuators (Remark 10): those stay ``g``.

Modes and transitions of surface i (Ts = 0.04 s; ``t`` passed in, in s)::

    MONITORING --flag at t_f--> DIAGNOSIS       event detected
        δf = measured δ_i(t_f) (clipped to the travel), s = sign e_δi(t_f);
        jammed-side bound := δf ± γ (below), FD window of i cleared (probe start)
    DIAGNOSIS --after n_probe_steps (τ = N·Ts)-->
        J_i >= J_i^th : STUCK                    event diagnosed_stuck
                        both bounds := δf, for good (Section 4.4)
        J_i <  J_i^th : STALL_LOAD               event diagnosed_stall_load
                        jammed-side bound := δf ∓ α (Section 4.5)
    STALL_LOAD --|δ_i^m - δf| > α--> MONITORING  events stall_load_ended, bounds_restored
        bounds := original (g_θ = g, Section 4.7), FD window of i cleared, detection
        re-armed (after an optional hold-off)
    STUCK: terminal.

Issue-8 extensions (:class:`SupervisorConfig`, all off by default; the controller's
default turns them on, :data:`ftmpc.controller.ROBUST_SUPERVISOR`): the probe's *commands*
pinned at δf ± γ (γ sized from the stuck-residual gain, :func:`ftmpc.controller.
diagnosis_design`), δf from the jam plateau of a position window, a one-sided *active*
stall-end check (commands pushed into the jammed side for K of every P steps, the jammed
side closed at δf in between), a stuck fault on top of a stall load probed again, relapses
reported. Returned as :attr:`SupervisorDecision.command_bounds` next to ``g_θ``.

The sign rule (Section 4.2, Fig. 1, 2.2), derived
--------------------------------------------------
``e_δi = δ^m - δ^p``. ``e > 0`` means the surface stays *above* where the nominal model
puts it: it was commanded lower and did not get there. The jam is on the **lower** side:
a stall load then leaves it the reduced range ``[δf, upper]`` (Section 2.2), a stuck
surface ``{δf}``. ``e < 0`` is the mirror case: the upper side is jammed.

*Reconfiguration for diagnosis* must make the two root causes look different in the
residual (Section 4.3: stall if J falls below the threshold, "because the controller
showed that the jammed elevator can still move within its reduced bounds"; stuck if J stays
above it, "because the faulty elevator was unable to reach the tightened bound"). The probe
must therefore ask for motion *into the side that is still free*: for ``e > 0`` the lower
bound of the artificial reference becomes ``δf + γ`` (tightened: γ inside the reduced
range). A stall-loaded surface follows (residual decays, J < J^th); a stuck one cannot, its
residual stays ~γ for τ (that is why "γ must be large enough to let the residual exceed the
threshold for a stuck elevator"; NOTES-diagnosis.md: "the stuck residual during the probe
scales with gamma"). ``δf - γ`` would instead ask for motion into the jammed side, which
neither a stuck nor a stall-loaded surface can give: no discrimination. For ``e < 0`` the
upper bound becomes ``δf - γ``.

*Reconfiguration for stall-load start* sets the same bound to ``δf - α`` (``e > 0``;
``δf + α`` for ``e < 0``): "a α larger feasible region ... but not yet the original bound"
(Section 4.5). The artificial reference may now go α beyond the jam into the jammed side,
so a surface released from the stall load can move there and the end test
``|δ^m - δf| > α`` of Section 4.6 can fire (Remark 8: with α = 0 it never could).
NOTES-diagnosis.md: that test is marginal by construction (a released surface settles *on*
the α bound); :attr:`SupervisorConfig.stall_end_threshold_deg` and
:attr:`SupervisorConfig.stall_end_two_sided` are the knobs, with the paper's values as
defaults.

A sign of exactly 0 at detection cannot come from :class:`~ftmpc.fault_detection.FaultDetector`
(a flag needs a nonzero window, and its sign falls back to the newest nonzero sample); if
it is passed anyway it is treated as +1 (lower side jammed), an arbitrary documented choice.

Several surfaces are handled independently (Remark 9). This module is pure (no plant, no
solver): :func:`supervise` maps ``(config, state, inputs)`` to ``(next state, decision)``;
:class:`Supervisor` holds the state for the closed loop. Order of use in one step: see
:mod:`ftmpc.fault_detection`. Note: γ, α, τ are the paper's symbols; this α is a deflection
margin [deg], not the angle of attack.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import CONTROL_PERIOD_S, MODEL_ACTUATORS, SURFACES
from ftmpc import _kernels
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.fault_detection import FaultDetectionConfig, FDOutput, FlagReason

if TYPE_CHECKING:
    from ftmpc._kernels.supervisor import QuietStep

N_SURFACES: Final[int] = len(SURFACES)

_K = _kernels.load("supervisor")
"""The compiled quiet step (``ftmpc/_kernels/supervisor.pyx``), or None: Python runs it."""

DEFAULT_TRAVEL_DEG: Final[tuple[tuple[float, float], ...]] = tuple(
    (MODEL_ACTUATORS[s].min_deg, MODEL_ACTUATORS[s].max_deg) for s in SURFACES
)
"""Original bounds (lower, upper) per surface [deg], read from the one actuator table
``aircraft.parameters.MODEL_ACTUATORS`` (A320: 30 deg trailing edge up, 17 deg down)."""

PAPER_GAMMA_DEG: Final[float] = 0.01 * (DEFAULT_TRAVEL_DEG[0][1] - DEFAULT_TRAVEL_DEG[0][0])
"""γ of the paper (Section 5: 1 % of the command range) for the default travel: 0.47 deg."""

ROBUST_GAMMA_DEG: Final[float] = 0.6
"""γ that NOTES-diagnosis.md found robust to 0.05 deg measurement noise (the alternative)."""

PAPER_N_PROBE_STEPS: Final[int] = 20
"""τ = N·Ts with N = 20 (Section 5): 0.8 s."""


class SupervisorInputError(FtmpcError, ValueError):
    """Bad input to :func:`supervise`: shape, non-finite value, or time not increasing."""


class SupervisionMode(StrEnum):
    """Scheme run by the supervisor (SPEC Section 5 baselines)."""

    ACTIVE = "active"
    """The paper's scheme: detection, reconfiguration for diagnosis, stuck / stall load."""
    NO_RECONFIGURATION = "no-reconfiguration"
    """Baseline: FD computed, detections recorded as events, bounds never changed."""
    PASSIVE = "passive"
    """Baseline: detection without active diagnosis. It cannot tell stuck from stall load,
    so it assumes the conservative case, a stuck surface: both bounds := δf at detection,
    for good (events ``detected`` then ``diagnosed_stuck`` in the same step). Conservative
    because it never asks a jammed surface for travel it may not have; the price is the
    permanent loss of a surface whose stall load would have ended."""


class Mode(Enum):
    """Mode of one surface (Fig. 3)."""

    MONITORING = "monitoring"
    """Detection armed (Section 4.1); bounds are the original ones."""
    DIAGNOSIS = "diagnosis"
    """Reconfiguration for diagnosis (Section 4.2): jammed-side bound at δf ± γ for τ."""
    STUCK = "stuck"
    """Reconfiguration for stuck fault (Section 4.4): both bounds at δf; terminal."""
    STALL_LOAD = "stall_load"
    """Stall load active (Sections 4.5-4.6): jammed-side bound at δf ∓ α."""


class EventKind(StrEnum):
    """Kinds of :class:`SupervisorEvent`; the values are the exact strings."""

    DETECTED = "detected"
    DIAGNOSED_STUCK = "diagnosed_stuck"
    DIAGNOSED_STALL_LOAD = "diagnosed_stall_load"
    STALL_LOAD_ENDED = "stall_load_ended"
    BOUNDS_RESTORED = "bounds_restored"


@dataclass(frozen=True)
class SupervisorEvent:
    """Something the supervisor decided: at time ``t`` [s], on ``surface`` (li/ri/lo/ro).

    ``detail``: ``key=value`` pairs separated by spaces (not compared). ``detected``:
    ``reason`` (``threshold`` | ``redundancy`` | ``partner``; ``_relapse`` appended after
    a declared stall-load end), ``statistic_deg`` (the J that fired) and
    ``threshold_deg`` (``J_i^th``, or the redundancy bar ``max(floor, ratio max_j J_j)``),
    plus ``delta_f_deg`` and ``side``. ``diagnosed_*``: ``statistic_deg`` (J at ``t_f + τ``)
    and ``threshold_deg``. ``stall_load_ended``: ``check`` (1: during an active check).
    ``detected`` with ``reason=stuck_on_stall`` is a new jam flagged on a surface under
    stall load (it is re-probed).
    """

    t: float
    surface: str
    kind: EventKind
    detail: str = field(default="", compare=False)


def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return out


def _integer(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class SupervisorConfig:
    """Settings of the supervisor (paper, Section 4 and 5), validated on construction.

    Attributes:
        mode: :class:`SupervisionMode` or its string ("active", "no-reconfiguration",
            "passive").
        travel_deg: original bounds ``g`` of the artificial reference per surface,
            ``(lower, upper)`` [deg], li, ri, lo, ro; lower < upper.
        gamma_deg: γ, probe margin of the reconfiguration for diagnosis (Section 4.2) [deg].
            Default: the paper's 1 % of the command range, 0.01 * (17 + 30) = 0.47 deg
            (:data:`PAPER_GAMMA_DEG`). NOTES-diagnosis.md measured 0.6 deg
            (:data:`ROBUST_GAMMA_DEG`) to be robust to 0.05 deg sensor noise where ~0.3 deg
            was not; tune it with the thresholds. Must be > 0 and smaller than every range.
        alpha_deg: α, margin of the stall-load bound (Section 4.5) [deg] — not the angle of
            attack. None (default) means 3γ (Section 5). Must be > γ: right after the probe
            a stall-loaded surface sits at least γ off δf, and α <= γ would end the stall
            load at once (the paper picks α "large enough to avoid false alarms in the
            detection of the stall-load end right after the diagnosis phase").
        n_probe_steps: τ in samples of Ts [-]; default 20 (τ = N·Ts = 0.8 s, Section 5).
        stall_end_threshold_deg: the stall load ends when ``|δ^m - δf|`` exceeds this [deg].
            None (default) means α (Section 4.6). A released surface settles on the α bound
            (NOTES-diagnosis.md), so a value a little below α makes the end test less
            marginal. Must be in (γ, α].
        stall_end_two_sided: True (paper): end on ``|δ^m - δf| > threshold`` on either side.
            False: only a move past the jam into the jammed side counts (NOTES-diagnosis.md:
            the two-sided test declared ends while the stall was still active when the
            manoeuvre moved the surface off the jam on the free side).
        rearm_holdoff_steps: after a stall-load end, FD flags of the surface are ignored for
            this many steps before detection re-arms [-]; the surface counts as under
            supervision meanwhile. Default 0 (the paper re-arms at once; the FD window is
            cleared at the end anyway, which removed the spurious re-probes of
            NOTES-diagnosis.md).
        gamma_per_surface_deg: γ per surface li, ri, lo, ro [deg], overriding ``gamma_deg``
            (None: ``gamma_deg`` for all). The controller sizes it from the thresholds
            and the stuck-residual gain (:func:`ftmpc.controller.diagnosis_design`).

    Issue-8 extensions (all off by default = the paper's scheme; the controller turns
    them on, see :data:`ftmpc.controller.ROBUST_SUPERVISOR`):

        probe_command_bound: during the probe the suspect surface's trajectory *commands*
            (the MPC's ``u_0..u_{N-1}``, not only ``g_θ``) are pinned at δf ± γ (γ into the
            free side), and in STALL_LOAD bounded at δf (the jammed side closed). Only
            bounding them on the jammed side let the MPC wind a stuck surface's command
            6 deg into the free side (its effective position never followed), and the
            other surfaces' compensation took nz 0.075 g past its limit in the paper's
            stuck scenario; pinned, the probe is a designed step of γ. Without it the MPC
            pushed 45-90 % of the probe commands of a stall-loaded surface into its jam
            in turbulence, and the surface was called stuck (NOTES-diagnosis.md). With
            the bound a stuck surface's residual settles at ``g_stuck γ`` and a stall-
            loaded one follows: the decision is designed, not incidental. In STUCK the
            commands are pinned at δf (the MPC option documented in
            :meth:`ftmpc.mpc.TrackingMPC.set_command_bounds`).
        delta_f_from_window: δf is the jam plateau of the last ``n_position_window``
            measured positions (:func:`_jam_plateau`: the median position over the samples
            whose residual shows the jam), instead of the one (noisy, delayed) sample at
            detection, which may already have left the jam.
        n_position_window: samples of that window [-].
        position_noise_std_deg: std of the position sensor noise the design assumes [deg].
        stall_check_period_steps: 0 (paper): the stall-load end test is passive
            (``|δ^m - δf| > threshold``). P > 0: an *active* check every P steps asks for
            travel on the jammed side (the first at once, at the diagnosis): for
            ``stall_check_steps`` steps the commands are
            bounded ``stall_check_deg`` beyond the stall reference (δf, or the
            jammed-side-safe reference of ``_stall_reference`` when the residual did not
            show the jam) into the jammed side; the end is declared when the measured
            position passes that reference by ``stall_end_threshold`` on the jammed
            side (one-sided: free-side turbulence cannot fool it; a still jammed surface
            cannot get there). Worst-case delay ≈ (P - K) Ts + the surface's
            response (and at most the time already spent in the probe, if the stall load
            ended during it). Requires ``probe_command_bound``.
        stall_check_steps: K, length of one check [-] (< P).
        stall_check_deg: how far the check asks into the jammed side [deg].
        stall_check_clear_steps: the FD window of the stall-loaded surface is cleared this
            many steps after each check (the check's residual and the command's return
            must not be read as a new fault) [-].
        stall_redetect: in STALL_LOAD, an FD flag outside the checks (window full, cleared
            after the check) means the surface does not follow commands on its free side
            either: a stuck fault on top of the stall load. The surface is probed again
            (event ``detected`` with ``reason=stuck_on_stall``).
        supervised_floor_deg: issue 8, 0 (default) = off. A ``redundancy`` or ``partner``
            flag of a surface the supervisor itself moves (in STALL_LOAD: the stuck-on-stall
            re-detection; in MONITORING after a declared stall end of the surface or of its
            pair partner: the relapse, or the partner the MPC rebalances) counts only
            if the surface's ``J_i`` reaches this floor [deg RMS]. Those two checks are
            scale-free (ratio to the other pair, difference to the partner) above the FD's
            floor; the supervisor's own steps (the check's 1-deg push, the return after an
            end) leave an actuator-model mismatch in the suspect's residual that the other
            surfaces do not have. With sensor noise the FD's noise floor (0.060 deg) is
            above this floor and the gate never acts; noiseless the FD floor is 0.006 deg and
            the mismatch (up to 0.048 deg measured on calm noiseless calibration manoeuvres)
            passed it: a relapse loop every 1.44 s. The controller's design
            (``ftmpc.controller._apply_design``) sets it to the noise floor at the design
            sensor noise, 0.0598 deg (README issue 8).
    """

    mode: SupervisionMode = SupervisionMode.ACTIVE
    travel_deg: tuple[tuple[float, float], ...] = DEFAULT_TRAVEL_DEG
    gamma_deg: float = PAPER_GAMMA_DEG
    alpha_deg: float | None = None
    n_probe_steps: int = PAPER_N_PROBE_STEPS
    stall_end_threshold_deg: float | None = None
    stall_end_two_sided: bool = True
    rearm_holdoff_steps: int = 0
    gamma_per_surface_deg: tuple[float, float, float, float] | None = None
    probe_command_bound: bool = False
    delta_f_from_window: bool = False
    n_position_window: int = 10
    position_noise_std_deg: float = 0.02
    stall_check_period_steps: int = 0
    stall_check_steps: int = 4
    stall_check_deg: float = 1.0
    stall_check_clear_steps: int = 3
    stall_redetect: bool = False
    supervised_floor_deg: float = 0.0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", SupervisionMode(self.mode))
        except ValueError:
            raise ConfigError(
                f"SupervisorConfig.mode must be one of "
                f"{', '.join(repr(m.value) for m in SupervisionMode)}, got {self.mode!r}"
            ) from None
        self._validate_travel()
        gamma = _number("SupervisorConfig.gamma_deg", self.gamma_deg)
        min_range = min(hi - lo for lo, hi in self.travel_deg)
        if not 0.0 < gamma < min_range:
            raise ConfigError(
                f"SupervisorConfig.gamma_deg must be in (0, {min_range}) (the smallest "
                f"travel range), got {gamma}"
            )
        object.__setattr__(self, "gamma_deg", gamma)
        if self.alpha_deg is not None:
            alpha = _number("SupervisorConfig.alpha_deg", self.alpha_deg)
            if alpha <= gamma:
                raise ConfigError(
                    f"SupervisorConfig.alpha_deg must be > gamma_deg = {gamma} (else the "
                    f"stall load ends right after diagnosis), got {alpha}"
                )
            object.__setattr__(self, "alpha_deg", alpha)
        object.__setattr__(
            self, "n_probe_steps", _integer("SupervisorConfig.n_probe_steps", self.n_probe_steps, 1)
        )
        if not isinstance(self.stall_end_two_sided, bool):
            raise ConfigError(
                f"SupervisorConfig.stall_end_two_sided must be a bool, got {self.stall_end_two_sided!r}"
            )
        self._validate_extensions(min_range)
        if self.stall_end_threshold_deg is not None:
            thr = _number("SupervisorConfig.stall_end_threshold_deg", self.stall_end_threshold_deg)
            # Two-sided, a stall-loaded surface sits >= γ off δf right after the probe, so
            # the threshold must exceed γ; one-sided only the jammed side counts.
            low = max(self.gammas) if self.stall_end_two_sided else 0.0
            if not low < thr <= min(self.alpha_of(i) for i in range(N_SURFACES)):
                raise ConfigError(
                    f"SupervisorConfig.stall_end_threshold_deg must be in ({low}, alpha], got {thr}"
                )
            object.__setattr__(self, "stall_end_threshold_deg", thr)
        object.__setattr__(
            self,
            "rearm_holdoff_steps",
            _integer("SupervisorConfig.rearm_holdoff_steps", self.rearm_holdoff_steps, 0),
        )

    def _validate_extensions(self, min_range: float) -> None:
        g = self.gamma_per_surface_deg
        if g is not None:
            if isinstance(g, (str, bytes)) or not isinstance(g, Sequence) or len(g) != N_SURFACES:
                raise ConfigError(
                    f"SupervisorConfig.gamma_per_surface_deg must be {N_SURFACES} "
                    f"numbers ({', '.join(SURFACES)}), got {g!r}"
                )
            vals = tuple(
                _number(f"SupervisorConfig.gamma_per_surface_deg[{s}]", v)
                for s, v in zip(SURFACES, g, strict=True)
            )
            for s, v in zip(SURFACES, vals, strict=True):
                if not 0.0 < v < min_range:
                    raise ConfigError(
                        f"SupervisorConfig.gamma_per_surface_deg[{s}] must be in (0, {min_range}), got {v}"
                    )
                if self.alpha_deg is not None and self.alpha_deg <= v:
                    raise ConfigError(f"SupervisorConfig.alpha_deg must be > gamma of {s} = {v}")
            object.__setattr__(self, "gamma_per_surface_deg", vals)
        for name in ("probe_command_bound", "delta_f_from_window", "stall_redetect"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"SupervisorConfig.{name} must be a bool, got {getattr(self, name)!r}")
        for name, minimum in (
            ("n_position_window", 1),
            ("stall_check_period_steps", 0),
            ("stall_check_steps", 1),
            ("stall_check_clear_steps", 0),
        ):
            object.__setattr__(self, name, _integer(f"SupervisorConfig.{name}", getattr(self, name), minimum))
        for name in ("position_noise_std_deg", "stall_check_deg", "supervised_floor_deg"):
            v = _number(f"SupervisorConfig.{name}", getattr(self, name))
            if v < 0.0 or (name == "stall_check_deg" and v == 0.0):
                raise ConfigError(f"SupervisorConfig.{name} must be > 0, got {v}")
            object.__setattr__(self, name, v)
        p = self.stall_check_period_steps
        if p:
            if not self.probe_command_bound:
                raise ConfigError(
                    "SupervisorConfig.stall_check_period_steps > 0 needs "
                    "probe_command_bound (the check bounds the commands)"
                )
            if not self.stall_check_steps + self.stall_check_clear_steps < p:
                raise ConfigError(
                    f"SupervisorConfig: stall_check_steps + stall_check_clear_steps "
                    f"({self.stall_check_steps} + {self.stall_check_clear_steps}) must be < "
                    f"stall_check_period_steps ({p})"
                )
            if self.stall_end_two_sided:
                raise ConfigError(
                    "SupervisorConfig: the active stall-end check is one-sided; "
                    "set stall_end_two_sided = False"
                )

    @property
    def gammas(self) -> tuple[float, ...]:
        """γ per surface in force [deg]."""
        if self.gamma_per_surface_deg is None:
            return (float(self.gamma_deg),) * N_SURFACES
        return tuple(float(v) for v in self.gamma_per_surface_deg)

    def alpha_of(self, i: int) -> float:
        """α of surface ``i`` in force [deg]: ``alpha_deg``, or 3 γ_i when it is None."""
        return 3.0 * self.gammas[i] if self.alpha_deg is None else float(self.alpha_deg)

    def _validate_travel(self) -> None:
        travel = self.travel_deg
        if isinstance(travel, (str, bytes)) or not isinstance(travel, Sequence) or len(travel) != N_SURFACES:
            raise ConfigError(
                f"SupervisorConfig.travel_deg must be {N_SURFACES} (lower, upper) pairs "
                f"({', '.join(SURFACES)}), got {travel!r}"
            )
        pairs = []
        for s, pair in zip(SURFACES, travel, strict=True):
            if isinstance(pair, (str, bytes)) or not isinstance(pair, Sequence) or len(pair) != 2:
                raise ConfigError(
                    f"SupervisorConfig.travel_deg[{s}] must be a (lower, upper) pair, got {pair!r}"
                )
            lo = _number(f"SupervisorConfig.travel_deg[{s}] lower", pair[0])
            hi = _number(f"SupervisorConfig.travel_deg[{s}] upper", pair[1])
            if not lo < hi:
                raise ConfigError(
                    f"SupervisorConfig.travel_deg[{s}] must have lower < upper, got ({lo}, {hi})"
                )
            pairs.append((lo, hi))
        object.__setattr__(self, "travel_deg", tuple(pairs))

    @property
    def alpha(self) -> float:
        """α in force [deg]: ``alpha_deg``, or 3γ when it is None."""
        return 3.0 * self.gamma_deg if self.alpha_deg is None else float(self.alpha_deg)

    @property
    def stall_end_threshold(self) -> float:
        """Threshold of the stall-load end test in force [deg] (α unless set)."""
        if self.stall_end_threshold_deg is None:
            return self.alpha
        return float(self.stall_end_threshold_deg)

    @property
    def tau_s(self) -> float:
        """τ [s] = n_probe_steps · Ts."""
        return self.n_probe_steps * CONTROL_PERIOD_S

    @property
    def original_bounds(self) -> NDArray[np.float64]:
        """``g``: the original bounds, shape (4, 2) [deg], columns (lower, upper)."""
        return np.array(self.travel_deg, dtype=float)


def check_timing(fd_config: FaultDetectionConfig, config: SupervisorConfig) -> None:
    """Check that the FD window fits inside the probe: ``n_eval <= n_probe_steps``.

    The window is cleared at probe start, so at the diagnosis instant ``t_f + τ`` it holds
    only probe residuals iff N_eval <= τ/Ts; otherwise J is diluted by the cleared (zero)
    slots and a stuck surface drifts toward a stall diagnosis (NOTES-diagnosis.md). The
    recommendation is N_eval <= τ/(2 Ts) (defaults 10 <= 20/2), so the window skips the
    probe's transient; that is not enforced.

    Raises:
        ConfigError: naming both fields.
    """
    if fd_config.n_eval > config.n_probe_steps:
        raise ConfigError(
            f"FaultDetectionConfig.n_eval ({fd_config.n_eval}) must be <= "
            f"SupervisorConfig.n_probe_steps ({config.n_probe_steps})"
        )


@dataclass(frozen=True)
class SurfaceSupervision:
    """State of one surface's state machine.

    Attributes:
        mode: current :class:`Mode`.
        lower_deg, upper_deg: its artificial-reference bounds in force [deg].
        delta_f_deg: δf, measured position at detection (clipped to the travel) [deg], or
            None if never detected.
        stall_ref_deg: the jam position the stall-load reconfiguration (bounds, checks,
            end test) works from (:func:`_stall_reference`) [deg], or None.
        jam_sign: s = sign e_δ at detection: +1 the lower side is jammed, -1 the upper
            side; 0 if never detected.
        t_detected: t_f [s] of the last detection, or None.
        steps_in_mode: steps completed in the current mode [-].
        holdoff_steps: remaining re-arm hold-off steps after a stall-load end [-].
        flag_latched: the FD flag of the previous step (no-reconfiguration baseline:
            detections are recorded on the flag's rising edge).
        cmd_lower_deg, cmd_upper_deg: bounds of the MPC's trajectory commands in force
            [deg] (the travel unless ``probe_command_bound``).
        stall_ended_once: a stall-load end was declared on this surface (a later jam is a
            relapse; reported in the detection event).
    """

    mode: Mode
    lower_deg: float
    upper_deg: float
    cmd_lower_deg: float = -math.inf
    cmd_upper_deg: float = math.inf
    delta_f_deg: float | None = None
    stall_ref_deg: float | None = None
    jam_sign: int = 0
    t_detected: float | None = None
    steps_in_mode: int = 0
    holdoff_steps: int = 0
    flag_latched: bool = False
    stall_ended_once: bool = False


_SURFACE_FIELDS: Final[frozenset[str]] = frozenset(f.name for f in dataclasses.fields(SurfaceSupervision))


def _evolve(s: SurfaceSupervision, **changes: object) -> SurfaceSupervision:
    """``dataclasses.replace(s, **changes)`` without its per-call introspection (this runs
    for every surface at every step). :class:`SurfaceSupervision` has no ``__post_init__``,
    so copying the field values is all ``replace`` would do."""
    assert _SURFACE_FIELDS.issuperset(changes), sorted(set(changes) - _SURFACE_FIELDS)
    new = object.__new__(SurfaceSupervision)
    fields_ = new.__dict__
    fields_.update(s.__dict__)
    fields_.update(changes)
    return new


@dataclass(frozen=True)
class SupervisorState:
    """State of the supervisor: one :class:`SurfaceSupervision` per surface, and the time of
    the last step (None before the first)."""

    surfaces: tuple[SurfaceSupervision, ...]
    t_last: float | None = None
    positions: NDArray[np.float64] | None = None
    """Last ``n_position_window`` measured positions and FD residuals, newest last (this
    step's included), shape (n, 8): columns li, ri, lo, ro positions then residuals [deg]
    (``delta_f_from_window``; None before the first step or when off). Never modified in
    place: each step makes a new array."""


def initial_state(config: SupervisorConfig) -> SupervisorState:
    """Every surface monitoring, with its original bounds."""
    return SupervisorState(
        surfaces=tuple(
            SurfaceSupervision(
                mode=Mode.MONITORING, lower_deg=lo, upper_deg=hi, cmd_lower_deg=lo, cmd_upper_deg=hi
            )
            for lo, hi in config.travel_deg
        )
    )


@dataclass(frozen=True, eq=False)
class SupervisorDecision:
    """What the supervisor decided at time ``t``: for the MPC, the FD and the estimator.

    Attributes:
        t: time of the step [s].
        reference_bounds: ``g_θ`` per surface, shape (4, 2), columns (lower, upper),
            absolute [deg]; lower <= upper, inside the original travel.
        modes: :class:`Mode` per surface.
        events: events of this step, in order.
        under_supervision: surfaces that will not be armed, healthy monitors at the next
            step: mode other than MONITORING, or a re-arm hold-off still running. Shape (4,)
            bool. Pass it to the next ``FaultDetector.update(..., supervised=...)`` (they
            are not healthy comparators). An estimator may also freeze the elevator
            disturbance of these surfaces.
        clear_fd_window: surfaces whose FD window the caller must clear now (probe start at
            detection; stall-load end), shape (4,) bool.
        reset_disturbance: surfaces whose elevator disturbance estimate the caller should
            reset now (every transition of that surface: detection, diagnosis, stall-load
            end), shape (4,) bool; NOTES-diagnosis.md: a disturbance winding up against a
            pinned bound made the QP infeasible.
        command_bounds: bounds of the MPC's trajectory commands per surface, shape (4, 2),
            absolute [deg] (the travel unless ``probe_command_bound``).
    """

    t: float
    reference_bounds: NDArray[np.float64]
    modes: tuple[Mode, ...]
    events: tuple[SupervisorEvent, ...]
    under_supervision: NDArray[np.bool_]
    clear_fd_window: NDArray[np.bool_]
    reset_disturbance: NDArray[np.bool_]
    command_bounds: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if self.command_bounds is None:
            object.__setattr__(self, "command_bounds", np.array(self.reference_bounds))
        arrays = (
            "reference_bounds",
            "under_supervision",
            "clear_fd_window",
            "reset_disturbance",
            "command_bounds",
        )
        for name in arrays:
            arr: NDArray[np.generic] = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def _from_owned(
        cls,
        t: float,
        reference_bounds: NDArray[np.float64],
        modes: tuple[Mode, ...],
        events: tuple[SupervisorEvent, ...],
        under_supervision: NDArray[np.bool_],
        clear_fd_window: NDArray[np.bool_],
        reset_disturbance: NDArray[np.bool_],
        command_bounds: NDArray[np.float64],
    ) -> SupervisorDecision:
        """For :func:`supervise`: arrays that nothing else holds are frozen in place instead
        of copied."""
        out = object.__new__(cls)
        for arr in (reference_bounds, under_supervision, clear_fd_window, reset_disturbance, command_bounds):
            arr.setflags(write=False)
        # (= object.__setattr__ per field: a frozen dataclass's fields live in __dict__)
        out.__dict__.update(
            t=t,
            reference_bounds=reference_bounds,
            modes=modes,
            events=events,
            under_supervision=under_supervision,
            clear_fd_window=clear_fd_window,
            reset_disturbance=reset_disturbance,
            command_bounds=command_bounds,
        )
        return out

    @property
    def lower_deg(self) -> NDArray[np.float64]:
        """Lower bounds of ``g_θ``, shape (4,) [deg]."""
        return self.reference_bounds[:, 0]

    @property
    def upper_deg(self) -> NDArray[np.float64]:
        """Upper bounds of ``g_θ``, shape (4,) [deg]."""
        return self.reference_bounds[:, 1]


def _vector(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (N_SURFACES,):
        raise SupervisorInputError(f"{name} must have shape (4,) in order {SURFACES}, got {arr.shape}")
    if not all(map(math.isfinite, arr.tolist())):  # (= np.isfinite(arr).all(), faster on 4)
        raise SupervisorInputError(f"{name} must be finite, got {arr}")
    return arr


@dataclass
class _Step:
    """Outputs being accumulated for one surface during one step."""

    events: list[tuple[EventKind, str]] = field(default_factory=list)
    clear_window: bool = False
    reset_disturbance: bool = False


def _probe_bounds(config: SupervisorConfig, i: int, delta_f: float, sign: int) -> tuple[float, float]:
    """Reconfiguration for diagnosis (Section 4.2): the jammed-side bound moves γ into the
    free side of δf (see the module docstring for the sign rule)."""
    lo0, hi0 = config.travel_deg[i]
    gamma = config.gammas[i]
    if sign > 0:  # failed to go lower: lower side jammed -> ask for δ >= δf + γ
        return min(delta_f + gamma, hi0), hi0
    return lo0, max(delta_f - gamma, lo0)  # upper side jammed -> δ <= δf - γ


def _stall_bounds(config: SupervisorConfig, i: int, delta_f: float, sign: int) -> tuple[float, float]:
    """Reconfiguration for stall-load start (Section 4.5): the jammed-side bound moves α
    beyond δf into the jammed side; the other bound stays original."""
    lo0, hi0 = config.travel_deg[i]
    alpha = config.alpha_of(i)
    if sign > 0:
        return max(delta_f - alpha, lo0), hi0
    return lo0, min(delta_f + alpha, hi0)


def _closed_side(config: SupervisorConfig, i: int, bound: float, sign: int) -> tuple[float, float]:
    """Command bounds with the jammed side closed at ``bound`` (the free side open)."""
    lo0, hi0 = config.travel_deg[i]
    b = min(max(bound, lo0), hi0)
    return (b, hi0) if sign > 0 else (lo0, b)


def _check_bounds(config: SupervisorConfig, i: int, delta_f: float, sign: int) -> tuple[float, float]:
    """Active stall-end check: commands at least ``stall_check_deg`` into the jammed side."""
    lo0, hi0 = config.travel_deg[i]
    if sign > 0:
        return lo0, max(delta_f - config.stall_check_deg, lo0)
    return min(delta_f + config.stall_check_deg, hi0), hi0


def _ref(s: SurfaceSupervision) -> float:
    """The stall-load reference of ``s`` (:func:`_stall_reference`; δf if unset)."""
    assert s.delta_f_deg is not None  # invariant: STALL_LOAD is entered with δf set
    return s.delta_f_deg if s.stall_ref_deg is None else s.stall_ref_deg


def _stall_ended(config: SupervisorConfig, s: SurfaceSupervision, measured: float) -> bool:
    """Detection of the end of stall load (Section 4.6): ``|δ^m - δ_ref| > threshold``, or
    only on the jammed side (``stall_end_two_sided = False``); ``δ_ref`` is the stall
    reference (:func:`_stall_reference`: δf unless the residual did not show the jam)."""
    ref = _ref(s)
    dev = measured - ref
    thr = config.stall_end_threshold
    if config.stall_end_two_sided:
        return abs(dev) > thr
    return dev < -thr if s.jam_sign > 0 else dev > thr


def _noise_bar(config: SupervisorConfig) -> float:
    """The residual a sample must reach to show a jam [deg]: 3 σ_r, with σ_r = 1.13 σ the
    residual's noise std for position noise σ (:func:`ftmpc.fault_detection.residual_noise_gain`
    of the default observers)."""
    return 3.0 * 1.13 * config.position_noise_std_deg


def _rest_band(config: SupervisorConfig) -> float:
    """Two samples of one resting position differ by less than this [deg]: ``3 sqrt(2) σ``
    (99.7 % of the difference of two noisy samples), at least 1e-3 (noiseless sensors)."""
    return max(3.0 * math.sqrt(2.0) * config.position_noise_std_deg, 1e-3)


def _jam_plateau(
    config: SupervisorConfig,
    window: NDArray[np.float64] | None,
    i: int,
    measured: float,
    sign: int,
    *,
    at_rest: bool = True,
) -> float:
    """δf (``delta_f_from_window``, else the measurement at detection): the jam plateau.

    The samples that show the jam are those whose residual points to the jammed side with
    at least half the window's largest such residual (and 3 σ_r of noise, σ_r = 1.13 σ,
    :func:`ftmpc.fault_detection.residual_noise_gain`): a surface shows the jam only while
    commanded into it, and then it sits at δf. Pre-onset samples with a large mismatch
    residual under fast commands are not on the plateau (validation case 50: taking the
    median of all jam-showing samples gave δf 0.9 deg off and a first stall diagnosis of
    a stuck surface; the window's jammed-side extreme failed the same way), and a stall-
    loaded surface that already left the jam keeps its last jam samples.

    The anchor of the plateau is the jammed-side extreme of the *newest episode* (the last
    run of consecutive jam-showing samples), not its newest sample. The residual is the
    observer's output and lags the surface: when the command returns to the free side the
    surface leaves the jam at once, while the residual keeps showing the jam until the
    actuator model's position, wound up into the jammed side, has come back (a few
    samples, :func:`ftmpc.fault_detection.stuck_residual_gain`'s observer). During an
    episode the surface is therefore either held at δf or leaving it toward the free side;
    it cannot be beyond δf on the jammed side (the travel is clipped there), so the
    episode's jammed-side extreme is its sample nearest δf (to the noise, ~2σ toward the
    jammed side at worst, which the probe's γ >> 2σ absorbs). Anchoring on the newest
    sample put δf on the free side by however far the surface had gone: validation with
    the gust feed-forward, case 278 (lo, upper side jammed at -1.661 deg, detection at
    4.16 s while the surface was leaving at 20 deg/s): δf -2.200 deg, 0.54 deg off, more
    than the one-sided end test's 0.5 deg, so the first active check, which takes the
    still-jammed surface back to its true jam, declared the end while the stall load was
    active and the surface relapsed. The plateau is then the episode's samples within
    ``3 sqrt(2) σ`` of the anchor (the surface does not move while jammed); δf is their
    median.

    **Only samples at rest** (session 7). The argument above assumes the episode's samples
    were taken at the jam. A surface stuck *while moving* toward the free side of the jam
    the detection finds was on the jammed side just before it, and under a command reversal
    the residual already points there (the model turns first; the measurement is 0.04 s
    late): gust feed-forward validation, case 169 (ri stuck at -2.054 deg, found by the
    pair-mean test 0.07 s after the onset) took its sample at -1.355 deg, 0.70 deg on the
    jammed side, and the stuck probe ratio fell from the design's 2.5 to 1.11 (an error on
    the jammed side of ``(1 - 1/2.5) γ`` puts it at the threshold). A jammed surface does
    not move, so a plateau sample has a neighbour within the same ``3 sqrt(2) σ`` band
    (the difference of two noisy samples of one position: 99.7 %); the anchor is taken
    over the episode's samples at rest. With none at rest while the surface is at rest now
    (a shallow jam the residual shows only below the noise, case 219: li stuck at 0.192,
    the episode one pre-onset sample at -0.129), δf is the median of the newest resting run
    within the band of the newest sample; a surface moving now (leaving its jam, case 278)
    keeps the episode's jammed-side extreme. The newest-rest fallback only when the residual
    does not show the jam (``0.5 peak`` below the noise bar, as :func:`_stall_reference`).
    ``at_rest=False`` gives the session-6 rule (the episode's jammed-side extreme over all
    its samples), which :func:`_stall_reference` keeps as a bound: a surface that touched
    its jam and came to rest on the free side while the residual still showed the jam has
    its rest sample "at rest" and jam-showing, which puts this δf on the free side (harmless
    for the probe, an early end for the end test: review of session 7)."""
    if window is None or not config.delta_f_from_window:
        return measured
    n = window.shape[1] // 2
    pos, res = window[:, i], sign * window[:, n + i]
    peak = float(res.max())
    bar = max(0.5 * peak, _noise_bar(config))
    show = np.flatnonzero(res >= bar)
    if show.size == 0:
        return measured
    first = show.size - 1  # the newest episode: the last run of consecutive samples
    while first > 0 and show[first - 1] == show[first] - 1:
        first -= 1
    idx = show[first:]
    band = _rest_band(config)
    step = np.abs(np.diff(pos))  # |Δ position| between consecutive samples [deg]
    still = np.zeros(pos.shape[0], dtype=bool)  # a neighbour within the band: not moving
    still[1:] |= step <= band
    still[:-1] |= step <= band
    resting = idx[still[idx]] if at_rest else idx[:0]
    shown = 0.5 * peak >= _noise_bar(config)
    if at_rest and resting.size == 0 and still[-1] and not shown:  # the surface is at rest:
        start = pos.shape[0] - 1  # its newest run of resting samples
        while start > 0 and step[start - 1] <= band:
            start -= 1
        rest = pos[start:]
        return float(np.median(rest[np.abs(rest - pos[-1]) <= band]))
    episode = pos[resting] if resting.size else pos[idx]
    anchor = float(episode[int(np.argmin(sign * episode))])  # the jammed-side extreme
    plateau = episode[np.abs(episode - anchor) <= band]
    return float(np.median(plateau))


def _stall_reference(
    config: SupervisorConfig, window: NDArray[np.float64] | None, i: int, delta_f: float, sign: int
) -> float:
    """The jam position the stall-load reconfiguration works from (bounds, active checks,
    end test) [deg]: δf (:func:`_jam_plateau`), or, when the residual does not show the
    jam, the jammed-side-most of δf and the window's position bound (session 7).

    **Two consumers, opposite tolerances.** The probe (DIAGNOSIS) pins the commands at
    δf ± γ into the free side: an error of δf on the *free* side only makes the step
    larger (a stuck surface's residual grows, a stall-loaded one still follows), while an
    error on the *jammed* side of more than ``(1 - 1/2.5) γ`` brings the pinned command
    so close to a stuck surface that its residual drops below J^th (the design puts it at
    2.5 J^th): the probe needs δf from the residual, biased to the free side. The one-sided
    end test (STALL_LOAD) declares the end when the surface passes δf by 0.5 deg on the
    jammed side, and its active check asks 1 deg beyond δf: an error on the free side of
    more than 0.5 deg ends a stall load that is still active (the check takes the still-
    jammed surface back to its jam), while an error on the jammed side only asks the check
    deeper (a released surface still follows it, a jammed one still stops at its jam): the
    end test needs a reference biased to the jammed side.

    **When the residual does not show the jam** (the window's largest jam-pointing
    residual below twice the noise bar, ``0.5 peak < 3 σ_r``: the regime of the sequential
    tests, which detect a shallow jam from many samples each below the noise), the samples
    :func:`_jam_plateau` keeps are noise or the departure from the jam, and δf can be far
    on the free side: campaign_200 case 55 (li+ri stall load at +1.047 deg, the command only
    0.05-0.15 deg beyond it, pair-mean detection at 22.80 s while ri was leaving at
    11 deg/s): δf = 0.32 deg, 0.73 deg off, and the first active check declared the end
    4 s before the release; the session-6 issue-8 branch's validation case 144: 0.61 deg,
    then a relapse. The bound the stall load itself sets is on the jammed side: the
    surface cannot pass its jam there, so the window's jammed-side extreme position is the
    jam whenever the window holds a sample at it, and lies beyond it only through samples
    before the onset (measured on the validation: up to 1.6 deg, which is why the probe
    must not use it: taken for the probe too it turned 20 of 423 stuck surfaces into first
    stall-load diagnoses). The bound ``B`` is the median of the window's samples within
    ``3 sqrt(2) σ`` of that extreme; the jam ``J`` then lies between δf and ``B``.

    **The least deep safe reference.** The end test fires when the surface passes the
    reference by ``thr`` (``stall_end_threshold``, 0.5 deg) on the jammed side; a still-
    jammed surface reads ``J`` plus noise. Every reference at most ``thr - 3 sqrt(2) σ``
    (0.415 deg at σ = 0.02) on the free side of ``J`` is safe against an early end with the
    noise margin of one sample; since ``J <= B``, ``B - (thr - 3 sqrt(2) σ)`` is, whatever
    ``J``. A deeper reference costs end delay (a released surface must travel further
    into the former jammed side: measured, taking ``B`` itself made two validation ends
    0.8 s later, one past 1 s). So the reference is that least deep safe bound, or δf
    where δf is deeper still: ``max(δf, B - (thr - 3 sqrt(2) σ))`` in depth toward the
    jammed side (taking δf there keeps the probe's and the stall load's reference one
    value whenever that is safe)."""
    if window is None or not config.delta_f_from_window:
        return delta_f
    n = window.shape[1] // 2
    pos, res = window[:, i], sign * window[:, n + i]
    if 0.5 * float(res.max()) >= _noise_bar(config):  # the residual located the plateau:
        old = _jam_plateau(config, window, i, delta_f, sign, at_rest=False)  # session-6 rule
        return old if -sign * old > -sign * delta_f else delta_f  # the deeper of the two
    band = _rest_band(config)
    anchor = float(pos[int(np.argmin(sign * pos))])  # the window's jammed-side extreme
    bound = float(np.median(pos[np.abs(pos - anchor) <= band]))
    # depth = how far toward the jammed side (-sign x); the jam J lies in [δf, bound]
    need = -sign * bound - max(config.stall_end_threshold - band, 0.0)
    depth = max(-sign * delta_f, need)
    lo0, hi0 = config.travel_deg[i]
    return min(max(-sign * depth, lo0), hi0)


def _fmt(**kv: object) -> str:
    return " ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in kv.items())


def _detection_detail(fd: FDOutput, i: int, delta_f: float, sign: int, reason: str | None = None) -> str:
    r = fd.reasons[i]
    j_i = float(fd.residual_rms[i])
    if reason is None:
        reason = str(r.value) if r is not None else "threshold"
    bars = fd.redundancy_bar_deg if r in (FlagReason.REDUNDANCY, FlagReason.PARTNER) else fd.thresholds_deg
    thr = float(bars[i])
    if r is FlagReason.PARTNER:
        j_i = float(fd.partner_statistic_deg[i])
    extra: dict[str, object] = {}
    if r in (FlagReason.CUSUM, FlagReason.MEAN):  # statistic_deg/threshold_deg: J and J^th; S in σ
        extra["cusum"] = float(fd.cusum_statistic[i])
    return _fmt(
        reason=reason,
        statistic_deg=j_i,
        threshold_deg=thr,
        delta_f_deg=delta_f,
        side="lower" if sign > 0 else "upper",
        **extra,
    )


def _enter_diagnosis(
    config: SupervisorConfig,
    i: int,
    s: SurfaceSupervision,
    t: float,
    fd: FDOutput,
    measured: float,
    window: NDArray[np.float64] | None,
    out: _Step,
    reason: str | None = None,
) -> SurfaceSupervision:
    """Detection at ``t_f``: δf, side, probe bounds (Section 4.2)."""
    lo0, hi0 = config.travel_deg[i]
    sign = int(fd.residual_sign[i]) or 1  # 0 cannot come from FaultDetector; see module doc
    delta_f = min(max(_jam_plateau(config, window, i, measured, sign), lo0), hi0)
    out.events.append((EventKind.DETECTED, _detection_detail(fd, i, delta_f, sign, reason)))
    out.clear_window = True
    out.reset_disturbance = True
    common: dict[str, object] = {
        "delta_f_deg": delta_f,
        "stall_ref_deg": _stall_reference(config, window, i, delta_f, sign),
        "jam_sign": sign,
        "t_detected": t,
        "steps_in_mode": 0,
        "flag_latched": True,
    }
    if config.mode is SupervisionMode.PASSIVE:
        # Cannot tell stuck from stall: assume the conservative case, stuck.
        out.events.append((EventKind.DIAGNOSED_STUCK, ""))
        c_lo, c_hi = (delta_f, delta_f) if config.probe_command_bound else (lo0, hi0)
        return _evolve(
            s,
            mode=Mode.STUCK,
            lower_deg=delta_f,
            upper_deg=delta_f,
            cmd_lower_deg=c_lo,
            cmd_upper_deg=c_hi,
            **common,
        )
    lo, hi = _probe_bounds(config, i, delta_f, sign)
    if config.probe_command_bound:
        # The probe's command: pinned γ into the free side (a designed step, see
        # SupervisorConfig.probe_command_bound).
        c = min(max(delta_f + sign * config.gammas[i], lo0), hi0)
        c_lo, c_hi = c, c
    else:
        c_lo, c_hi = lo0, hi0
    return _evolve(
        s, mode=Mode.DIAGNOSIS, lower_deg=lo, upper_deg=hi, cmd_lower_deg=c_lo, cmd_upper_deg=c_hi, **common
    )


def _supervised_flag(config: SupervisorConfig, i: int, fd: FDOutput) -> bool:
    """FD flag of a surface the supervisor moves itself (relapse, stuck on stall): a
    ``redundancy`` or ``partner`` flag needs ``J_i >= supervised_floor_deg``
    (:attr:`SupervisorConfig.supervised_floor_deg`); other reasons pass unchanged."""
    if not fd.flagged[i]:
        return False
    r = fd.reasons[i]
    if r in (FlagReason.REDUNDANCY, FlagReason.PARTNER):
        return float(fd.residual_rms[i]) >= config.supervised_floor_deg
    return True


def _advance_surface(
    config: SupervisorConfig,
    i: int,
    s: SurfaceSupervision,
    t: float,
    fd: FDOutput,
    measured: float,
    out: _Step,
    window: NDArray[np.float64] | None = None,
    partner_restored: bool = False,
) -> SurfaceSupervision:
    """One step of surface ``i``'s state machine (Fig. 3). Pure apart from filling ``out``.

    ``partner_restored``: the other surface of ``i``'s pair had a stall-load end declared
    (its commands differed from ``i``'s while it was supervised and the MPC rebalances
    the pair after the end, so ``i``'s flags pass :func:`_supervised_flag` too)."""
    flagged = bool(fd.flagged[i])
    replace = _evolve

    if config.mode is SupervisionMode.NO_RECONFIGURATION:
        # Baseline: record detections on the flag's rising edge; never reconfigure.
        if flagged and not s.flag_latched:
            lo0, hi0 = config.travel_deg[i]
            sign = int(fd.residual_sign[i]) or 1
            delta_f = min(max(_jam_plateau(config, window, i, measured, sign), lo0), hi0)
            out.events.append((EventKind.DETECTED, _detection_detail(fd, i, delta_f, sign)))
            return replace(s, flag_latched=True, t_detected=t, delta_f_deg=delta_f, jam_sign=sign)
        return replace(s, flag_latched=flagged)

    if s.mode is Mode.MONITORING:
        if s.holdoff_steps > 0:
            return replace(s, holdoff_steps=s.holdoff_steps - 1, flag_latched=flagged)
        if s.stall_ended_once or partner_restored:
            flagged = _supervised_flag(config, i, fd)
        if not flagged:
            return replace(s, steps_in_mode=s.steps_in_mode + 1, flag_latched=False)
        reason = None
        if s.stall_ended_once:
            r = fd.reasons[i]
            reason = (str(r.value) if r is not None else "threshold") + "_relapse"
        return _enter_diagnosis(config, i, s, t, fd, measured, window, out, reason)

    if s.mode is Mode.DIAGNOSIS:
        steps = s.steps_in_mode + 1
        if steps < config.n_probe_steps:
            return replace(s, steps_in_mode=steps, flag_latched=flagged)
        # Diagnosis of the root cause at t_f + τ (Section 4.3).
        assert s.delta_f_deg is not None  # invariant: DIAGNOSIS is entered with δf set
        out.reset_disturbance = True
        j_i, thr = float(fd.residual_rms[i]), float(fd.thresholds_deg[i])
        detail = _fmt(statistic_deg=j_i, threshold_deg=thr, ratio=j_i / thr)
        if j_i >= thr:
            out.events.append((EventKind.DIAGNOSED_STUCK, detail))
            lo0, hi0 = config.travel_deg[i]
            c_lo, c_hi = (s.delta_f_deg, s.delta_f_deg) if config.probe_command_bound else (lo0, hi0)
            return replace(
                s,
                mode=Mode.STUCK,
                lower_deg=s.delta_f_deg,
                upper_deg=s.delta_f_deg,
                cmd_lower_deg=c_lo,
                cmd_upper_deg=c_hi,
                steps_in_mode=0,
                flag_latched=flagged,
            )
        out.events.append((EventKind.DIAGNOSED_STALL_LOAD, detail))
        ref = _ref(s)
        lo, hi = _stall_bounds(config, i, ref, s.jam_sign)
        if config.stall_check_period_steps:  # the first active check starts at once
            c_lo, c_hi = _check_bounds(config, i, ref, s.jam_sign)
            out.clear_window = True
        elif config.probe_command_bound:
            c_lo, c_hi = _closed_side(config, i, ref, s.jam_sign)
        else:
            c_lo, c_hi = config.travel_deg[i]
        return replace(
            s,
            mode=Mode.STALL_LOAD,
            lower_deg=lo,
            upper_deg=hi,
            cmd_lower_deg=c_lo,
            cmd_upper_deg=c_hi,
            steps_in_mode=0,
            flag_latched=flagged,
        )

    if s.mode is Mode.STALL_LOAD:
        assert s.delta_f_deg is not None
        steps = s.steps_in_mode + 1
        P, K = config.stall_check_period_steps, config.stall_check_steps
        if _stall_ended(config, s, measured):
            in_check = P > 0 and (s.steps_in_mode % P) <= K
            out.events.append((EventKind.STALL_LOAD_ENDED, _fmt(check=int(in_check))))
            out.events.append((EventKind.BOUNDS_RESTORED, ""))
            out.clear_window = True
            out.reset_disturbance = True
            lo0, hi0 = config.travel_deg[i]
            return replace(
                s,
                mode=Mode.MONITORING,
                lower_deg=lo0,
                upper_deg=hi0,
                cmd_lower_deg=lo0,
                cmd_upper_deg=hi0,
                steps_in_mode=0,
                holdoff_steps=config.rearm_holdoff_steps,
                flag_latched=False,
                stall_ended_once=True,
            )
        if not P:
            return replace(s, steps_in_mode=steps, flag_latched=flagged)
        # Cycle of P steps from the diagnosis: K steps of check (commands pushed into the
        # jammed side), then the jammed side closed. ``prev_c``: the cycle position of the
        # commands in force over the last period; ``c``: of the commands decided now.
        prev_c, c = s.steps_in_mode % P, steps % P
        quiet_from = K + config.stall_check_clear_steps
        if config.stall_redetect and _supervised_flag(config, i, fd) and prev_c > quiet_from:
            # The FD window was cleared after the check and is full again (else no flag):
            # the surface does not follow commands on its free side either: a stuck
            # fault on top of the stall load. Probe again from here.
            return _enter_diagnosis(config, i, s, t, fd, measured, window, out, "stuck_on_stall")
        if c < K:
            c_lo, c_hi = _check_bounds(config, i, _ref(s), s.jam_sign)
        else:
            c_lo, c_hi = _closed_side(config, i, _ref(s), s.jam_sign)
        if c == quiet_from:
            out.clear_window = True
        return replace(s, steps_in_mode=steps, flag_latched=flagged, cmd_lower_deg=c_lo, cmd_upper_deg=c_hi)

    # STUCK: terminal (Section 4.4: "the last reconfiguration for the stuck elevator").
    return replace(s, steps_in_mode=s.steps_in_mode + 1, flag_latched=flagged)


def _push_positions(
    config: SupervisorConfig,
    state: SupervisorState,
    measured: NDArray[np.float64],
    residual: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    if not config.delta_f_from_window:
        return None
    prev = state.positions
    if prev is None:
        row = np.concatenate((measured, residual))
        out = np.tile(row, (config.n_position_window, 1))
        out[:, N_SURFACES:] = 0.0
        out[-1] = row
        return out
    new = np.empty(prev.shape)  # (float64, as prev: np.tile of the float rows above)
    new[:-1] = prev[1:]
    new[-1, :N_SURFACES] = measured  # (= new[-1] = concatenate((measured, residual)))
    new[-1, N_SURFACES:] = residual
    return new


_ALL_MONITORING: Final[tuple[Mode, ...]] = (Mode.MONITORING,) * N_SURFACES


def _read_only_false() -> NDArray[np.bool_]:
    # over immutable bytes: neither the array nor its base can be made writable again
    return np.frombuffer(bytes(N_SURFACES), dtype=np.bool_)


NO_SURFACE: Final[NDArray[np.bool_]] = _read_only_false()
"""The quiet step's masks (no surface supervised, no window to clear, no disturbance to
reset): one read-only all-False array shared by every quiet decision (decision arrays are
read-only anyway, :meth:`SupervisorDecision._from_owned`)."""


def _next_state(
    surfaces: tuple[SurfaceSupervision, ...], t: float, positions: NDArray[np.float64] | None
) -> SupervisorState:
    """``SupervisorState(surfaces, t, positions)`` without the frozen dataclass's per-field
    ``object.__setattr__`` (it has no ``__post_init__``; issue 10: this runs every step)."""
    new = object.__new__(SupervisorState)
    new.__dict__.update(surfaces=surfaces, t_last=t, positions=positions)
    return new


def _all_quiet(surfaces: tuple[SurfaceSupervision, ...]) -> bool:
    """Every surface monitoring with no re-arm hold-off running (the quiet step)."""
    for s in surfaces:  # noqa: SIM110 (a loop: all() over a generator is slower here)
        if s.mode is not Mode.MONITORING or s.holdoff_steps != 0:
            return False
    return True


def _count_quiet_step(s: SurfaceSupervision) -> SurfaceSupervision:
    """``_evolve(s, steps_in_mode=s.steps_in_mode + 1, flag_latched=False)``, the quiet
    step's only change, without the keyword dict and its field check (issue 10)."""
    new = object.__new__(SurfaceSupervision)
    fields_ = new.__dict__
    fields_.update(s.__dict__)
    fields_["steps_in_mode"] = s.steps_in_mode + 1
    fields_["flag_latched"] = False
    return new


def _quiet_decision(
    t: float, surfaces: tuple[SurfaceSupervision, ...], previous: SupervisorDecision | None
) -> SupervisorDecision:
    """The quiet step's decision: every surface monitoring, no event, no mask set, the
    bounds in force unchanged. The bound arrays of ``previous`` (the decision that produced
    the state this step started from, so the same bounds: :func:`_supervise`) are reused;
    they are read-only. Without it they are built from ``surfaces``."""
    if previous is None:
        ref = np.array([[s.lower_deg, s.upper_deg] for s in surfaces])
        cmd = np.array([[s.cmd_lower_deg, s.cmd_upper_deg] for s in surfaces])
        ref.setflags(write=False)
        cmd.setflags(write=False)
    else:
        ref, cmd = previous.reference_bounds, previous.command_bounds  # type: ignore[assignment]
    out = object.__new__(SupervisorDecision)
    out.__dict__.update(
        t=t,
        reference_bounds=ref,
        modes=_ALL_MONITORING,
        events=(),
        under_supervision=NO_SURFACE,
        clear_fd_window=NO_SURFACE,
        reset_disturbance=NO_SURFACE,
        command_bounds=cmd,
    )
    return out


def supervise(
    config: SupervisorConfig,
    state: SupervisorState,
    t: float,
    fd_output: FDOutput,
    measured_delta_deg: ArrayLike,
) -> tuple[SupervisorState, SupervisorDecision]:
    """One supervisor step (Section 4, Fig. 3), pure: returns the next state and the decision.

    Args:
        config: the settings.
        state: the state before this step (:func:`initial_state` at the start).
        t: time of this step [s]; strictly increasing from step to step.
        fd_output: this step's FD output.
        measured_delta_deg: measured surface positions δ^m, shape (4,) [deg] (as the
            controller sees them, i.e. after its delay compensation, if any).

    Raises:
        SupervisorInputError: bad shape, non-finite value, or ``t`` not increasing.
    """
    return _supervise(config, state, t, fd_output, measured_delta_deg, None)


def _supervise(
    config: SupervisorConfig,
    state: SupervisorState,
    t: float,
    fd_output: FDOutput,
    measured_delta_deg: ArrayLike,
    previous: SupervisorDecision | None,
) -> tuple[SupervisorState, SupervisorDecision]:
    """:func:`supervise`, given ``previous``: the decision returned with ``state`` (a
    decision's bounds are those of the surfaces of the state returned with it). On the
    quiet step (every surface monitoring, nothing flagged), where the bounds cannot change,
    its read-only bound arrays are reused instead of rebuilt (issue 10; the same values).
    Private: only :class:`Supervisor`, which holds a state and the decision returned with it
    together, passes one (a decision of another run at the same ``t`` would pass the check
    below); ignored unless ``previous.t == state.t_last``."""
    if not isinstance(fd_output, FDOutput):
        raise SupervisorInputError(f"fd_output must be an FDOutput, got {type(fd_output).__name__}")
    t = float(t)
    if not math.isfinite(t):
        raise SupervisorInputError(f"t must be finite, got {t}")
    if state.t_last is not None and not t > state.t_last:
        raise SupervisorInputError(f"t must increase: got {t} after {state.t_last}")
    measured = _vector("measured_delta_deg", measured_delta_deg)
    if len(state.surfaces) != N_SURFACES:
        raise SupervisorInputError(f"state must have 4 surfaces, got {len(state.surfaces)}")
    positions = _push_positions(config, state, measured, fd_output.residual_deg)

    if (
        config.mode is not SupervisionMode.NO_RECONFIGURATION
        and True not in fd_output.flagged.tolist()  # (= not flagged.any(), faster on 4)
        and _all_quiet(state.surfaces)
    ):
        # Nearly every step: all surfaces monitoring, nothing flagged. Each surface only
        # counts the step (what _advance_surface does in that case); no events, no masks.
        s0, s1, s2, s3 = state.surfaces
        quiet = (_count_quiet_step(s0), _count_quiet_step(s1), _count_quiet_step(s2), _count_quiet_step(s3))
        if previous is not None and (state.t_last is None or previous.t != state.t_last):
            previous = None
        return _next_state(quiet, t, positions), _quiet_decision(t, quiet, previous)

    surfaces: list[SurfaceSupervision] = []
    events: list[SupervisorEvent] = []
    clear = np.zeros(N_SURFACES, dtype=bool)
    reset = np.zeros(N_SURFACES, dtype=bool)
    measured_l = measured.tolist()
    window = positions
    for i, s in enumerate(state.surfaces):
        out = _Step()
        partner_restored = state.surfaces[i ^ 1].stall_ended_once  # pairs (li, ri), (lo, ro)
        new = _advance_surface(config, i, s, t, fd_output, measured_l[i], out, window, partner_restored)
        # Invariant (every mode): travel_lo <= lower <= upper <= travel_hi, same for the
        # command bounds.
        lo0, hi0 = config.travel_deg[i]
        assert lo0 <= new.lower_deg <= new.upper_deg <= hi0, (i, new)
        assert lo0 <= new.cmd_lower_deg <= new.cmd_upper_deg <= hi0, (i, new)
        surfaces.append(new)
        if out.events:
            events.extend(SupervisorEvent(t=t, surface=SURFACES[i], kind=k, detail=d) for k, d in out.events)
        clear[i] = out.clear_window
        reset[i] = out.reset_disturbance

    next_state = _next_state(tuple(surfaces), t, positions)
    decision = SupervisorDecision._from_owned(
        t=t,
        reference_bounds=np.array([[s.lower_deg, s.upper_deg] for s in surfaces]),
        modes=tuple(s.mode for s in surfaces),
        events=tuple(events),
        under_supervision=np.array([s.mode is not Mode.MONITORING or s.holdoff_steps > 0 for s in surfaces]),
        clear_fd_window=clear,
        reset_disturbance=reset,
        command_bounds=np.array([[s.cmd_lower_deg, s.cmd_upper_deg] for s in surfaces]),
    )
    return next_state, decision


def _quiet_kernel(config: SupervisorConfig) -> QuietStep | None:
    """The compiled quiet branch of :func:`_supervise` for ``config``
    (``ftmpc/_kernels/supervisor.pyx``, issue 10), or None (not built,
    ``FTMPC_KERNELS=python``): it returns None itself on any step that is not quiet, and
    the Python function runs."""
    if _K is None:
        return None
    return _K.QuietStep(
        config.mode is not SupervisionMode.NO_RECONFIGURATION,
        bool(config.delta_f_from_window),
        int(config.n_position_window),
        FDOutput,
        Mode.MONITORING,
        SurfaceSupervision,
        SupervisorState,
        SupervisorDecision,
        _ALL_MONITORING,
        NO_SURFACE,
    )


class Supervisor:
    """Holds a :class:`SupervisorState` for the closed loop; :func:`supervise` does the work.

    Args:
        config: the settings.
        fd_config: if given, checked against ``config`` with :func:`check_timing`.
    """

    def __init__(
        self,
        config: SupervisorConfig | None = None,
        *,
        fd_config: FaultDetectionConfig | None = None,
    ) -> None:
        self.config = SupervisorConfig() if config is None else config
        if fd_config is not None:
            check_timing(fd_config, self.config)
        self._state = initial_state(self.config)
        self._last: SupervisorDecision | None = None  # the decision returned with _state

    @property
    def config(self) -> SupervisorConfig:
        """The configuration in force."""
        return self._config

    @config.setter
    def config(self, config: SupervisorConfig) -> None:
        # the compiled quiet step holds the configuration's mode and window settings:
        # rebuilt with every new configuration, so both paths always use the same one
        self._config = config
        self._kquiet = _quiet_kernel(config)

    def __getstate__(self) -> dict[str, object]:
        # a copy or pickle of the last decision comes back with writable arrays (numpy drops
        # write=False), which the quiet step would then hand out as read-only: the first
        # step after a restore rebuilds them instead (the same values). The compiled quiet
        # step is rebuilt from this module's constants (__setstate__).
        state = {**self.__dict__, "_last": None}
        state.pop("_kquiet", None)
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        if "config" in state:  # (a supervisor pickled before config was a property)
            state["_config"] = state.pop("config")
        self.__dict__.update(state)
        self._kquiet = _quiet_kernel(self.config)

    @property
    def state(self) -> SupervisorState:
        """The current state (immutable; safe to keep as a snapshot)."""
        return self._state

    @property
    def reference_bounds(self) -> NDArray[np.float64]:
        """``g_θ`` in force, shape (4, 2) [deg] (the original bounds before the first step)."""
        return np.array([[s.lower_deg, s.upper_deg] for s in self._state.surfaces])

    @property
    def modes(self) -> tuple[Mode, ...]:
        """Mode per surface."""
        return tuple(s.mode for s in self._state.surfaces)

    def reset(self) -> None:
        """Back to :func:`initial_state`."""
        self._state = initial_state(self.config)
        self._last = None

    def step(self, t: float, fd_output: FDOutput, measured_delta_deg: ArrayLike) -> SupervisorDecision:
        """Advance one step; see :func:`supervise`. The quiet step runs compiled when the
        kernel is built (:func:`_quiet_kernel`; the same objects and bits)."""
        k = self._kquiet
        if k is not None:
            res = k.step(self._state, t, fd_output, measured_delta_deg, self._last)
            if res is not None:
                self._state, self._last = res
                return res[1]
        self._state, decision = _supervise(
            self.config, self._state, t, fd_output, measured_delta_deg, self._last
        )
        self._last = decision
        return decision
