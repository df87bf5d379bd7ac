"""The campaign TOML grammar: tables, keys, distributions -> a validated :class:`CampaignSpec`.

A campaign file (stdlib :mod:`tomllib`) has these tables; every key is optional except
``[campaign] seed`` (and ``cases`` unless a grid sets it). Unknown tables or keys, and bad
values, raise :class:`~ftmpc.errors.ConfigError` naming them before anything runs::

    [campaign]
    name = "small"           # default: the file's stem
    cases = 20               # number of cases (default with a grid: the grid's size)
    seed = 2024              # root of every derived seed
    duration_s = 15.0        # run length [s]
    plant = "linear"         # jsbsim | linear | both
    realizations = 0         # 0: every case its own turbulence/noise realization;
                             # N > 0: a pool of N, shared between cases (and their
                             # fault-free twins, which are then run once per realization)

    [flight]
    point = { altitude_ft = 12500, cas_kt = 335 }        # or { choice = [{...}, {...}] }

    [reference]
    preset = "paper"         # the paper's doublets (ftmpc.scenarios), or instead:
    # doublets = [{ start_s = 0.04, half_s = 5.0, amplitude_g = 0.3 }]
    amplitude_scale = 1.0    # multiplies every doublet amplitude (a dimension)
    nz_limits_g = [0.8, 1.2]

    [fault]
    kind = { choice = ["none", "stuck", "stall_load"], weights = [1, 2, 2] }
    surfaces = { choice = ["inner", "outer", "li", "ro"] }   # inner, outer, all, li..ro, "li+lo"
    time_s = { uniform = [1.0, 8.0] }                        # onset [s]
    stall_duration_s = { uniform = [1.0, 5.0] }              # [s]; inf: lasts the run
    side = "auto"                                            # auto | positive | negative

    [environment]
    turbulence = { choice = ["none", "light"] }

    [sensors]
    delay_frames = 4         # every channel's delay [0.01-s frames] (a dimension)
    noise_std = { nz = 0.002, q = 0.0005 }   # base noise per channel (channel units)
    noise_scale = 1.0        # multiplies noise_std (a dimension)

    [controller]
    baseline = "none"        # none | no-reconfiguration | passive
    osqp_time_limit_s = 0.0  # 0: off (see below)
    thresholds_deg = [...]   # FD thresholds li, ri, lo, ro; default the shipped ones
    tightening = true
    solver = "daqp"          # MPC QP backend osqp | daqp; default the package's (MPCConfig)

    [statistics]
    nz_tolerance_g = 0.01
    confidence = 0.95

A *dimension* (``point``, ``amplitude_scale``, ``kind``, ``surfaces``, ``time_s``,
``stall_duration_s``, ``side``, ``turbulence``, ``delay_frames``, ``noise_scale``) takes a
plain value or a distribution table: ``{ choice = [...], weights = [...] }`` (weights
optional), ``{ uniform = [low, high] }`` (continuous dimensions only) or ``{ grid = [...] }``.
Grid dimensions span a Cartesian product (the last grid dimension varies fastest, in the
order above); case ``i`` takes grid point ``i mod G`` and draws its random dimensions.

The full format, every key with its default: ``docs/campaign-format.md``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from aircraft.errors import PlantError
from aircraft.flight_point import FlightPoint
from aircraft.parameters import INNER, OUTER, SURFACES
from aircraft.plant import TURBULENCE_LEVELS
from aircraft.signals import SENSOR_CHANNELS
from ftmpc.baselines import BASELINES
from ftmpc.calibration import shipped_thresholds
from ftmpc.campaign._json import jsonable
from ftmpc.campaign.stats import DEFAULT_NZ_TOLERANCE_G
from ftmpc.config import check_number, from_mapping
from ftmpc.control.mpc.config import SOLVERS, MPCConfig
from ftmpc.errors import ConfigError
from ftmpc.fault_detection import MEAN_CHECK, REDUNDANCY_CHECK, REDUNDANCY_POLICIES
from ftmpc.scenarios import (
    FAULT_TIME_S,
    NZ_LIMITS_G,
    PAPER_REFERENCE,
    STALL_DURATION_S,
    Doublet,
    Reference,
)

PLANT_CHOICES = ("jsbsim", "linear", "both")
FAULT_KIND_CHOICES = ("none", "stuck", "stall_load")
SIDE_CHOICES = ("auto", "positive", "negative")
SURFACE_GROUPS: dict[str, tuple[str, ...]] = {"inner": INNER, "outer": OUTER, "all": SURFACES}
"""Named surface sets; a single surface or ``"a+b"`` combinations are accepted too."""
REFERENCE_PRESETS: dict[str, Reference] = {"paper": PAPER_REFERENCE, "none": Reference(())}
MAX_CASES = 10_000_000
DIST_KINDS = ("fixed", "choice", "uniform", "grid")


# --- distributions ------------------------------------------------------------------------
@dataclass(frozen=True)
class Dist:
    """A distribution over one campaign dimension.

    Attributes:
        kind: ``fixed`` (one value), ``choice`` (random pick, optional ``weights``),
            ``uniform`` (``values = (low, high)``, continuous) or ``grid`` (every value).
        values: the values (already converted to the dimension's type).
        weights: relative weights of a ``choice`` (>= 0, not all 0); None: equal.
    """

    kind: str
    values: tuple[Any, ...]
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in DIST_KINDS:
            raise ConfigError(f"unknown distribution {self.kind!r}; expected one of {DIST_KINDS}")
        object.__setattr__(self, "values", tuple(self.values))
        if not self.values:
            raise ConfigError(f"empty distribution ({self.kind} = [])")
        if self.kind == "fixed" and len(self.values) != 1:
            raise ConfigError("a fixed value is one value")
        if self.kind == "uniform":
            if len(self.values) != 2:
                raise ConfigError(f"uniform needs [low, high], got {list(self.values)}")
            lo, hi = self.values
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (lo, hi)) or not (
                math.isfinite(lo) and math.isfinite(hi) and lo <= hi
            ):
                raise ConfigError(f"uniform needs finite low <= high, got {list(self.values)}")
        if self.weights is not None:
            if self.kind != "choice":
                raise ConfigError("weights apply to a choice only")
            w = tuple(float(x) for x in self.weights)
            if len(w) != len(self.values):
                raise ConfigError(f"{len(w)} weights for {len(self.values)} choices")
            if any(not math.isfinite(x) or x < 0 for x in w) or sum(w) <= 0:
                raise ConfigError(f"weights must be finite, >= 0 and not all 0, got {list(w)}")
            object.__setattr__(self, "weights", w)

    @classmethod
    def fixed(cls, value: Any) -> Dist:
        """One value."""
        return cls("fixed", (value,))

    def support(self) -> tuple[Any, ...]:
        """Values to validate: every value, or the two ends of a uniform."""
        return self.values

    def sample(self, rng: np.random.Generator) -> Any:
        """One draw (``grid`` is resolved by the caller)."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "uniform":
            lo, hi = self.values
            return float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        if self.kind == "choice":
            p = None if self.weights is None else np.asarray(self.weights) / sum(self.weights)
            return self.values[int(rng.choice(len(self.values), p=p))]
        raise ConfigError("a grid dimension is not sampled")

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        vals = [
            dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v  # type: ignore[arg-type]
            for v in self.values
        ]
        d: dict[str, Any] = {"kind": self.kind, "values": vals}
        if self.weights is not None:
            d["weights"] = list(self.weights)
        return d


def resolve_surfaces(label: str) -> tuple[str, ...]:
    """Surfaces of a label: ``inner``, ``outer``, ``all``, a surface, or ``"li+lo"``.

    Raises:
        ConfigError: naming an unknown surface or a repeated one.
    """
    if not isinstance(label, str):
        raise ConfigError(f"surfaces must be names, got {label!r}")
    if label in SURFACE_GROUPS:
        return SURFACE_GROUPS[label]
    parts = [p.strip() for p in label.split("+")]
    for p in parts:
        if p not in SURFACES:
            raise ConfigError(
                f"unknown surface {p!r}; expected one of {', '.join(SURFACES)}, a group "
                f"({', '.join(SURFACE_GROUPS)}) or a combination like 'li+lo'"
            )
    if len(set(parts)) != len(parts):
        raise ConfigError(f"surface repeated in {label!r}")
    return tuple(s for s in SURFACES if s in parts)


# --- controller part ----------------------------------------------------------------------
PAPER_TIGHTENING = "paper"
"""The spelling of "no back-off, the paper's ε_nl tightening" for
:attr:`ControllerSpec.nz_violation_probability` (TOML has no null; ``MPCConfig``'s None)."""


@dataclass(frozen=True)
class ControllerSpec:
    """The controller settings a campaign may change (the rest is the package's default).

    Attributes:
        baseline: ``none`` (active scheme), ``no-reconfiguration`` or ``passive``.
        osqp_time_limit_s: OSQP's wall-clock limit [s]; 0 = off (module docstring).
        thresholds_deg: FD thresholds li, ri, lo, ro [deg RMS]; None: the shipped ones.
        tightening: the eps_nl tightening of (7e).
        solver: the MPC's QP backend (``osqp`` or ``daqp``); None: the package default
            (:attr:`ftmpc.control.mpc.MPCConfig.solver`), resolved when the campaign starts
            and part of its identity like the thresholds.
        nz_violation_probability: the chance-constrained nz back-off's designed violation
            probability per sample (:attr:`ftmpc.control.mpc.MPCConfig.nz_violation_probability`,
            issue 9), in (0, 0.5), or ``"paper"`` (:data:`PAPER_TIGHTENING`: no back-off,
            the paper's ε_nl tightening of (7e); TOML has no null); None: the package
            default (p = 0.03 since session 4), resolved when the campaign starts
            (:meth:`resolved`: the number, or ``"paper"`` if the default were None) and
            part of its identity like the solver. Left out of the spec's dictionary when
            None (``campaign.json`` of a spec as written).
        model_schedule: true: the prediction model switched on the measured CAS
            (:class:`ftmpc.control.model_schedule.ModelScheduleConfig` defaults, issue 12
            item 3b); false (default): the fixed trim-point model. Left out of the spec's
            dictionary when false (identity of earlier campaigns kept).
        gust_feed_forward: true (default since session 7, as the controller's): the gust
            nz feed-forward (``EstimatorConfig(gust_state=True,
            gust_nz_stages=GUST_FEED_FORWARD_STAGES)``, issue 9; ``docs/gust_floor.md``
            section 4); false: the estimator without it (``EstimatorConfig()``, the
            default up to session 6). Left out of the spec's dictionary when false: a
            campaign made before session 7 resumes only with BOTH
            ``gust_feed_forward = false`` (unless it set it true) AND
            ``redundancy_check = true``; without them its identity differs (as its results
            would), so it refuses ``--resume``. Code changes without a key (session 7: the
            pair-mean test's saturation hold, the δf rule) are covered only by the resume
            warning (other source code).
        nz_rows_after_inverse_response: the soft nz rows of (7d) only on the stages after
            the elevator's inverse response
            (:attr:`ftmpc.control.mpc.MPCConfig.nz_rows_after_inverse_response`, session 6;
            false: every stage, as before); None: the package default (true since session
            6), resolved when the campaign starts and part of its identity like the solver,
            so a campaign begun before the default changed refuses to resume after it.
        mean_check: the mismatch-corrected pair-mean sequential test of the fault detection
            (:attr:`ftmpc.fault_detection.FaultDetectionConfig.mean_check`, issue 8,
            session 6); None: the package default (on since session 6), resolved and part
            of the identity like ``nz_rows_after_inverse_response``.
        redundancy_check: the redundancy check of Section 3.3 (``J_i >= 4 J_j`` against the
            other pair, ``ControllerConfig.redundancy_check``, issue 8, session 7): true,
            false or ``"noiseless"`` (on only without position noise); None: the package
            default (:data:`ftmpc.fault_detection.REDUNDANCY_CHECK`, ``"noiseless"``),
            resolved and part of the identity. Left out of the
            spec's dictionary when true (the behaviour of every campaign made before the
            key existed), so those campaigns keep their identity and resume with
            ``redundancy_check = true`` (and ``gust_feed_forward = false``, see above).
    """

    baseline: str = "none"
    osqp_time_limit_s: float = 0.0
    thresholds_deg: tuple[float, float, float, float] | None = None
    tightening: bool = True
    solver: str | None = None
    nz_violation_probability: float | str | None = None
    model_schedule: bool = False
    gust_feed_forward: bool = True
    nz_rows_after_inverse_response: bool | None = None
    mean_check: bool | None = None
    redundancy_check: bool | str | None = None

    LEFT_OUT: ClassVar[Mapping[str, object]] = {
        "nz_violation_probability": None,
        "model_schedule": False,
        "gust_feed_forward": False,
        "nz_rows_after_inverse_response": None,
        "mean_check": None,
        "redundancy_check": True,
    }
    """Settings written into a campaign's dictionaries only when not at this value, so that
    campaigns made before the setting existed keep their identity."""

    LEFT_OUT_WHEN_NONE: ClassVar[frozenset[str]] = frozenset({"redundancy_check"})
    """Settings whose LEFT_OUT value is not None that are left out when None as well (the
    spec as written, before :meth:`resolved`), like the keys whose LEFT_OUT value is None."""

    def as_dict(self, keep: tuple[str, ...] = ()) -> dict[str, Any]:
        """The settings, without those at their :attr:`LEFT_OUT` value (except ``keep``)."""
        left_out = self.LEFT_OUT
        return {
            k: v
            for k, v in dataclasses.asdict(self).items()
            if k in keep
            or k not in left_out
            or not (v is left_out[k] or (v is None and k in self.LEFT_OUT_WHEN_NONE))
        }

    def __post_init__(self) -> None:
        if not isinstance(self.model_schedule, bool):
            raise ConfigError(f"model_schedule must be true or false, got {self.model_schedule!r}")
        if not isinstance(self.gust_feed_forward, bool):
            raise ConfigError(f"gust_feed_forward must be true or false, got {self.gust_feed_forward!r}")
        r = self.redundancy_check
        if r is not None and not (isinstance(r, bool) or (isinstance(r, str) and r in REDUNDANCY_POLICIES)):
            raise ConfigError(f"redundancy_check must be true, false or 'noiseless', got {r!r}")
        for name in ("nz_rows_after_inverse_response", "mean_check"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.baseline not in BASELINES:
            raise ConfigError(
                f"baseline: unknown baseline {self.baseline!r}; expected one of {', '.join(BASELINES)}"
            )
        object.__setattr__(
            self, "osqp_time_limit_s", check_number(self.osqp_time_limit_s, "osqp_time_limit_s [s]", low=0)
        )
        if not isinstance(self.tightening, bool):
            raise ConfigError(f"tightening must be true or false, got {self.tightening!r}")
        p = self.nz_violation_probability
        if p is not None and p != PAPER_TIGHTENING:
            if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 < p < 0.5:
                raise ConfigError(
                    f"nz_violation_probability must be a number in (0, 0.5) or "
                    f"{PAPER_TIGHTENING!r} (the paper's eps_nl tightening), got {p!r}"
                )
            object.__setattr__(self, "nz_violation_probability", float(p))
        if self.solver is not None and self.solver not in SOLVERS:
            raise ConfigError(
                f"solver: unknown MPC backend {self.solver!r}; expected one of {', '.join(SOLVERS)}"
            )
        if self.thresholds_deg is not None:
            th = tuple(self.thresholds_deg)
            if len(th) != len(SURFACES) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                for v in th
            ):
                raise ConfigError(
                    f"thresholds_deg must be {len(SURFACES)} numbers > 0 "
                    f"({', '.join(SURFACES)}), got {self.thresholds_deg!r}"
                )
            object.__setattr__(self, "thresholds_deg", tuple(float(v) for v in th))

    def resolved(self) -> ControllerSpec:
        """This spec with the thresholds, the solver and the violation probability filled in
        (the shipped thresholds, the package's default backend and back-off setting if None)."""
        if (
            self.thresholds_deg is not None
            and self.solver is not None
            and self.nz_violation_probability is not None
            and self.nz_rows_after_inverse_response is not None
            and self.mean_check is not None
            and self.redundancy_check is not None
        ):
            return self
        p = self.nz_violation_probability
        if p is None:
            default = MPCConfig().nz_violation_probability
            p = PAPER_TIGHTENING if default is None else default
        return dataclasses.replace(
            self,
            thresholds_deg=self.thresholds_deg if self.thresholds_deg is not None else shipped_thresholds(),
            solver=self.solver if self.solver is not None else MPCConfig().solver,
            nz_violation_probability=p,
            nz_rows_after_inverse_response=(
                MPCConfig().nz_rows_after_inverse_response
                if self.nz_rows_after_inverse_response is None
                else self.nz_rows_after_inverse_response
            ),
            mean_check=MEAN_CHECK if self.mean_check is None else self.mean_check,
            redundancy_check=REDUNDANCY_CHECK if self.redundancy_check is None else self.redundancy_check,
        )

    def config(self) -> Any:
        """The :class:`ftmpc.controller.ControllerConfig` these settings define (the
        controller is imported here: a campaign's parent process never builds one)."""
        from ftmpc.controller import ControllerConfig

        cfg = ControllerConfig(baseline=self.baseline)
        osqp = dataclasses.replace(cfg.mpc.osqp, time_limit=self.osqp_time_limit_s)
        mpc = dataclasses.replace(cfg.mpc, osqp=osqp, tightening=self.tightening)
        if self.solver is not None:
            mpc = dataclasses.replace(mpc, solver=self.solver)
        p = self.nz_violation_probability
        if p == PAPER_TIGHTENING:
            mpc = dataclasses.replace(mpc, nz_violation_probability=None)
        elif p is not None:
            mpc = dataclasses.replace(mpc, nz_violation_probability=float(p))
        if self.nz_rows_after_inverse_response is not None:
            mpc = dataclasses.replace(mpc, nz_rows_after_inverse_response=self.nz_rows_after_inverse_response)
        fd = cfg.fault_detection
        if self.thresholds_deg is not None:
            fd = dataclasses.replace(fd, thresholds_deg=self.thresholds_deg)
        if self.mean_check is not None:
            fd = dataclasses.replace(fd, mean_check=self.mean_check)
        if self.redundancy_check is not None:
            cfg = dataclasses.replace(cfg, redundancy_check=self.redundancy_check)
        if self.model_schedule:
            from ftmpc.control.model_schedule import ModelScheduleConfig

            cfg = dataclasses.replace(cfg, model_schedule=ModelScheduleConfig())
        from ftmpc.estimation import GUST_FEED_FORWARD_STAGES

        if self.gust_feed_forward:
            est = dataclasses.replace(cfg.estimator, gust_state=True, gust_nz_stages=GUST_FEED_FORWARD_STAGES)
        else:
            est = dataclasses.replace(cfg.estimator, gust_state=False, gust_nz_stages=0)
        cfg = dataclasses.replace(cfg, estimator=est)
        return dataclasses.replace(cfg, mpc=mpc, fault_detection=fd)


# --- the spec ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _Dim:
    field: str
    location: str
    continuous: bool
    check: Callable[[Any, CampaignSpec], Any]


def _check_point(v: Any, spec: CampaignSpec) -> FlightPoint:
    if isinstance(v, FlightPoint):
        return v
    if not isinstance(v, Mapping):
        raise ConfigError(f"a flight point is a table {{altitude_ft = ..., cas_kt = ...}}, got {v!r}")
    names = [f.name for f in dataclasses.fields(FlightPoint)]
    unknown = sorted(set(v) - set(names))
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(map(repr, unknown))} in a flight point; allowed: {', '.join(names)}"
        )
    try:
        return FlightPoint(**v)
    except (PlantError, TypeError) as exc:
        raise ConfigError(str(exc)) from None


