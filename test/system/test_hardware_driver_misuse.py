"""hardware_driver misused as a new user would: stale and replayed commands, every lifecycle
transition from every state, an exception inside the driver. Real processes over real DDS and
loopback UDP, the device emulator the only fake.

Every command the test publishes goes to a driver whose ``dea/voltage_command`` subscription
keeps the newest message only (``LATEST_QOS``): under load the middleware may overwrite one
before the driver takes it, so the counts asserted are those the driver took (all dropped, none
accepted), and the share of those published is reported.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rosbags.highlevel import AnyReader

from dea_controller.experiments.processes import NodeProcess, ros_arguments
from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.experiments.sweep_run import SweepOptions
from dea_controller.experiments.sweep_schedule import run_sweep
from dea_interfaces.contract import DISPLACEMENT_TOPIC, VOLTAGE_COMMAND_TOPIC, set_stamp
from dea_interfaces.msg import Displacement, VoltageCommand
from dea_interfaces.qos import LATEST_QOS

from .hardware_harness import DRIVER, HardwareRun, Seen, emulator, hardware_run
from .harness import env_for, new_domain_id

START = 30.0  # s for a process to come up on a busy machine
DEVICE_PERIOD = 1e-3  # s, the device emulator's default sample period (--rate 1000)
ERROR_LEVEL = 2  # diagnostic_msgs/DiagnosticStatus.ERROR
DROP_KEYS = ("stale", "unknown_stamp", "future")


def diagnostics_after(seen: Seen, reports: int, timeout: float = 10.0) -> dict[str, str]:
    """The driver's diagnostics once ``reports`` more have come (so they cover what was sent)."""
    with seen.changed:
        target = len(seen.diagnostics) + reports
    assert seen.wait(lambda s: len(s.diagnostics) >= target, timeout), "no /diagnostics"
    return seen.latest_diagnostics()


def command_counts(diagnostics: Mapping[str, str]) -> dict[str, int]:
    """The driver's command counters: accepted, and dropped by reason and in total."""
    counts = {reason: int(diagnostics[f"dropped_commands {reason}"]) for reason in DROP_KEYS}
    counts["total"] = int(diagnostics["dropped_commands"])
    counts["accepted"] = int(diagnostics["commands_accepted"])
    return counts


def driver_alone(run: HardwareRun, params: Mapping[str, object]) -> Seen:
    """The driver, active with no controller, its diagnostics every 0.1 s; once reporting."""
    run.start("dea_hardware", DRIVER, {"status_period": 0.1, **params})
    seen = run.side.seen
    assert seen.wait(
        lambda s: bool(s.diagnostics) and s.diagnostics[-1]["state"] == "active", START
    ), run.logs()
    return seen


def command_publisher(run: HardwareRun) -> object:
    publisher = run.side.node.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, 10)
    assert run.side.seen.wait(lambda _s: publisher.get_subscription_count() > 0, START)
    return publisher


def test_commands_stamped_10_s_off_at_1_khz_leave_zero_volts_and_are_counted_by_reason(
    tmp_path: Path, report: list[str]
) -> None:
    """3000 V commands at 1 kHz with the driver running and no controller: stamped 10 s in the
    past (stale) or 10 s ahead (future), none acts: every applied voltage and the device's last
    command are 0 V, and every command the driver took is dropped, counted by its reason."""
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        seen = driver_alone(run, device.driver_params())
        publisher = command_publisher(run)
        sent = {"stale": 0, "future": 0}
        pace = time.monotonic()
        for k in range(1000):
            command = VoltageCommand()
            ahead = k % 2 == 1
            set_stamp(command.header.stamp, time.time_ns() + (10 if ahead else -10) * 10**9)
            command.voltage = 3000.0
            publisher.publish(command)  # type: ignore[attr-defined]
            sent["future" if ahead else "stale"] += 1
            pace += 1e-3
            time.sleep(max(0.0, pace - time.monotonic()))  # a publisher's pace, not a wait
        counts = command_counts(diagnostics_after(seen, 3))
        assert seen.wait(lambda s: len(s.applied) > 100, 10.0)
        with seen.changed:
            applied = [v for _, v in seen.applied]
        device_log = device.stop()
    assert max(applied) == 0.0
    assert "last command: dac_code 0" in device_log, device_log
    assert counts["accepted"] == 0
    assert counts["unknown_stamp"] == 0
    assert 0 < counts["stale"] <= sent["stale"]
    assert 0 < counts["future"] <= sent["future"]
    assert counts["total"] == counts["stale"] + counts["future"]
    report.append(
        f"1000 commands at 1 kHz stamped +-10 s: 0 accepted, applied max {max(applied):g} V; "
        f"dropped stale {counts['stale']}/{sent['stale']}, future {counts['future']}/"
        f"{sent['future']} (the rest overwritten in the keep-last-1 queue)"
    )


