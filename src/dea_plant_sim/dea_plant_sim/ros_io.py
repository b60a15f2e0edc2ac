"""The actuator's side of the wire, shared by every node of the suite, and the process runtime.

The simulated plant and the hardware driver are interchangeable because they meet the
controllers here: the same topic names and QoS for displacement samples and voltage commands.
This is the lowest package the others depend on, so the node entry point lives here too.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from dea_plant_sim.blas_threads import limit_blas_threads

DISPLACEMENT_TOPIC = "dea/displacement"
VOLTAGE_COMMAND_TOPIC = "dea/voltage_command"
# the hardware driver's record of what it sent after its safety layer (VoltageCommand)
APPLIED_VOLTAGE_TOPIC = "dea/applied_voltage"

# The loop's topics: reliable and volatile like the ROS default profile, but publishers keep the
# last second at 1 kHz: a reliable reader that falls behind (a recorder, while the loop's nodes
# hold the CPU) gets every sample late instead of losing those the history no longer holds...
LOOP_QOS = QoSProfile(depth=1000)
# ... and keep-last-1 for the two ends of the loop itself: a controller or plant that falls
# behind acts on the newest sample or command, never works through a queue of stale ones (which
# would add the queue's length to the loop's delay). Compatible with any publisher.
LATEST_QOS = QoSProfile(depth=1)

REALTIME_PRIORITY_PARAMETER = "realtime_priority"
REALTIME_PRIORITY_DESCRIPTION = (
    "1-99: run the node's threads under SCHED_FIFO at this priority (needs "
    "CAP_SYS_NICE or an rtprio limit); 0 = leave the scheduler alone"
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


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> dict[str, ParameterValue]:
    """Declare ``specs`` on ``node`` and return their values by name.

    Overrides from the command line or a parameter file apply, as for any declared parameter.
    """
    values: dict[str, ParameterValue] = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
        values[spec.name] = node.declare_parameter(spec.name, spec.default, descriptor).value
    return values


def write_stats_file(node: Node, path: str, stats: Mapping[str, object]) -> None:
    """Write a loop's statistics as JSON at ``path`` (the ``stats_file`` parameter); log failures.

    An empty ``path`` writes nothing. A file that cannot be written is logged, not raised: the
    node is exiting, and its other work (a bag, 0 V on a rig) must not be cut short by it.
    """
    if not path:
        return
    try:
        Path(path).write_text(json.dumps(stats, indent=2) + "\n", encoding="utf-8")
    except OSError as error:
        node.get_logger().error(f"could not write stats_file {path}: {error}")


def stamp_to_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Time, ns: int) -> None:
    """Write integer nanoseconds into a ``builtin_interfaces/Time``."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


class NodeStartError(Exception):
    """A node refused to start (bad parameters); the message says why."""


def apply_realtime_priority(node: Node) -> None:
    """SCHED_FIFO for the process if the node asks for it; a warning, not a failure, if denied."""
    if not node.has_parameter(REALTIME_PRIORITY_PARAMETER):
        return
    priority = int(node.get_parameter(REALTIME_PRIORITY_PARAMETER).value)
    if priority == 0:
        return
    if not 1 <= priority <= 99:
        msg = f"{REALTIME_PRIORITY_PARAMETER} must be 0 (off) or 1-99, got {priority}"
        raise NodeStartError(msg)
    try:
        # Every thread of the process, the middleware's receive threads included: raising only
        # the executor thread starves the threads that hand it its messages.
        for task in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as error:
        node.get_logger().warning(
            f"could not switch to SCHED_FIFO priority {priority} ({error}); running without"
        )
        return
    node.get_logger().info(f"the node's threads run under SCHED_FIFO priority {priority}")


_ACK_TIMEOUT = Duration(seconds=1.0)
_NOT_AWAITED = frozenset({"/parameter_events"})


def _wait_for_acknowledgements(node: Node) -> None:
    """Let every reliable subscriber acknowledge what was published before the node goes.

    A publisher destroyed with samples in flight drops them: a recorder starved of CPU by a
    SCHED_FIFO loop lost a run's last 0.1 s that way. Acknowledgements come with the
    middleware's heartbeats (about a second here); the publishers share one deadline,
    ``_ACK_TIMEOUT`` from the first, and only a node that sets ``acknowledge_on_exit`` waits: a
    wall-clock loop's nodes (in lockstep, each message is answered before the next is sent, so
    a run's end is known to have been received).
    """
    if not getattr(node, "acknowledge_on_exit", False):
        return
    deadline = time.monotonic() + _ACK_TIMEOUT.nanoseconds * 1e-9
    for publisher in list(node.publishers):
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return
        if publisher.topic_name not in _NOT_AWAITED:
            publisher.wait_for_all_acked(Duration(nanoseconds=round(remaining * 1e9)))


_STOP_POLL = 0.1  # s: the longest a stop request waits for the executor to look at it


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin it until SIGINT/SIGTERM; return the exit status.

    The process's BLAS runs one thread (:func:`~dea_plant_sim.blas_threads.limit_blas_threads`).

    A node that is done (a run of finite duration) sets its ``finished`` attribute; it is then
    stopped as on a signal (with ``acknowledge_on_exit``, once its publishers' last messages are
    acknowledged).

    SIGINT and SIGTERM stop the node between callbacks, never inside one (rclpy's own handler
    raises KeyboardInterrupt wherever the main thread is, which could cut a callback between two
    publications, e.g. a command sent and its state not): the handler only flags the request and
    the spin loop ends within ``_STOP_POLL`` s.

    A node that refuses its parameters (``ValueError``, :class:`NodeStartError` or an rclpy
    ``ParameterException``, e.g. an integer for a float parameter, from its constructor) exits
    with status 2 after printing the reason on stderr. A node that cannot go on (the recorder
    on a full disk) sets ``failure`` to the reason and ``finished``: it is stopped the same
    way, then the process exits with status 1 after printing the reason on stderr.
    """
    stop = threading.Event()
    previous = {
        signum: signal.signal(signum, lambda _signum, _frame: stop.set())
        for signum in (signal.SIGINT, signal.SIGTERM)
    }
    limit_blas_threads()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node: Node | None = None
    try:
        try:
            node = make_node()
            apply_realtime_priority(node)
        except (ValueError, NodeStartError, ParameterException) as error:
            # only start-up refusals: an exception in a callback is a bug and shows its trace
            print(f"[FATAL] {error}", file=sys.stderr)
            return 2
        # One steady timer wakes the executor every _STOP_POLL s, so that a signal's handler
        # runs even in an idle node (it runs only when the wait returns). Not spin_once with a
        # timeout: that creates a timer for every call, i.e. for every message.
        node.create_timer(_STOP_POLL, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok() and not getattr(node, "finished", False):
            executor.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if rclpy.ok():
                _wait_for_acknowledgements(node)
            node.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    failure = getattr(node, "failure", None)
    if failure:
        print(f"[FATAL] {failure}", file=sys.stderr)
        return 1
    return 0
