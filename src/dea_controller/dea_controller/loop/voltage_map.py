"""From the controllers' force command to the voltage the amplifier is asked for.

The electrostatic actuation force of a DEA goes as the square of the voltage (paper eq. 14:
F = U^2 (b x^2 + c x + d)). The controllers are model-free and output a force f; the only plant
knowledge used here is one constant, the actuation gain kappa = dF/d(U^2) near x = 0 (N/V^2,
Table 1's d = 0.626 mN/kV^2 = 6.26e-10 N/V^2 by default), so that

    U = sqrt(max(f, 0) / kappa), clipped to [min_voltage, max_voltage].

The square root undoes the U^2 of the actuator, so the loop sees a force actuator whose gain
changes only with position (the b x^2 + c x term), not with the operating voltage. A DEA cannot
pull: f <= 0 maps to 0 V (to min_voltage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dea_controller.laws.base import require_non_negative, require_positive
from dea_controller.laws.elementwise import BoolArray, FloatArray
from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE

DEFAULT_ACTUATION_GAIN = 6.26e-10  # N/V^2: Table 1's d = 0.626 mN/kV^2


@dataclass(frozen=True)
class VoltageMap:
    """Force (N) to voltage (V) through the U^2 actuation, with the amplifier's limits."""

    actuation_gain: float = DEFAULT_ACTUATION_GAIN  # kappa, N/V^2
    min_voltage: float = 0.0  # V
    max_voltage: float = DEFAULT_MAX_VOLTAGE  # V

    def __post_init__(self) -> None:
        """Refuse a non-positive gain or an empty voltage range."""
        require_positive("actuation_gain", self.actuation_gain)
        require_non_negative("min_voltage", self.min_voltage)
        require_positive("max_voltage", self.max_voltage)
        if not self.min_voltage < self.max_voltage:
            msg = (
                "min_voltage must be below max_voltage, got "
                f"[{self.min_voltage}, {self.max_voltage}] V"
            )
            raise ValueError(msg)

    @property
    def min_force(self) -> float:
        """The force at min_voltage (0 N at 0 V): the least the actuator can deliver, N."""
        return self.force(self.min_voltage)

    @property
    def max_force(self) -> float:
        """The force the amplifier can deliver at max_voltage, N."""
        return self.force(self.max_voltage)

    def force(self, voltage: float) -> float:
        """Force of ``voltage`` under the map, kappa U^2, N."""
        return self.actuation_gain * voltage * voltage

    def voltage(self, force: float) -> tuple[float, bool]:
        """Voltage for ``force`` and whether the limits clipped it. Never non-finite."""
        if not math.isfinite(force):
            return self.min_voltage, True
        wanted = math.sqrt(max(force, 0.0) / self.actuation_gain)
        clipped = min(max(wanted, self.min_voltage), self.max_voltage)
        return clipped, clipped != wanted

    def voltages(self, forces: FloatArray) -> tuple[FloatArray, BoolArray]:
        """:meth:`voltage` element-wise: the voltages (V) and where the limits clipped them."""
        finite = np.isfinite(forces)
        wanted = np.sqrt(np.maximum(np.where(finite, forces, 0.0), 0.0) / self.actuation_gain)
        clipped = np.minimum(np.maximum(wanted, self.min_voltage), self.max_voltage)
        return np.where(finite, clipped, self.min_voltage), ~finite | (clipped != wanted)
