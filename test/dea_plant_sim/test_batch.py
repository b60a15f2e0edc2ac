"""The batched plant: eq. (15) for many parameter sets at once equals one plant at a time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dea_plant_sim import batch_kernel
from dea_plant_sim.batch import (
    BatchedDeaPlant,
    BatchParams,
    lane_order,
)
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import DeaPlant, simulate_open_loop

TABLE_1 = DeaModelParams()


def plants_around_table_1(count: int, spread: float, seed: int) -> list[DeaModelParams]:
    """Table 1 with every parameter scaled by a log-uniform factor within 1/spread..spread."""
    rng = np.random.default_rng(seed)
    names = DeaModelParams.field_names()
    return [
        dataclasses.replace(
            TABLE_1,
            **{
                n: getattr(TABLE_1, n) * float(np.exp(rng.uniform(-1.0, 1.0) * np.log(spread)))
                for n in names
            },
        )
        for _ in range(count)
    ]


def sine_voltages(steps: int, dt: float, frequency: float = 4.0) -> np.ndarray:
    """0-4 kV and beyond (clipped by the amplifier), with a NaN command (taken as 0 V)."""
    t = np.arange(steps) * dt
    voltages = 2000.0 + 2600.0 * np.sin(2.0 * np.pi * frequency * t)
    voltages[steps // 3] = np.nan
    return voltages


def test_one_step_of_any_length_equals_the_plant_alone() -> None:
    """One step from a moving state, of 0.1 ms to 50 ms (identification's longest step; from
    no halving of the augmented matrix to about fifteen): each of 40 plants within +-10x of
    Table 1 lands within 1e-12 of DeaPlant.step's state (scipy's expm), relative to the
    state's largest entry; a plant given 0 s stays exactly where it is."""
    plants = plants_around_table_1(40, 10.0, seed=8)
    lengths = np.geomspace(1e-4, 0.05, 40)
    lengths[7] = 0.0
    moving = [DeaPlant(plant, max_voltage=4000.0) for plant in plants]
    batch = BatchedDeaPlant(plants, max_voltage=4000.0)
    for _ in range(20):  # 20 ms under 1.5 kV from rest: every state entry non-zero
        batch.step(1500.0, 1e-3)
        for alone in moving:
            alone.step(1500.0, 1e-3)
    start = batch.state
    batch.step(2500.0, lengths)
    after = batch.state
    for i, (alone, length) in enumerate(zip(moving, lengths, strict=True)):
        if length == 0.0:
            assert np.array_equal(after[i], start[i])
            continue
        alone.step(2500.0, float(length))
        assert np.abs(after[i] - alone.state).max() <= 1e-12 * np.abs(alone.state).max()


def test_a_plant_does_not_depend_on_the_rest_of_the_batch() -> None:
    """Bit for bit: each of 70 plants (three lane groups, the last one short) gives alone, and
    in a batch shuffled into other lanes beside other plants, what it gives in the whole batch
    (a batch split over processes or machines gives the same numbers)."""
    plants = plants_around_table_1(70, 10.0, seed=9)
    voltages = sine_voltages(120, 2e-3, frequency=2.0)
    together = BatchedDeaPlant(plants).run(voltages, 2e-3)
    shuffled = np.random.default_rng(10).permutation(70)[:45]
    mixed = BatchedDeaPlant([plants[i] for i in shuffled]).run(voltages, 2e-3)
    for row, i in zip(mixed, shuffled, strict=True):
        assert np.array_equal(row, together[i], equal_nan=True)
    for i in (0, 31, 32, 69):
        alone = BatchedDeaPlant([plants[i]]).run(voltages, 2e-3)
        assert np.array_equal(alone[0], together[i], equal_nan=True)


def test_a_run_is_its_steps_one_by_one() -> None:
    """BatchedDeaPlant.run (one compiled call) gives what step() S times gives, bit for bit,
    for voltages shared or per plant, and steps of unequal lengths."""
    plants = plants_around_table_1(5, 1.3, seed=11)
    voltages = np.array([sine_voltages(50, 1e-3, f) for f in (0.5, 1.0, 2.0, 4.0, 8.0)])
    lengths = np.linspace(1e-3, 4e-3, 50)
    run = BatchedDeaPlant(plants).run(voltages, lengths)
    stepped = BatchedDeaPlant(plants)
    for k in range(50):
        stepped.step(voltages[:, k], lengths[k])
        assert np.array_equal(run[:, k], stepped.position)