def _check_scale(v: Any, spec: CampaignSpec) -> float:
    return float(check_number(v, "a scale"))


def _check_kind(v: Any, spec: CampaignSpec) -> str:
    if v not in FAULT_KIND_CHOICES:
        raise ConfigError(f"unknown fault kind {v!r}; expected one of {', '.join(FAULT_KIND_CHOICES)}")
    return str(v)


def _check_surfaces(v: Any, spec: CampaignSpec) -> str:
    resolve_surfaces(v)
    return str(v)


def _check_time(v: Any, spec: CampaignSpec) -> float:
    x = float(check_number(v, "a fault time [s]", low=0))
    if x >= spec.duration_s:
        raise ConfigError(
            f"fault time {x:g} s is at or after the end of the run "
            f"([campaign] duration_s = {spec.duration_s:g} s)"
        )
    return x


def _check_stall(v: Any, spec: CampaignSpec) -> float:
    return float(
        check_number(v, "a stall-load duration [s] (inf: lasts the run)", low=0, low_open=True, finite=False)
    )


def _check_side(v: Any, spec: CampaignSpec) -> str:
    if v not in SIDE_CHOICES:
        raise ConfigError(f"unknown side {v!r}; expected one of {', '.join(SIDE_CHOICES)}")
    return str(v)


