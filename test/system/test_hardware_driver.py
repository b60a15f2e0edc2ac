"""hardware_driver as its own process against the device emulator (or a test acting as the
device) over real loopback UDP and a real pseudo-terminal: it swaps in for plant_sim, survives
hostile frames, and every fault ends at 0 V.

Timing bounds here are the safety layer's own (command_timeout, sample_timeout) plus one
sample, plus ALLOWANCE for DDS delivery and scheduling on a shared two-core machine; the measured
figures are printed in the test summary.
"""

from __future__ import annotations

import json
import os
import random
import select
import signal
import socket
import subprocess
import time
import tty
from pathlib import Path
from typing import Any

import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from dea_controller.experiments.processes import NodeProcess
from dea_controller.recording.bag_reader import node_parameters, read_bag
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import FRAME_SIZE, Sample, encode_sample, slip_encode
from dea_interfaces.contract import APPLIED_VOLTAGE_TOPIC, DISPLACEMENT_TOPIC, REFERENCE_TOPIC
from dea_interfaces.msg import ControllerState
from rigkit.fuzz import extreme_frames
from rigkit.wire_tap import udp_kernel_drops

from .hardware_harness import (
    DRIVER,
    HardwareRun,
    Seen,
    emulator,
    hardware_run,
    loop_running,
    start_loop,
    zero_after,
)
from .harness import env_for, new_domain_id, sweep_cli

ALLOWANCE = 0.05  # s: DDS delivery and scheduling, beyond the driver's own bound
SAMPLE_PERIOD = 1e-3  # s, the emulator's and the driver's default
TIMEOUT = 0.05  # s, command_timeout and sample_timeout (defaults)
RIG = RigScaling()
START = 30.0  # s for a loop to come up on a busy machine


def held_at_zero(seen: Seen, since_ns: int, count: int) -> bool:
    """``count`` applied voltages after ``since_ns``, every one 0 V."""
    with seen.changed:
        after = [v for s, v in seen.applied if s > since_ns]
    return len(after) >= count and all(v == 0.0 for v in after)


# -- swap ---------------------------------------------------------------------------------------


def swap_run(
    workdir: Path, backend: str, *args: str
) -> tuple[dict[str, Any], dict[str, Any], str, str]:
    """One ``sweep --plant hardware`` run against a fresh emulator: (run summary, the driver's
    loop statistics, sweep output, the emulator's last line)."""
    with emulator(backend, "--realtime-priority", "60") as device:
        workdir.mkdir()
        params = workdir / "rig.yaml"
        lines = [f"    {k}: {json.dumps(v)}" for k, v in device.driver_params().items()]
        params.write_text(f"{DRIVER}:\n  ros__parameters:\n" + "\n".join(lines) + "\n")
        run, stats, output = sweep_run(
            workdir / "sweep", "hardware", "--params-file", str(params), *args
        )
        device_log = device.stop()
    return run, stats, output, device_log.strip().splitlines()[-1]


