"""The test-side helpers of dea_hardware.wire_tap that choose loopback ports."""

from __future__ import annotations

import contextlib
import socket

import pytest

from dea_hardware.wire_tap import free_udp_port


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
