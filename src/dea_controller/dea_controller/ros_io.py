"""Topic names, QoS profiles and the process entry point shared by this package's nodes."""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DISPLACEMENT_TOPIC = "dea/displacement"
VOLTAGE_COMMAND_TOPIC = "dea/voltage_command"
REFERENCE_TOPIC = "dea/reference"
CONTROLLER_STATE_TOPIC = "dea/controller_state"

# The loop's topics: the ROS default profile (reliable, volatile, keep last 10).
LOOP_QOS = QoSProfile(depth=10)

# The reference is published ahead of the loop in bursts; a late-joining controller must still
# receive what was published before it matched, hence transient local with a deep history.
REFERENCE_HISTORY_DEPTH = 2000
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=REFERENCE_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class NodeStartError(Exception):
    """A node refused to start (bad parameters); the message says why."""


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin it until SIGINT/SIGTERM; return the exit status.

    A node that refuses its parameters (``ValueError`` or :class:`NodeStartError` from its
    constructor) exits with status 2 after printing the reason.
    """
    rclpy.init(args=args)
    node: Node | None = None
    status = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (ValueError, NodeStartError) as error:
        print(f"[FATAL] {error}", file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
