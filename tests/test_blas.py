"""``ftmpc._blas.one_blas_thread``: every BLAS pool at one thread inside, the caller's limits
after."""

from __future__ import annotations

from threadpoolctl import threadpool_info

from ftmpc import _blas


def _threads() -> list[int]:
    return [d["num_threads"] for d in threadpool_info()]


def test_one_thread_inside_restored_after() -> None:
    before = _threads()
    inside = _blas.one_blas_thread(_threads)()
    assert inside and all(n == 1 for n in inside)
    assert _threads() == before
