"""The process every node of the suite runs in: parameters, SCHED_FIFO, signals, stats file.

Each node's ``main`` is ``run_node(SomeNode)``; the node declares its parameters from
:class:`ParameterSpec` tables and, at exit, may leave its counts as JSON (``stats_file``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from dea_interfaces.blas_threads import limit_blas_threads
from dea_interfaces.parameters import (
    EXECUTOR,
    EXECUTOR_PARAMETER,
    EXIT_ACK_TIMEOUT,
    EXIT_ACK_TIMEOUT_PARAMETER,
    REALTIME_PRIORITY_DESCRIPTION,
    REALTIME_PRIORITY_PARAMETER,
    STATS_FILE_DESCRIPTION,
    STATS_FILE_PARAMETER,
    ParameterSpec,
    ParameterValue,
    Range,
    validate,
)

__all__ = [
    "ACK_TIMEOUT",
    "REALTIME_PRIORITY_DESCRIPTION",
    "REALTIME_PRIORITY_PARAMETER",
    "STATS_FILE_DESCRIPTION",
    "STATS_FILE_PARAMETER",
    "NodeStartError",
    "apply_realtime_priority",
    "declare_executor",
    "declare_exit_ack_timeout",
    "declare_parameters",
    "exit_ack_timeout",
    "parameter_descriptor",
    "refuse_invalid",
    "run_node",
    "run_nodes",
    "spin_until",
    "write_stats_file",
]


def parameter_descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS descriptor of ``spec``: description with the unit, read-only, range.

    A numeric range goes in ``floating_point_range`` / ``integer_range`` as the nearest
    inclusive one (:meth:`~dea_interfaces.parameters.Range.inclusive_bounds`), and its exact
    words (an open end, a set of strings) in ``additional_constraints``.
    """
    descriptor = ParameterDescriptor(
        description=spec.full_description,
        read_only=spec.read_only,
        additional_constraints=spec.constraint,
    )
    allowed = spec.allowed
    if isinstance(allowed, Range):
        if isinstance(spec.default, float):
            low, high = allowed.inclusive_bounds(integer=False)
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
        else:
            low, high = allowed.inclusive_bounds(integer=True)
            descriptor.integer_range = [
                IntegerRange(from_value=int(low), to_value=int(high), step=0)
            ]
    return descriptor


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> dict[str, ParameterValue]:
    """Declare ``specs`` on ``node``, validate their values, and return them by name.

    Overrides from the command line or a parameter file apply, as for any declared parameter,
    and are refused (ValueError, with :func:`~dea_interfaces.parameters.validate`'s reason)
    if the spec does not allow them. rclpy refuses an override outside the descriptor's range
    itself, in its own words; such a value is read again without the range, to say why in the
    suite's.
    """
    values: dict[str, ParameterValue] = {}
    for spec in specs:
        try:
            value = node.declare_parameter(spec.name, spec.default, parameter_descriptor(spec))
        except InvalidParameterValueException:
            plain = ParameterDescriptor(read_only=spec.read_only)
            value = node.declare_parameter(spec.name, spec.default, plain)
            validate(spec, value.value, node.get_name())
            raise  # not reached: the descriptor's range is never narrower than the spec's
        validate(spec, value.value, node.get_name())
        values[spec.name] = value.value
    return values


def refuse_invalid(
    node: Node, specs: Iterable[ParameterSpec], changes: Iterable[Parameter]
) -> SetParametersResult | None:
    """The refusal of the first change a spec does not allow (with the reason); None if none.

    For a node's ``set_parameters_atomically``, which ``ros2 param set`` goes through: run
    before rclpy's own descriptor check, it gives a value outside the range the suite's reason
    instead of rclpy's.
    """
    by_name = {spec.name: spec for spec in specs}
    for change in changes:
        spec = by_name.get(change.name)
        if spec is None or spec.read_only:
            continue  # not this table's, or rclpy refuses it as read-only
        try:
            validate(spec, change.value, node.get_name())
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
    return None


def write_stats_file(node: Node, stats: Mapping[str, object]) -> None:
    """Write a loop's statistics as JSON at the node's ``stats_file`` parameter; log failures.

    Beside ``stats``: the process's id and the CPU time it has used so far (s, every thread;
    nodes composed in one process share both), so that a loop's CPU can be summed over its
    processes. An empty ``stats_file`` writes nothing. A file that cannot be written is
    logged, not raised: the node is exiting, and its other work (a bag, 0 V on a rig) must not
    be cut short by it.
    """
    path = str(node.get_parameter(STATS_FILE_PARAMETER).value)
    if not path:
        return
    record = {**stats, "pid": os.getpid(), "process_cpu_time": time.process_time()}
    try:
        Path(path).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    except OSError as error:
        node.get_logger().error(f"could not write stats_file {path}: {error}")


class NodeStartError(Exception):
    """A node refused to start (bad parameters); the message says why."""


def apply_realtime_priority(node: Node) -> None:
    """SCHED_FIFO for the process if the node asks for it; a warning, not a failure, if denied."""
    if not node.has_parameter(REALTIME_PRIORITY_PARAMETER):
        return
    priority = int(node.get_parameter(REALTIME_PRIORITY_PARAMETER).value)
    if priority == 0:  # its range (0-99) was checked where it was declared
        return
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


