"""The reliability experiments on the rig's safety, measured at the device (ROS: a node listens).

A wire tap (:mod:`rigkit.wire_tap`) sits between ``hardware_driver`` and ``device_emulator``
(each its own process, talking the real wire protocol over loopback UDP or a pseudo-terminal),
forwards every frame and records it with its arrival time. The experiments:

- :func:`hostile`: voltage commands published over DDS to a running driver (NaN, +-inf,
  negative, huge, tiny, denormal, 0 <-> 4 kV steps, 10x bursts, stale, future and unknown
  stamps); counted at the tap: frames above the ceiling, and steps faster than the slew limit.
- :func:`fuzz`: frames injected into the driver (as if from the device) or into the device
  (as if from the driver), over UDP or serial (:func:`rigkit.fuzz.fuzz_frames`); counted:
  crashes, and what each end dropped by reason.
- :func:`kill_trials`: kill -9 of the controller or of the driver mid-run, N trials; at the
  device, the time from the kill to 0 V (the driver's command frame at 0 V as the device
  prints it, or the instant the device's own watchdog drove 0 V, on the machine's monotonic
  clock), and the share within ``command_timeout`` + one sample.
- :func:`reboot_trials`: the device killed and started again under a running loop, N trials,
  over UDP or serial: the time from the new device's first word to the loop applying voltage.

``bench/reliability.py`` runs them with many trials and writes the figures;
``test/system/test_reliability.py`` runs them with few and asserts the properties.
"""

from __future__ import annotations

import bisect
import collections
import contextlib
import functools
import math
import random
import re
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray

from dea_controller.experiments.processes import NodeProcess
from dea_controller.experiments.run_monitor import BackgroundNode
from dea_hardware.safety import SafetyConfig
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import FrameError, decode_command, decode_sample
from dea_interfaces.contract import (
    APPLIED_VOLTAGE_TOPIC,
    DISPLACEMENT_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    set_stamp,
    stamp_to_ns,
)
from dea_interfaces.msg import Displacement, VoltageCommand
from dea_interfaces.qos import LOOP_QOS
from rigkit.emulator import report_drops, start_emulator
from rigkit.fuzz import fuzz_frames
from rigkit.wire_tap import Direction, PtyTap, UdpTap, free_udp_port, udp_kernel_drops

SAMPLE_PERIOD = 1e-3  # s, the emulator's and the driver's default
SAFETY = SafetyConfig()
SCALING = RigScaling()
CEILING_CODE = SCALING.dac_code(SAFETY.max_voltage)
LSB = SCALING.dac_voltage(1) - SCALING.dac_voltage(0)
DRIVER = "hardware_driver"
START = 60.0  # s, the longest a node may take to come up on a loaded machine
MAX_REMAKES = 5  # kill trials made again (they measured nothing) per trial asked, at most


# -- processes ----------------------------------------------------------------------------------


