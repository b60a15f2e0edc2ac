"""``ros2 run dea_controller tracking_monitor``: e_m and e_rms (eq. 17) live, period by period.

Subscribes ``dea/reference`` and ``dea/displacement``; at the end of every whole period of the
reference publishes ``dea/tracking_errors`` (``dea_interfaces/TrackingErrors``: that period's
e_m and e_rms, and those of the window so far, which at the run's end are the figures
``metrics`` gives for its bag: one implementation,
:class:`~dea_controller.analysis.live_metrics.LiveTrackingErrors`), and ``/diagnostics``: OK,
or WARN when the period's e_m is above ``warn_e_m``. It works on the samples' stamps, so it
runs beside a loop on the wall clock, in lockstep, or a bag played back.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from dea_controller.analysis.live_metrics import LiveTrackingErrors, PeriodErrors
from dea_interfaces.contract import (
    DISPLACEMENT_TOPIC,
    REFERENCE_TOPIC,
    TRACKING_ERRORS_TOPIC,
    set_stamp,
    stamp_to_ns,
)
from dea_interfaces.msg import Displacement, Reference, TrackingErrors
from dea_interfaces.node_runtime import declare_parameters, run_node, write_stats_file
from dea_interfaces.parameters import NON_NEGATIVE, POSITIVE, STATS_FILE, ParameterSpec
from dea_interfaces.qos import REFERENCE_QOS, TRACKING_ERRORS_QOS

DIAGNOSTICS_TOPIC = "/diagnostics"
QUEUE_DEPTH = 10_000  # displacement samples buffered while the monitor is busy (10 s at 1 kHz)
STATUS_NAME = "tracking_monitor"

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "period",
        1.0,
        "the reference's period (1/frequency)",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "skip",
        1,
        "whole periods left out of the window (as metrics --skip)",
        read_only=True,
        allowed=NON_NEGATIVE,
    ),
    ParameterSpec(
        "warn_e_m",
        10.0,
        "/diagnostics warns when a period's e_m is above this",
        read_only=True,
        unit="%",
        allowed=POSITIVE,
    ),
    STATS_FILE,
)


class TrackingMonitorNode(Node):
    """Measures each whole period as its samples come in."""

    def __init__(self) -> None:
        """Declare and validate the parameters; ValueError says which is wrong."""
        super().__init__("tracking_monitor")
        values = declare_parameters(self, PARAMETERS)
        self._live = LiveTrackingErrors(float(values["period"]), int(values["skip"]))
        self._period = float(values["period"])
        self._warn_e_m = float(values["warn_e_m"])
        self._errors_out = self.create_publisher(
            TrackingErrors, TRACKING_ERRORS_TOPIC, TRACKING_ERRORS_QOS
        )
        self._diagnostics_out = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_subscription(Reference, REFERENCE_TOPIC, self._on_reference, REFERENCE_QOS)
        # a deep queue: a monitor descheduled for a while (it is no part of the loop) must not
        # lose samples its window would then lack
        self.create_subscription(
            Displacement,
            DISPLACEMENT_TOPIC,
            self._on_displacement,
            QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE),
        )
        self.periods = 0  # dea/tracking_errors messages published
        # nobody answers its messages: let their readers have the last ones before the exit
        self.acknowledge_on_exit = True

    def destroy_node(self) -> None:
        """Write the stats file (the messages published), then destroy the node."""
        write_stats_file(self, {"periods": self.periods})
        super().destroy_node()

    def _on_reference(self, msg: Reference) -> None:
        self._live.add_reference(stamp_to_ns(msg.header.stamp), msg.position, msg.velocity)
        self._publish(self._live.completed())

    def _on_displacement(self, msg: Displacement) -> None:
        self._live.add_displacement(stamp_to_ns(msg.header.stamp), msg.position)
        self._publish(self._live.completed())

    def _publish(self, done: list[PeriodErrors]) -> None:
        for period in done:
            msg = TrackingErrors()
            set_stamp(msg.header.stamp, period.end_ns)
            msg.period_index = period.index
            msg.period = self._period
            msg.period_e_m = period.period.max_error_percent
            msg.period_e_rms = period.period.rms_error_percent
            msg.period_samples = period.period.samples
            window = period.window
            msg.e_m = window.max_error_percent if window else math.nan
            msg.e_rms = window.rms_error_percent if window else math.nan
            msg.samples = window.samples if window else 0
            self._errors_out.publish(msg)
            self._report(msg)
            self.periods += 1

    def _report(self, errors: TrackingErrors) -> None:
        status = DiagnosticStatus()
        status.name = STATUS_NAME
        status.hardware_id = "dea"
        high = errors.period_e_m > self._warn_e_m
        status.level = DiagnosticStatus.WARN if high else DiagnosticStatus.OK
        status.message = (
            f"period {errors.period_index}: e_m {errors.period_e_m:.2f} % "
            + (f"above {self._warn_e_m:g} %" if high else "")
        ).strip()
        status.values = [
            KeyValue(key=key, value=f"{value:.6g}")
            for key, value in (
                ("period_index", errors.period_index),
                ("period_e_m", errors.period_e_m),
                ("period_e_rms", errors.period_e_rms),
                ("e_m", errors.e_m),
                ("e_rms", errors.e_rms),
                ("samples", errors.samples),
            )
        ]
        array = DiagnosticArray()
        array.header.stamp = errors.header.stamp
        array.status = [status]
        self._diagnostics_out.publish(array)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``tracking_monitor`` executable."""
    return run_node(TrackingMonitorNode, args)
