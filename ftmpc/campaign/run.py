"""Running cases: a :class:`CaseRunner` (built by a factory, caches passed in) and the
campaign orchestration (:func:`run_campaign`) over any ``concurrent.futures`` executor.

A :class:`CaseRunner` holds what a process reuses from case to case: the linearized models
by flight point and the fault-free twins (in memory, bounded, and on disk in the
campaign's ``baselines/``). Nothing is cached at module level: the runner is made by
:func:`make_runner` and passed to :func:`execute_case`; a worker process makes its own
once, in the pool's initializer (:func:`_init_worker`), and keeps it in its one
per-process slot for the cases it is sent.

Execution goes through the :mod:`concurrent.futures` interface: a ``ProcessPoolExecutor``
of ``workers`` processes (forked from a forkserver that preloaded the closed loop where
the platform has one, else spawned: :mod:`ftmpc.campaign.pool`; each worker builds its
own JSBSim instances, only the picklable :class:`~ftmpc.campaign.cases.CaseSpec` travels), any
``Executor`` passed in, e.g. ``dask.distributed.Client(address).get_executor()``, or
``workers=0``: in this process, one case after the other (for debugging). Worker
processes start with one BLAS/OpenMP thread each (``OPENBLAS_NUM_THREADS`` etc., unless
already set; :func:`~ftmpc.campaign.pool.worker_environment`).

Determinism. An OSQP wall-clock limit (``time_limit``, off by default in the controller
too) makes a solve's outcome depend on the machine's load; a campaign keeps it off by
default (``osqp_time_limit_s = 0``) so that its results depend only on its spec and the
code. A case that raises is recorded with its error (type, message, traceback) and the
campaign goes on.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections import OrderedDict, deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ftmpc.campaign._json import jsonable
from ftmpc.campaign.cases import CaseSpec, case_at, generate_cases
from ftmpc.campaign.pool import process_alive, worker_context, worker_environment
from ftmpc.campaign.provenance import campaign_identity
from ftmpc.campaign.spec import CampaignSpec
from ftmpc.campaign.stats import case_statistics, timing_statistics
from ftmpc.campaign.store import (
    RECORD_FORMAT,
    CampaignStore,
    atomic_write_text,
    check_output_dir,
)
from ftmpc.campaign.summary import summarize
from ftmpc.errors import ConfigError, FtmpcError
from ftmpc.results import RunResult

TABLE_INTERVAL_S = 10.0
"""``results.parquet`` is rebuilt from the records at most this often during a run [s]
(and always at its end): the records, not the table, are what a resume reads, and
rebuilding it after every case cost the parent process CPU the workers need."""

_PR_SET_PDEATHSIG = 1
"""``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``."""

BASELINE_MEMO = 64
"""Fault-free twins a runner keeps in memory (least recently used dropped first)."""


# --- one case ---------------------------------------------------------------------------
def _new_qp_cache() -> Any:
    """A :class:`~ftmpc.control.mpc.QPCache` (imported here: the parent process of a pool
    never loads the MPC and its solvers)."""
    from ftmpc.control.mpc.cache import QPCache

    return QPCache()


def _new_design_cache() -> Any:
    """A :class:`~ftmpc.controller.DesignCache` (imported here, as :func:`_new_qp_cache`)."""
    from ftmpc.controller import DesignCache

    return DesignCache()


@dataclass
class CaseRunner:
    """Runs cases; holds the caches one process reuses between them.

    Attributes:
        cache_dir: directory of the fault-free twin cache on disk (None: memory only).
        models: linearized models by ``(altitude_ft, cas_kt)``.
        qp_cache: the MPC problems and QPs its runs share (built once per process).
        design_cache: the controllers' diagnosis designs, prediction models and estimators
            its runs share (built once per process).
        baselines: fault-free twins (their ``nz_true`` only) by
            :meth:`~ftmpc.campaign.cases.CaseSpec.baseline_key`, most recent last.
        memo: how many twins ``baselines`` keeps.
    """

    cache_dir: Path | None = None
    models: dict[tuple[float, float], Any] = field(default_factory=dict)
    baselines: OrderedDict[str, RunResult] = field(default_factory=OrderedDict)
    memo: int = BASELINE_MEMO
    twins_run: int = 0
    """Fault-free twins this runner has run (not found in a cache)."""
    qp_cache: Any = field(default_factory=_new_qp_cache)
    """The MPC's QP, built once per process for each (flight point, config) its cases use
    (:mod:`ftmpc.control.mpc.cache`: the same QP, so the same results)."""
    design_cache: Any = field(default_factory=_new_design_cache)
    """The controller's designs, built once per process for each (flight point, config)
    (:class:`ftmpc.controller.DesignCache`: the same designs, so the same results)."""

    def model(self, case: CaseSpec) -> Any:
        """The linearized model at the case's flight point (built once per runner)."""
        fp = case.flight_point
        key = (fp.altitude_ft, fp.cas_kt)
        if key not in self.models:
            from trim import linearize

            self.models[key] = linearize(fp)
        return self.models[key]

    def run(self, case: CaseSpec, plant: str) -> RunResult:
        """One closed-loop run of the case on ``plant``."""
        from ftmpc.closed_loop import run_scenario

        return run_scenario(
            case.scenario,
            plant=plant,
            config=case.controller.config(),
            model=self.model(case),
            qp_cache=self.qp_cache,
            design_cache=self.design_cache,
        )

    def remember(self, key: str, result: RunResult) -> RunResult:
        """Keep a fault-free run's ``nz_true`` in memory and on disk; return the slim copy."""
        slim = RunResult(result.series[["nz_true"]].copy(), [], {"scenario": result.scenario})
        self._keep(key, slim)
        if self.cache_dir is not None:
            try:
                path = self.cache_dir / f"{key}.parquet"
                if not path.exists():
                    self.cache_dir.mkdir(parents=True, exist_ok=True)
                    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                    slim.series.to_parquet(tmp)
                    os.replace(tmp, path)
            except OSError:
                pass  # the cache is an optimisation; an unwritable directory only costs reruns
        return slim

    def _keep(self, key: str, slim: RunResult) -> None:
        self.baselines[key] = slim
        self.baselines.move_to_end(key)
        while len(self.baselines) > self.memo:
            self.baselines.popitem(last=False)

    def cached_twin(self, key: str) -> RunResult | None:
        """A fault-free twin from memory or the disk cache; None if neither has it."""
        if key in self.baselines:
            self.baselines.move_to_end(key)
            return self.baselines[key]
        if self.cache_dir is not None:
            path = self.cache_dir / f"{key}.parquet"
            if path.exists():
                try:
                    slim = RunResult(pd.read_parquet(path), [], {})
                except (OSError, ValueError):
                    return None
                self._keep(key, slim)
                return slim
        return None

    def fault_free(self, case: CaseSpec, plant: str) -> RunResult:
        """The fault-free twin of ``case`` on ``plant``: from memory, the disk cache, or run now."""
        key = case.baseline_key(plant)
        cached = self.cached_twin(key)
        if cached is not None:
            return cached
        self.twins_run += 1
        return self.remember(key, self.run(case.fault_free(), plant))