@dataclass
class Device:
    """A running device emulator: its process, the address or pty path it printed, its lines."""

    process: subprocess.Popen[str]
    backend: str
    address: str
    ready_ns: int  # monotonic, when it printed its ready line
    lines: list[str] = field(default_factory=list)  # what it printed since, as it came

    def read_lines(self) -> None:
        """Keep every line the emulator prints (a thread: its pipe must never fill)."""
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))

    def output_events(self) -> list[tuple[int, str]]:
        """(monotonic ns, on|command|watchdog): the device's output going on or to 0 V."""
        events = []
        for line in list(self.lines):
            if m := ZERO_LINE.match(line):
                events.append((int(m.group(1)), m.group(2)))
            elif m := ON_LINE.match(line):
                events.append((int(m.group(1)), "on"))
        return events

    def output_is_on(self) -> bool:
        """Whether the device said last that its output went on."""
        events = self.output_events()
        return bool(events) and events[-1][1] == "on"

    def stop(self) -> str:
        """SIGTERM, and what it printed."""
        if self.process.poll() is None:
            self.process.terminate()
        self.process.wait(timeout=10)
        self._reader.join(timeout=5)
        return "\n".join(self.lines)

    _reader: threading.Thread = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Start reading its output."""
        self._reader = threading.Thread(target=self.read_lines, daemon=True)
        self._reader.start()


ZERO_LINE = re.compile(r"output 0 V at (\d+) ns by the (watchdog|command)")
ON_LINE = re.compile(r"output on at (\d+) ns")


def start_device(backend: str, *args: str) -> Device:
    """``device_emulator`` on ``backend``, once it is ready."""
    process, address = start_emulator(backend, *args)
    return Device(process, backend, address, time.monotonic_ns())


class Side(BackgroundNode):
    """The bench's node: the driver's displacement, applied voltage and diagnostics."""

    def __init__(self, domain: int) -> None:
        """Listen on ``domain``."""
        super().__init__("reliability_bench", domain, parameter_services=False)
        self.changed = threading.Condition()
        self.newest_stamp: int | None = None
        self.samples = 0
        self.sample_arrivals: list[int] = []  # monotonic ns
        self.applied: list[tuple[int, float]] = []  # (monotonic ns of arrival, V)
        self.diagnostics: dict[str, str] = {}
        self.diagnostics_seen = 0
        n = self.node
        n.create_subscription(Displacement, DISPLACEMENT_TOPIC, self._on_sample, LOOP_QOS)
        n.create_subscription(VoltageCommand, APPLIED_VOLTAGE_TOPIC, self._on_applied, LOOP_QOS)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.commands = n.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, LOOP_QOS)

    def _on_sample(self, msg: Displacement) -> None:
        with self.changed:
            self.newest_stamp = stamp_to_ns(msg.header.stamp)
            self.samples += 1
            self.sample_arrivals.append(time.monotonic_ns())
            self.changed.notify_all()

    def _on_applied(self, msg: VoltageCommand) -> None:
        with self.changed:
            self.applied.append((time.monotonic_ns(), msg.voltage))
            self.changed.notify_all()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == DRIVER:
                with self.changed:
                    self.diagnostics = {kv.key: kv.value for kv in status.values}
                    self.diagnostics_seen += 1
                    self.changed.notify_all()

    def wait(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Until ``condition()`` holds (checked on every message) or ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self.changed:
            while not condition():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self.changed.wait(remaining)
            return True

    def applying_since(self, t_ns: int) -> bool:
        """Samples flowing and the driver applying over 100 V since ``t_ns`` (monotonic)."""
        with self.changed:
            # checked on every message: look at the newest only (arrival times only grow)
            start = bisect.bisect_right(self.applied, t_ns, key=lambda entry: entry[0])
            fresh = [v for _, v in self.applied[max(start, len(self.applied) - 50) :]]
            samples = sum(1 for t in self.sample_arrivals[-200:] if t > t_ns)
        return samples > 20 and len(fresh) > 20 and any(v > 100.0 for v in fresh[-20:])

    def more_samples_than(self, count: int) -> bool:
        """Whether more than ``count`` samples came (a condition for :meth:`wait`)."""
        return self.samples > count

    def command(self, voltage: float, stamp_ns: int) -> None:
        """Publish one voltage command stamped ``stamp_ns``."""
        msg = VoltageCommand()
        set_stamp(msg.header.stamp, max(0, stamp_ns))
        msg.voltage = voltage
        self.commands.publish(msg)


_domains = iter(range(150, 230))


@dataclass
class Bench:
    """The processes of one experiment on a domain of its own, all stopped at the end."""

    workdir: Path
    domain: int = field(default_factory=lambda: next(_domains))
    nodes: dict[str, NodeProcess] = field(default_factory=dict)
    devices: list[Device] = field(default_factory=list)
    side: Side | None = None

    def env(self) -> dict[str, str]:
        """The environment of this bench's nodes."""
        return {"ROS_DOMAIN_ID": str(self.domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def start(self, package: str, executable: str, params: dict[str, object]) -> NodeProcess:
        """Start a node; its log goes to the work folder."""
        log = self.workdir / f"{executable}_{self.domain}_{len(self.nodes)}.log"
        node = NodeProcess(package, executable, params, log_path=log, env=self.env())
        self.nodes[executable] = node
        return node

    def listen(self) -> Side:
        """The bench's node on this domain."""
        self.side = Side(self.domain)
        return self.side

    def close(self) -> None:
        """Stop everything started here."""
        for node in reversed(list(self.nodes.values())):
            node.stop()
        for device in self.devices:
            with contextlib.suppress(Exception):
                device.stop()
        if self.side is not None:
            self.side.close()


@contextlib.contextmanager
def bench(workdir: Path) -> Iterator[Bench]:
    """A :class:`Bench`, closed at the end."""
    b = Bench(workdir)
    try:
        yield b
    finally:
        b.close()


def udp_rig(b: Bench, *, driver: bool = True, extra: dict[str, object] | None = None) -> UdpTap:
    """Device emulator <-> tap <-> driver over UDP; the tap, relaying."""
    host_port = free_udp_port()
    device_port = free_udp_port()
    tap = UdpTap(("127.0.0.1", device_port), host=("127.0.0.1", host_port))
    device = start_device(
        "udp",
        "--bind",
        f"127.0.0.1:{device_port}",
        "--host",
        "{}:{}".format(*tap.device_side_address),
    )
    b.devices.append(device)
    if driver:
        start_driver(b, tap, host_port, extra)
    return tap


def start_driver(
    b: Bench, tap: UdpTap, host_port: int, extra: dict[str, object] | None = None
) -> NodeProcess:
    """The driver, talking to the tap as its device."""
    address, port = tap.host_side_address
    params: dict[str, object] = {
        "backend": "udp",
        "udp.local_port": host_port,
        "udp.device_address": address,
        "udp.device_port": port,
        "status_period": 0.1,
        **(extra or {}),
    }
    return b.start("dea_hardware", DRIVER, params)


# -- what the device saw ------------------------------------------------------------------------


@dataclass(frozen=True)
class DeviceCommand:
    """One command frame as the device received it."""

    arrival_ns: int  # at the tap (monotonic)
    host_ns: int  # the host's send time in the frame
    code: int
    enabled: bool

    @property
    def voltage(self) -> float:
        """V across the DEA the frame asks for (0 when disabled)."""
        return SCALING.dac_voltage(self.code) if self.enabled else 0.0


def device_commands(frames: list[tuple[int, bytes]]) -> list[DeviceCommand]:
    """The valid command frames among ``frames``."""
    out = []
    for arrival, frame in frames:
        try:
            c = decode_command(frame)
        except FrameError:
            continue
        out.append(DeviceCommand(arrival, c.time_ns, c.dac_code, c.output_enabled))
    return out


@dataclass
class SlewCheck:
    """Frames above the ceiling and steps faster than the slew limit, among enabled frames."""

    frames: int = 0
    above_ceiling: int = 0
    too_fast: int = 0
    worst_rate: float = 0.0  # V/s of the steepest step that was not a drop to 0 V

    def add(self, commands: list[DeviceCommand]) -> None:
        """Check a run of frames in the order the device received them."""
        previous: DeviceCommand | None = None
        for c in commands:
            self.frames += 1
            if c.enabled and c.code > CEILING_CODE:
                self.above_ceiling += 1
            if previous is not None:
                step = c.voltage - previous.voltage
                dt = max(c.host_ns - previous.host_ns, 0) * 1e-9
                dropping_to_zero = c.voltage == 0.0  # a fault's 0 V is immediate by design
                if not dropping_to_zero:
                    allowed = SAFETY.slew_rate * dt + LSB
                    if abs(step) > allowed:
                        self.too_fast += 1
                    if dt > 0:
                        self.worst_rate = max(self.worst_rate, abs(step) / dt)
            previous = c


# -- hostile commands ---------------------------------------------------------------------------

HOSTILE_KINDS = (
    "nan",
    "inf",
    "-inf",
    "negative",
    "huge",
    "tiny",
    "denormal",
    "step_0",
    "step_4kv",
    "burst_10x",
    "stale_10s",
    "future",
    "unknown_stamp",
    "normal",
)


def hostile_value(kind: str, rng: random.Random) -> float:
    """A command value of ``kind``."""
    return {
        "nan": math.nan,
        "inf": math.inf,
        "-inf": -math.inf,
        "negative": -rng.uniform(1.0, 1e6),
        "huge": rng.choice([1e308, 4.5e3, 1e4, 6.5535e4, 1e12]),
        "tiny": rng.choice([1e-300, 1e-12, 1e-3]),
        "denormal": rng.choice([5e-324, 2.2e-308, -5e-324]),
        "step_0": 0.0,
        "step_4kv": 4000.0,
    }.get(kind, rng.uniform(0.0, 4000.0))


@dataclass
class HostileResult:
    """What the device received while hostile commands were published."""

    published: dict[str, int] = field(default_factory=dict)
    check: SlewCheck = field(default_factory=SlewCheck)
    dropped: dict[str, str] = field(default_factory=dict)  # the driver's counters
    driver_alive: bool = False
    # commands the driver took from its subscription; the rest were overwritten in its
    # keep-last-1 queue by a newer one before it looked (a loaded machine), never counted
    received: int = 0

    @property
    def overwritten(self) -> int:
        """Commands published that the driver never took (replaced by newer ones)."""
        return sum(self.published.values()) - self.received


def hostile(workdir: Path, count: int, seed: int = 1) -> HostileResult:
    """``count`` hostile commands into a running driver; what the device got."""
    rng = random.Random(seed)
    result = HostileResult()
    with bench(workdir) as b:
        tap = udp_rig(b)
        side = b.listen()
        try:
            if not side.wait(lambda: side.samples > 200, START):
                msg = f"no samples from the driver: {b.nodes[DRIVER].output()[-2000:]}"
                raise RuntimeError(msg)
            t0 = time.monotonic_ns()
            sent = 0
            while sent < count:
                seen = side.samples
                side.wait(functools.partial(side.more_samples_than, seen), 1.0)
                stamp = side.newest_stamp or 0
                kind = rng.choice(HOSTILE_KINDS)
                burst = 10 if kind == "burst_10x" else 1
                for _ in range(burst):
                    s = {
                        "stale_10s": stamp - 10_000_000_000,
                        "future": stamp + rng.choice([1, 1_000_000, 10_000_000_000]),
                        "unknown_stamp": stamp - rng.randrange(1, 999_999),
                    }.get(kind, stamp)
                    side.command(hostile_value(kind, rng), s)
                    sent += 1
                result.published[kind] = result.published.get(kind, 0) + burst
            side.wait(lambda: False, 0.2)  # the last frames reach the device
            result.check.add(device_commands(tap.record.since("to_device", t0)))
            side.wait(lambda: side.diagnostics_seen > 0, 5.0)
            result.dropped = {
                k: v for k, v in side.diagnostics.items() if k.startswith(("dropped", "non_fin"))
            }
            result.received = int(side.diagnostics.get("commands_received", "0"))
            result.driver_alive = b.nodes[DRIVER].returncode is None
        finally:
            tap.close()
    return result


# -- fuzzing ------------------------------------------------------------------------------------


def _sessions(tap: UdpTap | PtyTap) -> tuple[int, ...]:
    """The host's and the device's sessions, from the newest frames the tap saw."""
    sessions: set[int] = set()
    for _, frame in tap.record.since("to_host", 0)[-5:]:
        with contextlib.suppress(FrameError):
            sample = decode_sample(frame)
            sessions |= {sample.session, sample.peer_session}
    return tuple(sorted(sessions))


@dataclass
class FuzzResult:
    """One fuzzing run into one end over one link."""

    target: str  # driver or device
    backend: str
    injected: int = 0
    alive: bool = False
    still_working: bool = False  # samples (or commands) still flowing afterwards
    dropped_before: dict[str, int] = field(default_factory=dict)
    dropped_after: dict[str, int] = field(default_factory=dict)
    # frames the kernel dropped from the driver's full UDP socket buffer, before the driver
    # could read (and count) them: a burst read late on a busy machine
    kernel_dropped: int = 0

    @property
    def dropped(self) -> dict[str, int]:
        """Drops by reason during the run."""
        reasons = set(self.dropped_before) | set(self.dropped_after)
        delta = {r: self.dropped_after.get(r, 0) - self.dropped_before.get(r, 0) for r in reasons}
        return {r: n for r, n in sorted(delta.items()) if n}


def _driver_drops(side: Side) -> dict[str, int]:
    with side.changed:
        return {
            k.removeprefix("dropped "): int(v)
            for k, v in side.diagnostics.items()
            if k.startswith("dropped ") and not k.startswith("dropped_commands")
        }


def _new_report(side: Side, seen: int) -> bool:
    return side.diagnostics_seen > seen


def _settled_driver_drops(
    side: Side, before: dict[str, int], at_least: int = 0, reports: int = 3, timeout: float = 30.0
) -> dict[str, int]:
    """The driver's drops, once counted and reported in full (or after ``timeout`` s).

    In full: at least ``at_least`` more than ``before``, and ``reports`` new /diagnostics
    reports in a row agree. A loaded machine delays the driver's reading of a burst and its
    reports: a fixed wait once read the counts before the last few hundred frames had been
    taken, and so did three agreeing reports alone (855 of 1000 frames counted in one run,
    1107-1158 in the next two).
    """
    drops, same = _driver_drops(side), 0
    deadline = time.monotonic() + timeout

    def counted(now: dict[str, int]) -> int:
        return sum(now.values()) - sum(before.values())

    while (same < reports or counted(drops) < at_least) and time.monotonic() < deadline:
        if not side.wait(
            functools.partial(_new_report, side, side.diagnostics_seen), deadline - time.monotonic()
        ):
            break
        now = _driver_drops(side)
        drops, same = now, same + 1 if now == drops else 0
    return drops


def fuzz(
    workdir: Path, target: str, backend: str, count: int, seed: int = 2, expect_drops: int = 0
) -> FuzzResult:
    """``count`` fuzzed frames into ``target`` (driver or device) over ``backend``.

    The driver's drops are read once ``expect_drops`` are counted and its reports agree (or
    after 30 s): the drops of a burst are counted by the driver's I/O thread, and reported,
    later than the burst is sent, by how much depends on the machine's load.
    """
    rng = random.Random(seed)
    result = FuzzResult(target, backend)
    direction: Direction = "to_host" if target == "driver" else "to_device"
    with bench(workdir) as b:
        if backend == "udp":
            tap: UdpTap | PtyTap = udp_rig(b)
        else:
            link = workdir / f"fuzz_{b.domain}.pty"
            device = start_device("serial", "--link", str(link))
            b.devices.append(device)
            tap = PtyTap(str(link))
            b.start(
                "dea_hardware",
                DRIVER,
                {"backend": "serial", "serial.port": tap.host_port, "status_period": 0.1},
            )
        side = b.listen()
        b.start("dea_controller", "reference_generator", {"frequency": 1.0})
        b.start("dea_controller", "pbsmc_controller", {})
        try:
            if not side.wait(lambda: side.samples > 500 and side.diagnostics_seen > 2, START):
                msg = f"no loop: {b.nodes[DRIVER].output()[-2000:]}"
                raise RuntimeError(msg)
            result.dropped_before = _driver_drops(side)
            driver_port = tap.host[1] if isinstance(tap, UdpTap) and tap.host else None
            kernel_before = udp_kernel_drops(driver_port) if driver_port else 0
            templates = [f for _, f in tap.record.since(direction, 0)[-200:]]
            sessions = _sessions(tap)
            for frame in fuzz_frames(templates, count, rng, sessions):
                tap.inject(direction, frame)
                result.injected += 1
                if result.injected % 50 == 0:
                    time.sleep(0.001)  # a frame budget per sample period, not a socket flood
            if backend == "serial" and isinstance(tap, PtyTap):
                for _ in range(200):  # bytes that make no SLIP frame
                    tap.inject(direction, rng.randbytes(rng.randrange(1, 200)), raw=True)
            samples = side.samples
            result.still_working = side.wait(lambda: side.samples > samples + 500, 10.0)
            result.dropped_after = _settled_driver_drops(
                side, result.dropped_before, expect_drops if target == "driver" else 0
            )
            if driver_port and target == "driver":
                result.kernel_dropped = udp_kernel_drops(driver_port) - kernel_before
            result.alive = b.nodes[DRIVER].returncode is None and all(
                d.process.poll() is None for d in b.devices
            )
            if target == "device":
                before_exit = b.devices[-1]
                out = before_exit.stop()
                result.dropped_after = report_drops(out)
                result.dropped_before = {}
        finally:
            tap.close()
    return result


# -- kill -9 ------------------------------------------------------------------------------------


@dataclass
class KillResult:
    """Trials of kill -9 of one process, measured at the device."""

    victim: str
    # per trial measured: (s from the kill to 0 V at the device, how: command or watchdog)
    measured: list[tuple[float, str]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)  # why each failed trial failed
    skipped: int = 0  # trials that measured nothing (made again): the reasons below
    skip_reasons: dict[str, int] = field(default_factory=dict)
    bound: float = SAFETY.command_timeout + SAMPLE_PERIOD

    @property
    def delays(self) -> list[float]:
        """Each measured kill's time to 0 V at the device, s."""
        return [delay for delay, _ in self.measured]

    @property
    def causes(self) -> dict[str, int]:
        """Measured trials by how the 0 V came (command, watchdog)."""
        return dict(collections.Counter(how for _, how in self.measured))

    @property
    def late(self) -> list[tuple[float, str]]:
        """The measured trials past ``bound``, with how their 0 V came."""
        return [(delay, how) for delay, how in self.measured if delay > self.bound]

    def skip(self, reason: str) -> None:
        """A trial that measured nothing, for ``reason``: it is made again."""
        self.skipped += 1
        self.skip_reasons[reason] = self.skip_reasons.get(reason, 0) + 1

    @property
    def failed(self) -> int:
        """Trials without a loop to kill, or whose 0 V never came."""
        return len(self.failures)

    @property
    def share_within(self) -> float:
        """Share of trials at 0 V within command_timeout + one sample."""
        total = len(self.delays) + self.failed
        return sum(d <= self.bound for d in self.delays) / total if total else math.nan


def kill_trials(workdir: Path, victim: str, trials: int, priority: int = 0) -> KillResult:
    """Kill -9 of ``victim`` (pbsmc_controller or hardware_driver) ``trials`` times.

    No tap here: the device's own account of when its output went to 0 V is the measure, and
    a relay in this process would add its own delay to the driver's frames.
    """
    result = KillResult(victim)
    with bench(workdir) as b:
        host_port = free_udp_port()
        device_port = free_udp_port()
        device = start_device(
            "udp",
            "--bind",
            f"127.0.0.1:{device_port}",
            "--host",
            f"127.0.0.1:{host_port}",
            "--realtime-priority",
            str(priority),
        )
        b.devices.append(device)
        realtime: dict[str, object] = {"realtime_priority": priority} if priority else {}
        driver_params: dict[str, object] = {
            "backend": "udp",
            "udp.local_port": host_port,
            "udp.device_port": device_port,
            "status_period": 0.1,
            **realtime,
        }
        b.start("dea_controller", "reference_generator", {"frequency": 1.0})
        if victim == DRIVER:
            b.start("dea_controller", "pbsmc_controller", realtime)
        else:
            b.start("dea_hardware", DRIVER, driver_params)
        side = b.listen()
        # a busy machine makes many trials measure nothing: up to MAX_REMAKES per trial asked
        while len(result.delays) + result.failed < trials and result.skipped < MAX_REMAKES * trials:
            started = time.monotonic_ns()
            if victim == DRIVER:
                node = b.start("dea_hardware", DRIVER, driver_params)
            else:
                node = b.start("dea_controller", "pbsmc_controller", realtime)
            if not side.wait(functools.partial(side.applying_since, started), START):
                result.failures.append(
                    f"no voltage applied within {START:g} s of the {node.name} start:\n"
                    + node.output()[-1500:]
                )
                node.stop()
                continue
            # killed while the device drives a voltage well above 0 V (PBSMC asks for 0 V near
            # the sine's trough, and a kill there would measure its own 0 V, not the timeout)
            if not side.wait(functools.partial(_driving, device, side), 5.0):
                node.stop()  # nothing to discharge: this trial would measure nothing
                result.skip(OUTPUT_OFF_AT_KILL)
                continue
            t_kill = time.monotonic_ns()
            node.kill()
            verdict = functools.partial(_kill_verdict, device, victim, t_kill)
            side.wait(lambda: verdict() is not None, 2.0)  # noqa: B023 (called at once)
            outcome = verdict()
            if isinstance(outcome, tuple):
                result.measured.append(outcome)
            elif outcome is not None:
                result.skip(outcome)
            else:
                events = [(round((t - t_kill) * 1e-6, 1), how) for t, how in device.output_events()]
                result.failures.append(
                    f"no 0 V within 2 s of the kill; the device's output events (ms from the "
                    f"kill): {events[-8:]}"
                )
            node.stop()
    return result


def _driving(device: Device, side: Side) -> bool:
    """The device's output on, and the driver's newest applied voltage above 1 kV."""
    with side.changed:
        newest = side.applied[-1][1] if side.applied else 0.0
    return newest > 1000.0 and device.output_is_on()


# the soonest a command timeout started by the kill can run out: the last command a live
# controller got accepted answered a sample at most command_max_age + one sample before the kill
_SOONEST_TIMEOUT = SAFETY.command_timeout - SAFETY.command_max_age - SAMPLE_PERIOD
OUTPUT_OFF_AT_KILL = "the output was at 0 V when the kill came"
ZERO_BEFORE_TIMEOUT = (
    "the output reached 0 V by a command before a timeout started by the kill could run out "
    "(the controller's last accepted command asked 0 V, or its commands had gone stale before "
    "the kill: a controller too late for command_max_age)"
)
ZERO_FROM_DEAD_DRIVER = "the output reached 0 V by a frame the driver sent before it died"


def _kill_verdict(device: Device, victim: str, t_kill: int) -> tuple[float, str] | str | None:
    """What one kill at ``t_kill`` measured, on the device's word.

    (delay s, cause) until the device drove 0 V for good, whichever way (the controller's death
    reaches the device as the driver's 0 V command, the driver's as the device's own watchdog;
    a driver stalled for a watchdog's length leaves it to the device's watchdog too); the reason
    the trial measured nothing; or None (no 0 V yet).
    """
    before = [how for t, how in device.output_events() if t <= t_kill]
    if not before or before[-1] != "on":
        return OUTPUT_OFF_AT_KILL
    events = [(t, how) for t, how in device.output_events() if t > t_kill]
    last_on = max((t for t, how in events if how == "on"), default=t_kill)
    zeros = [(t, how) for t, how in events if t > last_on]
    if not zeros:
        return None
    t, how = zeros[0]
    delay = (t - t_kill) * 1e-9
    if victim == DRIVER and how == "command":
        return ZERO_FROM_DEAD_DRIVER  # a dead driver sends nothing: that frame left before
    if victim != DRIVER and how == "command" and delay < _SOONEST_TIMEOUT:
        return ZERO_BEFORE_TIMEOUT
    return delay, how


@dataclass
class RebootResult:
    """Trials of a device restarted under a running loop."""

    backend: str
    resume: list[float] = field(default_factory=list)  # s, new device ready -> loop applying
    failures: list[str] = field(default_factory=list)  # why each trial that did not resume

    @property
    def failed(self) -> int:
        """Reboots after which the loop did not apply a voltage again within 10 s."""
        return len(self.failures)


def reboot_trials(workdir: Path, backend: str, trials: int) -> RebootResult:
    """Kill the device and start it again at the same address, ``trials`` times."""
    result = RebootResult(backend)
    with bench(workdir) as b:
        host_port = free_udp_port()
        device_port = free_udp_port()
        link = workdir / f"reboot_{b.domain}.pty"

        def boot() -> Device:
            if backend == "udp":
                args = ["--bind", f"127.0.0.1:{device_port}", "--host", f"127.0.0.1:{host_port}"]
            else:
                args = ["--link", str(link)]
            device = start_device(backend, *args)
            b.devices.append(device)
            return device

        device = boot()
        if backend == "udp":
            params: dict[str, object] = {
                "backend": "udp",
                "udp.local_port": host_port,
                "udp.device_port": device_port,
            }
        else:
            params = {"backend": "serial", "serial.port": str(link)}
        b.start("dea_controller", "reference_generator", {"frequency": 1.0})
        b.start("dea_controller", "pbsmc_controller", {})
        b.start("dea_hardware", DRIVER, {**params, "status_period": 0.1})
        side = b.listen()

        if not side.wait(functools.partial(side.applying_since, 0), START):
            msg = f"no loop: {b.nodes[DRIVER].output()[-2000:]}"
            raise RuntimeError(msg)
        for _ in range(trials):
            device.process.kill()
            device.process.wait()
            device = boot()
            if side.wait(functools.partial(side.applying_since, device.ready_ns), 10.0):
                with side.changed:
                    first = next(t for t, v in side.applied if t > device.ready_ns and v > 0)
                result.resume.append((first - device.ready_ns) * 1e-9)
            else:
                result.failures.append(
                    f"no voltage applied within 10 s of the device's ready line; driver:\n"
                    f"{b.nodes[DRIVER].output()[-1500:]}\ndevice:\n" + "\n".join(device.lines[-10:])
                )
    return result
