# cython: language_level=3
"""Compiled quiet step of :func:`ftmpc.supervisor._supervise` (issue 10).

The quiet step (paper Section 4, Fig. 3: every surface monitoring, no re-arm hold-off,
nothing flagged) is nearly every step of a run: each surface only counts the step, the
position/residual window (``delta_f_from_window``) shifts by one row, and the decision
repeats the bounds in force with no event and no mask. :class:`QuietStep` does exactly what
the Python quiet branch does, on the same objects (the surfaces' dicts copied with
``steps_in_mode + 1`` and ``flag_latched = False``, the window's rows copied), so every
value and every bit is the same. Whatever is not that plain case (a flag, a surface not
monitoring, the first step, an input of another type or shape, a non-finite value, a time
not increasing) returns ``None`` before touching anything: the Python function then runs
and raises its own errors.
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.buffer cimport PyBUF_RECORDS_RO, PyBuffer_IsContiguous, PyBuffer_Release, PyObject_GetBuffer
from cpython.dict cimport PyDict_Update
from cpython.ref cimport Py_INCREF
from cpython.tuple cimport PyTuple_New, PyTuple_SET_ITEM
from libc.math cimport isfinite
from libc.string cimport memcpy

import numpy as np

cdef object _empty = np.empty
cdef object _object_new = object.__new__


cdef inline object _new_object(object cls):
    """``object.__new__(cls)`` (the frozen dataclasses are filled through ``__dict__``, as
    in :mod:`ftmpc.supervisor`)."""
    return _object_new(cls)
cdef object _ndarray = np.ndarray


cdef void* _ptr(object a, Py_ssize_t nbytes, int ndim, Py_ssize_t last, char fmt):
    """The data of ``a`` if it is a C-contiguous native ndarray of ``nbytes`` bytes with
    ``ndim`` dimensions, the last of ``last`` elements, and item format ``fmt``, else NULL
    (the array's own buffer: valid while it lives)."""
    cdef Py_buffer b
    cdef void* p
    if type(a) is not _ndarray:
        return NULL
    PyObject_GetBuffer(a, &b, PyBUF_RECORDS_RO)
    p = NULL
    if (
        PyBuffer_IsContiguous(&b, b'C')
        and b.len == nbytes
        and b.ndim == ndim
        and b.shape[ndim - 1] == last
        and b.format != NULL
        and b.format[0] == fmt
        and b.format[1] == 0
    ):
        p = b.buf
    PyBuffer_Release(&b)
    return p


cdef class QuietStep:
    """The constants the quiet step reads; :meth:`step` is the quiet branch of
    ``_supervise``. Copies and pickles by rebuilding from :attr:`args`."""

    cdef readonly tuple args
    cdef object fd_cls, monitoring, surface_cls, state_cls, decision_cls, all_monitoring, no_surface
    cdef bint window, reconfigures
    cdef int n_window

    def __init__(
        self,
        bint reconfigures,
        bint window,
        int n_window,
        fd_cls,
        monitoring,
        surface_cls,
        state_cls,
        decision_cls,
        all_monitoring,
        no_surface,
    ):
        self.args = (
            reconfigures, window, n_window, fd_cls, monitoring, surface_cls, state_cls,
            decision_cls, all_monitoring, no_surface,
        )
        self.reconfigures, self.window, self.n_window = reconfigures, window, n_window
        self.fd_cls, self.monitoring = fd_cls, monitoring
        self.surface_cls, self.state_cls, self.decision_cls = surface_cls, state_cls, decision_cls
        if no_surface.flags.writeable:  # (a pickle's copy: the decisions' masks are read-only)
            no_surface = np.array(no_surface)
            no_surface.setflags(write=False)
        self.all_monitoring, self.no_surface = all_monitoring, no_surface

    def __reduce__(self):
        return (QuietStep, self.args)

    def step(self, state, t, fd_output, measured_delta_deg, previous):
        """``(next state, decision)`` of the quiet step, or ``None`` (module docstring)."""
        cdef double tt, t_last
        cdef double* pm
        cdef double* pr
        cdef double* pp
        cdef double* pn
        cdef char* pf
        cdef int i, n = self.n_window
        cdef dict fields_
        cdef tuple quiet_t
        if not self.reconfigures or type(fd_output) is not self.fd_cls:
            return None
        t = float(t)  # (what _supervise does first; a bad t raises the same error here)
        tt = t
        if not isfinite(tt):
            return None
        t_last_o = state.t_last
        if t_last_o is not None:
            if type(t_last_o) is not float:
                return None
            t_last = t_last_o
            if not tt > t_last:
                return None
        pm = <double*>_ptr(measured_delta_deg, 4 * 8, 1, 4, b'd')
        if pm == NULL:
            return None
        for i in range(4):
            if not isfinite(pm[i]):
                return None
        surfaces = state.surfaces
        if type(surfaces) is not tuple or len(<tuple>surfaces) != 4:
            return None
        pf = <char*>_ptr(fd_output.flagged, 4, 1, 4, b'?')
        if pf == NULL or pf[0] or pf[1] or pf[2] or pf[3]:
            return None
        monitoring = self.monitoring
        for s in <tuple>surfaces:
            if s.mode is not monitoring or s.holdoff_steps != 0:
                return None
        positions = None
        if self.window:
            prev = state.positions
            if prev is None:  # (the first step: the Python branch builds the window)
                return None
            pr = <double*>_ptr(fd_output.residual_deg, 4 * 8, 1, 4, b'd')
            pp = <double*>_ptr(prev, n * 8 * 8, 2, 8, b'd')
            if pr == NULL or pp == NULL:
                return None
            positions = _empty((n, 8))
            pn = <double*>_ptr(positions, n * 8 * 8, 2, 8, b'd')
            memcpy(pn, pp + 8, (n - 1) * 8 * sizeof(double))
            for i in range(4):
                pn[(n - 1) * 8 + i] = pm[i]
                pn[(n - 1) * 8 + 4 + i] = pr[i]
        # --- from here on, the quiet branch of _supervise, operation for operation ------
        cls = self.surface_cls
        quiet_t = PyTuple_New(4)
        for i in range(4):  # _count_quiet_step
            s = (<tuple>surfaces)[i]
            new = _new_object(cls)
            fields_ = <dict>new.__dict__
            PyDict_Update(fields_, s.__dict__)
            fields_["steps_in_mode"] = s.steps_in_mode + 1
            fields_["flag_latched"] = False
            Py_INCREF(new)
            PyTuple_SET_ITEM(quiet_t, i, new)
        if previous is not None and (t_last_o is None or previous.t != t_last_o):
            previous = None
        new_state = _new_object(self.state_cls)  # _next_state
        fields_ = <dict>new_state.__dict__
        fields_["surfaces"] = quiet_t
        fields_["t_last"] = t
        fields_["positions"] = positions
        # _quiet_decision
        if previous is None:
            ref = np.array([[s.lower_deg, s.upper_deg] for s in quiet_t])
            cmd = np.array([[s.cmd_lower_deg, s.cmd_upper_deg] for s in quiet_t])
            ref.setflags(write=False)
            cmd.setflags(write=False)
        else:
            ref, cmd = previous.reference_bounds, previous.command_bounds
        out = _new_object(self.decision_cls)
        fields_ = <dict>out.__dict__
        fields_["t"] = t
        fields_["reference_bounds"] = ref
        fields_["modes"] = self.all_monitoring
        fields_["events"] = ()
        fields_["under_supervision"] = self.no_surface
        fields_["clear_fd_window"] = self.no_surface
        fields_["reset_disturbance"] = self.no_surface
        fields_["command_bounds"] = cmd
        return new_state, out
