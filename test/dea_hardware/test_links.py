"""The device links over real transports: loopback UDP sockets and a pseudo-terminal pair.

The device side here is a bare socket or the pty's master end speaking the wire format: what a
lab's firmware would send, good and bad.
"""

from __future__ import annotations

import os
import socket
import time
import tty
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_hardware.links import (
    MAX_DATAGRAMS_PER_RECEIVE,
    WRITE_TIMEOUT,
    DeviceLink,
    LinkClosedError,
    LinkError,
    SerialLink,
    UdpLink,
)
from dea_hardware.wire import (
    Command,
    DropReason,
    Sample,
    SlipDecoder,
    decode_command,
    encode_sample,
    slip_encode,
)
from rigkit.wire_tap import udp_no_ports

LOOPBACK = "127.0.0.1"
SESSION = 4242  # the device's boot session
CONFIRMING = (1, 2, 3)  # a session is adopted on its third consecutive in-sequence frame


def sample(sequence: int) -> bytes:
    return encode_sample(
        Sample(adc_code=-5, sequence=sequence, time_ns=sequence * 1000, session=SESSION)
    )


def sequences(link: DeviceLink, count: int) -> list[int]:
    """The sequence numbers of the next ``count`` samples (each must come within 2 s)."""
    received = [link.receive(timeout=2.0) for _ in range(count)]
    assert all(s is not None for s in received)
    return [s.sequence for s in received if s is not None]


def received_until(link: DeviceLink, marker: int) -> list[Sample]:
    """Samples until the one numbered ``marker`` (or until none comes within 1 s)."""
    got = []
    while (s := link.receive(timeout=1.0)) is not None:
        got.append(s)
        if s.sequence == marker:
            break
    return got


@contextmanager
def udp_pair() -> Iterator[tuple[UdpLink, socket.socket]]:
    """A link and the device's socket, both on loopback, each knowing the other."""
    device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    device.bind((LOOPBACK, 0))
    link = UdpLink((LOOPBACK, 0), device.getsockname())
    device.connect(link.local_address)
    try:
        yield link, device
    finally:
        link.close()
        device.close()


@pytest.fixture
def udp() -> Iterator[tuple[UdpLink, socket.socket]]:
    with udp_pair() as pair:
        yield pair


def test_udp_commands_out_samples_in(udp: tuple[UdpLink, socket.socket]) -> None:
    link, device = udp
    link.send(Command(dac_code=26214, sequence=1, time_ns=5))
    assert decode_command(device.recv(64)).dac_code == 26214
    for k in CONFIRMING:
        device.send(sample(k))
    received = link.receive(timeout=2.0)
    assert received is not None
    assert (received.adc_code, received.sequence, received.session) == (-5, 3, SESSION)
    assert link.receive(timeout=0.01) is None  # nothing more: a timeout, not an error


def test_udp_drops_and_counts_every_bad_datagram(udp: tuple[UdpLink, socket.socket]) -> None:
    """Malformed, truncated, wrong-checksum, out-of-order and foreign datagrams are dropped,
    each counted under its reason, and the next good sample still comes through."""
    link, device = udp
    for k in (5, 6, 7):
        device.send(sample(k))
    good = sample(10)
    for datagram in (
        b"hello",
        good[:-4],
        good[:-1] + bytes([good[-1] ^ 1]),
        b"NOPE" + good[4:],
    ):
        device.send(datagram)
    device.send(good)
    device.send(sample(9))  # older
    device.send(sample(10))  # replayed
    device.send(sample(11))
    assert sequences(link, 3) == [7, 10, 11]
    assert link.drops.by_reason == {
        DropReason.UNCONFIRMED_SESSION: 2,
        DropReason.LENGTH: 1,  # the truncated frame
        DropReason.CHECKSUM: 1,
        DropReason.MAGIC: 2,  # b"hello" and b"NOPE"
        DropReason.OUT_OF_ORDER: 2,
    }


def test_a_strangers_datagrams_never_reach_the_link(udp: tuple[UdpLink, socket.socket]) -> None:
    """Valid samples from another sender, to the link's port: the kernel discards them (the
    socket is connected to the device), so they take no room in its buffer and no time of the
    driver; the device's own sample sent after them is the next one received."""
    link, device = udp
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    discarded_before = udp_no_ports()
    try:
        for k in range(1000):  # far more than the socket's buffer holds
            stranger.sendto(sample(k + 1), link.local_address)
    finally:
        stranger.close()
    for k in CONFIRMING:
        device.send(sample(5000 + k))
    assert sequences(link, 1) == [5003]
    assert link.drops.total == 2  # the device's first two, confirming its session
    assert udp_no_ports() - discarded_before >= 1000


