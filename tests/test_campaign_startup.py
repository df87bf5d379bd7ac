"""Campaign start-up and tail (issue 10 item 4, session 10): the order tasks go to the
workers in, what a forked worker imports after its forkserver's preload, and the exit
without the interpreter's final collection.

The first two checks fail on session 9's main: it sent ready faulted cases before new
twin tasks (a twin could go out last, its cases queued behind it), and its workers imported
the record's comparison, the QP backend, the gust filter and the Parquet engine on their
first task, each worker for itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import subprocess
import sys
import tomllib
from collections.abc import Callable
from typing import Any

import pytest

from ftmpc.campaign import generate_cases, parse_campaign

SPEC = """
[campaign]
name = "order"
cases = 12
seed = 11
duration_s = 3.0
plant = "linear"
realizations = 3

[reference]
doublets = [{ start_s = 0.04, half_s = 1.0, amplitude_g = 0.3 }]

[fault]
kind = { choice = ["none", "stuck", "stall_load"] }
surfaces = { choice = ["inner", "outer", "li", "ro"] }
time_s = { uniform = [1.0, 2.0] }
stall_duration_s = { uniform = [0.5, 1.0] }

[sensors]
noise_std = { nz = 0.002 }
noise_scale = { choice = [0.0, 1.0] }
"""


class _Recorder(cf.Executor):
    """Runs nothing: records what was submitted and completes it at once (a twin task
    "ran" one twin, a case gives an empty record)."""

    def __init__(self) -> None:
        self.submitted: list[tuple[str, int]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        case = args[0]
        kind = "twin" if fn.__name__ == "_twin_in_worker" else "case"
        self.submitted.append((kind if kind == "twin" or case.fault_kind != "none" else "free", case.index))
        fut: cf.Future[Any] = cf.Future()
        fut.set_result(1 if kind == "twin" else {})
        return fut


@pytest.mark.parametrize("in_flight", [1, 2, 4])
def test_dependencies_go_to_the_workers_first(in_flight: int, tmp_path: Any) -> None:
    """Fault-free cases, then every twin task, then the faulted cases: no faulted case is
    submitted while a twin task is still to be sent (the tail of session 9: a twin sent
    last, its cases after it, the other workers idle). Every case is submitted once, and
    a faulted case only after its twins are on their way or done."""
    from ftmpc.campaign.run import _iterate_executor

    cases = generate_cases(parse_campaign(tomllib.loads(SPEC)))
    ex = _Recorder()
    twin_runs = [0]
    yielded = [c.index for c, _, _ in _iterate_executor(cases, ex, str(tmp_path), in_flight, twin_runs)]
    kinds = [k for k, _ in ex.submitted]
    assert "twin" in kinds and "free" in kinds and "case" in kinds  # the check needs all three
    last_free = max(i for i, k in enumerate(kinds) if k == "free")
    last_twin = max(i for i, k in enumerate(kinds) if k == "twin")
    first_faulted = kinds.index("case")
    assert last_free < kinds.index("twin") and last_twin < first_faulted, kinds
    assert sorted(yielded) == sorted(c.index for c in cases)
    assert sorted(i for k, i in ex.submitted if k != "twin") == sorted(c.index for c in cases)
    assert twin_runs[0] == kinds.count("twin")


WORKER_PROBE = """
import importlib, sys, tempfile, tomllib
from ftmpc.campaign.pool import WORKER_PRELOAD
for m in WORKER_PRELOAD:
    importlib.import_module(m)
from ftmpc.campaign import generate_cases, parse_campaign
import ftmpc.campaign.run as R
spec = parse_campaign(tomllib.loads('''
[campaign]
name = "probe"
cases = 1
seed = 3
duration_s = 2.0
plant = "jsbsim"
realizations = 1
[reference]
doublets = [{ start_s = 0.04, half_s = 0.5, amplitude_g = 0.3 }]
[fault]
kind = "stuck"
surfaces = "li"
time_s = 1.0
[environment]
turbulence = "light"
[sensors]
noise_std = { nz = 0.002 }
'''))
case = generate_cases(spec)[0]
before = set(sys.modules)
d = tempfile.mkdtemp()
R._init_worker(d, [case.flight_point])
assert R._twin_in_worker(case, "jsbsim", d) == 1
rec = R._execute_in_worker(case, d)
assert rec["status"] == "ok", rec
print(sorted(set(sys.modules) - before))
"""


@pytest.mark.jsbsim
def test_a_forked_worker_imports_nothing_after_the_preload() -> None:
    """What the forkserver preloads is everything a worker's tasks import on the default
    path (a twin task and a case of a JSBSim campaign with the default solver): each
    import left to the worker is paid by every worker before its first case. A fresh
    process (this session's modules are not a worker's)."""
    out = subprocess.run(
        [sys.executable, "-c", WORKER_PROBE], capture_output=True, text=True, timeout=300, check=False
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_campaign_process_skips_the_final_collection_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """``ftmpc campaign`` registers ``gc.freeze`` at exit (the interpreter's final
    collection cost 0.2-0.5 s after a campaign), once however often it is called, and
    nothing else changes the collector before exit."""
    import atexit
    import gc

    from ftmpc import cli_campaign

    registered: list[Callable[..., Any]] = []
    monkeypatch.setattr(atexit, "register", registered.append)
    fresh = cli_campaign.skip_final_collection.__wrapped__
    monkeypatch.setattr(cli_campaign, "skip_final_collection", __import__("functools").cache(fresh))
    frozen = gc.get_freeze_count()
    cli_campaign.skip_final_collection()
    cli_campaign.skip_final_collection()
    assert registered == [gc.freeze]
    assert gc.get_freeze_count() == frozen and gc.isenabled()


def test_the_summary_from_the_records_in_memory_equals_the_one_read_back(tmp_path: Any) -> None:
    """``run_campaign`` summarizes the records and table it has just written instead of
    reading them back; the summary is the one :func:`summarize` computes from the
    directory (counts, rates, per-plant statistics, failures in case order), with a
    resume in the middle so that records read at the start and new ones are mixed."""
    import json

    from ftmpc.campaign import CampaignStore, run_campaign, summarize

    spec = parse_campaign(tomllib.loads(SPEC.replace("cases = 12", "cases = 6")))
    out = tmp_path / "c"
    run_campaign(spec, out, workers=0, limit=3, progress=False)
    run = run_campaign(spec, out, workers=2, resume=True, progress=False)
    written = json.loads((out / "summary.json").read_text())
    again = json.loads(json.dumps(summarize(CampaignStore(out), run), allow_nan=False))
    assert written == again
    assert written["finished"] == 6 and written["by_plant"]["linear"]["completed"] == 6
