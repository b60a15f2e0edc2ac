"""Benchmark: how fast a running loop follows a device that reboots, over UDP and serial.

Runs reference_generator, pbsmc_controller and hardware_driver (defaults but for the link) as
separate processes over DDS (own ROS_DOMAIN_ID, localhost only) against the device emulator,
then ``--trials`` times: kill -9 of the emulator (a power cut) and a new one at the same address
(serial: at the same ``--link`` path, as a USB device re-enumerates), a new boot with a newer
session. Measured at the device, from the new emulator's ready line: when it adopts the driver's
new host session (the driver heard the new boot and addresses it), and when a command first
drives its output above 0 V (the controller answers the new samples again, through the
safety layer, which starts again from 0 V).

Usage (after ``source env.sh``): ``python bench/device_reboot_bench.py [--trials 20]``.
A benchmark, not a test: it prints figures and never fails on them.
"""

from __future__ import annotations

import argparse
import os
import queue
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from dea_controller.processes import NodeProcess, find_executable

EVENT_TIMEOUT = 10.0  # s to wait for an emulator's event line before calling the trial failed
START_TIMEOUT = 60.0  # s for the loop to come up (DDS discovery on a busy machine)


def free_udp_port() -> int:
    """A loopback UDP port nothing is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Emulator:
    """A device emulator process; its output lines, stamped (monotonic s) as they arrive."""

    def __init__(self, backend: str, args: list[str]) -> None:
        """Start it and wait for its ready line."""
        self.process = subprocess.Popen(
            [str(find_executable("dea_hardware", "device_emulator")), backend, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: queue.Queue[tuple[float, str]] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        ready = self.lines.get(timeout=30.0)
        if len(ready[1].split()) != 2:
            msg = f"device_emulator did not start: {ready[1]}"
            raise RuntimeError(msg)
        self.ready, self.address = ready[0], ready[1].split()[1]

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.put((time.monotonic(), line.strip()))

    def wait_for(self, prefix: str, timeout: float = EVENT_TIMEOUT) -> float | None:
        """When it printed a line starting with ``prefix`` (None: not within ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                at, line = self.lines.get(timeout=remaining)
            except queue.Empty:
                return None
            if line.startswith(prefix):
                return at
        return None

    def kill(self) -> None:
        """Kill -9 (a power cut)."""
        self.process.kill()
        self.process.wait(timeout=10)

    def stop(self) -> None:
        """SIGTERM, as at the end of a run."""
        self.process.terminate()
        self.process.wait(timeout=10)


def summary(name: str, times: list[float]) -> str:
    """Median, p90, max and min of ``times`` (s) in ms."""
    if not times:
        return f"{name}: none"
    ms = sorted(t * 1e3 for t in times)
    p90 = ms[min(len(ms) - 1, round(0.9 * (len(ms) - 1)))]
    return (
        f"{name}: median {statistics.median(ms):.0f} ms, p90 {p90:.0f} ms, max {ms[-1]:.0f} ms "
        f"(min {ms[0]:.0f})"
    )


def run(backend: str, trials: int, workdir: Path, domain: int) -> None:
    """Start the loop against ``backend``, reboot its device ``trials`` times; print figures."""
    if backend == "udp":
        driver_port = free_udp_port()
        first = ["--bind", "127.0.0.1:0", "--host", f"127.0.0.1:{driver_port}"]
        device = Emulator(backend, first)
        host, _, port = device.address.rpartition(":")
        again = ["--bind", device.address, "--host", f"127.0.0.1:{driver_port}"]
        link: dict[str, object] = {
            "backend": "udp",
            "udp.local_port": driver_port,
            "udp.device_address": host,
            "udp.device_port": int(port),
        }
    else:
        path = str(workdir / "rig")
        again = first = ["--link", path]
        device = Emulator(backend, first)
        link = {"backend": "serial", "serial.port": device.address}
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    nodes = [
        NodeProcess(
            "dea_controller",
            "reference_generator",
            {"frequency": 1.0},
            log_path=workdir / f"reference_{backend}.log",
            env=env,
        ),
        NodeProcess(
            "dea_controller",
            "pbsmc_controller",
            {},
            log_path=workdir / f"pbsmc_{backend}.log",
            env=env,
        ),
        NodeProcess(
            "dea_hardware",
            "hardware_driver",
            link,
            log_path=workdir / f"driver_{backend}.log",
            env=env,
        ),
    ]
    adopted: list[float] = []
    driven: list[float] = []
    failed = 0
    try:
        if device.wait_for("output driven", START_TIMEOUT) is None:
            logs = "\n".join(node.output() for node in nodes)
            print(f"{backend}: the loop did not start:\n{logs}", file=sys.stderr)
            return
        time.sleep(1.0)  # a second of closed loop before the first power cut
        for _ in range(trials):
            device.kill()
            device = Emulator(backend, again)
            at_adoption = device.wait_for("host session")
            at_driven = device.wait_for("output driven") if at_adoption else None
            if at_adoption is None or at_driven is None:
                failed += 1
                continue
            adopted.append(at_adoption - device.ready)
            driven.append(at_driven - device.ready)
            time.sleep(0.5)  # the loop running again, as between power cuts
    finally:
        device.stop()
        for node in reversed(nodes):
            node.stop()
    print(
        f"device reboot over {backend}, {trials} trials under a running PBSMC loop "
        f"(from the new emulator's ready line; {failed} did not resume within "
        f"{EVENT_TIMEOUT:g} s):"
    )
    print("  " + summary("the driver's new host session adopted", adopted))
    print("  " + summary("output above 0 V again (the controller's commands)", driven))


def main() -> None:
    """Both backends, ``--trials`` reboots each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=20, help="reboots per backend")
    args = parser.parse_args()
    domain = 150 + os.getpid() % 80
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("udp", "serial"):
            run(backend, args.trials, Path(tmp), domain)


if __name__ == "__main__":
    main()
