"""How a campaign's worker processes start: the start method, the modules they preload and
their environment (one BLAS/OpenMP thread each).

Start method. On platforms that have it (Linux, macOS) the workers are forked from a
multiprocessing *forkserver* that imported the closed loop once (:data:`WORKER_PRELOAD`:
JSBSim's module, the controller, the QP solvers, python-control): a worker then starts in
milliseconds instead of the ~2 s a ``spawn``-ed interpreter took to import them, and with
two workers that import was paid twice. The forkserver only imports modules: no JSBSim
FDM, no solver exists in it when it forks, and no thread of ours (pyarrow's jemalloc,
imported with pandas, runs a background thread and registers fork handlers for it). Each
worker builds its own plant, controller and QPs in its initializer and per case, exactly
as a spawned one did, so forking is safe for JSBSim and the results are those of a
spawned worker (tested: the same records with both start methods). Elsewhere (Windows) ``spawn``.

The forkserver lives as long as the process that started it: in a long-lived process (a
notebook, a test session) later campaigns fork from the modules it imported first, so
code edited since then is not seen by the workers (restart the process; a CLI run is
always fresh). Its environment (the thread variables below) is the one it started with.

``ftmpc campaign`` starts the forkserver first thing (:func:`start_worker_server`), so its
imports run on the second core while the parent parses the spec and imports the rest of
the campaign package. This module imports nothing heavy for that reason (nor does
:mod:`ftmpc.campaign`'s ``__init__``, whose names load on first use).

Threads. Worker processes get ``OPENBLAS_NUM_THREADS`` etc. = 1 unless already set (the
controller's matrices are small; threaded BLAS was measured slower even in one process:
4 linear cases 4.8 s with OpenBLAS' default threads, 3.8 s with one). The variables are
read when numpy is loaded, i.e. in the forkserver (or a spawned worker), so they are set
when that process starts (:func:`worker_environment`).
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import os
from collections.abc import Iterator
from contextlib import contextmanager

WORKER_PRELOAD = (
    "ftmpc.closed_loop",
    "ftmpc.campaign.run",
    "ftmpc.compare",
    "ftmpc.control.mpc.backends.daqp",
    "trim.gust",
    "pyarrow.parquet",
    "pyarrow.pandas_compat",
    "pyarrow.vendored.version",
    "pandas.core.arrays.arrow.extension_types",
)
"""Modules the forkserver imports once, before it forks any worker: the closed loop, the
worker's entry points, and what a worker's first task imported on its own until session
10 (the comparison of a record, the default QP backend, the estimator's gust filter, and
pandas' Parquet path for the twin cache, whose last three names are pandas/pyarrow
internals: the forkserver skips a name that fails to import, e.g. in another version;
each worker paid ~25 ms for them before its first case). ``tests/test_campaign_startup.py``
checks that a worker's tasks import nothing else on the default path."""

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables set to 1 for worker processes (unless set already)."""

SAFE_PATH_VARIABLE = "PYTHONSAFEPATH"
"""Set to 1 for worker processes: the forkserver and spawned workers start as
``python -c ...``, which would put the current directory first on ``sys.path``, so that
a campaign run from inside another checkout had its workers import *that* checkout's
``ftmpc`` while the parent (and the manifest's provenance) ran the installed one (found in
session 9: an "old vs new" A/B ran the new code in both). With it, a worker imports what
its parent imports; :func:`ftmpc.campaign.run._init_worker` checks it."""


def start_method() -> str:
    """``forkserver`` where the platform has it, else ``spawn`` (see the module doc)."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def worker_context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of a campaign's own pool, for :func:`start_method`
    (``spawn`` and ``forkserver`` are what the code supports)."""
    method = start_method()
    if method not in ("spawn", "forkserver"):
        raise ValueError(f"worker start method must be 'spawn' or 'forkserver', got {method!r}")
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


@contextmanager
def worker_environment() -> Iterator[None]:
    """While active, processes started from here get one BLAS/OpenMP thread each and no
    current directory on ``sys.path`` (:data:`SAFE_PATH_VARIABLE`).

    The variables are read when a process loads numpy, so they must be in the environment
    when the pool (or the forkserver) starts its processes; they are restored afterwards.
    """
    saved = {k: os.environ.get(k) for k in (*THREAD_VARIABLES, SAFE_PATH_VARIABLE)}
    for k in (*THREAD_VARIABLES, SAFE_PATH_VARIABLE):
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start_worker_server() -> None:
    """Start the forkserver now (its imports overlap with this process' own work); no-op
    where workers are spawned. Idempotent: a running forkserver is reused."""
    if start_method() != "forkserver":
        return
    worker_context()  # sets the forkserver's preload
    from multiprocessing import forkserver

    with worker_environment():
        forkserver.ensure_running()


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0; a process of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
