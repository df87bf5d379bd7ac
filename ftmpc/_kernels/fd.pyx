# cython: language_level=3
"""Compiled per-step arithmetic of :meth:`ftmpc.fault_detection.FaultDetector.update`
(issue 10, session 9).

A line-by-line translation of the Python reference (``FaultDetector._update_python`` and the
methods it calls: eq. (4), the signs, test (5) and the redundancy check of Section 3.3,
the partner check, the sequential test, the pair-mean test and the mismatch identifier's
RLS update, :class:`ftmpc.mismatch_id.MismatchBank`), with every floating-point
operation one C double operation in the order of the Python source (the build has no
fast-math and no FP contraction, ``setup.py``): the same bits.

What stays a NumPy call, as in the reference: the partner check's ``d.dot(d)`` (BLAS) and
the window mean of ``e_i - e_p`` (``np.add.reduce``, pairwise) of the partner signs. The
state stays where the reference keeps it: the lists and arrays of ``FDState`` and the
identifiers' ``_theta`` / ``_P``, updated in place (``_P`` overwritten entry by entry, the
identity the bank's views rely on), so inspection, copies and pickles are those of the
Python path. Units as there: residuals, positions and commands in deg, statistics in σ.
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.buffer cimport PyBUF_WRITABLE, PyBuffer_Release, PyObject_GetBuffer
from libc.math cimport NAN, fabs, isfinite, pow, sqrt
from libc.stdlib cimport free, malloc

import numpy as np

cdef double SQRT2 = sqrt(2.0)
_EMPTY = np.empty
_F64 = np.dtype(np.float64)
_SHAPE4 = (4,)
_BOOL = np.dtype(bool)
_INT = np.dtype(int)


cdef object _array4(const void *src, Py_ssize_t size, dtype):
    """A new NumPy array of 4 items of ``dtype`` (``size`` bytes each) holding ``src``'s
    bytes: what ``np.array(<4 Python values>, dtype=dtype)`` gives, without the list."""
    cdef Py_buffer view
    cdef Py_ssize_t i
    out = _EMPTY(4, dtype)
    PyObject_GetBuffer(out, &view, PyBUF_WRITABLE)
    try:
        if view.len != 4 * size:
            raise AssertionError(f"unexpected buffer of {view.len} bytes for {dtype}")
        for i in range(4 * size):
            (<char *> view.buf)[i] = (<const char *> src)[i]
    finally:
        PyBuffer_Release(&view)
    return out


cdef inline double whiten(list eps, const double *o, double x):
    """``_whiten``: returns ``x + ε₀`` and advances ``ε <- Φ (ε + L x)`` in place."""
    cdef double a0 = eps[0]
    cdef double a1 = eps[1]
    cdef double a2 = eps[2]
    cdef double v0 = a0 + o[9] * x
    cdef double v1 = a1 + o[10] * x
    cdef double v2 = a2 + o[11] * x
    eps[0] = o[0] * v0 + o[1] * v1 + o[2] * v2
    eps[1] = o[3] * v0 + o[4] * v1 + o[5] * v2
    eps[2] = o[6] * v0 + o[7] * v1 + o[8] * v2
    return x + a0


cdef class FDKernel:
    """The per-detector buffers of the compiled ``update`` (the configuration's numbers
    in C, the window / ``filled`` / covariance buffers acquired once per array object)."""

    cdef object reasons
    cdef object pairs_idx
    cdef int pa[2]
    cdef int pb[2]
    cdef double attr_sigma
    cdef double attr_partner_sigma
    cdef object cfg
    cdef int n
    cdef int m
    cdef double thr[4]
    cdef bint red_check, sign_mean, partner, cusum_check, mean_check, has_obs
    cdef double ratio, floor, cus_k, gate, mean_k, freeze
    cdef int min_comp
    cdef double sigma[4]
    cdef double cus_h[4]
    cdef double mean_h[2]
    cdef double obs[2][12]
    cdef object win_obj
    cdef double[:, ::1] win
    cdef object fil_obj
    cdef long[::1] fil
    cdef object dbuf
    cdef double[::1] dmv
    cdef object dbuf_dot
    cdef object p_obj0
    cdef object p_obj1
    cdef double[:, ::1] pm0
    cdef double[:, ::1] pm1
    cdef double *scr
    cdef double *vec

    def __cinit__(self, reasons, pairs, double attr_sigma, double attr_partner_sigma):
        self.reasons = tuple(reasons)
        self.pairs_idx = tuple(tuple(p) for p in pairs)
        self.pa[0], self.pb[0] = self.pairs_idx[0]
        self.pa[1], self.pb[1] = self.pairs_idx[1]
        self.attr_sigma = attr_sigma
        self.attr_partner_sigma = attr_partner_sigma
        self.cfg = None
        self.scr = NULL
        self.vec = NULL

    def __dealloc__(self):
        free(self.scr)
        free(self.vec)

    def __reduce__(self):
        # the buffers are caches of the detector's own state: a copy starts empty
        return (FDKernel, (self.reasons, self.pairs_idx, self.attr_sigma, self.attr_partner_sigma))

    cdef int _configure(self, cfg) except -1:
        cdef int i, q
        self.n = cfg.n_eval
        self.m = cfg.mismatch_id.n_taps
        for i in range(4):
            self.thr[i] = cfg.thresholds_deg[i]
            self.sigma[i] = cfg.cusum_sigma_deg[i]
            self.cus_h[i] = cfg.cusum_threshold[i]
        self.red_check = cfg.redundancy_check
        self.sign_mean = cfg.sign_from_window_mean
        self.partner = cfg.partner_check
        self.cusum_check = cfg.cusum_check
        self.mean_check = cfg.mean_check
        self.ratio = cfg.redundancy_ratio
        self.floor = cfg.redundancy_floor_deg
        self.min_comp = cfg.redundancy_min_comparators
        self.cus_k = cfg.cusum_drift
        self.gate = cfg.cusum_gate_deg
        self.mean_k = cfg.mean_drift
        self.freeze = cfg.mean_freeze_sigma
        self.mean_h[0] = cfg.mean_threshold[0]
        self.mean_h[1] = cfg.mean_threshold[1]
        obs = cfg.cusum_observer
        self.has_obs = obs is not None
        if self.has_obs:
            for q in range(2):
                for i in range(12):
                    self.obs[q][i] = obs[q][i]
        self.dbuf = np.zeros(self.n)
        self.dmv = self.dbuf
        self.dbuf_dot = self.dbuf.dot
        free(self.scr)
        free(self.vec)
        self.scr = <double *> malloc(self.m * self.m * sizeof(double))
        self.vec = <double *> malloc(10 * self.m * sizeof(double))
        if self.scr == NULL or self.vec == NULL:
            raise MemoryError()
        self.cfg = cfg
        return 0

    cdef double _pair_dot(self, int i, int p, int nw):
        """``d = w[:, i] - w[:, p]`` into the scratch vector, and ``float(d.dot(d))`` (NumPy)."""
        cdef int r
        for r in range(nw):
            self.dmv[r] = self.win[r, i] - self.win[r, p]
        return float(self.dbuf_dot(self.dbuf))

    def update(self, det, residual_deg, supervised, measured_deg, command_deg, saturated, output):
        """``FaultDetector.update`` whole, for the inputs the controller passes: NumPy arrays
        of shape (4,) (float64 residuals, positions and commands, bool masks), finite where
        ``update`` requires it. Returns the :class:`FDOutput`, or None, before touching
        anything, for any other input (the caller then runs ``update``'s own checks, which
        raise or convert, and :meth:`step`). ``output(det, res, e)`` builds the :class:`FDOutput`
        from :meth:`step`'s tuple (``fault_detection._kernel_output``, shared with the other
        compiled path)."""
        cdef object cfg = det.config
        cdef int i
        cdef double x
        if not (type(residual_deg) is np.ndarray and residual_deg.dtype == _F64
                and residual_deg.shape == _SHAPE4):
            return None
        if supervised is not None and not (type(supervised) is np.ndarray
                                           and supervised.dtype == _BOOL
                                           and supervised.shape == _SHAPE4):
            return None
        if saturated is not None and not (type(saturated) is np.ndarray
                                          and saturated.dtype == _BOOL
                                          and saturated.shape == _SHAPE4):
            return None
        y_l = None
        if cfg.cusum_check:
            if not (type(measured_deg) is np.ndarray and measured_deg.dtype == _F64
                    and measured_deg.shape == _SHAPE4):
                return None
            y_l = measured_deg.tolist()
        u_l = None
        if cfg.mean_check:
            if not (type(command_deg) is np.ndarray and command_deg.dtype == _F64
                    and command_deg.shape == _SHAPE4):
                return None
            u_l = command_deg.tolist()
            for i in range(4):
                x = u_l[i]
                if not isfinite(x):
                    return None
        e = residual_deg.copy()
        e_l = e.tolist()
        for i in range(4):
            x = e_l[i]
            if not isfinite(x):
                return None
        sup_l = [False, False, False, False] if supervised is None else supervised.tolist()
        sat_l = None if saturated is None else saturated.tolist()
        if cfg.mean_check:
            st = det.state
            bank = st._mean_bank
            if (bank is None or st.mean_id is not bank.pairs or st._mean_u is None
                    or st._mean_phi is None or st._mean_diff is None):
                det._mean_setup()
        res = self.step(det, e_l, sup_l, y_l, u_l, sat_l)
        if res is None:
            return None
        return output(det, res, e)

    def step(self, det, list e_l, list sup_l, y_l, u_l, sat_l):
        """Everything ``FaultDetector._update_python`` does after its input checks, on the
        detector's state in place. Returns ``(J, flagged, reasons, signs, any_flag, bars,
        stats, cus)``: new arrays of shape (4,) (float64, bool, int: the dtypes of
        ``np.array`` on the Python path's lists), the reasons tuple, whether a surface is
        flagged, and the three telemetry tuples (None without a flag); or None, before
        touching the state, when the state is not one this kernel handles (the caller
        then runs the Python path)."""
        cdef object cfg = det.config
        if cfg is not self.cfg:
            self._configure(cfg)
        st = det.state
        cdef int n = self.n
        cdef int m = self.m
        cdef int i, j, r, q, a, b, p, nw, row, nr, nxt, ptr, pv, mn, n_comp, d0, jj, lead
        cdef double e[4]
        cdef double y[4]
        cdef double J[4]
        cdef double wmean[4]
        cdef double bars[4]
        cdef double stats[4]
        cdef double cus[4]
        cdef bint sup[4]
        cdef bint ready[4]
        cdef bint flagged[4]
        cdef int reason[4]
        cdef int sl[4]
        cdef int hold[4]
        cdef bint active[2]
        cdef bint learn[2]
        cdef double lv[2]
        cdef double lvar[2]
        cdef double sa[2]
        cdef double sb[2]
        cdef double quad[2]
        cdef double pred[2]
        cdef double pdif[2]
        cdef double s, qq, x, v, top, dd, dist, dist2, d, sm, w, ws, mv, dwdm, z, up, dn, h, c
        cdef double k, ks, sw, var, sd, dz, xa, xb, t, hc, t_lead, p_sum, n_exc, root, tr, cap
        cdef double p0, p1, inv_lambda, trace0
        cdef double acc[12]
        cdef bint above_all, any_flag, positive, calm, both
        cdef double[:, ::1] P
        cdef double *phi
        cdef double *dif
        cdef double *pp
        cdef double *kv

        # --- buffers (nothing written before these checks: None = run the Python path)
        W = st.window
        if W is not self.win_obj:
            if not (isinstance(W, np.ndarray) and W.dtype == np.float64 and W.ndim == 2
                    and W.flags.c_contiguous and W.shape[1] == 4):
                return None
            self.win = W
            self.win_obj = W
        nw = self.win.shape[0]
        if nw != n or not 0 <= st.next_row < n:
            return None
        F = st.filled
        if F is not self.fil_obj:
            if not (isinstance(F, np.ndarray) and F.dtype == np.dtype("l") and F.shape == (4,)
                    and F.flags.c_contiguous):
                return None
            self.fil = F
            self.fil_obj = F
        pairs = None
        if self.mean_check:
            if not self.has_obs:
                return None
            pairs = st._mean_bank.pairs
            for q in range(2):
                Pq = pairs[q]._P
                if Pq is not (self.p_obj0 if q == 0 else self.p_obj1):
                    if not (isinstance(Pq, np.ndarray) and Pq.dtype == np.float64
                            and Pq.shape == (m, m) and Pq.flags.c_contiguous
                            and Pq.flags.writeable):
                        return None
                    if q == 0:
                        self.pm0 = Pq
                        self.p_obj0 = Pq
                    else:
                        self.pm1 = Pq
                        self.p_obj1 = Pq

        for i in range(4):
            e[i] = e_l[i]
            sup[i] = sup_l[i]
            bars[i] = NAN
            stats[i] = NAN
            cus[i] = NAN
            flagged[i] = False
            reason[i] = 0

        # --- the window (eq. (4)'s ring) and the ready mask
        nr = st.next_row
        for i in range(4):
            self.win[nr, i] = e[i]
        st.next_row = (nr + 1) % n
        nxt = (nr + 1) % n
        st.n_updates = st.n_updates + 1
        mn = self.fil[0]
        for i in range(1, 4):
            if self.fil[i] < mn:
                mn = self.fil[i]
        if mn < n:
            for i in range(4):
                if self.fil[i] + 1 < n:
                    self.fil[i] = self.fil[i] + 1
                else:
                    self.fil[i] = n
                ready[i] = self.fil[i] >= n
        else:
            for i in range(4):
                ready[i] = True

        # --- eq. (4) and the window mean: each column summed over the rows in order
        for i in range(4):
            s = self.win[0, i]
            qq = self.win[0, i] * self.win[0, i]
            for r in range(1, nw):
                x = self.win[r, i]
                s = s + x
                qq = qq + x * x
            J[i] = sqrt(qq / <double> nw)
            wmean[i] = s / <double> nw

        # --- the signs (FaultDetector._signs)
        for i in range(4):
            x = wmean[i] if self.sign_mean else e[i]
            sl[i] = 1 if x > 0.0 else (-1 if x < 0.0 else 0)
        for i in range(4):
            if sl[i]:
                continue
            for r in range(n):
                row = (nxt - 1 - r) % n
                if row < 0:
                    row = row + n
                x = self.win[row, i]
                if x != 0.0:
                    sl[i] = 1 if x > 0 else -1
                    break

        # --- test (5) and the redundancy check (_decide)
        if not self.red_check:
            for i in range(4):
                if ready[i] and J[i] > self.thr[i]:
                    flagged[i] = True
                    reason[i] = 1
        else:
            for i in range(4):
                if not ready[i]:
                    continue
                if J[i] > self.thr[i]:
                    flagged[i] = True
                    reason[i] = 1
                n_comp = 0
                top = 0.0
                above_all = True
                q = 1 if (i == self.pa[0] or i == self.pb[0]) else 0  # the other pair
                for jj in range(2):
                    j = self.pa[q] if jj == 0 else self.pb[q]
                    if sup[j] or not ready[j]:
                        continue
                    if n_comp == 0 or J[j] > top:
                        top = J[j]
                    n_comp += 1
                    if not J[i] >= self.ratio * J[j]:
                        above_all = False
                if n_comp:
                    x = self.ratio * top
                    bars[i] = x if x > self.floor else self.floor
                if reason[i] == 0 and n_comp >= self.min_comp and J[i] >= self.floor and above_all:
                    flagged[i] = True
                    reason[i] = 2

        # --- the partner check (_partner)
        if self.partner:
            for q in range(2):
                a = self.pa[q]
                b = self.pb[q]
                if sup[a] or sup[b] or not (ready[a] and ready[b]):
                    continue
                dd = self._pair_dot(a, b, nw)
                dist = sqrt(dd / (2.0 * nw))
                if dist < self.floor:
                    continue
                if J[a] > J[b]:
                    i, p = a, b
                else:
                    i, p = b, a
                if J[i] * J[i] - J[p] * J[p] < dist * dist:
                    continue
                if not flagged[i]:
                    flagged[i] = True
                    reason[i] = 3
                    bars[i] = self.floor
                    stats[i] = dist

        # --- the partner signs (_partner_signs)
        any_flag = flagged[0] or flagged[1] or flagged[2] or flagged[3]
        if any_flag and self.partner and self.sign_mean:
            for q in range(2):
                for jj in range(2):
                    if jj == 0:
                        i, p = self.pa[q], self.pb[q]
                    else:
                        i, p = self.pb[q], self.pa[q]
                    if flagged[i] and not flagged[p] and not sup[p] and ready[p]:
                        dist2 = self._pair_dot(i, p, nw) / (2.0 * nw)
                        if dist2 < self.floor * self.floor or pow(J[i], 2.0) - pow(J[p], 2.0) < dist2:
                            continue
                        mv = float(np.add.reduce(self.dbuf))
                        if mv != 0.0:
                            sl[i] = 1 if mv > 0 else -1

        # --- the sequential test (_cusum)
        if self.cusum_check:
            for i in range(4):
                y[i] = y_l[i]
            k = self.cus_k
            for q in range(2):
                a = self.pa[q]
                b = self.pb[q]
                d = e[a] - e[b]
                eps = st.cusum_filter[q]
                es = st.cusum_sum_filter[q]
                sm = e[a] + e[b]
                if not self.has_obs:
                    w = y[a] - y[b]
                    x = es[0]
                    mv = 0.5 * (y[a] + y[b] - (sm + x))
                else:
                    w = whiten(eps, self.obs[q], d)
                    ws = whiten(es, self.obs[q], sm)
                    mv = 0.5 * (y[a] + y[b] - ws)
                prev = st.cusum_prev[q]
                p0 = prev[0]
                p1 = prev[1]
                dwdm = (w - p0) * (mv - p1) if p0 == p0 else 0.0
                prev[0] = w
                prev[1] = mv
                quiet = st.cusum_quiet
                if fabs(y[a] - y[b] - w) <= self.gate:
                    quiet[q] = quiet[q] + 1
                else:
                    quiet[q] = 0
                S = st.cusum[q]
                corr = st.cusum_corr[q]
                if sup[a] or sup[b] or not (ready[a] and ready[b]) or quiet[q] < n:
                    S[0] = S[1] = 0.0
                    corr[0] = corr[1] = 0.0
                    continue
                z = w / (SQRT2 * self.sigma[a])
                up = <double> S[0] + z - k
                dn = <double> S[1] - z - k
                up = up if up > 0.0 else 0.0
                dn = dn if dn > 0.0 else 0.0
                S[0] = up
                S[1] = dn
                p0 = <double> corr[0] + dwdm if up > 0.0 else 0.0
                p1 = <double> corr[1] + dwdm if dn > 0.0 else 0.0
                corr[0] = p0
                corr[1] = p1
                h = self.cus_h[a]
                if up <= h and dn <= h:
                    continue
                if J[a] > J[b]:
                    i, p = a, b
                else:
                    i, p = b, a
                dist2 = self._pair_dot(a, b, nw) / (2.0 * nw)
                if J[i] * J[i] - J[p] * J[p] < dist2:
                    continue
                positive = up >= dn
                c = p0 if positive else p1
                if not ((c < 0.0 and i == a) or (c > 0.0 and i == b)):
                    continue
                if not flagged[i]:
                    flagged[i] = True
                    reason[i] = 4
                    sl[i] = (1 if positive else -1) * (1 if i == a else -1)
                    cus[i] = up if positive else dn

        # --- the pair-mean test (_mean_test; the ring and bank set up by the caller)
        if self.mean_check:
            hl = st.mean_hold
            for i in range(4):
                hold[i] = hl[i]
            if (sat_l is not None and True in sat_l) or hold[0] or hold[1] or hold[2] or hold[3]:
                for i in range(4):
                    if sat_l is not None and sat_l[i]:
                        hold[i] = m + 1
                    elif hold[i]:
                        hold[i] -= 1
                    hl[i] = hold[i]
            ring = st._mean_u
            phis = st._mean_phi
            diffs = st._mean_diff
            ptr = st._mean_next
            pv = ptr - 1 if ptr > 0 else m
            prow = ring[pv]
            ring[ptr] = u_l
            nxt = ptr + 1 if ptr < m else 0
            st._mean_next = nxt
            phi = self.vec
            dif = self.vec + 2 * m
            for q in range(2):
                a = self.pa[q]
                b = self.pb[q]
                xa = <double> u_l[a] - <double> prow[a]
                xb = <double> u_l[b] - <double> prow[b]
                lq = phis[q]
                lq.pop()
                lq.insert(0, 0.5 * (xa + xb))
                lq = diffs[q]
                lq.pop()
                lq.insert(0, xa - xb)
            if st.n_updates <= m + 1:  # the start: a missing command's increment counts 0
                for q in range(2):
                    a = self.pa[q]
                    b = self.pb[q]
                    for j in range(m):
                        # hist[h] = ring[(nxt + h) % (m + 1)]; dl[i][j] = hist[m-j][i] - hist[m-1-j][i]
                        r1 = ring[(nxt + m - j) % (m + 1)]
                        r0 = ring[(nxt + m - 1 - j) % (m + 1)]
                        xa = <double> r1[a] - <double> r0[a]
                        xb = <double> r1[b] - <double> r0[b]
                        if not isfinite(xa):
                            xa = 0.0
                        if not isfinite(xb):
                            xb = 0.0
                        phi[q * m + j] = 0.5 * (xa + xb)
                        dif[q * m + j] = xa - xb
            else:
                for q in range(2):
                    lq = phis[q]
                    ld = diffs[q]
                    for j in range(m):
                        phi[q * m + j] = lq[j]
                        dif[q * m + j] = ld[j]
            k = self.mean_k
            ks = k / SQRT2
            filt = st._mean_eps
            for q in range(2):
                a = self.pa[q]
                b = self.pb[q]
                sa[q] = whiten(filt[a], self.obs[q], e[a])
                sb[q] = whiten(filt[b], self.obs[q], e[b])
                active[q] = False
                learn[q] = False
                if sup[a] or sup[b] or not (ready[a] and ready[b]) or hold[a] or hold[b]:
                    S = st.mean[q]
                    S[0] = S[1] = 0.0
                    la = st.mean_acc[q]
                    for j in range(12):
                        la[j] = 0.0
                    st.mean_z[q] = NAN
                else:
                    active[q] = True
            if active[0] or active[1]:
                pp = self.vec + 4 * m
                for q in range(2):
                    if not active[q]:
                        continue
                    P = self.pm0 if q == 0 else self.pm1
                    # P φ: row i summed over j in order from 0.0 (MismatchBank.predict)
                    for i in range(m):
                        s = 0.0
                        for j in range(m):
                            s = s + P[i, j] * phi[q * m + j]
                        pp[q * m + i] = s
                    th = pairs[q]._theta
                    s = 0.0
                    for j in range(m):
                        s = s + phi[q * m + j] * pp[q * m + j]
                    quad[q] = s
                    s = 0.0
                    for j in range(m):
                        s = s + <double> th[j] * phi[q * m + j]
                    pred[q] = s
                    s = 0.0
                    for j in range(m):
                        s = s + <double> th[j] * dif[q * m + j]
                    pdif[q] = s
                for q in range(2):
                    if not active[q]:
                        continue
                    a = self.pa[q]
                    b = self.pb[q]
                    sw = self.sigma[a] / SQRT2
                    var = sw * sw + quad[q]
                    sd = sqrt(var)
                    v = 0.5 * (sa[q] + sb[q]) - pred[q]
                    z = v / sd
                    st.mean_z[q] = z
                    dz = (sa[q] - sb[q] - pdif[q]) / sd
                    S = st.mean[q]
                    la = st.mean_acc[q]
                    up = <double> S[0] + z - k
                    dn = <double> S[1] - z - k
                    up = up if up > 0.0 else 0.0
                    dn = dn if dn > 0.0 else 0.0
                    S[0] = up
                    S[1] = dn
                    xa = (z + 0.5 * dz) / SQRT2
                    xb = (z - 0.5 * dz) / SQRT2
                    for j in range(12):
                        acc[j] = la[j]
                    t = acc[0] + xa - ks
                    if t > 0.0:
                        acc[0], acc[1], acc[2] = t, acc[1] + xb, acc[2] + 1.0
                    else:
                        acc[0], acc[1], acc[2] = 0.0, 0.0, 0.0
                    t = acc[3] + xb - ks
                    if t > 0.0:
                        acc[3], acc[4], acc[5] = t, acc[4] + xa, acc[5] + 1.0
                    else:
                        acc[3], acc[4], acc[5] = 0.0, 0.0, 0.0
                    t = acc[6] - xa - ks
                    if t > 0.0:
                        acc[6], acc[7], acc[8] = t, acc[7] - xb, acc[8] + 1.0
                    else:
                        acc[6], acc[7], acc[8] = 0.0, 0.0, 0.0
                    t = acc[9] - xb - ks
                    if t > 0.0:
                        acc[9], acc[10], acc[11] = t, acc[10] - xa, acc[11] + 1.0
                    else:
                        acc[9], acc[10], acc[11] = 0.0, 0.0, 0.0
                    la[:] = [acc[0], acc[1], acc[2], acc[3], acc[4], acc[5],
                             acc[6], acc[7], acc[8], acc[9], acc[10], acc[11]]
                    h = self.mean_h[q]
                    calm = fabs(z) <= self.freeze and up <= 0.5 * h and dn <= 0.5 * h
                    if calm and self.cusum_check:
                        hc = 0.5 * self.cus_h[a]
                        cq = st.cusum[q]
                        calm = <double> cq[0] <= hc and <double> cq[1] <= hc
                    if calm and not (flagged[a] or flagged[b]):
                        learn[q] = True
                        lv[q] = v
                        lvar[q] = var
                    if up <= h and dn <= h:
                        continue
                    positive = up >= dn
                    d0 = 0 if positive else 6
                    jj = d0 if acc[d0] >= acc[d0 + 3] else d0 + 3
                    lead = a if jj == d0 else b
                    t_lead = acc[jj]
                    p_sum = acc[jj + 1]
                    n_exc = acc[jj + 2]
                    assert n_exc >= 1.0
                    root = sqrt(n_exc)
                    if p_sum >= self.attr_partner_sigma * root:
                        both = True
                    elif t_lead + n_exc * ks - p_sum >= self.attr_sigma * SQRT2 * root:
                        both = False
                    else:
                        continue
                    for jj in range(2):
                        if jj == 0:
                            i = a if both else lead
                        elif both:
                            i = b
                        else:
                            break
                        if not flagged[i]:
                            flagged[i] = True
                            reason[i] = 5
                            sl[i] = 1 if positive else -1
                            cus[i] = up if positive else dn
                # the identifiers' RLS updates (MismatchBank.learn, elementwise per entry)
                if learn[0] or learn[1]:
                    inv_lambda = pairs[0]._inv_lambda
                    trace0 = pairs[0]._trace0
                    kv = self.vec + 6 * m
                    for q in range(2):
                        if not learn[q]:
                            continue
                        P = self.pm0 if q == 0 else self.pm1
                        ident = pairs[q]
                        th = ident._theta
                        for i in range(m):
                            kv[i] = pp[q * m + i] / lvar[q]
                        ident._theta = [<double> th[i] + kv[i] * lv[q] for i in range(m)]
                        for i in range(m):
                            for j in range(m):
                                self.scr[i * m + j] = (P[i, j] - kv[i] * pp[q * m + j]) * inv_lambda
                        tr = 0.0
                        for i in range(m):
                            tr = tr + self.scr[i * m + i]
                        if tr > trace0:
                            cap = trace0 / tr
                            for i in range(m):
                                for j in range(m):
                                    P[i, j] = (self.scr[i * m + j] + self.scr[j * m + i]) * 0.5 * cap
                        else:
                            for i in range(m):
                                for j in range(m):
                                    P[i, j] = (self.scr[i * m + j] + self.scr[j * m + i]) * 0.5
                        ident.n_learned = ident.n_learned + 1

        R = self.reasons
        cdef unsigned char fl8[4]
        cdef long sl64[4]
        for i in range(4):
            fl8[i] = 1 if flagged[i] else 0
            sl64[i] = sl[i]
        any_flag = flagged[0] or flagged[1] or flagged[2] or flagged[3]
        return (
            _array4(J, sizeof(double), np.float64),
            _array4(fl8, 1, _BOOL),
            tuple([R[reason[i] - 1] if reason[i] else None for i in range(4)]),
            _array4(sl64, sizeof(long), _INT),
            any_flag,
            (bars[0], bars[1], bars[2], bars[3]) if any_flag else None,
            (stats[0], stats[1], stats[2], stats[3]) if any_flag else None,
            (cus[0], cus[1], cus[2], cus[3]) if any_flag else None,
        )


def _pow2(double x):
    """``pow(x, 2.0)`` compiled as the partner-sign test above writes it: it must equal
    Python's ``x ** 2`` (libm's ``pow``), which ``setup.py``'s ``-fno-builtin-pow`` ensures
    (``tests/test_fd_kernel.py``)."""
    return pow(x, 2.0)
