"""Sensors: per-channel delays in whole 0.01-s frames and optional Gaussian noise.

Delays are applied here, in Python, for both plants, rather than by JSBSim's
``<sensor><delay>``: that delay is fixed when the model loads and was measured one frame
shorter than configured (NOTES-jsbsim.md), while ours is a per-scenario setting and is
exact: the measurement of channel ``c`` available at frame ``k`` is the sensor reading of
frame ``k - delay[c]`` (the reading at frame 0 before the run starts). Noise is added to
each frame's reading before the delay, from a seeded generator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from aircraft.errors import PlantError
from aircraft.signals import SENSOR_CHANNELS, Measurement, measurement

# Column layout of a sensor reading: q, V, alpha, theta, h, nz, delta x 4.
_COLUMNS = ("q", "V", "alpha", "theta", "h", "nz", "delta", "delta", "delta", "delta")

DEFAULT_DELAYS_FRAMES: dict[str, int] = {c: 4 for c in SENSOR_CHANNELS}
"""Default delay of every channel: 4 frames = 0.04 s = one controller period (our choice;
the paper states the measurements are delayed but not by how much)."""


@dataclass(frozen=True)
class SensorConfig:
    """Sensor delays and noise of a scenario.

    Attributes:
        delays_frames: channel -> delay in 0.01-s frames (>= 0). Missing channels take
            :data:`DEFAULT_DELAYS_FRAMES`.
        noise_std: channel -> standard deviation of white noise, in the channel's units
            (rad/s, ft/s, rad, rad, ft, g, deg). Missing channels are noiseless.
        seed: seed of the noise generator.
    """

    delays_frames: Mapping[str, int] = field(default_factory=dict)
    noise_std: Mapping[str, float] = field(default_factory=dict)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, table in (("delays_frames", self.delays_frames), ("noise_std", self.noise_std)):
            unknown = sorted(set(table) - set(SENSOR_CHANNELS))
            if unknown:
                raise PlantError(
                    f"SensorConfig.{name}: unknown channel(s) {unknown}; expected among {SENSOR_CHANNELS}"
                )
        for c, d in self.delays_frames.items():
            if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
                raise PlantError(
                    f"SensorConfig.delays_frames[{c!r}] must be an integer >= 0 frames, got {d!r}"
                )
        for c, s in self.noise_std.items():
            if not (math.isfinite(s) and s >= 0):
                raise PlantError(f"SensorConfig.noise_std[{c!r}] must be >= 0, got {s!r}")
        merged = {**DEFAULT_DELAYS_FRAMES, **{c: int(d) for c, d in self.delays_frames.items()}}
        object.__setattr__(self, "delays_frames", merged)
        object.__setattr__(self, "noise_std", {c: float(s) for c, s in self.noise_std.items()})


NOISE_BLOCK_FRAMES = 256
"""Frames of sensor noise drawn per call of the generator (:meth:`SensorBank._next_noise`)."""


class SensorBank:
    """Delay line and noise for every sensor channel (explicit, inspectable state)."""

    def __init__(self, config: SensorConfig, initial_reading: NDArray[np.float64]) -> None:
        self.config = config
        self._delay = np.array([config.delays_frames[c] for c in _COLUMNS])
        self._std = np.array([config.noise_std.get(c, 0.0) for c in _COLUMNS])
        self._noise = bool(self._std.any())
        self._rng = np.random.default_rng(config.seed)
        # the noise, drawn NOISE_BLOCK_FRAMES frames at a time (the same numbers, in the same
        # order, as one draw per frame: see _next_noise)
        self._block = np.empty((0, len(_COLUMNS)))
        self._block_row = 0
        depth = int(self._delay.max()) + 1
        self._buffer = np.empty((depth, len(_COLUMNS)))
        self._frame = -1
        self._depth = depth
        self._initial = self._noisy(np.asarray(initial_reading, dtype=float))
        self._buffer[:] = self._initial
        self.last = self._initial
        self._frame = 0
        self._cols = np.arange(len(_COLUMNS))
        # Buffer rows read at a frame k >= max delay depend only on k % depth; as flat
        # indices into the (row-major) buffer: ``buffer.take(flat) == buffer[src, cols]``.
        self._src_steady = [(k - self._delay) % depth for k in range(depth)]
        self._flat_steady = [src * len(_COLUMNS) + self._cols for src in self._src_steady]

    def _next_noise(self) -> NDArray[np.float64]:
        """The next frame's standard-normal draws (10,). Drawn in blocks of
        :data:`NOISE_BLOCK_FRAMES` frames: numpy's ``Generator.standard_normal`` fills an
        array from the bit stream in order, keeping nothing between calls, so row ``k`` of a
        ``(n, 10)`` draw is exactly the ``k``-th of ``n`` draws of 10 (the per-frame draw
        this replaced, issue 10: ~3 µs per frame; ``tests/test_sensors.py`` checks it)."""
        r = self._block_row
        if r == len(self._block):
            self._block = self._rng.standard_normal((NOISE_BLOCK_FRAMES, len(_COLUMNS)))
            r = 0
        self._block_row = r + 1
        return self._block[r]

    def _noisy(self, reading: NDArray[np.float64]) -> NDArray[np.float64]:
        if not self._noise:
            return reading.copy()
        return reading + self._std * self._next_noise()

    def record(self, frame: int, reading: NDArray[np.float64]) -> None:
        """Store the true reading of ``frame`` (frames are recorded in order, from 1)."""
        if frame != self._frame + 1:
            raise PlantError(f"SensorBank: frame {frame} recorded after frame {self._frame}")
        self.last = self._noisy(np.asarray(reading, dtype=float))
        self._buffer[frame % self._depth] = self.last
        self._frame = frame

    def skip(self, frame: int) -> None:
        """Advance past ``frame`` without its reading: for a frame no measurement will read
        (:meth:`frames_needed`). The noise of the frame is still drawn, so the noise of every
        recorded frame is what it would have been; the slot holds NaN, and :attr:`last`
        stays the last recorded reading."""
        if frame != self._frame + 1:
            raise PlantError(f"SensorBank: frame {frame} skipped after frame {self._frame}")
        if self._noise:
            self._next_noise()
        self._buffer[frame % self._depth] = np.nan
        self._frame = frame

    def skip_frames(self, first: int, n: int) -> None:
        """:meth:`skip` of the ``n`` frames ``first, first + 1, ...`` (one call)."""
        if first != self._frame + 1:
            raise PlantError(f"SensorBank: frame {first} skipped after frame {self._frame}")
        if self._noise:
            r = self._block_row + n
            if r <= len(self._block):
                self._block_row = r  # the n rows of this block are those frames' draws
            else:
                for _ in range(n):
                    self._next_noise()
        buffer, depth = self._buffer, self._depth
        for frame in range(first, first + n):
            buffer[frame % depth] = np.nan
        self._frame = first + n - 1

    def frames_needed(self, period: int) -> tuple[bool, ...]:
        """For measurements taken every ``period`` frames (at frames multiple of it): per
        residue ``r`` of a frame number modulo ``period``, whether some channel reads that
        frame (``(r + delay) % period == 0``)."""
        return tuple(bool(np.any((r + self._delay) % period == 0)) for r in range(period))

    def measure(self, t: float) -> Measurement:
        """The measurement available at the latest recorded frame, at time ``t`` [s]."""
        k = self._frame
        if k >= self._depth - 1:  # no delay reaches before frame 0
            flat = self._flat_steady[k % self._depth]
        else:
            flat = (np.maximum(k - self._delay, 0) % self._depth) * len(_COLUMNS) + self._cols
        v = self._buffer.take(flat)  # = self._buffer[src, self._cols], a new array
        q, V, alpha, theta, h, nz = v[:6].tolist()
        return measurement(t, q, V, alpha, theta, h, nz, v[6:10])
