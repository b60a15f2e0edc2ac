"""A recorded bag's messages as ``play`` publishes them: serialized, in time order (ROS-free).

What is played: every topic of the bag except the commands (:data:`COMMAND_TOPICS`: a replayed
voltage command would drive a live amplifier), unless the topics are named, when exactly those
are played, commands included. Each message keeps its recorded bytes (CDR, not decoded) and its
recorded time (the bag's log time, ns); the wall-clock instant it is due is the time since the
first played message divided by the rate.

A topic is played only if its type's fields are those this build's nodes read: a message whose
definition changed since it was recorded (a field added) would reach them as bytes they cannot
decode, and be lost there without a word. :func:`changed_definitions` says which, and why.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.base import TypesysError

from dea_controller.recording.bag_reader import BagError, check_bag
from dea_controller.recording.message_types import MessageTypeNotFoundError, typestore_for
from dea_interfaces.contract import EMERGENCY_STOP_TOPIC, VOLTAGE_COMMAND_TOPIC, absolute

MSG_DEFINITION = MessageDefinitionFormat.MSG  # ros2msg text, the one kind compared
# topics a replay must not publish unless asked by name: what they carry acts on the rig
COMMAND_TOPICS = frozenset({absolute(VOLTAGE_COMMAND_TOPIC), absolute(EMERGENCY_STOP_TOPIC)})


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: its type, its publishers' recorded QoS and its message count."""

    name: str
    msgtype: str  # e.g. "dea_interfaces/msg/Displacement"
    offered_qos: tuple[Qos, ...]
    count: int
    definition: str = ""  # the message definition recorded with it (ros2msg text)


def bag_topics(path: Path) -> dict[str, BagTopic]:
    """The topics of the finished bag at ``path``; BagError says why a bag cannot be read."""
    check_bag(path)
    topics: dict[str, BagTopic] = {}
    try:
        with Reader(path) as reader:
            for connection in reader.connections:
                offered = getattr(connection.ext, "offered_qos_profiles", ()) or ()
                known = topics.get(connection.topic)
                count = connection.msgcount + (known.count if known else 0)
                topics[connection.topic] = BagTopic(
                    connection.topic,
                    connection.msgtype,
                    tuple(offered),
                    count,
                    connection.msgdef.data if connection.msgdef.format is MSG_DEFINITION else "",
                )
    except Exception as error:  # rosbags raises its own errors for a bag it cannot read
        raise BagError(f"{path}: {error}") from error
    return topics


def choose_topics(
    available: Mapping[str, BagTopic], named: Sequence[str] | None = None
) -> tuple[list[str], list[str]]:
    """(topics to play, command topics withheld), both sorted.

    ``named`` None: every topic but the commands; named: exactly those (a command too).
    Raises ValueError naming a topic the bag does not have.
    """
    if named is None:
        withheld = sorted(t for t in available if t in COMMAND_TOPICS)
        return sorted(t for t in available if t not in COMMAND_TOPICS), withheld
    chosen = sorted({absolute(t) for t in named})
    missing = [t for t in chosen if t not in available]
    if missing:
        msg = f"not in the bag: {', '.join(missing)} (it has {', '.join(sorted(available))})"
        raise ValueError(msg)
    return chosen, []


def _field_names(fields: Sequence[tuple[str, object]]) -> list[str]:
    return [name for name, _ in fields]


def changed_definitions(available: Mapping[str, BagTopic], topics: Sequence[str]) -> list[str]:
    """Why each of ``topics`` cannot be played to this build's nodes, a line per topic.

    A topic is listed when its type's fields, as recorded, are not those installed, or its
    recorded definition cannot be parsed; not when
    it was recorded without its definition, or its type is not installed (publishing says so).
    """
    reasons = []
    for topic in topics:
        recorded = available[topic]
        if not recorded.definition:
            continue
        try:
            installed = typestore_for([recorded.msgtype]).fielddefs[recorded.msgtype][1]
        except (MessageTypeNotFoundError, KeyError):
            continue
        try:
            fields = get_types_from_msg(recorded.definition, recorded.msgtype)[recorded.msgtype][1]
        except (TypesysError, KeyError) as error:  # a bag damaged or written by another tool
            reasons.append(
                f"{topic}: the {recorded.msgtype} definition recorded with it cannot be read "
                f"({type(error).__name__}: {str(error).splitlines()[0]}), so neither can its "
                "messages (leave the topic out with --topics)"
            )
            continue
        if fields != installed:
            reasons.append(
                f"{topic}: its {recorded.msgtype} was recorded with the fields "
                f"{', '.join(_field_names(fields))}; this build's has "
                f"{', '.join(_field_names(installed))}, so its nodes could not decode the "
                "recorded bytes (play it with the build that recorded it, or leave the topic "
                "out with --topics)"
            )
    return reasons


def check_rate(rate: float) -> float:
    """``rate`` if it is a playback rate (> 0; inf: as fast as the messages go out)."""
    if math.isnan(rate) or rate <= 0.0:
        msg = f"rate must be > 0 (inf: as fast as possible), got {rate!r}"
        raise ValueError(msg)
    return rate


def due_after(time_ns: int, first_ns: int, rate: float) -> float:
    """Seconds after the start at which a message recorded at ``time_ns`` is due."""
    return 0.0 if math.isinf(rate) else (time_ns - first_ns) * 1e-9 / rate


def messages(path: Path, topics: Sequence[str]) -> Iterator[tuple[str, int, bytes]]:
    """(topic, recorded time ns, serialized message) of ``topics`` in the bag, in time order."""
    wanted = set(topics)
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection, timestamp, data in reader.messages(connections=connections):
            yield connection.topic, int(timestamp), bytes(data)
