"""The surface bounds the MPC step takes as input, held in one place.

Two kinds, both absolute [deg] per surface (SURFACES order), both changed at run time by
the fault-tolerant scheme without re-building any solver (vectors only):

* **reference bounds** ``g_θ`` of (7e) on the effective steady positions (the paper's
  reconfiguration, Remark 10; the supervisor drives them);
* **command bounds** on the predicted commands ``u_0..u_{N-1}`` of (7d) (an option for a
  surface diagnosed stuck, and what an active-diagnosis probe pins; not in the paper).

Both start at the physical travel. :attr:`SurfaceBounds.version` counts the changes, so
the step recomputes what depends on them only when they change.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aircraft.parameters import SURFACES, surface_index
from ftmpc.control.mpc.results import MPCInputError

N_SURFACES = len(SURFACES)


class SurfaceBounds:
    """Reference bounds ``g_θ`` and command bounds per surface, absolute [deg].

    Args:
        travel_deg: (4, 2) travel (lower, upper) per surface, absolute [deg]: the default
            of both and the range the command bounds must lie in.

    Inspectable: :attr:`reference` and :attr:`command` (read-only (4, 2) copies),
    :attr:`version`.
    """

    def __init__(self, travel_deg: ArrayLike) -> None:
        t = np.array(travel_deg, dtype=float)
        if t.shape != (N_SURFACES, 2):
            raise MPCInputError(f"travel must have shape (4, 2) ({SURFACES}), got {t.shape}")
        self._travel = t
        self._ref = t.copy()
        self._cmd = t.copy()
        self._cmd_set = np.zeros(N_SURFACES, dtype=bool)
        self.version = 0

    @property
    def travel(self) -> NDArray[np.float64]:
        """(4, 2) travel, absolute [deg] (a copy)."""
        return self._travel.copy()

    @property
    def reference(self) -> NDArray[np.float64]:
        """(4, 2) ``g_θ`` (lower, upper), absolute [deg] (a copy)."""
        return self._ref.copy()

    @property
    def command(self) -> NDArray[np.float64]:
        """(4, 2) command bounds (lower, upper), absolute [deg] (a copy)."""
        return self._cmd.copy()

    def command_bounded(self) -> NDArray[np.bool_]:
        """Per surface: the command bounds were set (differ from the travel default)."""
        return self._cmd_set.copy()

    def reference_view(self) -> NDArray[np.float64]:
        """The reference bounds array itself (no copy; do not modify)."""
        return self._ref

    def command_view(self) -> NDArray[np.float64]:
        """The command bounds array itself (no copy; do not modify)."""
        return self._cmd

    # --- reference bounds g_θ (7e) --------------------------------------------------------
    def set_reference(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Set ``g_θ`` of one surface.

        Raises:
            MPCInputError: unknown surface, non-finite values, or ``lower > upper``.
        """
        i = _checked_surface(surface)
        self._ref[i] = _checked_interval(surface, lower_deg, upper_deg)
        self.version += 1

    def set_all_reference(self, bounds_deg: ArrayLike) -> None:
        """Set ``g_θ`` of all surfaces from a (4, 2) array of (lower, upper)."""
        b = np.asarray(bounds_deg, dtype=float)
        if b.shape != (N_SURFACES, 2):
            raise MPCInputError(f"bounds must have shape (4, 2) ({SURFACES}), got {b.shape}")
        for s, (lo, hi) in zip(SURFACES, b, strict=True):
            self.set_reference(s, lo, hi)

    def reset_reference(self) -> None:
        """``g_θ = g`` (the travel) for every surface."""
        self._ref = self._travel.copy()
        self.version += 1

    # --- command bounds (7d) --------------------------------------------------------------
    def set_command(self, surface: str, lower_deg: float, upper_deg: float) -> None:
        """Bound the predicted commands of one surface.

        Raises:
            MPCInputError: unknown surface, non-finite values, ``lower > upper``, or bounds
                outside the travel.
        """
        i = _checked_surface(surface)
        lo, hi = _checked_interval(surface, lower_deg, upper_deg)
        t_lo, t_hi = self._travel[i]
        if lo < t_lo or hi > t_hi:
            raise MPCInputError(
                f"command bounds of {surface!r} [{lo}, {hi}] deg must lie inside the travel "
                f"[{t_lo}, {t_hi}] deg"
            )
        self._cmd[i] = (lo, hi)
        self._cmd_set[i] = True
        self.version += 1

    def reset_command(self) -> None:
        """Command bounds of every surface back to the travel."""
        self._cmd = self._travel.copy()
        self._cmd_set[:] = False
        self.version += 1


def _checked_surface(surface: str) -> int:
    try:
        return surface_index(surface)
    except ValueError as exc:
        raise MPCInputError(str(exc)) from None


def _checked_interval(surface: str, lower_deg: float, upper_deg: float) -> tuple[float, float]:
    lo, hi = float(lower_deg), float(upper_deg)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise MPCInputError(f"bounds of {surface!r} must be finite, got [{lo!r}, {hi!r}]")
    if lo > hi:
        raise MPCInputError(f"bounds of {surface!r}: lower {lo} deg > upper {hi} deg")
    return lo, hi
