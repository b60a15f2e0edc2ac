"""The batched closed loop: each loop equals its one-at-a-time simulation, whatever the batch."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import dea_controller.experiments
from dea_controller.laws.catalogue import OPEN_LOOP, PBSMC, PID
from dea_controller.loop.answer import InputLimits
from dea_controller.loop.batch_loop import BatchLoopRecord, CommandSchedule, simulate_batch
from dea_controller.loop.closed_loop import LoopRecord, simulate
from dea_controller.loop.latency_profile import LatencyProfile, LatencySampler, draw_sequence
from dea_controller.loop.law_builders import BUILDERS, build_batch_controller, build_controller
from dea_controller.loop.reference import SineTrajectory, TriangleTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import DeaPlant
from dea_plant_sim.sensor import LaserSensor

SINE = SineTrajectory(1.0e-4, 1.5e-4, 4.0)
PROFILES = Path(dea_controller.experiments.__file__).parent / "latency_profiles"


def plants(count: int, seed: int) -> list[DeaModelParams]:
    """Table 1 with every parameter moved by up to +-30 % (log-uniform)."""
    rng = np.random.default_rng(seed)
    table = DeaModelParams()
    return [
        DeaModelParams(
            **{
                name: getattr(table, name) * float(np.exp(rng.uniform(np.log(0.7), np.log(1.3))))
                for name in DeaModelParams.field_names()
            }
        )
        for _ in range(count)
    ]


def gain_sets(kind: str, count: int, seed: int) -> list[dict[str, float]]:
    """The law's defaults, each gain scaled by 0.5-2 (the first set: the defaults)."""
    rng = np.random.default_rng(seed)
    names = ("lambda_", "kp", "ki", "kd") if kind == PBSMC else ("kp", "ki", "kd")
    defaults = {s.name: float(s.default) for s in BUILDERS[kind].parameters if s.name in names}
    scaled = [
        {n: v * float(rng.uniform(0.5, 2.0)) for n, v in defaults.items()} for _ in range(count - 1)
    ]
    return [defaults, *scaled]


def assert_same_loop(batch: BatchLoopRecord, i: int, single: LoopRecord) -> None:
    """Loop i of the batch is the one-at-a-time run, to 1e-12 of the reference's range."""
    span = float(np.ptp(single.reference))
    np.testing.assert_array_equal(batch.time, single.time)
    np.testing.assert_array_equal(batch.reference[i], single.reference)
    assert np.max(np.abs(batch.measurement[i] - single.measurement)) <= 1e-12 * span
    volts = np.max(np.abs(batch.voltage[i] - single.voltage))
    assert volts <= 1e-9, volts
    np.testing.assert_array_equal(batch.saturated[i], single.saturated)
    np.testing.assert_array_equal(batch.answered[i], single.answered)


@pytest.mark.parametrize("kind", [PBSMC, PID])
def test_each_loop_equals_its_one_at_a_time_simulation(kind: str) -> None:
    """Five plants drawn around Table 1, five gain sets: loop by loop, the batch's samples are
    the scalar closed loop's (the controller a node runs, DeaPlant, LaserSensor with noise)."""
    params, gains = plants(5, seed=1), gain_sets(kind, 5, seed=2)
    vmap = VoltageMap()
    batch = simulate_batch(build_batch_controller(kind, gains, vmap), SINE, 0.75, params)
    assert not batch.failed.any()
    for i in range(5):
        single = simulate(
            build_controller(kind, gains[i], vmap), SINE, 0.75, plant=DeaPlant(params[i])
        )
        assert_same_loop(batch, i, single)
    assert batch.saturated.any()  # the laws' bounds and the amplifier's limit were exercised


