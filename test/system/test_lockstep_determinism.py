"""Lockstep runs are deterministic, and are exactly the ROS-free closed loop."""

from __future__ import annotations

import re
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from dea_controller.experiments.regimes import EventPlant, dropouts
from dea_controller.laws import PbsmcController
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.reference import SineTrajectory
from dea_plant_sim.disturbances import Disturbances
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import DeaPlant
from dea_plant_sim.sensor import LaserSensor

from .harness import run_loop

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only

NOISE = {"sensor_noise_std": 2e-7, "sensor_seed": 7}  # so that identical means something
SECONDS = 1.5


def lockstep_run(
    tmp_path: Path, reference_lead: float = 0.0, *, composed: bool = False
) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    run = run_loop(
        tmp_path,
        controller="pbsmc",
        frequency=1.0,
        sim_seconds=SECONDS,
        plant_params=NOISE,
        reference_params={"publish_rate": 1000.0},
        controller_params={"reference_lead": reference_lead},
        composed=composed,
    )
    assert run.finished, run.logs
    end = round(SECONDS * 1e9)
    displacement = sorted(s for s in set(run.listener.displacement) if s[0] <= end)
    command = sorted(s for s in set(run.listener.command) if s[0] <= end)
    assert len(displacement) == len(command) == round(SECONDS * 1000) + 1
    return displacement, command


def test_lockstep_runs_give_identical_data_in_three_processes_and_in_one(tmp_path: Path) -> None:
    """Same parameters (noise included, seeded): every sample and command equal, bit for bit,
    in two runs of the nodes as three processes, and in a run of them composed in one."""
    runs = []
    for name, composed in (("first", False), ("second", False), ("composed", True)):
        (tmp_path / name).mkdir()
        runs.append(lockstep_run(tmp_path / name, composed=composed))
    assert runs[0] == runs[1]
    assert runs[2] == runs[0]


@pytest.mark.parametrize("reference_lead", [0.0, 0.003])
def test_lockstep_nodes_compute_exactly_the_ros_free_loop(
    tmp_path: Path, reference_lead: float
) -> None:
    """plant_sim + reference_generator + pbsmc_controller over DDS (composed in one process:
    the first test ties it to three) == closed_loop.simulate(), with the controller's
    reference_lead too (the law given x_d 3 ms ahead, in both)."""
    displacement, command = lockstep_run(tmp_path, reference_lead, composed=True)
    record = simulate(
        PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0),  # as the node: 0 V = 0 N
        SineTrajectory(1.0e-4, 1.5e-4, 1.0),
        SECONDS,
        plant=DeaPlant(sensor=LaserSensor(noise_std=2e-7, seed=7)),
        reference_lead=reference_lead,
    )
    np.testing.assert_array_equal([p for _, p in displacement], record.measurement)
    np.testing.assert_array_equal([v for _, v in command], record.voltage)
    assert [s for s, _ in displacement] == [round(t * 1e9) for t in record.time]


def test_lockstep_nodes_under_a_push_an_e_stop_and_dropouts_compute_the_ros_free_regime(
    tmp_path: Path,
) -> None:
    """plant_sim's push_*, estop_* and dropout_* parameters do in the nodes' loop what the
    regimes' EventPlant and dropouts do in the ROS-free one: the samples taken (none in a
    silence), and every one and its command, equal bit for bit (noise-free: a silent sample
    draws none). The nodes are composed in one process."""
    disturbances = Disturbances(
        push_force=-3e-3,
        push_start=0.3,
        push_duration=0.3,
        estop_start=0.9,
        estop_duration=0.2,
        dropout_every=0.2,
        dropout_length=0.02,
        dropout_start=0.5,
    )
    run = run_loop(
        tmp_path,
        controller="pbsmc",
        frequency=1.0,
        sim_seconds=SECONDS,
        plant_params={"sensor_noise_std": 0.0, **asdict(disturbances)},
        reference_params={"publish_rate": 1000.0},
        composed=True,
    )
    assert run.finished, run.logs
    end = round(SECONDS * 1e9)
    displacement = sorted(s for s in set(run.listener.displacement) if s[0] <= end)
    command = sorted(s for s in set(run.listener.command) if s[0] <= end)
    record = simulate(
        PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0),
        SineTrajectory(1.0e-4, 1.5e-4, 1.0),
        SECONDS,
        plant=EventPlant(
            DeaModelParams(), disturbances=disturbances, sensor=LaserSensor(noise_std=0.0)
        ),
        latency=dropouts(disturbances, 1000.0),
    )
    taken = record.answered
    # 5 silences of 20 samples from 0.5 s, and the sample at 1.5 s, the sixth's first
    assert int((~taken).sum()) == 101
    assert [s for s, _ in displacement] == [round(t * 1e9) for t in record.time[taken]]
    np.testing.assert_array_equal([p for _, p in displacement], record.measurement[taken])
    np.testing.assert_array_equal([v for _, v in command], record.voltage[taken])
    # the plant ran on past SECONDS to its own end, and counted what it did not take
    counted = re.search(r"(\d+) silent samples", run.logs["plant_sim"])
    assert counted is not None, run.logs["plant_sim"]
    assert int(counted.group(1)) >= 101
