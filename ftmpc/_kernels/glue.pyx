# cython: language_level=3
"""Compiled per-step glue of :meth:`ftmpc.controller.FaultTolerantController.step` (issue 10).

:func:`telemetry` builds the step's telemetry row (``ControllerOutput.telemetry``) from the
step's objects exactly as the Python code of ``FaultTolerantController.step`` does: the same
attribute reads in the same order, the same values (no arithmetic except ``1e3 *
solve_time_s``, done by the same Python multiplication on the same objects), written into a
copy of the presized row in column order. The sequential tests' statistics are read from the
detector's state by :func:`sequential` at the point where the Python code reads them (after
the FD update, before any clear): ``max`` of the CUSUM pair, the pair-mean test's ``S+``,
``S-`` and ``z``, or NaN when a test is off. No state is kept: a plain
function, nothing to copy or pickle. The Python code in ``controller.py`` stays the
reference and runs with ``FTMPC_KERNELS=python``; ``tests/test_glue_kernel.py`` compares the
two row by row, bit for bit.
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.dict cimport PyDict_Copy, PyDict_SetItem

cdef enum:
    N_SCALARS = 12  # the scalar columns (controller._SCALAR_KEYS)
    N_PER_SURFACE = 6  # residual, J, mode, ref_lower, ref_upper, d_delta per surface
    N_SEQUENTIAL = 8  # cusum_inner/outer, mean_up/dn/z_inner, mean_up/dn/z_outer

N_COLUMNS = N_SCALARS + 4 * N_PER_SURFACE + N_SEQUENTIAL
"""The number of columns :func:`telemetry` writes (``controller._TELEMETRY_COLUMNS``)."""

cdef object _NAN = float("nan")
cdef tuple _NAN2 = ((_NAN,), (_NAN,))


def sequential(fst, bint cusum_check, bint mean_check):
    """The sequential tests' statistics of the detector state ``fst`` right after the FD
    update, before any clear (``FaultTolerantController.step``'s ``cusum_stat`` and
    ``mean_stat`` in one 8-tuple): ``max(S+, S-)`` per pair, then the pair-mean test's
    ``S+``, ``S-``, ``z`` of the inner and the outer pair; NaN for a test that is off."""
    cs = fst.cusum if cusum_check else _NAN2
    c0 = max(cs[0])
    c1 = max(cs[1])
    if mean_check:
        mm = fst.mean
        mi = mm[0]
        mo = mm[1]
        mz = fst.mean_z
        return (c0, c1, mi[0], mi[1], mz[0], mo[0], mo[1], mz[1])
    return (c0, c1, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)


def telemetry(dict row, tuple cols, step, est, fd, modes, list bounds_l, tuple seq):
    """The telemetry dict of one controller step: ``row`` (the presized
    ``controller._TELEMETRY_ROW``) copied, ``cols`` (``_TELEMETRY_COLUMNS``) filled with
    the MPC step's scalars, per surface residual, J, mode name, the reference bounds
    ``bounds_l`` [[lo, hi]] * 4 and ``d_δ``, then ``seq`` (:func:`sequential`'s 8-tuple).
    ``ValueError`` when ``cols`` or ``seq`` has another length (the Python code's
    ``zip(strict=True)``)."""
    if len(cols) != N_COLUMNS or len(seq) != N_SEQUENTIAL:
        raise ValueError(f"telemetry: {len(cols)} columns and {len(seq)} statistics, the kernel "
                         f"writes {N_COLUMNS} with {N_SEQUENTIAL}")
    cdef dict tel = PyDict_Copy(row)
    cdef Py_ssize_t k
    cdef Py_ssize_t i
    dist = est.disturbance.tolist()
    res = est.residual_deg.tolist()
    rms = fd.residual_rms.tolist()
    m0, m1, m2, m3 = modes
    mlist = (m0, m1, m2, m3)
    b0, b1, b2, b3 = bounds_l
    blist = (b0, b1, b2, b3)
    PyDict_SetItem(tel, cols[0], step.reference.nz_s_g)
    PyDict_SetItem(tel, cols[1], est.eps_nl)
    PyDict_SetItem(tel, cols[2], est.eps_nl_g)
    PyDict_SetItem(tel, cols[3], step.status._value_)
    PyDict_SetItem(tel, cols[4], step.iterations)
    PyDict_SetItem(tel, cols[5], 1e3 * step.solve_time_s)
    PyDict_SetItem(tel, cols[6], step.slack_max_g)
    PyDict_SetItem(tel, cols[7], step.fallback_used)
    PyDict_SetItem(tel, cols[8], dist[0])
    lo, hi = step.steady_nz_bounds_g
    PyDict_SetItem(tel, cols[9], lo)
    PyDict_SetItem(tel, cols[10], hi)
    PyDict_SetItem(tel, cols[11], step.steady_nz_backoff_g)
    k = N_SCALARS
    for i in range(4):
        b = blist[i]
        PyDict_SetItem(tel, cols[k], res[i])
        PyDict_SetItem(tel, cols[k + 1], rms[i])
        PyDict_SetItem(tel, cols[k + 2], mlist[i]._name_)
        PyDict_SetItem(tel, cols[k + 3], b[0])
        PyDict_SetItem(tel, cols[k + 4], b[1])
        PyDict_SetItem(tel, cols[k + 5], dist[i + 1])
        k += N_PER_SURFACE
    for i in range(N_SEQUENTIAL):
        PyDict_SetItem(tel, cols[k + i], seq[i])
    return tel
