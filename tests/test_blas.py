"""``ftmpc._blas.one_blas_thread``: every BLAS pool at one thread inside, the caller's limits
after, and the pools found again after an import (a newly loaded BLAS is not missed)."""

from __future__ import annotations

import sys
import types

import pytest
from threadpoolctl import threadpool_info

from ftmpc import _blas


def _threads() -> list[int]:
    return [d["num_threads"] for d in threadpool_info()]


def test_one_thread_inside_restored_after() -> None:
    before = _threads()
    inside = _blas.one_blas_thread(_threads)()
    assert inside and all(n == 1 for n in inside)
    assert _threads() == before


def test_the_pools_are_kept_until_a_module_is_imported(monkeypatch: pytest.MonkeyPatch) -> None:
    pools = _blas._Pools()
    first = pools.get()
    assert pools.get() is first  # nothing imported: the same controller (no rescan)
    monkeypatch.setitem(sys.modules, "ftmpc_test_new_module", types.ModuleType("ftmpc_test_new_module"))
    assert pools.get() is not first  # an import since: the libraries are scanned again
