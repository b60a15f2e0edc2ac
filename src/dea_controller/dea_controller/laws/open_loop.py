"""Open-loop baseline (the paper's "None" row of Table 3): a static inverse, no feedback.

The command for x_d is the force that holds x_d at equilibrium under the quasi-static
voltage-displacement map of the actuator model, so the displacement matches the reference only
as slowly as creep allows and lags it by the rate-dependent hysteresis otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

from dea_controller.laws.base import CheckedController
from dea_controller.laws.catalogue import OPEN_LOOP


class OpenLoopController(CheckedController):
    """Feed-forward through a static inverse; the measurement is not used. No internal terms."""

    kind = OPEN_LOOP

    def __init__(self, static_inverse: Callable[[float], float]) -> None:
        """``static_inverse(x_d)`` returns the steady-state force (N) for position x_d (m)."""
        self.static_inverse = static_inverse

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def _step(self, reference: float, measurement: float, dt: float) -> float:
        """Return the static inverse of the reference, N."""
        return self.static_inverse(reference)