# The longest a node's exit waits for its last messages' acknowledgements, by default (the
# ``exit_ack_timeout`` parameter). The suite's Fast DDS profile has writers send a heartbeat
# (which a reader answers with its acknowledgement) every 0.1 s, so a reader that keeps up
# acknowledges within 0.1 s (at Fast DDS's default of 3 s most 1 s waits gave up). A reader
# that lags needs longer: a recorder on a machine whose cores a SCHED_FIFO loop holds made a
# driver's exit wait 1.4 s. Below ros2 launch's 5 s between SIGINT and SIGTERM.
ACK_TIMEOUT = Duration(seconds=float(EXIT_ACK_TIMEOUT.default))
_NOT_AWAITED = frozenset({"/parameter_events"})


def declare_exit_ack_timeout(node: Node) -> Duration:
    """The node's ``exit_ack_timeout`` parameter (read-only, s >= 0), validated."""
    declare_parameters(node, (EXIT_ACK_TIMEOUT,))
    return exit_ack_timeout(node)


def exit_ack_timeout(node: Node) -> Duration:
    """How long ``node``'s exit waits for acknowledgements.

    ``ACK_TIMEOUT`` if the parameter is undeclared, or refused (a node that refused it at
    start-up still exits).
    """
    if node.has_parameter(EXIT_ACK_TIMEOUT_PARAMETER):
        seconds = node.get_parameter(EXIT_ACK_TIMEOUT_PARAMETER).value
        try:
            validate(EXIT_ACK_TIMEOUT, seconds)
        except ValueError:
            return ACK_TIMEOUT
        return Duration(nanoseconds=round(float(seconds) * 1e9))
    return ACK_TIMEOUT


def _wait_for_acknowledgements(node: Node) -> None:
    """Let every reliable subscriber acknowledge what was published before the node goes.

    A publisher destroyed with samples in flight drops them: a recorder starved of CPU by a
    SCHED_FIFO loop lost a run's last 0.1 s that way. Acknowledgements come with the
    middleware's heartbeats (every 0.1 s under the suite's profile); the publishers share one
    deadline, ``exit_ack_timeout`` from the first, and a topic still unacknowledged then is
    named in a warning (a reader may lack its last messages). Only a node that sets
    ``acknowledge_on_exit`` waits: a wall-clock loop's nodes (in lockstep, each message is
    answered before the next is sent, so a run's end is known to have been received).
    """
    if not getattr(node, "acknowledge_on_exit", False):
        return
    timeout = exit_ack_timeout(node).nanoseconds * 1e-9
    deadline = time.monotonic() + timeout
    unacknowledged: list[str] = []
    for publisher in list(node.publishers):
        if publisher.topic_name in _NOT_AWAITED:
            continue
        remaining = max(deadline - time.monotonic(), 0.0)
        if not publisher.wait_for_all_acked(Duration(nanoseconds=round(remaining * 1e9))):
            unacknowledged.append(publisher.topic_name)
    if unacknowledged:
        node.get_logger().warning(
            f"not acknowledged within {timeout:g} s of the exit: "
            f"{', '.join(unacknowledged)} (a reader may lack the last messages)"
        )


_STOP_POLL = 0.1  # s: the longest a stop request waits for the executor to look at it


def declare_executor(node: Node) -> str:
    """The node's ``executor`` parameter (read-only), validated against what the node uses.

    rclpy 7.1.6's EventsExecutor refuses guard conditions (``RuntimeError: Guard conditions not
    supported`` at the first spin): a node that has one (the hardware driver's error path)
    defaults to ``single_threaded`` and is refused ``events``. A node may name its own default
    (``default_executor``).
    """
    guarded = bool(list(node.guards))
    default = "single_threaded" if guarded else getattr(node, "default_executor", EXECUTOR.default)
    spec = dataclasses.replace(EXECUTOR, default=default)
    kind = str(declare_parameters(node, (spec,))[EXECUTOR_PARAMETER])
    if kind == "events" and guarded:
        msg = (
            f"{EXECUTOR_PARAMETER} events: this node uses a guard condition, which rclpy's "
            "EventsExecutor does not support; use single_threaded"
        )
        raise NodeStartError(msg)
    return kind


