"""What a controller does with one displacement sample (ROS-free): validate, hold, step, map.

A controller node (:mod:`dea_controller.nodes.controller_node`) and the ROS-free closed loop
(:mod:`dea_controller.loop.closed_loop`) both answer samples through a :class:`SampleAnswerer`,
so the loop the tests and the tuner simulate is the one the nodes run:

- the reference at the sample's stamp (or ``reference_lead_ns`` after it) comes from the
  references received so far (interpolated between them); one that is non-finite or out of
  range is replaced by the last valid one;
- a measurement that is non-finite or out of range holds the last output;
- the first sample, and the first after a gap longer than ``max_dt``, restarts the law: 0 N out,
  no dt to step by; otherwise the law steps by the dt measured between the samples' stamps;
- a law that refuses its inputs, or returns a non-finite output, holds the last output;
- a sample taken while the amplifier's output was stopped (an emergency stop or a latched
  fault: the sample says so) is answered with 0 N and does not step the law, whose commands
  the amplifier would not apply; the first sample after the release restarts it, so nothing
  wound up against the stopped output acts on the actuator when it comes back;
- the output (N) becomes a voltage (V) through the voltage map, within its limits.

Stamps are integer ns on the samples' clock; positions m, forces N, voltages V.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

from dea_controller.laws.base import Controller, ControllerTerms
from dea_controller.loop.faults import BurstLog
from dea_controller.loop.reference import ReferenceSample
from dea_controller.loop.reference_buffer import ReferenceBuffer
from dea_controller.loop.voltage_map import VoltageMap


class InputStatus(enum.IntFlag):
    """Why an answer's inputs were not taken as they came (``ControllerState.input_status``)."""

    OK = 0
    MEASUREMENT_REJECTED = 1  # non-finite or outside [measurement_min, measurement_max]
    REFERENCE_REJECTED = 2  # non-finite or outside [reference_min, reference_max]
    REFERENCE_MISSING = 4  # no reference covers the stamp: the nearest received is held
    OUTPUT_STOPPED = 8  # the sample says the amplifier's output was stopped: the law rests


@dataclass(frozen=True)
class InputLimits:
    """The ranges inputs must lie in, and the longest gap the law steps over."""

    measurement_min: float = -0.02  # m (the sensor's range)
    measurement_max: float = 0.02  # m
    reference_min: float = -0.02  # m
    reference_max: float = 0.02  # m
    max_dt: float = 0.1  # s; a longer gap between samples restarts the law

    def __post_init__(self) -> None:
        for low, high in (
            ("measurement_min", "measurement_max"),
            ("reference_min", "reference_max"),
        ):
            lo, hi = float(getattr(self, low)), float(getattr(self, high))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                msg = f"{low} must be below {high}, got [{lo}, {hi}]"
                raise ValueError(msg)
        if not float(self.max_dt) > 0.0:
            msg = f"max_dt must be positive, got {self.max_dt}"
            raise ValueError(msg)

    def measurement_ok(self, value: float) -> bool:
        """Whether a displacement (m) may be used."""
        return math.isfinite(value) and self.measurement_min <= value <= self.measurement_max

    def reference_ok(self, value: float) -> bool:
        """Whether a reference position (m) may be used."""
        return math.isfinite(value) and self.reference_min <= value <= self.reference_max


@dataclass(frozen=True)
class Answer:
    """One sample's answer and what produced it (a ``ControllerState``'s content)."""

    reference: float  # x_d used, m (nan if none was ever valid)
    measurement: float  # x as received, m
    output: float  # the law's output, N
    voltage: float  # the command, V
    dt: float  # s since the law's last step (0 when it restarted)
    saturated: bool  # the law's bound or the voltage limits were active
    status: InputStatus
    terms: ControllerTerms


def _ignore(_line: str) -> None:
    pass


