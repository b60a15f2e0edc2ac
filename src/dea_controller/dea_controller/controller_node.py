"""The node adapter shared by the PBSMC, PID and open-loop controllers.

Each ``dea/displacement`` sample is answered with one ``dea/voltage_command`` and one
``dea/controller_state`` carrying the sample's stamp, computed against the reference at that
stamp (from ``dea/reference``, published ahead of time and buffered). The control law itself is
a ROS-free object (:mod:`dea_controller.controllers`); a :class:`ControlLaw` says which
parameters it has and how to build and update it.

Timing: the controller measures dt from the displacement stamps. With ``use_sim_time`` (the
lockstep mode) a sample whose reference has not arrived yet waits for it, so a run is
deterministic; on the wall clock the last reference is held instead and the state says so.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Protocol

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from dea_controller.controllers.base import Controller
from dea_controller.faults import BurstLog
from dea_controller.reference import ReferenceSample
from dea_controller.reference_buffer import ReferenceBuffer
from dea_controller.ros_io import (
    CONTROLLER_STATE_TOPIC,
    DISPLACEMENT_TOPIC,
    LATEST_QOS,
    LOOP_QOS,
    REALTIME_PRIORITY_DESCRIPTION,
    REALTIME_PRIORITY_PARAMETER,
    REFERENCE_QOS,
    REFERENCE_TOPIC,
    STATS_FILE_DESCRIPTION,
    STATS_FILE_PARAMETER,
    VOLTAGE_COMMAND_TOPIC,
    ParameterSpec,
    ParameterValue,
    declare_parameters,
    stamp_to_ns,
    write_stats_file,
)
from dea_controller.voltage_map import DEFAULT_ACTUATION_GAIN, VoltageMap
from dea_interfaces.msg import ControllerState, Displacement, Reference, VoltageCommand

ParameterValues = Mapping[str, ParameterValue]


class ControlLaw(Protocol):
    """What the node needs to know about a control law."""

    @property
    def kind(self) -> str:
        """The law's name, as in ``ControllerState.controller``."""

    @property
    def parameters(self) -> Sequence[ParameterSpec]:
        """The law's own parameters."""

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A controller from parameter values; ValueError names a bad value."""

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """Apply changed values to a running controller; ValueError names a bad value."""


COMMON_PARAMETERS = (
    ParameterSpec("measurement_min", -0.02, "m; displacements below are rejected (sensor range)"),
    ParameterSpec("measurement_max", 0.02, "m; displacements above are rejected (sensor range)"),
    ParameterSpec("reference_min", -0.02, "m; references below are rejected"),
    ParameterSpec("reference_max", 0.02, "m; references above are rejected"),
    ParameterSpec("min_voltage", 0.0, "V; lowest voltage command"),
    ParameterSpec("max_voltage", 4000.0, "V; highest voltage command (amplifier limit)"),
    ParameterSpec(
        "actuation_gain",
        DEFAULT_ACTUATION_GAIN,
        "N/V^2; force per volt squared, maps the force command to a voltage, U = sqrt(f/gain)",
    ),
    ParameterSpec("max_dt", 0.1, "s; a longer gap between samples restarts the control law"),
    ParameterSpec(REALTIME_PRIORITY_PARAMETER, 0, REALTIME_PRIORITY_DESCRIPTION, read_only=True),
    ParameterSpec(STATS_FILE_PARAMETER, "", STATS_FILE_DESCRIPTION, read_only=True),
)


class ControllerNode(Node):
    """Answers every displacement sample with a voltage command and a controller state."""

    def __init__(self, law: ControlLaw, node_name: str | None = None) -> None:
        """Declare and validate the parameters, build the law; ValueError if they are bad."""
        super().__init__(node_name or f"{law.kind}_controller")
        self._law = law
        self._specs = (*COMMON_PARAMETERS, *law.parameters)
        values = declare_parameters(self, self._specs)
        self._check_common(values)
        self._voltage_map = self._make_voltage_map(values)
        self._controller = law.build(values, self._voltage_map)
        self._limits = self._input_limits(values)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._wait_for_reference = bool(self.get_parameter("use_sim_time").value)
        # on the wall clock, a starved subscriber may not have the last answers yet at exit
        self.acknowledge_on_exit = not self._wait_for_reference
        self._buffer = ReferenceBuffer()
        self._last_valid_reference: ReferenceSample | None = None
        self._pending: deque[Displacement] = deque()
        self._last_stamp: int | None = None  # newest displacement stamp answered, ns
        self._last_step_stamp: int | None = None  # stamp of the last controller step, ns
        self._last_command: VoltageCommand | None = None
        self._output = 0.0  # last output, N (held while inputs are rejected)
        self._rejected = 0
        self._stale_samples = 0  # older than the last one answered (or re-sent unanswered)
        self._commands_published = 0
        self._states_published = 0
        self._measurement_log = BurstLog(self.get_logger().warning)
        self._reference_log = BurstLog(self.get_logger().warning)
        self._law_log = BurstLog(self.get_logger().warning)

        self._command_pub = self.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, LOOP_QOS)
        self._state_pub = self.create_publisher(ControllerState, CONTROLLER_STATE_TOPIC, LOOP_QOS)
        self.create_subscription(Reference, REFERENCE_TOPIC, self._on_reference, REFERENCE_QOS)
        self.create_subscription(
            Displacement, DISPLACEMENT_TOPIC, self._on_displacement, LATEST_QOS
        )
        self.get_logger().info(
            f"{law.kind} controller up ("
            + ("lockstep: waits for the reference" if self._wait_for_reference else "wall clock")
            + "): "
            + ", ".join(f"{s.name}={values[s.name]}" for s in law.parameters)
        )

    # -- parameters -----------------------------------------------------------------------

    def _values(self, changes: Sequence[Parameter] = ()) -> dict[str, float | int | bool | str]:
        values = {spec.name: self.get_parameter(spec.name).value for spec in self._specs}
        values.update({p.name: p.value for p in changes if p.name in values})
        return values

    @staticmethod
    def _check_common(values: ParameterValues) -> None:
        for low, high in (
            ("measurement_min", "measurement_max"),
            ("reference_min", "reference_max"),
        ):
            lo, hi = float(values[low]), float(values[high])
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                msg = f"{low} must be below {high}, got [{lo}, {hi}]"
                raise ValueError(msg)
        if not float(values["max_dt"]) > 0.0:
            msg = f"max_dt must be positive, got {values['max_dt']}"
            raise ValueError(msg)

    @staticmethod
    def _input_limits(values: ParameterValues) -> dict[str, float]:
        # read on every sample: kept as plain floats, refreshed when the parameters change
        names = ("measurement_min", "measurement_max", "reference_min", "reference_max", "max_dt")
        return {name: float(values[name]) for name in names}

    @staticmethod
    def _make_voltage_map(values: ParameterValues) -> VoltageMap:
        return VoltageMap(
            actuation_gain=float(values["actuation_gain"]),
            min_voltage=float(values["min_voltage"]),
            max_voltage=float(values["max_voltage"]),
        )

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        values = self._values(changes)
        try:
            self._check_common(values)
            voltage_map = self._make_voltage_map(values)
            self._law.update(self._controller, values, voltage_map)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._voltage_map = voltage_map
        self._limits = self._input_limits(values)
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{p.name}={p.value}" for p in changes)
        )
        return SetParametersResult(successful=True)

    def _in_range(self, value: float, low: str, high: str) -> bool:
        return math.isfinite(value) and self._limits[low] <= value <= self._limits[high]

    def stats(self) -> dict[str, int]:
        """What the run published and rejected (the ``stats_file``'s content)."""
        return {
            "voltage_commands": self._commands_published,
            "states": self._states_published,
            "rejected_inputs": self._rejected,
            "refused_by_law": self._law_log.total,
            "stale_samples": self._stale_samples,
            "out_of_order_references": self._buffer.out_of_order,
        }

    def destroy_node(self) -> None:
        """Log (and write, with ``stats_file``) what the run did, then tear down."""
        stats = self.stats()
        self.get_logger().info(
            f"{self._law.kind} controller done: {stats['rejected_inputs']} rejected inputs, "
            f"{stats['refused_by_law']} refused by the law, {stats['stale_samples']} stale "
            f"samples, {stats['out_of_order_references']} out-of-order references; published "
            f"{stats['voltage_commands']} voltage commands, {stats['states']} states"
        )
        write_stats_file(self, str(self.get_parameter(STATS_FILE_PARAMETER).value), stats)
        super().destroy_node()

    # -- the loop ---------------------------------------------------------------------------

    def _on_reference(self, msg: Reference) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        sample = ReferenceSample(msg.position, msg.velocity, msg.acceleration)
        valid = self._in_range(msg.position, "reference_min", "reference_max") and all(
            math.isfinite(v) for v in (msg.velocity, msg.acceleration)
        )
        if valid:
            self._last_valid_reference = sample
            self._reference_log.good("references")
        else:
            self._reference_log.bad(
                f"rejected reference {msg.position!r} m at t={stamp * 1e-9:.6f} s "
                "(non-finite or outside [reference_min, reference_max]); holding the last valid one"
            )
            held = self._last_valid_reference
            sample = ReferenceSample(held.position if held else math.nan, 0.0, 0.0)
        self._buffer.add(stamp, sample, held=not valid)
        while self._pending and self._buffer.covers(self._stamp_of(self._pending[0])):
            self._answer(self._pending.popleft())

    @staticmethod
    def _stamp_of(msg: Displacement) -> int:
        return stamp_to_ns(msg.header.stamp)

    def _on_displacement(self, msg: Displacement) -> None:
        stamp = self._stamp_of(msg)
        if self._last_stamp is not None and stamp <= self._last_stamp:
            if stamp == self._last_stamp and self._last_command is not None:
                self._command_pub.publish(self._last_command)  # a re-sent sample: same answer
                self._commands_published += 1
            else:
                self._stale_samples += 1
            return
        if self._wait_for_reference and not self._buffer.covers(stamp):
            if not any(self._stamp_of(p) == stamp for p in self._pending):
                self._pending.append(msg)
            return
        self._answer(msg)

    def _answer(self, msg: Displacement) -> None:
        stamp = self._stamp_of(msg)
        if self._last_stamp is not None and stamp <= self._last_stamp:
            return
        status = ControllerState.INPUT_OK
        looked_up = self._buffer.at(stamp)
        if looked_up is None:
            # realtime only (lockstep waits): hold the received sample nearest in time
            status |= ControllerState.REFERENCE_MISSING
            nearest = self._buffer.nearest(stamp)
            reference = nearest.position if nearest is not None else math.nan
        else:
            reference = looked_up.sample.position
            if looked_up.held:
                status |= ControllerState.REFERENCE_REJECTED
        if math.isfinite(reference) and not self._in_range(
            reference, "reference_min", "reference_max"
        ):  # valid samples, but interpolated out of range (a huge velocity): hold instead
            status |= ControllerState.REFERENCE_REJECTED
            held = self._last_valid_reference
            reference = held.position if held is not None else math.nan
        measurement = msg.position
        if not self._in_range(measurement, "measurement_min", "measurement_max"):
            status |= ControllerState.MEASUREMENT_REJECTED
            self._measurement_log.bad(
                f"rejected displacement {measurement!r} m at t={stamp * 1e-9:.6f} s "
                "(non-finite or outside [measurement_min, measurement_max]); holding the output"
            )
        else:
            self._measurement_log.good("displacements")

        usable = math.isfinite(reference) and not status & ControllerState.MEASUREMENT_REJECTED
        dt = 0.0 if self._last_step_stamp is None else (stamp - self._last_step_stamp) * 1e-9
        max_dt = self._limits["max_dt"]
        if status & (ControllerState.MEASUREMENT_REJECTED | ControllerState.REFERENCE_REJECTED):
            self._rejected += 1
        if not usable:
            output = self._output
        elif self._last_step_stamp is None or dt > max_dt:
            # The first sample (or the first after a long gap) starts the law: no dt to step by.
            self._controller.reset()
            self._last_step_stamp = stamp
            output = self._output = 0.0
            dt = 0.0
        else:
            try:
                output = self._controller.step(reference, measurement, dt)
                self._law_log.good("the control law")
            except ValueError as error:  # e.g. a static inverse outside its model's domain
                self._law_log.bad(f"the control law refused its inputs ({error}); holding")
                output = math.nan
            if not math.isfinite(output):  # never pass a non-finite output on
                output = self._output
            self._output = output
            self._last_step_stamp = stamp
        voltage, clipped = self._voltage_map.voltage(output)

        command = VoltageCommand()
        command.header = msg.header
        command.voltage = voltage
        self._command_pub.publish(command)
        self._commands_published += 1
        self._last_command = command
        self._last_stamp = stamp
        self._buffer.discard_before(stamp)

        terms = self._controller.terms
        state = ControllerState()
        state.header = msg.header
        state.controller = self._law.kind
        state.reference = reference
        state.measurement = measurement
        state.error = reference - measurement
        state.output = output
        state.voltage = voltage
        state.dt = dt
        state.saturated = terms.saturated or clipped
        state.proxy_position = terms.proxy_position
        state.proxy_integral = terms.proxy_integral
        state.sliding_variable = terms.sliding_variable
        state.proxy_sliding_variable = terms.proxy_sliding_variable
        state.unsaturated_output = terms.unsaturated_output
        state.p_term = terms.p_term
        state.i_term = terms.i_term
        state.d_term = terms.d_term
        state.input_status = status
        state.rejected_inputs = self._rejected
        self._state_pub.publish(state)
        self._states_published += 1
