"""``ros2 run dea_controller pid_controller``: PID with output limits and anti-windup."""

from __future__ import annotations

from dea_controller.controller_node import ControllerNode, ParameterValues
from dea_controller.controllers.base import Controller
from dea_controller.controllers.pid import DEFAULT_PID_GAINS as DEFAULT_GAINS
from dea_controller.controllers.pid import OutputLimits, PidController, PidGains
from dea_controller.ros_io import ParameterSpec, run_node
from dea_controller.voltage_map import VoltageMap


class PidLaw:
    """Parameters ``kp``, ``ki``, ``kd`` (SI), ``anti_windup``, ``derivative_time_constant``.

    The output limits are not parameters of their own: they are the forces of the voltage
    limits (``min_voltage``, ``max_voltage``) under the voltage map, so anti-windup acts exactly
    where the amplifier saturates.
    """

    kind = "pid"
    parameters = (
        ParameterSpec("kp", DEFAULT_GAINS.kp, "N/m; proportional gain"),
        ParameterSpec("ki", DEFAULT_GAINS.ki, "N/(m s); integral gain"),
        ParameterSpec("kd", DEFAULT_GAINS.kd, "N s/m; derivative gain"),
        ParameterSpec(
            "anti_windup", True, "stop integrating into a saturated output", read_only=True
        ),
        ParameterSpec(
            "derivative_time_constant",
            0.0,
            "s; low-pass time constant of the D term, 0 = none",
            read_only=True,
        ),
    )

    @staticmethod
    def gains(values: ParameterValues) -> PidGains:
        """Gains from parameter values; ValueError if any is negative."""
        return PidGains(kp=float(values["kp"]), ki=float(values["ki"]), kd=float(values["kd"]))

    @staticmethod
    def limits(voltage_map: VoltageMap) -> OutputLimits:
        """The output interval the amplifier can deliver, N."""
        return OutputLimits(voltage_map.min_force, voltage_map.max_force)

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A PID controller with the parameter values."""
        return PidController(
            self.gains(values),
            self.limits(voltage_map),
            anti_windup=bool(values["anti_windup"]),
            derivative_time_constant=float(values["derivative_time_constant"]),
        )

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """New gains and limits for the running controller."""
        assert isinstance(controller, PidController)
        if (
            bool(values["anti_windup"]) != controller.anti_windup
            or float(values["derivative_time_constant"]) != controller.derivative_time_constant
        ):
            msg = "anti_windup and derivative_time_constant can only be set at start-up"
            raise ValueError(msg)
        gains, limits = self.gains(values), self.limits(voltage_map)
        controller.gains = gains
        controller.limits = limits


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``pid_controller`` executable."""
    return run_node(lambda: ControllerNode(PidLaw()), args)
