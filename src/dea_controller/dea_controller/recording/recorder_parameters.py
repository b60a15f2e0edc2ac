"""The recorder's parameters (ROS-free): their table, and the ``custom_data`` strings parsed.

:mod:`dea_controller.recording.recorder_node` declares :data:`PARAMETERS`; two string arrays
(``topics``, ``custom_data``) it declares itself, since a spec's default is a single value.
"""

from __future__ import annotations

from dea_interfaces.contract import LOOP_TOPIC_TYPES
from dea_interfaces.parameters import (
    EXECUTORS,
    POSITIVE,
    STATS_FILE,
    Choices,
    ParameterSpec,
    Range,
)

# every loop topic is subscribed from the start, the applied voltage too: the driver and
# plant_sim on the wall clock publish it from their first command on, before a discovery round
# would have found it
DEFAULT_TOPICS = list(LOOP_TOPIC_TYPES)

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "output",
        "",
        "bag directory to create (must not exist); empty = bags/rosbag2_<date-time> in the cwd",
        read_only=True,
    ),
    ParameterSpec(
        "chunk_period",
        0.5,
        "how often the pending chunk is written to disk (a kill -9 loses at most two of these)",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "status_period",
        0.5,
        "how often /diagnostics is published",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "record_parameters",
        True,
        "keep the parameters of every node in the graph in the bag",
        read_only=True,
    ),
    ParameterSpec(
        "niceness",
        0,
        "the nice value of the thread that takes and writes the messages; it buffers "
        "(queue_depth), so on a busy machine it can yield the CPU to a wall-clock loop (e.g. 10)",
        read_only=True,
        allowed=Range(0, 19),
    ),
    ParameterSpec(
        "queue_depth",
        10000,
        "messages each subscription buffers while the recorder is busy (keep-last history)",
        read_only=True,
        allowed=Range(1, None),
    ),
    ParameterSpec(
        "message_executor",
        "events",
        "the executor that takes the recorded topics' messages, on a thread of its own (the "
        "recorder's timers and services stay on single_threaded)",
        read_only=True,
        allowed=Choices(EXECUTORS),
    ),
    STATS_FILE,
)


def parse_custom_data(items: list[str]) -> dict[str, str]:
    """``["key=value", ...]`` -> dict; raises ValueError for an item without ``=``."""
    pairs: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            msg = f"custom_data items must be key=value, got {item!r}"
            raise ValueError(msg)
        pairs[key] = value
    return pairs