def test_udp_receive_returns_after_a_bounded_number_of_junk_datagrams(
    udp: tuple[UdpLink, socket.socket],
) -> None:
    """A flood of junk from the device's own address queued before a good sample: one
    receive reads at most MAX_DATAGRAMS_PER_RECEIVE datagrams and returns None long before
    its timeout (the caller can send its frames in between); the sample comes with a later
    call, every junk datagram counted."""
    link, device = udp
    junk_count = MAX_DATAGRAMS_PER_RECEIVE + 36  # fits the default socket buffer
    for _ in range(junk_count):
        device.send(b"junk")
    for sequence in (1000, 1001, 1002):  # loopback: queued when send returns
        device.send(sample(sequence))
    timeout = 5.0
    started = time.monotonic()
    assert link.receive(timeout=timeout) is None
    assert time.monotonic() - started < timeout / 2  # returned for the bound, not the time
    assert link.drops.total == MAX_DATAGRAMS_PER_RECEIVE
    got = received_until(link, 1002)
    assert got
    assert got[-1].sequence == 1002
    assert link.drops.by_reason[DropReason.MAGIC] == junk_count


def test_a_device_not_listening_is_counted_not_a_broken_link() -> None:
    """Frames to a port nobody holds (a device rebooting): the ICMP "port unreachable" that
    comes back is counted as device_unreachable, by send and by receive, never raised; once
    the device listens again, the next frame reaches it."""
    placeholder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    placeholder.bind((LOOPBACK, 0))
    address = placeholder.getsockname()
    placeholder.close()  # the port is free: nobody listens there
    link = UdpLink((LOOPBACK, 0), address)
    try:
        for k in range(5):
            link.send(Command(0, k + 1, 0))
            assert link.receive(timeout=0.01) is None
        assert link.drops.by_reason[DropReason.DEVICE_UNREACHABLE] >= 5
        device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            device.bind(address)
            device.settimeout(2.0)
            link.send(Command(0, 6, 0))
            assert decode_command(device.recv(64)).sequence == 6
        finally:
            device.close()
    finally:
        link.close()


def test_a_closed_link_says_so() -> None:
    link = UdpLink((LOOPBACK, 0), (LOOPBACK, 9))
    link.close()
    with pytest.raises(LinkClosedError):
        link.send(Command(0, 0, 0))


def test_an_unusable_address_raises_a_link_error() -> None:
    with pytest.raises(LinkError, match="cannot bind"):
        UdpLink(("203.0.113.1", 0), (LOOPBACK, 9))  # not an address of this machine
    with pytest.raises(LinkError, match="cannot open serial port"):
        SerialLink("/dev/does-not-exist")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.binary(min_size=1, max_size=64), min_size=1, max_size=20))
def test_udp_fuzz_never_crashes(datagrams: list[bytes]) -> None:
    """Random datagrams over a real socket: each is a sample or a counted drop, and a good
    sample sent after them still arrives."""
    with udp_pair() as (link, device):
        for datagram in datagrams:
            device.send(datagram)
        marker = 2**31 + len(datagrams)  # newer than any fuzzed sequence number but 0
        for k in (2, 1, 0):
            device.send(sample(marker - k))
        got = received_until(link, marker)
        assert got
        assert got[-1].sequence == marker


@contextmanager
def serial_pair() -> Iterator[tuple[SerialLink, int]]:
    """A serial link on a pseudo-terminal's slave end; the device holds the master end.

    The link's lock keeps out any other process that opens the same pty by name (a driver of
    another test reconnecting to a path whose number this pty now reuses). A pty such a
    process grabbed first is kept open, so its number is not handed out again, and another
    one is taken.
    """
    taken: list[int] = []
    try:
        for _ in range(5):
            master, slave = os.openpty()
            taken += (master, slave)
            tty.setraw(slave)
            try:
                link = SerialLink(os.ttyname(slave))
                break
            except LinkError:
                continue
        else:
            pytest.fail("five ptys in a row were locked by another process")
        try:
            yield link, master
        finally:
            link.close()
    finally:
        for fd in taken:
            os.close(fd)


