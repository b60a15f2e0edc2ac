"""Tests of the simulated plant: amplifier, dynamics, sensor, open-loop response.

Run with ``PYTHONPATH=src/dea_plant_sim python -m pytest test/dea_plant_sim``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from dea_plant_sim.model import (
    POSITION_INDEX,
    STATE_SIZE,
    VELOCITY_INDEX,
    DeaModelParams,
    quasi_static_displacement,
)
from dea_plant_sim.plant import DeaPlant, simulate_open_loop
from dea_plant_sim.sensor import LK_H085_REPEATABILITY, LaserSensor

DT = 1e-3
SI = DeaModelParams().to_si()


def _run(plant: DeaPlant, commands: list[float]) -> NDArray[np.float64]:
    out = []
    for command in commands:
        plant.step(command, DT)
        out.append(plant.state)
    return np.array(out)


# --- construction ------------------------------------------------------------


def test_starts_at_rest_at_zero() -> None:
    """A new plant is at rest at x = 0, t = 0, with no command applied yet."""
    plant = DeaPlant()
    np.testing.assert_array_equal(plant.state, np.zeros(STATE_SIZE))
    assert plant.time == 0.0
    assert plant.position == 0.0
    assert plant.velocity == 0.0
    assert plant.applied_voltage == 0.0
    assert plant.rejected_commands == 0
    assert plant.measure() == 0.0


def test_state_property_is_a_copy() -> None:
    """Mutating the returned state does not change the plant."""
    plant = DeaPlant()
    state = plant.state
    state[POSITION_INDEX] = 1.0
    assert plant.position == 0.0


@pytest.mark.parametrize(
    ("low", "high"),
    [
        (-1.0, 4000.0),
        (4000.0, 4000.0),
        (5000.0, 4000.0),
        (math.nan, 4000.0),
        (0.0, math.inf),
    ],
)
def test_rejects_bad_voltage_limits(low: float, high: float) -> None:
    """Voltage limits must be finite with 0 <= min_voltage < max_voltage."""
    with pytest.raises(ValueError, match="voltage limits"):
        DeaPlant(min_voltage=low, max_voltage=high)


def test_rejects_invalid_model_params_and_substeps() -> None:
    """Invalid Table-1 style params and substeps < 1 are refused at construction."""
    with pytest.raises(ValueError, match=r"\bk2\b"):
        DeaPlant(DeaModelParams(k2=-1.0))
    with pytest.raises(ValueError, match="substeps"):
        DeaPlant(substeps=0)


# --- amplifier and command handling -------------------------------------------


def test_amplifier_clips_commands_to_its_range() -> None:
    """Commands above/below the limits are applied as max/min voltage."""
    clipped = DeaPlant()
    direct = DeaPlant()
    clipped.step(10_000.0, DT)
    direct.step(4000.0, DT)
    assert clipped.applied_voltage == 4000.0
    np.testing.assert_array_equal(clipped.state, direct.state)
    clipped.step(-500.0, DT)
    direct.step(0.0, DT)
    assert clipped.applied_voltage == 0.0
    np.testing.assert_array_equal(clipped.state, direct.state)


def test_amplifier_limits_are_configurable() -> None:
    """A plant built with [100, 2000] V clips to that range."""
    plant = DeaPlant(min_voltage=100.0, max_voltage=2000.0)
    assert plant.applied_voltage == 100.0
    plant.step(3000.0, DT)
    assert plant.applied_voltage == 2000.0
    plant.step(0.0, DT)
    assert plant.applied_voltage == 100.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_is_counted_and_applied_as_zero_volts(bad: float) -> None:
    """NaN/inf commands count as rejected and drive the plant exactly like 0 V."""
    plant = DeaPlant()
    reference = DeaPlant()
    _run(plant, [3000.0] * 50)
    _run(reference, [3000.0] * 50)
    plant.step(bad, DT)
    reference.step(0.0, DT)
    assert plant.rejected_commands == 1
    assert plant.applied_voltage == 0.0
    np.testing.assert_array_equal(plant.state, reference.state)
    plant.step(bad, DT)
    plant.step(1000.0, DT)
    assert plant.rejected_commands == 2
    assert plant.applied_voltage == 1000.0
    plant.reset()
    assert plant.rejected_commands == 0


@pytest.mark.parametrize("dt", [0.0, -DT, math.nan])
def test_bad_dt_raises_and_changes_nothing(dt: float) -> None:
    """An invalid dt raises ValueError and leaves state, time and counters alone."""
    plant = DeaPlant()
    plant.step(2000.0, DT)
    before = (plant.state, plant.time, plant.applied_voltage)
    with pytest.raises(ValueError, match="dt"):
        plant.step(math.nan, dt)
    np.testing.assert_array_equal(plant.state, before[0])
    assert (plant.time, plant.applied_voltage) == before[1:]
    assert plant.rejected_commands == 0


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_pull_in_beyond_the_default_limit_is_reported_not_silent() -> None:
    """With the limit raised to 20 kV (pull-in ~9.8 kV) the state runs away.

    The plant raises RuntimeError instead of returning NaN/inf positions.
    """
    plant = DeaPlant(max_voltage=20_000.0)

    def drive_for_100_s() -> None:
        for _ in range(100_000):
            plant.step(20_000.0, DT)

    with pytest.raises(RuntimeError, match="non-finite"):
        drive_for_100_s()
    assert math.isfinite(plant.position)  # the last finite state is kept


def test_time_and_velocity_track_the_steps() -> None:
    """Time advances by dt per step; velocity is the state's x' entry."""
    plant = DeaPlant()
    _run(plant, [4000.0] * 10)
    assert plant.time == pytest.approx(10 * DT)
    assert plant.velocity == plant.state[VELOCITY_INDEX]
    assert plant.velocity > 0.0


def test_constant_voltage_settles_near_the_quasi_static_stroke() -> None:
    """After 20 s at 3 kV the position is within 1 % of x_qs (creep still 0.3 %)."""
    positions = simulate_open_loop(np.full(20_000, 3000.0), DT)
    x_qs = quasi_static_displacement(3000.0, SI)
    assert positions[-1] == pytest.approx(x_qs, rel=1e-2)
    assert positions[-1] < x_qs  # the 106 s branch is still relaxing: creep


def test_simulate_open_loop_matches_stepping_a_plant() -> None:
    """The helper returns the true position after each step of a fresh plant."""
    commands = [0.0, 1000.0, 4000.0, 5000.0, math.nan, 2500.0]
    plant = DeaPlant()
    expected = _run(plant, commands)[:, POSITION_INDEX]
    np.testing.assert_array_equal(simulate_open_loop(np.array(commands), DT), expected)
    with pytest.raises(ValueError, match="1-D"):
        simulate_open_loop(np.zeros((2, 2)), DT)


# --- reset and determinism ----------------------------------------------------


def test_reset_makes_runs_identical_including_sensor_noise() -> None:
    """Two runs separated by reset() give bit-identical states and readings."""
    plant = DeaPlant(sensor=LaserSensor(noise_std=2e-6, seed=42))
    commands = [2000.0 * (1 - math.cos(2 * math.pi * 4.0 * DT * i)) for i in range(300)]

    def run() -> tuple[NDArray[np.float64], list[float]]:
        states = []
        readings = []
        for command in commands:
            plant.step(command, DT)
            states.append(plant.state)
            readings.append(plant.measure())
        return np.array(states), readings

    first = run()
    plant.reset()
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.state, np.zeros(STATE_SIZE))
    second = run()
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1] == second[1]
    assert len(set(first[1])) > 50  # the noise really was on


def test_measure_is_the_sensor_reading_of_the_true_position() -> None:
    """measure() quantises the true position with the plant's sensor."""
    sensor = LaserSensor()
    plant = DeaPlant(sensor=sensor)
    _run(plant, [3000.0] * 200)
    assert plant.sensor is sensor
    assert plant.measure() == LaserSensor().measure(plant.position)  # same seed, same noise


