"""The batched plant: eq. (15) for many parameter sets at once equals one plant at a time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from dea_plant_sim.batch import (
    BatchedDeaPlant,
    BatchParams,
    batch_dynamics,
    batch_jacobian,
    expm_batch,
    simulate_open_loop_batch,
)
from dea_plant_sim.model import DeaModelParams, dea_dynamics, dea_jacobian
from dea_plant_sim.plant import simulate_open_loop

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


def test_expm_batch_equals_scipys_expm_for_each_matrix() -> None:
    """Random matrices of 1-norm 0.01-64: each within 1e-12 of scipy.linalg.expm, relative to
    its largest entry (the two differ by 2e-16 at small norms, 1e-13 at the largest)."""
    rng = np.random.default_rng(3)
    scales = np.geomspace(1e-3, 8.0, 40)
    matrices = rng.normal(size=(40, 7, 7)) * scales[:, None, None]
    for a, b in zip(expm_batch(matrices), matrices, strict=True):
        reference = expm(b)
        assert np.abs(a - reference).max() <= 1e-12 * np.abs(reference).max()


def test_a_matrix_exponential_does_not_depend_on_the_rest_of_the_batch() -> None:
    """Bit for bit: each matrix of a stack gives what it gives alone (a split batch, over
    processes or machines, gives the same numbers)."""
    rng = np.random.default_rng(4)
    matrices = rng.normal(size=(9, 7, 7)) * np.geomspace(0.01, 30.0, 9)[:, None, None]
    together = expm_batch(matrices)
    for i in range(9):
        assert np.array_equal(together[i], expm_batch(matrices[i : i + 1])[0])


def test_batched_dynamics_and_jacobian_are_the_scalar_ones_per_plant() -> None:
    """Eq. (A.2) and its Jacobian for 6 plants at arbitrary states equal the one-plant
    functions exactly (the same operations in the same order)."""
    plants = plants_around_table_1(6, 1.3, seed=1)
    p = BatchParams.from_model(plants)
    rng = np.random.default_rng(5)
    x = rng.normal(size=(6, 6)) * 1e-4
    u = rng.uniform(0.0, 4000.0, size=6)
    f, jac = batch_dynamics(0.0, x, u, p), batch_jacobian(0.0, x, u, p)
    for i, plant in enumerate(plants):
        si = plant.to_si()
        assert np.array_equal(f[i], dea_dynamics(0.0, x[i], float(u[i]), si))
        assert np.array_equal(jac[i], dea_jacobian(0.0, x[i], float(u[i]), si))


@pytest.mark.parametrize("dt", [1e-3, 2e-2])
def test_the_batch_equals_each_plant_simulated_alone(dt: float) -> None:
    """Table 1 and 11 plants within +-30 % of it (log-uniform), 1,500 steps of 1 ms (and of
    20 ms, identification's coarse steps) under a sine that saturates the amplifier and one NaN
    command: each plant's positions equal simulate_open_loop's within 1e-12 of their range."""
    plants = [TABLE_1, *plants_around_table_1(11, 1.3, seed=2)]
    voltages = sine_voltages(1500, dt, frequency=4.0 if dt < 1e-2 else 0.1)
    batch = simulate_open_loop_batch(voltages, dt, plants)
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
    batch = simulate_open_loop_batch(voltages, 1e-3, [TABLE_1, stiff], max_voltage=1e6)
    assert np.isnan(batch[0, -1])
    alone = simulate_open_loop(voltages, 1e-3, stiff, max_voltage=1e6)
    assert np.abs(batch[1] - alone).max() <= 1e-12 * np.ptp(alone)


def test_one_voltage_sequence_per_plant() -> None:
    """(B, T) voltages drive each plant with its own sequence."""
    plants = plants_around_table_1(3, 1.3, seed=7)
    voltages = np.array([sine_voltages(200, 1e-3, f) for f in (0.5, 1.0, 4.0)])
    batch = simulate_open_loop_batch(voltages, 1e-3, plants)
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
        (lambda: simulate_open_loop_batch(np.zeros((2, 5)), 1e-3, [TABLE_1]), "voltages must"),
        (lambda: expm_batch(np.zeros((3, 2, 4))), "square matrices"),
    ],
)
def test_bad_input_is_refused_with_the_reason(call: object, reason: str) -> None:
    """Each names what is wrong."""
    with pytest.raises(ValueError, match=reason):
        call()  # type: ignore[operator]
