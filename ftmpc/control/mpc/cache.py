""":class:`QPCache`: the QP of (7)-(8) built once per process and reused by later MPCs.

Building the problem and the QP (:func:`.problem.build_problem`, :func:`.qp.build_qp`: the
steady-state maps, the Riccati terminal cost, every block of (7a)-(7h), (8)) took ~0.7 s
of a ~1.5-s campaign case; the QP depends only on the prediction model, the trim and the
config, so a campaign worker, whose cases share them, builds it once (issue 10, item 4).

Keyed by value: a fingerprint of the prediction model's arrays and fields, of the trim and
of the config's ``repr`` (frozen dataclasses, floats printed exactly). Equal inputs give the
identical problem and QP, and nothing downstream writes into them (the step copies what it
changes; the backends copy into their solvers; the cached arrays are made read-only, so a
write would raise), so a reused QP changes no result (tested: a case run after others in a
campaign worker is bitwise the case run alone). The cache is an explicit
object passed in (:class:`ftmpc.campaign.run.CaseRunner` holds one); nothing is cached at
module level. Each MPC still gets its own backend (solver set-up) and run-time state.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import OrderedDict
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from ftmpc.control.mpc.config import MPCConfig
from ftmpc.control.mpc.problem import TrackingProblem, build_problem
from ftmpc.control.mpc.qp import TrackingQP, build_qp
from ftmpc.prediction import PredictionModel, TrimValues

if TYPE_CHECKING:
    from aircraft.flight_point import OperatingPoint


def _feed(h: Any, obj: Any) -> None:
    """Hash ``obj`` by value (arrays by dtype, shape and bytes; dataclasses field by field;
    everything else by ``repr``)."""
    if isinstance(obj, np.ndarray):
        h.update(f"{obj.dtype}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__qualname__.encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode())
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, dict):
        for k in sorted(obj, key=repr):
            h.update(repr(k).encode())
            _feed(h, obj[k])
    elif isinstance(obj, (tuple, list)):
        h.update(f"{type(obj).__name__}{len(obj)}".encode())
        for x in obj:
            _feed(h, x)
    else:
        h.update(repr(obj).encode())


def _freeze(obj: Any) -> None:
    """Make the numpy arrays among ``obj``'s fields (and of its sparse matrices) read-only."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        arrays = [v] if isinstance(v, np.ndarray) else [getattr(v, "data", None)] if sp.issparse(v) else []
        for a in arrays:
            if isinstance(a, np.ndarray):
                a.flags.writeable = False


def fingerprint(*objs: Any) -> str:
    """A SHA-256 of ``objs`` by value (:func:`_feed`)."""
    h = hashlib.sha256()
    for o in objs:
        _feed(h, o)
    return h.hexdigest()


class QPCache:
    """Problems and QPs by fingerprint of (prediction model, trim, config), most recent last.

    Attributes:
        size: how many QPs it keeps (the oldest is dropped).
        builds: how many it built (a hit builds nothing).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self.builds = 0
        self._entries: OrderedDict[str, tuple[TrackingProblem, TrackingQP]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(
        self, model: PredictionModel, trim: TrimValues | OperatingPoint, config: MPCConfig | None
    ) -> tuple[TrackingProblem, TrackingQP]:
        """The problem and QP for these inputs: from the cache, or built now and kept."""
        cfg = config if config is not None else MPCConfig()
        key = fingerprint(model, trim, cfg)
        hit = self._entries.get(key)
        if hit is not None:
            self._entries.move_to_end(key)
            return hit
        pr = build_problem(model, trim, cfg)
        value = (pr, build_qp(pr))
        for part in value:  # shared from now on: a write into it raises instead
            _freeze(part)
        self.builds += 1
        self._entries[key] = value
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return value
