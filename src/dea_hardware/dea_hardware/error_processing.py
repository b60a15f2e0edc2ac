"""An internal error's way into the lifecycle's ErrorProcessing, from any thread.

The error's reason is latched (named in ``/diagnostics``, until ``~/reset``), and the node is
sent through a transition whose callback fails, so that rclpy runs ``on_error`` (which
releases the device). Only the executor may run a transition (it owns the state machine): an
error on the I/O thread sets a flag, and a steady timer takes it on the executor within
``POLL`` s. Not a guard condition: rclpy's EventsExecutor, the nodes' executor, refuses them.
0 V does not wait for any of this (the safety layer applies it at once).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from dea_hardware.lifecycle_refusal import trigger

POLL = 0.01  # s: how soon an internal error's transition runs on the executor


class ErrorProcessing:
    """The last internal error's reason, and the failing transition it schedules."""

    def __init__(self, node: LifecycleNode, state: Callable[[], str]) -> None:
        self._node = node
        self._state = state
        self._lock = threading.Lock()
        self._reason: str | None = None  # the last internal error, until ~/reset
        self._scheduled = threading.Event()
        self._fail_next = False  # the executor's only
        node.create_timer(POLL, self._run_scheduled, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def reason(self) -> str | None:
        """The last internal error, or None (none since the last reset)."""
        with self._lock:
            return self._reason

    def latch(self, reason: str) -> None:
        """Keep ``reason`` (any thread)."""
        with self._lock:
            self._reason = reason

    def clear(self) -> None:
        """Forget the reason (``~/reset``)."""
        with self._lock:
            self._reason = None

    def schedule(self) -> None:
        """Run the failing transition on the executor, soon (any thread)."""
        self._scheduled.set()

    def failing(self, transition: str) -> bool:
        """Whether this transition is the one scheduled after an internal error (it fails)."""
        if not self._fail_next:
            return False
        self._fail_next = False
        self._node.get_logger().error(f"{transition}: an internal error; to ErrorProcessing")
        return True

    def _run_scheduled(self) -> None:
        if not self._scheduled.is_set():
            return
        self._scheduled.clear()
        try:
            state = self._state()
            transition: Callable[[], TransitionCallbackReturn]
            if state == "active":
                transition = self._node.trigger_deactivate
            elif state == "inactive":
                transition = self._node.trigger_cleanup
            else:
                return  # unconfigured or finalized: no device held
            self._fail_next = True
            trigger(self._node, transition, state)
        except Exception as error:  # the fault is latched already
            self._fail_next = False
            self._node.get_logger().error(f"could not run ErrorProcessing: {error!r}")
