"""Bad input to a controller process: never a bad command, the node keeps running, says so."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from dea_controller.experiments.processes import NodeProcess
from dea_interfaces.contract import DISPLACEMENT_TOPIC, REFERENCE_TOPIC, set_stamp
from dea_interfaces.msg import ControllerState, Displacement, Reference
from dea_interfaces.qos import REFERENCE_QOS

from .harness import env_for, new_domain_id, ros_side, stamp_ns

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only

PERIOD_NS = 1_000_000
WARM_UP = 100  # stamps before the samples under test, for making sure the controller hears us
GOOD = 1.0e-4  # m


def stamped(msg_type: type, k: int, **fields: float):  # type: ignore[no-untyped-def]
    msg = msg_type()
    set_stamp(msg.header.stamp, k * PERIOD_NS)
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
        # use_sim_time: the controller answers each sample only once the reference for its stamp
        # has arrived (as in lockstep), so the test does not race the reference topic
        node = NodeProcess(
            "dea_controller",
            controller,
            {"use_sim_time": True},
            log_path=tmp_path / "c.log",
            env=env_for(domain),
        )
        try:
            references = side.publisher(Reference, REFERENCE_TOPIC, REFERENCE_QOS)
            displacements = side.publisher(Displacement, DISPLACEMENT_TOPIC)
            side.wait_for_subscribers(DISPLACEMENT_TOPIC)
            side.wait_for_subscribers(REFERENCE_TOPIC)
            side.wait_for_publishers(["dea/controller_state", "dea/voltage_command"])
            w = WARM_UP
            bad_reference_at = {w + 60: math.nan, w + 61: math.inf, w + 62: 1.0}  # 1 m: too far
            bad_displacement = {w + 20: math.nan, w + 21: math.inf, w + 22: -math.inf}
            bad_displacement |= {w + 23: 0.5, w + 24: -0.5}  # outside the sensor's +-20 mm
            for k in range(w + 101):
                position = bad_reference_at.get(k, GOOD)
                references.publish(stamped(Reference, k, position=position))
            # Discovery is not symmetric in time: send good samples until one is answered, so
            # that both directions are matched before the samples under test.
            for k in range(w):
                displacements.publish(stamped(Displacement, k, position=GOOD * 0.9))
                if side.listener.wait(lambda lis: bool(lis.state), 0.5):
                    break
            else:
                pytest.fail(f"the controller never answered; log:\n{node.output()}")
            for k in range(w, w + 101):
                position = bad_displacement.get(k, GOOD * 0.9)
                displacements.publish(stamped(Displacement, k, position=position))
                assert side.listener.wait(
                    lambda lis, k=k: stamp_ns(lis.state[-1]) == k * PERIOD_NS, 10.0
                ), f"no answer to sample {k}; log:\n{node.output()}"
            assert node.returncode is None  # still running
        finally:
            node.stop()
    tested = range(w, w + 101)
    states = [s for s in side.listener.state if stamp_ns(s) >= w * PERIOD_NS]
    commands = [v for stamp, v in side.listener.command if stamp >= w * PERIOD_NS]
    assert len(states) == len(commands) == 101
    assert all(math.isfinite(v) and 0.0 <= v <= 4000.0 for v in commands)
    by_stamp = {stamp_ns(s) // PERIOD_NS: s for s in states}
    for k in bad_displacement:
        assert by_stamp[k].input_status & ControllerState.MEASUREMENT_REJECTED
    for k in bad_reference_at:
        assert by_stamp[k].input_status & ControllerState.REFERENCE_REJECTED
    clean = [k for k in tested if k not in bad_displacement and k not in bad_reference_at]
    assert all(by_stamp[k].input_status == 0 for k in clean)
    assert by_stamp[w + 100].rejected_inputs == len(bad_displacement) + len(bad_reference_at)
    log = node.output()
    assert log.count("rejected displacement") == 1
    assert log.count("displacements recovered after 5 rejected") == 1
    assert log.count("rejected reference") == 1
