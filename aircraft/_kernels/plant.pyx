# cython: language_level=3
"""Compiled fast path of ``JSBSimPlant.step`` (issue 10): one call per controller period.

The Python reference is :meth:`aircraft.plant.Plant.step`'s fast path (no fault due in the
step, no frame log): hold the four commands, run each segment of frames
(``Plant._segments``), skip the unread frames' sensor slots, read the plant, record the
noisy reading, check divergence, then the delayed measurement
(:meth:`aircraft.sensors.SensorBank.measure`) and the truth
(:meth:`aircraft.plant.Plant.truth`). This class does the same, in the same order, with the
same IEEE-754 operations (the noisy reading is ``reading + std * z`` per channel, as the
numpy expression ``reading + self._std * z`` computes it elementwise), so the outputs are
the same bits (``tests/test_plant_kernel.py``).

It never imports JSBSim: it is handed the plant's bound node accessors and ``fdm.run``.
It holds no state of its own between calls: the sensor bank's delay line, noise block,
block row, frame and last reading stay in the :class:`~aircraft.sensors.SensorBank`
(written in place / as attributes), so the bank stays inspectable and copyable and the
Python path can take over at any step (a step with a fault due runs in Python).
"""

SOURCE_SHA256 = KERNEL_SOURCE_SHA256
"""The SHA-256 of this file when it was built (setup.py; the loader's stale-build check)."""

from cpython.buffer cimport (
    PyBUF_FORMAT,
    PyBUF_STRIDES,
    PyBUF_WRITABLE,
    PyBuffer_Release,
    PyObject_GetBuffer,
)
from libc.math cimport NAN, isfinite
from libc.string cimport memcpy

from aircraft._kernels import KernelLimitError

FILLED = (
    ("Measurement", ("t", "q", "V", "alpha", "theta", "h", "nz", "delta")),
    (
        "TrueState",
        (
            "t", "q", "V", "alpha", "theta", "h", "nz", "delta", "delta_rate", "command",
            "cas_kt", "phi", "lower_deg", "upper_deg", "beta", "aileron_deg", "rudder_deg",
            "throttle",
        ),
    ),
    ("PlantOutput", ("measurement", "truth")),
)
"""The fields :meth:`JSBSimStep.output_step` sets in each output object's instance dict, in
order, per class of :mod:`aircraft.signals` (review B9: they must be the dataclass's)."""


def _fields_differ(classes):
    """Why the dataclasses ``classes`` (name -> class) do not have exactly the fields of
    :data:`FILLED`, in order, or None."""
    import dataclasses

    for name, filled in FILLED:
        have = tuple(f.name for f in dataclasses.fields(classes[name]))
        if have != filled:
            return f"{name} has the fields {have}, the kernel fills {filled}"
    return None


def self_check():
    """Why this kernel cannot build the outputs of this process's :mod:`aircraft.signals`
    (a dataclass gained, lost or reordered a field the kernel sets by hand), or None. The
    loader calls it once, at load (a reason: the Python step runs, recorded as such)."""
    from aircraft import signals

    return _fields_differ({name: getattr(signals, name) for name, _ in FILLED})


cdef enum:
    NCOL = 10  # sensor columns
    NEXTRA = 10  # truth extras read at a step's last frame
    MAXSEG = 16  # frame segments per step
    MAXDEPTH = 4096  # delay-line depth [frames]


