"""Many closed loops at once: B plants, each with its own law's gains (ROS-free).

The batched :func:`~dea_controller.loop.closed_loop.simulate`: per sample, every loop's sensor
reads its plant at t_k, its law answers against x_d(t_k) by the rules of
:class:`~dea_controller.loop.answer.SampleAnswerer` (a measurement outside the input limits, or
of a failed plant, holds the last output; the first usable sample, and the first after a gap
longer than ``max_dt``, restarts the law at 0 N; a non-finite output is held; its plants have
no emergency stop, so no sample is flagged ``output_stopped``), the voltage map turns the force
into a voltage, and the plant holds it until the next command takes effect: at t_{k+1} in
lockstep, or, replaying a wall-clock loop's latency (``latency``: a draw per sample), a drawn
time after its sample, never before the command before it, a missed sample leaving the
law unstepped and the last command in force, as :func:`~dea_controller.loop.closed_loop.simulate`
does. The laws are :class:`~dea_controller.laws.pbsmc.PbsmcBatch` and
:class:`~dea_controller.laws.pid.PidBatch` (the nodes' update over arrays), the plants
:class:`~dea_plant_sim.batch.BatchedDeaPlant`, so a loop's samples equal its one-at-a-time
simulation to rounding (the tests hold them to 1e-12 of the reference's range), whatever else
is in the batch.

The arrival of every command is known before the run (its sample's stamp, its draw, the
arrival before it), so each period's plant steps are planned up front: a period holds the
commands that arrive in it, in order, and the batch steps to each loop's next arrival together
(a loop with none left steps by 0 s, which leaves it where it is), then to the period's end.

Every loop has a sensor of the same configuration and seed (the same noise sequence, as
separate :class:`~dea_plant_sim.sensor.LaserSensor` objects of that seed give); a plant whose
state becomes non-finite (pull-in) is marked failed and reads NaN from then on, where the
one-at-a-time plant raises.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dea_controller.laws.batch import BatchController
from dea_controller.laws.elementwise import BoolArray, FloatArray
from dea_controller.loop.answer import InputLimits
from dea_controller.loop.closed_loop import check_run
from dea_controller.loop.reference import Trajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.batch import BatchedDeaPlant, BatchParams
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.sensor import LaserSensor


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
    answered: BoolArray  # a command answered sample k (see latency)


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
    latency: ArrayLike | None = None,
    command_delay: int = 0,
) -> BatchLoopRecord:
    """Run B loops for ``duration`` s at ``sample_rate`` Hz from rest; return every sample.

    ``trajectory`` is one reference for every loop or one per loop; ``plants`` one plant per
    loop of ``controller``. References must lie within the input limits (a node holds an
    invalid one; a simulation has no reason to ask for it): ValueError otherwise.
    ``latency``: each sample's latency draw (s; NaN: missed), one sequence (n,) for every loop
    or one per loop (B, n), as :func:`~dea_controller.loop.latency_profile.draw_sequence` draws
    a sampler's; with ``command_delay`` samples, as
    :func:`~dea_controller.loop.closed_loop.simulate` takes them.
    """
    check_run(duration, sample_rate, command_delay)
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
    schedule = CommandSchedule.plan(_draws(latency, size, n), stamps, period_ns, command_delay)
    noise = sensor.noise_sequence(n)
    record = {name: np.empty((size, n)) for name in ("measurement", "output", "voltage")}
    saturated = np.zeros((size, n), dtype=bool)
    held = np.zeros(size)  # N, the last output (a node holds it while its inputs are rejected)
    law_saturated = np.zeros(size, dtype=bool)  # the law's bound at its last step
    last_step = np.full(size, -1, dtype=np.int64)  # ns of each law's last step; -1: none yet
    commanded = np.zeros(size)  # V, the newest command (in force or on its way); 0 V at first
    applied = np.zeros(size)  # V, the command in force
    rows = np.arange(size)
    for k in range(n):
        stamp = int(stamps[k])
        position = plant.position
        measurement = np.where(np.isfinite(position), sensor.levels(position + noise[k]), np.nan)
        answered = schedule.answered[:, k]
        usable = (
            answered
            & np.isfinite(measurement)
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
        commanded = np.where(answered, voltage, commanded)
        record["measurement"][:, k] = measurement
        record["output"][:, k] = held
        record["voltage"][:, k] = commanded  # a missed sample's: the newest command
        saturated[:, k] = answered & (law_saturated | clipped)
        # the plant over [t_k, t_k+1): each command arriving in it from its arrival on
        now = np.full(size, stamp, dtype=np.int64)
        first, count = schedule.first[:, k], schedule.count[:, k]
        for s in range(int(count.max(initial=0))):
            arriving = count > s
            sample = schedule.order[rows, np.where(arriving, first + s, 0)]
            arrival = np.where(arriving, schedule.arrival[rows, sample], now)
            if np.any(arrival > now):
                plant.step(applied, (arrival - now).astype(np.float64) * 1e-9)
            now = arrival
            applied = np.where(arriving, record["voltage"][rows, sample], applied)
        plant.step(applied, (stamp + period_ns - now).astype(np.float64) * 1e-9)
    return BatchLoopRecord(
        time=time,
        reference=reference,
        saturated=saturated,
        failed=plant.failed,
        answered=schedule.answered.copy(),
        **record,
    )


def _draws(latency: ArrayLike | None, size: int, n: int) -> FloatArray:
    """Each loop's n latency draws (s; NaN: the sample is missed), (B, n); 0 in lockstep."""
    if latency is None:
        return np.zeros((size, n))
    draws = np.asarray(latency, dtype=np.float64)
    if draws.shape not in ((n,), (size, n)):
        msg = f"latency must be ({n},) or ({size}, {n}) draws, got shape {draws.shape}"
        raise ValueError(msg)
    if np.any(np.isinf(draws) | (draws < 0.0)):
        msg = "latency draws must be NaN (missed) or finite and >= 0 s"
        raise ValueError(msg)
    return np.broadcast_to(draws, (size, n))