@pytest.mark.parametrize("kind", [PBSMC, PID])
def test_held_measurements_and_restarts_follow_the_nodes_rules(kind: str) -> None:
    """A noisy sensor (20 um) and a measurement limit near the stroke's top: a reading above it
    holds the output, and with max_dt below two samples the law restarts on the next reading,
    as a controller node does. Both loops (a sine, a triangle) still equal their one-at-a-time
    runs, and they did hold and restart."""
    limits = InputLimits(measurement_max=2.3e-4, max_dt=0.0015)
    sensor = LaserSensor(noise_std=2.0e-5, seed=11)
    triangle = TriangleTrajectory(1.0e-4, 1.5e-4, 0.25)
    params, gains = plants(2, seed=3), gain_sets(kind, 2, seed=4)
    batch = simulate_batch(
        build_batch_controller(kind, gains),
        [SINE, triangle],
        1.0,
        params,
        limits=limits,
        sensor=sensor,
    )
    for i, trajectory in enumerate([SINE, triangle]):
        plant = DeaPlant(params[i], sensor=LaserSensor(noise_std=2.0e-5, seed=11))
        single = simulate(
            build_controller(kind, gains[i]), trajectory, 1.0, plant=plant, limits=limits
        )
        assert_same_loop(batch, i, single)
    above = batch.measurement > limits.measurement_max
    restarted = (batch.output == 0.0) & ~above
    restarted[:, 0] = False
    assert above.sum(axis=1).min() >= 5, above.sum(axis=1)
    assert restarted.sum(axis=1).min() >= 3, restarted.sum(axis=1)


# 0.3 ms, a miss, 2.5 ms (past two periods: the next commands wait for it), 0, 1.2, 0.4 ms
PATTERN = (3e-4, None, 2.5e-3, 0.0, 1.2e-3, 4e-4)


def cycling(pattern: tuple[float | None, ...]) -> LatencySampler:
    """A sampler that repeats ``pattern``."""
    draws = itertools.cycle(pattern)
    return lambda: next(draws)


def test_the_schedule_lands_each_command_in_its_period_never_before_the_one_before() -> None:
    """Samples at 0-4 ms drawn 0.3 ms, missed, 2.5 ms, 0 and 0.4 ms: arrivals 0.3 ms, -, 4.5,
    4.5 (held back by the 2.5 ms one) and 4.5 ms; period 0 gets one command, period 4 three,
    in their samples' order; with a command delay of one sample each arrives 1 ms later."""
    draws = np.array([[3e-4, math.nan, 2.5e-3, 0.0, 4e-4]])
    stamps = np.arange(5, dtype=np.int64) * 1_000_000
    plan = CommandSchedule.plan(draws, stamps, 1_000_000, 0)
    np.testing.assert_array_equal(plan.answered[0], [True, False, True, True, True])
    arrivals = plan.arrival[0, plan.answered[0]]
    np.testing.assert_array_equal(arrivals, [300_000, 4_500_000, 4_500_000, 4_500_000])
    np.testing.assert_array_equal(plan.count[0], [1, 0, 0, 0, 3])
    np.testing.assert_array_equal(plan.order[0, plan.first[0, 4] : plan.first[0, 4] + 3], [2, 3, 4])
    later = CommandSchedule.plan(draws, stamps, 1_000_000, 1)
    np.testing.assert_array_equal(later.count[0], [0, 1, 0, 0, 0])  # the rest land after 5 ms


@pytest.mark.parametrize("kind", [PBSMC, PID])
@pytest.mark.parametrize("command_delay", [0, 2])
def test_a_replayed_latency_equals_its_one_at_a_time_simulation(
    kind: str, command_delay: int
) -> None:
    """Four loops: the shipped realtime and rig latency profiles (misses included), lockstep,
    and a pattern with a miss and a command held back by a slow one (two and three commands in
    one period). Loop by loop the batch is the scalar closed loop under the same draws."""
    profiles = [
        LatencyProfile.load(PROFILES / f"{name}.json")
        for name in ("plant_sim_realtime", "emulated_rig")
    ]

    def samplers() -> list[LatencySampler | None]:
        return [profiles[0].sampler(0), profiles[1].sampler(1), None, cycling(PATTERN)]

    params, gains = plants(4, seed=8), gain_sets(kind, 4, seed=9)
    n = 751  # 0.75 s at 1 kHz, both ends
    draws = np.stack([np.zeros(n) if s is None else draw_sequence(s, n) for s in samplers()])
    batch = simulate_batch(
        build_batch_controller(kind, gains),
        SINE,
        0.75,
        params,
        latency=draws,
        command_delay=command_delay,
    )
    for i, sampler in enumerate(samplers()):
        single = simulate(
            build_controller(kind, gains[i]),
            SINE,
            0.75,
            plant=DeaPlant(params[i]),
            latency=sampler,
            command_delay=command_delay,
        )
        assert_same_loop(batch, i, single)
    assert not batch.answered[3].all()  # the pattern's misses, and the rig's
    assert batch.answered[2].all()  # lockstep


