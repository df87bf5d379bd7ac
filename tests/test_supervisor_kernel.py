"""The compiled quiet supervisor step (``ftmpc/_kernels/supervisor.pyx``) against Python.

Issue 10: :class:`ftmpc._kernels.supervisor.QuietStep` must return the objects the quiet
branch of :func:`ftmpc.supervisor._supervise` returns (every field, every bit, the same
read-only masks), decline (None) every step that is not quiet, and leave errors to the
Python function. Skipped when the kernel is not built or ``FTMPC_KERNELS=python``.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from ftmpc import _kernels
from ftmpc.fault_detection import FDOutput
from ftmpc.supervisor import (
    Mode,
    SupervisionMode,
    Supervisor,
    SupervisorConfig,
    SupervisorInputError,
    _quiet_kernel,
    initial_state,
)
from tests.test_supervisor import fd

pytestmark = pytest.mark.skipif(_kernels.load("supervisor") is None, reason="supervisor kernel not built")

TS = 0.04


def _same(a: object, b: object) -> bool:
    """Equal types, fields in the same order, arrays bit for bit with the same writability."""
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
            and a.flags.writeable == b.flags.writeable
        )
    if isinstance(a, tuple | list):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return type(b) is float and a.hex() == b.hex()
    if hasattr(a, "__dict__") and not isinstance(a, type):
        da, db = a.__dict__, b.__dict__
        return type(a) is type(b) and list(da) == list(db) and all(_same(da[k], db[k]) for k in da)
    return type(a) is type(b) and a == b


def _fd_out(rng: np.random.Generator, flagged: list[bool]) -> FDOutput:
    out = fd(flagged=flagged, sign=[1, -1, 1, -1])
    return FDOutput(**{**out.__dict__, "residual_deg": rng.normal(0.0, 0.2, 4)})


@pytest.mark.parametrize(
    "config",
    [
        SupervisorConfig(),
        SupervisorConfig(delta_f_from_window=True, n_position_window=6),
        SupervisorConfig(mode=SupervisionMode.NO_RECONFIGURATION),
    ],
    ids=["default", "window", "no_reconfiguration"],
)
def test_quiet_kernel_equals_python(config: SupervisorConfig) -> None:
    """A run with quiet stretches, a detection (probe, diagnosis) on one surface and a
    second later, the kernel's supervisor against one running Python only: the same
    decisions and states at every step, including a pickled and a deep-copied pair."""
    rng = np.random.default_rng(4)
    sup = Supervisor(config)
    assert sup._kquiet is not None
    ref = Supervisor(config)
    ref._kquiet = None
    pairs = [(sup, ref)]
    n_quiet = 0
    saw_supervision = False
    for k in range(160):
        flagged = [k == 30, False, False, k in (90, 91)]
        fdo = _fd_out(rng, flagged)
        measured = rng.normal(0.0, 2.0, 4)
        if k == 60:
            pairs.append((pickle.loads(pickle.dumps(sup)), pickle.loads(pickle.dumps(ref))))
            pairs.append((copy.deepcopy(sup), copy.deepcopy(ref)))
            assert pairs[1][0]._kquiet is not None and pairs[2][0]._kquiet is not None
        t = 0.5 + TS * k
        assert sup._kquiet is not None
        n_quiet += sup._kquiet.step(sup.state, t, fdo, measured, sup._last) is not None
        for a, b in pairs:
            da, db = a.step(t, fdo, measured), b.step(t, fdo, measured)
            assert _same(da, db), (k, da, db)
            assert _same(a.state, b.state), k
        saw_supervision |= any(m is not Mode.MONITORING for m in sup.modes)
    if config.mode is SupervisionMode.NO_RECONFIGURATION:
        assert n_quiet == 0  # (the kernel handles the reconfiguring modes only)
    else:
        assert 50 < n_quiet < 160 and saw_supervision  # the kernel ran, and declined


def test_quiet_kernel_declines_and_python_raises() -> None:
    """Bad inputs: the kernel returns None, the Supervisor raises the Python errors."""
    sup = Supervisor()
    k = sup._kquiet
    assert k is not None
    quiet = fd()
    m = np.zeros(4)
    sup.step(0.0, quiet, m)
    st = sup.state
    assert k.step(st, 0.04, quiet, m, sup._last) is not None
    for t, fdo, meas in (
        (0.0, quiet, m),  # t not increasing
        (float("nan"), quiet, m),
        (0.04, quiet, np.array([0.0, np.nan, 0.0, 0.0])),
        (0.04, quiet, np.zeros(3)),
    ):
        assert k.step(st, t, fdo, meas, sup._last) is None
        with pytest.raises(SupervisorInputError):
            sup.step(t, fdo, meas)
    assert k.step(st, 0.04, quiet, [0.0] * 4, sup._last) is None  # a list: Python handles it
    assert k.step(st, 0.04, fd(flagged=[False, True, False, False]), m, sup._last) is None
    # the first step of a window config builds the window in Python
    kw = _quiet_kernel(SupervisorConfig(delta_f_from_window=True))
    assert kw is not None and kw.step(initial_state(SupervisorConfig()), 0.0, quiet, m, None) is None
    # a pickled kernel rebuilds read-only masks
    k2 = pickle.loads(pickle.dumps(k))
    res = k2.step(st, 0.04, quiet, m, sup._last)
    assert res is not None and not res[1].clear_fd_window.flags.writeable


def test_a_new_config_rebuilds_the_quiet_kernel() -> None:
    """The compiled quiet step holds its configuration's mode and window settings: a
    supervisor given another configuration must rebuild it (review A4), so that both
    paths use the configuration in force."""
    sup = Supervisor(SupervisorConfig())
    assert sup._kquiet is not None and sup._kquiet.args[0] is True
    sup.config = SupervisorConfig(mode=SupervisionMode.NO_RECONFIGURATION)
    assert sup._kquiet is not None and sup._kquiet.args[0] is False
    again = pickle.loads(pickle.dumps(sup))
    assert again.config == sup.config and again._kquiet.args[0] is False
