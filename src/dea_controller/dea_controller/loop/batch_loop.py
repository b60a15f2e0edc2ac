"""Many closed loops at once, in lockstep: B plants, each with its own law's gains (ROS-free).

The batched :func:`~dea_controller.loop.closed_loop.simulate` without latency: per sample, every
loop's sensor reads its plant at t_k, its law answers against x_d(t_k) by the rules of
:class:`~dea_controller.loop.answer.SampleAnswerer` (a measurement outside the input limits, or
of a failed plant, holds the last output; the first usable sample, and the first after a gap
longer than ``max_dt``, restarts the law at 0 N; a non-finite output is held), the voltage map
turns the force into a voltage, and the plant holds it until t_{k+1}. The laws are
:class:`~dea_controller.laws.pbsmc.PbsmcBatch` and :class:`~dea_controller.laws.pid.PidBatch`
(the nodes' update over arrays), the plants :class:`~dea_plant_sim.batch.BatchedDeaPlant`, so a
loop's samples equal its one-at-a-time simulation to rounding (the tests hold them to 1e-12 of
the reference's range), whatever else is in the batch.

Every loop has a sensor of the same configuration and seed (the same noise sequence, as
separate :class:`~dea_plant_sim.sensor.LaserSensor` objects of that seed give); a plant whose
state becomes non-finite (pull-in) is marked failed and reads NaN from then on, where the
one-at-a-time plant raises.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dea_controller.laws.elementwise import BoolArray, FloatArray
from dea_controller.loop.answer import InputLimits
from dea_controller.loop.reference import Trajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.batch import BatchedDeaPlant, BatchParams
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.sensor import LaserSensor


class BatchController(Protocol):
    """B loops' control law, stepped together (:class:`~dea_controller.laws.pbsmc.PbsmcBatch`)."""

    kind: str
    saturated: BoolArray  # the law's bound was active at its last step, (B,)

    @property
    def size(self) -> int:
        """B, the number of loops."""

    def reset(self, mask: BoolArray | None = None) -> None:
        """Put the loops of ``mask`` (all, by default) at rest."""

    def step(
        self, reference: FloatArray, measurement: FloatArray, dt: FloatArray, active: BoolArray
    ) -> FloatArray:
        """Step the ``active`` loops by their ``dt`` (s); the outputs (B,), N."""


@dataclass(frozen=True)
class BatchLoopRecord:
    """B runs, sample by sample (SI units): the arrays are (B, n), ``time`` (n,)."""

    time: FloatArray  # t_k, s
    reference: FloatArray  # x_d(t_k), m
    measurement: FloatArray  # sensor reading at t_k, m (NaN once the plant failed)
    output: FloatArray  # the law's output answering sample k, N
    voltage: FloatArray  # the command answering sample k, V
    saturated: BoolArray  # bound or voltage limit active at sample k
    failed: BoolArray  # (B,): the plant's state became non-finite during the run


def simulate_batch(
    controller: BatchController,
    trajectory: Trajectory | Sequence[Trajectory],
    duration: float,
    plants: Sequence[DeaModelParams] | BatchParams,
    *,
    sample_rate: float = 1000.0,
    voltage_map: VoltageMap | None = None,
    limits: InputLimits | None = None,
    sensor: LaserSensor | None = None,
) -> BatchLoopRecord:
    """Run B loops for ``duration`` s at ``sample_rate`` Hz from rest; return every sample.

    ``trajectory`` is one reference for every loop or one per loop; ``plants`` one plant per
    loop of ``controller``. References must lie within the input limits (a node holds an
    invalid one; a simulation has no reason to ask for it): ValueError otherwise.
    """
    if not (duration > 0.0 and sample_rate > 0.0):
        msg = f"duration and sample_rate must be positive, got {duration}, {sample_rate}"
        raise ValueError(msg)
    plant = BatchedDeaPlant(plants)
    size = plant.size
    if controller.size != size:
        msg = f"the controller has {controller.size} loops and there are {size} plants"
        raise ValueError(msg)
    trajectories = list(trajectory) if isinstance(trajectory, Sequence) else [trajectory] * size
    if len(trajectories) != size:
        msg = f"{len(trajectories)} trajectories for {size} loops"
        raise ValueError(msg)
    voltage_map = voltage_map if voltage_map is not None else VoltageMap()
    limits = limits if limits is not None else InputLimits()
    sensor = sensor if sensor is not None else LaserSensor()
    period_ns = round(1e9 / sample_rate)
    n = round(duration * sample_rate) + 1
    stamps = np.arange(n, dtype=np.int64) * period_ns
    time = stamps.astype(np.float64) * 1e-9
    reference = _references(trajectories, time)
    if not np.all(
        np.isfinite(reference)
        & (reference >= limits.reference_min)
        & (reference <= limits.reference_max)
    ):
        msg = "the batched loop takes references within [reference_min, reference_max] only"
        raise ValueError(msg)
    noise = sensor.noise_sequence(n)
    record = {name: np.empty((size, n)) for name in ("measurement", "output", "voltage")}
    saturated = np.zeros((size, n), dtype=bool)
    held = np.zeros(size)  # N, the last output (a node holds it while its inputs are rejected)
    law_saturated = np.zeros(size, dtype=bool)  # the law's bound at its last step
    last_step = np.full(size, -1, dtype=np.int64)  # ns of each law's last step; -1: none yet
    period = period_ns * 1e-9
    for k in range(n):
        stamp = int(stamps[k])
        position = plant.position
        measurement = np.where(np.isfinite(position), sensor.levels(position + noise[k]), np.nan)
        usable = (
            np.isfinite(measurement)
            & (measurement >= limits.measurement_min)
            & (measurement <= limits.measurement_max)
        )
        dt = (stamp - last_step).astype(np.float64) * 1e-9
        restart = usable & ((last_step < 0) | (dt > limits.max_dt))
        stepped = usable & ~restart
        if restart.any():
            controller.reset(restart)
        if stepped.any():
            output = controller.step(reference[:, k], measurement, dt, stepped)
            take = stepped & np.isfinite(output)
            held = np.where(take, output, held)
            law_saturated = np.where(stepped, controller.saturated, law_saturated)
        held = np.where(restart, 0.0, held)
        law_saturated &= ~restart
        last_step = np.where(usable, stamp, last_step)
        voltage, clipped = voltage_map.voltages(held)
        record["measurement"][:, k] = measurement
        record["output"][:, k] = held
        record["voltage"][:, k] = voltage
        saturated[:, k] = law_saturated | clipped
        plant.step(voltage, period)
    return BatchLoopRecord(
        time=time, reference=reference, saturated=saturated, failed=plant.failed, **record
    )


def _references(trajectories: Sequence[Trajectory], time: FloatArray) -> FloatArray:
    """x_d(t_k) of each loop, (B, n) m: each distinct trajectory sampled once."""
    rows: dict[int, FloatArray] = {}
    for trajectory in trajectories:
        if id(trajectory) not in rows:
            rows[id(trajectory)] = np.array([trajectory.sample(t).position for t in time])
    return np.stack([rows[id(t)] for t in trajectories])
