"""Device codes to SI and back: the rig's DAC, amplifier, laser and ADC (ROS-free).

The paper's rig is the default: a 16-bit DAC (0-10 V) drives a Trek 10/10B-HS amplifier (gain
1000 V/V), so DAC code 0 is 0 V and full scale 10 kV across the DEA; a Keyence LK-H085 maps
-20..20 mm to -10..10 V, read by a 16-bit bipolar ADC in two's complement (0.61 um per code).

A scaling under which 0 V across the DEA is not a DAC code is refused: "disabled" and every
fault drive the DAC code of 0 V (:attr:`RigScaling.zero_code`), which is not code 0 on a
bipolar DAC (code 0 of a -10..10 V DAC is -10 kV with the paper's amplifier).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RigScaling:
    """How codes on the wire relate to volts across the DEA and metres of displacement.

    Each field is the driver's parameter ``scaling.<field>``, described (with its unit and
    range) in :data:`dea_hardware.settings.GROUP_PARAMETERS`.
    """

    amplifier_gain: float = 1000.0
    dac_bits: int = 16
    dac_min_volts: float = 0.0
    dac_max_volts: float = 10.0
    adc_bits: int = 16
    adc_min_volts: float = -10.0
    adc_max_volts: float = 10.0
    sensor_metres_per_volt: float = 0.002
    sensor_offset: float = 0.0

    def __post_init__(self) -> None:
        """Refuse scalings that cannot be inverted."""
        for name in ("dac_bits", "adc_bits"):
            bits = getattr(self, name)
            if not 2 <= bits <= 16:
                msg = f"{name} must be 2-16 (the wire carries 16 bits), got {bits}"
                raise ValueError(msg)
        for low, high in (("dac_min_volts", "dac_max_volts"), ("adc_min_volts", "adc_max_volts")):
            lo, hi = getattr(self, low), getattr(self, high)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                msg = f"{low} must be below {high}, got [{lo}, {hi}]"
                raise ValueError(msg)
        if not (math.isfinite(self.amplifier_gain) and self.amplifier_gain > 0.0):
            # a negative gain would turn the safety layer's limits upside down
            msg = f"amplifier_gain must be positive and finite, got {self.amplifier_gain}"
            raise ValueError(msg)
        if not self.dac_min_volts <= 0.0 <= self.dac_max_volts:
            msg = (
                f"0 V must be within the DAC's range for the output to be disabled, got "
                f"dac_min_volts {self.dac_min_volts} V to dac_max_volts {self.dac_max_volts} V "
                f"({self.dac_min_volts * self.amplifier_gain:g} to "
                f"{self.dac_max_volts * self.amplifier_gain:g} V across the DEA)"
            )
            raise ValueError(msg)
        gauge = self.sensor_metres_per_volt
        if not (math.isfinite(gauge) and gauge != 0.0):
            msg = f"sensor_metres_per_volt must be finite and non-zero, got {gauge}"
            raise ValueError(msg)
        if not math.isfinite(self.sensor_offset):
            msg = f"sensor_offset must be finite, got {self.sensor_offset}"
            raise ValueError(msg)

    @property
    def dac_top(self) -> int:
        """The highest DAC code."""
        return (1 << self.dac_bits) - 1

    @property
    def zero_code(self) -> int:
        """The DAC code of 0 V across the DEA: what "disabled" and a fault send.

        The highest code not above 0 V, as :meth:`dac_code` rounds every voltage: exactly 0 V
        where 0 V is a code (0 on the paper's 0-10 V DAC), else within one code below it.
        """
        return self.dac_code(0.0)

    @property
    def max_voltage(self) -> float:
        """V across the DEA at the top DAC code: the most any command can ask for."""
        return self.dac_voltage(self.dac_top)

    @property
    def adc_lowest(self) -> int:
        """The lowest ADC code (a rail)."""
        return -(1 << (self.adc_bits - 1))

    @property
    def adc_highest(self) -> int:
        """The highest ADC code (a rail)."""
        return (1 << (self.adc_bits - 1)) - 1

    @property
    def adc_volts_per_code(self) -> float:
        """V of sensor output per ADC code."""
        return (self.adc_max_volts - self.adc_min_volts) / (1 << self.adc_bits)

    def dac_code(self, voltage: float) -> int:
        """The highest DAC code not above ``voltage`` across the DEA (V), clamped to the range.

        Rounded down, so that quantisation never takes the output above a voltage limit.
        """
        amplifier_input = voltage / self.amplifier_gain
        span = self.dac_max_volts - self.dac_min_volts
        code = math.floor((amplifier_input - self.dac_min_volts) / span * self.dac_top)
        return min(max(code, 0), self.dac_top)

    def dac_voltage(self, code: int) -> float:
        """V across the DEA for a DAC code."""
        span = self.dac_max_volts - self.dac_min_volts
        return (self.dac_min_volts + code / self.dac_top * span) * self.amplifier_gain

    def position(self, adc_code: int) -> float:
        """Displacement (m) for an ADC code."""
        volts = self.adc_min_volts + (adc_code - self.adc_lowest) * self.adc_volts_per_code
        return volts * self.sensor_metres_per_volt + self.sensor_offset

    def adc_code(self, position: float) -> int:
        """The ADC code a displacement (m) reads as, clamped to the rails (for the emulator)."""
        if not math.isfinite(position):
            msg = f"position must be finite, got {position}"
            raise ValueError(msg)
        volts = (position - self.sensor_offset) / self.sensor_metres_per_volt
        code = math.floor((volts - self.adc_min_volts) / self.adc_volts_per_code) + self.adc_lowest
        return min(max(code, self.adc_lowest), self.adc_highest)

    def at_rail(self, adc_code: int) -> bool:
        """Whether a code is at either end of the ADC's range (the reading is saturated)."""
        return adc_code <= self.adc_lowest or adc_code >= self.adc_highest
