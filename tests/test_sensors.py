"""Sensor delays shift each channel by exactly its frames; noise is seeded; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from aircraft.errors import PlantError
from aircraft.faults import Fault, FaultSchedule
from aircraft.plant import PlantConfig
from aircraft.sensors import SensorConfig
from aircraft.signals import SENSOR_CHANNELS
from tests.plants import PLANT_KINDS, make

DELAYS = {"q": 0, "V": 1, "alpha": 3, "theta": 4, "h": 5, "nz": 7, "delta": 9}


def _measurement_row(m) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.array([m.q, m.V, m.alpha, m.theta, m.h, m.nz, *m.delta])


@pytest.mark.parametrize("kind", PLANT_KINDS)
def test_each_channel_is_delayed_by_exactly_its_frames(kind, linear_model) -> None:  # type: ignore[no-untyped-def]
    cfg = PlantConfig(duration_s=3.0, sensors=SensorConfig(delays_frames=DELAYS))
    plant = make(kind, cfg, linear_model, log_frames=True)
    trim = plant.command_deg
    rows = []
    for k in range(60):
        c = trim + (3.0 if 5 <= k < 25 else 0.0) * np.array([1, 1, -1, -1])
        rows.append((plant.frame, _measurement_row(plant.step(c).measurement)))
    log = np.array(plant.frame_log)
    cols = [DELAYS[c] for c in ("q", "V", "alpha", "theta", "h", "nz")] + [DELAYS["delta"]] * 4
    for frame, row in rows:
        now = frame + 4
        expected = [log[max(now - d, 0), j] for j, d in enumerate(cols)]
        np.testing.assert_array_equal(row, expected)
    # and the delay is real: with a delay, the measurement differs from the true value now
    assert not np.allclose(rows[10][1][6:], log[rows[10][0] + 4, 6:10])


@pytest.mark.parametrize("kind", PLANT_KINDS)
@pytest.mark.parametrize("delays", [{}, DELAYS, {"q": 2, "V": 6, "nz": 1, "delta": 0}])
def test_frames_no_measurement_reads_are_not_read_and_nothing_changes(  # type: ignore[no-untyped-def]
    kind, delays, linear_model
) -> None:
    # Without log_frames the plant reads only the frames a measurement will use; the noise
    # of the others is still drawn. Same measurements and truth as reading every frame.
    # Faults mid-step (the steps they fall in run frame by frame, the others in one go).
    sensors = SensorConfig(delays_frames=delays, noise_std={"q": 1e-3, "nz": 0.01}, seed=3)
    faults = FaultSchedule((Fault("ri", "stuck", 0.53), Fault("li", "stall_load", 0.21, t_end_s=1.31)))
    cfg = PlantConfig(duration_s=2.0, sensors=sensors, faults=faults)
    every, needed = make(kind, cfg, linear_model, log_frames=True), make(kind, cfg, linear_model)
    trim = every.command_deg
    for k in range(45):
        c = trim + (2.0 if 5 <= k < 20 else 0.0) * np.array([1, 1, -1, -1])
        a, b = every.step(c), needed.step(c)
        np.testing.assert_array_equal(_measurement_row(a.measurement), _measurement_row(b.measurement))
        for name in ("q", "V", "alpha", "theta", "h", "nz", "cas_kt", "phi", "beta", "aileron_deg"):
            assert getattr(a.truth, name) == getattr(b.truth, name)
        assert (a.truth.rudder_deg, a.truth.throttle) == (b.truth.rudder_deg, b.truth.throttle)
        for name in ("delta", "delta_rate", "lower_deg", "upper_deg"):
            np.testing.assert_array_equal(getattr(a.truth, name), getattr(b.truth, name))
        again = needed.truth()  # asked again at the same frame: equal, and arrays of its own
        for name in ("t", "q", "nz", "cas_kt", "phi", "beta", "aileron_deg", "rudder_deg", "throttle"):
            assert getattr(again, name) == getattr(b.truth, name)
        for name in ("delta", "delta_rate", "command", "lower_deg", "upper_deg"):
            np.testing.assert_array_equal(getattr(again, name), getattr(b.truth, name))
            assert getattr(again, name) is not getattr(b.truth, name)


def test_noise_is_seeded_and_has_the_requested_size(linear_model) -> None:  # type: ignore[no-untyped-def]
    def run(seed: int) -> np.ndarray:
        cfg = PlantConfig(
            duration_s=8.0, sensors=SensorConfig(noise_std={"nz": 0.01, "delta": 0.05}, seed=seed)
        )
        plant = make("linear", cfg, linear_model)
        clean = make("linear", PlantConfig(duration_s=8.0), linear_model)
        return np.array(
            [
                _measurement_row(plant.step(plant.command_deg).measurement)
                - _measurement_row(clean.step(clean.command_deg).measurement)
                for _ in range(200)
            ]
        )

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a[:, 5]) == pytest.approx(0.01, rel=0.2)
    assert np.std(a[:, 6:]) == pytest.approx(0.05, rel=0.2)
    assert np.all(a[:, :5] == 0)


def test_bad_sensor_settings_raise_naming_them() -> None:
    with pytest.raises(PlantError, match=r"delays_frames\['nz'\]"):
        SensorConfig(delays_frames={"nz": -1})
    with pytest.raises(PlantError, match="'pitch'"):
        SensorConfig(delays_frames={"pitch": 2})
    with pytest.raises(PlantError, match="frames"):
        SensorConfig(delays_frames={"q": 1.5})  # type: ignore[dict-item]
    assert set(SensorConfig().delays_frames) == set(SENSOR_CHANNELS)


def test_fast_signal_constructors_build_the_same_frozen_objects() -> None:
    """``measurement``/``true_state`` (the plants' per-step path) give objects equal to the
    dataclass constructors', with every declared field set, and still frozen."""
    import dataclasses

    from aircraft.signals import Measurement, PlantOutput, TrueState, measurement, plant_output, true_state

    d = np.array([1.0, 2.0, 3.0, 4.0])
    m_args = (0.04, 0.01, 670.0, 0.05, 0.04, 12500.0, 1.02, d)
    m = measurement(*m_args)
    assert m == Measurement(*m_args) and repr(m) == repr(Measurement(*m_args))
    vals = (
        0.04,
        0.01,
        670.0,
        0.05,
        0.04,
        12500.0,
        1.02,
        d,
        d * 0,
        d + 1,
        335.0,
        0.001,
        d - 9,
        d + 9,
        1e-3,
        0.2,
        -0.1,
        0.95,
    )
    s = true_state(*vals)
    ref = TrueState(*vals)
    assert set(vars(s)) == {f.name for f in dataclasses.fields(TrueState)}
    assert all(np.array_equal(getattr(s, k), getattr(ref, k)) for k in vars(ref))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.q = 0.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.nz = 0.0  # type: ignore[misc]
    o = plant_output(m, s)
    assert o == PlantOutput(m, s) and o.measurement is m and o.truth is s


def test_block_drawn_noise_is_the_per_frame_draw() -> None:
    """The bank draws its noise NOISE_BLOCK_FRAMES frames at a time (issue 10): every
    recorded and skipped frame's noise is bit for bit the one of a fresh generator drawing
    10 normals per frame, across several blocks."""
    from aircraft.sensors import NOISE_BLOCK_FRAMES, SensorBank

    std = {"q": 1e-3, "V": 0.1, "nz": 0.01, "delta": 0.02}
    cfg = SensorConfig(noise_std=std, seed=11)
    base = np.linspace(0.1, 1.0, 10)
    bank = SensorBank(cfg, base)
    ref = np.random.default_rng(11)
    sd = np.array([std.get(c, 0.0) for c in ("q", "V", "alpha", "theta", "h", "nz")] + [std["delta"]] * 4)
    np.testing.assert_array_equal(bank.last, base + sd * ref.standard_normal(10))
    for frame in range(1, 3 * NOISE_BLOCK_FRAMES + 7):
        reading = base + 1e-3 * frame
        z = ref.standard_normal(10)
        if frame % 4:
            bank.skip(frame)
        else:
            bank.record(frame, reading)
            np.testing.assert_array_equal(bank.last, reading + sd * z)


def test_skipping_runs_of_frames_is_skipping_them_one_by_one() -> None:
    """``SensorBank.skip_frames`` (the plant's fast path skips the unread frames of a step
    in one call) leaves the bank as per-frame ``skip`` does: same noise for every later
    frame, across block boundaries, and the skipped slots hold NaN."""
    from aircraft.sensors import NOISE_BLOCK_FRAMES, SensorBank

    cfg = SensorConfig(delays_frames={"q": 3, "nz": 7}, noise_std={"q": 1e-3, "nz": 0.01}, seed=5)
    base = np.linspace(0.1, 1.0, 10)
    one, runs = SensorBank(cfg, base), SensorBank(cfg, base)
    rng = np.random.default_rng(0)
    frame = 0
    while frame < 2 * NOISE_BLOCK_FRAMES + 20:
        n = int(rng.integers(1, 9))
        for f in range(frame + 1, frame + n + 1):
            one.skip(f)
        runs.skip_frames(frame + 1, n)
        frame += n + 1
        reading = base + 1e-3 * frame
        one.record(frame, reading)
        runs.record(frame, reading)
        np.testing.assert_array_equal(one.last, runs.last)
        np.testing.assert_array_equal(one._buffer, runs._buffer)  # NaN where skipped
        np.testing.assert_array_equal(_measurement_row(one.measure(0.0)), _measurement_row(runs.measure(0.0)))
    with pytest.raises(PlantError, match="skipped after"):
        runs.skip_frames(frame + 2, 2)
