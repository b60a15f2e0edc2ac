"""The closed loop without ROS: a controller, the voltage map and the simulated plant.

It does per sample what the lockstep nodes do (``plant_sim`` in lockstep, a controller node and
the reference generator): the plant is sampled at t_k, the controller answers against x_d(t_k),
and the voltage is held until t_{k+1}. The first sample only starts the law (0 V, no dt yet),
as in :class:`~dea_controller.controller_node.ControllerNode`. Used to tune gains, to test the
control laws on the paper's plant, and as the reference a lockstep run through the nodes must
reproduce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dea_controller.controllers.base import Controller
from dea_controller.reference import Trajectory
from dea_controller.voltage_map import VoltageMap
from dea_plant_sim.plant import DeaPlant


@dataclass(frozen=True)
class LoopRecord:
    """One run, sample by sample (SI units)."""

    time: NDArray[np.float64]  # t_k, s
    reference: NDArray[np.float64]  # x_d(t_k), m
    measurement: NDArray[np.float64]  # sensor reading at t_k, m
    output: NDArray[np.float64]  # controller output for sample k, N
    voltage: NDArray[np.float64]  # command held over [t_k, t_k+1), V
    saturated: NDArray[np.bool_]  # bound or voltage limit active at sample k


def simulate(
    controller: Controller,
    trajectory: Trajectory,
    duration: float,
    *,
    sample_rate: float = 1000.0,
    plant: DeaPlant | None = None,
    voltage_map: VoltageMap | None = None,
) -> LoopRecord:
    """Run the loop for ``duration`` s at ``sample_rate`` Hz from rest; return every sample."""
    if not (duration > 0.0 and sample_rate > 0.0):
        msg = f"duration and sample_rate must be positive, got {duration}, {sample_rate}"
        raise ValueError(msg)
    plant = plant if plant is not None else DeaPlant()
    vmap = voltage_map if voltage_map is not None else VoltageMap()
    period_ns = round(1e9 / sample_rate)
    dt = period_ns * 1e-9
    n = round(duration * sample_rate) + 1
    record = {
        name: np.zeros(n) for name in ("time", "reference", "measurement", "output", "voltage")
    }
    saturated = np.zeros(n, dtype=bool)
    controller.reset()
    for k in range(n):
        t = k * period_ns * 1e-9
        x_d = trajectory.sample(t).position
        y = plant.measure()
        if k == 0:
            output = 0.0
            limited = False
        else:
            output = controller.step(x_d, y, dt)
            limited = controller.terms.saturated
        voltage, clipped = vmap.voltage(output)
        record["time"][k] = t
        record["reference"][k] = x_d
        record["measurement"][k] = y
        record["output"][k] = output
        record["voltage"][k] = voltage
        saturated[k] = limited or clipped
        plant.step(voltage, dt)
    return LoopRecord(saturated=saturated, **record)