cdef class JSBSimStep:
    """One plant's compiled step (see the module docstring).

    Args:
        setters: the four ``cmd-deg`` nodes' bound ``set_double_value``, in SURFACES order.
        run: ``fdm.run``.
        getters: the 20 bound ``get_double_value`` of ``JSBSimPlant._all_nodes`` (the 10
            reading nodes, then the 10 extras: 4 rates, CAS, phi, aileron, rudder,
            throttle, beta).
        bank: the plant's SensorBank (its ``_buffer`` is written in place).
        segments: ``Plant._segments`` (frames per run; a reading after each).
        block_frames: rows of a noise block (``NOISE_BLOCK_FRAMES``).
        empty: ``numpy.empty`` (the kernel makes its float64 arrays with it).
    """

    cdef tuple _setters, _getters
    cdef object _run, _bank, _empty, _block_obj, _buffer_obj
    cdef object _new, _Measurement, _TrueState, _PlantOutput
    cdef long _n_frames, _frames_per_step
    cdef double _frame_dt
    cdef int _nseg, _depth, _block_frames, _blk_rows, _row
    cdef int _seg[MAXSEG]
    cdef long _delay[NCOL]
    cdef double _std[NCOL]
    cdef bint _noise, _have_block, _have_buffer
    cdef Py_buffer _block_view, _buffer_view
    cdef double* _blk
    cdef double* _buf

    def __cinit__(self):
        self._have_block = False
        self._have_buffer = False

    def __init__(self, setters, run, getters, bank, segments, int block_frames, empty):
        cdef int i
        self._setters = tuple(setters)
        self._getters = tuple(getters)
        if len(self._setters) != 4 or len(self._getters) != NCOL + NEXTRA:
            raise ValueError("JSBSimStep needs 4 setters and 20 getters")
        self._run = run
        self._bank = bank
        self._empty = empty
        segs = tuple(segments)
        if not 1 <= len(segs) <= MAXSEG:
            raise KernelLimitError(f"JSBSimStep: 1 to {MAXSEG} segments, got {segs!r}")
        self._nseg = len(segs)
        for i in range(self._nseg):
            self._seg[i] = segs[i]
            if self._seg[i] < 1:
                raise ValueError(f"JSBSimStep: segments must be >= 1 frame, got {segs!r}")
        delay = bank._delay.tolist()
        std = bank._std.tolist()
        if len(delay) != NCOL or len(std) != NCOL:
            raise ValueError("JSBSimStep: the sensor bank must have 10 columns")
        for i in range(NCOL):
            self._delay[i] = delay[i]
            self._std[i] = std[i]
        self._noise = bool(bank._noise)
        self._depth = bank._depth
        if not 1 <= self._depth <= MAXDEPTH:
            raise KernelLimitError(f"JSBSimStep: delay line depth {self._depth} outside [1, {MAXDEPTH}]")
        self._block_frames = block_frames
        self._buffer_obj = bank._buffer
        PyObject_GetBuffer(self._buffer_obj, &self._buffer_view, PyBUF_WRITABLE)
        self._have_buffer = True
        if self._buffer_view.len != self._depth * NCOL * 8:
            raise ValueError("JSBSimStep: the sensor buffer must be (depth, 10) float64")
        self._buf = <double*>self._buffer_view.buf
        self._block_obj = None
        self._new = None

    def bind(self, long n_frames, long frames_per_step, double frame_dt, measurement_cls,
             true_state_cls, plant_output_cls):
        """Let :meth:`output_step` run the plant's whole step: its end of run (frames),
        frames per step, frame length [s] and the output classes of
        :mod:`aircraft.signals` (built as its ``measurement``/``true_state``/
        ``plant_output`` build them: fields set in the instance dict, in field order).
        The plant itself is an argument of :meth:`output_step` (no reference cycle
        plant -> kernel -> plant: a campaign worker's plants, each holding a JSBSim
        instance, are freed when their run ends, not at the next full GC)."""
        reason = _fields_differ(
            {"Measurement": measurement_cls, "TrueState": true_state_cls, "PlantOutput": plant_output_cls}
        )
        if reason is not None:  # (once per plant: the caller runs the Python step)
            raise KernelLimitError(f"JSBSimStep: {reason}")
        self._n_frames = n_frames
        self._frames_per_step = frames_per_step
        self._frame_dt = frame_dt
        self._new = object.__new__
        self._Measurement = measurement_cls
        self._TrueState = true_state_cls
        self._PlantOutput = plant_output_cls

    def __dealloc__(self):
        if self._have_block:
            PyBuffer_Release(&self._block_view)
        if self._have_buffer:
            PyBuffer_Release(&self._buffer_view)

    def __reduce__(self):
        raise TypeError(
            "JSBSimStep holds a live JSBSim instance's bound methods and cannot be pickled "
            "or copied (nor can the JSBSimPlant that owns it)"
        )

    cdef int _take_block(self, object blk) except -1:
        if self._have_block:
            PyBuffer_Release(&self._block_view)
            self._have_block = False
        PyObject_GetBuffer(blk, &self._block_view, 0)
        self._have_block = True
        self._block_obj = blk
        self._blk = <double*>self._block_view.buf
        self._blk_rows = <int>(self._block_view.len // (NCOL * 8))
        return 0

    cdef int _next_row(self) except -1:
        # = SensorBank._next_noise: a new block when this one is used up
        cdef int r = self._row
        if r == self._blk_rows:
            blk = self._bank._rng.standard_normal((self._block_frames, NCOL))
            self._bank._block = blk
            self._take_block(blk)
            r = 0
        self._row = r + 1
        return r

    cdef object _array(self, double* src, int n):
        cdef object a = self._empty(n)
        cdef Py_buffer v
        PyObject_GetBuffer(a, &v, PyBUF_WRITABLE)
        memcpy(v.buf, src, n * 8)
        PyBuffer_Release(&v)
        return a

    def step(self, list command, long frame):
        """The fast step from ``frame`` with ``command`` (4 Python floats).

        Returns:
            ``None`` if a command is not finite (nothing done: the Python path raises);
            ``(code, frame, reading, extras)`` on an error after which the run is over,
            the sensor bank left as the Python step leaves it (review B5): code 1, JSBSim
            stopped after ``frame`` frames (``reading``: the true reading this step took
            before, None if none; ``extras`` None); code 2, the reading of ``frame``
            diverged (``reading``: it; ``extras``: the 10 extra nodes' values then, as
            ``JSBSimPlant._reading_and_extras`` reads them with it);
            else ``(frame, reading, m_q, m_V, m_alpha, m_theta, m_h, m_nz,
            m_delta, positions, rates, cas, phi, beta, aileron, rudder, throttle,
            q, V, alpha, theta, h, nz)`` (``reading``: the true reading of the last frame;
            its noisy version is set as ``bank.last``).
        """
        cdef int i, s, c, n, row, k_i, src
        cdef long k, d
        cdef double x
        cdef double v[NCOL + NEXTRA]
        cdef double noisy[NCOL]
        cdef double m[NCOL]
        cdef double* slot
        cdef object bank = self._bank
        cdef tuple setters = self._setters
        cdef tuple getters = self._getters
        cdef object run = self._run
        if len(command) != 4:
            return None
        for i in range(4):
            if not isfinite(<double>command[i]):
                return None
        for i in range(4):
            setters[i](command[i])
        if self._noise:
            blk = bank._block
            if blk is not self._block_obj:
                self._take_block(blk)
            self._row = bank._block_row
        k = frame
        for s in range(self._nseg):
            n = self._seg[s]
            for i in range(n):
                if not run():
                    bank._frame = k  # the last frame recorded or skipped
                    if self._noise:
                        bank._block_row = self._row
                    if s == 0:  # no reading in this step
                        return (1, k + i, None, None)
                    bank.last = self._array(noisy, NCOL)  # (SensorBank.record's, each reading)
                    return (1, k + i, self._array(v, NCOL), None)
            # the n - 1 unread frames: their noise drawn, their slots NaN (SensorBank.skip_frames)
            for i in range(1, n):
                if self._noise:
                    self._next_row()
                slot = self._buf + ((k + i) % self._depth) * NCOL
                for c in range(NCOL):
                    slot[c] = NAN
            k += n
            # the reading of frame k (Plant._take_reading; the extras only at the step's end)
            if s == self._nseg - 1:
                for i in range(NCOL + NEXTRA):
                    v[i] = getters[i]()
            else:
                for i in range(NCOL):
                    v[i] = getters[i]()
            if self._noise:
                row = self._next_row()
                for c in range(NCOL):
                    noisy[c] = v[c] + self._std[c] * self._blk[row * NCOL + c]
            else:
                for c in range(NCOL):
                    noisy[c] = v[c]
            slot = self._buf + (k % self._depth) * NCOL
            for c in range(NCOL):
                slot[c] = noisy[c]
            for c in range(NCOL):
                if not isfinite(noisy[c]):
                    bank._frame = k
                    bank.last = self._array(noisy, NCOL)
                    if self._noise:
                        bank._block_row = self._row
                    if s != self._nseg - 1:  # (not read with this reading: nothing ran since)
                        for i in range(NCOL, NCOL + NEXTRA):
                            v[i] = getters[i]()
                    return (2, k, self._array(v, NCOL), [v[i] for i in range(NCOL, NCOL + NEXTRA)])
        bank._frame = k
        bank.last = self._array(noisy, NCOL)
        if self._noise:
            bank._block_row = self._row
        # the measurement at frame k (SensorBank.measure): channel c reads frame k - delay
        for c in range(NCOL):
            d = k - self._delay[c]
            if d < 0:
                d = 0
            src = <int>(d % self._depth)
            m[c] = self._buf[src * NCOL + c]
        return (
            k,
            self._array(v, NCOL),
            m[0], m[1], m[2], m[3], m[4], m[5],
            self._array(m + 6, 4),
            self._array(v + 6, 4),
            self._array(v + NCOL, 4),
            v[14], v[15], v[19], v[16], v[17], v[18],
            v[0], v[1], v[2], v[3], v[4], v[5],
        )

    def output_step(self, plant, command):
        """``plant.step(command)`` (``plant``: the JSBSimPlant owning this kernel) when its fast path applies: no fault
        due in the step, a 1-D buffer of 4 float64 (a numpy array), the sensor bank at the
        plant's frame, the run not over, every command finite. Returns the step's
        ``PlantOutput``; None having done nothing (the caller runs ``Plant.step``, which
        raises the errors); or, if JSBSim stopped or the state diverged mid-step,
        :meth:`step`'s ``(code, frame, reading, extras)`` with the plant's frame set (the
        caller sets the rest of the plant's state as the Python step leaves it, and raises).
        """
        cdef Py_buffer view
        cdef double c[4]
        cdef int i
        cdef long frame
        cdef char* fmt
        cdef dict d
        if self._new is None:
            raise RuntimeError("JSBSimStep.output_step before bind()")
        try:
            PyObject_GetBuffer(command, &view, PyBUF_FORMAT | PyBUF_STRIDES)
        except (TypeError, BufferError, ValueError):
            return None  # no float64 buffer (a list, say): Plant.step converts it
        try:
            fmt = view.format
            if (
                view.ndim != 1
                or view.shape[0] != 4
                or view.itemsize != 8
                or fmt == NULL
                or not (fmt[0] == 100 and fmt[1] == 0)  # "d": native float64
            ):
                return None
            for i in range(4):
                c[i] = (<double*>((<char*>view.buf) + i * view.strides[0]))[0]
        finally:
            PyBuffer_Release(&view)
        frame = plant.frame
        if frame + self._frames_per_step > self._n_frames:
            return None
        pending = plant.injector._pending
        if pending and pending[0][0] <= frame + self._frames_per_step - 1:
            return None
        if self._bank._frame != frame:
            return None
        for i in range(4):
            if not isfinite(c[i]):
                return None
        out = self.step([c[0], c[1], c[2], c[3]], frame)
        plant.command_deg = self._array(c, 4)
        if len(out) == 4:
            plant.frame = out[1]
            return out
        k = out[0]
        plant.frame = k
        plant._last_reading = out[1]
        plant._last_extras = None  # consumed by the output below, as Plant.output() would
        plant._last_reading_frame = k
        t = k * self._frame_dt
        m = self._new(self._Measurement)
        d = m.__dict__
        d["t"] = t
        d["q"] = out[2]
        d["V"] = out[3]
        d["alpha"] = out[4]
        d["theta"] = out[5]
        d["h"] = out[6]
        d["nz"] = out[7]
        d["delta"] = out[8]
        inj = plant.injector
        tr = self._new(self._TrueState)
        d = tr.__dict__
        d["t"] = t
        d["q"] = out[17]
        d["V"] = out[18]
        d["alpha"] = out[19]
        d["theta"] = out[20]
        d["h"] = out[21]
        d["nz"] = out[22]
        d["delta"] = out[9]
        d["delta_rate"] = out[10]
        d["command"] = self._array(c, 4)
        d["cas_kt"] = out[11]
        d["phi"] = out[12]
        d["lower_deg"] = inj.lower.copy()
        d["upper_deg"] = inj.upper.copy()
        d["beta"] = out[13]
        d["aileron_deg"] = out[14]
        d["rudder_deg"] = out[15]
        d["throttle"] = out[16]
        o = self._new(self._PlantOutput)
        d = o.__dict__
        d["measurement"] = m
        d["truth"] = tr
        return o
