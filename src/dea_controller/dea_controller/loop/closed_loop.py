"""The closed loop without ROS: a controller, the voltage map and the simulated plant.

It does per sample what the lockstep nodes do (``plant_sim`` in lockstep, a controller node and
the reference generator): the plant is sampled at t_k, the controller answers against x_d(t_k),
and the voltage is held until t_{k+1}, each sample answered by the same
:class:`~dea_controller.loop.answer.SampleAnswerer` a controller node uses (the first sample only
starts the law: 0 V, no dt yet). Used to tune gains, to test the
control laws on the paper's plant, and as the reference a lockstep run through the nodes must
reproduce.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dea_controller.laws.base import Controller
from dea_controller.loop.answer import InputLimits, SampleAnswerer
from dea_controller.loop.reference import Trajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.plant import DeaPlant


@dataclass(frozen=True)
class LoopRecord:
    """One run, sample by sample (SI units)."""

    time: NDArray[np.float64]  # t_k, s
    reference: NDArray[np.float64]  # x_d(t_k), m
    measurement: NDArray[np.float64]  # sensor reading at t_k, m
    output: NDArray[np.float64]  # controller output for sample k, N
    voltage: NDArray[np.float64]  # V: the command answering sample k (see command_delay)
    saturated: NDArray[np.bool_]  # bound or voltage limit active at sample k


def simulate(
    controller: Controller,
    trajectory: Trajectory,
    duration: float,
    *,
    sample_rate: float = 1000.0,
    plant: DeaPlant | None = None,
    voltage_map: VoltageMap | None = None,
    limits: InputLimits | None = None,
    command_delay: int = 0,
) -> LoopRecord:
    """Run the loop for ``duration`` s at ``sample_rate`` Hz from rest; return every sample.

    Each sample is answered by a :class:`~dea_controller.loop.answer.SampleAnswerer`, as in a
    controller node, against the reference sampled at the same instant. The command of sample
    k is held over [t_k, t_k+1), or with ``command_delay`` d > 0 over [t_k+d, t_k+d+1) (0 V
    before the first): a loop whose commands arrive d samples late, as a slow transport makes
    them.
    """
    if not (duration > 0.0 and sample_rate > 0.0):
        msg = f"duration and sample_rate must be positive, got {duration}, {sample_rate}"
        raise ValueError(msg)
    if command_delay < 0:
        msg = f"command_delay must be >= 0 samples, got {command_delay}"
        raise ValueError(msg)
    plant = plant if plant is not None else DeaPlant()
    answerer = SampleAnswerer(
        controller,
        voltage_map if voltage_map is not None else VoltageMap(),
        limits if limits is not None else InputLimits(),
    )
    period_ns = round(1e9 / sample_rate)
    dt = period_ns * 1e-9
    n = round(duration * sample_rate) + 1
    record = {
        name: np.zeros(n) for name in ("time", "reference", "measurement", "output", "voltage")
    }
    saturated = np.zeros(n, dtype=bool)
    in_flight = deque([0.0] * command_delay)  # V: commands not yet in force, oldest first
    for k in range(n):
        stamp = k * period_ns
        answerer.add_reference(stamp, trajectory.sample(stamp * 1e-9))
        answer = answerer.answer(stamp, plant.measure())
        assert answer is not None  # every stamp is newer than the last
        record["time"][k] = stamp * 1e-9
        record["reference"][k] = answer.reference
        record["measurement"][k] = answer.measurement
        record["output"][k] = answer.output
        record["voltage"][k] = answer.voltage
        saturated[k] = answer.saturated
        in_flight.append(answer.voltage)
        plant.step(in_flight.popleft(), dt)
    return LoopRecord(saturated=saturated, **record)