def _check_turbulence(v: Any, spec: CampaignSpec) -> str:
    if v not in TURBULENCE_LEVELS:
        raise ConfigError(f"unknown turbulence level {v!r}; expected one of {', '.join(TURBULENCE_LEVELS)}")
    if v != "none" and spec.plant != "jsbsim":
        raise ConfigError(
            f'turbulence {v!r} needs plant = "jsbsim": the linear plant has no '
            f"turbulence model ([campaign] plant = {spec.plant!r})"
        )
    return str(v)


def _check_delay(v: Any, spec: CampaignSpec) -> int:
    return int(check_number(v, "a delay [0.01-s frames]", low=0, integer=True))


def _check_noise_scale(v: Any, spec: CampaignSpec) -> float:
    return float(check_number(v, "noise_scale", low=0))


DIMENSIONS: tuple[_Dim, ...] = (
    _Dim("flight_point", "[flight] point", False, _check_point),
    _Dim("amplitude_scale", "[reference] amplitude_scale", True, _check_scale),
    _Dim("fault_kind", "[fault] kind", False, _check_kind),
    _Dim("surfaces", "[fault] surfaces", False, _check_surfaces),
    _Dim("fault_time_s", "[fault] time_s", True, _check_time),
    _Dim("stall_duration_s", "[fault] stall_duration_s", True, _check_stall),
    _Dim("side", "[fault] side", False, _check_side),
    _Dim("turbulence", "[environment] turbulence", False, _check_turbulence),
    _Dim("delay_frames", "[sensors] delay_frames", False, _check_delay),
    _Dim("noise_scale", "[sensors] noise_scale", True, _check_noise_scale),
)
"""The campaign's dimensions, in sampling (and grid) order."""


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign definition (module docstring for the meaning of each field).

    Attributes:
        name: identifier (used in scenario names).
        seed: root seed (>= 0).
        cases: number of cases; None: the grid's size (needs a grid).
        duration_s: run length [s].
        plant: ``jsbsim``, ``linear`` or ``both``.
        realizations: 0 or the size of the shared turbulence/noise pool.
        flight_point ... noise_scale: the dimensions (:class:`Dist`).
        reference: the base manoeuvre (amplitudes scaled per case by ``amplitude_scale``).
        nz_limits_g: nz limits (min, max) [g], absolute.
        noise_std: base sensor noise, channel -> std (channel units).
        controller: :class:`ControllerSpec`.
        nz_tolerance_g: tolerance for counting an nz violation [g].
        confidence: coverage of the campaign's intervals [-].
    """

    name: str
    seed: int
    cases: int | None = None
    duration_s: float = 60.0
    plant: str = "jsbsim"
    realizations: int = 0
    flight_point: Dist = field(default_factory=lambda: Dist.fixed(FlightPoint()))
    reference: Reference = PAPER_REFERENCE
    amplitude_scale: Dist = field(default_factory=lambda: Dist.fixed(1.0))
    nz_limits_g: tuple[float, float] = NZ_LIMITS_G
    fault_kind: Dist = field(default_factory=lambda: Dist.fixed("none"))
    surfaces: Dist = field(default_factory=lambda: Dist.fixed("inner"))
    fault_time_s: Dist = field(default_factory=lambda: Dist.fixed(FAULT_TIME_S))
    stall_duration_s: Dist = field(default_factory=lambda: Dist.fixed(STALL_DURATION_S))
    side: Dist = field(default_factory=lambda: Dist.fixed("auto"))
    turbulence: Dist = field(default_factory=lambda: Dist.fixed("none"))
    delay_frames: Dist = field(default_factory=lambda: Dist.fixed(4))
    noise_std: tuple[tuple[str, float], ...] = ()
    noise_scale: Dist = field(default_factory=lambda: Dist.fixed(1.0))
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    nz_tolerance_g: float = DEFAULT_NZ_TOLERANCE_G
    confidence: float = 0.95

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ConfigError(f"[campaign] name must be a non-empty string without '/', got {self.name!r}")
        check_number(self.seed, "[campaign] seed", low=0, integer=True)
        if self.plant not in PLANT_CHOICES:
            raise ConfigError(
                f"[campaign] plant: unknown plant {self.plant!r}; expected one of {', '.join(PLANT_CHOICES)}"
            )
        object.__setattr__(
            self,
            "duration_s",
            check_number(self.duration_s, "[campaign] duration_s [s]", low=0, low_open=True),
        )
        check_number(
            self.realizations, "[campaign] realizations", low=0, high=2**31, high_open=True, integer=True
        )
        for dim in DIMENSIONS:
            dist = getattr(self, dim.field)
            if not isinstance(dist, Dist):
                raise ConfigError(f"{dim.location}: expected a Dist, got {dist!r}")
            if dist.kind == "uniform" and not dim.continuous:
                raise ConfigError(
                    f"{dim.location}: a uniform distribution needs a continuous "
                    f"dimension; use {{ choice = [...] }} or {{ grid = [...] }}"
                )
            try:
                values = tuple(dim.check(v, self) for v in dist.support())
            except ConfigError as exc:
                raise ConfigError(f"{dim.location}: {exc}") from None
            object.__setattr__(self, dim.field, dataclasses.replace(dist, values=values))
        n = self.cases
        if n is None:
            if not self.grid_dimensions():
                raise ConfigError("[campaign] cases is required unless a dimension is a grid")
        else:
            check_number(n, "[campaign] cases", low=1, high=MAX_CASES, integer=True)
        lo_hi = tuple(self.nz_limits_g)
        if (
            len(lo_hi) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in lo_hi)
            or not lo_hi[0] < lo_hi[1]
        ):
            raise ConfigError(
                f"[reference] nz_limits_g must be [min, max] with min < max, got {self.nz_limits_g!r}"
            )
        object.__setattr__(self, "nz_limits_g", (float(lo_hi[0]), float(lo_hi[1])))
        noise = tuple((str(c), s) for c, s in self.noise_std)
        for c, s in noise:
            if c not in SENSOR_CHANNELS:
                raise ConfigError(
                    f"[sensors] noise_std: unknown channel {c!r}; expected among {', '.join(SENSOR_CHANNELS)}"
                )
            check_number(s, f"[sensors] noise_std.{c}", low=0)
        object.__setattr__(self, "noise_std", tuple((c, float(s)) for c, s in noise))
        check_number(self.nz_tolerance_g, "[statistics] nz_tolerance_g [g]", low=0)
        check_number(self.confidence, "[statistics] confidence", low=0, high=1, low_open=True, high_open=True)
        self._check_stall_end()

    def _check_stall_end(self) -> None:
        if "stall_load" not in self.fault_kind.values:
            return
        t_max = max(self.fault_time_s.values)
        finite = [v for v in self.stall_duration_s.values if math.isfinite(v)]
        if finite and t_max + max(finite) > self.duration_s + 1e-9:
            raise ConfigError(
                f"[fault] stall_duration_s: a stall load starting at {t_max:g} s and lasting "
                f"{max(finite):g} s ends at {t_max + max(finite):g} s, after the end of the run "
                f"([campaign] duration_s = {self.duration_s:g} s); shorten it, or use inf for a "
                f"stall load that outlasts the run"
            )

    @property
    def plants(self) -> tuple[str, ...]:
        """The plants every case runs on."""
        return ("jsbsim", "linear") if self.plant == "both" else (self.plant,)

    def grid_dimensions(self) -> tuple[_Dim, ...]:
        """The grid dimensions, in order."""
        return tuple(d for d in DIMENSIONS if getattr(self, d.field).kind == "grid")

    def grid_size(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(len(getattr(self, d.field).values) for d in self.grid_dimensions())

    @property
    def n_cases(self) -> int:
        """Number of cases."""
        return self.cases if self.cases is not None else self.grid_size()

    def with_controller(self, **changes: Any) -> CampaignSpec:
        """A copy with controller settings changed (same cases and seeds otherwise)."""
        return dataclasses.replace(self, controller=dataclasses.replace(self.controller, **changes))

    def as_dict(self) -> dict[str, Any]:
        """Normalized JSON-friendly form (what ``campaign.json`` holds)."""
        out: dict[str, Any] = {
            "name": self.name,
            "seed": self.seed,
            "cases": self.n_cases,
            "duration_s": self.duration_s,
            "plant": self.plant,
            "realizations": self.realizations,
            "reference": [dataclasses.asdict(d) for d in self.reference.doublets],
            "nz_limits_g": list(self.nz_limits_g),
            "noise_std": dict(self.noise_std),
            "controller": jsonable(self.controller.as_dict()),
            "nz_tolerance_g": self.nz_tolerance_g,
            "confidence": self.confidence,
        }
        for d in DIMENSIONS:
            out[d.field] = getattr(self, d.field).as_dict()
        return jsonable(out)


# --- parsing ----------------------------------------------------------------------------
_TABLES: dict[str, tuple[str, ...]] = {
    "campaign": ("name", "cases", "seed", "duration_s", "plant", "realizations"),
    "flight": ("point",),
    "reference": ("preset", "doublets", "amplitude_scale", "nz_limits_g"),
    "fault": ("kind", "surfaces", "time_s", "stall_duration_s", "side"),
    "environment": ("turbulence",),
    "sensors": ("delay_frames", "noise_std", "noise_scale"),
    "controller": (
        "baseline",
        "osqp_time_limit_s",
        "thresholds_deg",
        "tightening",
        "solver",
        "nz_violation_probability",
        "model_schedule",
        "gust_feed_forward",
        "nz_rows_after_inverse_response",
        "mean_check",
        "redundancy_check",
    ),
    "statistics": ("nz_tolerance_g", "confidence"),
}
_DIST_TABLE_KEYS = ("choice", "weights", "uniform", "grid")


def _parse_dist(value: Any, location: str, *, table_values: bool = False) -> Dist:
    """A TOML value -> :class:`Dist` (values unchecked; the spec checks them)."""
    if isinstance(value, Mapping) and (not table_values or set(value) & set(_DIST_TABLE_KEYS)):
        unknown = sorted(set(value) - set(_DIST_TABLE_KEYS))
        if unknown:
            raise ConfigError(
                f"{location}: unknown key(s) {', '.join(map(repr, unknown))} in a "
                f"distribution; allowed: choice (+ weights), uniform, grid"
            )
        kinds = [k for k in ("choice", "uniform", "grid") if k in value]
        if len(kinds) != 1:
            raise ConfigError(
                f"{location}: a distribution has exactly one of choice, uniform, "
                f"grid; got {', '.join(sorted(value)) or 'none'}"
            )
        kind = kinds[0]
        vals = value[kind]
        if not isinstance(vals, list):
            raise ConfigError(f"{location}: {kind} must be a list, got {vals!r}")
        if not vals:
            raise ConfigError(f"{location}: empty distribution ({kind} = [])")
        if "weights" in value and not isinstance(value["weights"], list):
            raise ConfigError(f"{location}: weights must be a list, got {value['weights']!r}")
        try:
            return Dist(kind, tuple(vals), tuple(value["weights"]) if "weights" in value else None)
        except ConfigError as exc:
            raise ConfigError(f"{location}: {exc}") from None
    if isinstance(value, list):
        raise ConfigError(
            f"{location}: a list is ambiguous here; write {{ choice = [...] }} or {{ grid = [...] }}"
        )
    return Dist.fixed(value)


def parse_campaign(data: Mapping[str, Any], *, default_name: str = "campaign") -> CampaignSpec:
    """Build a :class:`CampaignSpec` from a parsed TOML document (module docstring).

    Raises:
        ConfigError: naming any unknown table or key and any bad value.
    """
    unknown = sorted(set(data) - set(_TABLES))
    if unknown:
        raise ConfigError(
            f"unknown table(s) {', '.join(f'[{k}]' for k in unknown)}; allowed: "
            f"{', '.join(f'[{k}]' for k in _TABLES)}"
        )
    t: dict[str, Mapping[str, Any]] = {}
    for name, keys in _TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise ConfigError(f"[{name}] must be a table, got {table!r}")
        bad = sorted(set(table) - set(keys))
        if bad:
            raise ConfigError(
                f"[{name}]: unknown key(s) {', '.join(map(repr, bad))}; allowed: {', '.join(keys)}"
            )
        t[name] = table
    camp, ref, fault, sens, ctl, st = (
        t["campaign"],
        t["reference"],
        t["fault"],
        t["sensors"],
        t["controller"],
        t["statistics"],
    )
    if "seed" not in camp:
        raise ConfigError("[campaign] seed is required (the root of every case's seed)")
    kw: dict[str, Any] = {"name": camp.get("name", default_name), "seed": camp["seed"]}
    for key in ("cases", "duration_s", "plant", "realizations"):
        if key in camp:
            kw[key] = camp[key]

    if "preset" in ref and "doublets" in ref:
        raise ConfigError("[reference]: give preset or doublets, not both")
    if "preset" in ref:
        if ref["preset"] not in REFERENCE_PRESETS:
            raise ConfigError(
                f"[reference] preset: unknown preset {ref['preset']!r}; expected one "
                f"of {', '.join(REFERENCE_PRESETS)}"
            )
        kw["reference"] = REFERENCE_PRESETS[ref["preset"]]
    if "doublets" in ref:
        ds = ref["doublets"]
        if not isinstance(ds, list) or not all(isinstance(x, Mapping) for x in ds):
            raise ConfigError(
                "[reference] doublets must be a list of tables "
                "{ start_s = ..., half_s = ..., amplitude_g = ... }"
            )
        kw["reference"] = Reference(
            tuple(from_mapping(Doublet, x, where=f"[reference] doublets[{i}]") for i, x in enumerate(ds))
        )
    if "nz_limits_g" in ref:
        kw["nz_limits_g"] = (
            tuple(ref["nz_limits_g"]) if isinstance(ref["nz_limits_g"], list) else ref["nz_limits_g"]
        )
    if "noise_std" in sens:
        ns = sens["noise_std"]
        if not isinstance(ns, Mapping):
            raise ConfigError(f"[sensors] noise_std must be a table channel = std, got {ns!r}")
        kw["noise_std"] = tuple(ns.items())
    if "nz_tolerance_g" in st:
        kw["nz_tolerance_g"] = st["nz_tolerance_g"]
    if "confidence" in st:
        kw["confidence"] = st["confidence"]

    sources = {
        "flight_point": (t["flight"], "point"),
        "amplitude_scale": (ref, "amplitude_scale"),
        "fault_kind": (fault, "kind"),
        "surfaces": (fault, "surfaces"),
        "fault_time_s": (fault, "time_s"),
        "stall_duration_s": (fault, "stall_duration_s"),
        "side": (fault, "side"),
        "turbulence": (t["environment"], "turbulence"),
        "delay_frames": (sens, "delay_frames"),
        "noise_scale": (sens, "noise_scale"),
    }
    for dim in DIMENSIONS:
        table, key = sources[dim.field]
        if key in table:
            kw[dim.field] = _parse_dist(table[key], dim.location, table_values=dim.field == "flight_point")
    ckw = dict(ctl)
    if "thresholds_deg" in ckw and isinstance(ckw["thresholds_deg"], list):
        ckw["thresholds_deg"] = tuple(ckw["thresholds_deg"])
    try:
        kw["controller"] = ControllerSpec(**ckw)
    except ConfigError as exc:
        raise ConfigError(f"[controller] {exc}") from None
    return CampaignSpec(**kw)


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign TOML file (the name defaults to the file's stem)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read campaign file {p}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    try:
        return parse_campaign(data, default_name=p.stem)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
