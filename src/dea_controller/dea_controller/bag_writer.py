"""Writing runs to rosbag2 directories with MCAP storage, crash-safe (ROS-free).

A bag written here is what ``ros2 bag record -s mcap`` writes: ``<bag>/metadata.yaml`` (rosbag2
format version 9) and ``<bag>/<bag>.mcap``, each channel with its message definition embedded
(schema encoding ``ros2msg``, dependencies included), so any MCAP reader decodes it without the
project's message packages. The storage is rosbags' MCAP writer; messages go in already
serialized (CDR from the subscription), never decoded and re-encoded.

Crash safety: the MCAP writer keeps messages in a pending chunk in memory. :meth:`flush` closes
that chunk and flushes it to disk; the recorder calls it every ``chunk_period`` (0.5 s by
default), so a ``kill -9`` loses at most the last chunk. ``metadata.yaml`` and the MCAP summary
are written only by :meth:`close`; a bag without them is recovered by
:func:`dea_controller.bag_reader.recover_bag`. What describes the run (custom data, the nodes'
parameters) is also kept in ``run_info.yaml`` beside the MCAP file from the start, so recovery
loses none of it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, cast

import yaml
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

RUN_INFO_FILE = "run_info.yaml"
ROSBAG2_VERSION: Literal[9] = 9  # the metadata.yaml version of Jazzy's rosbag2


class BagWriteError(RuntimeError):
    """The bag cannot be created or written."""


class MessageTypeNotFoundError(LookupError):
    """Neither rosbags' Jazzy types nor any ``share/<pkg>/msg/<Name>.msg`` define a type."""


def find_msg_file(msgtype: str) -> Path:
    """``<prefix>/share/<pkg>/msg/<Name>.msg`` of ``pkg/msg/Name`` on AMENT_PREFIX_PATH."""
    package, _, name = msgtype.split("/")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix, "share", package, "msg", f"{name}.msg")
        if prefix and candidate.is_file():
            return candidate
    msg = f"no definition of {msgtype}: not a Jazzy type and no {package}/msg/{name}.msg installed"
    raise MessageTypeNotFoundError(msg)


