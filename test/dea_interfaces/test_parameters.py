"""The declaration of a parameter (ROS-free): its range, the check of a value, its reason."""

from __future__ import annotations

import math

import pytest

from dea_interfaces.parameters import (
    ANY,
    INT64_MAX,
    INT64_MIN,
    NON_NEGATIVE,
    POSITIVE,
    Choices,
    ParameterSpec,
    Range,
    validate,
)

RATE = ParameterSpec(
    "sample_rate", 1000.0, "samples per second", unit="Hz", allowed=Range(0.0, 1e5, low_open=True)
)


def test_a_value_outside_the_range_is_refused_naming_parameter_range_and_unit() -> None:
    with pytest.raises(
        ValueError, match=r"^plant_sim: sample_rate must be in \(0, 100000\] Hz, got -5.0$"
    ):
        validate(RATE, -5.0, "plant_sim")


@pytest.mark.parametrize("value", [1e-9, 1000.0, 1e5])
def test_a_value_inside_the_range_passes_its_closed_end_included(value: float) -> None:
    validate(RATE, value)


@pytest.mark.parametrize("value", [0.0, 1e5 + 1.0])
def test_an_open_end_and_beyond_the_closed_end_are_refused(value: float) -> None:
    with pytest.raises(ValueError, match="sample_rate must be in"):
        validate(RATE, value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_non_finite_float_is_refused_even_where_the_range_has_no_end(value: float) -> None:
    spec = ParameterSpec("push_force", 0.0, "a push", unit="N", allowed=ANY)
    with pytest.raises(ValueError, match="push_force must be finite"):
        validate(spec, value)


def test_a_half_open_range_reads_as_an_inequality() -> None:
    kp = ParameterSpec("kp", 1.0, "gain", unit="N/m", allowed=POSITIVE)
    with pytest.raises(ValueError, match=r"^kp must be > 0 N/m, got 0.0$"):
        validate(kp, 0.0)
    ki = ParameterSpec("ki", 1.0, "gain", unit="N/(m s)", allowed=NON_NEGATIVE)
    validate(ki, 0.0)
    with pytest.raises(ValueError, match=r"^ki must be >= 0 N/\(m s\), got -1.0$"):
        validate(ki, -1.0)


def test_a_value_of_another_type_is_refused_an_int_for_a_float_with_the_hint() -> None:
    with pytest.raises(ValueError, match=r"sample_rate must be a float \(write a float"):
        validate(RATE, 1000)
    flag = ParameterSpec("autostart", True, "start")
    with pytest.raises(ValueError, match="autostart must be a bool, got 1"):
        validate(flag, 1)
    count = ParameterSpec("skip", 1, "periods", allowed=NON_NEGATIVE)
    with pytest.raises(ValueError, match="skip must be an int, got True"):
        validate(count, True)


def test_a_string_outside_its_choices_is_refused_naming_them() -> None:
    mode = ParameterSpec("mode", "realtime", "timing", allowed=Choices(("realtime", "lockstep")))
    validate(mode, "lockstep")
    with pytest.raises(ValueError, match=r"^mode must be one of realtime, lockstep, got 'fast'$"):
        validate(mode, "fast")


def test_a_declaration_whose_default_is_outside_its_range_is_refused() -> None:
    with pytest.raises(ValueError, match="kp must be > 0"):
        ParameterSpec("kp", 0.0, "gain", allowed=POSITIVE)


def test_a_range_on_a_string_or_choices_on_a_number_are_refused() -> None:
    with pytest.raises(TypeError, match="a range is for a number"):
        ParameterSpec("frame_id", "x", "frame", allowed=ANY)
    with pytest.raises(TypeError, match="choices are for a string"):
        ParameterSpec("port", 1, "port", allowed=Choices(("1",)))
    with pytest.raises(ValueError, match="low end must not be above its high end"):
        Range(2, 1)


def test_the_nearest_inclusive_range_keeps_a_float_open_end_and_makes_an_int_exact() -> None:
    assert POSITIVE.inclusive_bounds(integer=False) == (0.0, math.inf)
    assert POSITIVE.inclusive_bounds(integer=True) == (1, INT64_MAX)
    assert Range(0, 19).inclusive_bounds(integer=True) == (0, 19)
    assert Range(None, 5, high_open=True).inclusive_bounds(integer=True) == (INT64_MIN, 4)
    assert ANY.inclusive_bounds(integer=False) == (-math.inf, math.inf)


def test_the_description_as_ros_shows_it_opens_with_the_unit_and_the_constraint_has_it() -> None:
    assert RATE.full_description == "Hz; samples per second"
    assert RATE.constraint == "(0, 100000] Hz"
    assert ParameterSpec("frame_id", "x", "frame").full_description == "frame"
    assert ParameterSpec("frame_id", "x", "frame").constraint == ""
