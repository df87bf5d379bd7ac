"""Cases: a campaign spec -> one fully explicit, picklable :class:`CaseSpec` per index.

Seeds. Case ``i`` owns ``SeedSequence(seed, spawn_key=(i,))`` -- exactly the ``i``-th child
of ``SeedSequence(seed).spawn(n)`` -- so a case is the same whatever the number of cases,
``--limit`` or order of execution, and reruns alone bit for bit (:func:`case_at`). Its
children are: 0 the turbulence seed, 1 the sensor-noise seed, 2 the sampling streams (one
grandchild per dimension, so changing one dimension's distribution leaves the others'
draws unchanged). With ``realizations = N`` the case draws a realization ``r`` and takes
the turbulence and noise seeds of ``SeedSequence(seed, spawn_key=(2**32, r))`` instead.

A case holds its closed-loop :class:`~ftmpc.scenarios.Scenario` (flight point, scaled
reference, limits, faults, sensors, turbulence and seeds) and only what the scenario does
not say: the campaign's labels and scales, the realization, the controller settings.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aircraft.errors import PlantError
from aircraft.faults import Fault, FaultSchedule
from aircraft.flight_point import FlightPoint
from aircraft.plant import MAX_TURBULENCE_SEED
from aircraft.sensors import SensorConfig
from aircraft.signals import SENSOR_CHANNELS
from ftmpc.campaign._json import jsonable
from ftmpc.campaign.spec import DIMENSIONS, CampaignSpec, ControllerSpec, Dist, resolve_surfaces
from ftmpc.campaign.stats import DEFAULT_NZ_TOLERANCE_G
from ftmpc.errors import ConfigError
from ftmpc.scenarios import Doublet, Reference, Scenario

REALIZATION_BRANCH = 2**32
"""First spawn-key entry of the shared realizations (case indices are below it)."""
HOLDOUT_BRANCH = 2**32 + 1
"""First spawn-key entry of the held-out split of a calibration campaign."""
STREAM_TURBULENCE, STREAM_NOISE, STREAM_SAMPLING = 0, 1, 2


def case_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """Case ``index``'s seed sequence: the ``index``-th child of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def _child(ss: np.random.SeedSequence, j: int) -> np.random.SeedSequence:
    """The ``j``-th child of ``ss`` (as ``ss.spawn(j + 1)[j]``, without mutating ``ss``)."""
    return np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, j))


def _seed31(ss: np.random.SeedSequence) -> int:
    """A seed in ``[0, MAX_TURBULENCE_SEED]`` from ``ss``: the first 32-bit word of its state
    shifted right by one (31 bits), or the next word if that exceeds ``2**31 - 3``
    (:func:`aircraft.plant.jsbsim_seed` is one-to-one below it; two values in 2**31 redraw)."""
    for word in ss.generate_state(8, np.uint32):
        if int(word >> 1) <= MAX_TURBULENCE_SEED:
            return int(word >> 1)
    raise ConfigError("no seed in range in eight draws")  # probability 2**-224


