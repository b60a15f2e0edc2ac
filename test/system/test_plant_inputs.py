"""Hostile commands to plant_sim: counted and applied as the amplifier's lowest voltage, or
clipped to its range; the plant keeps sampling and never reports a non-finite position."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dea_controller.experiments.processes import NodeProcess
from dea_interfaces.contract import DISPLACEMENT_TOPIC, VOLTAGE_COMMAND_TOPIC, set_stamp
from dea_interfaces.msg import VoltageCommand

from .harness import env_for, new_domain_id, ros_side

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only

COMMANDS = [2000.0, math.nan, math.inf, -math.inf, 1e9, -500.0, 3000.0] * 10


def test_non_finite_and_out_of_range_commands_in_lockstep(tmp_path: Path) -> None:
    """Each sample answered with the next hostile command: every sample still comes, finite."""
    domain = new_domain_id()
    stats = tmp_path / "stats.json"
    with ros_side(domain, (DISPLACEMENT_TOPIC,)) as side:
        commands = side.publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC)
        plant = NodeProcess(
            "dea_plant_sim",
            "plant_sim",
            {"mode": "lockstep", "wait_for_subscribers": 1, "stats_file": str(stats)},
            log_path=tmp_path / "plant.log",
            env=env_for(domain),
        )
        try:
            for k, voltage in enumerate(COMMANDS):
                assert side.listener.wait(
                    lambda lis, k=k: any(s == k * 1_000_000 for s, _ in lis.displacement), 30.0
                ), f"sample {k} never came; log:\n{plant.output()}"
                command = VoltageCommand()
                set_stamp(command.header.stamp, k * 1_000_000)
                command.voltage = voltage
                commands.publish(command)
            assert side.listener.wait(
                lambda lis: any(s == len(COMMANDS) * 1_000_000 for s, _ in lis.displacement), 30.0
            )
            assert plant.returncode is None
        finally:
            plant.stop()
    positions = [p for _, p in side.listener.displacement]
    assert all(math.isfinite(p) and -0.02 <= p <= 0.02 for p in positions)
    reported = json.loads(stats.read_text())
    assert reported["non_finite_commands"] == 10 * 3  # NaN, +inf, -inf in each round
    assert "30 non-finite commands" in plant.output()


def test_lockstep_plant_with_a_duration_sends_exactly_its_samples_and_exits(
    tmp_path: Path,
) -> None:
    """``duration:=0.02``: samples for 0..20 ms answered one by one, then exit status 0."""
    domain = new_domain_id()
    with ros_side(domain, (DISPLACEMENT_TOPIC,)) as side:
        commands = side.publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC)
        plant = NodeProcess(
            "dea_plant_sim",
            "plant_sim",
            {"mode": "lockstep", "wait_for_subscribers": 1, "duration": 0.02},
            log_path=tmp_path / "plant.log",
            env=env_for(domain),
        )
        try:
            for k in range(21):
                assert side.listener.wait(
                    lambda lis, k=k: any(s == k * 1_000_000 for s, _ in lis.displacement), 30.0
                ), f"sample {k} never came; log:\n{plant.output()}"
                command = VoltageCommand()
                set_stamp(command.header.stamp, k * 1_000_000)
                command.voltage = 1000.0
                commands.publish(command)
            assert plant.wait(30.0) == 0, plant.output()
        finally:
            plant.stop()
    assert sorted({s for s, _ in side.listener.displacement}) == [k * 1_000_000 for k in range(21)]
    assert "duration reached" in plant.output()
