# cython: language_level=3
"""Compiled per-step arithmetic of :meth:`ftmpc.estimation.StateEstimator.step` (issue 10).

:class:`EstimatorStep` holds the estimator's constants (the two stacked maps, trim, gains,
travel limits, eps_nl weights, the gust filter) and maps ``(state, measurement, command)``
to ``(next state, output)`` exactly as the Python step does (paper Sections 2.1, 3.1, 3.2,
eq. (3); the equations are in the docstring of :mod:`ftmpc.estimation`). Every operation on
the 4- and 5-vectors is the C double operation the Python float code performs, in the same
order; every matrix and dot product is the same NumPy call on arrays with the same shapes
and layout (``PyArray_MatrixProduct`` is what ``ndarray.dot`` calls; ``@`` stays ``@``),
so the BLAS routine, and the bits, are the same (``tests/test_est_kernel.py``).

The state stays an :class:`ftmpc.estimation.EstimatorState` of NumPy arrays; this object
holds constants only. :meth:`EstimatorStep.step` returns ``None`` when an input is not of the
plain form it handles (a state array that is not C-contiguous native float64 of the
expected shape, a command or ``delta`` that is not four numbers, ...): the Python step then
runs, and raises the errors it always raised.
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.buffer cimport (
    PyBUF_C_CONTIGUOUS,
    PyBUF_RECORDS_RO,
    PyBUF_WRITABLE,
    PyBuffer_IsContiguous,
    PyBuffer_Release,
    PyObject_GetBuffer,
)
from libc.math cimport fabs, sqrt
from libc.string cimport memcpy

import numpy as np

# (no ``cimport numpy``: the build has no NumPy headers, ``pyproject.toml`` builds with
# Cython alone; arrays are made by NumPy's Python API and read and written through the
# buffer protocol)
cdef object _empty = np.empty
cdef object _ndarray = np.ndarray
cdef object _false4 = np.zeros(4, dtype=bool)

cdef enum:
    NS = 4  # surfaces
    NE = 12  # elevator states (position, rate, acceleration per surface)


cdef void* _ptr(object a, Py_ssize_t n0, Py_ssize_t n1, char fmt):
    """The data of ``a`` if it is a C-contiguous native ndarray of shape ``(n0,)`` (``n1``
    < 0) or ``(n0, n1)`` with item format ``fmt`` (``b'd'`` float64, ``b'?'`` bool), else
    NULL. The shape is checked, not only the byte count (review A5: a C-contiguous
    ``(H, 4)`` history passed as ``(4, H)`` has the same bytes and was read as if it were
    the other). The pointer is the array's own data buffer: valid while the array lives
    (NumPy never moves it)."""
    cdef Py_buffer b
    cdef void* p
    if type(a) is not _ndarray:
        return NULL
    PyObject_GetBuffer(a, &b, PyBUF_RECORDS_RO)  # (never refused by an ndarray)
    p = NULL
    if (
        PyBuffer_IsContiguous(&b, b'C')
        and b.ndim == (1 if n1 < 0 else 2)
        and b.shape[0] == n0
        and (n1 < 0 or b.shape[1] == n1)
        and b.format != NULL
        and b.format[0] == fmt
        and b.format[1] == 0
        and b.itemsize == (8 if fmt == b'd' else 1)
        and b.len == n0 * (1 if n1 < 0 else n1) * b.itemsize
    ):
        p = b.buf
    PyBuffer_Release(&b)
    return p


cdef inline double* _vec(object a, Py_ssize_t n):
    return <double*>_ptr(a, n, -1, b'd')


cdef inline double* _mat(object a, Py_ssize_t rows, Py_ssize_t cols):
    return <double*>_ptr(a, rows, cols, b'd')


cdef double* _data(object a) except NULL:
    """The data of a C-contiguous float64 array this module made or NumPy returned."""
    cdef Py_buffer b
    cdef double* p
    PyObject_GetBuffer(a, &b, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE)
    p = <double*>b.buf
    PyBuffer_Release(&b)
    return p


cdef class EstimatorStep:
    """The constants of one :class:`ftmpc.estimation.StateEstimator` and its step.

    Built by ``StateEstimator._make_kernel`` from the estimator's precomputed maps
    (:meth:`ftmpc.estimation.StateEstimator._precompute_step_maps`); the constructor's
    arguments are kept as given (:attr:`args`), so the object copies and pickles by
    rebuilding from them.
    """

    cdef readonly tuple args
    cdef int F, H, Dd, W, nf, nk, n_in, n_el, n_v, d_nz
    cdef double tr[NS]
    cdef double tl[5]
    cdef double kd[5]
    cdef double lo[NS]
    cdef double hi[NS]
    cdef double tol
    cdef int kept[16]
    cdef object el_map, ac_map, ac_offset, fw_psi, fw_theta, S, C_nz
    cdef object Phi_gg, K, Phi_xg, gust_nz_row, nz_g, el_dot, ac_dot, cnz_dot, gnz_dot
    cdef bint has_gust_filter, has_fw
    cdef object state_cls, output_cls
    cdef Py_ssize_t fw_u0, fw_u1

    def __init__(
        self,
        int F,
        int H,
        int Dd,
        int W,
        int nf,
        kept,
        trim_delta,
        trim_long,
        nz_g,
        kd,
        double tol,
        lower,
        upper,
        el_map,
        ac_map,
        ac_offset,
        fw_psi,
        fw_theta,
        S,
        C_nz,
        gust_filter_mats,
        gust_nz_row,
        int d_nz,
        state_cls,
        output_cls,
    ):
        self.args = (
            F, H, Dd, W, nf, kept, trim_delta, trim_long, nz_g, kd, tol, lower, upper,
            el_map, ac_map, ac_offset, fw_psi, fw_theta, S, C_nz, gust_filter_mats,
            gust_nz_row, d_nz, state_cls, output_cls,
        )
        cdef int i
        self.F, self.H, self.Dd, self.W, self.nf = F, H, Dd, W, nf
        kept_l = [int(k) for k in kept]
        if len(kept_l) > 16 or any(not 0 <= k < nf for k in kept_l):
            raise ValueError(f"EstimatorStep: kept states {kept_l} out of range for {nf} states")
        self.nk = len(kept_l)
        for i in range(self.nk):
            self.kept[i] = kept_l[i]
        tdl = [float(x) for x in trim_delta]
        tll = [float(x) for x in trim_long]
        kdl = [float(x) for x in kd]
        lol = [float(x) for x in lower]
        hil = [float(x) for x in upper]
        if len(tdl) != NS or len(tll) != 5 or len(kdl) != 5 or len(lol) != NS or len(hil) != NS:
            raise ValueError("EstimatorStep: trim_delta, lower, upper need 4 numbers, trim_long and kd 5")
        for i in range(NS):
            self.tr[i], self.lo[i], self.hi[i] = tdl[i], lol[i], hil[i]
        for i in range(5):
            self.tl[i], self.kd[i] = tll[i], kdl[i]
        self.nz_g = nz_g
        self.tol = tol
        self.n_el = F + Dd
        self.n_in = NE + (Dd + F) * NS + NS
        self.n_v = 5 + (W + 1) * NE + W * NS + NS + nf
        if el_map.shape != ((F + Dd + 1) * NE, self.n_in) or not el_map.flags.c_contiguous:
            raise ValueError(f"EstimatorStep: el_map has shape {el_map.shape}")
        if ac_map.shape != (2 * nf + 1, self.n_v) or not ac_map.flags.c_contiguous:
            raise ValueError(f"EstimatorStep: ac_map has shape {ac_map.shape}")
        if H < W or H < F + Dd:
            raise ValueError(f"EstimatorStep: history of {H} frames shorter than the maps need")
        self.el_map, self.ac_map, self.ac_offset = el_map, ac_map, ac_offset
        # (bound ``.dot`` methods: the same call as ``el_map.dot(v)`` in the Python step)
        self.el_dot, self.ac_dot = el_map.dot, ac_map.dot
        self.cnz_dot = C_nz.dot
        self.gnz_dot = None if gust_nz_row is None else gust_nz_row.dot
        self.fw_psi, self.fw_theta = fw_psi, fw_theta
        self.has_fw = fw_psi.size > 0
        self.fw_u0, self.fw_u1 = H - Dd, H
        if _vec(S, self.nk) == NULL:
            raise ValueError(f"EstimatorStep: S must be {self.nk} contiguous float64 numbers")
        self.S, self.C_nz = S, C_nz
        self.has_gust_filter = gust_filter_mats is not None
        if self.has_gust_filter:
            self.Phi_gg, self.K, self.Phi_xg = gust_filter_mats
        self.gust_nz_row = gust_nz_row
        self.d_nz = d_nz
        self.state_cls, self.output_cls = state_cls, output_cls

    def __reduce__(self):
        return (EstimatorStep, self.args)

    def step(self, state, measurement, last_command_deg):
        """``(next state, output)`` of :meth:`ftmpc.estimation.StateEstimator.step`, or
        ``None`` when an input is not of the plain form handled here (module docstring)."""
        cdef double ul[NS]
        cdef double dml[NS]
        cdef double u_dev[NS]
        cdef double y_delta[NS]
        cdef double prior[NS]
        cdef double residual[NS]
        cdef double e_delta[NS]
        cdef double d[5]
        cdef double y_dev[5]
        cdef bint at[NS]
        cdef bint frozen[NS]
        cdef bint any_at = False
        cdef int F = self.F, H = self.H, W = self.W, nf = self.nf, nk = self.nk
        cdef int n_el = self.n_el
        cdef int i, j
        cdef double* p
        cdef double* q
        cdef double* fr
        cdef double* eh
        cdef double* uh
        cdef double* xp
        cdef double* xo
        cdef double e_nz, nz_model, eps, eps_g, gust_nz
        cdef char* fb
        cdef double* pc
        cdef double* pdl
        cdef double* pou
        cdef double* pel
        cdef double* pxe
        cdef double* pd
        cdef double* pac
        # --- inputs (the Python step's checks, in its order, are its own) ----------------
        pc = _vec(last_command_deg, NS)
        if pc == NULL:
            return None
        pdl = _vec(measurement.delta, NS)
        if pdl == NULL:
            return None
        for i in range(NS):
            ul[i] = pc[i]
            dml[i] = pdl[i]
        old_u = state.u_hist
        old_el = state.el_hist
        x_el_prev = state.x_el_post
        d_old = state.d
        d_frozen = state.d_frozen
        x_ac_prev_s = state.x_ac_prev
        x_init_prev = state.x_init_prev
        gust = state.gust
        pou = _mat(old_u, H, NS)
        pel = _mat(old_el, H + 1, NE)
        pxe = _vec(x_el_prev, NE)
        pd = _vec(d_old, 5)
        pac = NULL if x_ac_prev_s is None else _vec(x_ac_prev_s, nf)
        fb = <char*>_ptr(d_frozen, NS, -1, b'?')
        if (
            pou == NULL or pel == NULL or pxe == NULL or pd == NULL or fb == NULL
            or (x_ac_prev_s is not None and pac == NULL)
        ):
            return None
        for i in range(NS):
            u_dev[i] = ul[i] - self.tr[i]
            y_delta[i] = dml[i] - self.tr[i]

        # u_hist: rows shifted by F, the last F rows this period's command
        u_hist = _empty((H, NS))
        uh = _data(u_hist)
        memcpy(uh, pou + F * NS, (H - F) * NS * sizeof(double))
        for j in range(H - F, H):
            for i in range(NS):
                uh[j * NS + i] = u_dev[i]

        # --- elevators (Section 3.1): the stacked map on [x⁺_prev; u rows; y_δ] -----------
        vin = _empty(self.n_in)
        p = _data(vin)
        memcpy(p, pxe, NE * sizeof(double))
        memcpy(p + NE, uh + (H - (self.Dd + F)) * NS, (self.Dd + F) * NS * sizeof(double))
        for i in range(NS):
            p[NE + (self.Dd + F) * NS + i] = y_delta[i]
        frames = self.el_dot(vin)
        fr = _data(frames)
        x_post = frames[(F - 1) * NE : F * NE]
        for i in range(NS):
            prior[i] = fr[n_el * NE + 3 * i]
            residual[i] = y_delta[i] - prior[i]
        for i in range(NS):
            at[i] = fabs(dml[i] - self.lo[i]) <= self.tol or fabs(dml[i] - self.hi[i]) <= self.tol
            if at[i]:
                any_at = True
        if any_at:  # saturation rule, then the forward frames from the reset estimate
            x_post = x_post.copy()
            xp = _data(x_post)
            for i in range(NS):
                if at[i]:
                    xp[3 * i] = y_delta[i]
                    xp[3 * i + 1] = 0.0
                    xp[3 * i + 2] = 0.0
            memcpy(fr + (F - 1) * NE, xp, NE * sizeof(double))
            if self.has_fw:
                frames[F * NE : n_el * NE] = (
                    self.fw_psi @ x_post + self.fw_theta @ u_hist[self.fw_u0 : self.fw_u1].ravel()
                )
        at_limit = _false4.copy()
        if any_at:
            at_limit[:] = [at[0], at[1], at[2], at[3]]
        xp = _data(x_post)
        # el_hist: the previous rows shifted by F, then this step's n_el frames
        el_hist = _empty((H + 1, NE))
        eh = _data(el_hist)
        memcpy(eh, pel + F * NE, (H + 1 - n_el) * NE * sizeof(double))
        memcpy(eh + (H + 1 - n_el) * NE, fr, n_el * NE * sizeof(double))
        for i in range(5):
            d[i] = pd[i]
        for i in range(NS):
            e_delta[i] = y_delta[i] - (xp[3 * i] + d[1 + i])
        for i in range(NS):  # eq. (3): d_δ ← d_δ + K_d e_δ, unless held
            frozen[i] = fb[i] != 0
            if not frozen[i]:
                d[1 + i] += self.kd[1 + i] * e_delta[i]
        xo = eh + H * NE  # x_el: el_hist[-1]

        # --- aircraft states at t, nz model, eps_nl prediction: the second map ----------
        m = measurement
        y_dev[0] = <double>m.q - self.tl[0]
        y_dev[1] = <double>m.V - self.tl[1]
        y_dev[2] = <double>m.alpha - self.tl[2]
        y_dev[3] = <double>m.theta - self.tl[3]
        y_dev[4] = <double>m.h - self.tl[4]
        v = _empty(self.n_v)
        p = _data(v)
        for i in range(5):
            p[i] = y_dev[i]
        j = 5
        memcpy(p + j, eh + (H - W) * NE, (W + 1) * NE * sizeof(double))
        j += (W + 1) * NE
        memcpy(p + j, uh + (H - W) * NS, W * NS * sizeof(double))
        j += W * NS
        for i in range(NS):
            p[j + i] = d[1 + i]
        j += NS
        if x_ac_prev_s is None:
            for i in range(nf):
                p[j + i] = 0.0
        else:
            memcpy(p + j, pac, nf * sizeof(double))
        out = self.ac_dot(v)
        if self.ac_offset is not None:  # known constant input (set_aircraft_drift)
            out = out + self.ac_offset
        q = _data(out)
        x_ac = out[:nf]
        nz_model = q[nf]

        # --- nz disturbance, eq. (3) -------------------------------------------------------
        e_nz = <double>(m.nz - self.nz_g) - (nz_model + d[0])
        d[0] += self.kd[0] * e_nz

        # --- MPC initial state and eps_nl -----------------------------------------------
        x_init = _empty(nk + NE + 5)
        p = _data(x_init)
        for i in range(nk):
            p[i] = q[self.kept[i]]
        memcpy(p + nk, xo, NE * sizeof(double))
        for i in range(5):
            p[nk + NE + i] = d[i]
        pred_err = None
        if x_ac_prev_s is not None:
            pred_err = _empty(nf)
            p = _data(pred_err)
            for i in range(nf):
                p[i] = q[i] - q[nf + 1 + i]
        if x_init_prev is None or pred_err is None:
            eps, eps_g = 0.0, 0.0
        else:
            diff = _empty(nk)
            sd = _empty(nk)
            p = _data(pred_err)
            xp = _data(diff)
            for i in range(nk):
                xp[i] = p[self.kept[i]]
            p = _data(sd)
            fr = _data(self.S)
            for i in range(nk):
                p[i] = fr[i] * xp[i]
            eps = sqrt(<double>float(sd.dot(sd)))
            eps_g = fabs(<double>float(self.cnz_dot(diff)))

        if self.has_gust_filter and gust is not None:
            if pred_err is None:
                gust = gust.copy()
            else:  # GustFilter.update
                gust = self.Phi_gg @ gust + self.K @ (pred_err - self.Phi_xg @ gust)

        x_init_mpc = x_init.copy()
        gust_nz = 0.0
        if self.gust_nz_row is not None and gust is not None:
            gust_nz = <double>float(self.gnz_dot(gust))
            _data(x_init_mpc)[self.d_nz] += gust_nz

        d_arr = _empty(5)
        p = _data(d_arr)
        for i in range(5):
            p[i] = d[i]
        new_state = self.state_cls.__new__(self.state_cls)
        sdict = new_state.__dict__
        sdict["step"] = state.step + 1
        sdict["x_el_post"] = x_post
        sdict["d"] = d_arr
        sdict["d_frozen"] = d_frozen.copy()
        sdict["el_hist"] = el_hist
        sdict["u_hist"] = u_hist
        sdict["x_init_prev"] = x_init
        sdict["x_ac_prev"] = x_ac
        sdict["gust"] = gust

        out_ = self.output_cls.__new__(self.output_cls)
        odict = out_.__dict__
        odict["t"] = float(m.t)
        odict["x_init"] = x_init_mpc
        arr = _empty(NS)
        p = _data(arr)
        for i in range(NS):
            p[i] = residual[i]
        odict["residual_deg"] = arr
        odict["e_nz"] = e_nz
        arr = _empty(NS)
        p = _data(arr)
        for i in range(NS):
            p[i] = e_delta[i]
        odict["e_delta_deg"] = arr
        odict["eps_nl"] = eps
        odict["eps_nl_g"] = eps_g
        arr = _empty(NS)
        p = _data(arr)
        for i in range(NS):
            p[i] = prior[i] + self.tr[i]
        odict["predicted_position_deg"] = arr
        arr = _empty(NS)
        p = _data(arr)
        for i in range(NS):
            p[i] = xo[3 * i] + d[1 + i] + self.tr[i]
        odict["effective_position_deg"] = arr
        odict["disturbance"] = d_arr.copy()
        odict["aircraft_state"] = x_ac
        odict["saturation_reset"] = at_limit
        odict["gust_estimate"] = None if gust is None else gust.copy()
        odict["gust_nz_offset_g"] = gust_nz
        return new_state, out_
