"""The suite's controllers by name (ROS-free): one name, one node, one label each.

A controller has one name everywhere: as the sweep's ``--controllers`` takes it, as a bag's
``custom_data`` records it, as ``ControllerState.controller`` carries it and as analysis groups
runs by it. Each runs as a node of its own
(:data:`CONTROLLER_EXECUTABLES`, the ``ros2 run dea_controller`` name), and tables and figures
call it by its label (:data:`CONTROLLER_LABELS`).
"""

from __future__ import annotations

from typing import Final

OPEN_LOOP: Final = "open_loop"
PID: Final = "pid"
PBSMC: Final = "pbsmc"
CONTROLLERS: Final = (OPEN_LOOP, PID, PBSMC)
CONTROLLER_EXECUTABLES: Final = {
    OPEN_LOOP: "open_loop_controller",
    PID: "pid_controller",
    PBSMC: "pbsmc_controller",
}
CONTROLLER_OF_EXECUTABLE: Final = {node: name for name, node in CONTROLLER_EXECUTABLES.items()}
CONTROLLER_LABELS: Final = {OPEN_LOOP: "None (open loop)", PID: "PID", PBSMC: "PBSMC"}
# Names the sweep also takes: the open loop was called ``none`` (the paper's "None" row) before
# it had one name everywhere.
CONTROLLER_ALIASES: Final = {"none": OPEN_LOOP}


def controller_named(name: str) -> str:
    """The controller ``name`` (or its alias) stands for; ValueError if none."""
    controller = CONTROLLER_ALIASES.get(name, name)
    if controller not in CONTROLLERS:
        msg = f"controllers must be some of {', '.join(CONTROLLERS)}, got {name!r}"
        raise ValueError(msg)
    return controller
