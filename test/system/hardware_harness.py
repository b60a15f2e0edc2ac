"""The hardware driver against the device emulator, both as separate processes.

The emulator is the only fake (the physical rig cannot exist here): it speaks the real wire
protocols over a real loopback UDP socket or a real pseudo-terminal. The test process listens
over DDS on a domain of its own to what the driver publishes.
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile

from dea_controller.experiments.processes import NodeProcess
from dea_controller.experiments.run_monitor import BackgroundNode
from dea_interfaces.contract import (
    APPLIED_VOLTAGE_TOPIC,
    CONTROLLER_STATE_TOPIC,
    DISPLACEMENT_TOPIC,
    stamp_to_ns,
)
from dea_interfaces.msg import ControllerState, Displacement, VoltageCommand
from rigkit.emulator import driver_params, start_emulator
from rigkit.wire_tap import free_udp_port

from .harness import env_for, new_domain_id, udp_port_range

DEEP = QoSProfile(depth=5000)
DRIVER = "hardware_driver"


@dataclass
class Emulator:
    """A running device emulator: its process and the address it printed.

    Over UDP it answers only the driver's address (``--host``): a free loopback port picked
    here, which :meth:`driver_params` has the driver bind.
    """

    process: subprocess.Popen[str]
    backend: str
    address: str  # host:port, or the pty's path (or the --link path)
    args: tuple[str, ...]  # as started, but for --bind
    driver_port: int | None = None  # udp: the driver's, the emulator's --host

    def driver_params(self) -> dict[str, object]:
        """The hardware_driver parameters that reach this emulator."""
        return driver_params(self.backend, self.address, self.driver_port)

    def stop(self) -> str:
        """SIGTERM; what it printed after its ready line."""
        if self.process.poll() is None:
            self.process.terminate()
        out, _ = self.process.communicate(timeout=10)
        return out

    def reboot(self) -> float:
        """kill -9, then the same emulator again at the same address (as a device power
        cycled); the ``time.monotonic()`` at which the new one printed its ready line.

        A new process is a new boot: its session (the wall clock in ms) is newer.
        """
        self.process.kill()
        self.process.wait(timeout=10)
        bind = ("--bind", self.address) if self.backend == "udp" else ()
        self.process, address = start_emulator(self.backend, *bind, *self.args)
        ready = time.monotonic()
        assert address == self.address, (address, self.address)
        return ready


@contextmanager
def emulator(backend: str, *args: str) -> Iterator[Emulator]:
    """``dea_hardware device_emulator`` on ``backend``, once it says it is ready."""
    driver_port = free_udp_port(udp_port_range()) if backend == "udp" else None
    if driver_port is not None:
        args = ("--host", f"127.0.0.1:{driver_port}", *args)
    bind = ("--bind", "127.0.0.1:0") if backend == "udp" else ()
    process, address = start_emulator(backend, *bind, *args)
    device = Emulator(process, backend, address, args, driver_port)
    try:
        yield device
    finally:
        if device.process.poll() is None:
            device.process.kill()
        device.process.wait(timeout=10)


@dataclass
class Seen:
    """What the test process received from the driver, by arrival."""

    applied: list[tuple[int, float]] = field(default_factory=list)  # (stamp ns, V)
    displacement: list[tuple[int, float]] = field(default_factory=list)
    stopped: list[tuple[int, bool]] = field(default_factory=list)  # samples' output_stopped
    states: list[tuple[int, int]] = field(default_factory=list)  # controller's input_status
    diagnostics: list[dict[str, str]] = field(default_factory=list)  # the driver's, as dicts
    levels: list[int] = field(default_factory=list)
    changed: threading.Condition = field(default_factory=threading.Condition)

    def wait(self, condition: Callable[[Seen], bool], timeout: float) -> bool:
        """Until ``condition`` holds (checked on every message) or ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self.changed:
            while not condition(self):
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self.changed.wait(remaining):
                    return condition(self)
            return True

    def latest_diagnostics(self) -> dict[str, str]:
        with self.changed:
            return dict(self.diagnostics[-1]) if self.diagnostics else {}


