"""Bad input to a controller process: never a bad command, the node keeps running, says so."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from dea_controller.processes import NodeProcess
from dea_controller.ros_io import DISPLACEMENT_TOPIC, REFERENCE_QOS, REFERENCE_TOPIC
from dea_interfaces.msg import ControllerState, Displacement, Reference

from .harness import env_for, new_domain_id, ros_side, stamp_ns

PERIOD_NS = 1_000_000
GOOD = 1.0e-4  # m


def stamped(msg_type: type, k: int, **fields: float):  # type: ignore[no-untyped-def]
    msg = msg_type()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * PERIOD_NS, 1_000_000_000)
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize(
    "controller", ["pbsmc_controller", "pid_controller", "open_loop_controller"]
)
def test_hostile_samples_never_reach_the_command(tmp_path: Path, controller: str) -> None:
    """NaN, +-inf and out-of-range displacements and references: every command stays finite
    and in [min_voltage, max_voltage], the state flags each one, the node answers throughout,
    and its log has one line per burst, not one per sample."""
    domain = new_domain_id()
    with ros_side(domain) as side:
        node = NodeProcess(
            "dea_controller", controller, {}, log_path=tmp_path / "c.log", env=env_for(domain)
        )
        try:
            references = side.publisher(Reference, REFERENCE_TOPIC, REFERENCE_QOS)
            displacements = side.publisher(Displacement, DISPLACEMENT_TOPIC)
            side.wait_for_subscribers(DISPLACEMENT_TOPIC)
            side.wait_for_subscribers(REFERENCE_TOPIC)
            side.wait_for_publishers(["dea/controller_state", "dea/voltage_command"])
            bad_reference_at = {60: math.nan, 61: math.inf, 62: 1.0}  # 1 m: out of range
            for k in range(101):
                position = bad_reference_at.get(k, GOOD)
                references.publish(stamped(Reference, k, position=position))
            bad_displacement = {20: math.nan, 21: math.inf, 22: -math.inf, 23: 0.5, 24: -0.5}
            for k in range(101):
                position = bad_displacement.get(k, GOOD * 0.9)
                displacements.publish(stamped(Displacement, k, position=position))
                assert side.listener.wait(lambda lis, n=k + 1: len(lis.state) >= n, 10.0), (
                    f"no answer to sample {k}; log:\n{node.output()}"
                )
            assert node.returncode is None  # still running
        finally:
            node.stop()
    states: list[ControllerState] = side.listener.state
    commands = side.listener.command
    assert len(states) == len(commands) == 101
    assert all(math.isfinite(v) and 0.0 <= v <= 4000.0 for _, v in commands)
    by_stamp = {stamp_ns(s) // PERIOD_NS: s for s in states}
    for k in bad_displacement:
        assert by_stamp[k].input_status & ControllerState.MEASUREMENT_REJECTED
    for k in bad_reference_at:
        assert by_stamp[k].input_status & ControllerState.REFERENCE_REJECTED
    clean = [k for k in range(101) if k not in bad_displacement and k not in bad_reference_at]
    assert all(by_stamp[k].input_status == 0 for k in clean)
    assert by_stamp[100].rejected_inputs == len(bad_displacement) + len(bad_reference_at)
    log = node.output()
    assert log.count("rejected displacement") == 1
    assert log.count("displacements recovered after 5 rejected") == 1
    assert log.count("rejected reference") == 1