def make_runner(cache_dir: str | Path | None = None) -> CaseRunner:
    """The factory of case runners (one per process; ``cache_dir``: the twin cache)."""
    return CaseRunner(cache_dir=Path(cache_dir) if cache_dir else None)


def _error(exc: BaseException) -> dict[str, str]:
    return {
        "type": type(exc).__name__,
        "message": str(exc),
        "traceback": "".join(traceback.format_exception(exc)),
    }


def build_case_record(
    case: CaseSpec,
    runs: Mapping[str, RunResult | BaseException],
    twins: Mapping[str, RunResult | None],
    wall_s: float,
) -> dict[str, Any]:
    """The record of one finished case: the one place where a record is assembled.

    Args:
        case: the case.
        runs: plant -> its run, or the exception the run raised.
        twins: plant -> the fault-free twin (None for a fault-free case).
        wall_s: wall time of the whole case [s].

    Returns:
        ``format``, ``case``, ``campaign``, ``status`` (``ok`` / ``failed``), ``case_spec``,
        per plant ``runs[plant]`` = {``status``, ``stats``, ``timing``, ``events``,
        ``error``}, for two plants the ``comparison`` (:mod:`ftmpc.compare`) and its
        ``comparison_flat`` scalars, ``timing_wall_s``.
    """
    from ftmpc.compare import compare_results

    out: dict[str, Any] = {}
    ok: dict[str, RunResult] = {}
    for plant, r in runs.items():
        if isinstance(r, BaseException):
            out[plant] = {"status": "failed", "stats": None, "timing": None, "events": [], "error": _error(r)}
            continue
        try:
            stats = case_statistics(r, fault_free=twins.get(plant), nz_tolerance_g=case.nz_tolerance_g)
            out[plant] = {
                "status": "ok",
                "stats": stats,
                "timing": timing_statistics(r),
                "events": [e.as_dict() for e in r.events],
                "error": None,
                "schedule": r.meta.get("schedule"),  # FD thresholds at the point (ftmpc.scheduling)
            }
            ok[plant] = r
        except Exception as exc:  # a failing case is data, not the end of the campaign
            out[plant] = {
                "status": "failed",
                "stats": None,
                "timing": None,
                "events": [],
                "error": _error(exc),
            }
    comparison = flat = None
    if len(ok) == 2:
        try:
            c = compare_results(
                ok["jsbsim"], ok["linear"], k_eps_g=case.controller.config().mpc.k_eps_g, scenario=case.name
            )
            comparison, flat = c.as_dict(), c.flat()
        except Exception as exc:
            comparison = {"error": _error(exc)}
    status = "ok" if all(r["status"] == "ok" for r in out.values()) else "failed"
    return jsonable(
        {
            "format": RECORD_FORMAT,
            "case": case.index,
            "campaign": case.campaign,
            "status": status,
            "case_spec": case.as_dict(),
            "runs": out,
            "comparison": comparison,
            "comparison_flat": flat,
            "timing_wall_s": wall_s,
        }
    )


