"""What every plant does the same way: the frame loop, faults, sensors, the interface.

A plant advances one controller period (Ts = 0.04 s = 4 frames of 0.01 s) per
:meth:`Plant.step` with the four surface commands held constant, applies the fault
schedule at the exact frame, and returns delayed measurements plus the true state.
:class:`aircraft.jsbsim_plant.JSBSimPlant` (nonlinear) and
:class:`aircraft.linear_plant.LinearPlant` differ only in how one frame is computed.

The sensor reading of a frame is taken only if a measurement will use it (with the default
4-frame delays, the last frame of each step: the measurement at the end of step k reads
frame 4k - 4 for every channel) or if ``log_frames`` is on; the other frames still draw
their sensor noise, so the measurements are those of reading every frame. The divergence
check runs on every reading taken (at least once per step).

A step in which no fault starts or ends runs the frames between two readings in one go
(:meth:`Plant._run_frames`: JSBSim's ``fdm.run`` in a tight loop) and skips the unread
frames' sensor slots after them; a step with a fault due runs frame by frame, the fault
applied before its exact frame. Both give the same bits (``tests/test_sensors.py``).
:class:`aircraft.jsbsim_plant.JSBSimPlant` runs that fast path in a compiled kernel when
it is built (``aircraft/_kernels/plant.pyx``; the same bits, ``tests/test_plant_kernel.py``);
this module's code is its reference and its fallback (``FTMPC_KERNELS=python``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from aircraft.errors import PlantError
from aircraft.faults import FaultEvent, FaultInjector, FaultSchedule
from aircraft.fcs import FcsConfig
from aircraft.flight_point import FlightPoint, OperatingPoint
from aircraft.parameters import (
    FRAME_DT_S,
    FRAMES_PER_STEP,
    PLANT_ACTUATORS,
    SURFACES,
)
from aircraft.sensors import SensorBank, SensorConfig
from aircraft.signals import PlantOutput, TrueState, plant_output, true_state

_Extras = tuple[NDArray[np.float64] | None, NDArray[np.float64], float, float, float, float, float, float]
"""What :meth:`Plant.truth` needs besides the reading (:meth:`Plant._extras`)."""

TURBULENCE_LEVELS: dict[str, tuple[float, int]] = {
    "none": (0.0, 0),
    "light": (25.0, 3),
    "moderate": (50.0, 4),
    "severe": (75.0, 6),
}
"""Level -> (wind speed at 20 ft AGL [ft/s], MIL-F-8785C severity index) of JSBSim's
Milspec Dryden model (``atmosphere/turb-type`` 3), as in NOTES-jsbsim.md. The linear plant
has no turbulence model and rejects a level other than ``none``."""


@dataclass(frozen=True)
class PlantConfig:
    """Everything a plant needs for one run.

    Attributes:
        flight_point: where to trim.
        duration_s: run length [s]; fault times must lie inside it.
        faults: the fault schedule.
        sensors: sensor delays and noise.
        turbulence: ``none``, ``light``, ``moderate`` or ``severe``.
        turbulence_seed: seed of the turbulence, in ``[0, MAX_TURBULENCE_SEED]``; JSBSim
            gets :func:`jsbsim_seed` of it (distinct seeds, distinct turbulence).
        fcs: which of the FCS laws around the pitch channel act (:mod:`aircraft.fcs`;
            no-ops on the linear plant).
    """

    flight_point: FlightPoint = field(default_factory=FlightPoint)
    duration_s: float = 60.0
    faults: FaultSchedule = field(default_factory=FaultSchedule)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    turbulence: str = "none"
    turbulence_seed: int = 0
    fcs: FcsConfig = field(default_factory=FcsConfig)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise PlantError(f"PlantConfig.duration_s must be > 0, got {self.duration_s!r}")
        if self.turbulence not in TURBULENCE_LEVELS:
            raise PlantError(
                f"PlantConfig.turbulence: unknown level {self.turbulence!r}; expected one of "
                f"{', '.join(TURBULENCE_LEVELS)}"
            )
        ts = self.turbulence_seed
        if (
            isinstance(ts, bool)
            or not isinstance(ts, int | np.integer)
            or not (0 <= ts <= MAX_TURBULENCE_SEED)
        ):
            raise PlantError(
                f"PlantConfig.turbulence_seed must be an integer in [0, {MAX_TURBULENCE_SEED}], got {ts!r}"
            )
        self.faults.validate_for(self.duration_s)


MAX_TURBULENCE_SEED = 2**31 - 3
"""Largest turbulence seed: :func:`jsbsim_seed` is one-to-one on ``[0, 2**31 - 3]``."""


def jsbsim_seed(seed: int) -> int:
    """The value written to JSBSim's ``simulation/randomseed`` for a turbulence seed.

    JSBSim 1.3.3 seeds a ``std::default_random_engine``, libstdc++'s ``minstd_rand0``: its
    state is ``seed mod (2**31 - 1)`` with 0 replaced by 1, so the seeds 0, 1 and
    ``2**31 - 1`` (and any seed above ``2**31 - 1``, which the int conversion folds) give
    the same turbulence -- measured: identical gust series. Only ``2**31 - 2`` states
    exist, ``1 .. 2**31 - 2``. The map keeps every seed ``1 .. 2**31 - 3`` as it is (their
    results are unchanged) and sends 0 to ``2**31 - 2``, the state no other seed reaches:
    distinct seeds in ``[0, MAX_TURBULENCE_SEED]`` give distinct generator states.
    """
    if not 0 <= seed <= MAX_TURBULENCE_SEED:
        raise PlantError(f"turbulence seed must be in [0, {MAX_TURBULENCE_SEED}], got {seed!r}")
    return int(seed) if seed > 0 else 2**31 - 2


def nominal_travel() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Full travel ``(lower, upper)`` [deg] of each surface, in SURFACES order."""
    lo = np.array([PLANT_ACTUATORS[s].min_deg for s in SURFACES])
    hi = np.array([PLANT_ACTUATORS[s].max_deg for s in SURFACES])
    return lo, hi


