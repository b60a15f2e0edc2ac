"""The driver's loop, one exchange per device sample (ROS-free): sample in, safe command out.

:class:`HardwareDriver` owns a :class:`~dea_hardware.links.DeviceLink`, the rig's
:class:`~dea_hardware.scaling.RigScaling` and the :class:`~dea_hardware.safety.SafetyLayer`. Its
I/O thread calls :meth:`HardwareDriver.exchange` in a loop: wait up to one sample period for
the next sample and feed it to the safety layer. Voltage commands from the controller come in
from another thread through :meth:`HardwareDriver.command` and go out at once, through the
safety layer (waiting for the next sample would add a sample period to the loop's delay; at
2 ms the paper's PBSMC gains no longer hold the loop), but at most one command frame per
device sample: a command that comes when a frame already went out since the last sample
(a flood, a burst, a second publisher) is coalesced: it becomes the safety layer's target (the
newest wins, the slew limit still applies) and goes out with the next frame. The exchange
sends a frame when a fault dropped the output to 0 V (never held back) or no frame went out for
a sample period (the keepalive, which carries a coalesced command): so the device gets one
frame per sample while the controller answers, and still one per period when it does not, or
when the device has gone silent, which is how a timeout's 0 V reaches it. A lock keeps the
two threads apart; :meth:`HardwareDriver.snapshot` reads the counters under it.

Sessions (:mod:`dea_hardware.wire`): the samples the link accepts carry the device's boot
session. When the driver first hears a device, and again whenever the device's session changes
(it rebooted: its link adopted a newer session), it picks a host session newer than the one the
device echoes, starts its sequence numbers again, and addresses its commands to that device
session; a reboot also disarms the safety layer (0 V until a fresh command; the output ramps up
again) and is counted. Until it has heard the device, its frames carry no session, and a device
drops them, which is harmless: they are 0 V with the output disabled, and the device's watchdog
holds 0 V anyway.

Units: volts across the DEA, metres, seconds (``now`` is a monotonic time).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from dea_hardware.links import DeviceLink, LinkError
from dea_hardware.safety import Fault, SafetyLayer
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import NO_SESSION, Command, DropReason, Sample, is_newer, next_session

_PAST_DEADLINE = 20e-6  # s: wake this long after a watchdog's deadline, so it has run out


class DeviceClock:
    """Maps the device's sample times onto the host's clock, for the samples' stamps.

    A sample's stamp must be the instant it was taken, as in the simulation: the controllers
    differentiate the displacement over the stamps, and the arrival time carries the network's
    and the scheduler's jitter (arrivals 0.1 ms apart for samples taken 1 ms apart made PBSMC
    chatter). The offset host - device is the smallest (arrival - device time) seen over the
    last one to two ``window`` s: the least-delayed samples tell the clocks' offset best, and
    the window follows a drift between the two clocks. Stamps never go backwards. A device
    that restarted (a new boot session, or a clock that went back) starts the estimate afresh:
    its clock has a new origin, and an offset kept from before would stamp its samples in the
    past (held at the last stamp, they made every command stale for seconds after a reboot
    whose clock had not yet gone back past the old one's).
    """

    def __init__(self, window_ns: int = 2_000_000_000) -> None:
        """No sample seen yet."""
        self._window_ns = window_ns
        self._window_start: int | None = None
        self._current = self._previous = 0  # the minima of this and the previous window
        self._last = -1
        self._last_device = -1
        self._session = NO_SESSION

    def stamp(self, device_ns: int, arrival_ns: int, session: int = NO_SESSION) -> int:
        """The host time (ns) at which the device took the sample it stamped ``device_ns``.

        ``session``: the device's boot session the sample came from.
        """
        offset = arrival_ns - device_ns
        restarted = session != self._session or device_ns < self._last_device
        self._session = session
        if self._window_start is None or restarted:
            self._window_start, self._current, self._previous = arrival_ns, offset, offset
        elif arrival_ns - self._window_start >= self._window_ns:
            self._window_start, self._previous, self._current = arrival_ns, self._current, offset
        else:
            self._current = min(self._current, offset)
        self._last_device = device_ns
        stamp = device_ns + min(self._current, self._previous)
        self._last = max(stamp, self._last + 1)
        return self._last


@dataclass(frozen=True)
class Reading:
    """One valid sample from the device, in SI units."""

    position: float  # m
    adc_code: int
    device_time_ns: int
    at_rail: bool
    session: int = NO_SESSION  # the device's boot session


@dataclass(frozen=True)
class Exchange:
    """What one step of the loop did: the sample it got (if any) and the voltage it sent."""

    now: float  # s, monotonic, when the command was computed
    reading: Reading | None
    applied_voltage: float | None  # V, of the frame sent (0 when disabled); None: none sent
    faults: Fault


@dataclass
class DriverCounts:
    """Since the driver started."""

    samples: int = 0  # valid samples received
    commands_received: int = 0  # from the controller, valid or not
    commands_ignored: int = 0  # received while the output was disabled
    frames_sent: int = 0
    link_errors: int = 0
    commands_coalesced: int = 0  # not sent at once: a frame had gone out since the last sample
    device_reboots: int = 0  # device sessions adopted after the first (the device restarted)
    host_sessions_renewed: int = 0  # the device echoed a newer host session than ours


@dataclass(frozen=True)
class DriverSnapshot:
    """The driver's state and counters at one instant, taken under its lock."""

    counts: DriverCounts
    faults: Fault
    faults_raised: dict[str, int]
    non_finite_commands: int
    clipped_commands: int
    bad_samples: int
    applied_voltage: float  # V, of the last frame sent
    link_down: bool
    drops: dict[DropReason, int]


class HardwareDriver:
    """The loop between the controller's commands and the device link."""

    def __init__(
        self,
        link: DeviceLink,
        scaling: RigScaling,
        safety: SafetyLayer,
        sample_period: float,
        clock: Callable[[], float] = time.monotonic,
        wall_clock_ms: Callable[[], int] = lambda: time.time_ns() // 1_000_000,
    ) -> None:
        """Drive ``link``; with the output disabled until :meth:`enable`.

        ``wall_clock_ms`` seeds the host sessions (a restarted driver is newer than before).
        """
        if not sample_period > 0.0:
            msg = f"sample_period must be positive, got {sample_period}"
            raise ValueError(msg)
        self.link = link
        self.scaling = scaling
        self.safety = safety
        self.sample_period = sample_period
        self.counts = DriverCounts()
        self._clock = clock
        self._wall_clock_ms = wall_clock_ms
        self._lock = threading.Lock()
        self._enabled = False
        self._device_session = NO_SESSION  # the device boot session the commands are meant for
        self._host_session = NO_SESSION  # this driver's, picked when it hears the device
        self._sequence = 0  # of the last command frame, within the host session
        self._applied = 0.0
        self._code = scaling.zero_code  # the DAC code of the last frame sent
        self._sent_at = -math.inf  # when it was sent, s
        self._retired_drops: dict[DropReason, int] = {}  # of links replaced since
        self._answered_since_sample = False  # a command's frame went out since the last sample

    @property
    def enabled(self) -> bool:
        """Whether commands are applied (a lifecycle node's active state)."""
        return self._enabled

    @property
    def sessions(self) -> tuple[int, int]:
        """(host session, device session) of the commands sent now; 0: none yet."""
        with self._lock:
            return self._host_session, self._device_session

    @property
    def applied_voltage(self) -> float:
        """The voltage of the last command frame sent, V."""
        return self._applied

    def enable(self) -> None:
        """Apply the controller's commands from now on (after a fresh command and sample)."""
        with self._lock:
            self.safety.disarm()
            self._enabled = True

    def disable(self) -> float:
        """Drive 0 V with the output-enable flag clear, at once; the voltage sent (0 V).

        A broken link cannot carry the frame; that is not an error here (``LINK_DOWN``).
        """
        with self._lock:
            self._enabled = False
            self.safety.disarm()
            try:
                return self._send(self._clock(), 0.0, enabled=False)
            except LinkError:
                self._lose_link()
                return 0.0

    def command(self, voltage: float, sample_age: float = 0.0) -> float | None:
        """A voltage command from the controller, V, through the safety layer: sent at once.

        ``sample_age``: s since the sample it answers was taken (the command timeout runs from
        that sample).

        Unless a frame already went out since the last sample: then it is coalesced (the
        safety layer's target until a newer command, sent with the next frame). Returns the
        voltage of the frame sent, or None when nothing was sent (disabled: the command is
        counted and ignored; or coalesced). Raises :class:`~dea_hardware.links.LinkError` if
        the link breaks (the I/O thread notices too, at its next exchange).
        """
        with self._lock:
            self.counts.commands_received += 1
            if not self._enabled:
                self.counts.commands_ignored += 1
                return None
            now = self._clock()
            self.safety.command(voltage, now, sample_age)
            # a frame per sample is what the device's loop can use; more is a flood: held back
            # unless a fault drops the output to 0 V (a NaN) or a period passed (as a keepalive)
            sent = self._send_output(now, keepalive=self._answered_since_sample)
            if sent is None:
                self.counts.commands_coalesced += 1
            else:
                self._answered_since_sample = True
            return sent

    def snapshot(self) -> DriverSnapshot:
        """The counters, faults and link state, taken together under the lock.

        The I/O thread writes them: read one by one, they could disagree, or a dict could change
        size while /diagnostics iterates it.
        """
        with self._lock:
            now = self._clock()
            counts = self.safety.counts
            faults = self.safety.faults(now)
            return DriverSnapshot(
                counts=replace(self.counts),
                faults=faults,
                faults_raised=dict(counts.faults_raised),
                non_finite_commands=counts.non_finite_commands,
                clipped_commands=counts.clipped_commands,
                bad_samples=counts.bad_samples,
                applied_voltage=self._applied,
                link_down=bool(faults & Fault.LINK_DOWN),
                drops=self.drops(),
            )

    def internal_error(self) -> float | None:
        """The caller's code failed: latch 0 V (``INTERNAL_ERROR``) and send it at once.

        Returns the voltage sent (None: the link could not carry it, or it raised too).
        """
        with self._lock:
            self.safety.internal_error()
            try:
                # output disabled too: the device drives 0 V whatever the code
                return self._send(self._clock(), 0.0, enabled=False)
            except LinkError:
                self._lose_link()
                return None
            except Exception:  # whatever failed may fail again; the latch holds
                return None

    def emergency_stop(self) -> float | None:
        """Latch 0 V until :meth:`reset`, and send it at once; the voltage sent (None: none).

        A broken link cannot carry the frame; the latch holds all the same.
        """
        with self._lock:
            self.safety.emergency_stop()
            try:
                return self._send_output(self._clock())
            except LinkError:
                return None

    def reset(self) -> Fault:
        """Clear the latched faults; the faults still active."""
        with self._lock:
            self.safety.reset()
            return self.safety.faults(self._clock())

    def faults(self) -> Fault:
        """The faults active now."""
        with self._lock:
            return self.safety.faults(self._clock())

    def reading(self, sample: Sample) -> Reading:
        """A sample in SI; at a rail if the device says so or the code is the ADC's end."""
        return Reading(
            position=self.scaling.position(sample.adc_code),
            adc_code=sample.adc_code,
            device_time_ns=sample.time_ns,
            at_rail=sample.adc_rail or self.scaling.at_rail(sample.adc_code),
            session=sample.session,
        )

    @property
    def link_down(self) -> bool:
        """Whether the link broke (and was not restored since)."""
        with self._lock:
            return bool(self.safety.faults(self._clock()) & Fault.LINK_DOWN)

    def exchange(self) -> Exchange:
        """Wait a sample period at most (less if a watchdog runs out), then send what is due.

        Raises :class:`~dea_hardware.links.LinkError` if the link breaks; the safety layer then
        holds 0 V (``LINK_DOWN``) until :meth:`link_restored`.
        """
        with self._lock:
            # a watchdog that runs out before the next sample is due is acted on at once, and
            # so is the keepalive a sample period after the last frame
            now = self._clock()
            due = min(
                self.safety.next_deadline(now) + _PAST_DEADLINE, self._sent_at + self.sample_period
            )
        try:
            sample = self.link.receive(min(self.sample_period, max(0.0, due - now)))
        except LinkError:
            with self._lock:
                self._lose_link()
            raise
        reading = None
        with self._lock:
            now = self._clock()
            if sample is not None:
                self._follow_session(sample)
                reading = self.reading(sample)
                self.counts.samples += 1
                self.safety.sample(reading.position, now, at_rail=reading.at_rail)
            # a keepalive, if a sample period passed since the last frame (a late controller)
            sent = self._send_output(now, keepalive=True)
            if sample is not None:
                self._answered_since_sample = False  # the answer to this sample may go at once
            return Exchange(now, reading, sent, self.safety.faults(now))

    def drops(self) -> dict[DropReason, int]:
        """Frames dropped by reason, over every link this driver has had."""
        total = dict(self._retired_drops)
        for reason, count in dict(self.link.drops.by_reason).items():
            total[reason] = total.get(reason, 0) + count
        return total

    def close_link(self) -> None:
        """Close the link, never while another thread sends through it (the lock).

        pyserial's write on a port closed under it raises a TypeError, not an error of the
        link: a command arriving while the I/O thread closed a broken port ended the process.
        """
        with self._lock, contextlib.suppress(LinkError, OSError):
            self.link.close()

    def link_restored(self, link: DeviceLink) -> None:
        """Carry on over a reopened ``link``; 0 V until a fresh sample and command.

        The sessions carry on: the device behind the link may be the one that was there (a
        cable pulled and put back), and if it rebooted its first samples say so.
        """
        with self._lock:
            self._retired_drops = self.drops()
            self.link = link
            self.safety.link_up()
            self.safety.disarm()

    def _follow_session(self, sample: Sample) -> None:
        """Address the device's current boot session (the caller holds the lock).

        The link accepts a new device session only after a few consecutive frames of it and
        never an older one, so a change here is a reboot, not a stray or replayed frame.
        """
        if sample.session == self._device_session:
            echo = sample.peer_session
            if echo not in (NO_SESSION, self._host_session) and is_newer(echo, self._host_session):
                # the device holds a newer host session than ours (a forged one, or another
                # host's): step past it, so that it takes our commands again
                self._host_session = next_session(echo, self._wall_clock_ms())
                self._sequence = 0
                self.counts.host_sessions_renewed += 1
            return
        if self._device_session != NO_SESSION:
            self.counts.device_reboots += 1
            # what the controller commanded was for the device as it was: start from 0 V
            self.safety.disarm()
        self._device_session = sample.session
        # newer than the host session the device accepted last (a restarted driver's included)
        self._host_session = next_session(sample.peer_session, self._wall_clock_ms())
        self._sequence = 0

    def _lose_link(self) -> None:
        """0 V until the link is restored (the caller holds the lock)."""
        self.safety.link_down()
        self.counts.link_errors += 1
        self._applied = 0.0

    def _send_output(self, now: float, *, keepalive: bool = False) -> float | None:
        """Send the safety layer's output (the caller holds the lock); the voltage sent.

        With ``keepalive`` (the I/O thread, which wakes for it a sample period after the last
        frame) a frame goes out only if a fault dropped the output to 0 V (never held back) or
        none went out for a sample period: the controller's commands are sent as they come,
        one per sample, so the device gets a frame at least every sample period either way,
        a keepalive filling in where an answer is late or missing. A keepalive does not hold
        back the next answer (only an answer to the same sample does). A slew in progress
        waits for the next command or keepalive: a frame of its own at a sample would take that
        sample's answer's place.
        """
        voltage = self.safety.output(now) if self._enabled else 0.0
        fault_dropped = (
            voltage == 0.0
            and self.scaling.dac_code(voltage) != self._code
            and self.safety.faults(now) != Fault.NONE
        )
        if keepalive and not fault_dropped and now - self._sent_at < self.sample_period:
            return None
        try:
            sent = self._send(now, voltage, enabled=self._enabled)
        except LinkError:
            self._lose_link()
            raise
        return sent

    def _send(self, now: float, voltage: float, *, enabled: bool) -> float:
        """One command frame (the caller holds the lock); the voltage its DAC code stands for."""
        code = self.scaling.dac_code(voltage) if enabled else self.scaling.zero_code
        self._sequence = (self._sequence + 1) & 0xFFFFFFFF
        self.link.send(
            Command(
                code,
                self._sequence,
                round(now * 1e9),
                output_enabled=enabled,
                session=self._host_session,
                peer_session=self._device_session,
            )
        )
        self._code, self._sent_at = code, now
        self.counts.frames_sent += 1
        self._applied = self.scaling.dac_voltage(code)
        return self._applied