# --- sensor --------------------------------------------------------------------


def test_sensor_resolution_is_a_16_bit_lsb_of_40_mm() -> None:
    """LK-H085 range +-20 mm over a 16-bit ADC: 1 LSB = 40 mm / 65536 = 0.61 um."""
    sensor = LaserSensor(noise_std=0.0)
    assert sensor.resolution == pytest.approx(0.04 / 65536, rel=1e-15)
    assert sensor.min_level == -0.02
    assert sensor.max_level == pytest.approx(0.02 - sensor.resolution, rel=1e-15)
    assert sensor.measure(0.0) == 0.0


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=-0.0199, max_value=0.0199))
def test_sensor_quantises_to_the_nearest_level(position: float) -> None:
    """In range, the reading is a level (integer LSBs from range_min) within LSB/2."""
    sensor = LaserSensor(noise_std=0.0)
    reading = sensor.measure(position)
    lsb = sensor.resolution
    index = (reading - sensor.range_min) / lsb
    assert abs(index - round(index)) < 1e-6
    assert abs(reading - position) <= lsb / 2 * (1 + 1e-9)
    assert not sensor.at_rail(reading)


def test_sensor_saturates_at_its_rails() -> None:
    """Positions beyond +-20 mm read the end levels, which at_rail reports."""
    sensor = LaserSensor(noise_std=0.0)
    high = sensor.measure(0.5)
    low = sensor.measure(-0.5)
    assert high == sensor.max_level
    assert low == sensor.min_level == -0.02
    assert sensor.measure(0.02) == high
    assert sensor.at_rail(high)
    assert sensor.at_rail(low)
    assert not sensor.at_rail(0.0)
    assert not sensor.at_rail(sensor.max_level - sensor.resolution)
    assert not sensor.at_rail(math.nan)


