"""The compiled plant step (``aircraft/_kernels/plant.pyx``) gives the Python path's bits.

Two JSBSim plants of the same configuration step side by side with the same commands, one
through the kernel and one with it switched off (``plant._kernel = None``: the Python
reference, :meth:`aircraft.plant.Plant.step`): every output field, the sensor bank's whole
state and the plant's own state must be bitwise equal after every step. Covered: sensor
noise across noise-block refills, several delay patterns (one and several frame segments
a step), faults mid-run (their steps run in Python, the kernel takes over again), random
commands with saturation, a copy of the bank mid-run, the errors (non-finite command, past
the end of the run) and an unpicklable kernel.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from aircraft import jsbsim_plant
from aircraft.errors import PlantError
from aircraft.faults import Fault, FaultSchedule
from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.plant import PlantConfig
from aircraft.sensors import NOISE_BLOCK_FRAMES, SensorConfig

pytestmark = pytest.mark.skipif(jsbsim_plant._K is None, reason="the plant kernel is not built")

_MEAS = ("t", "q", "V", "alpha", "theta", "h", "nz", "delta")
_TRUTH = (
    "t",
    "q",
    "V",
    "alpha",
    "theta",
    "h",
    "nz",
    "delta",
    "delta_rate",
    "command",
    "cas_kt",
    "phi",
    "lower_deg",
    "upper_deg",
    "beta",
    "aileron_deg",
    "rudder_deg",
    "throttle",
)


def _bits(x: object) -> bytes:
    a = np.asarray(x, dtype=np.float64)
    return a.tobytes() + repr(a.shape).encode()


def _same_bank(a: object, b: object) -> None:
    for name in ("_frame", "_block_row"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("_buffer", "_block", "last"):
        assert _bits(getattr(a, name)) == _bits(getattr(b, name)), name  # NaN slots included


def _same_output(a: object, b: object) -> None:
    for name in _MEAS:
        assert _bits(getattr(a.measurement, name)) == _bits(getattr(b.measurement, name)), name  # type: ignore[attr-defined]
    for name in _TRUTH:
        assert _bits(getattr(a.truth, name)) == _bits(getattr(b.truth, name)), name  # type: ignore[attr-defined]


def _pair(cfg: PlantConfig) -> tuple[JSBSimPlant, JSBSimPlant]:
    fast, ref = JSBSimPlant(cfg), JSBSimPlant(cfg)
    assert fast._kernel is not None
    ref._kernel = None  # the Python reference
    return fast, ref


def _commands(trim: np.ndarray, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        c = trim + (3.0 if 5 <= k < 25 else 0.0) * np.array([1.0, 1.0, -1.0, -1.0])
        if k % 7 == 3:  # random moves, some far past the travel (the actuators saturate)
            c = trim + rng.normal(0.0, 15.0, 4)
        out.append(c)
    return out


_DELAYS = [
    {},
    {"q": 0, "V": 1, "alpha": 3, "theta": 4, "h": 5, "nz": 7, "delta": 9},
    {"q": 2, "V": 6, "nz": 1, "delta": 0},
]


@pytest.mark.parametrize("delays", _DELAYS)
def test_kernel_step_equals_the_python_step_bit_for_bit(delays: dict[str, int]) -> None:
    sensors = SensorConfig(delays_frames=delays, noise_std={"q": 1e-3, "nz": 0.01, "delta": 0.05}, seed=3)
    faults = FaultSchedule((Fault("ri", "stuck", 0.53), Fault("li", "stall_load", 0.21, t_end_s=1.31)))
    cfg = PlantConfig(duration_s=3.0, sensors=sensors, faults=faults, turbulence="light", turbulence_seed=5)
    fast, ref = _pair(cfg)
    # 74 steps x 4 frames: more than one noise block of NOISE_BLOCK_FRAMES frames
    assert NOISE_BLOCK_FRAMES < 74 * 4
    for k, c in enumerate(_commands(fast.command_deg, 74, seed=1)):
        a, b = fast.step(c), ref.step(c)
        _same_output(a, b)
        _same_bank(fast.sensors, ref.sensors)
        assert fast.frame == ref.frame and _bits(fast.command_deg) == _bits(ref.command_deg)
        assert _bits(fast._last_reading) == _bits(ref._last_reading)
        if k == 30:  # a copy of the bank mid-run is the Python bank's state
            _same_bank(copy.deepcopy(fast.sensors), ref.sensors)
            _same_bank(pickle.loads(pickle.dumps(fast.sensors)), ref.sensors)
    assert [e.kind for e in fast.fault_events] == [e.kind for e in ref.fault_events]
    # truth() asked again at the same frame reads the nodes anew on both
    _same_output(fast.output(), ref.output())


def test_kernel_without_noise_or_faults_and_the_end_of_the_run() -> None:
    fast, ref = _pair(PlantConfig(duration_s=0.4))
    for c in _commands(fast.command_deg, 10, seed=2):
        _same_output(fast.step(c), ref.step(c))
        _same_bank(fast.sensors, ref.sensors)
    for p in (fast, ref):
        with pytest.raises(PlantError, match="step past the end"):
            p.step(p.command_deg)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_is_refused_as_in_python(bad: float) -> None:
    fast, ref = _pair(PlantConfig(duration_s=1.0, sensors=SensorConfig(noise_std={"q": 1e-3}, seed=1)))
    fast.step(fast.command_deg)
    ref.step(ref.command_deg)
    c = fast.command_deg.copy()
    c[2] = bad
    for p in (fast, ref):
        with pytest.raises(PlantError, match="4 finite deflections"):
            p.step(c)
    _same_bank(fast.sensors, ref.sensors)  # nothing happened
    assert fast.frame == ref.frame == 4
    # a strided float64 view runs in the kernel; a list, float32 or a read-only array are
    # accepted as Plant.step accepts them: the same outputs either way
    base = np.repeat(fast.command_deg, 2)[::2]
    ro = fast.command_deg.copy()
    ro.flags.writeable = False
    for c in (base, list(base), base.astype(np.float32), ro):
        _same_output(fast.step(c), ref.step(c))  # type: ignore[arg-type]
        _same_bank(fast.sensors, ref.sensors)
    with pytest.raises(PlantError, match="4 finite deflections"):
        fast.step(np.zeros(3))


def test_the_kernel_is_not_picklable() -> None:
    fast, _ = _pair(PlantConfig(duration_s=0.2))
    with pytest.raises(TypeError, match="cannot be pickled"):
        pickle.dumps(fast._kernel)
    with pytest.raises(TypeError, match="cannot be pickled"):
        copy.deepcopy(fast._kernel)


def test_a_kernel_plant_is_freed_without_the_cycle_collector() -> None:
    """The kernel holds no reference to its plant (no cycle): a campaign worker's plant,
    with its JSBSim instance, goes when its run ends, not at the next full collection."""
    import gc
    import weakref

    plant = JSBSimPlant(PlantConfig(duration_s=0.2))
    plant.step(plant.command_deg)
    ref = weakref.ref(plant)
    gc.disable()
    try:
        del plant
        assert ref() is None
    finally:
        gc.enable()


# --- review B5: JSBSim stopping or the state diverging mid-step ---------------------------


class _Trip:
    """``fdm.run`` that returns False (JSBSim stopped) from its ``stop``-th call on, and
    the count of calls made (for :class:`_Node`)."""

    def __init__(self, run: object, stop: int | None) -> None:
        self.run, self.stop, self.calls = run, stop, 0

    def __call__(self) -> bool:
        if self.stop is not None and self.calls >= self.stop:
            return False
        self.calls += 1
        return bool(self.run())  # type: ignore[operator]


class _Node:
    """A node whose reading is NaN once ``trip`` has made ``poison`` runs (divergence)."""

    def __init__(self, node: object, trip: _Trip, poison: int | None) -> None:
        self.node, self.trip, self.poison = node, trip, poison

    def get_double_value(self) -> float:
        if self.poison is not None and self.trip.calls >= self.poison:
            return float("nan")
        return float(self.node.get_double_value())  # type: ignore[attr-defined]


def _rig(plant: JSBSimPlant, stop: int | None, poison: int | None) -> None:
    """Route ``plant``'s runs and its q node (both paths') through a trip."""
    trip = _Trip(plant._fdm_run, stop)
    plant._fdm_run = trip
    nodes = list(plant._all_nodes)
    nodes[0] = _Node(nodes[0], trip, poison)
    plant._all_nodes = nodes
    if plant._kernel is not None:
        from aircraft.signals import Measurement, PlantOutput, TrueState

        k = jsbsim_plant._K.JSBSimStep(  # type: ignore[union-attr]
            [n.set_double_value for n in plant.aircraft._cmd_nodes],
            trip,
            [n.get_double_value for n in nodes],
            plant.sensors,
            plant._segments,
            NOISE_BLOCK_FRAMES,
            np.empty,
        )
        k.bind(plant._n_frames, 4, 0.01, Measurement, TrueState, PlantOutput)
        plant._kernel = k


def _extras_bits(e: object) -> object:
    return None if e is None else tuple(None if x is None else _bits(x) for x in e)  # type: ignore[attr-defined]


@pytest.mark.parametrize("delays", [_DELAYS[0], _DELAYS[1]])
@pytest.mark.parametrize("kind", ["stop", "diverge"])
@pytest.mark.parametrize("at", [0, 1, 2, 3])
def test_a_run_that_ends_mid_step_leaves_the_same_state_on_both_paths(
    delays: dict[str, int], kind: str, at: int
) -> None:
    """JSBSim stops (``fdm.run`` False) before the ``at``-th frame of the 6th step, or the
    reading after its ``at + 1``-th frame is NaN: both paths raise the same error and leave
    the same plant: frame, command, last reading (with its frame and extras), the sensor
    bank's whole state, and what ``output()`` then says."""
    sensors = SensorConfig(delays_frames=delays, noise_std={"q": 1e-3, "nz": 0.01, "delta": 0.05}, seed=3)
    fast, ref = _pair(PlantConfig(duration_s=1.0, sensors=sensors))
    n = 5 * 4 + at
    for p in (fast, ref):
        _rig(p, n if kind == "stop" else None, None if kind == "stop" else n + 1)
    cmds = _commands(fast.command_deg, 6, seed=4)
    for c in cmds[:5]:
        _same_output(fast.step(c), ref.step(c))
    match = "JSBSim stopped" if kind == "stop" else "diverged"
    for p in (fast, ref):
        with pytest.raises(PlantError, match=match):
            p.step(cmds[5])
    assert fast.frame == ref.frame
    if kind == "stop":
        assert fast.frame == n  # the frames JSBSim ran
    assert _bits(fast.command_deg) == _bits(ref.command_deg)
    assert _bits(fast._last_reading) == _bits(ref._last_reading)
    assert fast._last_reading_frame == ref._last_reading_frame
    assert _extras_bits(fast._last_extras) == _extras_bits(ref._last_extras)
    _same_bank(fast.sensors, ref.sensors)
    _same_output(fast.output(), ref.output())


