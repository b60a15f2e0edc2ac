"""``ros2 run dea_controller open_loop_controller``: the paper's "None" baseline as a node.

Its law, the static inverse of eq. (15), and its parameters are in
:mod:`dea_controller.loop.law_builders`.
"""

from __future__ import annotations

from dea_controller.laws.catalogue import OPEN_LOOP
from dea_controller.loop.law_builders import BUILDERS
from dea_controller.nodes.controller_node import ControllerNode
from dea_interfaces.node_runtime import run_node


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``open_loop_controller`` executable."""
    return run_node(lambda: ControllerNode(BUILDERS[OPEN_LOOP]), args)
