"""A wall-clock node's exit waits for its last messages' acknowledgements (node_runtime), and
under the suite's Fast DDS profile they come well within that wait."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from rclpy.duration import Duration

from dea_controller.experiments.processes import (
    FASTDDS_PROFILE_VARIABLE,
    NodeProcess,
    find_share,
)
from dea_interfaces.contract import DISPLACEMENT_TOPIC, set_stamp
from dea_interfaces.msg import Displacement
from dea_interfaces.node_runtime import ACK_TIMEOUT
from dea_interfaces.qos import LOOP_QOS

from .harness import env_for, new_domain_id, ros_side

ROUNDS = 3


def test_each_last_message_is_acknowledged_within_the_exit_wait(tmp_path: Path) -> None:
    """A sample to a controller process, then a wait for its acknowledgement, three times: each
    is acknowledged within ACK_TIMEOUT. Each round starts just after the last acknowledgement,
    i.e. just after a heartbeat, so under Fast DDS's default 3 s heartbeat the rounds after the
    first could not be (its 1 s exit wait then lost a loaded recorder's last messages)."""
    installed = find_share("dea_interfaces") / "config" / "fastdds_profile.xml"
    if os.environ.get(FASTDDS_PROFILE_VARIABLE) != str(installed):
        pytest.skip("this process runs under another Fast DDS profile (source env.sh)")
    domain = new_domain_id()
    with ros_side(domain, topics=()) as side:
        node = NodeProcess(
            "dea_controller", "pid_controller", log_path=tmp_path / "c.log", env=env_for(domain)
        )
        try:
            publisher = side.publisher(Displacement, DISPLACEMENT_TOPIC, LOOP_QOS)
            deadline = time.monotonic() + 30.0
            # matched from the writer's side: with no reader matched, a wait is trivially done
            while publisher.get_subscription_count() < 1:
                assert time.monotonic() < deadline, f"never matched; log:\n{node.output()}"
                time.sleep(0.02)
            sample = Displacement()
            publisher.publish(sample)
            assert publisher.wait_for_all_acked(Duration(seconds=30.0)), "never acknowledged"
            waits = []
            for k in range(1, ROUNDS + 1):
                set_stamp(sample.header.stamp, k * 1_000_000)
                publisher.publish(sample)
                start = time.monotonic()
                acknowledged = publisher.wait_for_all_acked(ACK_TIMEOUT)
                waits.append((acknowledged, time.monotonic() - start))
            assert all(acknowledged for acknowledged, _ in waits), (
                f"rounds (acknowledged, s): {waits}"
            )
        finally:
            node.stop()
