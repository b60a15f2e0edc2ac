"""What the recorder reports on ``/diagnostics``, and how a reader takes it apart (ROS-free).

One ``DiagnosticStatus`` named :data:`STATUS_NAME`, every ``status_period``: its values are
counts per topic, each key a prefix below followed by the topic's name. The recorder writes
them (``recorder_node``); the sweep and the tests read them (``run_monitor``) through
:func:`parse_status`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

DIAGNOSTICS_TOPIC = "/diagnostics"
STATUS_NAME = "recorder"
MESSAGES_KEY = "messages "  # + topic: messages written
LAST_STAMP_KEY = "last_stamp_ns "  # + topic: header stamp of the newest message, ns
PUBLISHERS_KEY = "publishers "  # + topic: publishers matched with the recorder's subscription
LOST_KEY = "lost "  # + topic: received but not in the bag (a write error left no room for them)
PARAMETERS_KEY = "parameters "  # + node: how many of its parameters the bag holds


@dataclass
class RecorderStatus:
    """The newest status of the recorder: messages written and newest stamp, per topic."""

    messages: dict[str, int] = field(default_factory=dict)
    last_stamp_ns: dict[str, int] = field(default_factory=dict)
    publishers: dict[str, int] = field(default_factory=dict)  # matched with the recorder
    parameters: dict[str, int] = field(default_factory=dict)  # node -> parameters kept
    reports: int = 0  # statuses received so far


def parse_status(values: Iterable[tuple[str, str]], reports: int) -> RecorderStatus:
    """The status in a recorder's (key, value) pairs; ``reports``: the count including it."""
    fields: dict[str, dict[str, int]] = {
        MESSAGES_KEY: {},
        LAST_STAMP_KEY: {},
        PUBLISHERS_KEY: {},
        PARAMETERS_KEY: {},
    }
    for key, value in values:
        for prefix, counts in fields.items():
            if key.startswith(prefix):
                counts[key.removeprefix(prefix)] = int(value)
    return RecorderStatus(
        messages=fields[MESSAGES_KEY],
        last_stamp_ns=fields[LAST_STAMP_KEY],
        publishers=fields[PUBLISHERS_KEY],
        parameters=fields[PARAMETERS_KEY],
        reports=reports,
    )