def execute_case(
    case: CaseSpec,
    cache_dir: str | None = None,
    save_dir: str | None = None,
    *,
    runner: CaseRunner | None = None,
) -> dict[str, Any]:
    """Run one case on each of its plants and return its record (never raises for the case).

    Args:
        case: the case.
        cache_dir: directory of the fault-free baseline cache (used only to make a runner
            when ``runner`` is None; None: memory only).
        save_dir: if given, each run's full result is saved in ``save_dir/<plant>/``.
        runner: the :class:`CaseRunner` whose caches to use (default: a new one).

    Returns:
        the record (:func:`build_case_record`).
    """
    runner = runner if runner is not None else make_runner(cache_dir)
    twins_before = runner.twins_run
    wall0 = time.perf_counter()
    runs: dict[str, RunResult | BaseException] = {}
    twins: dict[str, RunResult | None] = {}
    for plant in case.plants:
        try:
            r = runner.run(case, plant)
            if case.fault_kind == "none":
                runner.remember(case.baseline_key(plant), r)
                twins[plant] = None
            else:
                twins[plant] = runner.fault_free(case, plant)
            runs[plant] = r
            if save_dir:
                r.save(Path(save_dir) / plant)
        except Exception as exc:  # a failing case is data, not the end of the campaign
            runs[plant] = exc
    rec = build_case_record(case, runs, twins, time.perf_counter() - wall0)
    rec["twins_run"] = runner.twins_run - twins_before  # how the twins were got, not a result
    return rec


