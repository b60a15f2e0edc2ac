"""``ros2 run dea_controller pid_controller``: PID with output limits and anti-windup."""

from __future__ import annotations

from dea_controller.laws.catalogue import PID
from dea_controller.loop.law_builders import BUILDERS
from dea_controller.nodes.controller_node import ControllerNode
from dea_interfaces.node_runtime import run_node


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``pid_controller`` executable."""
    return run_node(lambda: ControllerNode(BUILDERS[PID]), args)
