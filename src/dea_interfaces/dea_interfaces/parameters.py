"""A node's parameters as data (ROS-free): name, default, description.

Node modules declare them with :func:`dea_interfaces.node_runtime.declare_parameters`; ROS-free
code (a law's builder, the tuner) reads the same tables without starting ROS.
"""

from __future__ import annotations

from dataclasses import dataclass

REALTIME_PRIORITY_PARAMETER = "realtime_priority"
REALTIME_PRIORITY_DESCRIPTION = (
    "1-99: run the node's threads under SCHED_FIFO at this priority (needs "
    "CAP_SYS_NICE or an rtprio limit); 0 = leave the scheduler alone"
)
EXECUTOR_PARAMETER = "executor"
EXECUTORS = ("events", "single_threaded")
EXECUTOR_DESCRIPTION = (
    "events: rclpy's EventsExecutor (the default, but for the recorder and a node with a "
    "guard condition); single_threaded: rclpy's SingleThreadedExecutor"
)
EXIT_ACK_TIMEOUT_PARAMETER = "exit_ack_timeout"
EXIT_ACK_TIMEOUT_DESCRIPTION = (
    "s, >= 0: the longest the node's exit waits for its reliable readers to acknowledge its "
    "last messages (a wall-clock node's; a reader that lags further loses them)"
)
STATS_FILE_PARAMETER = "stats_file"
STATS_FILE_DESCRIPTION = "path; at exit, the node's counts and statistics as JSON (empty: none)"

ParameterValue = float | int | bool | str


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter: name, default (its type is the parameter's type), description."""

    name: str
    default: ParameterValue
    description: str
    read_only: bool = False
