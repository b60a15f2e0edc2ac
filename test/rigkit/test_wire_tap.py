"""The test-side helpers of rigkit.wire_tap: loopback ports, and writes to a pty that
lose nothing."""

from __future__ import annotations

import contextlib
import os
import random
import socket
import threading
import tty

import pytest

from rigkit.wire_tap import free_udp_port, write_all


def test_free_udp_port_stays_in_its_range_and_skips_a_held_port() -> None:
    """Of a two-port range with one port held by a socket, the other one is returned every
    time: the port is checked by binding it, and never chosen outside ``ports``."""
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as held:
        for first in range(2000, 7399, 2):
            try:
                held.bind(("127.0.0.1", first))
            except OSError:
                continue
            break
        ports = range(first, first + 2)
        assert {free_udp_port(ports) for _ in range(20)} <= {first + 1}


@pytest.mark.parametrize("ports", [range(0), range(0, 10), range(65530, 65540)])
def test_free_udp_port_refuses_a_range_that_is_not_of_ports(ports: range) -> None:
    """An empty range, port 0 (the kernel's choice) or ports past 65535 are refused."""
    with pytest.raises(ValueError, match="not a range of UDP ports"):
        free_udp_port(ports)


def test_write_all_delivers_every_byte_past_a_full_pty_and_times_out_on_a_reader_that_stops() -> (
    None
):
    """256 KiB into a pty (its buffer holds far less) while a reader drains it in small sips:
    every byte arrives in order, where one os.write on the non-blocking end writes part of it;
    with no reader at all, TimeoutError says how much was left."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    data = random.Random(1).randbytes(256 * 1024)
    received = bytearray()

    def read_slowly() -> None:
        while len(received) < len(data):
            received.extend(os.read(slave, 1024))

    reader = threading.Thread(target=read_slowly, daemon=True)
    reader.start()
    write_all(master, data, timeout=10.0)
    reader.join(timeout=10.0)
    assert bytes(received) == data
    with pytest.raises(TimeoutError, match=r"bytes unwritten after 0\.2 s"):
        write_all(master, data, timeout=0.2)
    os.close(master)
    os.close(slave)
