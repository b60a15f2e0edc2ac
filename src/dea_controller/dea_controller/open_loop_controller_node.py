"""``ros2 run dea_controller open_loop_controller``: the paper's "None" baseline as a node.

The command is the static inverse of the quasi-static voltage-displacement map of the model of
eq. (15): at equilibrium k x = U^2 (b x^2 + c x + d), so U = sqrt(k x_d / (b x_d^2 + c x_d + d)).
The four parameters have the names and units of ``plant_sim``'s (the paper's Table 1), so one
parameter file can configure both.
"""

from __future__ import annotations

from dea_controller.controller_node import ControllerNode, ParameterValues
from dea_controller.controllers.base import Controller
from dea_controller.controllers.open_loop import OpenLoopController
from dea_controller.ros_io import ParameterSpec, run_node
from dea_controller.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams, quasi_static_voltage

_TABLE_1 = DeaModelParams()


class OpenLoopLaw:
    """Parameters ``k`` (N/m), ``b``, ``c``, ``d`` (the paper's units, Table 1 defaults)."""

    kind = "open_loop"
    parameters = (
        ParameterSpec("k", _TABLE_1.k, "N/m; static stiffness k of eq. (15)"),
        ParameterSpec("b", _TABLE_1.b, "mN/(kV^2 mm^2); b of eq. (14)"),
        ParameterSpec("c", _TABLE_1.c, "mN/(kV^2 mm); c of eq. (14)"),
        ParameterSpec("d", _TABLE_1.d, "mN/kV^2; d of eq. (14)"),
    )

    @staticmethod
    def _model(values: ParameterValues) -> DeaModelParams:
        model = DeaModelParams(
            k=float(values["k"]), b=float(values["b"]), c=float(values["c"]), d=float(values["d"])
        )
        model.validate()
        return model

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """The static inverse of the model with the parameter values."""
        model = self._model(values).to_si()
        return OpenLoopController(
            lambda position: voltage_map.force(quasi_static_voltage(position, model))
        )

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """Replace the static inverse of the running controller."""
        assert isinstance(controller, OpenLoopController)
        model = self._model(values).to_si()
        controller.static_inverse = lambda position: voltage_map.force(
            quasi_static_voltage(position, model)
        )


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``open_loop_controller`` executable."""
    return run_node(lambda: ControllerNode(OpenLoopLaw()), args)
