"""The compiled fault detector (``ftmpc/_kernels/fd.pyx``, issue 10, session 9) against the
Python reference path of the same module, bit for bit.

Two detectors get the same inputs step after step, one through the kernel and one with
``ftmpc.fault_detection._K`` set to None (the path ``FTMPC_KERNELS=python`` runs); after
every step every output field and every state field (window, ready counts, both
sequential tests' statistics and filters, the attribution sums, the command ring and
regressors, the identifiers' θ and P) must have the same bytes (signed zeros and NaN
payloads included). Inputs: the plant-actuator harness of tests/test_mismatch_id.py with
jams of one surface and of a symmetric pair, supervision, saturation holds, window clears
and a reset, with the default controller's settings; and random inputs (heavy tails,
exact and signed zeros, NaN positions, random masks) over the configuration's switches.
Copies and pickles mid-run continue bit for bit. Skipped when the kernel is not built
or ``FTMPC_KERNELS=python``."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from ftmpc import _kernels
from ftmpc import fault_detection as fdm
from ftmpc.fault_detection import FaultDetectionConfig, FaultDetector, FDInputError, FDOutput
from ftmpc.mismatch_id import MismatchIdConfig
from tests.test_mismatch_id import Harness, _observer_row

pytestmark = pytest.mark.skipif(
    _kernels.load("fd") is None, reason="the fd kernel is not built, or FTMPC_KERNELS=python"
)

_OBS = (_observer_row("li"), _observer_row("lo"))


@contextmanager
def _python_path() -> Iterator[None]:
    saved = fdm._K
    fdm._K = None
    try:
        yield
    finally:
        fdm._K = saved


def _f(xs: Any) -> bytes:
    return np.asarray(xs, dtype=float).tobytes()


def _signature(out: FDOutput, det: FaultDetector) -> list[tuple[str, bytes]]:
    """Every output field and (:func:`_state_signature`) every state field, as bytes."""
    return [
        ("J", out.residual_rms.tobytes()),
        ("thresholds", out.thresholds_deg.tobytes()),
        ("flagged", out.flagged.tobytes()),
        ("sign", np.asarray(out.residual_sign, dtype=np.int64).tobytes()),
        ("e", out.residual_deg.tobytes()),
        ("reasons", repr([None if r is None else str(r) for r in out.reasons]).encode()),
        ("bars", _f(out.redundancy_bar_deg)),
        ("partner", _f(out.partner_statistic_deg)),
        ("cusum_stat", _f(out.cusum_statistic)),
        ("types", _types(out)),
        ("flags", _flags(out)),
        *_state_signature(det),
    ]


def _types(out: FDOutput) -> bytes:
    fields = [getattr(out, f.name) for f in dataclasses.fields(out)]
    return repr([(type(x), getattr(x, "dtype", None)) for x in fields]).encode()


def _flags(out: FDOutput) -> bytes:
    arrays = (out.residual_rms, out.flagged, out.residual_sign)
    return repr([(a.flags.writeable, a.flags.c_contiguous, a.flags.owndata) for a in arrays]).encode()


def _state_signature(det: FaultDetector) -> list[tuple[str, bytes]]:
    st = det.state
    sig = [
        ("window", st.window.tobytes()),
        ("filled", st.filled.astype(np.int64).tobytes()),
        ("ints", repr((st.next_row, st.n_updates, st.cusum_quiet, st.mean_hold, st._mean_next)).encode()),
        ("cusum", _f(st.cusum)),
        ("cusum_filter", _f(st.cusum_filter)),
        ("cusum_sum_filter", _f(st.cusum_sum_filter)),
        ("cusum_prev", _f(st.cusum_prev)),
        ("cusum_corr", _f(st.cusum_corr)),
        ("mean", _f(st.mean)),
        ("mean_acc", _f(st.mean_acc)),
        ("mean_z", _f(st.mean_z)),
        ("mean_filter", st.mean_filter.tobytes()),
        ("mean_u", b"" if st.mean_u is None else st.mean_u.tobytes()),
        ("phi", b"" if st._mean_phi is None else _f(st._mean_phi)),
        ("diff", b"" if st._mean_diff is None else _f(st._mean_diff)),
    ]
    for q, ident in enumerate(st.mean_id or []):
        sig += [
            (f"theta{q}", ident.theta.tobytes()),
            (f"P{q}", ident.P.tobytes()),
            (f"n_learned{q}", repr(ident.n_learned).encode()),
        ]
    return sig


def _assert_same(a: list[tuple[str, bytes]], b: list[tuple[str, bytes]], where: str) -> None:
    assert [k for k, _ in a] == [k for k, _ in b], where
    bad = [k for (k, x), (_, y) in zip(a, b, strict=True) if x != y]
    assert not bad, f"{where}: differing fields {bad}"


class _Pair:
    """A compiled detector and a Python-path one on the same config and inputs."""

    def __init__(self, cfg: FaultDetectionConfig) -> None:
        self.c = FaultDetector(cfg)
        self.p = FaultDetector(cfg)

    def update(self, where: str, *args: Any, **kw: Any) -> FDOutput:
        oc = self.c.update(*args, **kw)
        with _python_path():
            op = self.p.update(*args, **kw)
        _assert_same(_signature(oc, self.c), _signature(op, self.p), where)
        return oc

    def clear(self, i: int) -> None:
        self.c.clear(i)
        self.p.clear(i)


def _default_config(**changes: Any) -> FaultDetectionConfig:
    from ftmpc.scoring import _default_fd_config

    return dataclasses.replace(_default_fd_config(), **changes)


def _harness_run(pair: _Pair, seed: int, n: int = 1125) -> set[str]:
    """The scripted run of test_fd_fast_path on the harness, every test on; returns the
    reasons seen."""
    h = Harness(seed=seed)
    rng = np.random.default_rng(seed)
    u = np.zeros(4)
    reasons: set[str] = set()
    for k in range(n):
        if k == 500:
            h.jam[1] = float(h.xp[1][0])  # ri alone (pair difference, partner check)
        if k == 560:
            h.jam[1] = None
        if k == 900:
            h.jam[2] = h.jam[3] = float(h.xp[2][0])  # the outer pair together (pair mean)
        if k == 1020:
            h.jam[3] = None
        un = h.command()
        r, y = h.step(un)
        sup = np.array([400 <= k < 460] * 2 + [False, 700 <= k < 720])
        sat = np.array([False, False, bool(300 <= k < 303), False])
        if 200 <= k < 230 and rng.random() < 0.2:
            sat[3] = True
        out = pair.update(f"step {k}", r, supervised=sup, measured_deg=y, command_deg=u, saturated=sat)
        reasons.update(str(x) for x in out.reasons if x is not None)
        for i in np.flatnonzero(out.flagged).tolist() + ([1] if k == 600 else []):
            pair.clear(int(i))
        if k == 800:  # a reset: the kernel re-acquires the new window
            pair.c.reset()
            pair.p.reset()
        u = un
    return reasons


@pytest.mark.parametrize("seed", [31, 32])
def test_kernel_is_the_python_path_on_the_harness(seed: int) -> None:
    """The default controller's settings (partner, sequential and pair-mean tests, signs from
    the window mean), thresholds lowered so that test (5) fires too, and the redundancy
    check on: a single jam, a symmetric pair jam, supervision, saturation holds, clears
    and a reset, 45 s; every output and state field equal after every step."""
    cfg = _default_config(thresholds_deg=(0.08, 0.08, 0.08, 0.08), redundancy_check=True)
    pair = _Pair(cfg)
    reasons = _harness_run(pair, seed)
    assert {"threshold", "mean"} <= reasons  # the alarms' branches ran
    st = pair.c.state
    assert st.mean_id is not None and min(x.n_learned for x in st.mean_id) > 50  # (since the reset)


def test_kernel_is_the_python_path_with_the_shipped_settings() -> None:
    """The default controller's settings as shipped (redundancy check off with noise)."""
    pair = _Pair(_default_config())
    reasons = _harness_run(pair, 33)
    assert reasons  # at least one alarm


