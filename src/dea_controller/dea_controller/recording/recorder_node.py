"""``ros2 run dea_controller recorder``: records the loop's topics to a rosbag2 MCAP bag.

What ``ros2 bag record -s mcap`` would write, plus what it takes to reproduce the run:

- Messages are taken serialized from the subscriptions (``raw=True``) and written as they came,
  with their full message definitions embedded (see :mod:`dea_controller.recording.bag_writer`).
- The loop's topics are subscribed at start-up with their known types; any other topic in
  ``topics`` is subscribed once a publisher shows its type in the graph (e.g.
  ``dea/applied_voltage`` of the hardware driver). The reference is transient local, so the
  samples published before the recorder matched are recorded too.
- The pending chunk is flushed to disk every ``chunk_period``: after ``kill -9`` everything but
  that last chunk (and the one being written, if the kill cuts its write) can be recovered
  (``ros2 run dea_controller recover_bag BAG``). SIGINT and SIGTERM close the bag cleanly
  (metadata.yaml written).
- A write error (disk full, file too large, I/O error) stops the recording: the bag is closed
  with every message received before it (:mod:`dea_controller.recording.bag_writer` keeps the
  room for that), ``/diagnostics`` reports ERROR with the reason, and the process exits 1 with the
  reason and the messages written (and lost, if even closing found no room) in its log.
  An exception in the thread that takes the messages (a bug) ends the recording the same way,
  with the bag closed.
- With ``record_parameters``, the parameters of every node that appears in the graph are read
  through its parameter services and kept in the bag, with ``custom_data`` (``key=value``
  strings, e.g. the git commit and controller type) in metadata.yaml's custom_data. A read not
  answered within ``PARAMETER_RETRY_PERIOD`` is asked again (a warning in the log), at
  doubling intervals, for as long as the node is there; one that leaves unanswered is logged.
- Every ``status_period`` it publishes ``/diagnostics``: per topic, the messages written, the
  header stamp of the newest one and the publishers matched, so a supervisor can start the
  loop once the recorder hears every publisher, follow the run and see a topic stall.

Two executors, on two threads. The messages of the known topics are taken by a hidden node of
their own (``_<name>_messages``, no parameter services, no rosout) on ``message_executor``
(rclpy's EventsExecutor by default), which does not rebuild a wait set per message: on the
SingleThreadedExecutor the recorder fell behind a 1 kHz loop and lost whole seconds of a 30 s
run. The recorder node itself (its timers, parameter reads, discovered topics, services and
``/diagnostics``) stays on a SingleThreadedExecutor: the EventsExecutor runs timers and service
answers in arrival order, behind every queued message, and a 4 s run then ended before the
recorder had read its nodes' parameters. The bag is shared under a lock.
"""

from __future__ import annotations

import os
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.task import Future

from dea_controller.recording.bag_writer import BagWriteError, BagWriter
from dea_controller.recording.message_types import typestore_for
from dea_controller.recording.parameter_reads import ParameterRead, plain_value
from dea_controller.recording.recorder_parameters import (
    DEFAULT_TOPICS,
    PARAMETERS,
    parse_custom_data,
)
from dea_controller.recording.recorder_status import (
    DIAGNOSTICS_TOPIC,
    LAST_STAMP_KEY,
    LOST_KEY,
    MESSAGES_KEY,
    PARAMETERS_KEY,
    PUBLISHERS_KEY,
    STATUS_NAME,
)
from dea_controller.recording.ros_conversions import bag_qos, message_class
from dea_interfaces.contract import (
    LOOP_TOPIC_TYPES,
    REFERENCE_TOPIC,
    set_stamp,
    stamp_to_ns,
)
from dea_interfaces.node_runtime import (
    NodeStartError,
    declare_parameters,
    run_node,
    spin_until,
    write_stats_file,
)
from dea_interfaces.qos import LOOP_QOS, REFERENCE_HISTORY_DEPTH, REFERENCE_QOS

