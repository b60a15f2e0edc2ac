"""``ros2 run dea_controller pbsmc_controller``: the paper's PBSMC (eqs. 1-13) as a node."""

from __future__ import annotations

from dea_controller.controller_node import ControllerNode, ParameterValues
from dea_controller.controllers.base import Controller
from dea_controller.controllers.pbsmc import DEFAULT_PBSMC_GAINS as DEFAULT_GAINS
from dea_controller.controllers.pbsmc import PbsmcController, PbsmcGains
from dea_controller.ros_io import ParameterSpec, run_node
from dea_controller.voltage_map import VoltageMap


class PbsmcLaw:
    """Parameters ``lambda_`` (s), ``force_bound`` (N), ``kp``, ``ki``, ``kd`` (SI)."""

    kind = "pbsmc"
    parameters = (
        ParameterSpec(
            "lambda_", DEFAULT_GAINS.lambda_, "s; lambda, sliding-manifold time constant"
        ),
        ParameterSpec("force_bound", DEFAULT_GAINS.force_bound, "N; F, bound of the output |f|"),
        ParameterSpec("kp", DEFAULT_GAINS.kp, "N/m; proportional gain of the proxy coupling"),
        ParameterSpec("ki", DEFAULT_GAINS.ki, "N/(m s); integral gain of the proxy coupling"),
        ParameterSpec("kd", DEFAULT_GAINS.kd, "N s/m; derivative gain of the proxy coupling"),
    )

    @staticmethod
    def gains(values: ParameterValues) -> PbsmcGains:
        """Gains from parameter values; ValueError if any is not positive."""
        return PbsmcGains(
            lambda_=float(values["lambda_"]),
            force_bound=float(values["force_bound"]),
            kp=float(values["kp"]),
            ki=float(values["ki"]),
            kd=float(values["kd"]),
        )

    @staticmethod
    def lower_bound(gains: PbsmcGains, voltage_map: VoltageMap) -> float:
        """The force of min_voltage (0 N at 0 V): the proxy is told the actuator cannot pull."""
        return max(-gains.force_bound, voltage_map.min_force)

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A PBSMC controller with the parameter values."""
        gains = self.gains(values)
        return PbsmcController(gains, lower_bound=self.lower_bound(gains, voltage_map))

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """New gains for the running controller."""
        assert isinstance(controller, PbsmcController)
        gains = self.gains(values)
        controller.set_gains(gains, lower_bound=self.lower_bound(gains, voltage_map))


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``pbsmc_controller`` executable."""
    return run_node(lambda: ControllerNode(PbsmcLaw()), args)