class DriverSide(BackgroundNode):
    """The test's node: listens to the driver; calls its services."""

    def __init__(self, domain_id: int) -> None:
        super().__init__("test_hardware_side", domain_id)
        self.seen = Seen()

        def keep(fields: dict[str, list[tuple[int, Any]]]) -> Callable[[Any], None]:
            """Append (stamp ns, the field) of each message to each field's list."""

            def callback(msg: Any) -> None:
                stamp = stamp_to_ns(msg.header.stamp)
                with self.seen.changed:
                    for name, target in fields.items():
                        target.append((stamp, getattr(msg, name)))
                    self.seen.changed.notify_all()

            return callback

        seen, n = self.seen, self.node
        for msg_type, topic, fields in (
            (VoltageCommand, APPLIED_VOLTAGE_TOPIC, {"voltage": seen.applied}),
            (
                Displacement,
                DISPLACEMENT_TOPIC,
                {"position": seen.displacement, "output_stopped": seen.stopped},
            ),
            (ControllerState, CONTROLLER_STATE_TOPIC, {"input_status": seen.states}),
        ):
            n.create_subscription(msg_type, topic, keep(fields), DEEP)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == DRIVER:
                with self.seen.changed:
                    self.seen.diagnostics.append({kv.key: kv.value for kv in status.values})
                    self.seen.levels.append(int.from_bytes(status.level, "little"))
                    self.seen.changed.notify_all()

    def call(
        self, srv_type: Any, name: str, request: Any, timeout: float = 10.0, *, asks: int = 1
    ) -> Any:
        """Call a service of the driver and wait for the answer.

        ``asks`` > 1 only for a query (``get_state``): a new client's first request can lose
        its answer when the server's reply writer has not matched the client's reader yet
        (``wait_for_service`` sees only the request side), which a loaded machine makes likely;
        a query may be asked again, a transition may not.
        """
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
            for _ in range(asks):
                future = client.call_async(request)
                done = threading.Event()
                future.add_done_callback(lambda _f, done=done: done.set())
                if done.wait(timeout / asks):
                    return future.result()
            pytest.fail(f"{name} did not answer {asks} request(s) within {timeout:g} s")
        finally:
            self.node.destroy_client(client)


@dataclass
class HardwareRun:
    """The processes of a run and the test's side of it."""

    domain: int
    side: DriverSide
    nodes: dict[str, NodeProcess]
    workdir: Path

    def start(self, package: str, executable: str, params: Mapping[str, object]) -> NodeProcess:
        log = self.workdir / f"{executable}_{self.domain}.log"
        node = NodeProcess(package, executable, params, log_path=log, env=env_for(self.domain))
        self.nodes[executable] = node
        return node

    def logs(self) -> str:
        return "\n".join(f"--- {name}\n{node.output()}" for name, node in self.nodes.items())


@contextmanager
def hardware_run(workdir: Path) -> Iterator[HardwareRun]:
    """A domain, the test's node on it, and every process started there stopped at the end."""
    domain = new_domain_id()
    side = DriverSide(domain)
    run = HardwareRun(domain, side, {}, workdir)
    try:
        yield run
    finally:
        for node in reversed(list(run.nodes.values())):
            node.stop()
        side.close()


def start_loop(
    run: HardwareRun, device: Emulator, driver: Mapping[str, object] | None = None
) -> None:
    """Reference generator (1 Hz sine), PBSMC and the driver against ``device``."""
    run.start("dea_controller", "reference_generator", {"frequency": 1.0})
    run.start("dea_controller", "pbsmc_controller", {})
    run.start("dea_hardware", DRIVER, {**device.driver_params(), **(driver or {})})


def loop_running(seen: Seen) -> bool:
    """A second of samples, and the loop applying a voltage."""
    return len(seen.displacement) > 1000 and any(v > 100.0 for _, v in seen.applied[-50:])


def zero_after(seen: Seen, since_ns: int) -> int | None:
    """The stamp from which every applied voltage after ``since_ns`` is 0 V (None: not yet)."""
    with seen.changed:
        after = [(s, v) for s, v in seen.applied if s > since_ns]
    if not after or after[-1][1] != 0.0:
        return None
    nonzero = [s for s, v in after if v != 0.0]
    return next(s for s, v in after if v == 0.0 and (not nonzero or s > nonzero[-1]))
