"""A wall-clock node's exit waits for its last messages' acknowledgements (node_runtime), and
under the suite's Fast DDS profile they come well within that wait."""

from __future__ import annotations

import os
import signal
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
from dea_interfaces.qos import LOOP_QOS

from .harness import env_for, new_domain_id, ros_side

ROUNDS = 3
# s: the heartbeat comes every 0.1 s, so a reader that keeps up acknowledges well within this
# (under Fast DDS's default 3 s heartbeat the rounds after the first could not)
WITHIN = Duration(seconds=1.0)


def test_each_last_message_is_acknowledged_within_the_exit_wait(tmp_path: Path) -> None:
    """A sample to a controller process, then a wait for its acknowledgement, three times: each
    is acknowledged within WITHIN (1 s). Each round starts just after the last acknowledgement,
    i.e. just after a heartbeat, so under Fast DDS's default 3 s heartbeat the rounds after the
    first could not be (a 1 s exit wait then lost a loaded recorder's last messages)."""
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
                acknowledged = publisher.wait_for_all_acked(WITHIN)
                waits.append((acknowledged, time.monotonic() - start))
            assert all(acknowledged for acknowledged, _ in waits), (
                f"rounds (acknowledged, s): {waits}"
            )
        finally:
            node.stop()


def test_an_exit_waits_exit_ack_timeout_for_a_reader_that_does_not_acknowledge(
    tmp_path: Path,
) -> None:
    """plant_sim on the wall clock with ``exit_ack_timeout`` 1.5 s: its readers are this test and a
    controller process, stopped (SIGSTOP) once the samples flow, so it acknowledges nothing
    more. The plant's exit waits the 1.5 s for it (not the 3 s default, not less), then warns
    naming the topic, and exits 0."""
    domain = new_domain_id()
    with ros_side(domain, topics=(DISPLACEMENT_TOPIC,)) as side:
        reader = NodeProcess(
            "dea_controller", "pid_controller", log_path=tmp_path / "c.log", env=env_for(domain)
        )
        plant = NodeProcess(
            "dea_plant_sim",
            "plant_sim",
            {
                "mode": "realtime",
                "duration": 2.0,
                "wait_for_subscribers": 2,
                "exit_ack_timeout": 1.5,
            },
            log_path=tmp_path / "p.log",
            env=env_for(domain),
        )
        try:
            assert side.listener.wait(lambda s: len(s.displacement) > 0, 60.0), plant.output()
            os.kill(reader.pid, signal.SIGSTOP)
            assert plant.wait(timeout=60.0) == 0, plant.output()
        finally:
            os.kill(reader.pid, signal.SIGCONT)
            reader.stop()
            plant.stop()
    stamps = {}
    for line in plant.output().splitlines():
        for event in ("duration reached", "not acknowledged within 1.5 s"):
            if event in line:
                stamps[event] = float(line.split("[")[2].split("]")[0])
    assert set(stamps) == {"duration reached", "not acknowledged within 1.5 s"}, plant.output()
    assert "/dea/displacement" in plant.output().split("not acknowledged within 1.5 s")[1]
    waited = stamps["not acknowledged within 1.5 s"] - stamps["duration reached"]
    assert 1.4 <= waited < 2.9, plant.output()  # 3 s: the default, not honoured