def typestore_for(msgtypes: Iterable[str]) -> Typestore:
    """The Jazzy typestore of rosbags plus each of ``msgtypes`` it lacks, from its .msg file."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype in msgtypes:
        if msgtype not in store.fielddefs:
            text = find_msg_file(msgtype).read_text(encoding="utf-8")
            store.register(get_types_from_msg(text, msgtype))
    return store


def parameters_file(node_parameters: Mapping[str, Mapping[str, Any]]) -> str:
    """Node -> parameters as the text of a ROS parameter file (usable as ``--params-file``)."""
    return yaml.safe_dump(
        {
            node: {"ros__parameters": dict(params)}
            for node, params in sorted(node_parameters.items())
        },
        sort_keys=False,
    )


def _write_yaml_atomically(path: Path, data: object) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    tmp.replace(path)


class BagWriter:
    """One rosbag2 MCAP bag being recorded: topics are added as they are found."""

    def __init__(self, path: Path, custom_data: Mapping[str, str] | None = None) -> None:
        """Create the bag directory ``path`` (it must not exist) and its MCAP file."""
        self.path = path
        try:
            self._writer = Writer(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except Exception as error:  # rosbags raises WriterError or OSError
            msg = f"cannot create bag {path}: {error}"
            raise BagWriteError(msg) from error
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.custom_data: dict[str, str] = dict(custom_data or {})
        self.node_parameters: dict[str, dict[str, Any]] = {}
        self._closed = False
        self._write_run_info()

    @property
    def storage(self) -> McapWriter:
        """The MCAP storage (rosbags') of the bag, for chunk control."""
        return cast("McapWriter", self._writer.storage)

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {topic: c.msgtype for topic, c in self._connections.items()}

    def add_topic(
        self, topic: str, msgtype: str, typestore: Typestore, offered_qos: Sequence[Qos] = ()
    ) -> None:
        """Add a channel for ``topic`` with ``msgtype``'s full definition from ``typestore``.

        ``offered_qos``: the publishers' QoS profiles, for metadata.yaml (``ros2 bag play``
        offers them again).
        """
        if topic in self._connections:
            msg = f"topic {topic} is already in the bag"
            raise BagWriteError(msg)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore, offered_qos_profiles=offered_qos
        )
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message of ``topic`` logged at ``timestamp_ns``."""
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Close the pending chunk and push it to disk: a crash after this loses nothing before.

        A chunk is closed only once it holds messages (the schemas and channels of topics
        added since go with the next one); the file is synced, so this holds for a power cut
        too.
        """
        if self.storage.chunk.msgs:
            self.storage.close_chunk()
        self.storage.bio.flush()
        os.fsync(self.storage.bio.fileno())

    def set_node_parameters(self, node: str, parameters: Mapping[str, Any]) -> None:
        """Keep ``node``'s parameters (name -> value): run_info.yaml now, custom_data at close."""
        self.node_parameters[node] = dict(parameters)
        self._write_run_info()

    def _write_run_info(self) -> None:
        _write_yaml_atomically(
            self.path / RUN_INFO_FILE,
            {"custom_data": self.custom_data, "node_parameters": self.node_parameters},
        )

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml (with custom_data)."""
        if self._closed:
            return
        self._closed = True
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        if self.node_parameters:
            self._writer.set_custom_data("node_parameters", parameters_file(self.node_parameters))
        self._writer.close()


def write_loop_bag(
    path: Path,
    *,
    displacement: tuple[Iterable[int], Iterable[float]] | None,
    reference: tuple[Iterable[int], Iterable[float], Iterable[float]] | None,
    voltage: tuple[Iterable[int], Iterable[float]] | None = None,
    custom_data: Mapping[str, str] | None = None,
    node_parameters: Mapping[str, Mapping[str, Any]] | None = None,
    frame_id: str = "dea_laser",
) -> None:
    """Write a bag of given displacement, reference and voltage command samples.

    Displacement ``(stamps_ns, m)``, reference ``(stamps_ns, m, m/s)``, voltage commands
    ``(stamps_ns, V)``: synthetic runs with known errors (tests, benchmarks), in exactly the
    layout the recorder writes; messages are serialized by rosbags. ``None`` leaves that topic
    out of the bag.
    """
    store = typestore_for(
        [
            "dea_interfaces/msg/Displacement",
            "dea_interfaces/msg/Reference",
            "dea_interfaces/msg/VoltageCommand",
        ]
    )
    header_type = store.types["std_msgs/msg/Header"]
    time_type = store.types["builtin_interfaces/msg/Time"]

    def header(stamp: int) -> Any:  # noqa: ANN401 (a rosbags message)
        return header_type(
            stamp=time_type(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000),
            frame_id=frame_id,
        )

    bag = BagWriter(path, custom_data)
    for node, params in (node_parameters or {}).items():
        bag.set_node_parameters(node, params)
    if displacement is not None:
        msgtype = "dea_interfaces/msg/Displacement"
        bag.add_topic("/dea/displacement", msgtype, store)
        cls = store.types[msgtype]
        for stamp, position in zip(*displacement, strict=True):
            message = cls(header=header(int(stamp)), position=float(position))
            bag.write("/dea/displacement", int(stamp), store.serialize_cdr(message, msgtype))
    if reference is not None:
        msgtype = "dea_interfaces/msg/Reference"
        bag.add_topic("/dea/reference", msgtype, store)
        cls = store.types[msgtype]
        for stamp, position, velocity in zip(*reference, strict=True):
            message = cls(
                header=header(int(stamp)),
                position=float(position),
                velocity=float(velocity),
                acceleration=0.0,
            )
            bag.write("/dea/reference", int(stamp), store.serialize_cdr(message, msgtype))
    if voltage is not None:
        msgtype = "dea_interfaces/msg/VoltageCommand"
        bag.add_topic("/dea/voltage_command", msgtype, store)
        cls = store.types[msgtype]
        for stamp, volts in zip(*voltage, strict=True):
            message = cls(header=header(int(stamp)), voltage=float(volts))
            bag.write("/dea/voltage_command", int(stamp), store.serialize_cdr(message, msgtype))
    bag.close()