# s between looks at the graph for new nodes (whose parameters are read) and topics: each of a
# read's steps (node seen, its services matched, list, get) waits for the next look, and a
# wall-clock run of a few seconds must not end before its plant's parameters are in (at the
# status period, 0.25 s in a sweep, they came 0.7-0.8 s after the driver started, once never
# in a 3 s run)
DISCOVERY_PERIOD = 0.05
KNOWN_TYPES = LOOP_TOPIC_TYPES


class RecorderNode(Node):
    """Subscribes to ``topics`` (raw) and writes every message to one bag."""

    # Its timers (status, flush, reading new nodes' parameters) must run while it is behind on
    # messages: SingleThreadedExecutor takes ready timers first, EventsExecutor in arrival
    # order, behind every queued message (a recorder starved beside a CPU hog then missed a
    # 4 s run's driver parameters). The messages have an executor of their own (the module's
    # docstring).
    default_executor = "single_threaded"

    def __init__(self) -> None:
        """Declare and validate the parameters, create the bag and the known subscriptions."""
        super().__init__("recorder")
        values = declare_parameters(self, PARAMETERS)
        topics = self._string_array("topics", DEFAULT_TOPICS, "topics to record")
        custom = parse_custom_data(
            self._string_array("custom_data", [], "key=value strings for metadata custom_data")
        )
        if not topics:
            msg = "topics must name at least one topic"
            raise ValueError(msg)
        depth = int(values["queue_depth"])
        message_executor = str(values["message_executor"])
        niceness = int(values["niceness"])
        output = str(values["output"]) or time.strftime("bags/rosbag2_%Y_%m_%d-%H_%M_%S")
        self._depth = depth
        self._wanted = [self.resolve_topic_name(t) for t in topics]
        self._known = {self.resolve_topic_name(t): m for t, m in KNOWN_TYPES.items()}
        # what the suite's publishers offer on its own topics (they may not exist yet)
        self._known_qos = {
            self.resolve_topic_name(t): REFERENCE_QOS if t == REFERENCE_TOPIC else LOOP_QOS
            for t in KNOWN_TYPES
        }
        try:
            self._typestore = typestore_for(self._known.values())
            self._bag = BagWriter(Path(output).absolute(), custom)
        except (LookupError, BagWriteError) as error:
            raise NodeStartError(str(error)) from error
        self._classes: dict[str, Any] = {}
        self._last_raw: dict[str, bytes] = {}
        self._raw_subscriptions: dict[str, Any] = {}
        self._refused_topics: set[str] = set()  # found, but of a type this recorder cannot load
        self._record_parameters = bool(values["record_parameters"])
        # by node: the reads in progress, their clients destroyed once answered (every entity is
        # in the wait set SingleThreadedExecutor rebuilds for each message)
        self._parameter_reads: dict[str, ParameterRead] = {}
        self._parameters_read: set[str] = set()  # nodes whose parameters are in the bag
        # The node that takes the known topics' messages: the topics are resolved here (remaps
        # and namespace applied), so it takes none of the process's arguments, which would also
        # rename it (__node:=) to this node's name.
        self._messages = Node(
            f"_{self.get_name()}_messages",
            namespace=self.get_namespace(),
            context=self.context,
            use_global_arguments=False,
            start_parameter_services=False,
            enable_rosout=False,
            parameter_overrides=[self.get_parameter("use_sim_time")],
        )
        self._bag_lock = threading.RLock()  # the bag is written by both threads
        for topic in self._wanted:
            if topic in self._known:
                self._subscribe(self._messages, topic, self._known[topic], [self._known_qos[topic]])
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.failure: str | None = None  # why the recording stopped (run_node exits 1)
        self.finished = False  # run_node stops the node once it is set
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(values["status_period"]), self._on_status, clock=steady)
        self.create_timer(DISCOVERY_PERIOD, self._discover, clock=steady)
        self._messages_stop = threading.Event()
        self._messages_failure: str | None = None  # why the message thread ended, if it did
        self._messages_thread = threading.Thread(
            target=self._take_messages,
            args=(message_executor, niceness),
            name="recorder_messages",
            daemon=True,
        )
        self._messages_thread.start()
        # the pending chunk goes to disk on a thread of its own, not on a timer of the node's
        # executor: behind its graph reads such a timer came 0.45 s late under CI's load, and a
        # kill -9 then cost 1.16 s of lockstep samples against the 0.5 s that 0.2 s allows
        self._flush_stop = threading.Event()
        self._flush_thread = threading.Thread(
            target=self._flush_every,
            args=(float(values["chunk_period"]),),
            name="recorder_flush",
            daemon=True,
        )
        self._flush_thread.start()
        self.get_logger().info(
            f"recording {', '.join(self._wanted)} to {self._bag.path} "
            f"({self._bag.reserved / 2**20:g} MiB reserved to close it on a full disk; "
            f"messages on {message_executor})"
        )

    def _take_messages(self, kind: str, niceness: int) -> None:
        """The message thread: an exception in it (a bug) ends the recording, never silently.

        Only this thread runs at ``niceness`` (on Linux a nice value is a thread's): taking and
        writing messages can fall behind and catch up, the node's own thread cannot (it reads
        each node's parameters while the node is there, and reports status). With the whole
        process at nice 10 beside two CPU hogs, the recorder had not read a 4 s run's driver's
        parameters when the driver exited.

        The bag is closed with what it holds, /diagnostics reports ERROR, and the process exits
        1 with the reason, as a write error would (a thread that died quietly would leave a
        recorder reporting OK while it records nothing).
        """
        me = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, me, max(niceness, os.getpriority(os.PRIO_PROCESS, me)))
        try:
            spin_until(self._messages, kind, self._messages_stop.is_set)
        except Exception as error:  # any: that is the point
            reason = f"the message thread stopped: {type(error).__name__}: {error}"
            with self._bag_lock:
                self._messages_failure = reason
            self.get_logger().error(f"{reason}\n{''.join(traceback.format_exception(error))}")
            self.acknowledge_on_exit = True  # the ERROR status reaches its readers
            self._publish_status(DiagnosticStatus.ERROR, f"recording stopped: {reason}")
            self.finished = True

    def _string_array(self, name: str, default: list[str], description: str) -> list[str]:
        descriptor = ParameterDescriptor(description=description, read_only=True)
        # an empty list would be declared a byte array: name the type instead (value None)
        initial = default or Parameter.Type.STRING_ARRAY
        value = self.declare_parameter(name, initial, descriptor).value
        return [str(v) for v in (value or [])]

    def _subscribe(
        self, node: Node, topic: str, msgtype: str, offered: Sequence[QoSProfile]
    ) -> None:
        """Add ``topic`` to the bag and subscribe ``node`` to it, serialized.

        ``offered`` are the publishers' QoS profiles, kept in the bag as rosbag2 keeps them (so
        that ``ros2 bag play`` offers, e.g., the reference transient local again). A topic
        found while running is subscribed by the recorder node itself, on its own executor's
        thread: nothing is added to the message node while another thread spins it.
        """
        cls = message_class(msgtype)  # first: a type without its package is refused whole
        if msgtype not in self._typestore.fielddefs:
            self._typestore = typestore_for([*self._bag.topics.values(), msgtype])
        with self._bag_lock:
            self._bag.add_topic(topic, msgtype, self._typestore, [bag_qos(q) for q in offered])
        self._classes[topic] = cls
        transient = any(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(
            depth=max(self._depth, REFERENCE_HISTORY_DEPTH) if transient else self._depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
        )
        self._raw_subscriptions[topic] = node.create_subscription(
            cls, topic, self._writer_for(topic, node.get_clock()), qos, raw=True
        )

    def _writer_for(self, topic: str, clock: Clock) -> Callable[[bytes], None]:
        bag = self._bag
        lock = self._bag_lock
        last = self._last_raw

        def write(data: bytes) -> None:
            with lock:
                if self.failure is not None:
                    return  # stopping: the executor may still hand over what it had taken
                try:
                    bag.write(topic, clock.now().nanoseconds, data)
                except BagWriteError as error:
                    self._stop_recording(error)
                    return
            last[topic] = data

        return write

    def _flush_every(self, period: float) -> None:
        """Flush the pending chunk every ``period`` s (wall clock) until the node goes."""
        while not self._flush_stop.wait(period):
            self._flush()

    def _flush(self) -> None:
        with self._bag_lock:
            if self.failure is not None:
                return
            try:
                self._bag.flush()
            except BagWriteError as error:
                self._stop_recording(error)

    def _stop_recording(self, error: BagWriteError) -> None:
        """The bag failed (and closed itself): say why, everywhere, and end the process.

        ``failure`` makes run_node stop the node and exit 1 with the reason.
        """
        self.failure = str(error)
        self.finished = True
        self.acknowledge_on_exit = True  # the ERROR status reaches its readers before the exit
        self.get_logger().error(f"recording stopped: {error}")
        self._publish_status(DiagnosticStatus.ERROR, f"recording stopped: {error}")

    def _discover(self) -> None:
        if self.failure is not None:
            return
        # The graph changes under these queries (a node may leave between two calls), and a
        # discovered type may be unknown here: log and try again next time, never stop recording.
        try:
            self._subscribe_discovered()
            if self._record_parameters:
                self._read_new_nodes_parameters()
        except BagWriteError as error:
            self._stop_recording(error)
        except Exception as error:
            self.get_logger().warning(
                f"discovery: {type(error).__name__}: {error}", throttle_duration_sec=5.0
            )

    def _on_status(self) -> None:
        if self.failure is None and self._messages_failure is None:
            self._publish_status(DiagnosticStatus.OK, f"recording {len(self._bag.topics)} topics")

    def _publish_status(self, level: bytes, message: str) -> None:
        status = DiagnosticStatus(
            level=level, name=STATUS_NAME, message=message, hardware_id=str(self._bag.path)
        )
        with self._bag_lock:  # the message thread adds to the counts
            counts, lost = dict(self._bag.counts), dict(self._bag.lost)
            parameter_counts = {n: len(p) for n, p in self._bag.node_parameters.items()}
        for topic, count in counts.items():
            kept = count - lost.get(topic, 0)
            status.values.append(KeyValue(key=MESSAGES_KEY + topic, value=str(kept)))
            if topic in lost:
                status.values.append(KeyValue(key=LOST_KEY + topic, value=str(count - kept)))
            publishers = self._raw_subscriptions[topic].get_publisher_count()
            status.values.append(KeyValue(key=PUBLISHERS_KEY + topic, value=str(publishers)))
            raw = self._last_raw.get(topic)
            if raw is not None:
                newest = deserialize_message(raw, self._classes[topic])
                if hasattr(newest, "header"):
                    stamp = str(stamp_to_ns(newest.header.stamp))
                    status.values.append(KeyValue(key=LAST_STAMP_KEY + topic, value=stamp))
        for node, parameter_count in parameter_counts.items():
            status.values.append(KeyValue(key=PARAMETERS_KEY + node, value=str(parameter_count)))
        array = DiagnosticArray(status=[status])
        set_stamp(array.header.stamp, self.get_clock().now().nanoseconds)
        self._diagnostics.publish(array)

    def _subscribe_discovered(self) -> None:
        missing = [t for t in self._wanted if t not in self._bag.topics]
        if not missing:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in missing and types and topic not in self._refused_topics:
                offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
                try:
                    self._subscribe(self, topic, types[0], offered)
                except (LookupError, ImportError, AttributeError) as error:
                    self._refused_topics.add(topic)
                    self.get_logger().error(f"cannot record {topic} ({types[0]}): {error}")
                    continue
                self.get_logger().info(f"recording {topic} ({types[0]}) too")

    def _read_new_nodes_parameters(self) -> None:
        me = self.get_fully_qualified_name()
        now = time.monotonic()
        nodes = self.get_node_names_and_namespaces()
        present = {f"{namespace.rstrip('/')}/{name}" for name, namespace in nodes}
        for fqn in [n for n in self._parameter_reads if n not in present]:
            # gone before it answered: its clients leave the wait set; the bag goes without its
            # parameters (a node of that name that comes back is read anew)
            gone = self._parameter_reads.pop(fqn)
            for client in (gone.lister, gone.getter):
                self.destroy_client(client)
            if gone.requests:
                self.get_logger().warning(f"{fqn} left before its parameters were read")
        for name, namespace in nodes:
            fqn = f"{namespace.rstrip('/')}/{name}"
            if fqn == me or fqn in self._parameters_read:
                continue
            read = self._parameter_reads.get(fqn)
            if read is None:
                services = self.get_service_names_and_types_by_node(name, namespace)
                if f"{fqn}/list_parameters" not in {s for s, _ in services}:
                    continue
                read = ParameterRead(
                    self.create_client(ListParameters, f"{fqn}/list_parameters"),
                    self.create_client(GetParameters, f"{fqn}/get_parameters"),
                )
                self._parameter_reads[fqn] = read
            # a request sent before the client is matched with the service would be lost
            if not (
                read.due(now) and read.lister.service_is_ready() and read.getter.service_is_ready()
            ):
                continue
            if read.requests:
                self.get_logger().warning(
                    f"{fqn} has not answered a parameter read in {now - read.asked_at:.1f} s: "
                    f"asking again (request {read.requests + 1})"
                )
            read.asked_at, read.requests = now, read.requests + 1
            read.lister.call_async(ListParameters.Request()).add_done_callback(
                lambda f, n=fqn: self._on_list(f, n)
            )

    def _on_list(self, future: Future, node: str) -> None:
        read = self._parameter_reads.get(node)
        if read is None:
            return  # an answer to a request asked again, after the read was done
        names = list(future.result().result.names)
        # the get has a whole wait of its own (unanswered, the read starts again from the list)
        read.asked_at = time.monotonic()
        read.getter.call_async(GetParameters.Request(names=names)).add_done_callback(
            lambda f, n=node, ns=names: self._on_values(f, n, ns)
        )

    def _on_values(self, future: Future, node: str, names: list[str]) -> None:
        read = self._parameter_reads.pop(node, None)
        if read is None:
            return  # the first answer was taken
        self._parameters_read.add(node)
        for client in (read.lister, read.getter):
            self.destroy_client(client)
        if self.failure is not None:
            return
        values = [plain_value(parameter_value_to_python(v)) for v in future.result().values]
        parameters = dict(zip(names, values, strict=True))
        with self._bag_lock:
            try:
                self._bag.set_node_parameters(node.lstrip("/"), parameters)
            except BagWriteError as error:
                self._stop_recording(error)
                return
        self.get_logger().info(f"kept the {len(names)} parameters of {node}")

    def destroy_node(self) -> None:
        """Stop taking messages, close the bag (metadata.yaml), log what is in it, tear down."""
        self._messages_stop.set()
        self._messages_thread.join()
        self._messages.destroy_node()
        self._flush_stop.set()
        self._flush_thread.join()
        if self.failure is None:
            try:
                self._bag.close()
            except BagWriteError as error:  # stopped on a full disk: no room left to close
                self.failure = str(error)
                self.get_logger().error(f"closing the bag failed: {error}")
        self.failure = self.failure or self._messages_failure  # closed with what it holds
        stats = self.stats()
        written = ", ".join(f"{t} {n}" for t, n in stats["written"].items())
        self.get_logger().info(f"bag {self._bag.path} closed: {written}")
        write_stats_file(self, stats)
        super().destroy_node()

    def stats(self) -> dict[str, Any]:
        """What the closed bag holds per topic, what it lost, and why it stopped (if it did)."""
        lost = self._bag.lost
        return {
            "bag": str(self._bag.path),
            "written": {t: n - lost.get(t, 0) for t, n in self._bag.counts.items()},
            "lost": dict(lost),
            "failure": self.failure,
        }


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``recorder`` executable."""
    return run_node(RecorderNode, args)
