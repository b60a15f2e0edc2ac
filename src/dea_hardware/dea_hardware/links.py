"""Device links (backends): UDP datagrams and a SLIP-framed serial port (ROS-free).

One small interface, :class:`DeviceLink`: ``send`` a command, ``receive`` the next valid sample
or None after ``timeout``, ``close``. A link never takes a ROS node and never exits the process:
it raises :class:`LinkError` (or a subclass) and counts every dropped frame by reason in
``drops``. The frames are those of :mod:`dea_hardware.wire`.
"""

from __future__ import annotations

import os
import select
import socket
import time
from typing import Protocol

import serial

from dea_hardware.wire import (
    FRAME_SIZE,
    Command,
    DropCounts,
    DropReason,
    Sample,
    SampleReceiver,
    SlipDecoder,
    encode_command,
    slip_encode,
)

Address = tuple[str, int]
WRITE_TIMEOUT = 0.05  # s, for one frame to the serial port
# Datagrams one UdpLink.receive reads at most: far more than a device sends in a sample
# period, and few enough (a few us each) that a flood from the device's own address (the
# kernel discards everyone else's) delays the caller's next frame by well under one sample
# period at 1 kHz.
MAX_DATAGRAMS_PER_RECEIVE = 64


class LinkError(RuntimeError):
    """The device link failed (could not open, or broke)."""


class LinkClosedError(LinkError):
    """The link was used after :meth:`DeviceLink.close`."""


class DeviceLink(Protocol):
    """What the driver needs of a link to the real-time I/O device."""

    @property
    def drops(self) -> DropCounts:
        """Frames received and dropped, by reason."""
        ...

    def send(self, command: Command) -> None:
        """Send one command frame."""
        ...

    def receive(self, timeout: float) -> Sample | None:
        """The next valid sample, or None if none came within ``timeout`` s."""
        ...

    def close(self) -> None:
        """Release the device; further use raises :class:`LinkClosedError`."""
        ...


