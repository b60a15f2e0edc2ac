"""``ros2 run dea_controller live_view``: the loop's topics in Foxglove, without a ROS install.

A Foxglove WebSocket server (the Foxglove SDK, from PyPI) on ``host``:``port``. Each of
``topics`` is subscribed serialized and served as it came (CDR), with its type's full
definition as the schema (``ros2msg``, as a bag embeds it), so Foxglove decodes every field.
Open ``ws://<host>:<port>`` in Foxglove (the app or app.foxglove.dev) and import the shipped
layout ``share/dea_controller/config/foxglove_layout.json``: reference against displacement,
the voltages, the error, the live e_m / e_rms of ``tracking_monitor`` and the controller's
terms. On a stock install ``foxglove_bridge`` serves the same topics to the same layout.
"""

from __future__ import annotations

from collections.abc import Callable

import foxglove
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from dea_controller.recording.message_types import typestore_for
from dea_controller.recording.ros_conversions import message_class
from dea_interfaces.contract import (
    LOOP_TOPIC_TYPES,
    REFERENCE_TOPIC,
    TRACKING_ERRORS_TOPIC,
    TRACKING_ERRORS_TYPE,
    absolute,
)
from dea_interfaces.node_runtime import NodeStartError, declare_parameters, run_node
from dea_interfaces.parameters import PORT_NUMBERS, ParameterSpec
from dea_interfaces.qos import REFERENCE_HISTORY_DEPTH

# the topics the view knows the types of: the loop's and the monitor's
VIEWED_TYPES = {**LOOP_TOPIC_TYPES, TRACKING_ERRORS_TOPIC: TRACKING_ERRORS_TYPE}

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("host", "127.0.0.1", "address the server binds (0.0.0.0: every interface)", True),
    ParameterSpec(
        "port",
        8765,
        "TCP port of the server (0: any free one, logged)",
        read_only=True,
        allowed=PORT_NUMBERS,
    ),
)


class LiveViewNode(Node):
    """Serves the viewed topics to Foxglove clients as they arrive."""

    def __init__(self) -> None:
        """Start the server and subscribe the topics; NodeStartError says why it cannot."""
        super().__init__("live_view")
        values = declare_parameters(self, PARAMETERS)
        port = int(values["port"])
        store = typestore_for(VIEWED_TYPES.values())
        try:
            self._server = foxglove.start_server(name="dea", host=str(values["host"]), port=port)
        except Exception as error:  # the SDK raises its own error for a port it cannot bind
            msg = f"the live view cannot serve on {values['host']}:{port}: {error}"
            raise NodeStartError(msg) from error
        self.served = 0
        for topic, msgtype in VIEWED_TYPES.items():
            definition, _ = store.generate_msgdef(msgtype, ros_version=2)
            schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=definition.encode())
            channel = foxglove.Channel(absolute(topic), schema=schema, message_encoding="cdr")
            # what was published before we came: the trajectory, the periods measured
            transient = topic in (REFERENCE_TOPIC, TRACKING_ERRORS_TOPIC)
            qos = QoSProfile(
                depth=REFERENCE_HISTORY_DEPTH if transient else 100,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if transient
                else DurabilityPolicy.VOLATILE,
            )
            self.create_subscription(
                message_class(msgtype), topic, self._forward(channel), qos, raw=True
            )
        self.get_logger().info(
            f"live view: ws://{values['host']}:{self._server.port} ({len(VIEWED_TYPES)} topics)"
        )

    def _forward(self, channel: foxglove.Channel) -> Callable[[bytes], None]:
        clock = self.get_clock()

        def forward(data: bytes) -> None:
            channel.log(bytes(data), log_time=clock.now().nanoseconds)
            self.served += 1

        return forward

    def destroy_node(self) -> None:
        """Stop the server, then destroy the node."""
        self._server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``live_view`` executable."""
    return run_node(LiveViewNode, args)
