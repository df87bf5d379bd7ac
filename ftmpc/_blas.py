"""Builds on one BLAS thread, so their bits do not depend on the thread count.

LAPACK's Riccati and matrix-exponential routines (``scipy.linalg.solve_discrete_are``,
``expm``) block their work by the number of BLAS threads, so on some CPUs (seen on an AMD
EPYC with OpenBLAS) a problem built in a user's process (one thread per core) differed in
its last bits from the same problem built in a campaign worker (one thread,
:mod:`ftmpc.campaign.pool`): a case rerun alone no longer reproduced its campaign record.
Covered: :class:`ftmpc.controller.FaultTolerantController` (its estimator and gust filter,
the diagnosis design, the threshold schedule, the model-schedule bank) and
:class:`ftmpc.control.mpc.TrackingMPC` (the QP, also through its cache), and the actuators'
memoized discretization (``aircraft.parameters._zoh_discrete``). Not covered: a
``StateEstimator`` or a prediction model built on its own, ``trim.linearize`` (its results
were checked equal at 1 and 2 threads here). The per-step arithmetic is numpy on small
arrays that BLAS does not thread. ``threadpoolctl`` restores the caller's limits on exit;
the limit is process-wide while it holds, so set-ups in two Python threads at once are not
isolated.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from threadpoolctl import get_cached_controller

P = ParamSpec("P")
R = TypeVar("R")


def one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn`` run with every BLAS/OpenMP pool limited to one thread (restored after)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        # threadpoolctl's cached controller (>= 3.8): the loaded libraries are scanned again
        # only when a module was imported since the last look; threadpool_limits rescanned
        # them on every call (~3 ms here, 3-33 ms under load, several calls per controller
        # build: 1-10 % of a 20-s campaign case), a kept controller's limit is ~0.03 ms.
        # Blind spot (threadpoolctl's too): a BLAS loaded by ctypes/dlopen without an import.
        with get_cached_controller().limit(limits=1):
            return fn(*args, **kwargs)

    return wrapper