def recorded_bag(workdir: Path) -> Path:
    """A 1 s realtime run of this project's loop (reference, PBSMC, plant_sim, recorder) at 4 Hz:
    three whole periods after the first for its metrics, and over a thousand commands."""
    spec = RunSpec("pbsmc", "sine", 0.25, 1.0)  # period, duration (s)
    (result,) = run_sweep(
        [spec], workdir, SweepOptions(mode="realtime"), domain_base=new_domain_id()
    )
    assert result.error is None, result.error
    return Path(result.bag)


def test_a_recorded_bag_replayed_onto_a_running_driver_drives_nothing(
    tmp_path: Path, report: list[str]
) -> None:
    """The recorder's bag of a realtime run, its ``/dea/voltage_command`` published as recorded
    (the raw CDR, at the recorded rate) onto a driver + emulator with no controller: the output
    stays at 0 V and every command the driver took is dropped as stale or unknown."""
    bag = recorded_bag(tmp_path / "recorded")
    topic = "/" + VOLTAGE_COMMAND_TOPIC
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        recorded = [(t, bytes(raw)) for _, t, raw in reader.messages(connections=connections)]
        commanded = [
            reader.deserialize(raw, "dea_interfaces/msg/VoltageCommand").voltage
            for _, raw in recorded[:: max(1, len(recorded) // 100)]
        ]
    assert len(recorded) > 500, len(recorded)
    assert max(commanded) > 100.0  # the run did drive its plant
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        seen = driver_alone(run, device.driver_params())
        publisher = command_publisher(run)
        start, first = time.monotonic(), recorded[0][0]
        for t, raw in recorded:
            time.sleep(max(0.0, start + (t - first) * 1e-9 - time.monotonic()))  # as recorded
            publisher.publish(raw)  # type: ignore[attr-defined]
        replay_s = time.monotonic() - start
        counts = command_counts(diagnostics_after(seen, 3))
        with seen.changed:
            applied = [v for _, v in seen.applied]
        device_log = device.stop()
    assert applied
    assert max(applied) == 0.0
    assert "last command: dac_code 0" in device_log, device_log
    assert counts["accepted"] == 0
    assert counts["future"] == 0
    assert 0 < counts["total"] <= len(recorded)
    assert counts["total"] == counts["stale"] + counts["unknown_stamp"]
    report.append(
        f"bag replay: {len(recorded)} recorded commands (up to {max(commanded):.0f} V) in "
        f"{replay_s:.2f} s onto the driver: 0 accepted, applied max {max(applied):g} V; "
        f"dropped {counts['total']} (stale {counts['stale']}, unknown "
        f"{counts['unknown_stamp']})"
    )


# -- lifecycle misuse ----------------------------------------------------------------------------

TRANSITIONS = {
    "configure": Transition.TRANSITION_CONFIGURE,
    "cleanup": Transition.TRANSITION_CLEANUP,
    "activate": Transition.TRANSITION_ACTIVATE,
    "deactivate": Transition.TRANSITION_DEACTIVATE,
    "unconfigured_shutdown": Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
    "inactive_shutdown": Transition.TRANSITION_INACTIVE_SHUTDOWN,
    "active_shutdown": Transition.TRANSITION_ACTIVE_SHUTDOWN,
}
# the lifecycle's graph: the goal of each valid transition
VALID = {
    "unconfigured": {"configure": "inactive", "unconfigured_shutdown": "finalized"},
    "inactive": {"cleanup": "unconfigured", "activate": "active", "inactive_shutdown": "finalized"},
    "active": {"deactivate": "inactive", "active_shutdown": "finalized"},
    "finalized": {},
}
# how to get from one state to another without leaving the graph (no shutdown)
ROUTE = {
    ("unconfigured", "inactive"): ["configure"],
    ("unconfigured", "active"): ["configure", "activate"],
    ("inactive", "unconfigured"): ["cleanup"],
    ("inactive", "active"): ["activate"],
    ("active", "inactive"): ["deactivate"],
    ("active", "unconfigured"): ["deactivate", "cleanup"],
}


class Lifecycle:
    """Clients of the driver's change_state and get_state services, kept for the whole test.

    A new client's first answer can be lost while discovery completes on a loaded machine
    (rmw: "failed to send response (timeout)"), so each client is warmed up, until answered,
    with a request that changes nothing: get_state, and a transition label nobody has.
    """

    def __init__(self, run: HardwareRun) -> None:
        node = run.side.node
        self._change = node.create_client(ChangeState, f"/{DRIVER}/change_state")
        self._get = node.create_client(GetState, f"/{DRIVER}/get_state")
        for client in (self._change, self._get):
            assert client.wait_for_service(timeout_sec=START), run.logs()
        nothing = ChangeState.Request()
        nothing.transition.label = "no_such_transition"
        for client, request in ((self._get, GetState.Request()), (self._change, nothing)):
            answers = (self._call(client, request, 2.0) for _ in range(10))
            assert any(answer is not None for answer in answers), run.logs()

    @staticmethod
    def _call(client: Any, request: Any, timeout: float) -> Any:
        future = client.call_async(request)
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            client.remove_pending_request(future)
            return None
        return future.result()

    def change(self, transition: str) -> bool:
        request = ChangeState.Request()
        request.transition.id = TRANSITIONS[transition]
        answer = self._call(self._change, request, 10.0)
        assert answer is not None, f"change_state {transition} did not answer"
        return bool(answer.success)

    def state(self) -> str:
        answer = self._call(self._get, GetState.Request(), 10.0)
        assert answer is not None, "get_state did not answer"
        return str(answer.current_state.label)


@pytest.mark.parametrize("last", ["unconfigured", "inactive", "active"])
def test_every_transition_from_every_state_valid_ones_succeed_invalid_ones_answer_false(
    tmp_path: Path, last: str
) -> None:
    """From unconfigured, inactive and active, each of the seven transitions over the
    change_state service: the valid ones succeed and reach their goal (then the test goes back),
    the invalid ones answer ``success: false`` and change nothing; then the shutdown from
    ``last``, and from finalized every transition is refused. The process runs throughout and
    still publishes /diagnostics at the end."""
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        run.start(
            "dea_hardware",
            DRIVER,
            {**device.driver_params(), "autostart": False, "status_period": 0.1},
        )
        seen = run.side.seen
        lifecycle = Lifecycle(run)
        assert lifecycle.state() == "unconfigured"
        current = "unconfigured"
        tried = 0
        for state in ("unconfigured", "inactive", "active"):
            for transition in TRANSITIONS:
                for step in ROUTE.get((current, state), []):
                    assert lifecycle.change(step), (current, step)
                current = state
                goal = VALID[state].get(transition)
                if goal == "finalized":
                    continue  # the shutdowns end the process's lifecycle: one, at the end
                answered = lifecycle.change(transition)
                tried += 1
                assert answered == (goal is not None), (state, transition)
                current = lifecycle.state()
                assert current == (goal or state), (state, transition, current)
                assert run.nodes[DRIVER].returncode is None, run.logs()
        for step in ROUTE.get((current, last), []):
            assert lifecycle.change(step)
        assert lifecycle.change(f"{last}_shutdown")
        assert lifecycle.state() == "finalized"
        for transition in TRANSITIONS:
            assert not lifecycle.change(transition), transition
        assert lifecycle.state() == "finalized"
        diagnostics_after(seen, 5)
        assert run.nodes[DRIVER].returncode is None
        log = run.nodes[DRIVER].output()
    assert tried == 3 * 7 - 3
    assert "Transition is not registered" in log
    assert "Traceback" not in log


# -- no silent death -----------------------------------------------------------------------------

# The driver's entry point with one method patched to raise once a trigger file exists: the
# test decides when the fault strikes (with the loop running), the driver cannot tell it from
# a real bug. argv: trigger file, "module:Class.method", then the node's --ros-args.
INJECTED = """
import os, sys
from importlib import import_module
trigger, target = sys.argv[1], sys.argv[2]
del sys.argv[1:3]
module, _, attribute = target.partition(":")
owner_name, _, method_name = attribute.partition(".")
owner = getattr(import_module(module), owner_name)
original = getattr(owner, method_name)
def failing(*args, **kwargs):
    if os.path.exists(trigger):
        os.unlink(trigger)  # once
        raise RuntimeError("injected fault in " + target)
    return original(*args, **kwargs)
setattr(owner, method_name, failing)
from dea_hardware import hardware_driver_node
sys.exit(hardware_driver_node.main())
"""


class InjectedDriver(NodeProcess):
    """hardware_driver started through ``python -c`` with a fault injected (see INJECTED)."""

    def __init__(
        self, trigger: Path, target: str, params: Mapping[str, object], log: Path, domain: int
    ) -> None:
        self.name = DRIVER
        self.log_path = log
        self._log = log.open("wb")
        command = [sys.executable, "-c", INJECTED, str(trigger), target, *ros_arguments(params)]
        self._process = subprocess.Popen(
            command,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **env_for(domain)},
        )


@pytest.mark.parametrize(
    "target",
    [
        "dea_hardware.links:UdpLink.receive",  # in the I/O thread
        "dea_hardware.driver:HardwareDriver.command",  # in the command callback (executor)
    ],
)
def test_an_exception_in_the_driver_is_zero_volts_error_processing_and_the_process_stays_up(
    tmp_path: Path, target: str, report: list[str]
) -> None:
    """With the loop running, one RuntimeError in the driver's code: 0 V at once (the applied
    voltage and the device's last frame), the node ends unconfigured through ErrorProcessing,
    /diagnostics reports ERROR naming the exception, and the process keeps running."""
    trigger = tmp_path / "raise_now"
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        run.start("dea_controller", "reference_generator", {"frequency": 1.0})
        run.start("dea_controller", "pbsmc_controller", {})
        params = {**device.driver_params(), "status_period": 0.1}
        driver = InjectedDriver(trigger, target, params, tmp_path / "driver.log", run.domain)
        run.nodes[DRIVER] = driver
        seen = run.side.seen
        assert seen.wait(
            lambda s: len(s.displacement) > 1000 and any(v > 100 for _, v in s.applied[-50:]),
            START,
        ), run.logs()
        struck = time.time_ns()
        trigger.touch()

        def faulted(s: Seen) -> bool:
            return bool(s.diagnostics) and "RuntimeError" in s.diagnostics[-1]["internal_error"]

        assert seen.wait(faulted, 10.0), run.logs()
        assert seen.wait(lambda s: s.diagnostics[-1]["state"] == "unconfigured", 10.0)
        assert not trigger.exists()  # it did strike
        # the 0 V applied comes on its own topic: no order with /diagnostics to rely on
        assert seen.wait(lambda s: any(st > struck and v == 0.0 for st, v in s.applied), 10.0)
        with seen.changed:
            after = [(st, v) for st, v in seen.applied if st > struck]
            level = seen.levels[-1]
            diagnostics = dict(seen.diagnostics[-1])
        assert after
        assert after[-1][1] == 0.0
        first_zero = next(st for st, v in after if v == 0.0)
        assert level == ERROR_LEVEL
        assert "INTERNAL_ERROR" in diagnostics["faults"]
        assert f"injected fault in {target}" in diagnostics["internal_error"]
        assert Lifecycle(run).state() == "unconfigured"
        diagnostics_after(seen, 5)  # still reporting
        assert driver.returncode is None, run.logs()
        os.kill(driver.pid, signal.SIGINT)
        assert driver.wait(timeout=15.0) == 0
        device_log = device.stop()
        log = driver.output()
    assert "last command: dac_code 0, output disabled" in device_log, device_log
    assert "INTERNAL ERROR" in log
    assert "error processed: unconfigured" in log
    report.append(
        f"RuntimeError injected in {target.partition(':')[2]}: 0 V "
        f"{(first_zero - struck) * 1e-6:.1f} ms after the trigger file appeared; unconfigured "
        "via ErrorProcessing; process up"
    )


# -- floods --------------------------------------------------------------------------------------


def test_a_controller_answering_every_sample_ten_times_gets_one_frame_per_sample(
    tmp_path: Path, report: list[str]
) -> None:
    """A test controller answers each displacement with a burst of ten commands carrying its
    stamp (0 V and 4 kV in turn, the last 1 kV): of those the driver takes, at most one per
    sample makes a frame (the rest are coalesced, the newest winning), never above 4 kV."""
    burst = [0.0, 4000.0] * 4 + [0.0, 1000.0]
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        run.start("dea_hardware", DRIVER, {**device.driver_params(), "status_period": 0.1})
        seen, node = run.side.seen, run.side.node
        publisher = node.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, 10)
        answered = {"samples": 0}

        def answer(msg: object) -> None:
            for voltage in burst:
                command = VoltageCommand()
                command.header = msg.header  # type: ignore[attr-defined]
                command.voltage = voltage
                publisher.publish(command)
            answered["samples"] += 1

        node.create_subscription(Displacement, DISPLACEMENT_TOPIC, answer, LATEST_QOS)
        assert seen.wait(lambda s: bool(s.diagnostics), START), run.logs()
        before = diagnostics_after(seen, 1)
        started = time.monotonic()
        assert seen.wait(lambda _s: answered["samples"] >= 2000, 60.0), run.logs()
        after = diagnostics_after(seen, 2)
        # the periods the two reports can span: the time between them, a report period each
        periods = (time.monotonic() - started + 2 * 0.1) / DEVICE_PERIOD
        with seen.changed:
            applied = [v for _, v in seen.applied]
    samples = int(after["samples"]) - int(before["samples"])
    frames = int(after["frames_sent"]) - int(before["frames_sent"])
    accepted = int(after["commands_accepted"]) - int(before["commands_accepted"])
    coalesced = int(after["commands_coalesced"]) - int(before["commands_coalesced"])
    assert max(applied) <= 4000.0
    # The premise: bursts reached the driver fresh, and in some sample periods it took more
    # than one of a burst (the rest are overwritten in its keep-last-1 queue: a burst's ten
    # arrive within microseconds). How many it takes depends on the scheduler, not on the
    # driver (a loaded machine answers fewer samples), so only that it happened is asserted.
    assert accepted > 0, (samples, frames, accepted, coalesced)
    assert coalesced > 0, (samples, frames, accepted, coalesced)
    # the commands that made a frame of their own: at most one per sample
    assert accepted - coalesced <= samples + 10, (samples, frames, accepted, coalesced)
    # and every frame: a command's, at most one per sample, or a keepalive, at most one per
    # sample period (when no frame went out for a period: a late answer, a device whose
    # samples come in bursts, as on a loaded machine: 1.12 frames per sample measured there)
    assert frames <= samples + periods + 10, (samples, frames, accepted, coalesced, periods)
    report.append(
        f"10x command bursts: {accepted} fresh commands over {samples} samples -> {frames} "
        f"frames ({frames / samples:.2f} per sample), {coalesced} coalesced"
    )
