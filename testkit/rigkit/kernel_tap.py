"""A passive tap on loopback UDP: every datagram the kernel delivers to one port, with its time.

The tap sees them beside the receiver, with the kernel's arrival time (not in its path, so the
device contract's "commands only from the configured host" is untouched).

A raw IPv4 socket gets a copy of every UDP datagram the machine receives (root only). A
classic BPF filter in the kernel keeps only those to ``port``: under a junk flood at another
port the tap must not have to look at 100,000 datagrams a second itself. The arrival stamps are
the kernel's (SO_TIMESTAMPNS, CLOCK_REALTIME): this process's own scheduling does not move them.
"""

from __future__ import annotations

import ctypes
import socket
import struct
import threading
from dataclasses import dataclass
from pathlib import Path

SO_ATTACH_FILTER = 26  # <asm-generic/socket.h>; not exported by the socket module
SO_TIMESTAMPNS = 35
SO_RCVBUFFORCE = 33
RECEIVE_BUFFER = 32 * 1024 * 1024  # bytes: a datagram takes about 1 kB of it
_TIMESPEC = struct.Struct("qq")
# struct sock_filter {u16 code; u8 jt; u8 jf; u32 k}, on the IPv4 header a raw socket receives
_LDX_IP_HEADER_LENGTH = 0xB1  # BPF_LDX|BPF_B|BPF_MSH: X = 4 * (packet[k] & 0x0f)
_LD_HALF_AT_X = 0x48  # BPF_LD|BPF_H|BPF_IND: A = u16 at packet[X + k]
_JUMP_IF_EQUAL = 0x15  # BPF_JMP|BPF_JEQ|BPF_K
_RETURN = 0x06  # BPF_RET|BPF_K: keep that many bytes (0: drop)


def _destination_port_filter(port: int) -> list[tuple[int, int, int, int]]:
    return [
        (_LDX_IP_HEADER_LENGTH, 0, 0, 0),
        (_LD_HALF_AT_X, 0, 0, 2),  # the UDP header's destination port
        (_JUMP_IF_EQUAL, 0, 1, port),
        (_RETURN, 0, 0, 0xFFFF),
        (_RETURN, 0, 0, 0),
    ]


@dataclass(frozen=True)
class Tapped:
    """One datagram: kernel arrival (ns, CLOCK_REALTIME), source port, payload."""

    arrival_ns: int
    source_port: int
    payload: bytes


class KernelTap:
    """Records the datagrams to ``port`` on this machine, in a thread, until :meth:`close`."""

    def __init__(self, port: int) -> None:
        """Open the raw socket (PermissionError without CAP_NET_RAW) and start recording."""
        self.port = port
        self.seen: list[Tapped] = []
        self._recorded = threading.Condition()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_UDP)
        program = _destination_port_filter(port)
        self._program = ctypes.create_string_buffer(
            b"".join(struct.pack("HBBI", *op) for op in program)
        )
        fprog = struct.pack("HL", len(program), ctypes.addressof(self._program))
        self._socket.setsockopt(socket.SOL_SOCKET, SO_ATTACH_FILTER, fprog)
        self._socket.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        # seconds of frames, should this thread be starved (root may exceed rmem_max)
        self._socket.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, RECEIVE_BUFFER)
        self._socket.settimeout(0.1)  # so that close() is seen
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._record, name="wire_tap", daemon=True)
        self._thread.start()

    def _record(self) -> None:
        while not self._stop.is_set():
            try:
                packet, ancillary, _, _ = self._socket.recvmsg(
                    65535, socket.CMSG_SPACE(_TIMESPEC.size)
                )
            except TimeoutError:
                continue
            except OSError:
                return  # closed
            header = (packet[0] & 0x0F) * 4
            source, destination = struct.unpack_from("!HH", packet, header)
            if destination != self.port:
                continue  # queued before the filter was attached
            arrival = next(
                (
                    sec * 1_000_000_000 + nsec
                    for level, kind, data in ancillary
                    if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS
                    for sec, nsec in [_TIMESPEC.unpack(data[: _TIMESPEC.size])]
                ),
                None,
            )
            if arrival is None:
                continue  # cannot happen with SO_TIMESTAMPNS set; never guess a time
            with self._recorded:
                self.seen.append(Tapped(arrival, source, packet[header + 8 :]))
                self._recorded.notify_all()

    def snapshot(self) -> list[Tapped]:
        """What was recorded so far, by arrival."""
        with self._recorded:
            return list(self.seen)

    def snapshot_past(self, instant_ns: int, timeout: float) -> list[Tapped] | None:
        """Everything that arrived up to ``instant_ns`` (CLOCK_REALTIME), and on.

        The kernel queues the datagrams in arrival order, so once one that arrived after
        ``instant_ns`` is recorded, none before it is still waiting in the socket: a snapshot
        taken earlier can miss the newest frames when this thread is behind (a loaded
        machine), and a gap would be measured that the device never saw. None if no datagram
        after ``instant_ns`` was recorded within ``timeout`` s.
        """
        with self._recorded:
            if not self._recorded.wait_for(
                lambda: bool(self.seen) and self.seen[-1].arrival_ns > instant_ns, timeout
            ):
                return None
            return list(self.seen)

    def close(self) -> None:
        """Stop recording."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._socket.close()


def backlog_drops() -> tuple[int, int]:
    """The kernel's receive backlog, summed over the CPUs, from /proc/net/softnet_stat.

    (datagrams dropped because it was full, times its processing ran out of budget with work
    left).

    Loopback delivers every datagram through this backlog, the flood's and the loop's alike;
    work left over goes to ksoftirqd, a normal-priority thread.
    """
    dropped = squeezed = 0
    for line in Path("/proc/net/softnet_stat").read_text().splitlines():
        fields = [int(f, 16) for f in line.split()]
        dropped, squeezed = dropped + fields[1], squeezed + fields[2]
    return dropped, squeezed
