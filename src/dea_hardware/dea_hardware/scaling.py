"""Device codes to SI and back: the rig's DAC, amplifier, laser and ADC (ROS-free).

The paper's rig is the default: a 16-bit DAC (0-10 V) drives a Trek 10/10B-HS amplifier (gain
1000 V/V), so DAC code 0 is 0 V and full scale 10 kV across the DEA; a Keyence LK-H085 maps
-20..20 mm to -10..10 V, read by a 16-bit bipolar ADC in two's complement (0.61 um per code).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class RigScaling:
    """How codes on the wire relate to volts across the DEA and metres of displacement."""

    amplifier_gain: float = field(
        default=1000.0, metadata={"doc": "V across the DEA per V of amplifier input"}
    )
    dac_bits: int = field(default=16, metadata={"doc": "DAC resolution, bits (2-16)"})
    dac_min_volts: float = field(default=0.0, metadata={"doc": "V of amplifier input at code 0"})
    dac_max_volts: float = field(
        default=10.0, metadata={"doc": "V of amplifier input at the top DAC code"}
    )
    adc_bits: int = field(default=16, metadata={"doc": "ADC resolution, bits (2-16)"})
    adc_min_volts: float = field(
        default=-10.0, metadata={"doc": "V of sensor output at the lowest ADC code"}
    )
    adc_max_volts: float = field(
        default=10.0, metadata={"doc": "V of sensor output one code above the top ADC code"}
    )
    sensor_metres_per_volt: float = field(
        default=0.002,
        metadata={"doc": "m of displacement per V of sensor output (LK-H085: 2 mm/V)"},
    )
    sensor_offset: float = field(
        default=0.0, metadata={"doc": "m of displacement at 0 V of sensor output"}
    )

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
        for name in ("amplifier_gain", "sensor_metres_per_volt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value != 0.0):
                msg = f"{name} must be finite and non-zero, got {value}"
                raise ValueError(msg)
        if not math.isfinite(self.sensor_offset):
            msg = f"sensor_offset must be finite, got {self.sensor_offset}"
            raise ValueError(msg)

    @property
    def dac_top(self) -> int:
        """The highest DAC code."""
        return (1 << self.dac_bits) - 1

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
