# cython: language_level=3
"""The solved MPC step around DAQP, compiled (issue 10): :func:`ftmpc.control.mpc.step.mpc_step`
with the condensed backend, the chance-constraint back-off and command memory (the default
configuration), op for op. With another backend (OSQP) :class:`DaqpStep` (the name is the
DAQP case's) runs the part of the step up to the parameter vector, which both share, and
hands the rest to the Python code.

What is compiled is the arithmetic between the solver calls, in the order of the Python
reference (``step.py``, ``backoff.py``, ``backends/daqp.py``, ``results.py``):

* the back-off's spread update (:meth:`NzSpread.observe`, ``v + α (e·e − v)`` per stage),
  ``b_k = z σ_k``, ``b_s = (z f) σ_N``, the steady nz interval (7e), ν's saturation;
* ``u_{-1}`` and the parameter vector ``p`` in its named layout, ``[w; ν; u_prev]``;
* the condensed vectors ``[f; b_l; b_u] = b_all + G_all p`` (scipy's CSR kernel
  ``csr_matvec`` is a plain C loop, row by row, ``sum = 0; sum += a_jj x_j`` in index
  order: the same loop here gives the same bits, ``tests/test_mpc_kernel.py``), their
  scatter into DAQP's bounds, the equality-set test;
* after ``Model.solve``: the nz states ``Φ_nz v + Ψ_nz p + ψ_nz`` (two CSR loops), their
  scaling into the ``(N+1, n_x)`` state array, the first move's clamps (numpy's
  ``maximum``/``minimum``: ``a > b ? a : b``, the second operand on ties, which is what its
  SIMD loops return for ±0), the ring-buffer push, the slack maxima (Python's ``max``:
  the first of equal values).

What stays a NumPy call (from here): every dot product and matrix-vector product that NumPy
hands to BLAS (``c̃ᵀx``, ``c_dᵀw``, ``N_θ θ``, ``N_d w``, the plan's ``X c̃``), whose
summation order a C loop cannot reproduce; and the two DAQP calls (``Model.update``,
``Model.solve``). Everything unusual (non-finite input, changed bounds, a failed or
non-finite solve) is handed back to the Python code before or after the solve, at a point
where both have made the same changes to the state.

State: none of its own between steps. The mutable arrays (the spread's ring buffer, DAQP's
bounds, the equality set, ``g_θ``, the command bounds, ``u_{-1}``) are the Python objects'
own, bound by identity at each step (rebound when an object was replaced: a reset, a copy,
the model schedule's hand-over of the spread). Copies and pickles of the kernel rebuild it
from its constant arrays (``__reduce__``).
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.buffer cimport PyObject_GetBuffer, PyBuffer_Release, PyBUF_ANY_CONTIGUOUS, PyBUF_WRITABLE
from libc.math cimport sqrt, isfinite, fabs

import numpy as np

from aircraft._kernels import KernelLimitError

cdef object _empty = np.empty
cdef object _zeros = np.zeros
cdef object _ndarray = np.ndarray
cdef object _F64 = np.dtype(np.float64)
cdef object _BOOL = np.dtype(np.bool_)


cdef inline bint _ok(object a, object dtype, Py_ssize_t nbytes):
    """``a`` is a C-contiguous ndarray of ``dtype`` and ``nbytes`` bytes: what the kernel
    reads through its data pointer. Anything else (an int64 ``last_u0``, a Fortran-ordered
    view, another length: reviews B2, C2) makes :meth:`DaqpStep._bind` decline, and the
    Python step runs on it (and raises its own error, if any)."""
    return isinstance(a, _ndarray) and a.dtype == dtype and a.flags.c_contiguous and a.nbytes == nbytes


cdef char* _buf(object a, Py_ssize_t nbytes, bint writable) except NULL:
    """The data pointer of the contiguous array ``a`` of ``nbytes`` bytes (``a`` stays alive:
    the caller holds it; an ndarray's data never moves while it is referenced)."""
    cdef Py_buffer b
    cdef int flags = PyBUF_ANY_CONTIGUOUS
    if writable:
        flags |= PyBUF_WRITABLE
    PyObject_GetBuffer(a, &b, flags)
    cdef char* p = <char*>b.buf
    cdef Py_ssize_t n = b.len
    PyBuffer_Release(&b)
    if n != nbytes:
        raise ValueError(f"kernel mpc: an array of {nbytes} bytes was expected, got {n}")
    return p


cdef inline double _npmax(double a, double b) noexcept:
    """``np.maximum(a, b)`` (NaN propagates; ties, ±0, give ``b``)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


cdef inline double _npmin(double a, double b) noexcept:
    """``np.minimum(a, b)`` (NaN propagates; ties, ±0, give ``b``)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


cdef inline void _csr(Py_ssize_t m, const int* ip, const int* ix, const double* ax,
                      const double* x, double* y) noexcept:
    """``y = A x``, scipy's ``csr_matvec`` on a zeroed ``y``: per row ``sum = 0.0``, then
    ``sum += A_jj x_j`` in index order."""
    cdef Py_ssize_t i
    cdef int jj
    cdef double s
    for i in range(m):
        s = 0.0
        for jj in range(ip[i], ip[i + 1]):
            s += ax[jj] * x[ix[jj]]
        y[i] = s


cdef object _object_new = object.__new__


cdef class _Later:
    """A deferred part of a solved step, what the Python step's closures compute when first
    read: ``kind`` 0 ``f(a, b)`` (the full ``z``), 1 the plan's arrays without nz
    (``f(a(), b)`` less its third entry), 2 ``f(a(), b)`` (the reference's arrays), 3
    ``(f(a, b, c),)`` (the objective). Copies are the object itself (as a closure's are)."""

    cdef object f, a, b, c
    cdef int kind

    def __call__(self):
        if self.kind == 0:
            return self.f(self.a, self.b)
        if self.kind == 1:
            r = self.f(self.a(), self.b)
            return (r[0], r[1], r[3])
        if self.kind == 2:
            return self.f(self.a(), self.b)
        return (self.f(self.a, self.b, self.c),)

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    def __reduce__(self):
        raise TypeError("a deferred MPC computation does not pickle (nor does the Python step's closure)")


cdef _Later _later(int kind, object f, object a, object b, object c):
    cdef _Later o = _Later.__new__(_Later)
    o.kind, o.f, o.a, o.b, o.c = kind, f, a, b, c
    return o


cdef class DaqpStep:
    """The compiled DAQP step (module docstring). Built by
    :func:`ftmpc.control.mpc.step._kernel_for` from the QP and the backend's constant
    arrays; :meth:`step` is one solve."""

    cdef readonly tuple args
    cdef tuple _keep
    cdef readonly Py_ssize_t npar
    cdef Py_ssize_t N, nx, nu, nd, ndy, nv, m, c1, n_l, n_u, nth, n_nz, nG
    cdef Py_ssize_t o_th, o_sn, n_xs
    cdef const Py_ssize_t* dy
    cdef const Py_ssize_t* pa
    cdef double trim_nz, zq, zf, lo0, hi0, margin, band, s_nz, s_rate, s_nzs
    cdef const double* trim_d
    cdef const double* su
    cdef const double* rate_step
    cdef bint rate_limit
    cdef const int* G_ip
    cdef const int* G_ix
    cdef const double* G_x
    cdef const double* b_all
    cdef const Py_ssize_t* idx_l
    cdef const Py_ssize_t* idx_u
    cdef const int* F_ip
    cdef const int* F_ix
    cdef const double* F_x
    cdef const int* S_ip
    cdef const int* S_ix
    cdef const double* S_x
    cdef const double* psi_nz
    cdef const Py_ssize_t* nz_flat
    cdef const double* sx_nz
    cdef object c_phys, c_d, Nth0, Nd0, xs2d, xdy_o, xpa_o, th_o
    cdef object dot_cx, dot_cd, dot_nth, dot_nd, dot_xs
    cdef double* xs
    cdef double* xdy
    cdef double* xpa
    cdef double* th
    cdef double* r
    cdef double* znz
    cdef double* ytmp
    cdef object r_o, znz_o, ytmp_o
    # the Python objects' arrays, bound by identity (module docstring)
    cdef object o_sp, o_var, o_samples, o_pnz, o_pnu, o_pnzs, o_bl, o_bu, o_eq, o_gdev, o_cmd, o_last
    cdef double* var
    cdef double* samples
    cdef double* pnz
    cdef double* pnu
    cdef double* pnzs
    cdef double* bl
    cdef double* bu
    cdef char* eq
    cdef double* gdev
    cdef double* cmd
    cdef double* last
    cdef double alpha
    cdef readonly bint daqp
    cdef object SP, Once, StepCls, PlanCls, RefCls, SOLVED, NONE, clock, f64

    def __init__(self, tuple args):
        self.args = args
        (dims, dy, pa, scal, trim_d, su, rate_step, rate_limit, G, b_all, idx_l, idx_u, F, S,
         psi_nz, nz_flat, sx_nz, c_phys, c_d, Nth0, Nd0, classes) = args
        (self.SP, self.Once, self.StepCls, self.PlanCls, self.RefCls, self.SOLVED, self.NONE,
         self.clock) = classes
        self.f64 = np.dtype(np.float64)
        (self.N, self.nx, self.nu, self.nd, self.nv, self.m, self.c1, self.nth, self.o_th, self.o_sn,
         self.daqp) = dims
        (self.trim_nz, self.zq, self.zf, self.lo0, self.hi0, self.margin, self.band,
         self.s_nz, self.s_rate, self.s_nzs) = scal
        self.rate_limit = rate_limit
        self.ndy = len(dy)
        self.npar = self.ndy + self.nd + 2 * self.nu + 3 + self.nu + self.N
        self.n_l, self.n_u = len(idx_l), len(idx_u)
        self.nG = len(G[0]) - 1
        if self.nu > 64:
            raise KernelLimitError("kernel mpc: at most 64 inputs")
        if self.nG != self.c1 + self.n_l + self.n_u:
            raise ValueError("kernel mpc: G_all rows != f, finite lower and upper bounds")
        self.n_nz = len(nz_flat)
        self.n_xs = (self.N + 1) * self.nx
        ps = sizeof(Py_ssize_t)
        self.dy = <const Py_ssize_t*>_buf(dy, self.ndy * ps, False)
        self.pa = <const Py_ssize_t*>_buf(pa, self.nd * ps, False)
        self.trim_d = <const double*>_buf(trim_d, self.nu * 8, False)
        self.su = <const double*>_buf(su, self.nu * 8, False)
        self.rate_step = <const double*>_buf(rate_step, self.nu * 8, False)
        self.G_ip = <const int*>_buf(G[0], (self.nG + 1) * 4, False)
        self.G_ix = <const int*>_buf(G[1], len(G[1]) * 4, False)
        self.G_x = <const double*>_buf(G[2], len(G[2]) * 8, False)
        self.b_all = <const double*>_buf(b_all, self.nG * 8, False)
        self.idx_l = <const Py_ssize_t*>_buf(idx_l, self.n_l * ps, False)
        self.idx_u = <const Py_ssize_t*>_buf(idx_u, self.n_u * ps, False)
        self.F_ip = <const int*>_buf(F[0], (self.n_nz + 1) * 4, False)
        self.F_ix = <const int*>_buf(F[1], len(F[1]) * 4, False)
        self.F_x = <const double*>_buf(F[2], len(F[2]) * 8, False)
        self.S_ip = <const int*>_buf(S[0], (self.n_nz + 1) * 4, False)
        self.S_ix = <const int*>_buf(S[1], len(S[1]) * 4, False)
        self.S_x = <const double*>_buf(S[2], len(S[2]) * 8, False)
        self.psi_nz = <const double*>_buf(psi_nz, self.n_nz * 8, False)
        self.nz_flat = <const Py_ssize_t*>_buf(nz_flat, self.n_nz * ps, False)
        self.sx_nz = <const double*>_buf(sx_nz, self.n_nz * 8, False)
        self.c_phys, self.c_d, self.Nth0, self.Nd0 = c_phys, c_d, Nth0, Nd0
        # work buffers (the products' inputs and the plan's state array, zero outside nz's columns)
        self.xs2d = _zeros((self.N + 1, self.nx))
        self.xs = <double*>_buf(self.xs2d, self.n_xs * 8, True)
        self.xdy_o = _empty(self.ndy)
        self.xdy = <double*>_buf(self.xdy_o, self.ndy * 8, True)
        self.xpa_o = _empty(self.nd)
        self.xpa = <double*>_buf(self.xpa_o, self.nd * 8, True)
        self.th_o = _empty(self.nth)
        self.th = <double*>_buf(self.th_o, self.nth * 8, True)
        # the products, as bound ``ndarray.dot`` methods on the fixed buffers: the same BLAS
        # calls as the Python's ``@`` (cblas_ddot for vector·vector, cblas_dgemv for the
        # plan's (N+1, n_x) states), without matmul's ufunc dispatch
        self.dot_cx = c_phys.dot
        self.dot_cd = c_d.dot
        self.dot_nth = Nth0.dot
        self.dot_nd = Nd0.dot
        self.dot_xs = self.xs2d.dot
        self.r_o = _empty(self.nG)
        self.r = <double*>_buf(self.r_o, self.nG * 8, True)
        self.znz_o = _empty(self.n_nz)
        self.znz = <double*>_buf(self.znz_o, self.n_nz * 8, True)
        self.ytmp_o = _empty(self.n_nz)
        self.ytmp = <double*>_buf(self.ytmp_o, self.n_nz * 8, True)
        self._keep = args
        self.o_sp = None

    cdef object _array(self, const double* a, Py_ssize_t n):
        o = _empty(n)
        cdef double* q = <double*>_buf(o, n * 8, True)
        cdef Py_ssize_t i
        for i in range(n):
            q[i] = a[i]
        return o

    def __reduce__(self):
        return DaqpStep, (self.args,)

    cdef int _bind(self, object state, object bounds, object backend) except -1:
        """Point at the Python objects' current arrays (identity checks; rebind on change).
        Returns 0 when the spread does not fit this kernel (the caller runs Python)."""
        sp = state.spread
        if sp is not self.o_sp or sp.var is not self.o_var or sp.plans_nz is not self.o_pnz \
                or sp.samples is not self.o_samples or sp.plans_nu is not self.o_pnu \
                or sp.plans_nz_s is not self.o_pnzs:
            self.o_sp = None
            if len(sp.var) != self.N:
                return 0
            for o in (sp.var, sp.samples, sp.plans_nu, sp.plans_nz_s):
                if not _ok(o, _F64, self.N * 8):
                    return 0
            if not _ok(sp.plans_nz, _F64, self.N * (self.N + 1) * 8):
                return 0
            self.var = <double*>_buf(sp.var, self.N * 8, True)
            self.samples = <double*>_buf(sp.samples, self.N * 8, True)
            self.pnz = <double*>_buf(sp.plans_nz, self.N * (self.N + 1) * 8, True)
            self.pnu = <double*>_buf(sp.plans_nu, self.N * 8, True)
            self.pnzs = <double*>_buf(sp.plans_nz_s, self.N * 8, True)
            self.o_var, self.o_samples, self.o_pnz = sp.var, sp.samples, sp.plans_nz
            self.o_pnu, self.o_pnzs = sp.plans_nu, sp.plans_nz_s
            self.o_sp = sp
        self.alpha = sp.alpha
        if self.daqp and not self._bind_daqp(backend):
            return 0
        o = state.g_dev
        if o is not self.o_gdev:
            if not _ok(o, _F64, 2 * self.nu * 8):
                return 0
            self.gdev = <double*>_buf(o, 2 * self.nu * 8, False)
            self.o_gdev = o
        o = bounds.command_view()
        if o is not self.o_cmd:
            if not _ok(o, _F64, 2 * self.nu * 8):
                return 0
            self.cmd = <double*>_buf(o, 2 * self.nu * 8, False)
            self.o_cmd = o
        o = state.last_u0
        if o is not self.o_last:
            if not _ok(o, _F64, self.nu * 8):
                return 0
            self.last = <double*>_buf(o, self.nu * 8, False)
            self.o_last = o
        return 1

    cdef int _bind_daqp(self, object backend) except -1:
        """DAQP's bound and equality-set arrays; 0 when one is not what the kernel reads."""
        o = backend._bl
        if o is not self.o_bl:
            if not _ok(o, _F64, self.m * 8):
                return 0
            self.bl = <double*>_buf(o, self.m * 8, True)
            self.o_bl = o
        o = backend._bu
        if o is not self.o_bu:
            if not _ok(o, _F64, self.m * 8):
                return 0
            self.bu = <double*>_buf(o, self.m * 8, True)
            self.o_bu = o
        o = backend._eq
        if o is not self.o_eq:
            if not _ok(o, _BOOL, self.m):
                return 0
            self.eq = _buf(o, self.m, False)
            self.o_eq = o
        return 1

    cdef void _observe(self, double nz_now, double nu_g, object sp, Py_ssize_t count,
                       Py_ssize_t run, double run_nu):
        """:meth:`NzSpread.observe` (``count >= 1``), the same operations per stage."""
        cdef Py_ssize_t N = self.N, k, c, j, row, rr
        cdef double a = self.alpha, e, v, nup, e_s, var_s
        cdef bint settled, all_same
        k = count if count < N else N
        c = count % N
        if run >= N and run_nu == nu_g:
            settled = True
            for j in range(1, N + 1):
                row = (c - j + N) % N
                e = nz_now - self.pnz[row * (N + 1) + j]
                v = self.var[j - 1]
                self.var[j - 1] = v + a * (e * e - v)
                self.samples[j - 1] += 1.0
        else:
            all_same = True
            for j in range(1, N + 1):
                row = (c - j + N) % N
                nup = self.pnu[row]
                if not (nup == nu_g):
                    all_same = False
                    continue
                if j > k or not isfinite(nup):
                    continue
                e = nz_now - self.pnz[row * (N + 1) + j]
                v = self.var[j - 1]
                self.var[j - 1] = v + a * (e * e - v)
                self.samples[j - 1] += 1.0
            settled = k == N and all_same
        if settled:
            rr = (count - 1) % N
            e_s = nz_now - self.pnzs[rr]
            if isfinite(e_s):
                var_s = sp.var_s
                var_s += a * (e_s * e_s - var_s)
                sp.var_s = var_s

    def step(self, object x_o, double nu_g, double eps, object fc, object state, object bounds,
             object backend, double t0):
        """One solve, started at ``t0`` (``time.perf_counter``). Returns the
        :class:`MPCStep` (solved), or: ``2`` (``x_o`` is not a contiguous float64 vector of
        the state's length: convert it and call again), ``None`` (non-finite input: run the
        Python step; nothing was changed), ``False`` (the bounds changed: sync them and call
        again), ``(1, first, p, pq, f, backoff, b_s, clamped, lo_abs, hi_abs, nu_dev,
        u_prev)`` (DAQP's first solve did not succeed or was not finite: the Python code
        takes over after the solve); with another backend (OSQP), after ``p``: ``(3, p, pq,
        backoff, b_s, clamped, lo_abs, hi_abs, nu_dev, u_prev)``, the rest in Python."""
        cdef Py_ssize_t N = self.N, nu = self.nu, nd = self.nd, ndy = self.ndy, i, j, nx
        if not (type(x_o) is np.ndarray and x_o.dtype is self.f64 and x_o.ndim == 1
                and len(x_o) == ndy + nd and x_o.flags.c_contiguous):
            return 2
        cdef const double* x = <const double*>_buf(x_o, (ndy + nd) * 8, False)
        cdef double nz_now, cdd, b_s, lo, hi, m_, nu_dev, t, vmax
        cdef bint clamped, changed
        for i in range(ndy + nd):
            if not isfinite(x[i]):
                return None
        if not (isfinite(eps) and isfinite(nu_g)):
            return None
        if state.bounds_version != bounds.version:
            return False
        if not self._bind(state, bounds, backend):
            return None
        sp = self.o_sp
        # --- the back-off (step._backoff, NzSpread.observe) ---------------------------------
        for i in range(ndy):
            self.xdy[i] = x[self.dy[i]]
        for i in range(nd):
            self.xpa[i] = x[self.pa[i]]
        a1 = self.dot_cx(self.xdy_o)
        a2 = self.dot_cd(self.xpa_o)
        cdd = a2
        nz_now = (<double>a1 + cdd) + self.trim_nz
        if fc:
            nz_now -= float(fc)
        cdef Py_ssize_t count = sp.count
        if not isfinite(nz_now):  # step._backoff: a NaN forecast is not observed, counted
            sp.skipped += 1
        elif count > 0:
            self._observe(nz_now, nu_g, sp, count, sp.run, sp.run_nu)
        b_o = _empty(N)
        cdef double* b = <double*>_buf(b_o, N * 8, True)
        for i in range(N):
            b[i] = self.zq * sqrt(self.var[i])
        b_s = self.zf * sqrt(self.var[N - 1])
        # --- (7e) and ν (step.steady_nz_bounds, mpc_step) ---------------------------------
        m_ = self.margin + b_s
        lo = self.lo0 + m_
        hi = self.hi0 - m_
        clamped = lo > hi
        if clamped:
            lo = 0.5 * (lo + hi)
            hi = lo
        nu_dev = nu_g - self.trim_nz
        t = lo - self.band
        if t > nu_dev:
            nu_dev = t
        t = hi + self.band
        if t < nu_dev:
            nu_dev = t
        # --- u_{-1} and p (step.previous_command, step.parameters) ------------------------
        p_o = _empty(self.npar)
        pq_o = _empty(nd + 1 + nu)
        cdef double* p = <double*>_buf(p_o, self.npar * 8, True)
        cdef double* pq = <double*>_buf(pq_o, (nd + 1 + nu) * 8, True)
        cdef double up[64]
        j = 0
        for i in range(ndy):
            p[j] = self.xdy[i]; j += 1
        for i in range(nd):
            p[j] = self.xpa[i]; pq[i] = self.xpa[i]; j += 1
        for i in range(2 * nu):
            p[j] = self.gdev[i]; j += 1
        p[j] = lo; p[j + 1] = hi; p[j + 2] = nu_dev; j += 3
        pq[nd] = nu_dev
        for i in range(nu):
            up[i] = _npmin(_npmax(self.last[i], self.cmd[2 * i]), self.cmd[2 * i + 1])
            t = up[i] - self.trim_d[i]
            p[j] = t; pq[nd + 1 + i] = t; j += 1
        for i in range(N):
            p[j] = b[i]; j += 1
        if not self.daqp:  # another backend: its update and solve, and the rest, in Python
            return (3, p_o, pq_o, b_o, b_s, clamped, lo + self.trim_nz, hi + self.trim_nz, nu_dev,
                    self._array(up, nu))
        # --- DAQP's vectors (DAQPBackend._fill, update) -----------------------------------
        if state.bounds_version != backend._bounds_version:
            rows = backend._cmd_rows
            nr = len(rows)
            self.o_bl[:nr] = state.l_base[rows]
            self.o_bu[:nr] = state.u_base[rows]
            backend._bounds_version = state.bounds_version
        _csr(self.nG, self.G_ip, self.G_ix, self.G_x, p, self.r)
        f_o = _empty(self.c1)
        cdef double* f = <double*>_buf(f_o, self.c1 * 8, True)
        for i in range(self.nG):
            self.r[i] = self.b_all[i] + self.r[i]
        for i in range(self.c1):
            f[i] = self.r[i]
        for i in range(self.n_l):
            self.bl[self.idx_l[i]] = self.r[self.c1 + i]
        for i in range(self.n_u):
            self.bu[self.idx_u[i]] = self.r[self.c1 + self.n_l + i]
        changed = False
        for i in range(self.m):
            if (self.bl[i] == self.bu[i]) != (self.eq[i] != 0):
                changed = True
                break
        backend._f = f_o
        backend._p = p_o
        model = backend.model
        if changed:
            eqa = self.o_bl == self.o_bu
            backend._eq, backend._eq_key = eqa, eqa.tobytes()
            backend._sense = np.where(eqa, 5, 0).astype(np.int32)
            model.update(f=f_o, bupper=self.o_bu, blower=self.o_bl, sense=backend._sense)
        else:
            model.update(f=f_o, bupper=self.o_bu, blower=self.o_bl)
        bounds_abs_lo = lo + self.trim_nz
        bounds_abs_hi = hi + self.trim_nz
        first = model.solve()
        v_o, _fval, flag, info = first
        if flag != 1 or v_o.dtype != np.float64:
            return (1, first, p_o, pq_o, f_o, b_o, b_s, clamped, bounds_abs_lo, bounds_abs_hi,
                    nu_dev, self._array(up, nu))
        cdef const double* v = <const double*>_buf(v_o, self.nv * 8, False)
        vmax = 0.0
        for i in range(self.nv):
            if not isfinite(v[i]):
                vmax = 1e308
                break
            if fabs(v[i]) > vmax:
                vmax = fabs(v[i])
        # a sum of finite terms this small is finite in any order; else numpy's sum decides
        if vmax > 1e300 / self.nv and not isfinite(float(v_o.sum())):
            return (1, first, p_o, pq_o, f_o, b_o, b_s, clamped, bounds_abs_lo, bounds_abs_hi,
                    nu_dev, self._array(up, nu))
        iters = int(info["iterations"])
        # --- the solved step (step._solved_step) ------------------------------------------
        for i in range(self.nth):
            self.th[i] = v[self.o_th + i]
        a3 = self.dot_nth(self.th_o)
        a4 = self.dot_nd(self.xpa_o)
        cdef double nz_s = (<double>a3 + <double>a4) + self.trim_nz
        _csr(self.n_nz, self.F_ip, self.F_ix, self.F_x, v, self.znz)
        _csr(self.n_nz, self.S_ip, self.S_ix, self.S_x, p, self.ytmp)
        for i in range(self.n_nz):
            self.xs[self.nz_flat[i]] = ((self.znz[i] + self.ytmp[i]) + self.psi_nz[i]) * self.sx_nz[i]
        nz_o = self.dot_xs(self.c_phys)
        cdef double* nzp = <double*>_buf(nz_o, (N + 1) * 8, True)
        for i in range(N + 1):
            nzp[i] = (nzp[i] + cdd) + self.trim_nz
        u0_o = _empty(nu)
        last_o = _empty(nu)
        cdef double* u0 = <double*>_buf(u0_o, nu * 8, True)
        cdef double* lastn = <double*>_buf(last_o, nu * 8, True)
        for i in range(nu):
            t = v[i] * self.su[i] + self.trim_d[i]
            if self.rate_limit:
                t = _npmin(_npmax(t, up[i] - self.rate_step[i]), up[i] + self.rate_step[i])
            t = _npmin(_npmax(t, self.cmd[2 * i]), self.cmd[2 * i + 1])
            u0[i] = t
            lastn[i] = t
        # the spread's push (NzSpread.push, ν finite here)
        cdef Py_ssize_t ring = count % N, run = sp.run
        for i in range(N + 1):
            self.pnz[ring * (N + 1) + i] = nzp[i]
        self.pnu[ring] = nu_g
        self.pnzs[ring] = nz_s
        sp.count = count + 1
        if run and nu_g == <double>sp.run_nu:
            sp.run = run + 1
        else:
            sp.run = 1
            sp.run_nu = nu_g
        state.steps_since_good = 0
        state.last_u0 = last_o
        self.last = lastn
        self.o_last = last_o
        # slacks: max(*s_nz, 0.0), max(s_rate, 0.0), max(s_nz_steady, 0.0) (Python's max)
        cdef double s1 = v[self.o_sn]
        for i in range(1, N):
            if v[self.o_sn + i] > s1:
                s1 = v[self.o_sn + i]
        if 0.0 > s1:
            s1 = 0.0
        cdef double s2 = v[self.o_sn + N]
        if 0.0 > s2:
            s2 = 0.0
        cdef double s3 = v[self.o_sn + N + 1]
        if 0.0 > s3:
            s3 = 0.0
        # --- the step's objects (the Python step's, built the same way) ---------------------
        params = _object_new(self.SP)
        dct = params.__dict__
        dct["p"] = p_o
        dct["pq"] = pq_o
        dct["l_base"] = state.l_base
        dct["u_base"] = state.u_base
        dct["bounds_version"] = state.bounds_version
        backend._params = params
        d_o = pq_o[:nd]
        full = self.Once(_later(0, backend._full, v_o, p_o, None))
        maps = backend.qp.solution_maps
        plan = _object_new(self.PlanCls)
        dct = plan.__dict__
        dct["nz_g"] = nz_o
        dct["_compute"] = _later(1, maps.plan_arrays, full, d_o, None)
        ref = _object_new(self.RefCls)
        dct = ref.__dict__
        dct["nz_s_g"] = nz_s
        dct["_compute"] = _later(2, maps.reference_arrays, full, d_o, None)
        state.good_plan = plan
        state.last_solution = full
        out = _object_new(self.StepCls)
        dct = out.__dict__
        dct["u0_deg"] = u0_o
        dct["status"] = self.SOLVED
        dct["iterations"] = iters
        dct["solve_time_s"] = <double>self.clock() - t0
        dct["plan"] = plan
        dct["reference"] = ref
        dct["nz_slack_max_g"] = s1 * self.s_nz
        dct["steady_nz_slack_g"] = s3 * self.s_nzs
        dct["rate_slack_dps"] = s2 * self.s_rate
        dct["fallback_used"] = False
        dct["fallback_source"] = self.NONE
        dct["tightening_clamped"] = clamped
        dct["steady_nz_bounds_g"] = (bounds_abs_lo, bounds_abs_hi)
        dct["nu_used_g"] = nu_dev + self.trim_nz
        dct["nz_backoff_g"] = b_o
        dct["steady_nz_backoff_g"] = b_s
        dct["_compute"] = _later(3, backend._objective, v_o, f_o, p_o)
        return out