def test_the_lanes_take_plants_of_alike_stiffness_side_by_side() -> None:
    """lane_order sorts by the balanced Jacobian's norm: Table 1 scaled 10x stiffer in every
    branch comes after Table 1 scaled 10x softer, whatever the order given."""
    soft = dataclasses.replace(TABLE_1, k1=TABLE_1.k1 / 10, k2=TABLE_1.k2 / 10)
    stiff = dataclasses.replace(TABLE_1, k1=TABLE_1.k1 * 10, k2=TABLE_1.k2 * 10)
    order = lane_order(BatchParams.from_model([stiff, TABLE_1, soft]))
    assert order.tolist() == [2, 1, 0]
    assert batch_kernel.LANES >= 8


@pytest.mark.parametrize("dt", [1e-3, 2e-2])
def test_the_batch_equals_each_plant_simulated_alone(dt: float) -> None:
    """Table 1 and 11 plants within +-30 % of it (log-uniform), 1,500 steps of 1 ms (and of
    20 ms, identification's coarse steps) under a sine that saturates the amplifier and one NaN
    command: each plant's positions equal simulate_open_loop's within 1e-12 of their range."""
    plants = [TABLE_1, *plants_around_table_1(11, 1.3, seed=2)]
    voltages = sine_voltages(1500, dt, frequency=4.0 if dt < 1e-2 else 0.1)
    batch = BatchedDeaPlant(plants).run(voltages, dt)
    for row, plant in zip(batch, plants, strict=True):
        alone = simulate_open_loop(voltages, dt, plant)
        assert np.abs(row - alone).max() <= 1e-12 * np.ptp(alone)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # scipy's expm, for the plants that fail
def test_plants_far_from_table_1_equal_too() -> None:
    """Plants 10x either way in every parameter (identification's search bounds), 500 steps of
    5 ms: within 1e-12 of their range, or failed alone where the plant alone fails too."""
    plants = plants_around_table_1(16, 10.0, seed=6)
    voltages = sine_voltages(500, 5e-3, frequency=1.0)
    batch = BatchedDeaPlant(plants, max_voltage=4000.0)
    positions = []
    for voltage in voltages:
        batch.step(voltage, 5e-3)
        positions.append(batch.position)
    rows = np.array(positions).T
    for row, failed, plant in zip(rows, batch.failed, plants, strict=True):
        try:
            alone = simulate_open_loop(voltages, 5e-3, plant)
        except RuntimeError:
            assert failed
            continue
        assert not failed
        assert np.abs(row - alone).max() <= 1e-12 * np.ptp(alone)


def test_a_plant_that_pulls_in_fails_alone() -> None:
    """Under 40 kV (no amplifier limit) Table 1's actuator pulls in: that plant's state turns
    NaN and it is marked failed; a 100x stiffer plant beside it runs on, equal to itself
    alone."""
    stiff = dataclasses.replace(TABLE_1, k=100 * TABLE_1.k)
    voltages = np.full(300, 40_000.0)
    batch = BatchedDeaPlant([TABLE_1, stiff], max_voltage=1e6).run(voltages, 1e-3)
    assert np.isnan(batch[0, -1])
    alone = simulate_open_loop(voltages, 1e-3, stiff, max_voltage=1e6)
    assert np.abs(batch[1] - alone).max() <= 1e-12 * np.ptp(alone)


def test_one_voltage_sequence_per_plant() -> None:
    """(B, T) voltages drive each plant with its own sequence."""
    plants = plants_around_table_1(3, 1.3, seed=7)
    voltages = np.array([sine_voltages(200, 1e-3, f) for f in (0.5, 1.0, 4.0)])
    batch = BatchedDeaPlant(plants).run(voltages, 1e-3)
    for row, own, plant in zip(batch, voltages, plants, strict=True):
        alone = simulate_open_loop(own, 1e-3, plant)
        assert np.abs(row - alone).max() <= 1e-12 * np.ptp(alone)


@pytest.mark.parametrize(
    ("call", "reason"),
    [
        (lambda: BatchParams.from_model([]), "at least one"),
        (lambda: BatchParams.from_model([dataclasses.replace(TABLE_1, m=-1.0)]), "m must be"),
        (lambda: BatchedDeaPlant([TABLE_1], max_voltage=float("nan")), "must be finite"),
        (lambda: BatchedDeaPlant([TABLE_1], min_voltage=5.0, max_voltage=1.0), "min_voltage"),
        (lambda: BatchedDeaPlant([TABLE_1]).step(1.0, -1e-3), "dt must be"),
        (lambda: BatchedDeaPlant([TABLE_1]).run(np.zeros(3), -1e-3), "lengths must"),
        (lambda: BatchedDeaPlant([TABLE_1]).run(np.zeros(3), np.zeros(3)), "lengths must"),
        (lambda: BatchedDeaPlant([TABLE_1]).run(np.zeros((2, 3)), 1e-3), "voltages must"),
    ],
)
def test_bad_input_is_refused_with_the_reason(call: object, reason: str) -> None:
    """Each names what is wrong."""
    with pytest.raises(ValueError, match=reason):
        call()  # type: ignore[operator]
