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
        ({"amplifier_gain": 0.0}, "amplifier_gain must be positive and finite"),
        ({"amplifier_gain": -1000.0}, "amplifier_gain must be positive and finite"),
        ({"sensor_metres_per_volt": 0.0}, "sensor_metres_per_volt must be finite and non-zero"),
        ({"sensor_offset": math.inf}, "sensor_offset must be finite"),
    ],
)
def test_bad_scaling_is_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RigScaling(**kwargs)  # type: ignore[arg-type]


def test_the_code_of_zero_volts_is_code_0_only_on_a_dac_that_starts_at_0_v() -> None:
    """The paper's 0-10 V DAC: code 0. A -10..10 V DAC: the middle code, within one code of
    0 V and not above it (as every voltage rounds), where code 0 is -10 kV."""
    assert RIG.zero_code == 0
    bipolar = RigScaling(dac_min_volts=-10.0, dac_max_volts=10.0)
    one_code = bipolar.dac_voltage(1) - bipolar.dac_voltage(0)
    assert bipolar.zero_code == 32767
    assert -one_code < bipolar.dac_voltage(bipolar.zero_code) <= 0.0
    assert bipolar.dac_voltage(0) == -10_000.0
    assert bipolar.dac_code(0.0) == bipolar.zero_code


def test_max_voltage_is_the_top_codes() -> None:
    assert RIG.max_voltage == pytest.approx(10_000.0)
    assert RigScaling(amplifier_gain=100.0).max_voltage == pytest.approx(1000.0)