@dataclass(frozen=True)
class CommandSchedule:
    """When each loop's commands take effect, planned before the run (all (B, n)).

    ``answered[b, k]``: sample k gets a command; ``arrival[b, k]``: when it takes effect (ns;
    an answered sample's only); ``order[b, r]``: the sample of loop b's r-th command;
    ``first[b, k]``, ``count[b, k]``: the commands arriving in period k are
    ``order[b, first:first + count]``.
    """

    answered: BoolArray
    arrival: NDArray[np.int64]
    order: NDArray[np.intp]
    first: NDArray[np.intp]
    count: NDArray[np.intp]

    @classmethod
    def plan(
        cls, draws: FloatArray, stamps: NDArray[np.int64], period_ns: int, command_delay: int
    ) -> CommandSchedule:
        """The schedule of ``draws`` (s, NaN missed) for samples at ``stamps`` (ns)."""
        size, n = draws.shape
        answered = np.isfinite(draws)
        raw = stamps + command_delay * period_ns + np.round(np.where(answered, draws, 0.0) * 1e9)
        # a topic delivers in order: never before the command before it
        lowest = np.iinfo(np.int64).min
        arrival = np.maximum.accumulate(np.where(answered, raw.astype(np.int64), lowest), axis=1)
        order = np.argsort(~answered, axis=1, kind="stable")  # the answered samples, in order
        commands = answered.sum(axis=1)
        # the period each command lands in; n: after the run (or none: the rows' padding)
        landing = np.minimum(np.take_along_axis(arrival // period_ns, order, axis=1), n)
        landing[np.arange(n)[None, :] >= commands[:, None]] = n
        # per loop, where each period's commands begin and end in the sorted landings (one
        # search over all loops: row b offset by b (n + 1), beyond any period of another row)
        offset = (np.arange(size) * (n + 1))[:, None]
        flat = (landing + offset).ravel()
        periods = (np.arange(n)[None, :] + offset).ravel()
        first = np.searchsorted(flat, periods, side="left").reshape(size, n)
        last = np.searchsorted(flat, periods, side="right").reshape(size, n)
        row_start = (np.arange(size) * n)[:, None]  # where row b begins in ``flat``
        return cls(answered, arrival, order, first - row_start, last - first)


def _references(trajectories: Sequence[Trajectory], time: FloatArray) -> FloatArray:
    """x_d(t_k) of each loop, (B, n) m: each distinct trajectory sampled once."""
    rows: dict[int, FloatArray] = {}
    for trajectory in trajectories:
        if id(trajectory) not in rows:
            rows[id(trajectory)] = np.array([trajectory.sample(t).position for t in time])
    return np.stack([rows[id(t)] for t in trajectories])
