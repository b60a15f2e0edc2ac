"""``ros2 run dea_controller pbsmc_controller``: the paper's PBSMC (eqs. 1-13) as a node."""

from __future__ import annotations

from dea_controller.laws.catalogue import PBSMC
from dea_controller.loop.law_builders import BUILDERS
from dea_controller.nodes.controller_node import ControllerNode
from dea_interfaces.node_runtime import run_node


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``pbsmc_controller`` executable."""
    return run_node(lambda: ControllerNode(BUILDERS[PBSMC]), args)
