"""Publishing without holding Python's GIL while DDS writes (a node adapter's helper).

rclpy's ``Publisher.publish`` calls ``rcl_publish`` with the GIL held (``Publisher::publish``
in rclpy's ``publisher.cpp`` releases nothing). A DDS write can block: a reliable Fast DDS
writer waits up to its ``max_blocking_time`` (100 ms) for room in its history, and under a junk
flood with the readers' processes starved of CPU single writes here took 74 ms and 335 ms.
While a write waits, no other thread of the process runs Python: the driver's device I/O
thread, which sends the device a frame every sample period, stopped for as long (a 74 ms gap
at the device, past its 50 ms watchdog). Handing the write to a thread of its own
(:mod:`dea_hardware.outbox`) does not help while that thread keeps the GIL.

:class:`GilFreePublisher` serializes the message with the GIL (``rclpy.serialization``: no
DDS involved, microseconds) and writes it with ``rcl_publish_serialized_message``, called
through ctypes, which releases the GIL for the length of the call. A blocked write then holds
up only the thread that made it. The C types mirror ``rcutils/types/uint8_array.h`` and
``rcutils/allocator.h``; the write reads only the buffer and its length.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from rclpy.publisher import Publisher
from rclpy.serialization import serialize_message

_RCL_RET_OK = 0
_ERROR_MESSAGE_MAX_LENGTH = 1024  # RCUTILS_ERROR_MESSAGE_MAX_LENGTH


class PublishError(RuntimeError):
    """``rcl_publish_serialized_message`` failed (a write that timed out, say)."""


class _Allocator(ctypes.Structure):
    _fields_ = [
        ("allocate", ctypes.c_void_p),
        ("deallocate", ctypes.c_void_p),
        ("reallocate", ctypes.c_void_p),
        ("zero_allocate", ctypes.c_void_p),
        ("state", ctypes.c_void_p),
    ]


class _SerializedMessage(ctypes.Structure):
    _fields_ = [
        ("buffer", ctypes.c_void_p),
        ("buffer_length", ctypes.c_size_t),
        ("buffer_capacity", ctypes.c_size_t),
        ("allocator", _Allocator),
    ]


class _ErrorString(ctypes.Structure):
    _fields_ = [("text", ctypes.c_char * _ERROR_MESSAGE_MAX_LENGTH)]


def _loaded_library(name: str) -> ctypes.CDLL:
    """A shared library rclpy has loaded already.

    By its name, else by the path it was mapped from (for a loader that does not match a bare
    name against the objects it has loaded).
    """
    try:
        return ctypes.CDLL(name)
    except OSError:
        for line in Path("/proc/self/maps").read_text().splitlines():
            path = line.rpartition(" ")[2]
            if Path(path).name == name:
                return ctypes.CDLL(path)
        raise


class _Rcl:
    """The two C functions, with their signatures; loaded once."""

    def __init__(self) -> None:
        rcl = _loaded_library("librcl.so")
        rcutils = _loaded_library("librcutils.so")
        self.publish = rcl.rcl_publish_serialized_message
        self.publish.argtypes = [
            ctypes.c_void_p,
            ctypes.POINTER(_SerializedMessage),
            ctypes.c_void_p,
        ]
        self.publish.restype = ctypes.c_int
        self.error_string = rcutils.rcutils_get_error_string
        self.error_string.argtypes = []
        self.error_string.restype = _ErrorString
        self.reset_error = rcutils.rcutils_reset_error
        self.reset_error.argtypes = []
        self.reset_error.restype = None


_rcl: _Rcl | None = None


def _library() -> _Rcl:
    global _rcl  # loaded on first use, once rclpy has loaded the libraries
    if _rcl is None:
        _rcl = _Rcl()
    return _rcl


class GilFreePublisher:
    """Publishes on an rclpy ``publisher``'s topic, with its QoS, releasing the GIL to write."""

    def __init__(self, publisher: Publisher) -> None:
        """Wrap ``publisher`` (which keeps its other uses: matched counts, events)."""
        self.publisher = publisher
        self._rcl = _library()

    def publish(self, msg: object) -> None:
        """Serialize ``msg`` and write it; raises :class:`PublishError` if the write fails.

        Thread-safe as rcl's publish is; the publisher is kept alive for the call.
        """
        data = serialize_message(msg)
        pointer = ctypes.cast(ctypes.c_char_p(data), ctypes.c_void_p)
        serialized = _SerializedMessage(pointer, len(data), len(data), _Allocator())
        with self.publisher.handle:
            ret = self._rcl.publish(self.publisher.handle.pointer, ctypes.byref(serialized), None)
        if ret != _RCL_RET_OK:
            # rcl's error state is this thread's: read it and clear it for the next call
            reason = self._rcl.error_string().text.decode(errors="replace")
            self._rcl.reset_error()
            msg_text = f"publishing on {self.publisher.topic_name} failed ({ret}): {reason}"
            raise PublishError(msg_text)
