"""Work handed from the device's I/O thread to a thread of its own (ROS-free).

The I/O thread is what keeps the device safe: it sends a frame every sample period, and the
watchdogs' 0 V. It must never block on anything but the device link. A DDS write can: Fast
DDS's shared-memory transport was seen to hold a publisher for about 1 s after a subscriber
was killed (kill -9), and the I/O thread publishing the samples itself then stopped sending
frames for that long, leaving only the device's own watchdog. So the I/O thread puts what it
would publish in an :class:`Outbox` and a second thread publishes it, in order. The queue is
bounded: while the publisher is stuck the oldest messages are dropped, and counted.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable


class Outbox:
    """Calls put in by one thread, run in order by a thread of the outbox's own."""

    def __init__(self, capacity: int = 10_000, name: str = "outbox") -> None:
        """Start the thread; at most ``capacity`` calls wait (older ones are dropped)."""
        if capacity <= 0:
            msg = f"capacity must be positive, got {capacity}"
            raise ValueError(msg)
        self._pending: deque[Callable[[], None]] = deque()
        self._capacity = capacity
        self._changed = threading.Condition()
        self._closed = False
        self.dropped = 0  # calls dropped because the queue was full
        self.failed = 0  # calls that raised (the error is kept in ``last_error``)
        self.last_error: BaseException | None = None
        self._busy = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, call: Callable[[], None]) -> None:
        """Run ``call`` on the outbox's thread, after those put before it; never blocks."""
        with self._changed:
            if self._closed:
                return
            if len(self._pending) >= self._capacity:
                self._pending.popleft()
                self.dropped += 1
            self._pending.append(call)
            self._changed.notify()

    def drain(self, timeout: float) -> bool:
        """Wait until every call put so far has run; False if ``timeout`` s passed first."""
        with self._changed:
            return self._changed.wait_for(lambda: not self._pending and not self._busy, timeout)

    def close(self, timeout: float = 1.0) -> None:
        """Run what is pending (for ``timeout`` s at most), then stop the thread."""
        self.drain(timeout)
        with self._changed:
            self._closed = True
            self._changed.notify_all()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._pending or self._closed)
                if not self._pending:
                    return  # closed and empty
                call = self._pending.popleft()
                self._busy = True
            try:
                call()
            except Exception as error:  # a publisher of a context shutting down, say
                self.failed += 1
                self.last_error = error
            finally:
                with self._changed:
                    self._busy = False
                    self._changed.notify_all()