def test_sensor_coarse_adc_levels() -> None:
    """A 2-bit ADC over [0, 4] m has levels 0, 1, 2, 3 m (halves round up)."""
    sensor = LaserSensor(range_min=0.0, range_max=4.0, bits=2, noise_std=0.0)
    positions = (-1.0, 0.49, 0.5, 1.6, 2.5, 3.4, 9.0)
    expected = (0.0, 0.0, 1.0, 2.0, 3.0, 3.0, 3.0)
    assert tuple(sensor.measure(x) for x in positions) == expected


def test_sensor_noise_is_seeded_and_has_the_requested_spread() -> None:
    """Same seed -> same noise; another seed differs; std ~ noise_std."""
    noise_std = 5e-6
    first = LaserSensor(noise_std=noise_std, seed=3)
    same = LaserSensor(noise_std=noise_std, seed=3)
    other = LaserSensor(noise_std=noise_std, seed=4)
    a = np.array([first.measure(1e-4) for _ in range(4000)])
    b = np.array([same.measure(1e-4) for _ in range(4000)])
    c = np.array([other.measure(1e-4) for _ in range(4000)])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # 4000 samples: the sample std is within ~2.2 % (1 sigma) of the true one;
    # quantisation (0.61 um LSB) adds lsb^2/12 to the variance
    expected = math.sqrt(noise_std**2 + first.resolution**2 / 12)
    assert float(np.std(a)) == pytest.approx(expected, rel=0.1)
    assert float(np.mean(a)) == pytest.approx(1e-4, abs=4 * noise_std / math.sqrt(4000))
    first.reset()
    np.testing.assert_array_equal([first.measure(1e-4) for _ in range(4000)], a)


