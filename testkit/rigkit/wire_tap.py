"""A wire tap between the driver and the device: forwards, records and injects frames (ROS-free).

What the device actually receives is the only place a safety claim can be checked: the tap
sits on the link (a UDP relay, or a pseudo-terminal relay for the serial link), forwards every
byte both ways unchanged, keeps each frame it saw with its arrival time, and can inject frames
of its own in either direction, which to the receiver look as if they came from the other end
(the same address, the same port). Benchmarks and tests use it to observe the commands at the
device and to fuzz both ends; a lab can use it to watch a link.

Times are ``time.monotonic_ns()``.
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import socket
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from dea_hardware.wire import SlipDecoder, slip_encode

Direction = Literal["to_device", "to_host"]
Address = tuple[str, int]


@dataclass
class TapRecord:
    """Frames seen on the link, by direction, with their arrival times (ns, monotonic)."""

    to_device: list[tuple[int, bytes]] = field(default_factory=list)
    to_host: list[tuple[int, bytes]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, direction: Direction, frame: bytes) -> None:
        """Keep one frame."""
        with self.lock:
            getattr(self, direction).append((time.monotonic_ns(), frame))

    def since(self, direction: Direction, t_ns: int) -> list[tuple[int, bytes]]:
        """The frames of ``direction`` that arrived after ``t_ns``."""
        with self.lock:
            return [(t, f) for t, f in getattr(self, direction) if t > t_ns]

    def clear(self) -> None:
        """Forget what was seen (a new trial)."""
        with self.lock:
            self.to_device.clear()
            self.to_host.clear()


class UdpTap:
    """A UDP relay: the driver talks to ``host_side``, the device to ``device_side``.

    Configure the driver's device address as :attr:`host_side_address` and the device's host
    address as :attr:`device_side_address`; give the tap the device's address. The driver's
    address is learnt from its first datagram (or given).
    """

    def __init__(self, device: Address, host: Address | None = None) -> None:
        """Bind both sides on loopback ports of the system's choosing."""
        self.device = device
        self.host = host
        self.record = TapRecord()
        self.forwarded = 0
        self._host_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._host_side.bind(("127.0.0.1", 0))
        self._device_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._device_side.bind(("127.0.0.1", 0))
        for sock in (self._host_side, self._device_side):
            sock.setblocking(False)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, name="udp_tap", daemon=True)
        self._thread.start()

    @property
    def host_side_address(self) -> Address:
        """Where the driver must send (its ``udp.device_address``/``udp.device_port``)."""
        host, port = self._host_side.getsockname()[:2]
        return str(host), int(port)

    @property
    def device_side_address(self) -> Address:
        """Where the device's datagrams must come from and go to (its ``--host``)."""
        host, port = self._device_side.getsockname()[:2]
        return str(host), int(port)

    def _relay(self) -> None:
        sockets = [self._host_side, self._device_side]
        while not self._stop.is_set():
            readable, _, _ = select.select(sockets, [], [], 0.05)
            for sock in readable:
                with contextlib.suppress(BlockingIOError, ConnectionRefusedError, OSError):
                    data, source = sock.recvfrom(65536)
                    if sock is self._host_side:
                        self.host = self.host or (str(source[0]), int(source[1]))
                        self.record.add("to_device", data)
                        self._device_side.sendto(data, self.device)
                    else:
                        self.record.add("to_host", data)
                        if self.host is not None:
                            self._host_side.sendto(data, self.host)
                    self.forwarded += 1

    def inject(self, direction: Direction, frame: bytes) -> None:
        """Send ``frame`` as if the other end had (to the device from the host's side)."""
        with contextlib.suppress(OSError):
            if direction == "to_device":
                self._device_side.sendto(frame, self.device)
            elif self.host is not None:
                self._host_side.sendto(frame, self.host)

    def retarget(self, device: Address) -> None:
        """Relay to a device at a new address (a device that came back elsewhere)."""
        self.device = device

    def close(self) -> None:
        """Stop relaying and release the sockets."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._host_side.close()
        self._device_side.close()


WRITE_TIMEOUT = 2.0  # s a write waits for the far end of a pty to read what fills its buffer


def write_all(fd: int, data: bytes, timeout: float = WRITE_TIMEOUT) -> None:
    """Write all of ``data`` to the non-blocking ``fd``, waiting while its buffer is full.

    A bare ``os.write`` to a full pty writes part or nothing: a relay or an injection that
    ignored that would lose bytes silently (a fuzz run counted 853 drops of 1000 frames sent
    when the device read slowly). Raises TimeoutError if the far end reads nothing for
    ``timeout`` s, and OSError if it is gone.
    """
    view = memoryview(data)
    deadline = time.monotonic() + timeout
    while view:
        try:
            view = view[os.write(fd, view) :]
        except BlockingIOError:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                msg = f"{len(view)} of {len(data)} bytes unwritten after {timeout:g} s"
                raise TimeoutError(msg) from None
            select.select([], [fd], [], remaining)


class PtyTap:
    """A serial relay: the driver opens :attr:`host_port`, the tap opens the device's port.

    Both ends stay byte streams; the tap splits each direction into SLIP frames only to record
    them, and injects SLIP-framed frames of its own between two forwarded chunks.
    """

    def __init__(self, device_port: str) -> None:
        """Open a pty for the driver and the device's port (a pty path or a tty)."""
        self.record = TapRecord()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.host_port = os.ttyname(self._slave)
        self._device = os.open(device_port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        with contextlib.suppress(OSError):
            tty.setraw(self._device)
        os.set_blocking(self._master, False)
        self._decoders = {"to_device": SlipDecoder(), "to_host": SlipDecoder()}
        self.lost_bytes = 0  # relayed bytes a far end did not read within WRITE_TIMEOUT
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.device_gone = threading.Event()
        self._thread = threading.Thread(target=self._relay, name="pty_tap", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        while not self._stop.is_set():
            try:
                readable, _, _ = select.select([self._master, self._device], [], [], 0.05)
            except (OSError, ValueError):
                return
            for fd in readable:
                direction: Direction = "to_device" if fd == self._master else "to_host"
                try:
                    data = os.read(fd, 4096)
                except BlockingIOError:
                    continue
                except OSError:
                    if fd == self._device:
                        self.device_gone.set()
                        return
                    continue
                if not data and fd == self._device:
                    self.device_gone.set()
                    return
                for frame in self._decoders[direction].feed(data):
                    self.record.add(direction, frame)
                with self._lock:
                    try:
                        write_all(self._device if fd == self._master else self._master, data)
                    except TimeoutError:
                        self.lost_bytes += len(data)  # the far end stopped reading
                    except OSError:
                        pass  # the far end is gone: device_gone or close() says so

    def inject(self, direction: Direction, frame: bytes, *, raw: bool = False) -> None:
        """Send ``frame`` SLIP-framed (or ``raw`` bytes as they are) towards ``direction``.

        Every byte is written (waiting while the far end's buffer is full); TimeoutError if it
        reads nothing for ``WRITE_TIMEOUT`` s.
        """
        data = frame if raw else slip_encode(frame)
        with self._lock:
            try:
                write_all(self._device if direction == "to_device" else self._master, data)
            except TimeoutError:
                raise
            except OSError:
                pass  # the far end is gone

    def close(self) -> None:
        """Stop relaying and close both ports."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave, self._device):
            with contextlib.suppress(OSError):
                os.close(fd)


def udp_kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped for a full buffer at the UDP socket bound to ``port``.

    Linux's ``/proc/net/udp`` (its last column): what a flood cost before any receiver saw it,
    so that a count of drops by reason can be checked against what was sent.
    """
    for line in Path("/proc/net/udp").read_text(encoding="ascii").splitlines()[1:]:
        fields = line.split()
        if int(fields[1].split(":")[1], 16) == port:
            return int(fields[-1])
    msg = f"no UDP socket on port {port}"
    raise LookupError(msg)


def udp_no_ports() -> int:
    """UDP datagrams the kernel discarded for want of a socket to take them, machine-wide.

    Linux's ``/proc/net/snmp`` (``Udp: NoPorts``): where junk to a connected socket from a
    sender other than its peer goes. Other traffic adds to it too: a difference over a flood
    is at least what the flood lost there.
    """
    rows = [
        line.split() for line in Path("/proc/net/snmp").read_text(encoding="ascii").splitlines()
    ]
    names, values = [fields for fields in rows if fields[0] == "Udp:"][:2]
    return int(values[names.index("NoPorts")])


def free_udp_port(ports: range = range(2000, 7400)) -> int:
    """A loopback UDP port in ``ports`` that nobody holds now.

    A port bind(("127.0.0.1", 0)) handed out and released can be handed to the next ephemeral
    bind of any process ("Address already in use" in the driver a moment later), so the default
    range, 2000-7399, lies below both the kernel's ephemeral range and DDS's ports (7400 up).
    Two sessions side by side (CI's suites) still race for the same port between this check and
    the driver's bind: give each one a ``ports`` range of its own.
    """
    if not ports or ports.start < 1 or ports.stop > 65536:
        msg = f"not a range of UDP ports: {ports!r}"
        raise ValueError(msg)
    rng = random.SystemRandom()
    for _ in range(500):
        port = rng.choice(ports)
        with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    msg = f"no free UDP port in {ports.start}-{ports.stop - 1}"
    raise RuntimeError(msg)
