r"""``ros2 run dea_controller composed_loop``: the loop's three nodes in one process.

The reference generator, one controller and the actuator's end of the loop (``plant_sim``, or
``hardware_driver`` in its place) run as the same nodes they are alone: the same names, topics,
parameters, QoS and bags, composed in one process on one executor, the way ROS 2's component
containers compose nodes. Why: the loop's every sample crosses the nodes twice (sample out,
command back). Between processes that is two trips through the middleware's transport and two
wake-ups of other processes on a machine of few cores; within one, neither.

    ros2 run dea_controller composed_loop --controller pbsmc --plant sim --ros-args \
        --params-file my_rig.yaml

``--controller`` is one of the catalogue's names (``pbsmc``, ``pid``, ``open_loop``),
``--plant`` ``sim`` or ``hardware``: the sim/hardware swap is that one word. ``--ros-args``
are ROS 2's: ``-p name:=value`` sets the parameter on every node of the process that declares
it (e.g. ``use_sim_time``); a parameter file sets each node's own under its node name, as for
nodes run alone. The process runs until Ctrl-C (SIGINT) or SIGTERM, or until the actuator's
run ends (its ``duration``): :func:`~dea_interfaces.node_runtime.run_nodes` says how it stops.
The recorder and the monitors stay processes of their own: a recorder must not share the
loop's executor (it writes to disk), nor a monitor its CPU.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from dea_controller.laws.catalogue import CONTROLLERS, PBSMC, controller_named
from dea_controller.loop.law_builders import BUILDERS
from dea_controller.nodes.controller_node import ControllerNode
from dea_controller.nodes.reference_generator_node import ReferenceGeneratorNode
from dea_interfaces.node_runtime import run_nodes

# --plant: the node class that stands for the actuator (same topics), imported when chosen: the
# hardware driver's package need not be installed for a simulated loop
ACTUATOR_NODES = {
    "sim": "dea_plant_sim.plant_sim_node:PlantSimNode",
    "hardware": "dea_hardware.hardware_driver_node:HardwareDriverNode",
}
EXECUTABLE = "composed_loop"


def actuator_node(plant: str) -> Callable[[], Node]:
    """The node class of ``--plant``; ImportError (naming the package) if it is not installed."""
    module, _, name = ACTUATOR_NODES[plant].partition(":")
    node_class: Callable[[], Node] = getattr(importlib.import_module(module), name)
    return node_class


def loop_nodes(controller: str, plant: str) -> list[Callable[[], Node]]:
    """What builds the composed loop's nodes, the actuator last (the process's run)."""
    law = BUILDERS[controller_named(controller)]
    return [ReferenceGeneratorNode, lambda: ControllerNode(law), actuator_node(plant)]


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """The command line without its ``--ros-args``; exits 2 with usage on a bad one."""
    parser = argparse.ArgumentParser(
        prog=EXECUTABLE,
        description="The reference generator, a controller and the plant (or the rig's "
        "driver) as nodes of one process. ROS arguments follow --ros-args.",
    )
    parser.add_argument("--controller", choices=CONTROLLERS, default=PBSMC)
    parser.add_argument("--plant", choices=sorted(ACTUATOR_NODES), default="sim")
    return parser.parse_args(list(argv))


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``composed_loop`` executable."""
    argv = sys.argv if args is None else args
    options = parse_arguments(remove_ros_args(argv)[1:])
    try:
        makers = loop_nodes(options.controller, options.plant)
    except ImportError as error:
        print(f"[FATAL] --plant {options.plant}: {error}", file=sys.stderr)
        return 2
    return run_nodes(makers, argv)
