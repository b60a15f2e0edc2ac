"""Open-loop baseline (the paper's "None" row of Table 3): a static inverse, no feedback.

The command for x_d is the force that holds x_d at equilibrium under the quasi-static
voltage-displacement map of the actuator model, so the displacement matches the reference only
as slowly as creep allows and lags it by the rate-dependent hysteresis otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

from dea_controller.laws.base import ControllerTerms, check_step_inputs
from dea_controller.laws.catalogue import OPEN_LOOP


class OpenLoopController:
    """Feed-forward through a static inverse; the measurement is not used."""

    kind = OPEN_LOOP

    def __init__(self, static_inverse: Callable[[float], float]) -> None:
        """``static_inverse(x_d)`` returns the steady-state force (N) for position x_d (m)."""
        self.static_inverse = static_inverse
        self._terms = ControllerTerms()

    def reset(self) -> None:
        """Stateless: nothing to forget."""
        self._terms = ControllerTerms()

    @property
    def terms(self) -> ControllerTerms:
        """No internal terms."""
        return self._terms

    def step(self, reference: float, measurement: float, dt: float) -> float:
        """Return the static inverse of the reference, N."""
        check_step_inputs(reference, measurement, dt)
        return self.static_inverse(reference)
