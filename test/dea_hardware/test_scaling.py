"""Codes to SI and back on the paper's rig: DAC to kV, ADC to mm, rails."""

from __future__ import annotations

import math

import pytest

from dea_hardware.scaling import RigScaling

RIG = RigScaling()


def test_the_papers_rig() -> None:
    """4 kV is 4 V into the Trek amplifier; one ADC code is 0.61 um; +-20 mm are the rails."""
    assert RIG.dac_code(0.0) == 0
    assert RIG.dac_code(4000.0) == round(0.4 * 65535)
    assert RIG.dac_voltage(RIG.dac_code(4000.0)) == pytest.approx(4000.0, abs=0.1)
    assert RIG.position(1) - RIG.position(0) == pytest.approx(40e-3 / 65536)
    assert RIG.position(0) == pytest.approx(0.0)
    assert RIG.position(RIG.adc_lowest) == pytest.approx(-0.02)
    assert RIG.at_rail(RIG.adc_code(0.02))
    assert RIG.at_rail(RIG.adc_code(-0.5))
    assert not RIG.at_rail(RIG.adc_code(1.5e-4))


@pytest.mark.parametrize("position", [-0.0199, -1e-4, 0.0, 1.5e-4, 0.0199])
def test_adc_round_trip_is_within_one_code(position: float) -> None:
    assert abs(RIG.position(RIG.adc_code(position)) - position) <= RIG.adc_volts_per_code * 0.002


@pytest.mark.parametrize("voltage", [-100.0, 0.0, 1234.5, 4000.0, 1e7])
def test_dac_codes_stay_in_range(voltage: float) -> None:
    assert 0 <= RIG.dac_code(voltage) <= RIG.dac_top


def test_non_finite_position_is_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        RIG.adc_code(math.nan)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dac_bits": 24}, "dac_bits must be 2-16"),
        ({"adc_min_volts": 10.0}, "adc_min_volts must be below"),
        ({"amplifier_gain": 0.0}, "amplifier_gain must be finite and non-zero"),
        ({"sensor_offset": math.inf}, "sensor_offset must be finite"),
    ],
)
def test_bad_scaling_is_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RigScaling(**kwargs)  # type: ignore[arg-type]