@dataclass(frozen=True)
class CaseSpec:
    """One case, fully explicit and picklable: everything a worker needs to run it.

    Attributes:
        index: case number in the campaign.
        campaign: campaign name.
        plants: plants to run on.
        scenario: the closed-loop run (its name is ``<campaign>-<index>``; its reference
            is already scaled by ``amplitude_scale``, its sensor noise by ``noise_scale``;
            ``scenario.seed`` is the turbulence seed, ``scenario.sensors.seed`` the noise seed).
        surfaces_label: the faulted surfaces as written in the spec (None if no fault).
        stall_duration_s: as drawn [s] (stall loads only; inf: lasts the run).
        amplitude_scale: the reference scale applied [-].
        noise_scale: the noise scale applied [-].
        realization: shared realization index (None: the case's own).
        controller: resolved :class:`ControllerSpec`.
        nz_tolerance_g: [g].
    """

    index: int
    campaign: str
    plants: tuple[str, ...]
    scenario: Scenario
    surfaces_label: str | None
    stall_duration_s: float | None
    amplitude_scale: float
    noise_scale: float
    realization: int | None
    controller: ControllerSpec
    nz_tolerance_g: float = DEFAULT_NZ_TOLERANCE_G

    # --- views of the scenario ---------------------------------------------------------
    @property
    def name(self) -> str:
        """Scenario name ``<campaign>-<index>``."""
        return self.scenario.name

    @property
    def fault_kind(self) -> str:
        """``none``, ``stuck`` or ``stall_load`` (every faulted surface has the same kind)."""
        faults = self.scenario.faults.faults
        return faults[0].kind.value if faults else "none"

    @property
    def surfaces(self) -> tuple[str, ...]:
        """Faulted surfaces (empty if none)."""
        return tuple(f.surface for f in self.scenario.faults.faults)

    @property
    def fault_time_s(self) -> float | None:
        """Fault onset [s] (None if none)."""
        faults = self.scenario.faults.faults
        return faults[0].t_start_s if faults else None

    @property
    def side(self) -> str | None:
        """Stall-load side (stall loads only)."""
        return self.scenario.faults.faults[0].side if self.fault_kind == "stall_load" else None

    @property
    def stall_end_s(self) -> float | None:
        """Scheduled end of a stall load [s]; None if none or it lasts the run."""
        if self.fault_kind != "stall_load":
            return None
        return self.scenario.faults.faults[0].t_end_s

    @property
    def flight_point(self) -> FlightPoint:
        """The trim point."""
        return self.scenario.flight_point

    @property
    def turbulence(self) -> str:
        """Turbulence level."""
        return self.scenario.turbulence

    @property
    def delay_frames(self) -> int:
        """Every sensor channel's delay [frames]."""
        return int(self.scenario.sensors.delays_frames[SENSOR_CHANNELS[0]])

    @property
    def turbulence_seed(self) -> int:
        """Seed of the turbulence (the scenario's seed)."""
        return self.scenario.seed

    @property
    def noise_seed(self) -> int:
        """Seed of the sensor noise."""
        return self.scenario.sensors.seed

    # --- derived cases and identities ----------------------------------------------------
    def fault_free(self) -> CaseSpec:
        """The same case without its fault (same seeds, turbulence, flight point, controller)."""
        return dataclasses.replace(
            self,
            scenario=self.scenario.with_(faults=FaultSchedule()),
            surfaces_label=None,
            stall_duration_s=None,
        )

    def baseline_key(self, plant: str) -> str:
        """Identity of the fault-free run of this case on ``plant`` (hex digest)."""
        d = self.fault_free().as_dict()
        for k in (
            "index",
            "campaign",
            "plants",
            "nz_tolerance_g",
            "amplitude_scale",
            "noise_scale",
            "realization",
        ):
            d.pop(k, None)
        d["plant"] = plant
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:24]

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly flat form (the ``case_spec`` of a record; format unchanged)."""
        sc = self.scenario
        return jsonable(
            {
                "index": self.index,
                "campaign": self.campaign,
                "plants": self.plants,
                "duration_s": sc.duration_s,
                "altitude_ft": sc.flight_point.altitude_ft,
                "cas_kt": sc.flight_point.cas_kt,
                "doublets": [(d.start_s, d.half_s, d.amplitude_g) for d in sc.reference.doublets],
                "amplitude_scale": self.amplitude_scale,
                "nz_limits_g": sc.nz_limits_g,
                "fault_kind": self.fault_kind,
                "surfaces": self.surfaces,
                "surfaces_label": self.surfaces_label,
                "fault_time_s": self.fault_time_s,
                "stall_duration_s": self.stall_duration_s,
                "side": self.side,
                "turbulence": sc.turbulence,
                "delay_frames": self.delay_frames,
                "noise_std": dict(sc.sensors.noise_std),
                "noise_scale": self.noise_scale,
                "turbulence_seed": self.turbulence_seed,
                "noise_seed": self.noise_seed,
                "realization": self.realization,
                "controller": self.controller.as_dict(),  # ControllerSpec.LEFT_OUT
                "nz_tolerance_g": self.nz_tolerance_g,
            }
        )


def case_at(spec: CampaignSpec, index: int, *, controller: ControllerSpec | None = None) -> CaseSpec:
    """Case ``index`` of ``spec``, from its own derived seeds (module docstring).

    Args:
        spec: the campaign.
        index: 0 <= index < spec.n_cases.
        controller: resolved controller settings (default ``spec.controller.resolved()``).

    Raises:
        ConfigError: a bad index, or the case's scenario is invalid (naming the case).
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
    for j, d in enumerate(DIMENSIONS):
        dist: Dist = getattr(spec, d.field)
        if dist.kind == "grid":
            v[d.field] = grid_values[d.field]
        else:
            v[d.field] = dist.sample(np.random.default_rng(_child(sampling, j)))
    realization: int | None = None
    source = ss
    if spec.realizations > 0:
        rng = np.random.default_rng(_child(sampling, len(DIMENSIONS)))
        realization = int(rng.integers(spec.realizations))
        source = np.random.SeedSequence(spec.seed, spawn_key=(REALIZATION_BRANCH, realization))
    kind = v["fault_kind"]
    scale = float(v["amplitude_scale"])
    noise_scale = float(v["noise_scale"])
    stall_duration = float(v["stall_duration_s"]) if kind == "stall_load" else None
    try:
        faults: tuple[Fault, ...] = ()
        if kind != "none":
            t0 = float(v["fault_time_s"])
            surfaces = resolve_surfaces(v["surfaces"])
            if kind == "stall_load":
                assert stall_duration is not None
                end = t0 + stall_duration if math.isfinite(stall_duration) else None
                faults = tuple(
                    Fault(s, "stall_load", t0, t_end_s=end, side=str(v["side"]))  # type: ignore[arg-type]
                    for s in surfaces
                )
            else:
                faults = tuple(Fault(s, "stuck", t0) for s in surfaces)  # type: ignore[arg-type]
        delay = int(v["delay_frames"])
        sensors = SensorConfig(
            delays_frames=dict.fromkeys(SENSOR_CHANNELS, delay),
            noise_std={c: s * noise_scale for c, s in spec.noise_std},
            seed=_seed31(_child(source, STREAM_NOISE)),
        )
        fp: FlightPoint = v["flight_point"]
        scenario = Scenario(
            name=f"{spec.name}-{index:06d}",
            duration_s=spec.duration_s,
            flight_point=fp,
            reference=Reference(
                tuple(Doublet(d.start_s, d.half_s, d.amplitude_g * scale) for d in spec.reference.doublets)
            ),
            nz_limits_g=spec.nz_limits_g,
            faults=FaultSchedule(faults),
            sensors=sensors,
            turbulence=v["turbulence"],
            seed=_seed31(_child(source, STREAM_TURBULENCE)),
        )
    except (PlantError, ConfigError) as exc:
        raise ConfigError(f"case {index}: {exc}") from None
    return CaseSpec(
        index=index,
        campaign=spec.name,
        plants=spec.plants,
        scenario=scenario,
        surfaces_label=v["surfaces"] if kind != "none" else None,
        stall_duration_s=stall_duration,
        amplitude_scale=scale,
        noise_scale=noise_scale,
        realization=realization,
        controller=controller or spec.controller.resolved(),
        nz_tolerance_g=spec.nz_tolerance_g,
    )


