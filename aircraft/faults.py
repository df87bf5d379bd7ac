"""Elevator jamming faults (paper, Section 2.2 and Figure 1) and their injection.

Both plants use :class:`FaultInjector`, so a fault does the same thing on the JSBSim and
on the linear plant. A fault acts on the *travel available now* of a surface, which the
actuator clips its position state to (see :mod:`aircraft.build_model`):

* ``stuck``: at ``t_start_s`` the surface freezes at the position it has then (δf):
  lower = upper = δf, for the rest of the run.
* ``stall_load`` (blow-down): at ``t_start_s`` the travel beyond δf on the lost side is
  gone: ``side="positive"`` (trailing edge down) sets upper = δf, ``"negative"`` sets
  lower = δf. The surface still moves freely inside ``[lower, δf]`` / ``[δf, upper]`` and
  leaves the jam as soon as it is commanded back. ``side="auto"`` (default) loses the side
  toward which the surface is moving at onset: the aerodynamic hinge moment opposes the
  deflection being driven, which is how a blow-down arises (Goupil et al. 2014, paper
  ref. [18]); a surface at rest loses the side its command points to, or the negative
  side if command and position agree. The stall load ends at ``t_end_s`` (a scheduled
  end, our documented choice; no hinge-moment load law is modelled) and the full travel
  returns; ``t_end_s=None`` means it lasts the whole run.

All times are in seconds and act at the first 0.01-s frame at or after them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from aircraft.errors import PlantError
from aircraft.parameters import FRAME_DT_S, SURFACES, surface_index


class FaultKind(StrEnum):
    """Root cause of a jam (paper, Section 2.2)."""

    STUCK = "stuck"
    STALL_LOAD = "stall_load"


_SIDES = ("auto", "positive", "negative")


@dataclass(frozen=True)
class Fault:
    """One jamming fault on one surface.

    Attributes:
        surface: ``li``, ``ri``, ``lo`` or ``ro``.
        kind: :class:`FaultKind` (or its string value).
        t_start_s: onset time [s].
        t_end_s: end of a stall load [s]; ``None``: lasts the run. Must be ``None`` for stuck.
        side: lost side of a stall load: ``auto``, ``positive`` or ``negative``.
    """

    surface: str
    kind: FaultKind
    t_start_s: float
    t_end_s: float | None = None
    side: str = "auto"

    def __post_init__(self) -> None:
        try:
            surface_index(self.surface)
        except ValueError as exc:
            raise PlantError(f"Fault.surface: {exc}") from None
        try:
            object.__setattr__(self, "kind", FaultKind(self.kind))
        except ValueError:
            raise PlantError(
                f"Fault.kind: unknown fault kind {self.kind!r}; expected one of "
                f"{', '.join(k.value for k in FaultKind)}"
            ) from None
        if not (math.isfinite(self.t_start_s) and self.t_start_s >= 0):
            raise PlantError(f"Fault.t_start_s must be finite and >= 0, got {self.t_start_s!r}")
        if self.side not in _SIDES:
            raise PlantError(f"Fault.side: unknown side {self.side!r}; expected one of {_SIDES}")
        if self.kind is FaultKind.STUCK:
            if self.t_end_s is not None:
                raise PlantError("Fault.t_end_s: a stuck fault is permanent; t_end_s must be None")
            if self.side != "auto":
                raise PlantError("Fault.side applies to stall loads only")
        elif self.t_end_s is not None and not (math.isfinite(self.t_end_s) and self.t_end_s > self.t_start_s):
            raise PlantError(f"Fault.t_end_s must be after t_start_s={self.t_start_s}, got {self.t_end_s!r}")


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of a run; at most one fault per surface at any time."""

    faults: tuple[Fault, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "faults", tuple(self.faults))
        by_surface: dict[str, list[Fault]] = {}
        for f in self.faults:
            by_surface.setdefault(f.surface, []).append(f)
        for s, fs in by_surface.items():
            fs.sort(key=lambda f: f.t_start_s)
            for a, b in itertools.pairwise(fs):
                if a.t_end_s is None or a.t_end_s > b.t_start_s:
                    raise PlantError(
                        f"FaultSchedule: faults on surface {s!r} overlap "
                        f"(one at {a.t_start_s} s, one at {b.t_start_s} s)"
                    )

    @classmethod
    def of(cls, faults: Iterable[Fault]) -> FaultSchedule:
        """Schedule of the given faults."""
        return cls(tuple(faults))

    def validate_for(self, duration_s: float) -> None:
        """Raise :class:`PlantError` if a fault time lies outside ``[0, duration_s)``."""
        for f in self.faults:
            if f.t_start_s >= duration_s:
                raise PlantError(
                    f"fault on {f.surface!r} starts at {f.t_start_s} s, at or after the end of "
                    f"the run ({duration_s} s)"
                )
            if f.t_end_s is not None and f.t_end_s > duration_s:
                raise PlantError(
                    f"stall load on {f.surface!r} ends at {f.t_end_s} s, after the end of the "
                    f"run ({duration_s} s); use t_end_s=None for a stall load that outlasts it"
                )


