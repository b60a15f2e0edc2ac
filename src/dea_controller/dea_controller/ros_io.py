"""Topic names and QoS of the controllers' side of the suite.

The actuator's topics (displacement, voltage command) and the node runtime are shared with the
plant and the hardware driver and live in :mod:`dea_plant_sim.ros_io`; they are re-exported here.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dea_plant_sim.ros_io import (
    APPLIED_VOLTAGE_TOPIC,
    DISPLACEMENT_TOPIC,
    LATEST_QOS,
    LOOP_QOS,
    REALTIME_PRIORITY_DESCRIPTION,
    REALTIME_PRIORITY_PARAMETER,
    STATS_FILE_DESCRIPTION,
    STATS_FILE_PARAMETER,
    VOLTAGE_COMMAND_TOPIC,
    NodeStartError,
    ParameterSpec,
    ParameterValue,
    declare_parameters,
    run_node,
    set_stamp,
    stamp_to_ns,
    write_stats_file,
)

__all__ = [
    "APPLIED_VOLTAGE_TOPIC",
    "CONTROLLER_STATE_TOPIC",
    "DISPLACEMENT_TOPIC",
    "LATEST_QOS",
    "LOOP_QOS",
    "REALTIME_PRIORITY_DESCRIPTION",
    "REALTIME_PRIORITY_PARAMETER",
    "REFERENCE_HISTORY_DEPTH",
    "REFERENCE_QOS",
    "REFERENCE_TOPIC",
    "STATS_FILE_DESCRIPTION",
    "STATS_FILE_PARAMETER",
    "VOLTAGE_COMMAND_TOPIC",
    "NodeStartError",
    "ParameterSpec",
    "ParameterValue",
    "declare_parameters",
    "run_node",
    "set_stamp",
    "stamp_to_ns",
    "write_stats_file",
]

REFERENCE_TOPIC = "dea/reference"
CONTROLLER_STATE_TOPIC = "dea/controller_state"

# The reference is published ahead of the loop in bursts; a late-joining controller must still
# receive what was published before it matched, hence transient local with a deep history.
REFERENCE_HISTORY_DEPTH = 2000
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=REFERENCE_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
