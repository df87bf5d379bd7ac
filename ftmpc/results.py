"""Results are data: named time series plus events, saved in standard formats.

A :class:`RunResult` holds one closed-loop run: a ``pandas.DataFrame`` of time series
indexed by time [s] (one row per controller period), a list of :class:`Event`, and a
metadata dict (scenario, plant, configuration, limits). It saves to a directory as
``series.parquet`` (Apache Parquet, any tool reads it), ``events.json`` and
``meta.json``, and loads back identically.

Time-series columns (units in the name where not obvious):
``nz_ref`` pilot reference ν [g]; ``nz_true``, ``nz_meas`` [g]; ``nz_hat`` the MPC's
artificial steady-state nz [g]; ``cmd_<s>``, ``pos_<s>`` (true), ``pos_meas_<s>`` [deg];
``ref_lower_<s>``, ``ref_upper_<s>`` the artificial-reference bounds g_θ [deg];
``travel_lower_<s>``, ``travel_upper_<s>`` the plant's true travel now [deg];
``residual_<s>`` e_δ [deg], ``J_<s>`` [deg RMS], ``mode_<s>`` supervisor mode;
``eps_nl`` [-]; ``status`` solver status, ``iterations``, ``solve_ms``, ``step_ms``;
``slack_max`` [g]; ``cas_kt``, ``h_ft``, ``alpha_deg``, ``theta_deg``, ``q_dps``, ``phi_deg``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

EVENT_KINDS_SUPERVISOR = (
    "detected",
    "diagnosed_stuck",
    "diagnosed_stall_load",
    "stall_load_ended",
    "bounds_restored",
)
EVENT_KINDS_PLANT = ("fault_stuck_start", "fault_stall_load_start", "fault_stall_load_end")
EVENT_KINDS_SOLVER = ("solver_fallback", "nz_observation_skipped")
"""A failed solve's fallback; the chance constraint's spread not updated because the nz
estimate was not finite (e.g. a NaN gust forecast: ``NzSpread.skipped``)."""
EVENT_KINDS_MODEL = ("model_switch",)
"""The prediction model scheduled on CAS switched (``detail``: ``from_kt=... to_kt=...
cas_kt=...``; :mod:`ftmpc.control.model_schedule`, only with ``ControllerConfig.model_schedule``)."""


SAVED_FILES = ("series.parquet", "events.json", "meta.json")
"""What :meth:`RunResult.save` writes into its directory."""


@dataclass(frozen=True)
class Event:
    """Something that happened at time ``t`` [s] on ``surface`` (``""``: none in particular).

    ``kind`` is a supervisor transition (:data:`EVENT_KINDS_SUPERVISOR`), a ground-truth
    fault in the plant (:data:`EVENT_KINDS_PLANT`), a solver fallback
    (:data:`EVENT_KINDS_SOLVER`) or a model switch (:data:`EVENT_KINDS_MODEL`); ``detail``
    carries anything else (e.g. solver status).
    """

    t: float
    surface: str
    kind: str
    detail: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return asdict(self)


@dataclass
class RunResult:
    """One closed-loop run."""

    series: pd.DataFrame
    events: list[Event] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def scenario(self) -> str:
        return str(self.meta.get("scenario", ""))

    @property
    def plant(self) -> str:
        return str(self.meta.get("plant", ""))

    def events_of(self, kind: str, surface: str | None = None) -> list[Event]:
        """Events of one kind (optionally on one surface), in time order."""
        return [e for e in self.events if e.kind == kind and (surface is None or e.surface == surface)]

    def save(self, directory: str | Path) -> Path:
        """Write :data:`SAVED_FILES` (``series.parquet``, ``events.json``, ``meta.json``)
        into ``directory`` (created).

        ``meta.json`` also records the environment that ran it under ``provenance``
        (:func:`ftmpc.environment.environment`: package versions, aircraft XML hash,
        Python, platform) unless the meta already has one.
        """
        from ftmpc.environment import environment

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        self.series.to_parquet(d / "series.parquet")
        (d / "events.json").write_text(json.dumps([e.as_dict() for e in self.events], indent=1))
        meta = {**self.meta}
        meta.setdefault("provenance", environment())
        (d / "meta.json").write_text(json.dumps(meta, indent=1, default=str))
        return d

    @classmethod
    def load(cls, directory: str | Path) -> RunResult:
        """Read a result written by :meth:`save`."""
        d = Path(directory)
        series = pd.read_parquet(d / "series.parquet")
        events = [Event(**e) for e in json.loads((d / "events.json").read_text())]
        meta = json.loads((d / "meta.json").read_text())
        return cls(series, events, meta)
