"""The open-loop baseline: a static inverse of the quasi-static map, no feedback."""

from __future__ import annotations

import pytest

from dea_controller.laws import OpenLoopController
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams, quasi_static_displacement, quasi_static_voltage


def test_command_holds_the_reference_at_equilibrium() -> None:
    """The voltage for x_d gives, at steady state, exactly x_d (the inverse is exact)."""
    model = DeaModelParams().to_si()
    vmap = VoltageMap()
    controller = OpenLoopController(lambda x: vmap.force(quasi_static_voltage(x, model)))
    for x_d in (0.02e-3, 0.1e-3, 0.25e-3):
        voltage, clipped = vmap.voltage(controller.step(x_d, 0.0, 1e-3))
        assert not clipped
        assert quasi_static_displacement(voltage, model) == pytest.approx(x_d, rel=1e-9)


def test_measurement_is_ignored() -> None:
    """Open loop: the measured position does not change the command."""
    controller = OpenLoopController(lambda x: 2.0 * x)
    assert controller.step(1.0, 0.0, 1e-3) == controller.step(1.0, 123.0, 1e-3) == 2.0