def sweep_run(out: Path, plant: str, *args: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    """One realtime ``sweep`` run of PBSMC at 1 Hz on ``plant``, SCHED_FIFO 50 for the loop:
    (run summary, the plant's loop statistics, sweep output)."""
    done = sweep_cli(
        *("--realtime", "--plant", plant, "--controllers", "pbsmc", "--frequencies", "1"),
        *("--output", str(out), "--realtime-priority", "50", *args),
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plant"] == plant
    (run,) = summary["runs"]
    stats_file = out / "logs" / f"{Path(run['bag']).name}_plant_stats.json"
    assert stats_file.exists(), done.stdout + done.stderr  # the plant ran the loop to its end
    stats = json.loads(stats_file.read_text())
    assert stats["mode"] == ("realtime" if plant == "sim" else plant)
    assert 0 < stats["answered"] <= stats["samples"], stats
    plant_node = "plant_sim" if plant == "sim" else DRIVER
    # the loop's nodes' processes (composed: one)
    processes = ("composed_loop",) if "--compose" in args else ("reference_generator",)
    if "--compose" not in args:
        processes += ("pbsmc_controller", plant_node)
    for process in processes:
        log = (out / "logs" / f"{Path(run['bag']).name}_{process}.log").read_text()
        assert "SCHED_FIFO priority 50" in log, (process, log)
    return run, stats, done.stdout + done.stderr


@pytest.mark.parametrize(
    ("backend", "layout"), [("udp", ()), ("serial", ("--compose",))], ids=["udp", "serial-composed"]
)
def test_swap_for_plant_sim_closes_the_loop_through_the_driver_within_its_limits(
    tmp_path: Path, backend: str, layout: tuple[str, ...], report: list[str]
) -> None:
    """``sweep --plant hardware``: the reference, PBSMC and the recorder of a plant_sim run,
    with hardware_driver and the emulator in the plant's place, in realtime at 1 Hz; over UDP
    with each node a process, over a serial link with the loop's nodes composed in one.

    What the loop guarantees on any machine: the driver answers the device's samples, every
    applied voltage is within 0-4000 V and none precedes the run's first sample, the driver's
    parameters and the whole reference are in the bag. How well it tracks depends on how well
    the machine keeps a 1 kHz schedule, so the figures are printed here and measured by
    ``python bench/rig_swap_bench.py``, not asserted.
    """
    run, stats, output, device_log = swap_run(tmp_path / "swap", backend, *layout)
    figures = (
        "no metrics: " + run["error"]
        if run["error"]
        else f"e_m {run['e_m']:.2f} %, e_rms {run['e_rms']:.2f} %"
    )
    report.append(
        f"hardware_driver + emulator over {backend}{' composed' if layout else ''}, PBSMC 1 Hz "
        "realtime: "
        f"{stats['within_period']:.1%} of commands within one period, latency median "
        f"{stats['latency_median'] * 1e3:.2f} ms, longest gap between samples "
        f"{stats['longest_sample_gap'] * 1e3:.0f} ms; {figures}; {device_log}"
    )
    applied, displacement = "/" + APPLIED_VOLTAGE_TOPIC, "/" + DISPLACEMENT_TOPIC
    stamps = ["header.stamp.sec", "header.stamp.nanosec"]
    contents = read_bag(Path(run["bag"]), {applied: ["voltage", *stamps], displacement: stamps})
    assert contents.counts[applied] > 1000, output
    # A recorder starved on a loaded machine may lose messages the publishers' history no
    # longer holds, but not these two: the reference (transient local, deep) to its last
    # sample (the generator waits for its acknowledgement when stopped), and no applied
    # voltage from before the run's first sample (none is published while the driver waits
    # for its readers, so none reaches the bag by the luck of discovery)
    reference = "/" + REFERENCE_TOPIC
    assert run["written"][reference] == run["published"][reference], output
    first = {
        topic: min(contents.fields[topic][stamps[0]] + contents.fields[topic][stamps[1]] * 1e-9)
        for topic in (applied, displacement)
    }
    assert first[applied] >= first[displacement] - 0.002, first
    assert min(contents.fields[applied]["voltage"]) >= 0.0
    assert max(contents.fields[applied]["voltage"]) <= 4000.0
    assert node_parameters(contents)[DRIVER]["backend"] == backend


# -- hostile input -------------------------------------------------------------------------------


SESSION = 900_000  # the boot session of the test acting as the device
UNCONFIRMED = 2  # a session's first two frames, before the third adopts it
FORGED = 2000  # valid-CRC frames with extreme fields sent to the driver


def frame(sequence: int, position: float = 1e-4, session: int = SESSION) -> bytes:
    return encode_sample(
        Sample(RIG.adc_code(position), sequence, sequence * 1_000_000, session=session)
    )


def hostile_frames(sequence: int) -> dict[str, bytes]:
    """One frame of each kind a receiver must drop, by the reason it is dropped for."""
    good = bytearray(frame(sequence))
    corrupt = bytearray(good)
    corrupt[7] ^= 0x40
    wrong_version = bytearray(good)
    wrong_version[4] = 9
    return {
        "magic": b"XXXX" + bytes(good[4:]),
        "length": bytes(good[:10]),
        "checksum": bytes(corrupt),
        "version": bytes(wrong_version),
        "out_of_order": frame(max(1, sequence - 5)),
        "stale_session": frame(sequence + 1, session=SESSION - 1),  # an earlier boot's
        # one valid frame of a far-future session (corrupted, passing the CRC): no hijack
        # (at the ADC's rail: taken as a sample, it would latch SENSOR_FAULT)
        "unconfirmed_session": frame(2**32 - 1, position=1.0, session=SESSION + 2**30),
        "wrong_session": frame(sequence + 1, session=0),
    }


def drop_counts(diagnostics: dict[str, str]) -> dict[str, int]:
    return {
        k.removeprefix("dropped "): int(v)
        for k, v in diagnostics.items()
        if k.startswith("dropped ")
    }


def test_hostile_datagrams_are_dropped_counted_and_survived(
    tmp_path: Path, report: list[str]
) -> None:
    """Malformed, truncated, wrong-checksum, wrong-version, replayed, earlier-boot, session-0
    and far-future-session datagrams, then 2000 random ones and 2000 with a valid CRC and
    extreme fields: each dropped and counted by reason; samples keep flowing. A stranger's
    valid frames never reach the driver (the kernel discards them)."""
    device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    device.bind(("127.0.0.1", 0))
    device.settimeout(10.0)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with hardware_run(tmp_path) as run:
        port = device.getsockname()[1]
        run.start(
            "dea_hardware",
            DRIVER,
            {"udp.local_port": 0, "udp.device_port": port, "status_period": 0.1},
        )
        _, driver_address = device.recvfrom(64)  # its keepalive frames say where it listens
        # discovered (its /diagnostics reach this node), or its first samples go unheard
        assert run.side.seen.wait(lambda s: bool(s.diagnostics), START), run.logs()
        sent: dict[str, int] = {"unconfirmed_session": UNCONFIRMED}
        from_stranger = 0
        sequence = 0
        for k in range(300):
            sequence += 1
            device.sendto(frame(sequence), driver_address)
            if k % 10 == 5:
                for reason, bad in hostile_frames(sequence).items():
                    device.sendto(bad, driver_address)
                    sent[reason] = sent.get(reason, 0) + 1
                # discarded by the kernel (the driver's socket is connected to the device)
                stranger.sendto(frame(sequence + 1000), driver_address)
                from_stranger += 1
            time.sleep(SAMPLE_PERIOD)  # a device's pace, not a wait for an event
        rng = random.Random(4)
        for k in range(2000):
            junk = rng.randbytes(rng.choice([0, 1, 23, FRAME_SIZE, 25, 100]))
            device.sendto(junk, driver_address)
            if k % 20 == 19:  # 20 kHz of junk: not more than a socket buffer holds
                time.sleep(SAMPLE_PERIOD)
        # frames that pass the CRC, with extreme fields, some near this device's session
        for k, forged in enumerate(extreme_frames(FORGED, seed=12, sessions=(SESSION,))):
            device.sendto(forged, driver_address)
            if k % 20 == 19:
                time.sleep(SAMPLE_PERIOD)
        before = len(run.side.seen.displacement)
        for _ in range(200):  # the node still takes valid samples
            sequence += 1
            device.sendto(frame(sequence), driver_address)
            time.sleep(SAMPLE_PERIOD)
        seen = run.side.seen
        assert seen.wait(lambda s: len(s.displacement) >= before + 150, 10.0), run.logs()
        # every datagram is a sample taken or a drop counted (a forged one may pass as a sample)
        # (the genuine frames: sequence of them, of which the first UNCONFIRMED are in sent)
        expected_total = sum(sent.values()) - UNCONFIRMED + 2000 + FORGED + sequence

        # less those the kernel dropped before the driver could read them (a busy machine)
        lost = udp_kernel_drops(driver_address[1])

        def all_counted(s: Seen) -> bool:
            latest = s.diagnostics[-1] if s.diagnostics else {}
            counted = int(latest.get("dropped", 0)) + int(latest.get("samples", 0))
            return counted + lost >= expected_total

        assert seen.wait(all_counted, 10.0), (lost, seen.latest_diagnostics())
        latest = seen.latest_diagnostics()
        counts = drop_counts(latest)
        for reason, n in sent.items():
            assert counts[reason] >= n, (reason, counts)
        assert from_stranger > 0
        assert counts.get("foreign_source", 0) == 0, counts  # none of the stranger's came in
        report.append(
            f"hardware_driver over UDP, {expected_total} datagrams (hostile, random, "
            f"{FORGED} valid-CRC forged, genuine): {lost} lost in the kernel's buffer, "
            f"{latest['samples']} samples taken, dropped "
            + ", ".join(f"{reason} {n}" for reason, n in sorted(counts.items()))
        )
        assert int(latest["dropped"]) + int(latest["samples"]) + lost == expected_total
        assert seen.latest_diagnostics()["bad_samples"] == "0"  # no forged sample got through
        assert run.nodes[DRIVER].returncode is None
    device.close()
    stranger.close()


def test_hostile_serial_bytes_are_dropped_counted_and_survived(tmp_path: Path) -> None:
    """Over a pty pair: bad SLIP escapes, a lost END, bad checksums, short and replayed frames,
    then 20 kB of random bytes; each counted, and valid frames still get through."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)

    def put(data: bytes) -> None:  # as a UART does: wait while the other end's buffer is full
        while data:
            _, writable, _ = select.select([], [master], [], 10.0)
            assert writable, "the driver stopped reading the port"
            try:
                data = data[os.write(master, data) :]
            except BlockingIOError:
                continue

    def drain() -> None:  # the driver's commands: a device reads them
        try:
            while os.read(master, 4096):
                pass
        except BlockingIOError:
            pass

    with hardware_run(tmp_path) as run:
        run.start(
            "dea_hardware",
            DRIVER,
            {"backend": "serial", "serial.port": os.ttyname(slave), "status_period": 0.1},
        )
        seen = run.side.seen
        sent = {
            "framing": 0,
            "checksum": 0,
            "length": 0,
            "out_of_order": 0,
            "stale_session": 0,
            "unconfirmed_session": UNCONFIRMED,
        }
        sequence = 0

        def stream(samples: int, with_hostile: bool) -> None:
            nonlocal sequence
            for k in range(samples):
                sequence += 1
                put(slip_encode(frame(sequence)))
                if with_hostile and k % 10 == 5:
                    bad = hostile_frames(sequence)
                    put(slip_encode(bad["checksum"]))
                    put(slip_encode(bad["length"]))
                    put(slip_encode(bad["out_of_order"]))
                    put(slip_encode(bad["stale_session"]))
                    put(bytes([0xC0, 0x41, 0xDB, 0x00, 0xC0]))  # bad escape
                    put(bytes([0xC0]) + bytes(200))  # an END lost, then the next
                    sent["checksum"] += 1
                    sent["length"] += 1
                    sent["out_of_order"] += 1
                    sent["stale_session"] += 1
                    sent["framing"] += 2
                drain()
                time.sleep(SAMPLE_PERIOD)  # a device's pace, not a wait for an event

        assert seen.wait(lambda s: bool(s.diagnostics), START), run.logs()
        stream(300, with_hostile=True)
        assert seen.wait(
            lambda s: all(drop_counts(s.diagnostics[-1]).get(r, 0) >= n for r, n in sent.items()),
            10.0,
        ), (sent, seen.latest_diagnostics())
        assert drop_counts(seen.latest_diagnostics()) == sent
        rng = random.Random(5)
        for _ in range(20):
            put(rng.randbytes(1000))
            drain()
        before = len(seen.displacement)
        stream(200, with_hostile=False)
        assert seen.wait(lambda s: len(s.displacement) >= before + 150, 10.0), run.logs()
        assert run.nodes[DRIVER].returncode is None
    os.close(master)
    os.close(slave)


# -- faults --------------------------------------------------------------------------------------


def kill_and_measure(
    run: HardwareRun,
    victim: subprocess.Popen[str] | NodeProcess,
    bound: float,
    how: int,
    *,
    link_lost: bool = False,
) -> float:
    """Signal ``victim`` mid-run; the s from then until the applied voltage is 0 V for good.

    For good: 200 frames at 0 V after the longest the bound allows; or, with ``link_lost``
    (no frame can be sent any more), the link reported down and the voltages applied since
    the kill ending at 0 V. Since the kill: the loop may have been at 0 V when it came (the
    trough of the reference), and the link-down status can arrive before the driver's 0 V on
    its own topic (two topics: nothing orders one's messages after the other's).
    """
    seen = run.side.seen
    assert seen.wait(loop_running, START), run.logs()
    t_kill = time.time_ns()
    os.kill(victim.pid, how)
    settled = t_kill + round((bound + SAMPLE_PERIOD + ALLOWANCE) * 1e9)

    def for_good(s: Seen) -> bool:
        if link_lost:
            return s.diagnostics[-1]["link"] == "down" and zero_after(s, t_kill) is not None
        return held_at_zero(s, settled, 200)

    held = seen.wait(for_good, 10.0)
    history = " ".join(
        f"{(st - t_kill) * 1e-6:.1f} ms: {v:.0f} V" for st, v in seen.applied if st > t_kill
    )
    assert held, f"the applied voltage after the kill: {history[:2000]}"
    first_zero = zero_after(seen, t_kill)
    assert first_zero is not None, history[:2000]
    return (first_zero - t_kill) * 1e-9


def test_a_device_that_goes_silent_brings_zero_volts_within_the_sample_timeout(
    tmp_path: Path, report: list[str]
) -> None:
    """SIGSTOP of the emulator (no sample arrives, as with a cut cable): 0 V within
    sample_timeout + one sample; SIGCONT: the loop resumes by itself (not latched)."""
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        start_loop(run, device)
        elapsed = kill_and_measure(run, device.process, TIMEOUT, signal.SIGSTOP)
        seen = run.side.seen
        assert seen.wait(lambda s: "SAMPLE_TIMEOUT" in s.diagnostics[-1]["faults"], 5.0)
        t_resume = time.time_ns()
        os.kill(device.process.pid, signal.SIGCONT)
        assert seen.wait(lambda s: any(st > t_resume and v > 0 for st, v in s.applied), 10.0)
        report.append(
            f"UDP device silent -> 0 V after {elapsed * 1e3:.1f} ms (sample_timeout "
            f"{TIMEOUT * 1e3:g} ms + one sample); output resumed on SIGCONT"
        )
        assert elapsed <= TIMEOUT + SAMPLE_PERIOD + ALLOWANCE


def test_a_serial_port_that_vanishes_is_zero_volts_and_the_node_keeps_running(
    tmp_path: Path, report: list[str]
) -> None:
    """kill -9 of the emulator closes the pty: link lost, 0 V, diagnostics say so, node runs."""
    with emulator("serial") as device, hardware_run(tmp_path) as run:
        start_loop(run, device, {"reconnect_period": 0.2, "status_period": 0.1})
        elapsed = kill_and_measure(run, device.process, TIMEOUT, signal.SIGKILL, link_lost=True)
        seen = run.side.seen
        assert seen.levels[-1] == 2  # ERROR
        assert "LINK_DOWN" in seen.latest_diagnostics()["faults"]
        assert seen.wait(lambda s: len(s.diagnostics) > 20, 10.0)  # still reporting
        assert run.nodes[DRIVER].returncode is None
        assert "device link lost" in run.nodes[DRIVER].output()
        report.append(f"serial port vanished -> 0 V after {elapsed * 1e3:.1f} ms; node running")
        assert elapsed <= TIMEOUT + SAMPLE_PERIOD + ALLOWANCE


def flagged_and_rested(seen: Seen, after_ns: int, count: int) -> bool:
    """``count`` samples stamped after ``after_ns`` say output_stopped, and the controller's
    states answering them say OUTPUT_STOPPED (its law rests)."""
    flagged = {st for st, stop in seen.stopped if st > after_ns and stop}
    rested = {st for st, status in seen.states if status & ControllerState.OUTPUT_STOPPED}
    return len(flagged & rested) >= count


def answered_unflagged_after(seen: Seen, after_ns: int, count: int) -> bool:
    """The last ``count`` samples after ``after_ns`` carry no stop flag, nor their answers."""
    samples = [(st, stop) for st, stop in seen.stopped if st > after_ns]
    states = [(st, status) for st, status in seen.states if st > after_ns]
    return (
        len(samples) >= count
        and len(states) >= count
        and not any(stop for _, stop in samples[-count:])
        and not any(status & ControllerState.OUTPUT_STOPPED for _, status in states[-count:])
    )


def test_emergency_stop_holds_zero_volts_until_reset(tmp_path: Path) -> None:
    """The service and the topic latch 0 V while the controller keeps commanding; only
    ~/reset lets the output back up. Meanwhile the samples say the output is stopped and the
    controller rests its law on them; after the reset neither says so.

    Each "latched from here" moment is taken from the stop's own effect, never from a 0 V
    frame (the controller may command 0 V itself): the service's answer (it comes after the
    stop ran), and for the topic the first /diagnostics report naming EMERGENCY_STOP after
    one that did not.
    """

    def stopped(s: Seen) -> bool:
        return "EMERGENCY_STOP" in s.diagnostics[-1]["faults"]

    with emulator("udp") as device, hardware_run(tmp_path) as run:
        start_loop(run, device, {"status_period": 0.1})
        seen, side = run.side.seen, run.side
        assert seen.wait(loop_running, START), run.logs()
        answer = side.call(Trigger, f"/{DRIVER}/emergency_stop", Trigger.Request())
        latched = time.time_ns()
        assert answer.success
        assert seen.wait(lambda s: held_at_zero(s, latched, 500), 10.0), run.logs()
        assert seen.wait(stopped, 5.0)
        # the samples say the output is stopped, and the controller rests on them
        assert seen.wait(lambda s: flagged_and_rested(s, latched, 200), 10.0), run.logs()
        side.call(Trigger, f"/{DRIVER}/reset", Trigger.Request())
        reset = time.time_ns()
        assert seen.wait(lambda s: any(st > reset and v > 100.0 for st, v in s.applied), 10.0)
        assert seen.wait(lambda s: not stopped(s), 5.0)
        assert seen.wait(lambda s: answered_unflagged_after(s, reset, 200), 10.0), run.logs()
        publisher = side.node.create_publisher(Bool, "dea/emergency_stop", 10)
        assert seen.wait(lambda _s: publisher.get_subscription_count() > 0, 10.0)
        publisher.publish(Bool(data=True))
        assert seen.wait(stopped, 5.0)
        latched = time.time_ns()
        assert seen.wait(lambda s: held_at_zero(s, latched, 500), 10.0)
        assert "EMERGENCY STOP (dea/emergency_stop)" in run.nodes[DRIVER].output()


def lifecycle(run: HardwareRun, transition: int) -> None:
    request = ChangeState.Request()
    request.transition.id = transition
    assert run.side.call(ChangeState, f"/{DRIVER}/change_state", request).success


def state(run: HardwareRun) -> str:
    answer = run.side.call(GetState, f"/{DRIVER}/get_state", GetState.Request(), asks=3)
    return str(answer.current_state.label)


def test_lifecycle_configure_activate_deactivate_cleanup_shutdown(tmp_path: Path) -> None:
    """autostart:=false waits unconfigured; inactive sends only 0 V and publishes no sample;
    active closes the loop; deactivate drives 0 V; cleanup closes the link; configure again."""
    with emulator("udp") as device, hardware_run(tmp_path) as run:
        start_loop(run, device, {"autostart": False})
        seen = run.side.seen
        assert state(run) == "unconfigured"
        lifecycle(run, Transition.TRANSITION_CONFIGURE)
        assert state(run) == "inactive"
        assert seen.wait(lambda s: len(s.applied) > 200, 10.0)
        assert not seen.displacement
        assert all(v == 0.0 for _, v in seen.applied)
        lifecycle(run, Transition.TRANSITION_ACTIVATE)
        assert seen.wait(loop_running, START), run.logs()
        lifecycle(run, Transition.TRANSITION_DEACTIVATE)
        deactivated = time.time_ns()
        assert seen.applied[-1][1] == 0.0 or seen.wait(lambda s: s.applied[-1][1] == 0.0, 5.0)
        assert seen.wait(lambda s: held_at_zero(s, deactivated, 200), 10.0)
        samples = len(seen.displacement)
        lifecycle(run, Transition.TRANSITION_CLEANUP)
        assert state(run) == "unconfigured"
        assert seen.wait(lambda s: s.diagnostics[-1]["link"] == "closed", 5.0)
        assert len(seen.displacement) <= samples + 5  # none after deactivate (in flight only)
        lifecycle(run, Transition.TRANSITION_CONFIGURE)  # the port can be bound again
        lifecycle(run, Transition.TRANSITION_ACTIVATE)
        assert seen.wait(lambda s: len(s.displacement) > samples + 500, START)
        lifecycle(run, Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert state(run) == "finalized"
        device_log = device.stop()
    assert "last command: dac_code 0, output disabled" in device_log


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_driver_at_zero_volts(tmp_path: Path, how: int) -> None:
    """SIGINT/SIGTERM mid-run: the driver's last frame is 0 V with the output disabled."""
    with emulator("udp", "--watchdog", "1000") as device, hardware_run(tmp_path) as run:
        start_loop(run, device)
        assert run.side.seen.wait(loop_running, START), run.logs()
        driver = run.nodes[DRIVER]
        os.kill(driver.pid, how)
        assert driver.wait(timeout=15.0) == 0
        device_log = device.stop()
    assert "last command: dac_code 0, output disabled" in device_log, device_log
    assert "0 V sent, link closed" in driver.output()


@pytest.mark.no_loop
@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ({"safety.max_voltage": 5000.0}, "above the absolute ceiling 4500.0 V"),
        ({"safety.command_max_age": 0.0005}, "safety.command_max_age 0.0005 s is below one"),
        ({"safety.command_max_age": 0.1}, "exceeds command_timeout 0.05 s"),
        (
            {"safety.command_max_age": 0.0},
            "hardware_driver: safety.command_max_age must be > 0 s, got 0.0",
        ),
        ({"backend": "can"}, "backend must be one of udp, serial"),
        ({"sample_rate": 0.0}, "hardware_driver: sample_rate must be > 0 Hz, got 0.0"),
        ({"backend": "serial", "serial.port": "/dev/no_such_port"}, "autostart failed"),
    ],
)
def test_bad_parameters_are_refused_with_the_reason(
    tmp_path: Path, params: dict[str, object], reason: str
) -> None:
    domain = new_domain_id()
    node = NodeProcess(
        "dea_hardware", DRIVER, params, log_path=tmp_path / "driver.log", env=env_for(domain)
    )
    assert node.wait(timeout=30.0) == 2
    assert reason in node.output()


def test_an_unopenable_port_fails_configure_and_the_node_waits(tmp_path: Path) -> None:
    """autostart:=false: configure fails with the reason; the node stays unconfigured."""
    with hardware_run(tmp_path) as run:
        run.start(
            "dea_hardware",
            DRIVER,
            {"autostart": False, "backend": "serial", "serial.port": "/dev/no_such_port"},
        )
        request = ChangeState.Request()
        request.transition.id = Transition.TRANSITION_CONFIGURE
        assert not run.side.call(ChangeState, f"/{DRIVER}/change_state", request).success
        assert state(run) == "unconfigured"
        assert "cannot open serial port /dev/no_such_port" in run.nodes[DRIVER].output()