def test_noise_free_sensor_is_deterministic() -> None:
    """With noise_std = 0 the same position always reads the same."""
    sensor = LaserSensor(noise_std=0.0)
    assert len({sensor.measure(1.234e-4) for _ in range(100)}) == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"range_min": 0.02, "range_max": -0.02}, "range_min"),
        ({"range_min": 0.01, "range_max": 0.01}, "range_min"),
        ({"range_max": math.nan}, "finite"),
        ({"bits": 0}, "bits"),
        ({"bits": 64}, "bits"),
        ({"bits": 16.0}, "bits"),
        ({"noise_std": -1e-6}, "noise_std"),
        ({"noise_std": math.inf}, "noise_std"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_sensor_rejects_bad_configuration(kwargs: dict[str, float], match: str) -> None:
    """Each invalid constructor argument raises ValueError naming it."""
    with pytest.raises(ValueError, match=match):
        LaserSensor(**kwargs)  # type: ignore[arg-type]


def test_sensor_rejects_non_finite_positions() -> None:
    """A NaN position is a simulation bug, not something to quantise."""
    with pytest.raises(ValueError, match="finite"):
        LaserSensor().measure(math.nan)


# --- the paper's rate-dependent hysteresis in open loop -------------------------

FREQUENCIES = (0.1, 0.5, 1.0, 4.0)
# periods simulated per frequency: at least 3 periods and >= 8 s, so the start
# from rest and the 0.78 s branch have settled before the last period is
# analysed (the 106 s branch still creeps: it shifts the loop, not its shape)
PERIODS = {0.1: 3, 0.5: 4, 1.0: 8, 4.0: 32}


def _raised_cosine_loop(frequency: float) -> tuple[float, float, float]:
    """Simulate U = 2 kV (1 - cos 2 pi f t); return (p2p, normalised area, drift).

    The loop pairs the voltage held over each 1 ms tick with the position at
    the end of that tick, as a node would log them. p2p is in m, the area is
    |loop area| / (delta U * delta x), drift is the change of p2p between the
    last two periods relative to p2p.
    """
    per_period = round(1.0 / (frequency * DT))
    n = PERIODS[frequency] * per_period
    voltages = 2000.0 * (1.0 - np.cos(2.0 * np.pi * frequency * DT * np.arange(n)))
    positions = simulate_open_loop(voltages, DT)
    u = voltages[-per_period:]
    x = positions[-per_period:]
    # shoelace formula over the closed loop
    area = 0.5 * abs(float(np.sum(u * np.roll(x, -1) - np.roll(u, -1) * x)))
    p2p = float(x.max() - x.min())
    normalised = area / (float(u.max() - u.min()) * p2p)
    previous = positions[-2 * per_period : -per_period]
    drift = abs(float(previous.max() - previous.min()) - p2p) / p2p
    return p2p, normalised, drift


@pytest.fixture(scope="module")
def loops() -> dict[float, tuple[float, float, float]]:
    """Open-loop hysteresis figures for 0.1, 0.5, 1 and 4 Hz."""
    return {f: _raised_cosine_loop(f) for f in FREQUENCIES}


def test_open_loop_has_settled_before_the_analysed_period(
    loops: dict[float, tuple[float, float, float]],
) -> None:
    """The last two periods have the same p2p within 0.1 % (creep has settled)."""
    for frequency, (_, _, drift) in loops.items():
        assert drift < 1e-3, frequency


def test_hysteresis_loop_widens_with_frequency(
    loops: dict[float, tuple[float, float, float]],
) -> None:
    """Normalised loop area grows strictly from 0.1 to 4 Hz (rate dependence)."""
    areas = [loops[f][1] for f in FREQUENCIES]
    print("\nnormalised loop area at", FREQUENCIES, "Hz:", [f"{a:.4f}" for a in areas])
    assert all(a < b for a, b in itertools.pairwise(areas)), areas
    assert areas[0] > 0.01  # even at 0.1 Hz the loop is open (the 0.78 s branch)
    assert areas[-1] > 3 * areas[0]


def test_peak_to_peak_falls_with_frequency(
    loops: dict[float, tuple[float, float, float]],
) -> None:
    """p2p displacement falls from 0.1 to 4 Hz, and stays below the static stroke."""
    p2p = [loops[f][0] for f in FREQUENCIES]
    shown = [f"{v * 1e3:.4f}" for v in p2p]
    print("\np2p displacement (mm) at", FREQUENCIES, "Hz:", shown)
    assert all(a > b for a, b in itertools.pairwise(p2p)), p2p
    static = quasi_static_displacement(4000.0, SI)
    assert p2p[0] < static
    assert p2p[0] > 0.9 * static  # 0.1 Hz is nearly quasi-static
    assert p2p[-1] < 0.9 * p2p[0]


def test_the_default_sensor_has_the_lasers_noise() -> None:
    """By default the sensor adds the LK-H085's 0.1 um repeatability: a plant at rest at a
    position between two ADC levels reads both over 4,000 samples, with the spread of
    0.1 um of noise on the 0.61 um quantisation."""
    sensor = LaserSensor()
    assert sensor.noise_std == LK_H085_REPEATABILITY == 1e-7
    between = 0.45 * sensor.resolution  # 0.05 LSB from the midpoint: noise flips it often
    readings = np.array([sensor.measure(between) for _ in range(4000)])
    assert set(np.round(readings / sensor.resolution)) == {0.0, 1.0}


def test_an_external_force_pushes_the_actuator_like_the_actuation_force_it_equals() -> None:
    """A 2 mN push at 0 V moves the actuator exactly as the voltage whose eq. (14) force at
    x = 0 is 2 mN does at first (same acceleration from rest; the b x^2 + c x terms only
    differ once it has moved); reset removes it; a non-finite force is refused, unchanged."""
    force = 2e-3  # N
    pushed = DeaPlant(sensor=LaserSensor(noise_std=0.0))
    pushed.external_force = force
    driven = DeaPlant(sensor=LaserSensor(noise_std=0.0))
    voltage = math.sqrt(force / driven.si_params.d)
    pushed.step(0.0, 1e-5)
    driven.step(voltage, 1e-5)
    assert pushed.velocity == pytest.approx(driven.velocity, rel=1e-3)
    assert pushed.velocity == pytest.approx(force / pushed.si_params.mass * 1e-5, rel=1e-2)
    with pytest.raises(ValueError, match="external_force must be finite"):
        pushed.external_force = math.nan
    assert pushed.external_force == force
    pushed.reset()
    assert pushed.external_force == 0.0
    pushed.step(0.0, 1e-3)
    assert pushed.position == 0.0


def test_a_sensors_levels_and_noise_sequence_give_its_readings() -> None:
    """noise_sequence and levels, element-wise, give what successive measure calls give (rails,
    halves rounded up, and NaN included), without advancing the sensor's own noise."""
    sensor = LaserSensor(noise_std=5e-6, seed=4, bits=12)
    positions = np.concatenate([np.linspace(-0.03, 0.03, 997), [0.0, 0.02, -0.02]])
    noise = sensor.noise_sequence(positions.size)
    readings = sensor.levels(positions + noise)
    assert [sensor.measure(float(x)) for x in positions] == readings.tolist()
    # positions exactly half an LSB between two levels (binary fractions: no rounding on the way)
    exact = LaserSensor(range_min=0.0, range_max=1.0, bits=3, noise_std=0.0)
    halves = (np.arange(7) + 0.5) * exact.resolution
    assert [exact.measure(float(x)) for x in halves] == exact.levels(halves).tolist()
    assert np.isnan(sensor.levels(np.array([np.nan]))[0])
    assert np.array_equal(LaserSensor(noise_std=0.0).noise_sequence(3), np.zeros(3))