def test_a_new_output_field_runs_the_python_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """Review B9: output classes with a field the kernel does not fill are refused at the
    plant's construction (``bind``), and the plant runs its Python step."""
    import dataclasses

    from aircraft import signals

    @dataclasses.dataclass(frozen=True)
    class Wider(signals.TrueState):
        gamma: float = 0.0

    monkeypatch.setattr(jsbsim_plant, "TrueState", Wider)
    assert JSBSimPlant(PlantConfig(duration_s=0.2))._kernel is None


def test_kernel_built_outputs_carry_exactly_the_dataclass_fields() -> None:
    """Review B9: the kernel's ``Measurement`` / ``TrueState`` / ``PlantOutput`` (built in
    their instance dicts by hand) have exactly the dataclass's fields, in order, and values
    of the Python-built objects' types (arrays: dtype and shape)."""
    import dataclasses

    fast, ref = _pair(PlantConfig(duration_s=0.2, sensors=SensorConfig(noise_std={"q": 1e-3}, seed=1)))
    a, b = fast.step(fast.command_deg), ref.step(ref.command_deg)
    for x, y in ((a, b), (a.measurement, b.measurement), (a.truth, b.truth)):
        names = [f.name for f in dataclasses.fields(type(y))]
        assert type(x) is type(y)
        assert list(vars(x)) == names == list(vars(y)), type(y).__name__
        for name in names:
            u, v = getattr(x, name), getattr(y, name)
            assert type(u) is type(v), name
            if isinstance(v, np.ndarray):
                assert (u.dtype, u.shape) == (v.dtype, v.shape), name