def generate_cases(
    spec: CampaignSpec, *, limit: int | None = None, indices: Sequence[int] | None = None
) -> list[CaseSpec]:
    """The campaign's cases (the first ``limit``, or the given ``indices``), all validated.

    Building each case's :class:`~ftmpc.scenarios.Scenario` validates every fault schedule
    before anything runs.
    """
    n = spec.n_cases
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise ConfigError(f"--limit must be an integer >= 1, got {limit!r}")
    idx = list(range(min(n, limit) if limit is not None else n)) if indices is None else list(indices)
    controller = spec.controller.resolved()
    cases = [case_at(spec, i, controller=controller) for i in idx]
    check_distinct_turbulence(cases)
    return cases


def check_distinct_turbulence(cases: Sequence[CaseSpec]) -> None:
    """Refuse cases meant to differ (another realization, or with ``realizations = 0``
    another case) that would share a turbulence realization (same JSBSim seed).

    Derived seeds are 31-bit draws: two cases of a campaign collide with probability
    about ``n**2 / 2**32`` (a 200-case campaign: 1e-5); :func:`aircraft.plant.jsbsim_seed`
    makes distinct seeds give distinct turbulence, and this check makes distinct cases
    have distinct seeds.

    Raises:
        ConfigError: naming the two cases (choose another ``[campaign] seed``).
    """
    owner: dict[int, CaseSpec] = {}
    for c in cases:
        if c.turbulence == "none":
            continue
        other = owner.setdefault(c.turbulence_seed, c)
        same_source = other.realization is not None and other.realization == c.realization
        if other is not c and not same_source:
            raise ConfigError(
                f"cases {other.index} and {c.index} would share a turbulence "
                f"realization (seed {c.turbulence_seed}); choose another "
                f"[campaign] seed"
            )


PARAM_COLUMNS: dict[str, str] = {
    "altitude_ft": "float64",
    "cas_kt": "float64",
    "amplitude_scale": "float64",
    "fault_kind": "string",
    "surfaces": "string",
    "fault_time_s": "float64",
    "stall_duration_s": "float64",
    "stall_end_s": "float64",
    "side": "string",
    "turbulence": "string",
    "delay_frames": "Int64",
    "noise_scale": "float64",
    "realization": "Int64",
    "turbulence_seed": "Int64",
    "noise_seed": "Int64",
}
"""The case parameters as columns of the results table (read from a record's ``case_spec``)."""