def _executor(kind: str, nodes: Sequence[Node]) -> tuple[Executor, Callable[[], None]]:
    """An executor of ``kind`` with ``nodes`` on it, and its spin step.

    ``EventsExecutor`` (rclpy.experimental, a C++ executor) does the wait and the dispatch
    without rebuilding a wait set per callback; measured here, a bare ping-pong makes 40-60 %
    more round trips per second on it. It is driven by ``spin_once`` with a timeout only: in
    rclpy 7.1.6, its ``spin_once()`` without one never returns (even with a timer firing),
    and its ``spin()`` does not return once the context is shut down (it loops at 100 % CPU),
    so a node spun either way could not be stopped. With a timeout it returns after each
    callback, or after the timeout, and a stop request is seen within ``_STOP_POLL`` s.
    """
    context = nodes[0].context
    if kind == "events":
        events = EventsExecutor(context=context)
        for node in nodes:
            events.add_node(node)
        return events, lambda: events.spin_once(timeout_sec=_STOP_POLL)
    # One steady timer wakes the executor every _STOP_POLL s, so that a signal's handler
    # runs even in an idle process (it runs only when the wait returns). Not spin_once with a
    # timeout: SingleThreadedExecutor creates a timer for every such call, i.e. for every
    # message.
    nodes[0].create_timer(_STOP_POLL, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    return executor, executor.spin_once


def spin_until(node: Node, kind: str, stopped: Callable[[], bool]) -> None:
    """Run ``node``'s callbacks on the ``kind`` executor until ``stopped()``."""
    executor, spin_once = _executor(kind, [node])
    while not stopped():
        spin_once()
    executor.shutdown()


def _shared_executor(nodes: Sequence[Node]) -> str:
    """The executor the nodes of one process share: each node's ``executor``, all the same."""
    kinds = {node.get_name(): declare_executor(node) for node in nodes}
    if len(set(kinds.values())) > 1:
        named = ", ".join(f"{name} {kind}" for name, kind in kinds.items())
        msg = f"the nodes of one process share one executor; their {EXECUTOR_PARAMETER}s differ: "
        msg += named
        raise NodeStartError(msg)
    return next(iter(kinds.values()))


def _realtime_priority(node: Node) -> int:
    if not node.has_parameter(REALTIME_PRIORITY_PARAMETER):
        return 0
    return int(node.get_parameter(REALTIME_PRIORITY_PARAMETER).value)


def _retire(node: Node) -> None:
    """A node's end, as its process's exit would be: acknowledgements, then destroyed."""
    if rclpy.ok(context=node.context):
        _wait_for_acknowledgements(node)
    node.destroy_node()


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin it until SIGINT/SIGTERM; return the exit status.

    :func:`run_nodes` with one node: see there.
    """
    return run_nodes([make_node], args)


def run_nodes(makers: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """Init rclpy, build the nodes, spin them on one executor until the end; the exit status.

    One node per process is the suite's usual layout; several (composition, as ROS 2's
    component containers do it) share the process's context, its executor (every node's
    ``executor`` parameter must name the same one) and its scheduling (SCHED_FIFO at the
    highest ``realtime_priority`` a node asks for). The process's BLAS runs one thread
    (:func:`~dea_interfaces.blas_threads.limit_blas_threads`).

    A node that is done (a run of finite duration) sets its ``finished`` attribute. The last
    node of ``makers`` is the process's run (the loop's actuator, in a composed loop): once it
    is finished, every node is stopped as on a signal, the last first. Another node that
    finishes before it is taken off the executor and destroyed at once, as its own process
    would exit. A node stopped or destroyed with ``acknowledge_on_exit`` first waits until its
    publishers' last messages are acknowledged.

    SIGINT and SIGTERM stop the nodes between callbacks, never inside one (rclpy's own handler
    raises KeyboardInterrupt wherever the main thread is, which could cut a callback between
    two publications, e.g. a command sent and its state not): the handler only flags the
    request and the spin loop ends within ``_STOP_POLL`` s.

    A node that refuses its parameters (``ValueError``, :class:`NodeStartError` or an rclpy
    ``ParameterException``, e.g. an integer for a float parameter, from its constructor) exits
    the process with status 2 after printing the reason on stderr. A node that cannot go on
    (the recorder on a full disk) sets ``failure`` to the reason and ``finished``: the process
    is stopped the same way, then exits with status 1 after printing the reason on stderr.
    """
    stop = threading.Event()
    previous = {
        signum: signal.signal(signum, lambda _signum, _frame: stop.set())
        for signum in (signal.SIGINT, signal.SIGTERM)
    }
    limit_blas_threads()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []  # those not destroyed yet
    retired: list[Node] = []
    try:
        try:
            for make in makers:
                nodes.append(make())
            kind = _shared_executor(nodes)
            for node in nodes:
                declare_exit_ack_timeout(node)
            apply_realtime_priority(max(nodes, key=_realtime_priority))
        except (ValueError, NodeStartError, ParameterException) as error:
            # only start-up refusals: an exception in a callback is a bug and shows its trace
            print(f"[FATAL] {error}", file=sys.stderr)
            return 2
        executor, spin_once = _executor(kind, nodes)
        run = nodes[-1]
        while not (stop.is_set() or not rclpy.ok() or _done(run)):
            spin_once()
            if any(getattr(node, "failure", None) for node in nodes):
                break
            for node in [n for n in nodes[:-1] if _done(n)]:
                executor.remove_node(node)
                nodes.remove(node)
                retired.append(node)
                _retire(node)
        executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        while nodes:
            node = nodes.pop()
            retired.append(node)
            _retire(node)
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    failure = next((f for node in retired if (f := getattr(node, "failure", None))), None)
    if failure:
        print(f"[FATAL] {failure}", file=sys.stderr)
        return 1
    return 0


def _done(node: Node) -> bool:
    return bool(getattr(node, "finished", False))
