"""The topic contract between the controllers and the actuator, simulated or real (ROS-free).

The simulated plant (``dea_plant_sim plant_sim``) and the hardware driver (``dea_hardware
hardware_driver``) are interchangeable because both keep this contract: the same topics, types
and stamps. The QoS of each topic is in :mod:`dea_interfaces.qos` (it needs rclpy).

Stamps: a :data:`DISPLACEMENT_TOPIC` sample is stamped with the instant the displacement was
measured (the plant's clock: simulated time in lockstep, the wall clock otherwise). A
controller answers it with a :data:`VOLTAGE_COMMAND_TOPIC` command carrying the same stamp (its
header is copied), and a plant applies only commands whose stamp is one of its recent samples
(:mod:`dea_interfaces.command_freshness`). :data:`REFERENCE_TOPIC` samples are stamped with the
instant they are meant for, :data:`CONTROLLER_STATE_TOPIC` with the sample it answers,
:data:`APPLIED_VOLTAGE_TOPIC` with the sample whose command was applied. Units are SI (REP 103):
metres, metres per second, volts.
"""

from __future__ import annotations

from typing import Final, Protocol

# Topic names, relative: a namespace (``ros2 run ... --ros-args -r __ns:=/rig1``) moves them all.
DISPLACEMENT_TOPIC: Final = "dea/displacement"  # Displacement: measured position, m
VOLTAGE_COMMAND_TOPIC: Final = "dea/voltage_command"  # VoltageCommand: requested output, V
REFERENCE_TOPIC: Final = "dea/reference"  # Reference: desired position (m) and velocity (m/s)
CONTROLLER_STATE_TOPIC: Final = "dea/controller_state"  # ControllerState: the law's terms
# the actuator's record of the command it applied, after its safety limits (VoltageCommand)
APPLIED_VOLTAGE_TOPIC: Final = "dea/applied_voltage"
# std_msgs/Bool into the hardware driver: true latches 0 V (the simulated plant has no such input)
EMERGENCY_STOP_TOPIC: Final = "dea/emergency_stop"
# TrackingErrors: eq. (17) live, period by period (tracking_monitor)
TRACKING_ERRORS_TOPIC: Final = "dea/tracking_errors"

DISPLACEMENT_TYPE: Final = "dea_interfaces/msg/Displacement"
VOLTAGE_COMMAND_TYPE: Final = "dea_interfaces/msg/VoltageCommand"
REFERENCE_TYPE: Final = "dea_interfaces/msg/Reference"
CONTROLLER_STATE_TYPE: Final = "dea_interfaces/msg/ControllerState"
TRACKING_ERRORS_TYPE: Final = "dea_interfaces/msg/TrackingErrors"

# The loop's topics and their message types, in the order a recording lists them.
LOOP_TOPIC_TYPES: Final[dict[str, str]] = {
    DISPLACEMENT_TOPIC: DISPLACEMENT_TYPE,
    VOLTAGE_COMMAND_TOPIC: VOLTAGE_COMMAND_TYPE,
    REFERENCE_TOPIC: REFERENCE_TYPE,
    CONTROLLER_STATE_TOPIC: CONTROLLER_STATE_TYPE,
    APPLIED_VOLTAGE_TOPIC: VOLTAGE_COMMAND_TYPE,
}

# V: the highest voltage the suite commands or applies unless configured otherwise. The paper
# stays below 4 kV; its membrane breaks down near 4.5 kV.
DEFAULT_MAX_VOLTAGE: Final = 4000.0


def absolute(topic: str) -> str:
    """The name a topic has in a bag recorded at the root namespace (``/dea/displacement``)."""
    return topic if topic.startswith("/") else f"/{topic}"


class Stamp(Protocol):
    """A ``builtin_interfaces/Time``, from rclpy or rosbags."""

    sec: int
    nanosec: int


def stamp_to_ns(stamp: Stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Stamp, ns: int) -> None:
    """Write integer nanoseconds into a ``builtin_interfaces/Time``."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
