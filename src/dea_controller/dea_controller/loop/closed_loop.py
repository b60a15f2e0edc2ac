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

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dea_controller.laws.base import Controller
from dea_controller.loop.answer import InputLimits, SampleAnswerer
from dea_controller.loop.latency_profile import LatencySampler, checked_draw
from dea_controller.loop.reference import Trajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.plant import DeaPlant


@dataclass(frozen=True)
class LoopRecord:
    """One run, sample by sample (SI units)."""

    time: NDArray[np.float64]  # t_k, s
    reference: NDArray[np.float64]  # x_d(t_k), m (what eq. 17 compares against)
    measurement: NDArray[np.float64]  # sensor reading at t_k, m
    output: NDArray[np.float64]  # controller output for sample k, N (the last one if unanswered)
    voltage: NDArray[np.float64]  # V: the command answering sample k (see command_delay)
    saturated: NDArray[np.bool_]  # bound or voltage limit active at sample k
    answered: NDArray[np.bool_]  # a command answered sample k (see latency)


def check_run(duration: float, sample_rate: float, command_delay: int) -> None:
    """Refuse a simulated run no loop can make: ValueError with the reason."""
    if not (duration > 0.0 and sample_rate > 0.0):
        msg = f"duration and sample_rate must be positive, got {duration}, {sample_rate}"
        raise ValueError(msg)
    if command_delay < 0:
        msg = f"command_delay must be >= 0 samples, got {command_delay}"
        raise ValueError(msg)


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
    latency: LatencySampler | None = None,
    reference_lead: float = 0.0,
) -> LoopRecord:
    """Run the loop for ``duration`` s at ``sample_rate`` Hz from rest; return every sample.

    Each sample is answered by a :class:`~dea_controller.loop.answer.SampleAnswerer`, as in a
    controller node (flagged as the plant's :attr:`~dea_plant_sim.plant.DeaPlant.output_stopped`
    says when it is taken), against the reference sampled at the same instant (``reference_lead`` s
    later with a lead, as the node's parameter of that name does). The command of sample
    k is held over [t_k, t_k+1), or with ``command_delay`` d > 0 over [t_k+d, t_k+d+1) (0 V
    before the first): a loop whose commands arrive d samples late, as a slow transport makes
    them.

    With ``latency`` (e.g. :meth:`~dea_controller.loop.latency_profile.LatencyProfile.sampler`)
    each command takes effect a drawn time after its sample (plus ``command_delay`` samples),
    never before the command before it (a topic delivers in order), and a draw of None leaves
    the sample unanswered: the law never sees it, the last command stays in force, and the law's
    next step measures its dt across the gap, as a controller node that missed a sample does.
    The plant is stepped to each command's arrival and on to the next sample.
    """
    check_run(duration, sample_rate, command_delay)
    if not (math.isfinite(reference_lead) and reference_lead >= 0.0):
        msg = f"reference_lead must be >= 0 s, got {reference_lead}"
        raise ValueError(msg)
    plant = plant if plant is not None else DeaPlant()
    answerer = SampleAnswerer(
        controller,
        voltage_map if voltage_map is not None else VoltageMap(),
        limits if limits is not None else InputLimits(),
    )
    period_ns = round(1e9 / sample_rate)
    lead_ns = round(reference_lead * 1e9)
    n = round(duration * sample_rate) + 1
    record = {
        name: np.zeros(n) for name in ("time", "reference", "measurement", "output", "voltage")
    }
    saturated = np.zeros(n, dtype=bool)
    answered = np.ones(n, dtype=bool)
    in_flight: deque[tuple[int, float]] = deque()  # (ns it takes effect, V), oldest first
    applied, output = 0.0, 0.0  # V in force, N of the last answer
    answerer.reference_lead_ns = lead_ns
    next_reference = 0  # ns: references are added until one is at or past stamp plus lead
    for k in range(n):
        stamp = k * period_ns
        while next_reference - period_ns < stamp + lead_ns:
            answerer.add_reference(next_reference, trajectory.sample(next_reference * 1e-9))
            next_reference += period_ns
        record["time"][k] = stamp * 1e-9
        record["reference"][k] = trajectory.sample(stamp * 1e-9).position
        measurement = plant.measure()
        record["measurement"][k] = measurement
        delay = checked_draw(latency(), k) if latency is not None else 0.0
        if delay is None:  # never answered: the law does not see the sample
            answered[k] = False
            record["output"][k] = output
            record["voltage"][k] = in_flight[-1][1] if in_flight else applied
        else:
            answer = answerer.answer(stamp, measurement, output_stopped=plant.output_stopped)
            assert answer is not None  # every stamp is newer than the last
            output = answer.output
            record["output"][k] = output
            record["voltage"][k] = answer.voltage
            saturated[k] = answer.saturated
            arrival = stamp + command_delay * period_ns + round(delay * 1e9)
            if in_flight:
                arrival = max(arrival, in_flight[-1][0])
            in_flight.append((arrival, answer.voltage))
        # the plant over [t_k, t_k+1): each command from its arrival on
        now, end = stamp, stamp + period_ns
        while in_flight and in_flight[0][0] < end:
            arrival, voltage = in_flight.popleft()
            if arrival > now:
                plant.step(applied, (arrival - now) * 1e-9)
                now = arrival
            applied = voltage
        plant.step(applied, (end - now) * 1e-9)
    return LoopRecord(saturated=saturated, answered=answered, **record)
