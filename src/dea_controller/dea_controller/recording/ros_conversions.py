"""Between rclpy and a bag: message classes by type name, QoS profiles both ways."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

# messages a played topic's publisher may hold unacknowledged (volatile topics): at an unpaced
# rate a slow reader must not lose what a shallow history would overwrite
PLAY_DEPTH = 10_000


def message_class(msgtype: str) -> Any:  # noqa: ANN401 (a generated message class)
    """The Python class of ``pkg/msg/Name``."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def bag_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile as rosbags keeps it in metadata.yaml (the rmw enum values)."""

    def duration(d: Any) -> QosTime:  # noqa: ANN401 (an rclpy Duration)
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec=sec, nsec=nsec)

    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _duration(time: QosTime) -> Duration:
    return Duration(seconds=int(time.sec), nanoseconds=int(time.nsec))


def played_qos(offered: Sequence[Qos]) -> QoSProfile:
    """The QoS a replay offers for a topic whose publishers offered ``offered`` when recorded.

    Reliable if every recorded publisher was (or none was recorded), transient local if every
    one was; deadline, lifespan and liveliness those of the first. The history keeps the
    recorded depth for a transient-local topic (what a late subscriber is given) and at least
    :data:`PLAY_DEPTH` otherwise.
    """
    reliable = all(q.reliability == QosReliability.RELIABLE for q in offered)
    transient = bool(offered) and all(
        q.durability == QosDurability.TRANSIENT_LOCAL for q in offered
    )
    depth = max((int(q.depth) for q in offered), default=0)
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(depth, 1) if transient else max(depth, PLAY_DEPTH),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
    if offered:
        first = offered[0]
        # a zero duration is the rmw's "unset"; rosbags keeps the "infinite" sentinel as given
        if int(first.deadline.sec) or int(first.deadline.nsec):
            profile.deadline = _duration(first.deadline)
        if int(first.lifespan.sec) or int(first.lifespan.nsec):
            profile.lifespan = _duration(first.lifespan)
        profile.liveliness = LivelinessPolicy(int(first.liveliness.value))
    return profile
