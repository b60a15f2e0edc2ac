"""The node adapter shared by the PBSMC, PID and open-loop controllers.

Each ``dea/displacement`` sample is answered with one ``dea/voltage_command`` and one
``dea/controller_state`` carrying the sample's stamp, computed against the reference at that
stamp (from ``dea/reference``, published ahead of time and buffered). The control law itself is
a ROS-free object (:mod:`dea_controller.laws`); a :class:`ControllerBuilder` says which
parameters it has and how to build and update it.

A sample flagged ``output_stopped`` (the amplifier's output latched at 0 V: the driver's
e-stop or a latched fault) is answered with 0 N and does not step the law; the first sample
after the release restarts it (:class:`~dea_controller.loop.answer.SampleAnswerer`).

Timing: the controller measures dt from the displacement stamps. With ``use_sim_time`` (the
lockstep mode) a sample whose reference has not arrived yet waits for it, so a run is
deterministic; on the wall clock the last reference is held instead and the state says so.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import fields

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from dea_controller.laws.base import ControllerTerms
from dea_controller.loop.answer import Answer, InputLimits, SampleAnswerer
from dea_controller.loop.law_builders import ControllerBuilder, ParameterValues
from dea_controller.loop.reference import ReferenceSample
from dea_controller.loop.voltage_map import DEFAULT_ACTUATION_GAIN, VoltageMap
from dea_interfaces.contract import (
    CONTROLLER_STATE_TOPIC,
    DEFAULT_MAX_VOLTAGE,
    DISPLACEMENT_TOPIC,
    REFERENCE_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    stamp_to_ns,
)
from dea_interfaces.msg import ControllerState, Displacement, Reference, VoltageCommand
from dea_interfaces.node_runtime import declare_parameters, refuse_invalid, write_stats_file
from dea_interfaces.parameters import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    REALTIME_PRIORITY,
    STATS_FILE,
    ParameterSpec,
    Range,
)
from dea_interfaces.qos import LATEST_QOS, LOOP_QOS, REFERENCE_QOS

_LIMITS = InputLimits()  # the defaults
# the law's internal terms, each a ControllerState field of the same name (saturated is the
# answer's: the voltage limits count too)
TERM_FIELDS = tuple(f.name for f in fields(ControllerTerms) if f.name != "saturated")
# s: the reference generator publishes 0.5 s ahead by default, and the sweep 1 s past a
# lockstep run's end; a loop's delay is milliseconds
MAX_REFERENCE_LEAD = 0.1
COMMON_PARAMETERS = (
    ParameterSpec(
        "measurement_min",
        _LIMITS.measurement_min,
        "displacements below are rejected (sensor range)",
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec(
        "measurement_max",
        _LIMITS.measurement_max,
        "displacements above are rejected (sensor range; above measurement_min)",
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec(
        "reference_min",
        _LIMITS.reference_min,
        "references below are rejected",
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec(
        "reference_max",
        _LIMITS.reference_max,
        "references above are rejected (above reference_min)",
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec("min_voltage", 0.0, "lowest voltage command", unit="V", allowed=NON_NEGATIVE),
    ParameterSpec(
        "max_voltage",
        DEFAULT_MAX_VOLTAGE,
        "highest voltage command (amplifier limit; above min_voltage)",
        unit="V",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "actuation_gain",
        DEFAULT_ACTUATION_GAIN,
        "force per volt squared, maps the force command to a voltage, U = sqrt(f/gain)",
        unit="N/V^2",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "max_dt",
        _LIMITS.max_dt,
        "a longer gap between samples restarts the control law",
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "reference_lead",
        0.0,
        "the law gets the reference this long after each sample's stamp, to make up for the "
        "loop's delay",
        unit="s",
        allowed=Range(0.0, MAX_REFERENCE_LEAD),
    ),
    REALTIME_PRIORITY,
    STATS_FILE,
)


class ControllerNode(Node):
    """Answers every displacement sample with a voltage command and a controller state."""

    def __init__(self, law: ControllerBuilder, node_name: str | None = None) -> None:
        """Declare and validate the parameters, build the law; ValueError if they are bad."""
        super().__init__(node_name or f"{law.kind}_controller")
        self._law = law
        self._specs = (*COMMON_PARAMETERS, *law.parameters)
        self._names = frozenset(spec.name for spec in self._specs)
        values = declare_parameters(self, self._specs)
        limits = self._input_limits(values)
        voltage_map = self._make_voltage_map(values)
        self._answerer = SampleAnswerer(
            law.build(values, voltage_map), voltage_map, limits, self.get_logger().warning
        )
        self._answerer.reference_lead_ns = self._reference_lead_ns(values)
        for caveat in law.caveats(values, voltage_map):
            self.get_logger().warning(caveat)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._wait_for_reference = bool(self.get_parameter("use_sim_time").value)
        # on the wall clock, a starved subscriber may not have the last answers yet at exit
        self.acknowledge_on_exit = not self._wait_for_reference
        self._pending: deque[Displacement] = deque()
        self._last_command: VoltageCommand | None = None
        self._stale_samples = 0  # older than the last one answered (or re-sent unanswered)
        self._commands_published = 0
        self._states_published = 0

        self._command = VoltageCommand()
        self._state_msg = ControllerState(controller=law.kind)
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
    def _input_limits(values: ParameterValues) -> InputLimits:
        return InputLimits(
            **{name: float(values[name]) for name in InputLimits.__dataclass_fields__}
        )

    @staticmethod
    def _make_voltage_map(values: ParameterValues) -> VoltageMap:
        return VoltageMap(
            actuation_gain=float(values["actuation_gain"]),
            min_voltage=float(values["min_voltage"]),
            max_voltage=float(values["max_voltage"]),
        )

    @staticmethod
    def _reference_lead_ns(values: ParameterValues) -> int:
        return round(float(values["reference_lead"]) * 1e9)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """As rclpy's, but a value the declaration does not allow is refused with its reason.

        ``ros2 param set`` comes this way; rclpy's own check of the descriptor's range, which
        comes first otherwise, would refuse a value outside it in its own words.
        """
        refusal = refuse_invalid(self, self._specs, parameter_list)
        return refusal or super().set_parameters_atomically(parameter_list)

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        if not any(p.name in self._names for p in changes):
            return SetParametersResult(successful=True)  # another's (a declaration, run_node's)
        refusal = refuse_invalid(self, self._specs, changes)
        if refusal is not None:
            return refusal
        values = self._values(changes)
        try:
            limits = self._input_limits(values)
            voltage_map = self._make_voltage_map(values)
            lead_ns = self._reference_lead_ns(values)
            self._law.update(self._answerer.controller, values, voltage_map)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._answerer.voltage_map = voltage_map
        self._answerer.limits = limits
        self._answerer.reference_lead_ns = lead_ns
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{p.name}={p.value}" for p in changes)
        )
        for caveat in self._law.caveats(values, voltage_map):
            self.get_logger().warning(caveat)
        return SetParametersResult(successful=True)

    def stats(self) -> dict[str, int]:
        """What the run published and rejected (the ``stats_file``'s content)."""
        return {
            "voltage_commands": self._commands_published,
            "states": self._states_published,
            "rejected_inputs": self._answerer.rejected,
            "refused_by_law": self._answerer.law_log.total,
            "stale_samples": self._stale_samples,
            "out_of_order_references": self._answerer.references.out_of_order,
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
        write_stats_file(self, stats)
        super().destroy_node()

    # -- the loop ---------------------------------------------------------------------------

    def _on_reference(self, msg: Reference) -> None:
        sample = ReferenceSample(msg.position, msg.velocity, msg.acceleration)
        self._answerer.add_reference(stamp_to_ns(msg.header.stamp), sample)
        while self._pending and self._answerer.has_reference_for(self._stamp_of(self._pending[0])):
            self._answer(self._pending.popleft())

    @staticmethod
    def _stamp_of(msg: Displacement) -> int:
        return stamp_to_ns(msg.header.stamp)

    def _on_displacement(self, msg: Displacement) -> None:
        stamp = self._stamp_of(msg)
        if not self._answerer.is_new(stamp):
            if stamp == self._answerer.last_stamp and self._last_command is not None:
                self._command_pub.publish(self._last_command)  # a re-sent sample: same answer
                self._commands_published += 1
            else:
                self._stale_samples += 1
            return
        if self._wait_for_reference and not self._answerer.has_reference_for(stamp):
            if not any(self._stamp_of(p) == stamp for p in self._pending):
                self._pending.append(msg)
            return
        self._answer(msg)

    def _answer(self, msg: Displacement) -> None:
        answer = self._answerer.answer(
            self._stamp_of(msg), msg.position, output_stopped=msg.output_stopped
        )
        if answer is None:
            return
        # One command and one state message, refilled for every answer: publish() serializes
        # at once, and building a message costs more than filling it (the command goes out
        # first: it is the loop's critical path)
        command = self._command
        command.header = msg.header
        command.voltage = answer.voltage
        self._command_pub.publish(command)
        self._commands_published += 1
        self._last_command = command
        self._state_pub.publish(self._fill_state(msg, answer))
        self._states_published += 1

    def _fill_state(self, msg: Displacement, answer: Answer) -> ControllerState:
        terms = answer.terms
        state = self._state_msg
        state.header = msg.header
        state.reference = answer.reference
        state.measurement = answer.measurement
        state.error = answer.reference - answer.measurement
        state.output = answer.output
        state.voltage = answer.voltage
        state.dt = answer.dt
        state.saturated = answer.saturated
        for name in TERM_FIELDS:
            setattr(state, name, getattr(terms, name))
        state.input_status = int(answer.status)
        state.rejected_inputs = self._answerer.rejected
        return state
