"""Which voltage commands may act on the actuator: fresh answers to recent samples (ROS-free).

A controller answers each displacement sample with a command that carries the sample's stamp
(its header is copied). A plant, simulated or real, that applies any command whatever its stamp
is driven by whatever publishes on its topic: replaying a recorded bag on the rig's domain
(``ros2 bag play``) would drive the amplifier with a run that ended long ago. So a command is
applied only if its stamp is one of the samples this plant published within the last
``max_age`` (:class:`CommandGate`); any other is dropped, counted by reason, and never feeds a
command watchdog.

:class:`CommandWatchdog` is the other half of the rule the hardware driver and the simulated
plant share: no accepted command answering a sample of the last ``timeout``, and the output is
0 V. It is fed with the stamp of the sample a command answers, not the command's arrival: a
controller that dies at t answered a sample taken before t, so the output falls before
t + ``timeout`` however late its last command was delivered.

Times are integers in ns, on one clock (the clock the samples are stamped with).
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field


class CommandVerdict(enum.Enum):
    """What a command's stamp says about it."""

    FRESH = "fresh"  # answers a sample published within max_age: apply it
    STALE = "stale"  # answers a sample older than max_age, or one before the command in force
    UNKNOWN = "unknown_stamp"  # no sample of this plant's recent past carries this stamp
    FUTURE = "future"  # stamped after the newest sample published: nobody can answer it yet


DROP_REASONS = tuple(v for v in CommandVerdict if v is not CommandVerdict.FRESH)


def validate_max_age(max_age: float, period: float, timeout: float | None = None) -> float:
    """``max_age`` (s) if it admits at least one sample period and is below ``timeout``."""
    if not (math.isfinite(max_age) and max_age > 0.0):
        msg = f"command_max_age must be positive and finite, got {max_age}"
        raise ValueError(msg)
    if max_age < period:
        msg = (
            f"command_max_age {max_age} s is below one sample period ({period} s): "
            "no command could ever be fresh"
        )
        raise ValueError(msg)
    if timeout is not None and max_age > timeout:
        msg = (
            f"command_max_age {max_age} s exceeds command_timeout {timeout} s: a command "
            "older than the watchdog's timeout must not reset it"
        )
        raise ValueError(msg)
    return max_age


@dataclass
class CommandGate:
    """The stamps of the samples published within ``max_age_ns``, and the verdict on commands.

    ``published`` is called with every sample's stamp (in increasing order: both plants stamp
    monotonically); ``check`` judges a command's stamp at ``now_ns`` on the same clock. Memory
    is bounded by ``capacity`` stamps (a sample rate times ``max_age`` far below it).
    """

    max_age_ns: int
    capacity: int = 4096
    drops: dict[CommandVerdict, int] = field(default_factory=dict)
    accepted: int = 0
    _stamps: deque[int] = field(default_factory=deque)
    _members: set[int] = field(default_factory=set)
    _in_force: int | None = None  # stamp of the newest command accepted
    _newest: int | None = None  # stamp of the newest sample ever published

    def __post_init__(self) -> None:
        """Refuse a gate that could admit nothing."""
        if self.max_age_ns <= 0 or self.capacity <= 0:
            msg = (
                f"max_age_ns and capacity must be positive, got {self.max_age_ns}, {self.capacity}"
            )
            raise ValueError(msg)

    def _forget_before(self, oldest_ns: int) -> None:
        while self._stamps and (self._stamps[0] < oldest_ns or len(self._stamps) > self.capacity):
            self._members.discard(self._stamps.popleft())

    def published(self, stamp_ns: int) -> None:
        """A sample stamped ``stamp_ns`` was published (commands may now answer it)."""
        if self._newest is not None and stamp_ns <= self._newest:
            return  # a sample re-sent, or a clock that stepped back: nothing new to answer
        self._newest = stamp_ns
        self._stamps.append(stamp_ns)
        self._members.add(stamp_ns)
        self._forget_before(stamp_ns - self.max_age_ns)

    def reset(self) -> None:
        """Forget every sample and the command in force (e.g. the output was disabled)."""
        self._stamps.clear()
        self._members.clear()
        self._in_force = self._newest = None

    def verdict(self, stamp_ns: int, now_ns: int) -> CommandVerdict:
        """What a command stamped ``stamp_ns`` is at ``now_ns``, without counting it."""
        if self._newest is None:
            return CommandVerdict.UNKNOWN  # nothing published yet: nothing to answer
        if stamp_ns > self._newest:
            return CommandVerdict.FUTURE
        if stamp_ns not in self._members:
            oldest = self._stamps[0] if self._stamps else self._newest
            if stamp_ns > oldest:
                return CommandVerdict.UNKNOWN  # between two recent samples: not an answer
            # older than every stamp kept: at best the answer to a sample long gone
            return CommandVerdict.STALE
        if now_ns - stamp_ns > self.max_age_ns:
            return CommandVerdict.STALE
        if self._in_force is not None and stamp_ns < self._in_force:
            return CommandVerdict.STALE  # a newer sample's answer is already in force
        return CommandVerdict.FRESH

    def check(self, stamp_ns: int, now_ns: int) -> CommandVerdict:
        """The verdict on a command, counted: FRESH ones become the command in force."""
        self._forget_before(now_ns - self.max_age_ns)
        verdict = self.verdict(stamp_ns, now_ns)
        if verdict is CommandVerdict.FRESH:
            self.accepted += 1
            self._in_force = stamp_ns
        else:
            self.drops[verdict] = self.drops.get(verdict, 0) + 1
        return verdict

    @property
    def dropped(self) -> int:
        """Commands dropped, all reasons."""
        return sum(self.drops.values())


@dataclass
class CommandWatchdog:
    """No accepted command answering a sample of the last ``timeout_ns``: 0 V."""

    timeout_ns: int
    _last_ns: int | None = None
    expirations: int = 0  # times the output fell to 0 V for want of a command
    _expired: bool = True

    def feed(self, sample_ns: int) -> None:
        """An accepted command answering the sample stamped ``sample_ns`` arrived."""
        self._last_ns = sample_ns if self._last_ns is None else max(self._last_ns, sample_ns)
        self._expired = False

    @property
    def runs_out_ns(self) -> int | None:
        """When the command in force runs out (None: there never was one)."""
        return None if self._last_ns is None else self._last_ns + self.timeout_ns

    def expired(self, now_ns: int) -> bool:
        """Whether the output must be 0 V at ``now_ns`` (also before any command)."""
        if self._last_ns is None:
            return True
        if now_ns - self._last_ns > self.timeout_ns:
            if not self._expired:
                self._expired = True
                self.expirations += 1
            return True
        return False
