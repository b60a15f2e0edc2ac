"""A node's parameters read through its parameter services, asked again until answered.

The recorder reads every node's parameters into its bag (``record_parameters``): a list
request, then a get of the names listed. A request can go unanswered; :class:`ParameterRead`
says when to ask again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rclpy.client import Client

# s a parameter read (list, then get) may go unanswered before it is asked again. A request sent
# once the client is matched with the service can still go unanswered: the service answers
# whether or not its response writer has matched the client's reader yet (rmw_fastrtps waits
# 0.1 s for it), and an answer sent before that match is lost: on a loaded machine a read asked
# only once may never be answered.
PARAMETER_RETRY_PERIOD = 1.0
PARAMETER_RETRY_LIMIT = 8.0  # s, the longest wait between two requests


@dataclass
class ParameterRead:
    """A node's parameter read in progress: its two clients and when it was last asked."""

    lister: Client
    getter: Client
    asked_at: float = 0.0  # steady s of the last request (list, or the get that answered it)
    requests: int = 0  # list requests sent

    def due(self, now: float) -> bool:
        """Whether to send a list request at ``now``: first, or unanswered for long enough.

        The wait doubles with each request: a node too loaded to answer within the first
        period is asked again, not flooded; whichever answer comes first is taken.
        """
        if not self.requests:
            return True
        wait = min(PARAMETER_RETRY_PERIOD * 2.0 ** (self.requests - 1), PARAMETER_RETRY_LIMIT)
        return now - self.asked_at >= wait


def plain_value(value: Any) -> Any:  # noqa: ANN401 (any parameter value)
    """A parameter value as YAML can write it (arrays come back as array.array)."""
    return value if isinstance(value, str | bool | int | float | None) else list(value)