_VARIANTS: dict[str, tuple[dict[str, Any], set[str]]] = {
    # name: (config changes, the reasons its run must raise: every branch of the kernel)
    "all": (
        dict(redundancy_check=True, partner_check=True, sign_from_window_mean=True),
        {"mean", "partner", "redundancy", "threshold"},
    ),
    "own-sign": (
        dict(redundancy_check=True, partner_check=False, sign_from_window_mean=False),
        {"mean", "redundancy", "threshold"},
    ),
    "one-comparator": (
        dict(redundancy_min_comparators=1, redundancy_check=True),
        {"mean", "partner", "redundancy", "threshold"},
    ),
    "raw-difference": (dict(cusum_observer=None, mean_check=False), {"cusum", "partner", "threshold"}),
    "taps7-eval5": (
        dict(mismatch_id=MismatchIdConfig(n_taps=7), n_eval=5),
        {"mean", "partner", "threshold"},
    ),
    "no-sequential": (dict(cusum_check=False, mean_check=False), {"partner", "threshold"}),
    "sequential-alone": (
        dict(partner_check=False, mean_check=False, cusum_gate_deg=1e6),
        {"cusum", "threshold"},
    ),
}


@pytest.mark.parametrize("variant", sorted(_VARIANTS))
def test_kernel_is_the_python_path_on_random_inputs(variant: str) -> None:
    """Random inputs over the configuration's switches: heavy-tailed residuals with bursts
    (alarms of every test), exact and signed zeros (the sign fallback), NaN positions
    (propagated by the sequential test, not rejected), random supervision and saturation
    masks, commands with steps, exact repeats and held phases (the identifier's trace cap),
    clears at random; every 7th step the inputs are lists (update's conversions, not the
    kernel's fast path for arrays)."""
    changes: dict[str, Any] = dict(cusum_observer=_OBS, thresholds_deg=(0.3, 0.3, 0.25, 0.25))
    changes.update(_VARIANTS[variant][0])
    pair = _Pair(_default_config(**changes))
    rng = np.random.default_rng(sorted(_VARIANTS).index(variant))
    u = np.zeros(4)
    flagged = 0
    reasons: set[str] = set()
    for k in range(1500):
        burst = 0.4 * rng.standard_t(2, 4) if (k // 50) % 4 == 3 else 0.0
        r = rng.normal(0.0, 0.02, 4) + burst * (rng.random(4) < 0.5)
        r[rng.random(4) < 0.05] = 0.0
        r[rng.random(4) < 0.05] = -0.0
        y = rng.normal(0.0, 2.0, 4)
        if rng.random() < 0.01:
            y[int(rng.integers(4))] = math.nan
        if k >= 150 and (k // 100) % 5 != 4 and rng.random() < 0.3:  # (held: the trace cap)
            u = u + rng.normal(0.0, 0.5, 4) * (rng.random(4) < 0.7)
        sup = rng.random(4) < (0.3 if (k // 200) % 3 == 1 else 0.0)
        sat = rng.random(4) < 0.01
        if k % 7 == 3:  # lists (not the kernel's array fast path: update's own conversions)
            args: tuple[Any, ...] = (r.tolist(), sup.tolist(), y.tolist(), u.tolist(), sat.tolist())
        else:
            args = (r, sup, y, u, sat)
        out = pair.update(
            f"{variant} step {k}", args[0], supervised=args[1], measured_deg=args[2], command_deg=args[3],
            saturated=args[4],
        )  # fmt: skip
        flagged += bool(out.flagged.any())
        reasons.update(str(x) for x in out.reasons if x is not None)
        for i in np.flatnonzero(out.flagged):
            if rng.random() < 0.5:
                pair.clear(int(i))
    assert flagged > 10
    assert reasons >= _VARIANTS[variant][1]


def _warm(pair: _Pair, h: Harness, n: int, u: np.ndarray) -> np.ndarray:
    for k in range(n):
        un = h.command()
        r, y = h.step(un)
        pair.update(f"warm {k}", r, measured_deg=y, command_deg=u)
        u = un
    return u


@pytest.mark.parametrize("how", ["deepcopy", "pickle", "state-copy"])
def test_copies_mid_run_continue_bit_for_bit(how: str) -> None:
    """A compiled detector copied mid-run (deepcopy, pickle, or its ``state.copy()`` given to
    a new detector) continues bit for bit like the Python path from the same point, and
    running the copy leaves the original's state alone (the kernel's cached buffers are
    per detector and follow the state's arrays)."""
    pair = _Pair(_default_config())
    h = Harness(seed=41)
    u = _warm(pair, h, 300, np.zeros(4))
    if how == "deepcopy":
        twin = copy.deepcopy(pair.c)
    elif how == "pickle":
        twin = pickle.loads(pickle.dumps(pair.c))
    else:
        twin = FaultDetector(pair.c.config)
        twin.state = pair.c.state.copy()
    ref = pair.p  # the Python path at the same point (equal to pair.c: checked by _warm)
    snap = _state_signature(pair.c)
    for k in range(200):
        un = h.command()
        r, y = h.step(un)
        a = twin.update(r, measured_deg=y, command_deg=u)
        with _python_path():
            b = ref.update(r, measured_deg=y, command_deg=u)
        _assert_same(_signature(a, twin), _signature(b, ref), f"{how} step {k}")
        u = un
    _assert_same(_state_signature(pair.c), snap, "the original after the copy ran")


def test_bad_inputs_raise_the_same_errors_and_leave_the_state() -> None:
    """Both paths raise the same errors (non-finite residual or command, missing positions
    or commands, masks of the wrong dtype) before touching the state, so a caught error
    leaves the same state on both (review A2: the Python path used to push the window
    first)."""
    pair = _Pair(_default_config())
    h = Harness(seed=43)
    u = _warm(pair, h, 30, np.zeros(4))
    good = _state_signature(pair.c)
    good_python = _state_signature(pair.p)
    r, y = h.step(h.command())
    cases: list[tuple[dict[str, Any], str]] = [
        (dict(residual_deg=np.array([0.0, math.nan, 0.0, 0.0]), measured_deg=y, command_deg=u), "finite"),
        (dict(residual_deg=r, measured_deg=y, command_deg=np.array([0.0, math.inf, 0.0, 0.0])), "finite"),
        (dict(residual_deg=r, command_deg=u), "measured_deg"),
        (dict(residual_deg=r, measured_deg=y), "command_deg"),
        (dict(residual_deg=r, measured_deg=y, command_deg=u, saturated=np.zeros(4)), "bool mask"),
        (dict(residual_deg=r, measured_deg=y, command_deg=u, supervised=np.zeros(4)), "bool mask"),
        (dict(residual_deg=r, measured_deg=y[:3], command_deg=u), "shape"),
    ]
    for kw, msg in cases:
        with pytest.raises(FDInputError, match=msg):
            pair.c.update(**kw)
        with _python_path(), pytest.raises(FDInputError, match=msg):
            pair.p.update(**kw)
        _assert_same(_state_signature(pair.c), good, str(kw.keys()))
        _assert_same(_state_signature(pair.p), good_python, f"Python path, {kw.keys()}")


def test_a_state_the_kernel_does_not_handle_runs_the_python_path() -> None:
    """A window replaced by a Fortran-ordered array (not the layout the kernel reads): the
    update falls back to the Python path and gives its bits."""
    pair = _Pair(_default_config())
    h = Harness(seed=44)
    u = _warm(pair, h, 50, np.zeros(4))
    for det in (pair.c, pair.p):
        det.state.window = np.asfortranarray(det.state.window)
    _warm(pair, h, 20, u)
    assert not pair.c.state.window.flags.c_contiguous  # the Python path wrote it in place


def test_a_declined_step_checks_its_inputs_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """When the kernel declines a step (here a Fortran-ordered window), the inputs are
    checked once and the Python path runs on the checked lists (review C7: they were
    checked by the compiled path and again by the Python path); the bits stay the Python
    path's."""
    pair = _Pair(_default_config())
    h = Harness(seed=45)
    u = _warm(pair, h, 30, np.zeros(4))
    for det in (pair.c, pair.p):
        det.state.window = np.asfortranarray(det.state.window)
    calls: list[int] = []
    orig = FaultDetector._checked_inputs

    def counted(self: FaultDetector, *a: Any) -> Any:
        calls.append(1)
        return orig(self, *a)

    monkeypatch.setattr(FaultDetector, "_checked_inputs", counted)
    r, y = h.step(h.command())
    a = pair.c.update(r, measured_deg=y, command_deg=u)
    assert len(calls) == 1
    with _python_path():
        b = pair.p.update(r, measured_deg=y, command_deg=u)
    _assert_same(_signature(a, pair.c), _signature(b, pair.p), "declined step")


def test_the_kernels_pow_is_pythons() -> None:
    """The partner-sign test's ``float(J) ** 2`` is libm's ``pow``, which is not ``J * J``
    in the last bit for some J; the kernel must compute the same (review A1: GCC folded
    ``pow(x, 2.0)`` into ``x * x`` until ``setup.py`` passed ``-fno-builtin-pow``)."""
    x = np.random.default_rng(5).uniform(0.0, 2.0, 200_000).tolist()
    if all(v**2 == v * v for v in x):  # (glibc's pow differs for ~0.1 % of x; others may not)
        pytest.skip("this libm's pow(x, 2) is x * x on these x: nothing to tell apart")
    assert all(fdm._K._pow2(v) == v**2 for v in x)


def test_the_compiled_output_is_the_one_from_owned_builds() -> None:
    """``_kernel_output`` builds the FDOutput inline (session 10): the same fields in the
    same order, the same objects, the same read-only arrays as ``FDOutput._from_owned``
    plus the flagged step's three tuples, with and without a flag."""
    det = FaultDetector(_default_config())
    n = 0
    for any_flag in (False, True):
        J, fl, sg, e = np.array([0.1, 0.2, 0.3, 0.4]), np.zeros(4, bool), np.zeros(4, int), np.ones(4)
        bars, stats, cus = (1.0,) * 4, (2.0,) * 4, (3.0,) * 4
        res = (J, fl, (None,) * 4, sg, any_flag, bars, stats, cus)
        out = fdm._kernel_output(det, res, e)
        ref = FDOutput._from_owned(
            J.copy(), det._shared_thresholds(), fl.copy(), (None,) * 4, sg.copy(), e.copy()
        )
        if any_flag:
            names = ("redundancy_bar_deg", "partner_statistic_deg", "cusum_statistic")
            for name, v in zip(names, res[5:], strict=True):
                object.__setattr__(ref, name, v)
        assert list(out.__dict__) == list(ref.__dict__)
        for name, v in out.__dict__.items():
            w = ref.__dict__[name]
            if isinstance(v, np.ndarray):
                assert v.dtype == w.dtype and v.tobytes() == w.tobytes() and not v.flags.writeable, name
                n += 1
            else:
                assert v == w or (v is w), name
        assert out.residual_rms is J and out.residual_deg is e
        assert out.thresholds_deg is det._shared_thresholds()
    assert n == 10