def test_a_second_serial_link_on_a_port_is_refused_until_the_first_closes() -> None:
    """Two writers on one amplifier's port is never allowed: a second SerialLink on a port
    already open raises LinkError saying the port is locked (and nothing of the first's port
    settings changes); once the first closes, it opens."""
    with serial_pair() as (link, master):
        port = link.port
        with pytest.raises(LinkError, match="lock"):
            SerialLink(port)
        link.send(Command(dac_code=1, sequence=1, time_ns=7))  # the first is unharmed
        assert SlipDecoder().feed(os.read(master, 256))
        link.close()
        second = SerialLink(port)
        second.close()


@pytest.fixture
def pty_pair() -> Iterator[tuple[SerialLink, int]]:
    with serial_pair() as pair:
        yield pair


def test_serial_commands_out_samples_in_over_a_pty(pty_pair: tuple[SerialLink, int]) -> None:
    link, master = pty_pair
    link.send(Command(dac_code=1234, sequence=3, time_ns=7))
    decoder = SlipDecoder()
    frames: list[bytes] = []
    while not frames:
        frames = decoder.feed(os.read(master, 256))
    assert decode_command(frames[0]).dac_code == 1234
    bad = sample(5)
    os.write(master, b"\xdb\x42noise" + slip_encode(bad[:-1] + b"\x00"))  # broken, bad CRC
    os.write(master, b"".join(slip_encode(sample(k)) for k in (1, 2, 3, 5, 4, 6)))
    assert sequences(link, 3) == [3, 5, 6]
    assert link.drops.by_reason == {
        DropReason.UNCONFIRMED_SESSION: 2,
        DropReason.FRAMING: 1,
        DropReason.CHECKSUM: 1,
        DropReason.OUT_OF_ORDER: 1,
    }


def test_a_serial_write_that_went_out_whole_is_never_a_timeout(
    pty_pair: tuple[SerialLink, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A writer that runs again only 0.2 s after each write went out whole (a preempted
    process; here every os.write is followed by a sleep) still sends, as long as the port has
    room: no LinkError, every frame whole. (pyserial's own write_timeout raises here: pyserial
    issue 281.)"""
    link, master = pty_pair
    write = os.write

    def preempted_write(fd: int, data: bytes) -> int:
        written = write(fd, data)
        time.sleep(0.2)  # the writer is not running: past WRITE_TIMEOUT before it looks
        return written

    assert WRITE_TIMEOUT < 0.2
    monkeypatch.setattr(os, "write", preempted_write)
    for sequence in (1, 2, 3):
        link.send(Command(dac_code=1000 + sequence, sequence=sequence, time_ns=7))
    monkeypatch.undo()
    decoder = SlipDecoder()
    frames: list[bytes] = []
    while len(frames) < 3:
        frames += decoder.feed(os.read(master, 256))
    assert [decode_command(frame).sequence for frame in frames] == [1, 2, 3]


def test_a_serial_port_the_device_stops_reading_times_out_the_write(
    pty_pair: tuple[SerialLink, int],
) -> None:
    """A device that reads nothing: once the port's buffer is full, send raises LinkError
    within about WRITE_TIMEOUT, never blocks; the frames before went out whole."""
    link, master = pty_pair
    sent, error = 0, None
    while error is None and sent < 100_000:  # a pty holds a few kB
        try:
            link.send(Command(dac_code=1, sequence=sent + 1, time_ns=7))
            sent += 1
        except LinkError as raised:
            error = raised
    assert error is not None
    assert "timed out" in str(error)
    assert sent > 10
    os.set_blocking(master, False)
    decoder = SlipDecoder()
    frames: list[bytes] = []
    while chunk := read_or_empty(master):
        frames += decoder.feed(chunk)
    assert [decode_command(frame).sequence for frame in frames[:sent]] == list(range(1, sent + 1))


def read_or_empty(fd: int) -> bytes:
    """What a non-blocking fd has, or b"" if nothing."""
    try:
        return os.read(fd, 65536)
    except BlockingIOError:
        return b""


@settings(max_examples=40, deadline=None)
@given(st.binary(max_size=600))
def test_serial_fuzz_never_crashes(noise: bytes) -> None:
    """Random bytes on the wire, then a good frame: the good frame still arrives."""
    with serial_pair() as (link, master):
        marker = 2**31 + len(noise)
        os.write(master, noise + b"".join(slip_encode(sample(marker - k)) for k in (2, 1, 0)))
        got = received_until(link, marker)
        assert got
        assert got[-1].sequence == marker