def run_single_case(spec: CampaignSpec, index: int, out_dir: str | Path) -> dict[str, Any]:
    """Rerun case ``index`` alone (same seeds as in the campaign) and keep everything.

    Writes ``out_dir/record.json`` and each plant's full time series into
    ``out_dir/<plant>/`` (:meth:`ftmpc.results.RunResult.save`).

    Raises:
        ConfigError: ``out_dir`` is a campaign directory or not a directory (before compute).
    """
    case = case_at(spec, index)
    d = Path(out_dir)
    check_output_dir(d)
    if CampaignStore(d).manifest_path.exists() or (d / "cases").is_dir():
        raise ConfigError(
            f"--out {d} is a campaign directory; --case writes one case's full series: choose another --out"
        )
    d.mkdir(parents=True, exist_ok=True)
    rec = execute_case(case, None, str(d))
    atomic_write_text(d / "record.json", json.dumps(rec, indent=1, allow_nan=False) + "\n")
    return rec


# --- worker processes --------------------------------------------------------------------
_PROCESS_RUNNER: CaseRunner | None = None
"""This process's runner when it is a campaign worker (set by :func:`_init_worker`)."""


def _die_with_parent(parent_pid: int) -> None:
    """Make this worker end when the campaign process ``parent_pid`` does, whatever kills it.

    On Linux the kernel sends SIGKILL when the worker's parent process dies
    (``prctl(PR_SET_PDEATHSIG)``, through ctypes): that is the campaign process for a
    spawned worker, the forkserver for a forked one (which exits when the campaign
    process is gone: its pipe closes). Everywhere a daemon thread checks once a second
    that both the parent process and the campaign process are still there and ends the
    process otherwise. With the workers gone, the multiprocessing resource tracker sees
    its last pipe close and exits too.
    """
    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watchdog below still applies
    if not process_alive(parent_pid):  # the campaign died before the prctl
        os._exit(1)

    def watchdog() -> None:
        while os.getppid() == ppid and process_alive(parent_pid):
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watchdog, name="ftmpc-parent-watchdog", daemon=True).start()


def _package_dir() -> str:
    """Where this process imported ``ftmpc`` from (resolved)."""
    import ftmpc

    return str(Path(ftmpc.__file__).resolve().parent)


def _init_worker(
    cache_dir: str | None,
    flight_points: Sequence[Any] = (),
    parent_pid: int | None = None,
    parent_package: str | None = None,
) -> None:
    """Pool initializer: check that the worker runs its parent's code (``parent_package``:
    the parent's ``ftmpc`` directory; :data:`ftmpc.campaign.pool.SAFE_PATH_VARIABLE`), tie
    the worker to its parent, then import and build once.

    With ``parent_pid`` (our own pool), the worker dies with its parent
    (:func:`_die_with_parent`), leaves the terminal's process group and ignores SIGINT: a
    Ctrl-C reaches only the parent, which discards the in-flight cases by killing the
    workers, so that no solve in a worker ever sees the interrupt (OSQP would report it as
    a solver status and the case would finish with changed results). Then it imports the
    closed loop (JSBSim, the controller, the QP solver) and makes the process's runner,
    with the linearized models of the campaign's flight points.
    """
    global _PROCESS_RUNNER
    if parent_package is not None and _package_dir() != parent_package:
        raise ImportError(
            f"this campaign worker imported ftmpc from {_package_dir()}, its parent from "
            f"{parent_package}: the workers would run other code than the manifest records "
            "(run the campaign from outside the other checkout)"
        )
    if parent_pid is not None:
        _die_with_parent(parent_pid)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)
    import ftmpc.closed_loop  # noqa: F401  (the imports, once, before the first case)

    runner = make_runner(cache_dir)
    from trim import linearize

    for fp in flight_points:
        try:
            runner.models[(fp.altitude_ft, fp.cas_kt)] = linearize(fp)
        except Exception:  # its cases raise it again, and record it as their error
            continue
    _PROCESS_RUNNER = runner


