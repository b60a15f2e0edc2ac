"""When the actuator's end of the loop starts sampling and when its run ends (ROS-free).

The simulated plant and the hardware driver are both the end of the loop that samples, and both
take the same three parameters for a finite run: ``wait_for_subscribers`` (start once the loop's
other ends are matched, so that nobody misses the first samples), ``duration`` (s of samples,
then exit) and ``stats_file``. :class:`RunWindow` is that rule; the nodes give it the counts of
their matched endpoints and the stamps of their samples.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from dea_interfaces.contract import DISPLACEMENT_TOPIC, VOLTAGE_COMMAND_TOPIC
from dea_interfaces.parameters import (
    NON_NEGATIVE,
    STATS_FILE,
    ParameterSpec,
    ParameterValue,
    validate_all,
)

# the frame of the samples of either end (the simulated plant's, the driver's)
FRAME_ID = ParameterSpec(
    "frame_id", "dea_laser", "frame_id of the displacement samples", read_only=True
)
RUN_PARAMETERS = (
    ParameterSpec(
        "duration",
        0.0,
        "length of the run (sim time in lockstep, from the first sample on the wall clock), "
        "then the node exits; 0 = until stopped",
        read_only=True,
        unit="s",
        allowed=NON_NEGATIVE,
    ),
    ParameterSpec(
        "wait_for_subscribers",
        0,
        f"start sampling only once {DISPLACEMENT_TOPIC} has this many subscribers (e.g. "
        f"controller and recorder) and {VOLTAGE_COMMAND_TOPIC} a publisher, so nobody misses "
        "the start",
        read_only=True,
        allowed=NON_NEGATIVE,
    ),
    STATS_FILE,
)


@dataclass
class RunWindow:
    """Starts a run once its readers are matched; ends it ``duration`` after the first sample.

    Times are integer ns on the samples' clock.
    """

    duration_ns: int | None  # None: until stopped
    wait_for_subscribers: int  # 0: start at once
    first_sample_ns: int | None = None

    @classmethod
    def from_parameters(cls, values: Mapping[str, ParameterValue]) -> RunWindow:
        """From the ``duration`` and ``wait_for_subscribers`` values; ValueError if bad."""
        validate_all(RUN_PARAMETERS, values)
        duration = float(values["duration"])
        wait = int(values["wait_for_subscribers"])
        return cls(round(duration * 1e9) if duration > 0.0 else None, wait)

    def may_start(self, readers: int, command_writers: int) -> bool:
        """Whether sampling may go on, given the loop's matched readers and command writers.

        ``readers``: matched subscriptions of the samples' topic; ``command_writers``: matched
        publishers of the command topic. Once started, it never stops for an endpoint leaving.
        """
        if self.wait_for_subscribers == 0:
            return True
        if readers >= self.wait_for_subscribers and command_writers >= 1:
            self.wait_for_subscribers = 0
            return True
        return False

    @property
    def held(self) -> bool:
        """Whether the run is still held for its readers (``wait_for_subscribers`` unmet)."""
        return self.wait_for_subscribers > 0

    def is_over(self, stamp_ns: int) -> bool:
        """Whether a sample at ``stamp_ns`` is past the run's duration (the first one sets 0)."""
        if self.first_sample_ns is None:
            self.first_sample_ns = stamp_ns
        return self.duration_ns is not None and stamp_ns - self.first_sample_ns > self.duration_ns