def test_a_loop_does_not_depend_on_the_rest_of_the_batch() -> None:
    """The same plant and gains, alone and in a batch of eight others: the same numbers, bit for
    bit (so a batch split across processes or machines gives what one process gives)."""
    params, gains = plants(8, seed=5), gain_sets(PBSMC, 8, seed=6)
    together = simulate_batch(build_batch_controller(PBSMC, gains), SINE, 0.5, params)
    alone = simulate_batch(build_batch_controller(PBSMC, gains[3:4]), SINE, 0.5, params[3:4])
    np.testing.assert_array_equal(together.measurement[3], alone.measurement[0])
    np.testing.assert_array_equal(together.voltage[3], alone.voltage[0])


def test_a_noise_free_sensor_gives_the_noise_free_loop() -> None:
    """The sensor's configuration is every loop's (here without noise): still equal."""
    sensor = LaserSensor(noise_std=0.0)
    gains = gain_sets(PID, 1, seed=7)
    batch = simulate_batch(
        build_batch_controller(PID, gains), SINE, 0.5, [DeaModelParams()], sensor=sensor
    )
    single = simulate(
        build_controller(PID, gains[0]),
        SINE,
        0.5,
        plant=DeaPlant(sensor=LaserSensor(noise_std=0.0)),
    )
    assert_same_loop(batch, 0, single)


def test_bad_batches_are_refused_with_a_reason() -> None:
    """Mismatched sizes, a reference outside the input limits, an empty batch, the open loop, a
    PID batch with mixed anti-windup: ValueError naming the problem."""
    two = build_batch_controller(PBSMC, [{}, {}])
    with pytest.raises(ValueError, match="2 loops and there are 3 plants"):
        simulate_batch(two, SINE, 0.1, [DeaModelParams()] * 3)
    with pytest.raises(ValueError, match="3 trajectories for 2 loops"):
        simulate_batch(two, [SINE] * 3, 0.1, [DeaModelParams()] * 2)
    far = dataclasses.replace(SINE, offset=0.05)
    with pytest.raises(ValueError, match="within \\[reference_min, reference_max\\]"):
        simulate_batch(two, far, 0.1, [DeaModelParams()] * 2)
    with pytest.raises(ValueError, match="at least one controller"):
        build_batch_controller(PID, [])
    with pytest.raises(ValueError, match="no batched form"):
        build_batch_controller(OPEN_LOOP, [{}])
    with pytest.raises(ValueError, match=r"latency must be \(101,\) or \(2, 101\) draws"):
        simulate_batch(two, SINE, 0.1, [DeaModelParams()] * 2, latency=np.zeros(100))
    with pytest.raises(ValueError, match="NaN \\(missed\\) or finite and >= 0 s"):
        simulate_batch(two, SINE, 0.1, [DeaModelParams()] * 2, latency=np.full(101, -1e-3))
    with pytest.raises(ValueError, match=r"got -0.001 \(sample 2\)"):
        draw_sequence(cycling((0.0, 0.0, -1e-3)), 5)
    with pytest.raises(ValueError, match="command_delay must be >= 0"):
        simulate_batch(two, SINE, 0.1, [DeaModelParams()] * 2, command_delay=-1)
    with pytest.raises(ValueError, match="shares its output limits, anti_windup"):
        build_batch_controller(PID, [{"anti_windup": True}, {"anti_windup": False}])