def _execute_in_worker(case: CaseSpec, cache_dir: str | None) -> dict[str, Any]:
    """What a worker runs per case: :func:`execute_case` with the process's runner.

    An executor without our initializer (Dask) gets its runner on the first case.
    """
    if _PROCESS_RUNNER is None:
        _init_worker(cache_dir)
    return execute_case(case, runner=_PROCESS_RUNNER)


def _twin_in_worker(case: CaseSpec, plant: str, cache_dir: str | None) -> int:
    """What a worker runs per fault-free twin: compute it into the disk cache; twins run."""
    if _PROCESS_RUNNER is None:
        _init_worker(cache_dir)
    assert _PROCESS_RUNNER is not None
    before = _PROCESS_RUNNER.twins_run
    _PROCESS_RUNNER.fault_free(case, plant)
    return _PROCESS_RUNNER.twins_run - before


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
        twin_runs: fault-free twins run by this call (each at most once whatever the
            worker count, unless a worker cannot see the twin cache on disk).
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
    twin_runs: int = 0

    @property
    def throughput_cases_per_min(self) -> float | None:
        """Cases run by this call per minute of wall time."""
        return 60.0 * self.ran / self.wall_time_s if self.ran and self.wall_time_s > 0 else None


Outcome = tuple[CaseSpec, "dict[str, Any] | None", "BaseException | None"]


def _iterate_here(todo: Sequence[CaseSpec], runner: CaseRunner) -> Iterator[Outcome]:
    """In this process, one case after the other (each twin computed once by ``runner``)."""
    for c in todo:
        yield c, execute_case(c, runner=runner), None