class SampleAnswerer:
    """Answers displacement samples in stamp order against the references received."""

    def __init__(
        self,
        controller: Controller,
        voltage_map: VoltageMap,
        limits: InputLimits,
        log: Callable[[str], None] = _ignore,
    ) -> None:
        """``log`` gets one line when a burst of bad inputs starts and one when it ends."""
        self.controller = controller
        self.voltage_map = voltage_map
        self.limits = limits
        self.references = ReferenceBuffer()
        # ns: the law is given the reference this much after the sample's stamp (the node's
        # reference_lead), to make up for the loop's delay; 0 = at the stamp
        self.reference_lead_ns = 0
        self.last_stamp: int | None = None  # newest sample answered, ns
        self.rejected = 0  # answers with a rejected measurement or reference
        self._last_valid_reference: ReferenceSample | None = None
        self._last_step_stamp: int | None = None  # the law's last step, ns
        self._output = 0.0  # N, held while inputs are rejected
        self._measurement_log = BurstLog(log)
        self._reference_log = BurstLog(log)
        self.law_log = BurstLog(log)  # its total: the samples the law refused

    def add_reference(self, stamp_ns: int, sample: ReferenceSample) -> None:
        """Take a reference sample; an invalid one is buffered as the last valid one, held."""
        valid = self.limits.reference_ok(sample.position) and all(
            math.isfinite(v) for v in (sample.velocity, sample.acceleration)
        )
        if valid:
            self._last_valid_reference = sample
            self._reference_log.good("references")
        else:
            self._reference_log.bad(
                f"rejected reference {sample.position!r} m at t={stamp_ns * 1e-9:.6f} s "
                "(non-finite or outside [reference_min, reference_max]); holding the last valid one"
            )
            held = self._last_valid_reference
            sample = ReferenceSample(held.position if held else math.nan, 0.0, 0.0)
        self.references.add(stamp_ns, sample, held=not valid)

    def has_reference_for(self, stamp_ns: int) -> bool:
        """Whether the references received cover a sample at ``stamp_ns`` (and its lead)."""
        return self.references.covers(stamp_ns + self.reference_lead_ns)

    def is_new(self, stamp_ns: int) -> bool:
        """Whether a sample at ``stamp_ns`` is newer than every sample answered."""
        return self.last_stamp is None or stamp_ns > self.last_stamp

    def answer(
        self, stamp_ns: int, measurement: float, *, output_stopped: bool = False
    ) -> Answer | None:
        """The answer to a sample, or None if it is not newer than the last one answered.

        ``output_stopped``: the sample's flag, the amplifier's output stopped when it was taken.
        """
        if not self.is_new(stamp_ns):
            return None
        status, reference = self._reference_at(stamp_ns + self.reference_lead_ns)
        if output_stopped:
            status |= InputStatus.OUTPUT_STOPPED
        if not self.limits.measurement_ok(measurement):
            status |= InputStatus.MEASUREMENT_REJECTED
            self._measurement_log.bad(
                f"rejected displacement {measurement!r} m at t={stamp_ns * 1e-9:.6f} s "
                "(non-finite or outside [measurement_min, measurement_max]); holding the output"
            )
        else:
            self._measurement_log.good("displacements")
        if status & (InputStatus.MEASUREMENT_REJECTED | InputStatus.REFERENCE_REJECTED):
            self.rejected += 1
        usable = math.isfinite(reference) and not status & InputStatus.MEASUREMENT_REJECTED
        if output_stopped:
            output, dt = self._rest()
        else:
            output, dt = self._step(stamp_ns, reference, measurement, usable)
        voltage, clipped = self.voltage_map.voltage(output)
        self.last_stamp = stamp_ns
        self.references.discard_before(stamp_ns)
        terms = self.controller.terms
        return Answer(
            reference=reference,
            measurement=measurement,
            output=output,
            voltage=voltage,
            dt=dt,
            saturated=terms.saturated or clipped,
            status=status,
            terms=terms,
        )

    def _reference_at(self, stamp_ns: int) -> tuple[InputStatus, float]:
        status = InputStatus.OK
        looked_up = self.references.at(stamp_ns)
        if looked_up is None:
            # realtime only (lockstep waits): hold the received sample nearest in time
            status |= InputStatus.REFERENCE_MISSING
            nearest = self.references.nearest(stamp_ns)
            reference = nearest.position if nearest is not None else math.nan
        else:
            reference = looked_up.sample.position
            if looked_up.held:
                status |= InputStatus.REFERENCE_REJECTED
        if math.isfinite(reference) and not self.limits.reference_ok(reference):
            # valid samples, but interpolated out of range (a huge velocity): hold instead
            status |= InputStatus.REFERENCE_REJECTED
            held = self._last_valid_reference
            reference = held.position if held is not None else math.nan
        return status, reference

    def _rest(self) -> tuple[float, float]:
        """0 N, no step, while the output is stopped; the next usable sample restarts the law."""
        self.controller.reset()  # its terms say it rests, none wound up from before the stop
        self._last_step_stamp = None
        self._output = 0.0
        return 0.0, 0.0

    def _step(
        self, stamp_ns: int, reference: float, measurement: float, usable: bool
    ) -> tuple[float, float]:
        """The output (N) and the dt (s) it was stepped by."""
        last = self._last_step_stamp
        dt = 0.0 if last is None else (stamp_ns - last) * 1e-9
        if not usable:
            return self._output, dt
        if last is None or dt > self.limits.max_dt:
            # The first sample (or the first after a long gap) starts the law: no dt to step by.
            self.controller.reset()
            self._last_step_stamp = stamp_ns
            self._output = 0.0
            return 0.0, 0.0
        try:
            output = self.controller.step(reference, measurement, dt)
            self.law_log.good("the control law")
        except ValueError as error:  # e.g. a static inverse outside its model's domain
            self.law_log.bad(f"the control law refused its inputs ({error}); holding")
            output = math.nan
        if not math.isfinite(output):  # never pass a non-finite output on
            output = self._output
        self._output = output
        self._last_step_stamp = stamp_ns
        return output, dt
