"""The safety layer between the controller and the high-voltage amplifier (ROS-free).

Every voltage the driver sends goes through :meth:`SafetyLayer.output`, whatever the backend.
Units: volts (across the DEA, after the amplifier's gain), seconds, metres.

What it guarantees, for any sequence of inputs:

- the output is in [0, ``max_voltage``], and ``max_voltage`` itself cannot be configured above
  ``absolute_max_voltage`` (4.5 kV by default: the actuator breaks down near 4.5 kV; the paper
  stays below 4.0 kV);
- while no fault is active, the output moves towards the command at most ``slew_rate`` V/s, in
  both directions;
- with a fault active, the output is 0 V at once: discharging the actuator is the safe
  direction, and a fault must reach 0 V within ``command_timeout`` plus one sample, which a
  ramp at ``slew_rate`` from 4 kV (40 ms at the default) would not.

Faults (:class:`Fault`), and what clears them:

- ``NON_FINITE_COMMAND``: NaN or +-inf commanded; cleared by the next finite command.
- ``COMMAND_TIMEOUT``: no valid command answering a sample of the last ``command_timeout``
  (the controller died or the network dropped it); cleared by the next valid command. The
  timeout counts from the sample a command answers, not from the command's arrival: a
  controller killed at t answered a sample taken before t, so its last command runs out
  before t + ``command_timeout`` whatever the middleware's delay, and no output rests on a
  measurement older than that.
- ``SAMPLE_TIMEOUT``: no valid sensor sample for ``sample_timeout`` (the device link stopped);
  cleared by the next valid sample.
- ``SENSOR_FAULT``: a sample that is not finite, outside [``sensor_min``, ``sensor_max``], or at
  either rail (the laser saturated or lost its target); latched until :meth:`reset`.
- ``LINK_DOWN``: :meth:`link_down`, the device link broke (a port vanished, a socket failed);
  cleared by :meth:`link_up`, after which a valid sample and a valid command are needed again.
- ``EMERGENCY_STOP``: :meth:`emergency_stop`; latched until :meth:`reset`.
- ``INTERNAL_ERROR``: :meth:`internal_error`, an exception in the driver's own code (a bug, or
  a library that failed in a way nobody foresaw): whatever state it left behind cannot be
  trusted to follow a command, so the output is 0 V, latched until :meth:`reset` (an operator
  looks at the reason first; a cleanup/configure cycle does not clear it, since the layer
  outlives the link).

Negative and too-high commands are not faults: they are clipped to [0, ``max_voltage``] and
counted. Before the first valid command and the first valid sample the output is 0 V.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE


class Fault(enum.Flag):
    """What keeps the output at 0 V."""

    NONE = 0
    NON_FINITE_COMMAND = enum.auto()
    COMMAND_TIMEOUT = enum.auto()
    SAMPLE_TIMEOUT = enum.auto()
    SENSOR_FAULT = enum.auto()
    LINK_DOWN = enum.auto()
    EMERGENCY_STOP = enum.auto()
    INTERNAL_ERROR = enum.auto()


LATCHED = Fault.SENSOR_FAULT | Fault.EMERGENCY_STOP | Fault.INTERNAL_ERROR


@dataclass(frozen=True)
class SafetyConfig:
    """Limits of the safety layer; refused with the reason if inconsistent.

    V, V/s, s, m; each field is the driver's parameter ``safety.<field>``, described (with its
    range) in :data:`dea_hardware.settings.GROUP_PARAMETERS`.
    """

    max_voltage: float = DEFAULT_MAX_VOLTAGE
    absolute_max_voltage: float = 4500.0
    # A 0-4 kV sine at 4 Hz needs pi * 4 Hz * 4 kV = 5.0e4 V/s at its steepest, but the loop
    # needs more: PBSMC's corrections are fast, and in simulation (1 kHz, 0.5 ms delay) it
    # tracks the 1 Hz sine within 0.5 % at >= 3e5 V/s and chatters at 37 % e_m under 1e5 V/s.
    # 1e6 V/s (a full 4 kV swing in 4 ms) is far below the Trek 10/10B-HS's 350 V/us and still
    # bounds a step's current into the DEA's capacitance.
    slew_rate: float = 1.0e6
    command_timeout: float = 0.05
    sample_timeout: float = 0.05
    # Five sample periods at 1 kHz: a controller answers within one, and the margin takes a
    # scheduler's hiccup. A command whose stamp is not one of the driver's samples of the last
    # command_max_age is dropped (a replayed bag, a stale or foreign publisher). The node checks
    # it against the sample period and command_timeout
    # (dea_interfaces.command_freshness.validate_max_age), which this layer does not know.
    command_max_age: float = 0.005
    sensor_min: float = -0.02
    sensor_max: float = 0.02

    def __post_init__(self) -> None:
        """Refuse limits that would not protect the actuator."""
        numbers = {
            "max_voltage": self.max_voltage,
            "absolute_max_voltage": self.absolute_max_voltage,
            "slew_rate": self.slew_rate,
            "command_timeout": self.command_timeout,
            "sample_timeout": self.sample_timeout,
            "command_max_age": self.command_max_age,
        }
        for name, value in numbers.items():
            if not (math.isfinite(value) and value > 0.0):
                msg = f"{name} must be positive and finite, got {value}"
                raise ValueError(msg)
        if self.max_voltage > self.absolute_max_voltage:
            msg = (
                f"max_voltage {self.max_voltage} V is above the absolute ceiling "
                f"{self.absolute_max_voltage} V"
            )
            raise ValueError(msg)
        if not (
            math.isfinite(self.sensor_min)
            and math.isfinite(self.sensor_max)
            and self.sensor_min < self.sensor_max
        ):
            msg = f"sensor_min must be below sensor_max, got [{self.sensor_min}, {self.sensor_max}]"
            raise ValueError(msg)


@dataclass
class SafetyCounts:
    """How often each thing happened since start."""

    non_finite_commands: int = 0
    clipped_commands: int = 0
    bad_samples: int = 0
    faults_raised: dict[str, int] = field(default_factory=dict)


class SafetyLayer:
    """Commands and samples in, the voltage to apply out; ``now`` is a monotonic time in s."""

    def __init__(self, config: SafetyConfig | None = None) -> None:
        """Start with the output at 0 V and no valid command or sample yet."""
        self.config = config or SafetyConfig()
        self.counts = SafetyCounts()
        self._target = 0.0  # V, the last valid command, clipped
        self._output = 0.0  # V, the last output
        self._output_time: float | None = None
        self._command_time: float | None = None
        self._sample_time: float | None = None
        self._faults = Fault.NONE  # those raised by inputs (timeouts are derived in output())

    @property
    def last_output(self) -> float:
        """The voltage :meth:`output` returned last, V."""
        return self._output

    def faults(self, now: float) -> Fault:
        """The faults active at ``now``."""
        faults = self._faults
        c = self.config
        # written so that a NaN time counts as timed out, never as fresh
        if self._command_time is None or not now - self._command_time <= c.command_timeout:
            faults |= Fault.COMMAND_TIMEOUT
        if self._sample_time is None or not now - self._sample_time <= c.sample_timeout:
            faults |= Fault.SAMPLE_TIMEOUT
        return faults

    def next_deadline(self, now: float) -> float:
        """When a watchdog runs out next if nothing arrives (s, monotonic; inf: none is running).

        The driver waits for samples no longer than this, so a timeout's 0 V goes out when it
        is due, not up to a sample period later.
        """
        c = self.config
        deadlines = [
            t + timeout
            for t, timeout in (
                (self._command_time, c.command_timeout),
                (self._sample_time, c.sample_timeout),
            )
            if t is not None and now - t <= timeout
        ]
        return min(deadlines, default=math.inf)

    def _raise(self, fault: Fault) -> None:
        if not fault & self._faults:
            name = str(fault.name)
            self.counts.faults_raised[name] = self.counts.faults_raised.get(name, 0) + 1
        self._faults |= fault

    def command(self, voltage: float, now: float, sample_age: float = 0.0) -> None:
        """A voltage command from the controller, V; non-finite ones raise a fault.

        ``sample_age`` (s, >= 0): how long before ``now`` the sample it answers was taken; the
        command timeout runs from that instant.
        """
        if not math.isfinite(voltage):
            self.counts.non_finite_commands += 1
            self._raise(Fault.NON_FINITE_COMMAND)
            return
        clipped = min(max(voltage, 0.0), self.config.max_voltage)
        if clipped != voltage:
            self.counts.clipped_commands += 1
        self._faults &= ~Fault.NON_FINITE_COMMAND
        self._target = clipped
        # a NaN age must not make a command fresh for ever: max() keeps the earlier instant
        self._command_time = now - max(sample_age, 0.0) if math.isfinite(sample_age) else None

    def sample(self, position: float, now: float, *, at_rail: bool = False) -> None:
        """A displacement sample, m; a bad one (or one ``at_rail``) latches ``SENSOR_FAULT``."""
        c = self.config
        in_range = math.isfinite(position) and c.sensor_min < position < c.sensor_max
        if at_rail or not in_range:
            self.counts.bad_samples += 1
            self._raise(Fault.SENSOR_FAULT)
            return
        self._sample_time = now

    def link_down(self) -> None:
        """The device link broke: 0 V (nothing can be sent) until :meth:`link_up`."""
        self._raise(Fault.LINK_DOWN)
        self._sample_time = None

    def link_up(self) -> None:
        """The link is open again; the output waits for a fresh sample and command."""
        self._faults &= ~Fault.LINK_DOWN

    def disarm(self) -> None:
        """Forget the command in force (output disabled): 0 V until a new command comes."""
        self._target = self._output = 0.0
        self._command_time = None

    def emergency_stop(self) -> None:
        """Hold 0 V until :meth:`reset`."""
        self._raise(Fault.EMERGENCY_STOP)

    def internal_error(self) -> None:
        """The driver's own code failed: hold 0 V until :meth:`reset`."""
        self._raise(Fault.INTERNAL_ERROR)

    def reset(self) -> None:
        """Clear the latched faults (emergency stop, sensor, internal error).

        The output then ramps up from 0 V.
        """
        self._faults &= ~LATCHED

    def output(self, now: float) -> float:
        """The voltage to apply at ``now``, V: 0 under a fault, else slew-limited to the command."""
        elapsed = 0.0 if self._output_time is None else max(0.0, now - self._output_time)
        self._output_time = now
        if self.faults(now) != Fault.NONE:
            self._output = 0.0
            return 0.0
        step = self.config.slew_rate * elapsed
        self._output = min(max(self._target, self._output - step), self._output + step)
        return self._output