class Plant(ABC):
    """One run of a plant. Build a fresh one per run.

    Inspectable state: :attr:`frame` (frames run), :attr:`command_deg` (held command),
    :attr:`injector` (travel now, fault events), :attr:`sensors` (delay lines).
    """

    kind: str = ""
    _reading_has_positions: bool = False
    """Columns 6:10 of :meth:`_reading` are exactly the surface positions
    :meth:`_surface_state` returns (then :meth:`truth` does not read them twice)."""

    def __init__(
        self, config: PlantConfig, operating_point: OperatingPoint, *, log_frames: bool = False
    ) -> None:
        self.config = config
        self.frame_log: list[NDArray[np.float64]] | None = [] if log_frames else None
        """With ``log_frames``: the true sensor reading of every frame (index = frame)."""
        self.operating_point = operating_point
        self.frame = 0
        self.command_deg = np.array([operating_point.elevator_deg[s] for s in SURFACES])
        lo, hi = nominal_travel()
        self.injector = FaultInjector(config.faults, lo, hi)
        self._n_frames = round(config.duration_s / FRAME_DT_S)
        reading = self._reading()
        self.sensors = SensorBank(config.sensors, reading)
        if self.frame_log is not None:
            self.frame_log.append(self._reading())
        # Frames whose reading is never consumed: a measurement is only taken at the end of
        # a step (frame multiple of FRAMES_PER_STEP) and reads channel c at frame k - D_c,
        # so frame f is needed only if (f + D_c) % FRAMES_PER_STEP == 0 for some c. The
        # last frame of each step is always read (divergence check, truth()); with
        # log_frames every frame is.
        needed = self.sensors.frames_needed(FRAMES_PER_STEP)
        self._read_frame = tuple(
            self.frame_log is not None or r == 0 or needed[r] for r in range(FRAMES_PER_STEP)
        )
        # The same as runs of frames for step()'s fast path: a step starts at a frame
        # multiple of FRAMES_PER_STEP, so run n_i frames, skip the n_i - 1 unread ones, read
        # the last (the segments end at every read frame; the last frame is always read).
        segments, run = [], 0
        for r in range(1, FRAMES_PER_STEP + 1):
            run += 1
            if self._read_frame[r % FRAMES_PER_STEP]:
                segments.append(run)
                run = 0
        self._segments = tuple(segments)
        self._last_reading = reading
        self._last_reading_frame = 0
        self._last_extras: _Extras | None = None

    # --- what a concrete plant provides -------------------------------------------------
    @abstractmethod
    def _reading(self) -> NDArray[np.float64]:
        """True sensor values now: q, V, alpha, theta, h, nz, delta x 4."""

    @abstractmethod
    def _surface_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True surface positions [deg] and rates [deg/s]."""

    def _surface_rates(self) -> NDArray[np.float64]:
        """True surface rates [deg/s] (default: from :meth:`_surface_state`)."""
        return self._surface_state()[1]

    @abstractmethod
    def _set_command(self, command_deg: NDArray[np.float64]) -> None:
        """Hold ``command_deg`` from now on."""

    @abstractmethod
    def _set_travel(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
        """Limit the surfaces' position states to ``[lower, upper]`` from the next frame."""

    @abstractmethod
    def _run_frame(self) -> None:
        """Advance one 0.01-s frame (:attr:`frame` is that of the frame being run)."""

    def _run_frames(self, n: int) -> None:
        """Advance ``n`` frames and :attr:`frame` by ``n`` (nothing read or written in
        between: no fault is due in them). A plant may run them in one tight loop."""
        run_frame = self._run_frame
        for _ in range(n):
            run_frame()
            self.frame += 1

    def _reading_and_extras(self) -> tuple[NDArray[np.float64], _Extras | None]:
        """:meth:`_reading` and, if the plant reads them in the same pass, what
        :meth:`truth` needs besides it (:meth:`_extras`); None: :meth:`truth` asks."""
        return self._reading(), None

    def _extras(self) -> _Extras:
        """What :meth:`truth` needs besides the reading: ``(positions or None, rates, cas,
        phi, beta, aileron, rudder, throttle)`` (positions None: columns 6:10 of the
        reading, :attr:`_reading_has_positions`)."""
        cas, phi = self._extra_truth()
        beta, aileron, rudder, throttle = self._fcs_truth()
        if self._reading_has_positions:
            return None, self._surface_rates(), cas, phi, beta, aileron, rudder, throttle
        pos, rate = self._surface_state()
        return pos, rate, cas, phi, beta, aileron, rudder, throttle

    @abstractmethod
    def _extra_truth(self) -> tuple[float, float]:
        """Calibrated airspeed [kt] and bank angle [rad] now."""

    def _fcs_truth(self) -> tuple[float, float, float, float]:
        """Sideslip [rad], aileron [deg], rudder [deg], throttle [-] now (no lateral axes
        and fixed thrust unless a plant overrides this)."""
        return 0.0, 0.0, 0.0, self.operating_point.throttle

    # --- the shared loop -----------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self.frame * FRAME_DT_S

    @property
    def fault_events(self) -> list[FaultEvent]:
        """Faults that physically started or ended so far (ground truth)."""
        return list(self.injector.events)

    def output(self) -> PlantOutput:
        """Measurement and true state now."""
        return plant_output(self.sensors.measure(self.frame * FRAME_DT_S), self.truth())

    def truth(self) -> TrueState:
        """The true state now."""
        if self._last_reading_frame == self.frame:
            # the extras read with the reading serve once (their rate array goes into this
            # TrueState; another call reads the nodes again, as every call did). They are the
            # plant's values now because nothing writes a node between a step's last reading
            # and its output() (the next writes are the next step's command and travel): a
            # caller that writes plant properties in between must read anew
            r, extras, self._last_extras = self._last_reading, self._last_extras, None
        else:
            r, extras = self._reading(), None
        pos, rate, cas, phi, beta, aileron, rudder, throttle = extras or self._extras()
        if pos is None:
            pos = r[6:10].copy()
        q, V, alpha, theta, h, nz = r[:6].tolist()
        inj = self.injector
        # = TrueState(t, q, V, ..., throttle), without the frozen dataclass's per-field cost
        return true_state(
            self.frame * FRAME_DT_S,
            q,
            V,
            alpha,
            theta,
            h,
            nz,
            pos,
            rate,
            self.command_deg.copy(),
            cas,
            phi,
            inj.lower.copy(),
            inj.upper.copy(),
            beta,
            aileron,
            rudder,
            throttle,
        )

    def step(self, command_deg: NDArray[np.float64]) -> PlantOutput:
        """Hold ``command_deg`` (4,) [deg, absolute] for one controller period (4 frames)."""
        command = np.asarray(command_deg, dtype=float)
        if command.shape != (len(SURFACES),) or not all(map(math.isfinite, command.tolist())):
            raise PlantError(
                f"command must be 4 finite deflections [deg] in order {SURFACES}, got {command!r}"
            )
        if self.frame + FRAMES_PER_STEP > self._n_frames:
            raise PlantError(f"step past the end of the run ({self.config.duration_s} s) at t={self.t:.2f} s")
        self.command_deg = command.copy()
        self._set_command(command)
        # (due() is monotone in the frame: nothing due by the last frame, nothing before)
        injector, sensors = self.injector, self.sensors
        if injector.due(self.frame + FRAMES_PER_STEP - 1) or self.frame_log is not None:
            self._frame_by_frame()
            return self.output()
        # Fast path: no fault due in this step, so the frames between two readings run in
        # one go and the unread ones are skipped after them (the sensors do not look at the
        # plant when they skip, and the noise is drawn in frame order all the same).
        for n in self._segments:
            self._run_frames(n)
            frame = self.frame
            if n > 1:
                sensors.skip_frames(frame - n + 1, n - 1)  # never measured (see __init__)
            self._take_reading(frame)
        return self.output()

    def _take_reading(self, frame: int) -> None:
        """Read the plant at ``frame`` (= :attr:`frame`) into the sensors; divergence check."""
        sensors = self.sensors
        reading, extras = self._reading_and_extras()
        sensors.record(frame, reading)
        self._last_reading = reading
        self._last_extras = extras
        self._last_reading_frame = frame
        if self.frame_log is not None:
            self.frame_log.append(reading)
        if not all(map(math.isfinite, sensors.last.tolist())):  # (= np.isfinite(.).all(), faster)
            raise PlantError(f"the plant diverged (non-finite state) at t={self.t:.2f} s")

    def _frame_by_frame(self) -> None:
        """One step frame by frame: faults applied at their exact frame, every frame read
        that a measurement or the frame log needs."""
        injector, sensors, read_frame = self.injector, self.sensors, self._read_frame
        run_frame = self._run_frame
        for _ in range(FRAMES_PER_STEP):
            if injector.due(self.frame):
                pos, rate = self._surface_state()
                injector.update(self.frame, pos, rate, self.command_deg)
                self._set_travel(injector.lower, injector.upper)
            run_frame()
            frame = self.frame = self.frame + 1
            if not read_frame[frame % FRAMES_PER_STEP]:
                sensors.skip(frame)  # never measured (see __init__)
                continue
            self._take_reading(frame)