def _iterate_executor(
    todo: Sequence[CaseSpec],
    executor: cf.Executor,
    cache_dir: str,
    max_in_flight: int | None,
    twin_runs: list[int],
) -> Iterator[Outcome]:
    """On an executor, with every fault-free twin computed once whatever the worker count.
    ``todo`` comes sorted (:func:`run_campaign` sorts it): the free cases go first in its
    order.

    A faulted case is submitted only once each of its twins is on disk: computed by a
    fault-free case of the campaign (same seeds) or by a separate twin task, run once per
    twin. Dependencies go first: fault-free cases, then the twin tasks, then the faulted
    cases (session 9 sent ready faulted cases before new twin tasks, so the last twin
    could be submitted near the end and its cases had to wait for it, one after the other,
    while the other workers idled: a tail of a twin plus a case). At most
    ``max_in_flight`` tasks are out at a time (None: no limit), so a pool's queue stays
    short. A twin task that fails is not fatal: its case then runs the twin itself (and
    records its error if it fails). ``twin_runs[0]`` counts the twins the twin tasks ran.
    The order changes when a case runs, never what it computes (each record depends only
    on its case and the twins, which are the same runs whoever computes them).
    """
    cache = Path(cache_dir)
    have = {p.stem for p in cache.glob("*.parquet")} if cache.is_dir() else set()
    provided = {c.baseline_key(p) for c in todo if c.fault_kind == "none" for p in c.plants}
    needs: dict[int, set[str]] = {}
    twins: OrderedDict[str, tuple[CaseSpec, str]] = OrderedDict()
    for c in todo:
        if c.fault_kind == "none":
            continue
        keys = {c.baseline_key(p): p for p in c.plants}
        needs[c.index] = set(keys) - have
        for k, p in keys.items():
            if k not in have and k not in provided and k not in twins:
                twins[k] = (c, p)
    ready = deque(c for c in todo if not needs.get(c.index))
    waiting = [c for c in todo if needs.get(c.index)]
    out: dict[cf.Future[Any], tuple[str, Any]] = {}

    def key_ready(key: str) -> None:
        nonlocal waiting
        still: list[CaseSpec] = []
        for c in waiting:
            needs[c.index].discard(key)
            (still if needs[c.index] else ready).append(c)
        waiting = still

    try:
        while ready or twins or waiting or out:
            try:
                while (ready or twins) and (max_in_flight is None or len(out) < max_in_flight):
                    with worker_environment():  # a pool spawns its processes on submit
                        if ready and (ready[0].fault_kind == "none" or not twins):
                            c = ready[0]
                            out[executor.submit(_execute_in_worker, c, cache_dir)] = ("case", c)
                            ready.popleft()
                        else:
                            key, (c, plant) = next(iter(twins.items()))
                            out[executor.submit(_twin_in_worker, c, plant, cache_dir)] = ("twin", key)
                            twins.pop(key)
            except cf.BrokenExecutor as broken:  # e.g. a worker killed: the rest is lost
                for c in [*ready, *waiting]:
                    yield c, None, broken
                ready.clear()
                waiting = []
                twins.clear()
            if not out and not waiting:
                break
            if not out:  # only waiting cases whose twins will never come: run them anyway
                ready.extend(waiting)
                waiting = []
                continue
            done, _ = cf.wait(out, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                kind, obj = out.pop(fut)
                exc = fut.exception()
                if kind == "twin":
                    key_ready(obj)
                    twin_runs[0] += fut.result() if exc is None else 0
                    continue
                if obj.fault_kind == "none":
                    for p in obj.plants:
                        key_ready(obj.baseline_key(p))
                yield obj, (None if exc is not None else fut.result()), exc
    finally:
        for fut in out:
            fut.cancel()


def _kill_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a process pool now: its in-flight cases are discarded, not waited for."""
    procs = list(getattr(pool, "_processes", {}).values())  # stdlib internals, stable since 3.8
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.kill()
    for proc in procs:
        proc.join(timeout=5)


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    workers: int = 1,
    resume: bool = False,
    retry_failed: bool = False,
    limit: int | None = None,
    indices: Sequence[int] | None = None,
    executor: cf.Executor | None = None,
    progress: bool = True,
) -> CampaignRun:
    """Run (or resume) a campaign into ``out_dir`` (:mod:`ftmpc.campaign`).

    The directory is locked while this runs (:meth:`CampaignStore.lock`). On
    ``KeyboardInterrupt`` (Ctrl-C) the finished cases are kept (their records and the
    tables written), the in-flight ones are discarded (their worker processes killed), and
    the interrupt propagates; a resume continues from there.

    Args:
        spec: the campaign.
        out_dir: campaign directory (created; must be empty or, with ``resume``, hold
            this same campaign).
        workers: worker processes; 0 runs the cases in this process, one by one.
        resume: continue a campaign in ``out_dir``, skipping its finished cases (a
            corrupt record is set aside and its case rerun).
        retry_failed: with ``resume``, rerun the cases of the scope recorded as failed
            (their record is replaced when the rerun finishes).
        limit: run only the first ``limit`` cases (with their full-campaign seeds).
        indices: run only these cases (instead of ``limit``).
        executor: a ``concurrent.futures.Executor`` to use instead of ``workers``
            (e.g. Dask's ``Client.get_executor()``); not shut down here.
        progress: tqdm progress bar with an ETA on stderr.

    Raises:
        ConfigError: bad spec/arguments, a directory holding another campaign or locked
            by another run, before anything runs.
        FtmpcError: after recording what finished, if the executor lost cases.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"--workers must be an integer >= 0, got {workers!r}")
    if retry_failed and not resume:
        raise ConfigError("--retry-failed needs --resume (it reruns failed cases of a campaign)")
    # Thresholds read once: a shipped file changing mid-campaign cannot mix two settings.
    spec = dataclasses.replace(spec, controller=spec.controller.resolved())
    spec_hash = campaign_identity(spec)["spec_hash"]
    cases = generate_cases(spec, limit=limit, indices=indices)
    store = CampaignStore(out_dir)
    store.open(spec, resume=resume)
    try:
        return _run_locked(
            spec,
            spec_hash,
            cases,
            store,
            workers=workers,
            retry_failed=retry_failed,
            executor=executor,
            progress=progress,
        )
    finally:
        store.close()


def _run_locked(
    spec: CampaignSpec,
    spec_hash: str,
    cases: list[CaseSpec],
    store: CampaignStore,
    *,
    workers: int,
    retry_failed: bool,
    executor: cf.Executor | None,
    progress: bool,
) -> CampaignRun:
    records = store.records(set_aside=True)
    scope = {c.index for c in cases}
    retry = {i for i in scope & set(records) if records[i]["status"] != "ok"} if retry_failed else set()
    done_before = (scope & set(records)) - retry
    # Fault-free cases first: they are the baselines of the faulted ones (cache hits).
    todo = sorted(
        (c for c in cases if c.index not in records or c.index in retry),
        key=lambda c: (c.fault_kind != "none", c.index),
    )
    store.write_tables(records)
    wall0 = time.perf_counter()
    lost: list[int] = []
    ran = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(cases),
            initial=len(done_before),
            desc=spec.name,
            unit="case",
            file=sys.stderr,
            smoothing=0.05,
            dynamic_ncols=True,
            mininterval=0.5,
        )
    own_pool: cf.ProcessPoolExecutor | None = None
    cache_dir = str(store.baselines_dir)
    if executor is None and workers > 0 and todo:
        points = sorted({c.flight_point for c in todo}, key=lambda f: (f.altitude_ft, f.cas_kt))
        own_pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=worker_context(),
            initializer=_init_worker,
            initargs=(cache_dir, points, os.getpid(), _package_dir()),
        )
    failed_now = sum(1 for i in done_before if records[i]["status"] != "ok")
    pool = executor or own_pool
    twin_runs = [0]
    outcomes = (
        _iterate_here(todo, make_runner(cache_dir))
        if pool is None
        else _iterate_executor(
            todo, pool, cache_dir, 2 * workers if own_pool is not None else None, twin_runs
        )
    )
    last_tables = time.monotonic()
    interrupted = True
    try:
        for case, rec, exc in outcomes:
            if rec is None:
                lost.append(case.index)
                if len(lost) <= 3:  # the first few; the count comes at the end
                    print(
                        f"ftmpc: case {case.index} lost by the executor: {type(exc).__name__}: {exc}",
                        file=sys.stderr,
                    )
                continue
            rec["spec_hash"] = spec_hash
            twin_runs[0] += int(rec.pop("twins_run", 0))
            store.write_record(rec)
            records[case.index] = rec
            if time.monotonic() - last_tables >= TABLE_INTERVAL_S:
                store.write_tables(records)
                last_tables = time.monotonic()
            ran += 1
            failed_now += rec["status"] != "ok"
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed_now, refresh=False)
        interrupted = False
    finally:
        if bar is not None:
            bar.close()
        if own_pool is not None:
            if interrupted:  # Ctrl-C or an error here: in-flight cases are discarded
                _kill_pool(own_pool)
            else:
                own_pool.shutdown(wait=True, cancel_futures=True)
        if hasattr(outcomes, "close"):
            outcomes.close()
        table = store.write_tables(records)  # what finished is kept, whatever stopped the run
        store.remove_temp_files()  # every writer is gone now
    wall = time.perf_counter() - wall0
    in_scope = [records[i] for i in sorted(scope) if i in records]
    run = CampaignRun(
        out_dir=store.root,
        cases=len(cases),
        already_done=len(done_before),
        ran=ran,
        completed=sum(1 for r in in_scope if r["status"] == "ok"),
        failed=sum(1 for r in in_scope if r["status"] != "ok"),
        lost=tuple(sorted(lost)),
        wall_time_s=wall,
        workers=None if executor is not None else workers,
        twin_runs=twin_runs[0],
    )
    summary = summarize(store, run, records=records, table=table)
    atomic_write_text(store.summary_path, json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if lost:
        raise FtmpcError(
            f"{len(lost)} case(s) lost by the executor ({lost[:10]}...); the others "
            f"are recorded: rerun with --resume"
        )
    return run
