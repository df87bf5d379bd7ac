"""Campaigns: a TOML spec -> cases with derived seeds -> parallel, resumable execution.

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

    [statistics]
    nz_tolerance_g = 0.01
    confidence = 0.95

A *dimension* (``point``, ``amplitude_scale``, ``kind``, ``surfaces``, ``time_s``,
``stall_duration_s``, ``side``, ``turbulence``, ``delay_frames``, ``noise_scale``) takes a
plain value or a distribution table: ``{ choice = [...], weights = [...] }`` (weights
optional), ``{ uniform = [low, high] }`` (continuous dimensions only) or ``{ grid = [...] }``.
Grid dimensions span a Cartesian product (the last grid dimension varies fastest, in the
order above); case ``i`` takes grid point ``i mod G`` and draws its random dimensions.

Seeds. Case ``i`` owns ``SeedSequence(seed, spawn_key=(i,))`` -- exactly the ``i``-th child
of ``SeedSequence(seed).spawn(n)`` -- so a case is the same whatever the number of cases,
``--limit`` or order of execution, and reruns alone bit for bit (:func:`case_at`,
:func:`execute_case`). Its children are: 0 the turbulence seed, 1 the sensor-noise seed,
2 the sampling streams (one grandchild per dimension, so changing one dimension's
distribution leaves the others' draws unchanged). With ``realizations = N`` the case
draws a realization ``r`` and takes the turbulence and noise seeds of
``SeedSequence(seed, spawn_key=(2**32, r))`` instead.

Determinism. An OSQP wall-clock limit (``time_limit``, off by default in the controller
too) makes a solve's outcome depend on the machine's load; a campaign keeps it
off by default (``osqp_time_limit_s = 0``) so that its results depend only on its spec
and the code. The iteration limit still bounds each solve; ``ftmpc bench`` measures the
real-time budget. The FD thresholds are resolved when the campaign starts (the shipped
ones unless given) and are part of its identity: a resume with other thresholds is
refused. The code is recorded (git commit, uncommitted changes, a hash of the sources,
:func:`code_version`); a resume with other code warns.

Storage (:class:`CampaignStore`): ``DIR/manifest.json`` (identity), ``DIR/campaign.json``
(normalized spec), ``DIR/cases/case-NNNNNN.json`` (one record per finished case, written
atomically: temp file + ``os.replace``), ``DIR/results.parquet`` (one row per case and
plant, rebuilt from the records after each case) and, for ``plant = "both"``,
``DIR/comparison.parquet``; ``DIR/baselines/`` caches fault-free nz traces. A campaign
killed at any moment resumes (``resume=True``) from its records: no finished case is lost
or repeated. A case that raises is recorded with its error (type, message, traceback) and
the campaign goes on; failed cases are finished cases (not rerun on resume).

Execution goes through the :mod:`concurrent.futures` interface: a ``ProcessPoolExecutor``
of ``workers`` processes (``spawn`` start method; each worker builds its own JSBSim
instances, only the picklable :class:`CaseSpec` travels), any ``Executor`` passed in, e.g.
``dask.distributed.Client(address).get_executor()``, or ``workers=0``: in this process,
one case after the other (for debugging). Worker processes start with one BLAS/OpenMP
thread each (``OPENBLAS_NUM_THREADS`` etc., unless already set): the controller's
matrices are small, and threaded BLAS was measured slower even in a single process
(4 linear cases: 4.8 s with OpenBLAS' default threads, 3.8 s with one), let alone two
processes on two cores (see :func:`worker_environment`).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
import tomllib
import traceback
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aircraft.errors import PlantError
from aircraft.faults import Fault, FaultSchedule
from aircraft.flight_point import FlightPoint
from aircraft.parameters import INNER, OUTER, SURFACES
from aircraft.plant import TURBULENCE_LEVELS
from aircraft.sensors import SensorConfig
from aircraft.signals import SENSOR_CHANNELS
from ftmpc.calibration import DEFAULT_MARGIN
from ftmpc.campaign_stats import (
    CASE_FIELDS,
    DEFAULT_NZ_TOLERANCE_G,
    TIMING_FIELDS,
    campaign_statistics,
    case_statistics,
    headline,
    timing_statistics,
)
from ftmpc.config import from_mapping
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.results import RunResult
from ftmpc.scenarios import (
    FAULT_TIME_S,
    NZ_LIMITS_G,
    PAPER_REFERENCE,
    STALL_DURATION_S,
    Doublet,
    Reference,
    Scenario,
)

RECORD_FORMAT = "ftmpc-campaign-case/1"
MANIFEST_FORMAT = "ftmpc-campaign/1"
PLANT_CHOICES = ("jsbsim", "linear", "both")
FAULT_KIND_CHOICES = ("none", "stuck", "stall_load")
SIDE_CHOICES = ("auto", "positive", "negative")
SURFACE_GROUPS: dict[str, tuple[str, ...]] = {"inner": INNER, "outer": OUTER, "all": SURFACES}
"""Named surface sets; a single surface or ``"a+b"`` combinations are accepted too."""
REFERENCE_PRESETS: dict[str, Reference] = {"paper": PAPER_REFERENCE, "none": Reference(())}
MAX_CASES = 10_000_000
REALIZATION_BRANCH = 2**32
"""First spawn-key entry of the shared realizations (case indices are below it)."""
HOLDOUT_BRANCH = 2**32 + 1
"""First spawn-key entry of the held-out split of a calibration campaign."""
STREAM_TURBULENCE, STREAM_NOISE, STREAM_SAMPLING = 0, 1, 2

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
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (lo, hi)) \
                    or not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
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
        vals = [dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v  # type: ignore[arg-type]
                for v in self.values]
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
@dataclass(frozen=True)
class ControllerSpec:
    """The controller settings a campaign may change (the rest is the package's default).

    Attributes:
        baseline: ``none`` (active scheme), ``no-reconfiguration`` or ``passive``.
        osqp_time_limit_s: OSQP's wall-clock limit [s]; 0 = off (module docstring).
        thresholds_deg: FD thresholds li, ri, lo, ro [deg RMS]; None: the shipped ones.
        tightening: the eps_nl tightening of (7e).
    """

    baseline: str = "none"
    osqp_time_limit_s: float = 0.0
    thresholds_deg: tuple[float, float, float, float] | None = None
    tightening: bool = True

    def __post_init__(self) -> None:
        from ftmpc.controller import BASELINES

        if self.baseline not in BASELINES:
            raise ConfigError(f"baseline: unknown baseline {self.baseline!r}; expected one of "
                              f"{', '.join(BASELINES)}")
        if isinstance(self.osqp_time_limit_s, bool) or not isinstance(
                self.osqp_time_limit_s, int | float) or not (
                math.isfinite(self.osqp_time_limit_s) and self.osqp_time_limit_s >= 0):
            raise ConfigError(f"osqp_time_limit_s must be >= 0 s, got {self.osqp_time_limit_s!r}")
        object.__setattr__(self, "osqp_time_limit_s", float(self.osqp_time_limit_s))
        if not isinstance(self.tightening, bool):
            raise ConfigError(f"tightening must be true or false, got {self.tightening!r}")
        if self.thresholds_deg is not None:
            th = tuple(self.thresholds_deg)
            if len(th) != len(SURFACES) or not all(
                    isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                    and v > 0 for v in th):
                raise ConfigError(f"thresholds_deg must be {len(SURFACES)} numbers > 0 "
                                  f"({', '.join(SURFACES)}), got {self.thresholds_deg!r}")
            object.__setattr__(self, "thresholds_deg", tuple(float(v) for v in th))

    def resolved(self) -> ControllerSpec:
        """This spec with the thresholds filled in (the shipped ones if None)."""
        if self.thresholds_deg is not None:
            return self
        from ftmpc.calibration import shipped_thresholds

        return dataclasses.replace(self, thresholds_deg=shipped_thresholds())

    def config(self) -> Any:
        """The :class:`ftmpc.controller.ControllerConfig` these settings define."""
        from ftmpc.controller import ControllerConfig

        cfg = ControllerConfig(baseline=self.baseline)
        osqp = dataclasses.replace(cfg.mpc.osqp, time_limit=self.osqp_time_limit_s)
        mpc = dataclasses.replace(cfg.mpc, osqp=osqp, tightening=self.tightening)
        fd = cfg.fault_detection
        if self.thresholds_deg is not None:
            fd = dataclasses.replace(fd, thresholds_deg=self.thresholds_deg)
        return dataclasses.replace(cfg, mpc=mpc, fault_detection=fd)


# --- the spec ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _Dim:
    field: str
    location: str
    continuous: bool
    check: Callable[[Any, CampaignSpec], Any]


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"expected a number, got {v!r}")
    return float(v)


def _check_point(v: Any, spec: CampaignSpec) -> FlightPoint:
    if isinstance(v, FlightPoint):
        return v
    if not isinstance(v, Mapping):
        raise ConfigError(f"a flight point is a table {{altitude_ft = ..., cas_kt = ...}}, got {v!r}")
    names = [f.name for f in dataclasses.fields(FlightPoint)]
    unknown = sorted(set(v) - set(names))
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(map(repr, unknown))} in a flight point; "
                          f"allowed: {', '.join(names)}")
    try:
        return FlightPoint(**v)
    except (PlantError, TypeError) as exc:
        raise ConfigError(str(exc)) from None


def _check_scale(v: Any, spec: CampaignSpec) -> float:
    x = _number(v)
    if not math.isfinite(x):
        raise ConfigError(f"expected a finite number, got {v!r}")
    return x


def _check_kind(v: Any, spec: CampaignSpec) -> str:
    if v not in FAULT_KIND_CHOICES:
        raise ConfigError(f"unknown fault kind {v!r}; expected one of {', '.join(FAULT_KIND_CHOICES)}")
    return str(v)


def _check_surfaces(v: Any, spec: CampaignSpec) -> str:
    resolve_surfaces(v)
    return str(v)


def _check_time(v: Any, spec: CampaignSpec) -> float:
    x = _number(v)
    if not (math.isfinite(x) and x >= 0):
        raise ConfigError(f"fault time must be finite and >= 0 s, got {v!r}")
    if x >= spec.duration_s:
        raise ConfigError(f"fault time {x:g} s is at or after the end of the run "
                          f"([campaign] duration_s = {spec.duration_s:g} s)")
    return x


def _check_stall(v: Any, spec: CampaignSpec) -> float:
    x = _number(v)
    if not (x > 0) or math.isnan(x):
        raise ConfigError(f"stall-load duration must be > 0 s (inf: lasts the run), got {v!r}")
    return x


def _check_side(v: Any, spec: CampaignSpec) -> str:
    if v not in SIDE_CHOICES:
        raise ConfigError(f"unknown side {v!r}; expected one of {', '.join(SIDE_CHOICES)}")
    return str(v)


def _check_turbulence(v: Any, spec: CampaignSpec) -> str:
    if v not in TURBULENCE_LEVELS:
        raise ConfigError(f"unknown turbulence level {v!r}; expected one of "
                          f"{', '.join(TURBULENCE_LEVELS)}")
    if v != "none" and spec.plant != "jsbsim":
        raise ConfigError(f"turbulence {v!r} needs plant = \"jsbsim\": the linear plant has no "
                          f"turbulence model ([campaign] plant = {spec.plant!r})")
    return str(v)


def _check_delay(v: Any, spec: CampaignSpec) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ConfigError(f"a delay is an integer >= 0 frames of 0.01 s, got {v!r}")
    return int(v)


def _check_noise_scale(v: Any, spec: CampaignSpec) -> float:
    x = _number(v)
    if not (math.isfinite(x) and x >= 0):
        raise ConfigError(f"noise_scale must be finite and >= 0, got {v!r}")
    return x


_DIMENSIONS: tuple[_Dim, ...] = (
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
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"[campaign] seed must be an integer >= 0, got {self.seed!r}")
        if self.plant not in PLANT_CHOICES:
            raise ConfigError(f"[campaign] plant: unknown plant {self.plant!r}; expected one of "
                              f"{', '.join(PLANT_CHOICES)}")
        d = self.duration_s
        if isinstance(d, bool) or not isinstance(d, int | float) or not (math.isfinite(d) and d > 0):
            raise ConfigError(f"[campaign] duration_s must be > 0 s, got {d!r}")
        object.__setattr__(self, "duration_s", float(d))
        r = self.realizations
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r < 2**31:
            raise ConfigError(f"[campaign] realizations must be an integer >= 0, got {r!r}")
        for dim in _DIMENSIONS:
            dist = getattr(self, dim.field)
            if not isinstance(dist, Dist):
                raise ConfigError(f"{dim.location}: expected a Dist, got {dist!r}")
            if dist.kind == "uniform" and not dim.continuous:
                raise ConfigError(f"{dim.location}: a uniform distribution needs a continuous "
                                  f"dimension; use {{ choice = [...] }} or {{ grid = [...] }}")
            try:
                values = tuple(dim.check(v, self) for v in dist.support())
            except ConfigError as exc:
                raise ConfigError(f"{dim.location}: {exc}") from None
            object.__setattr__(self, dim.field, dataclasses.replace(dist, values=values))
        n = self.cases
        if n is None:
            if not self.grid_dimensions():
                raise ConfigError("[campaign] cases is required unless a dimension is a grid")
        elif isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CASES:
            raise ConfigError(f"[campaign] cases must be an integer in [1, {MAX_CASES}], got {n!r}")
        lo_hi = tuple(self.nz_limits_g)
        if len(lo_hi) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                      for v in lo_hi) or not lo_hi[0] < lo_hi[1]:
            raise ConfigError(f"[reference] nz_limits_g must be [min, max] with min < max, "
                              f"got {self.nz_limits_g!r}")
        object.__setattr__(self, "nz_limits_g", (float(lo_hi[0]), float(lo_hi[1])))
        noise = tuple((str(c), s) for c, s in self.noise_std)
        for c, s in noise:
            if c not in SENSOR_CHANNELS:
                raise ConfigError(f"[sensors] noise_std: unknown channel {c!r}; expected among "
                                  f"{', '.join(SENSOR_CHANNELS)}")
            if isinstance(s, bool) or not isinstance(s, int | float) or not (math.isfinite(s) and s >= 0):
                raise ConfigError(f"[sensors] noise_std.{c} must be finite and >= 0, got {s!r}")
        object.__setattr__(self, "noise_std", tuple((c, float(s)) for c, s in noise))
        tol = self.nz_tolerance_g
        if isinstance(tol, bool) or not isinstance(tol, int | float) or not (math.isfinite(tol) and tol >= 0):
            raise ConfigError(f"[statistics] nz_tolerance_g must be >= 0 g, got {tol!r}")
        conf = self.confidence
        if isinstance(conf, bool) or not isinstance(conf, int | float) or not 0 < conf < 1:
            raise ConfigError(f"[statistics] confidence must be in (0, 1), got {conf!r}")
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
        return tuple(d for d in _DIMENSIONS if getattr(self, d.field).kind == "grid")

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
            "name": self.name, "seed": self.seed, "cases": self.n_cases,
            "duration_s": self.duration_s, "plant": self.plant, "realizations": self.realizations,
            "reference": [dataclasses.asdict(d) for d in self.reference.doublets],
            "nz_limits_g": list(self.nz_limits_g), "noise_std": dict(self.noise_std),
            "controller": _jsonable(dataclasses.asdict(self.controller)),
            "nz_tolerance_g": self.nz_tolerance_g, "confidence": self.confidence,
        }
        for d in _DIMENSIONS:
            out[d.field] = getattr(self, d.field).as_dict()
        return _jsonable(out)


def _jsonable(obj: Any) -> Any:
    """Tuples to lists, non-finite floats to None (strict JSON), numpy scalars to Python."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# --- parsing ----------------------------------------------------------------------------
_TABLES: dict[str, tuple[str, ...]] = {
    "campaign": ("name", "cases", "seed", "duration_s", "plant", "realizations"),
    "flight": ("point",),
    "reference": ("preset", "doublets", "amplitude_scale", "nz_limits_g"),
    "fault": ("kind", "surfaces", "time_s", "stall_duration_s", "side"),
    "environment": ("turbulence",),
    "sensors": ("delay_frames", "noise_std", "noise_scale"),
    "controller": ("baseline", "osqp_time_limit_s", "thresholds_deg", "tightening"),
    "statistics": ("nz_tolerance_g", "confidence"),
}
_DIST_TABLE_KEYS = ("choice", "weights", "uniform", "grid")


def _parse_dist(value: Any, location: str, *, table_values: bool = False) -> Dist:
    """A TOML value -> :class:`Dist` (values unchecked; the spec checks them)."""
    if isinstance(value, Mapping) and (not table_values or set(value) & set(_DIST_TABLE_KEYS)):
        unknown = sorted(set(value) - set(_DIST_TABLE_KEYS))
        if unknown:
            raise ConfigError(f"{location}: unknown key(s) {', '.join(map(repr, unknown))} in a "
                              f"distribution; allowed: choice (+ weights), uniform, grid")
        kinds = [k for k in ("choice", "uniform", "grid") if k in value]
        if len(kinds) != 1:
            raise ConfigError(f"{location}: a distribution has exactly one of choice, uniform, "
                              f"grid; got {', '.join(sorted(value)) or 'none'}")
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
        raise ConfigError(f"{location}: a list is ambiguous here; write {{ choice = [...] }} or "
                          f"{{ grid = [...] }}")
    return Dist.fixed(value)


def parse_campaign(data: Mapping[str, Any], *, default_name: str = "campaign") -> CampaignSpec:
    """Build a :class:`CampaignSpec` from a parsed TOML document (module docstring).

    Raises:
        ConfigError: naming any unknown table or key and any bad value.
    """
    unknown = sorted(set(data) - set(_TABLES))
    if unknown:
        raise ConfigError(f"unknown table(s) {', '.join(f'[{k}]' for k in unknown)}; allowed: "
                          f"{', '.join(f'[{k}]' for k in _TABLES)}")
    t: dict[str, Mapping[str, Any]] = {}
    for name, keys in _TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise ConfigError(f"[{name}] must be a table, got {table!r}")
        bad = sorted(set(table) - set(keys))
        if bad:
            raise ConfigError(f"[{name}]: unknown key(s) {', '.join(map(repr, bad))}; allowed: "
                              f"{', '.join(keys)}")
        t[name] = table
    camp, ref, fault, sens, ctl, st = (t["campaign"], t["reference"], t["fault"], t["sensors"],
                                       t["controller"], t["statistics"])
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
            raise ConfigError(f"[reference] preset: unknown preset {ref['preset']!r}; expected one "
                              f"of {', '.join(REFERENCE_PRESETS)}")
        kw["reference"] = REFERENCE_PRESETS[ref["preset"]]
    if "doublets" in ref:
        ds = ref["doublets"]
        if not isinstance(ds, list) or not all(isinstance(x, Mapping) for x in ds):
            raise ConfigError("[reference] doublets must be a list of tables "
                              "{ start_s = ..., half_s = ..., amplitude_g = ... }")
        kw["reference"] = Reference(tuple(from_mapping(Doublet, x, where=f"[reference] doublets[{i}]")
                                          for i, x in enumerate(ds)))
    if "nz_limits_g" in ref:
        kw["nz_limits_g"] = tuple(ref["nz_limits_g"]) if isinstance(ref["nz_limits_g"], list) \
            else ref["nz_limits_g"]
    if "noise_std" in sens:
        ns = sens["noise_std"]
        if not isinstance(ns, Mapping):
            raise ConfigError(f"[sensors] noise_std must be a table channel = std, got {ns!r}")
        kw["noise_std"] = tuple(ns.items())
    if "nz_tolerance_g" in st:
        kw["nz_tolerance_g"] = st["nz_tolerance_g"]
    if "confidence" in st:
        kw["confidence"] = st["confidence"]

    sources = {"flight_point": (t["flight"], "point"), "amplitude_scale": (ref, "amplitude_scale"),
               "fault_kind": (fault, "kind"), "surfaces": (fault, "surfaces"),
               "fault_time_s": (fault, "time_s"), "stall_duration_s": (fault, "stall_duration_s"),
               "side": (fault, "side"), "turbulence": (t["environment"], "turbulence"),
               "delay_frames": (sens, "delay_frames"), "noise_scale": (sens, "noise_scale")}
    for dim in _DIMENSIONS:
        table, key = sources[dim.field]
        if key in table:
            kw[dim.field] = _parse_dist(table[key], dim.location,
                                        table_values=dim.field == "flight_point")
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


# --- cases ------------------------------------------------------------------------------
def case_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """Case ``index``'s seed sequence: the ``index``-th child of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def _child(ss: np.random.SeedSequence, j: int) -> np.random.SeedSequence:
    """The ``j``-th child of ``ss`` (as ``ss.spawn(j + 1)[j]``, without mutating ``ss``)."""
    return np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, j))


def _seed31(ss: np.random.SeedSequence) -> int:
    """A 31-bit integer seed from ``ss`` (JSBSim's random seed is a C int)."""
    return int(ss.generate_state(1, np.uint32)[0] >> 1)


@dataclass(frozen=True)
class CaseSpec:
    """One case, fully explicit and picklable: everything a worker needs to run it.

    Attributes:
        index: case number in the campaign.
        campaign: campaign name.
        plants: plants to run on.
        duration_s: run length [s].
        altitude_ft, cas_kt: flight point.
        doublets: the reference, ``(start_s, half_s, amplitude_g)`` each (scaled).
        amplitude_scale: the scale applied [-].
        nz_limits_g: nz limits [g].
        fault_kind: ``none``, ``stuck`` or ``stall_load``.
        surfaces: faulted surfaces (empty if none); ``surfaces_label`` as in the spec.
        fault_time_s: onset [s] (None if none).
        stall_duration_s: [s] (stall loads only; inf: lasts the run).
        side: stall-load side (stall loads only).
        turbulence: level.
        delay_frames: every sensor channel's delay [frames].
        noise_std: channel -> std (already scaled by ``noise_scale``).
        noise_scale: the scale applied [-].
        turbulence_seed, noise_seed: derived seeds.
        realization: shared realization index (None: the case's own).
        controller: resolved :class:`ControllerSpec`.
        nz_tolerance_g: [g].
    """

    index: int
    campaign: str
    plants: tuple[str, ...]
    duration_s: float
    altitude_ft: float
    cas_kt: float
    doublets: tuple[tuple[float, float, float], ...]
    amplitude_scale: float
    nz_limits_g: tuple[float, float]
    fault_kind: str
    surfaces: tuple[str, ...]
    surfaces_label: str | None
    fault_time_s: float | None
    stall_duration_s: float | None
    side: str | None
    turbulence: str
    delay_frames: int
    noise_std: tuple[tuple[str, float], ...]
    noise_scale: float
    turbulence_seed: int
    noise_seed: int
    realization: int | None
    controller: ControllerSpec
    nz_tolerance_g: float = DEFAULT_NZ_TOLERANCE_G

    @property
    def name(self) -> str:
        """Scenario name ``<campaign>-<index>``."""
        return f"{self.campaign}-{self.index:06d}"

    @property
    def flight_point(self) -> FlightPoint:
        """The trim point."""
        return FlightPoint(self.altitude_ft, self.cas_kt)

    @property
    def stall_end_s(self) -> float | None:
        """Scheduled end of a stall load [s]; None if none or it lasts the run."""
        if self.fault_kind != "stall_load" or self.fault_time_s is None or self.stall_duration_s is None:
            return None
        if not math.isfinite(self.stall_duration_s):
            return None
        return self.fault_time_s + self.stall_duration_s

    def scenario(self) -> Scenario:
        """The closed-loop scenario of this case."""
        faults: tuple[Fault, ...] = ()
        if self.fault_kind != "none":
            t0 = float(self.fault_time_s)  # type: ignore[arg-type]
            if self.fault_kind == "stall_load":
                faults = tuple(Fault(s, "stall_load", t0, t_end_s=self.stall_end_s,  # type: ignore[arg-type]
                                     side=str(self.side)) for s in self.surfaces)
            else:
                faults = tuple(Fault(s, "stuck", t0) for s in self.surfaces)  # type: ignore[arg-type]
        sensors = SensorConfig(delays_frames=dict.fromkeys(SENSOR_CHANNELS, self.delay_frames),
                               noise_std=dict(self.noise_std), seed=self.noise_seed)
        return Scenario(
            name=self.name, duration_s=self.duration_s, flight_point=self.flight_point,
            reference=Reference(tuple(Doublet(*d) for d in self.doublets)),
            nz_limits_g=self.nz_limits_g, faults=FaultSchedule(faults), sensors=sensors,
            turbulence=self.turbulence, seed=self.turbulence_seed,
        )

    def fault_free(self) -> CaseSpec:
        """The same case without its fault (same seeds, turbulence, flight point, controller)."""
        return dataclasses.replace(self, fault_kind="none", surfaces=(), surfaces_label=None,
                                   fault_time_s=None, stall_duration_s=None, side=None)

    def baseline_key(self, plant: str) -> str:
        """Identity of the fault-free run of this case on ``plant`` (hex digest)."""
        d = self.fault_free().as_dict()
        for k in ("index", "campaign", "plants", "nz_tolerance_g", "amplitude_scale",
                  "noise_scale", "realization"):
            d.pop(k, None)
        d["plant"] = plant
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:24]

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (the ``case_spec`` of a record)."""
        d = dataclasses.asdict(self)
        d["noise_std"] = dict(self.noise_std)
        return _jsonable(d)

    def params(self) -> dict[str, Any]:
        """The case's parameters as flat table columns."""
        return {
            "altitude_ft": self.altitude_ft, "cas_kt": self.cas_kt,
            "amplitude_scale": self.amplitude_scale, "fault_kind": self.fault_kind,
            "surfaces": self.surfaces_label, "fault_time_s": self.fault_time_s,
            "stall_duration_s": self.stall_duration_s, "stall_end_s": self.stall_end_s,
            "side": self.side, "turbulence": self.turbulence, "delay_frames": self.delay_frames,
            "noise_scale": self.noise_scale, "realization": self.realization,
            "turbulence_seed": self.turbulence_seed, "noise_seed": self.noise_seed,
        }


PARAM_COLUMNS: dict[str, str] = {
    "altitude_ft": "float64", "cas_kt": "float64", "amplitude_scale": "float64",
    "fault_kind": "string", "surfaces": "string", "fault_time_s": "float64",
    "stall_duration_s": "float64", "stall_end_s": "float64", "side": "string",
    "turbulence": "string", "delay_frames": "Int64", "noise_scale": "float64",
    "realization": "Int64", "turbulence_seed": "Int64", "noise_seed": "Int64",
}


def case_at(spec: CampaignSpec, index: int, *, controller: ControllerSpec | None = None) -> CaseSpec:
    """Case ``index`` of ``spec``, from its own derived seeds (module docstring).

    Args:
        spec: the campaign.
        index: 0 <= index < spec.n_cases.
        controller: resolved controller settings (default ``spec.controller.resolved()``).
    """
    n = spec.n_cases
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < n:
        raise ConfigError(f"case index must be in [0, {n}), got {index!r}")
    ss = case_seed_sequence(spec.seed, index)
    sampling = _child(ss, STREAM_SAMPLING)
    grid = spec.grid_dimensions()
    sizes = [len(getattr(spec, d.field).values) for d in grid]
    point = index % math.prod(sizes) if sizes else 0
    grid_values: dict[str, Any] = {}
    for d, size in zip(reversed(grid), reversed(sizes), strict=True):
        grid_values[d.field] = getattr(spec, d.field).values[point % size]
        point //= size
    v: dict[str, Any] = {}
    for j, d in enumerate(_DIMENSIONS):
        dist: Dist = getattr(spec, d.field)
        if dist.kind == "grid":
            v[d.field] = grid_values[d.field]
        else:
            v[d.field] = dist.sample(np.random.default_rng(_child(sampling, j)))
    realization: int | None = None
    source = ss
    if spec.realizations > 0:
        rng = np.random.default_rng(_child(sampling, len(_DIMENSIONS)))
        realization = int(rng.integers(spec.realizations))
        source = np.random.SeedSequence(spec.seed, spawn_key=(REALIZATION_BRANCH, realization))
    kind = v["fault_kind"]
    fp: FlightPoint = v["flight_point"]
    scale = float(v["amplitude_scale"])
    return CaseSpec(
        index=index, campaign=spec.name, plants=spec.plants, duration_s=spec.duration_s,
        altitude_ft=fp.altitude_ft, cas_kt=fp.cas_kt,
        doublets=tuple((d.start_s, d.half_s, d.amplitude_g * scale) for d in spec.reference.doublets),
        amplitude_scale=scale, nz_limits_g=spec.nz_limits_g, fault_kind=kind,
        surfaces=resolve_surfaces(v["surfaces"]) if kind != "none" else (),
        surfaces_label=v["surfaces"] if kind != "none" else None,
        fault_time_s=float(v["fault_time_s"]) if kind != "none" else None,
        stall_duration_s=float(v["stall_duration_s"]) if kind == "stall_load" else None,
        side=v["side"] if kind == "stall_load" else None,
        turbulence=v["turbulence"], delay_frames=int(v["delay_frames"]),
        noise_std=tuple((c, s * float(v["noise_scale"])) for c, s in spec.noise_std),
        noise_scale=float(v["noise_scale"]),
        turbulence_seed=_seed31(_child(source, STREAM_TURBULENCE)),
        noise_seed=_seed31(_child(source, STREAM_NOISE)),
        realization=realization,
        controller=controller or spec.controller.resolved(),
        nz_tolerance_g=spec.nz_tolerance_g,
    )


def generate_cases(spec: CampaignSpec, *, limit: int | None = None,
                   indices: Sequence[int] | None = None) -> list[CaseSpec]:
    """The campaign's cases (the first ``limit``, or the given ``indices``), all validated.

    Building each case's :class:`~ftmpc.scenarios.Scenario` here validates every fault
    schedule before anything runs.
    """
    n = spec.n_cases
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise ConfigError(f"--limit must be an integer >= 1, got {limit!r}")
    idx = list(range(min(n, limit) if limit is not None else n)) if indices is None else list(indices)
    controller = spec.controller.resolved()
    out = []
    for i in idx:
        c = case_at(spec, i, controller=controller)
        try:
            c.scenario()
        except (PlantError, ConfigError) as exc:
            raise ConfigError(f"case {i}: {exc}") from None
        out.append(c)
    return out


def campaign_identity(spec: CampaignSpec) -> dict[str, Any]:
    """What a campaign directory must match to be resumed: the spec, resolved thresholds."""
    d = spec.as_dict()
    d["controller"] = _jsonable(dataclasses.asdict(spec.controller.resolved()))
    digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
    return {"format": MANIFEST_FORMAT, "name": spec.name, "cases": spec.n_cases,
            "spec_hash": digest, "thresholds_deg": d["controller"]["thresholds_deg"]}


# --- running one case (in a worker) -------------------------------------------------------
_MODELS: dict[tuple[float, float], Any] = {}
_BASELINES: OrderedDict[str, RunResult] = OrderedDict()
_BASELINE_MEMO = 64


def _model(case: CaseSpec) -> Any:
    key = (case.altitude_ft, case.cas_kt)
    if key not in _MODELS:
        from trim import linearize

        _MODELS[key] = linearize(case.flight_point)
    return _MODELS[key]


def _run(case: CaseSpec, plant: str) -> RunResult:
    from ftmpc.closed_loop import run_scenario

    return run_scenario(case.scenario(), plant=plant, config=case.controller.config(),
                        model=_model(case))


def _remember(key: str, result: RunResult, cache_dir: Path | None) -> RunResult:
    slim = RunResult(result.series[["nz_true"]].copy(), [], {"scenario": result.scenario})
    _BASELINES[key] = slim
    _BASELINES.move_to_end(key)
    while len(_BASELINES) > _BASELINE_MEMO:
        _BASELINES.popitem(last=False)
    if cache_dir is not None:
        try:
            path = cache_dir / f"{key}.parquet"
            if not path.exists():
                cache_dir.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                slim.series.to_parquet(tmp)
                os.replace(tmp, path)
        except OSError:
            pass  # the cache is an optimisation; an unwritable directory only costs reruns
    return slim


def _fault_free_run(case: CaseSpec, plant: str, cache_dir: Path | None) -> RunResult:
    """The fault-free twin of ``case`` on ``plant``: from memory, the disk cache, or run now."""
    key = case.baseline_key(plant)
    if key in _BASELINES:
        _BASELINES.move_to_end(key)
        return _BASELINES[key]
    if cache_dir is not None:
        path = cache_dir / f"{key}.parquet"
        if path.exists():
            try:
                r = RunResult(pd.read_parquet(path), [], {})
                return _remember(key, r, None)
            except (OSError, ValueError):
                pass
    return _remember(key, _run(case.fault_free(), plant), cache_dir)


def _error(exc: BaseException) -> dict[str, str]:
    return {"type": type(exc).__name__, "message": str(exc),
            "traceback": "".join(traceback.format_exception(exc))}


def execute_case(case: CaseSpec, cache_dir: str | None = None,
                 save_dir: str | None = None) -> dict[str, Any]:
    """Run one case on each of its plants and return its record (never raises for the case).

    Args:
        case: the case.
        cache_dir: directory of the fault-free baseline cache (None: memory only).
        save_dir: if given, each run's full result is saved in ``save_dir/<plant>/``.

    Returns:
        the record: ``case``, ``status`` (``ok`` / ``failed``), ``case_spec``, per plant
        ``runs[plant]`` = {``status``, ``stats``, ``timing``, ``events``, ``error``}, and
        for two plants the ``comparison`` (:mod:`ftmpc.compare`).
    """
    from ftmpc.compare import compare_results

    wall0 = time.perf_counter()
    cdir = Path(cache_dir) if cache_dir else None
    runs: dict[str, Any] = {}
    results: dict[str, RunResult] = {}
    for plant in case.plants:
        try:
            r = _run(case, plant)
            if case.fault_kind == "none":
                _remember(case.baseline_key(plant), r, cdir)
                ff = None
            else:
                ff = _fault_free_run(case, plant, cdir)
            stats = case_statistics(r, fault_free=ff, nz_tolerance_g=case.nz_tolerance_g)
            runs[plant] = {"status": "ok", "stats": stats, "timing": timing_statistics(r),
                           "events": [e.as_dict() for e in r.events], "error": None}
            results[plant] = r
            if save_dir:
                r.save(Path(save_dir) / plant)
        except Exception as exc:  # a failing case is data, not the end of the campaign
            runs[plant] = {"status": "failed", "stats": None, "timing": None, "events": [],
                           "error": _error(exc)}
    comparison = flat = None
    if len(results) == 2:
        try:
            c = compare_results(results["jsbsim"], results["linear"],
                                k_eps_g=case.controller.config().mpc.k_eps_g, scenario=case.name)
            comparison, flat = c.as_dict(), c.flat()
        except Exception as exc:
            comparison = {"error": _error(exc)}
    status = "ok" if all(r["status"] == "ok" for r in runs.values()) else "failed"
    return _jsonable({
        "format": RECORD_FORMAT, "case": case.index, "campaign": case.campaign, "status": status,
        "case_spec": case.as_dict(), "runs": runs, "comparison": comparison,
        "comparison_flat": flat, "timing_wall_s": time.perf_counter() - wall0,
    })


def run_single_case(spec: CampaignSpec, index: int, out_dir: str | Path) -> dict[str, Any]:
    """Rerun case ``index`` alone (same seeds as in the campaign) and keep everything.

    Writes ``out_dir/record.json`` and each plant's full time series into
    ``out_dir/<plant>/`` (:meth:`ftmpc.results.RunResult.save`).
    """
    case = case_at(spec, index)
    try:
        case.scenario()
    except (PlantError, ConfigError) as exc:
        raise ConfigError(f"case {index}: {exc}") from None
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    rec = execute_case(case, None, str(d))
    atomic_write_text(d / "record.json", json.dumps(rec, indent=1, allow_nan=False) + "\n")
    return rec


# --- storage ----------------------------------------------------------------------------
def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same directory + os.replace)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _atomic_parquet(df: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


ID_COLUMNS: dict[str, str] = {"case": "Int64", "plant": "string", "status": "string",
                              "error_type": "string", "error_message": "string"}


def results_table(records: Mapping[int, Mapping[str, Any]] | Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """One row per case and plant, with a fixed schema, sorted by case then plant.

    Columns: :data:`ID_COLUMNS`, :data:`PARAM_COLUMNS`, the statistics of
    :data:`ftmpc.campaign_stats.CASE_FIELDS` and :data:`~ftmpc.campaign_stats.TIMING_FIELDS`.
    """
    recs = list(records.values()) if isinstance(records, Mapping) else list(records)
    rows = []
    for rec in recs:
        spec = rec["case_spec"]
        params = {k: spec.get(k) for k in PARAM_COLUMNS}
        params["surfaces"] = spec.get("surfaces_label")
        end = None
        if spec.get("fault_kind") == "stall_load" and spec.get("stall_duration_s") is not None:
            end = spec["fault_time_s"] + spec["stall_duration_s"]
        params["stall_end_s"] = end
        for plant, run in rec["runs"].items():
            err = run.get("error") or {}
            row = {"case": rec["case"], "plant": plant, "status": run["status"],
                   "error_type": err.get("type"), "error_message": err.get("message"), **params}
            row.update(run.get("stats") or {})
            row.update(run.get("timing") or {})
            rows.append(row)
    schema = {**ID_COLUMNS, **PARAM_COLUMNS, **CASE_FIELDS, **TIMING_FIELDS}
    df = pd.DataFrame(rows, columns=list(schema))
    for col, dtype in schema.items():
        df[col] = df[col].astype(dtype)
    return df.sort_values(["case", "plant"], kind="stable").reset_index(drop=True)


def comparison_table(records: Mapping[int, Mapping[str, Any]] | Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """One row per case run on both plants: the scalar differences of :mod:`ftmpc.compare`."""
    recs = list(records.values()) if isinstance(records, Mapping) else list(records)
    rows = [{"case": r["case"], "fault_kind": r["case_spec"]["fault_kind"], **r["comparison_flat"]}
            for r in recs if r.get("comparison_flat")]
    if not rows:
        return pd.DataFrame({"case": pd.Series([], dtype="Int64")})
    df = pd.DataFrame(rows)
    return df.sort_values("case").reset_index(drop=True)


def deterministic_view(table: pd.DataFrame) -> pd.DataFrame:
    """The table without its wall-clock (``timing_*``) columns: equal across reruns."""
    return table.drop(columns=[c for c in table.columns if c.startswith("timing_")])


class CampaignStore:
    """A campaign directory (module docstring for its layout)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.cases_dir = self.root / "cases"
        self.baselines_dir = self.root / "baselines"
        self.manifest_path = self.root / "manifest.json"
        self.table_path = self.root / "results.parquet"
        self.comparison_path = self.root / "comparison.parquet"
        self.summary_path = self.root / "summary.json"

    def open(self, spec: CampaignSpec, *, resume: bool) -> None:
        """Create the directory, or check that it holds this campaign when resuming.

        Raises:
            ConfigError: the directory holds another campaign, or holds one and
                ``resume`` is False, or is not empty and not a campaign directory.
        """
        ident = campaign_identity(spec)
        if self.manifest_path.exists():
            old = json.loads(self.manifest_path.read_text())
            if not resume:
                raise ConfigError(f"{self.root} already holds campaign {old.get('name')!r}; pass "
                                  f"--resume to continue it, or choose another --out")
            old_src = (old.get("code") or {}).get("source_sha256")
            if old_src and old_src != code_version()["source_sha256"]:
                print(f"ftmpc: warning: {self.root} was started with other source code "
                      f"({old_src}); resumed cases will run the current code", file=sys.stderr)
            if old.get("spec_hash") != ident["spec_hash"]:
                raise ConfigError(
                    f"{self.root} holds campaign {old.get('name')!r} with another spec or other FD "
                    f"thresholds (hash {old.get('spec_hash')} vs {ident['spec_hash']}; thresholds "
                    f"{old.get('thresholds_deg')} vs {ident['thresholds_deg']}); it cannot be "
                    f"resumed with this one"
                )
        else:
            if self.root.exists() and any(self.root.iterdir()):
                raise ConfigError(f"{self.root} is not empty and is not a campaign directory")
            self.root.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.root / "campaign.json", json.dumps(spec.as_dict(), indent=1) + "\n")
            atomic_write_text(self.manifest_path, json.dumps(
                {**ident, "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                 "ftmpc_version": _version(), "code": code_version()}, indent=1) + "\n")
        self.cases_dir.mkdir(exist_ok=True)
        for stale in self.cases_dir.glob(".*.tmp"):
            stale.unlink(missing_ok=True)

    def spec(self) -> dict[str, Any]:
        """The normalized spec the directory was created with."""
        return json.loads((self.root / "campaign.json").read_text())

    def manifest(self) -> dict[str, Any]:
        """The directory's identity."""
        return json.loads(self.manifest_path.read_text())

    def record_path(self, index: int) -> Path:
        """Where case ``index``'s record lives."""
        return self.cases_dir / f"case-{index:06d}.json"

    def records(self) -> dict[int, dict[str, Any]]:
        """Every finished case's record, by index (temp files of a killed write are ignored)."""
        out: dict[int, dict[str, Any]] = {}
        if not self.cases_dir.exists():
            return out
        for p in sorted(self.cases_dir.glob("case-*.json")):
            rec = json.loads(p.read_text())
            out[int(rec["case"])] = rec
        return out

    def write_record(self, record: Mapping[str, Any]) -> Path:
        """Write one finished case (atomically)."""
        p = self.record_path(int(record["case"]))
        atomic_write_text(p, json.dumps(record, indent=1, allow_nan=False) + "\n")
        return p

    def write_tables(self, records: Mapping[int, Mapping[str, Any]]) -> pd.DataFrame:
        """Rebuild ``results.parquet`` (and ``comparison.parquet``) from ``records``."""
        table = results_table(records)
        _atomic_parquet(table, self.table_path)
        cmp = comparison_table(records)
        if len(cmp):
            _atomic_parquet(cmp, self.comparison_path)
        return table

    def table(self) -> pd.DataFrame:
        """The results table, rebuilt from the records (always current)."""
        return results_table(self.records())


def _version() -> str:
    from ftmpc import __version__

    return __version__


def code_version() -> dict[str, Any]:
    """Which code runs: git commit, uncommitted changes, and a hash of the package sources.

    ``source_sha256`` hashes every ``.py``, ``.xml`` and ``.json`` file of ``ftmpc``,
    ``aircraft`` and ``trim`` (it identifies the code even with uncommitted changes; the
    git fields are None outside a git checkout). Informational (in ``manifest.json``), not
    part of a campaign's identity: resuming with other code only warns.
    """
    import subprocess

    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for pkg in ("ftmpc", "aircraft", "trim"):
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".xml", ".json") and f.is_file():
                digest.update(str(f.relative_to(root)).encode())
                digest.update(f.read_bytes())
    source = digest.hexdigest()[:16]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "uncommitted_changes": None, "source_sha256": source}
    return {"git_commit": head, "uncommitted_changes": bool(dirty), "source_sha256": source}


# --- the campaign run ---------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignRun:
    """Outcome of :func:`run_campaign`.

    Attributes:
        out_dir: the campaign directory.
        cases: cases in scope (all, the first ``limit``, or the given indices).
        already_done: cases of the scope finished before this call (resume).
        ran: cases run by this call.
        completed, failed: cases of the scope finished ok / with an error.
        lost: cases of this call the executor lost (not recorded; rerun with resume).
        wall_time_s: duration of this call [s].
        workers: worker processes (0: in this process; None: an external executor).
    """

    out_dir: Path
    cases: int
    already_done: int
    ran: int
    completed: int
    failed: int
    lost: tuple[int, ...]
    wall_time_s: float
    workers: int | None

    @property
    def throughput_cases_per_min(self) -> float | None:
        """Cases run by this call per minute of wall time."""
        return 60.0 * self.ran / self.wall_time_s if self.ran and self.wall_time_s > 0 else None


THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables set to 1 for worker processes (unless set already)."""


@contextmanager
def worker_environment() -> Iterator[None]:
    """While active, processes started from here get one BLAS/OpenMP thread each.

    The variables are read when a worker loads numpy, so they must be in the environment
    when the pool spawns its processes; they are restored afterwards.
    """
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    for k in THREAD_VARIABLES:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _iterate(todo: Sequence[CaseSpec], executor: cf.Executor | None,
             cache_dir: str) -> Iterator[tuple[CaseSpec, dict[str, Any] | None, BaseException | None]]:
    if executor is None:
        for c in todo:
            yield c, execute_case(c, cache_dir), None
        return
    with worker_environment():  # the pool spawns its processes on submit
        futures = {executor.submit(execute_case, c, cache_dir): c for c in todo}
    try:
        for fut in cf.as_completed(futures):
            c = futures[fut]
            exc = fut.exception()
            yield c, (None if exc is not None else fut.result()), exc
    finally:
        for fut in futures:
            fut.cancel()


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    workers: int = 1,
    resume: bool = False,
    limit: int | None = None,
    indices: Sequence[int] | None = None,
    executor: cf.Executor | None = None,
    progress: bool = True,
) -> CampaignRun:
    """Run (or resume) a campaign into ``out_dir`` (module docstring).

    Args:
        spec: the campaign.
        out_dir: campaign directory (created; must be empty or, with ``resume``, hold
            this same campaign).
        workers: worker processes; 0 runs the cases in this process, one by one.
        resume: continue a campaign in ``out_dir``, skipping its finished cases.
        limit: run only the first ``limit`` cases (with their full-campaign seeds).
        indices: run only these cases (instead of ``limit``).
        executor: a ``concurrent.futures.Executor`` to use instead of ``workers``
            (e.g. Dask's ``Client.get_executor()``); not shut down here.
        progress: tqdm progress bar with an ETA on stderr.

    Raises:
        ConfigError: bad spec/arguments or a directory holding another campaign, before
            anything runs.
        FtmpcError: after recording what finished, if the executor lost cases.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"--workers must be an integer >= 0, got {workers!r}")
    # Thresholds read once: a shipped file changing mid-campaign cannot mix two settings.
    spec = dataclasses.replace(spec, controller=spec.controller.resolved())
    spec_hash = campaign_identity(spec)["spec_hash"]
    cases = generate_cases(spec, limit=limit, indices=indices)
    store = CampaignStore(out_dir)
    store.open(spec, resume=resume)
    records = store.records()
    scope = {c.index for c in cases}
    done_before = scope & set(records)
    # Fault-free cases first: they are the baselines of the faulted ones (cache hits).
    todo = sorted((c for c in cases if c.index not in records),
                  key=lambda c: (c.fault_kind != "none", c.index))
    store.write_tables(records)
    wall0 = time.perf_counter()
    lost: list[int] = []
    ran = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cases), initial=len(done_before), desc=spec.name, unit="case",
                   file=sys.stderr, smoothing=0.05, dynamic_ncols=True, mininterval=0.5)
    own_pool: cf.Executor | None = None
    if executor is None and workers > 0 and todo:
        own_pool = cf.ProcessPoolExecutor(max_workers=workers,
                                          mp_context=multiprocessing.get_context("spawn"))
    failed_now = sum(1 for i in done_before if records[i]["status"] != "ok")
    try:
        for case, rec, exc in _iterate(todo, executor or own_pool, str(store.baselines_dir)):
            if rec is None:
                lost.append(case.index)
                print(f"ftmpc: case {case.index} lost by the executor: {type(exc).__name__}: {exc}",
                      file=sys.stderr)
                continue
            rec["spec_hash"] = spec_hash
            store.write_record(rec)
            records[case.index] = rec
            store.write_tables(records)
            ran += 1
            failed_now += rec["status"] != "ok"
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed_now, refresh=False)
    finally:
        if bar is not None:
            bar.close()
        if own_pool is not None:
            own_pool.shutdown(wait=True, cancel_futures=True)
    wall = time.perf_counter() - wall0
    in_scope = [records[i] for i in sorted(scope) if i in records]
    run = CampaignRun(
        out_dir=store.root, cases=len(cases), already_done=len(done_before), ran=ran,
        completed=sum(1 for r in in_scope if r["status"] == "ok"),
        failed=sum(1 for r in in_scope if r["status"] != "ok"), lost=tuple(sorted(lost)),
        wall_time_s=wall, workers=None if executor is not None else workers,
    )
    summary = summarize(store, run)
    atomic_write_text(store.summary_path, json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if lost:
        raise FtmpcError(f"{len(lost)} case(s) lost by the executor ({lost[:10]}...); the others "
                         f"are recorded: rerun with --resume")
    return run


def summarize(store: CampaignStore, run: CampaignRun | None = None) -> dict[str, Any]:
    """The campaign summary: counts, the headline rates, statistics per plant.

    The top-level rates are those of the JSBSim plant if the campaign ran on it, else of
    the linear plant; ``by_plant`` has the full statistics of each.
    """
    table = store.table()
    spec = store.spec()
    by_plant = {}
    for plant in ("jsbsim", "linear"):
        sub = table[table["plant"] == plant]
        if len(sub):
            by_plant[plant] = campaign_statistics(sub, confidence=float(spec.get("confidence", 0.95)))
    records = store.records()
    n_total = int(spec["cases"])
    out: dict[str, Any] = {
        "campaign": spec["name"], "out": str(store.root),
        "cases": run.cases if run is not None else n_total,
        "campaign_cases": n_total,
        "finished": len(records),
        "completed": run.completed if run is not None else sum(r["status"] == "ok" for r in records.values()),
        "failed": run.failed if run is not None else sum(r["status"] != "ok" for r in records.values()),
    }
    primary = "jsbsim" if "jsbsim" in by_plant else ("linear" if "linear" in by_plant else None)
    empty = dict.fromkeys(("detection_rate", "false_alarm_rate", "diagnosis_accuracy",
                           "nz_violation_rate"))
    out.update(headline(by_plant[primary]) if primary else empty)
    out["plant"] = primary
    if run is not None:
        out.update({"ran": run.ran, "already_done": run.already_done, "lost": list(run.lost),
                    "wall_time_s": run.wall_time_s, "workers": run.workers,
                    "throughput_cases_per_min": run.throughput_cases_per_min})
    out["failures"] = [
        {"case": r["case"], **{p: (x["error"] or {}).get("type", "") + ": " + (x["error"] or {}).get(
            "message", "") for p, x in r["runs"].items() if x["status"] != "ok"}}
        for r in records.values() if r["status"] != "ok"
    ][:50]
    cmp = comparison_table(records)
    if len(cmp) and "nz_max_abs_diff_g" in cmp:
        from ftmpc.campaign_stats import distribution

        out["comparison"] = {
            "cases": len(cmp),
            "nz_max_abs_diff_g": distribution(cmp["nz_max_abs_diff_g"]),
            "nz_rms_diff_g": distribution(cmp["nz_rms_diff_g"]),
            "eps_nl_max_jsbsim": distribution(cmp["eps_nl_max_jsbsim"]),
            "eps_nl_max_linear": distribution(cmp["eps_nl_max_linear"]),
            "tightening_max_g_jsbsim": distribution(cmp["eps_nl_tightening_max_g_jsbsim"]),
            "detection_dt_s": distribution(cmp["detection_dt_s"]),
        }
    out["by_plant"] = by_plant
    return _jsonable(out)


# --- threshold calibration at scale -------------------------------------------------------
@dataclass(frozen=True)
class CampaignCalibration:
    """FD thresholds from a fault-free campaign, with a held-out false-alarm rate.

    Attributes:
        thresholds_deg: li, ri, lo, ro [deg RMS] = max(margin * peak J, floor).
        margin: the multiplier on the peak [-].
        peaks_deg: peak J per surface over the calibration cases [deg RMS].
        calibration_cases, holdout_cases: case indices of each set.
        holdout_threshold_exceedances: held-out cases whose peak J (no-reconfiguration
            runs) reaches a new threshold on some surface (test (5) alone).
        holdout_false_alarm_rate: :class:`~ftmpc.campaign_stats.Proportion` dict of the
            held-out cases rerun in the active scheme with the new thresholds that
            recorded any detection (test (5) and the redundancy check); None if not rerun.
        plant: the plant.
    """

    thresholds_deg: tuple[float, float, float, float]
    margin: float
    peaks_deg: tuple[float, float, float, float]
    calibration_cases: tuple[int, ...]
    holdout_cases: tuple[int, ...]
    holdout_threshold_exceedances: dict[str, Any]
    holdout_false_alarm_rate: dict[str, Any] | None
    plant: str
    budget: dict[str, Any] | None = None  # issue 8: thresholds from a false-alarm budget

    def as_dict(self) -> dict[str, Any]:
        """JSON form; ``thresholds_deg`` as in ``ftmpc/data/thresholds.json``."""
        return _jsonable({
            "thresholds_deg": list(self.thresholds_deg), "margin": self.margin,
            "method": "budget" if self.budget is not None else "peak_x_margin",
            "budget": self.budget,
            "peaks_deg": list(self.peaks_deg), "surfaces": list(SURFACES), "plant": self.plant,
            "calibration_cases": len(self.calibration_cases),
            "holdout_cases": len(self.holdout_cases),
            "holdout_threshold_exceedances": self.holdout_threshold_exceedances,
            "holdout_false_alarm_rate": self.holdout_false_alarm_rate,
        })


def holdout_split(spec: CampaignSpec, n: int, fraction: float) -> tuple[list[int], list[int]]:
    """Split case indices ``0..n-1`` into calibration and held-out sets (seeded, stable).

    The held-out set is the first ``round(fraction * n)`` (at least 1 if ``fraction > 0``
    and ``n >= 2``) of a permutation drawn from ``SeedSequence(seed, spawn_key=(2**32+1,))``.
    """
    if not (0.0 <= fraction < 1.0):
        raise ConfigError(f"--holdout must be in [0, 1), got {fraction!r}")
    k = round(fraction * n)
    if fraction > 0 and n >= 2:
        k = min(max(k, 1), n - 1)
    ss = np.random.SeedSequence(spec.seed, spawn_key=(HOLDOUT_BRANCH,))
    perm = np.random.default_rng(ss).permutation(n)
    hold = sorted(int(i) for i in perm[:k])
    cal = sorted(int(i) for i in perm[k:])
    return cal, hold


def calibrate_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    margin: float = DEFAULT_MARGIN,
    holdout_fraction: float = 0.3,
    rerun_holdout: bool = True,
    workers: int = 1,
    resume: bool = False,
    limit: int | None = None,
    executor: cf.Executor | None = None,
    progress: bool = True,
    budget_per_hour: float | None = None,
) -> CampaignCalibration:
    """Set FD thresholds from a fault-free campaign and report a held-out false-alarm rate.

    Every case runs with the supervisor in ``no-reconfiguration`` mode (as
    :func:`ftmpc.calibration.calibrate`: a detection does not change the flight) into
    ``out_dir/calibration``; the thresholds are ``max(margin * peak J, floor)``
    (:func:`ftmpc.fault_detection.calibrate_thresholds`) over the calibration cases; the
    held-out cases are then rerun with the new thresholds in the active scheme into
    ``out_dir/holdout``, and any detection there is a false alarm. The result is written
    to ``out_dir/thresholds.json``. With ``budget_per_hour`` (issue 8) the thresholds come
    instead from a Gumbel fit of the calibration cases' peak J at that false-alarm budget
    (:func:`ftmpc.fault_detection.thresholds_from_budget`); ``margin`` is then unused.

    Raises:
        ConfigError: the campaign has faults or runs on both plants, or a bad argument.
    """
    from ftmpc.campaign_stats import Proportion
    from ftmpc.fault_detection import calibrate_thresholds

    if spec.fault_kind.values != ("none",):
        raise ConfigError(f"[fault] kind: a calibration campaign must be fault-free (kind = "
                          f"\"none\"), got {list(spec.fault_kind.values)}")
    if spec.plant == "both":
        raise ConfigError("[campaign] plant: calibrate on one plant (jsbsim or linear), not both")
    root = Path(out_dir)
    cal_spec = spec.with_controller(baseline="no-reconfiguration")
    n = min(spec.n_cases, limit) if limit is not None else spec.n_cases
    run_campaign(cal_spec, root / "calibration", workers=workers, resume=resume, limit=n,
                 executor=executor, progress=progress)
    table = CampaignStore(root / "calibration").table()
    table = table[(table["status"] == "ok") & (table["case"] < n)]
    cal_idx, hold_idx = holdout_split(spec, n, holdout_fraction)
    cols = [f"J_peak_{s}" for s in SURFACES]
    cal = table[table["case"].isin(cal_idx)]
    if cal.empty:
        raise FtmpcError("no calibration case finished; see the records in "
                         f"{root / 'calibration' / 'cases'}")
    peaks = cal[cols].to_numpy(dtype=float)
    budget = None
    if budget_per_hour is None:
        thresholds = calibrate_thresholds([peaks], margin)
    else:  # issue 8: from a stated false-alarm budget
        from ftmpc.fault_detection import thresholds_from_budget

        thresholds, budget = thresholds_from_budget(peaks, spec.duration_s,
                                                    budget_per_hour=budget_per_hour)
    hold = table[table["case"].isin(hold_idx)]
    exceed = (hold[cols].to_numpy(dtype=float) >= np.asarray(thresholds)).any(axis=1)
    exceedances = Proportion(int(exceed.sum()), len(hold), spec.confidence).as_dict()
    fa: dict[str, Any] | None = None
    if rerun_holdout and hold_idx:
        h_spec = spec.with_controller(baseline="none", thresholds_deg=tuple(thresholds))
        run_campaign(h_spec, root / "holdout", workers=workers, resume=resume, indices=hold_idx,
                     executor=executor, progress=progress)
        ht = CampaignStore(root / "holdout").table()
        ht = ht[ht["status"] == "ok"]
        fa = Proportion(int(ht["false_alarm"].fillna(False).astype(bool).sum()), len(ht),
                        spec.confidence).as_dict()
    result = CampaignCalibration(
        thresholds_deg=thresholds, margin=float(margin),
        peaks_deg=tuple(float(v) for v in peaks.max(axis=0)),  # type: ignore[arg-type]
        calibration_cases=tuple(int(i) for i in cal["case"]),
        holdout_cases=tuple(int(i) for i in hold["case"]),
        holdout_threshold_exceedances=exceedances, holdout_false_alarm_rate=fa,
        plant=spec.plant, budget=budget,
    )
    atomic_write_text(root / "thresholds.json", json.dumps(result.as_dict(), indent=1) + "\n")
    return result


__all__ = [
    "CampaignCalibration", "CampaignRun", "CampaignSpec", "CampaignStore", "CaseSpec",
    "ControllerSpec", "Dist", "calibrate_campaign", "campaign_identity", "case_at",
    "case_seed_sequence", "comparison_table", "deterministic_view", "execute_case",
    "generate_cases", "holdout_split", "load_campaign", "parse_campaign", "resolve_surfaces",
    "results_table", "run_campaign", "run_single_case", "summarize",
]