class UdpLink:
    """Datagrams to and from a device at a fixed address; anything from elsewhere is dropped.

    The socket is connected to the device: the kernel then delivers only the device's
    datagrams to it and discards everyone else's before they take a byte of its buffer or a
    moment of the driver's time (a junk flood from another sender at 100,000 datagrams/s
    otherwise filled the buffer, and the device's samples were lost behind the junk). What
    still comes from elsewhere (queued between bind and connect) is dropped as
    ``FOREIGN_SOURCE``. A connected socket also hears the ICMP "port unreachable" of a device
    that is not listening (rebooting): that is not a broken link (UDP has none; the sample
    timeout says when the device is gone), so it is counted (``DEVICE_UNREACHABLE``) and the
    link carries on.
    """

    def __init__(self, local: Address, device: Address) -> None:
        """Bind ``local`` (port 0: any free port) and talk only to ``device``."""
        self._device = device
        self._receiver = SampleReceiver()
        try:
            self._socket: socket.socket | None = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._socket.bind(local)
        except OSError as error:
            msg = f"cannot bind UDP {local[0]}:{local[1]}: {error}"
            raise LinkError(msg) from error
        try:
            self._socket.connect(device)
        except OSError as error:
            self._socket.close()
            msg = f"cannot address the device at UDP {device[0]}:{device[1]}: {error}"
            raise LinkError(msg) from error
        self._socket.setblocking(False)

    @property
    def device(self) -> Address:
        """The device's address (the socket's peer: fixed for the link's life)."""
        return self._device

    @property
    def local_address(self) -> Address:
        """The bound address (the port chosen when binding port 0)."""
        host, port = self._open().getsockname()[:2]
        return str(host), int(port)

    @property
    def drops(self) -> DropCounts:
        """Dropped datagrams, by reason (``FOREIGN_SOURCE`` for other senders)."""
        return self._receiver.drops

    def _open(self) -> socket.socket:
        if self._socket is None:
            msg = "the UDP link is closed"
            raise LinkClosedError(msg)
        return self._socket

    def send(self, command: Command) -> None:
        """One datagram to the device."""
        sock = self._open()
        frame = encode_command(command)
        try:
            try:
                sock.send(frame)
            except ConnectionRefusedError:
                # an earlier frame's "port unreachable", reported (and cleared) by this call
                # before it sent anything: this frame is still to go
                self.drops.add(DropReason.DEVICE_UNREACHABLE)
                sock.send(frame)
        except ConnectionRefusedError:  # still not listening: lost, as a frame on any wire
            self.drops.add(DropReason.DEVICE_UNREACHABLE)
        except OSError as error:
            msg = f"UDP send to {self.device[0]}:{self.device[1]} failed: {error}"
            raise LinkError(msg) from error

    def receive(self, timeout: float) -> Sample | None:
        """The next valid sample from the device address, or None after ``timeout`` s.

        Also None, before ``timeout``, once ``MAX_DATAGRAMS_PER_RECEIVE`` datagrams were read
        without a valid sample among them: under a flood of junk (from anyone, the device's
        address included) the caller gets its turn to send, so its frames keep reaching the
        device. A loop that read while datagrams kept coming would never return.
        """
        sock = self._open()
        deadline = time.monotonic() + timeout
        for _ in range(MAX_DATAGRAMS_PER_RECEIVE):
            remaining = deadline - time.monotonic()
            readable, _, _ = select.select([sock], [], [], max(0.0, remaining))
            if not readable:
                return None
            try:
                data, source = sock.recvfrom(4 * FRAME_SIZE)
            except BlockingIOError:
                continue
            except ConnectionRefusedError:
                self.drops.add(DropReason.DEVICE_UNREACHABLE)  # sent while it was not listening
                continue
            except OSError as error:
                msg = f"UDP receive failed: {error}"
                raise LinkError(msg) from error
            if (str(source[0]), int(source[1])) != self.device:
                self.drops.add(DropReason.FOREIGN_SOURCE)
                continue
            sample = self._receiver.receive(data)
            if sample is not None:
                return sample
        return None

    def close(self) -> None:
        """Close the socket."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None


class SerialLink:
    """SLIP-framed frames over a (USB) serial port, through pyserial."""

    def __init__(self, port: str, baudrate: int = 921_600) -> None:
        """Open ``port`` (e.g. ``/dev/ttyACM0``) at ``baudrate``, locked for this link alone.

        The lock (pyserial's ``exclusive``: ``flock`` on the port, taken before anything about
        the port is changed) keeps a second writer off the amplifier's command line: a driver
        started twice, or one reopening a port path that now names another device (a pseudo-
        terminal's number is reused once its last holder closes it). The second open raises
        :class:`LinkError`; a driver retrying it succeeds once the first holder lets go.
        """
        self.port = port
        self._receiver = SampleReceiver()
        self._decoder = SlipDecoder()
        self._frames: list[bytes] = []
        try:
            # reads and writes never block (pyserial opens the port O_NONBLOCK); send waits
            # for room in the port's buffer itself (see there)
            self._serial: serial.Serial | None = serial.Serial(
                port, baudrate, timeout=0, exclusive=True
            )
        except (serial.SerialException, ValueError) as error:
            msg = f"cannot open serial port {port}: {error}"
            raise LinkError(msg) from error

    @property
    def drops(self) -> DropCounts:
        """Dropped frames, by reason (``FRAMING`` for bytes that made no SLIP frame)."""
        return self._receiver.drops

    def _open(self) -> serial.Serial:
        if self._serial is None:
            msg = "the serial link is closed"
            raise LinkClosedError(msg)
        return self._serial

    def send(self, command: Command) -> None:
        """One SLIP-framed command, written whole, or LinkError.

        LinkError also if the port has had no room for it for ``WRITE_TIMEOUT`` s: a device
        that stops reading must not block the driver, its 0 V included. Not pyserial's
        ``write_timeout``: that raises after a write that went out whole when the clock passed
        the timeout meanwhile (pyserial issue 281), so a writer preempted for 50 ms would call
        a working link broken. Here only a port found full, at a poll made after the deadline,
        times out.
        """
        fd = self._open().fileno()
        data = memoryview(slip_encode(encode_command(command)))
        deadline = time.monotonic() + WRITE_TIMEOUT
        while data:
            try:
                data = data[os.write(fd, data) :]
                continue
            except BlockingIOError:
                pass  # the port's buffer is full
            except OSError as error:
                msg = f"serial write failed: {error}"
                raise LinkError(msg) from error
            _, writable, _ = select.select([], [fd], [], max(0.0, deadline - time.monotonic()))
            if not writable:
                msg = f"serial write timed out: no room in the port for {WRITE_TIMEOUT} s"
                raise LinkError(msg)

    def receive(self, timeout: float) -> Sample | None:
        """The next valid sample, or None after ``timeout`` s."""
        port = self._open()
        deadline = time.monotonic() + timeout
        while True:
            while self._frames:
                sample = self._receiver.receive(self._frames.pop(0))
                if sample is not None:
                    return sample
            remaining = deadline - time.monotonic()
            if remaining < 0.0:
                return None
            try:
                readable, _, _ = select.select([port.fileno()], [], [], remaining)
                data = port.read(port.in_waiting or 1) if readable else b""
            except (serial.SerialException, OSError) as error:
                msg = f"serial read failed: {error}"
                raise LinkError(msg) from error
            if not readable:
                return None
            before = self._decoder.bad_frames
            self._frames += self._decoder.feed(data)
            for _ in range(self._decoder.bad_frames - before):
                self.drops.add(DropReason.FRAMING)

    def close(self) -> None:
        """Close the port."""
        if self._serial is not None:
            self._serial.close()
            self._serial = None