@dataclass(frozen=True)
class FaultEvent:
    """A fault physically starting or ending in the plant (ground truth, not a detection)."""

    t: float
    surface: str
    kind: str  # "stuck_start", "stall_load_start", "stall_load_end"
    delta_f_deg: float
    side: str = ""


@dataclass
class FaultInjector:
    """Turns a :class:`FaultSchedule` into the travel available per frame.

    State (inspectable): ``lower``/``upper`` [deg] per surface, ``active`` fault per surface,
    ``delta_f`` jam positions [deg], ``events`` so far.
    """

    schedule: FaultSchedule
    nominal_lower: NDArray[np.float64]
    nominal_upper: NDArray[np.float64]
    lower: NDArray[np.float64] = field(init=False)
    upper: NDArray[np.float64] = field(init=False)
    delta_f: NDArray[np.float64] = field(init=False)
    events: list[FaultEvent] = field(default_factory=list, init=False)
    _pending: list[tuple[int, int, Fault]] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        self.lower = np.array(self.nominal_lower, dtype=float)
        self.upper = np.array(self.nominal_upper, dtype=float)
        self.delta_f = np.full(4, np.nan)
        for f in self.schedule.faults:
            start = _frame_at(f.t_start_s)
            self._pending.append((start, 0, f))
            if f.t_end_s is not None:
                self._pending.append((_frame_at(f.t_end_s), 1, f))
        self._pending.sort(key=lambda item: (item[0], item[1]))

    def due(self, frame: int) -> bool:
        """True if a fault starts or ends at or before ``frame`` and is not yet applied."""
        return bool(self._pending) and self._pending[0][0] <= frame

    def update(
        self,
        frame: int,
        position_deg: NDArray[np.float64],
        rate_dps: NDArray[np.float64],
        command_deg: NDArray[np.float64],
    ) -> bool:
        """Apply the faults due at ``frame`` (before that frame's actuator step).

        Returns True if the travel changed.
        """
        changed = False
        while self._pending and self._pending[0][0] <= frame:
            _, is_end, f = self._pending.pop(0)
            i = SURFACES.index(f.surface)
            t = frame * FRAME_DT_S
            if is_end:
                self.lower[i], self.upper[i] = self.nominal_lower[i], self.nominal_upper[i]
                self.events.append(FaultEvent(t, f.surface, "stall_load_end", self.delta_f[i]))
            else:
                df = float(position_deg[i])
                self.delta_f[i] = df
                if f.kind is FaultKind.STUCK:
                    self.lower[i] = self.upper[i] = df
                    self.events.append(FaultEvent(t, f.surface, "stuck_start", df))
                else:
                    side = (
                        f.side
                        if f.side != "auto"
                        else _moving_side(float(rate_dps[i]), float(command_deg[i]) - df)
                    )
                    if side == "positive":
                        self.upper[i] = df
                    else:
                        self.lower[i] = df
                    self.events.append(FaultEvent(t, f.surface, "stall_load_start", df, side))
            changed = True
        return changed


def _frame_at(t_s: float) -> int:
    """First frame index at or after time ``t_s`` (robust to float noise)."""
    return math.ceil(round(t_s / FRAME_DT_S, 9))


def _moving_side(rate: float, command_error: float) -> str:
    if rate != 0.0:
        return "positive" if rate > 0 else "negative"
    if command_error != 0.0:
        return "positive" if command_error > 0 else "negative"
    return "negative"
