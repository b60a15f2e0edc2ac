"""Junk datagrams at a loopback UDP port, as fast as one process can send them.

Run as a script: ``python junk_flood.py PORT LIMIT END_NS [NICE]``. It sends junk of several lengths
(none a valid frame but by a 2^-32 CRC chance) to ``127.0.0.1:PORT`` until ``LIMIT`` datagrams
or the wall-clock ``END_NS`` (``time.time_ns()``), then prints the count sent and the flood's
start and end (``time_ns()``). With NICE it runs at that nice value.

A Python loop of ``sendto`` costs a system call and an interpreter round per datagram, which
caps one sender near 100,000 datagrams/s on a slow machine. ``sendmmsg(2)`` hands the kernel a
whole batch in one call (glibc's, through ctypes: the socket module does not wrap it), so the
flood is the kernel's speed, not Python's.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import socket
import sys
import time

LENGTHS = (0, 1, 7, 24, 31, 32, 33, 64, 100, 512)  # bytes; a frame is 24 or 32
BATCH = 64  # datagrams per sendmmsg call


class _IoVec(ctypes.Structure):
    _fields_ = [("base", ctypes.c_void_p), ("length", ctypes.c_size_t)]


class _MsgHdr(ctypes.Structure):
    _fields_ = [
        ("name", ctypes.c_void_p),
        ("name_length", ctypes.c_uint32),
        ("iov", ctypes.POINTER(_IoVec)),
        ("iov_length", ctypes.c_size_t),
        ("control", ctypes.c_void_p),
        ("control_length", ctypes.c_size_t),
        ("flags", ctypes.c_int),
    ]


class _MMsgHdr(ctypes.Structure):
    _fields_ = [("header", _MsgHdr), ("sent", ctypes.c_uint)]


class Flood:
    """A batch of junk datagrams to one IPv4 port, sent with one sendmmsg call at a time."""

    def __init__(self, port: int, batch: int = BATCH) -> None:
        """Build the batch (random payloads of LENGTHS, in turn) and the socket."""
        self._libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # struct sockaddr_in: family (host order), port and address (network order), padding
        address = socket.AF_INET.to_bytes(2, sys.byteorder) + port.to_bytes(2, "big")
        self._address = ctypes.create_string_buffer(
            address + socket.inet_aton("127.0.0.1") + bytes(8), 16
        )
        lengths = [LENGTHS[i % len(LENGTHS)] for i in range(batch)]
        self._payloads = [ctypes.create_string_buffer(os.urandom(n), max(n, 1)) for n in lengths]
        self._vectors = (_IoVec * batch)(
            *(
                _IoVec(ctypes.cast(p, ctypes.c_void_p), n)
                for p, n in zip(self._payloads, lengths, strict=True)
            )
        )
        self._messages = (_MMsgHdr * batch)()
        for i, message in enumerate(self._messages):
            message.header.name = ctypes.cast(self._address, ctypes.c_void_p)
            message.header.name_length = 16
            message.header.iov = ctypes.pointer(self._vectors[i])
            message.header.iov_length = 1
        self.batch = batch

    def send(self, count: int) -> int:
        """Send up to ``count`` (at most one batch) datagrams; return how many went out.

        A full socket buffer (ENOBUFS, EAGAIN) sends fewer, or none: the flood goes on.
        """
        sent = self._libc.sendmmsg(self._socket.fileno(), self._messages, min(count, self.batch), 0)
        return max(int(sent), 0)

    def close(self) -> None:
        """Close the socket."""
        self._socket.close()


def main(argv: list[str]) -> int:
    """Flood until the limit or the end; print ``sent start_ns end_ns``."""
    port, limit, end, *niceness = (int(a) for a in argv)
    if niceness:
        os.setpriority(os.PRIO_PROCESS, 0, niceness[0])
    flood = Flood(port)
    sent = 0
    start = time.time_ns()
    try:
        while sent < limit and time.time_ns() < end:
            sent += flood.send(limit - sent)
    finally:
        flood.close()
    print(sent, start, time.time_ns(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
