"""Following a recorded run from outside, through the recorder's ``/diagnostics``.

The sweep runner (and the system tests) start the nodes as processes; this is their view of the
run over DDS, in its own rclpy context on the run's domain, spun in a background thread. It
offers no parameter services, so the recorder does not mistake it for a node of the run.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from dea_controller.recording.recorder_status import (
    DIAGNOSTICS_TOPIC,
    STATUS_NAME,
    RecorderStatus,
    parse_status,
)
from dea_interfaces.contract import DISPLACEMENT_TOPIC
from dea_interfaces.msg import Displacement
from dea_interfaces.qos import LOOP_QOS


class BackgroundNode:
    """An rclpy node in a context of its own on one domain, spun in a daemon thread."""

    def __init__(
        self, name: str, domain_id: int, *, parameter_services: bool = True, rosout: bool = True
    ) -> None:
        """Join ``domain_id`` with a node called ``name`` and start spinning it.

        ``rosout=False`` gives the node no /rosout publisher: rcl keeps one per node name for
        the whole process and warns ("Publisher already registered") when a second node of
        the name joins, as the sweep's monitors of runs at once do.
        """
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(
            name,
            context=self.context,
            start_parameter_services=parameter_services,
            enable_rosout=rosout,
        )
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self.context.ok():
                    raise
                return

    def close(self) -> None:
        """Leave the domain."""
        self.context.try_shutdown()
        self._thread.join(timeout=5)
        self.node.destroy_node()


class RunMonitor(BackgroundNode):
    """Listens to the recorder's status on one ROS domain."""

    def __init__(self, domain_id: int) -> None:
        """Join ``domain_id`` and start listening."""
        self.status = RecorderStatus()
        self._changed = threading.Condition()
        super().__init__("sweep_monitor", domain_id, parameter_services=False, rosout=False)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_status, 10)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name != STATUS_NAME:
                continue
            pairs = [(pair.key, pair.value) for pair in status.values]
            with self._changed:
                self.status = parse_status(pairs, self.status.reports + 1)
                self._changed.notify_all()

    def wait_for_status(
        self, condition: Callable[[RecorderStatus], bool], timeout: float
    ) -> RecorderStatus | None:
        """The first status (the current one included) for which ``condition`` holds, or None."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while not condition(self.status):
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self._changed.wait(remaining):
                    return None
            return self.status


class StartGate(BackgroundNode):
    """One more reader of the loop's samples, that a held run waits for: it starts the run.

    The plant (or driver) of a sweep's run gets one more ``wait_for_subscribers`` than the loop
    has readers, and holds its first sample until this node's subscription is matched: the
    sweep opens the gate once the recorder has every node's parameters, which a run could
    otherwise end before (it ends by itself, ``duration`` after its first sample; a loaded
    machine's or another host's recorder was seen to read a 3 s driver's parameters too late).
    Once the run has started, :meth:`close` leaves it (a run that has started never stops for
    a reader leaving).
    """

    def __init__(self, domain_id: int) -> None:
        """Join ``domain_id`` with a subscription of the samples."""
        super().__init__("sweep_start_gate", domain_id, parameter_services=False, rosout=False)
        self.node.create_subscription(
            Displacement, DISPLACEMENT_TOPIC, lambda _sample: None, LOOP_QOS
        )
