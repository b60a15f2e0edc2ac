"""Benchmark: fuzzed frames into the hardware driver and into the device emulator, UDP and serial.

The frames are those of :mod:`dea_hardware.fuzz`: sealed with a valid CRC-32 and with extreme
fields (random bytes never get past the CRC), under either magic and a few versions, some near
the receiver's own sessions, interleaved with a genuine peer's frames so that the session rules
are exercised. Each process under test runs on its own; this script is its peer:

- the driver: this script is the device (a bare UDP socket, or the master end of a pty); the
  drops by reason are read from the driver's ``/diagnostics`` over DDS;
- the emulator: this script is the host (a bare UDP socket given as ``--host``, or the pty);
  the drops by reason are what the emulator prints at exit.

Prints, per target and link: frames sent, samples or commands taken, drops by reason, frames
the kernel's UDP buffer lost (``/proc/net/udp``), and whether the process survived. Usage
(after ``source env.sh``): ``python bench/wire_fuzz_bench.py [--frames 10000]``. A benchmark,
not a test: it prints figures and never fails on them.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import subprocess
import tempfile
import threading
import time
import tty
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray

from dea_controller.processes import NodeProcess, find_executable
from dea_controller.run_monitor import BackgroundNode
from dea_hardware.fuzz import extreme_frames
from dea_hardware.wire import Sample, SlipDecoder, encode_sample, slip_encode

DEVICE_SESSION = 424_242  # this script's boot session, as the device
PACE = 16  # frames between pauses of a millisecond: what a socket buffer holds


def udp_kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped, its buffer full, at the UDP socket bound to ``port``."""
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if int(fields[1].split(":")[1], 16) == port:
            return int(fields[-1])
    return -1


class Diagnostics(BackgroundNode):
    """The driver's latest /diagnostics values."""

    def __init__(self, domain: int) -> None:
        """Listen on ``domain``."""
        super().__init__("wire_fuzz_bench", domain)
        self.latest: dict[str, str] = {}
        self.lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 10)

    def _on(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "hardware_driver":
                with self.lock:
                    self.latest = {kv.key: kv.value for kv in status.values}

    def snapshot(self) -> dict[str, str]:
        """The newest values."""
        with self.lock:
            return dict(self.latest)


def drops_of(values: dict[str, str]) -> str:
    """``reason n, ...`` from the driver's diagnostics."""
    return ", ".join(
        f"{key.removeprefix('dropped ')} {value}"
        for key, value in sorted(values.items())
        if key.startswith("dropped ")
    )


def genuine(sequence: int) -> bytes:
    """A valid sample of this script's device session."""
    return encode_sample(Sample(100, sequence, sequence * 1_000_000, session=DEVICE_SESSION))


def fuzz_driver(link: str, frames: int, workdir: Path, domain: int) -> None:
    """Fuzz a hardware_driver process over ``link``; print what it counted."""
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    listener = Diagnostics(domain)
    master = slave = -1
    if link == "udp":
        device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        device.bind(("127.0.0.1", 0))
        params: dict[str, object] = {
            "udp.local_port": 0,
            "udp.device_port": device.getsockname()[1],
        }
    else:
        master, slave = os.openpty()
        tty.setraw(slave)
        params = {"backend": "serial", "serial.port": os.ttyname(slave)}
    node = NodeProcess(
        "dea_hardware",
        "hardware_driver",
        {**params, "status_period": 0.1},
        log_path=workdir / f"driver_{link}.log",
        env=env,
    )
    try:
        if link == "udp":
            _, driver = device.recvfrom(64)  # its keepalives say where it listens

            def put(frame: bytes) -> None:
                device.sendto(frame, driver)
        else:
            decoder = SlipDecoder()
            os.set_blocking(master, False)

            def put(frame: bytes) -> None:
                os.write(master, slip_encode(frame))
                with contextlib.suppress(BlockingIOError):  # read its commands, as a device does
                    decoder.feed(os.read(master, 4096))

        deadline = time.monotonic() + 60.0
        while not listener.snapshot() and time.monotonic() < deadline:
            time.sleep(0.05)  # until DDS discovery: its diagnostics reach this node
        sequence = 0
        for k, frame in enumerate(extreme_frames(frames, seed=20, sessions=(DEVICE_SESSION,))):
            put(frame)
            if k % PACE == PACE - 1:
                sequence += 1
                put(genuine(sequence))
                time.sleep(0.001)
        time.sleep(1.0)  # the last diagnostics
        values = listener.snapshot()
        lost = udp_kernel_drops(int(driver[1])) if link == "udp" else 0
        alive = node.returncode is None
        print(
            f"hardware_driver over {link}: {frames} fuzzed + {sequence} genuine frames; "
            f"{values.get('samples', '?')} samples taken, {values.get('dropped', '?')} dropped "
            f"({drops_of(values)}), {lost} lost in the kernel's buffer; "
            f"{'still running' if alive else f'EXITED with {node.returncode}'}"
        )
    finally:
        node.stop()
        listener.close()
        if link == "udp":
            device.close()
        else:
            os.close(master)
            os.close(slave)


def fuzz_emulator(link: str, frames: int) -> None:
    """Fuzz a device_emulator process over ``link``; print what it counted at exit."""
    host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    host.bind(("127.0.0.1", 0))
    extra = ["--bind", "127.0.0.1:0", "--host", "{}:{}".format(*host.getsockname())]
    process = subprocess.Popen(
        [
            str(find_executable("dea_hardware", "device_emulator")),
            link,
            *("--session", str(DEVICE_SESSION)),
            *(extra if link == "udp" else []),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert process.stdout is not None
    address = process.stdout.readline().split()[1]
    port_fd = -1
    if link == "udp":
        name, _, port = address.rpartition(":")
        host.connect((name, int(port)))

        def put(frame: bytes) -> None:
            host.send(frame)
    else:
        port_fd = os.open(address, os.O_RDWR | os.O_NOCTTY)

        def put(frame: bytes) -> None:
            os.write(port_fd, slip_encode(frame))

    # near its boot session (so that peer_session matches) and near a host session
    for k, frame in enumerate(extreme_frames(frames, seed=21, sessions=(DEVICE_SESSION, 7_000))):
        put(frame)
        if k % PACE == PACE - 1:
            time.sleep(0.001)
    lost = udp_kernel_drops(int(address.rpartition(":")[2])) if link == "udp" else 0
    alive = process.poll() is None
    process.terminate()
    out, _ = process.communicate(timeout=10)
    host.close()
    if port_fd >= 0:
        os.close(port_fd)
    last = out.strip().splitlines()[-1] if out.strip() else "(nothing)"
    print(
        f"device_emulator over {link}: {frames} fuzzed frames, {lost} lost in the kernel's "
        f"buffer; {'survived' if alive else 'HAD EXITED'}; at exit: {last}"
    )


def main() -> None:
    """Both targets, both links."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=10_000, help="fuzzed frames per run")
    args = parser.parse_args()
    domain = 150 + os.getpid() % 80
    with tempfile.TemporaryDirectory() as tmp:
        for link in ("udp", "serial"):
            fuzz_driver(link, args.frames, Path(tmp), domain)
            fuzz_emulator(link, args.frames)


if __name__ == "__main__":
    main()
