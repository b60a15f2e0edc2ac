"""plant_sim's parameters, checked without starting ROS."""

from __future__ import annotations

import pytest

from dea_plant_sim.plant_sim_settings import PARAMETERS, PlantSimSettings, make_plant

DEFAULTS = {spec.name: spec.default for spec in PARAMETERS}


def test_the_defaults_sample_at_1_khz_on_the_wall_clock_with_clock_every_10_samples() -> None:
    settings = PlantSimSettings.from_parameters(DEFAULTS, use_sim_time=False)
    assert settings.mode == "realtime"
    assert settings.period_ns == 1_000_000
    assert settings.clock_every == 10
    assert make_plant(DEFAULTS).max_voltage == 4000.0


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"mode": "fast"}, "mode must be one of"),
        ({"sample_rate": 0.0}, "sample_rate must be in"),
        ({"clock_period": -1.0}, "clock_period must be >= 0"),
        ({"resend_period": float("nan")}, "resend_period must be finite"),
        ({"command_timeout": 0.0}, "command_timeout must be > 0 s"),
        ({"command_max_age": 0.5}, "command_max_age"),
    ],
)
def test_a_bad_value_is_refused_with_the_reason(change: dict[str, object], reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        PlantSimSettings.from_parameters({**DEFAULTS, **change}, use_sim_time=False)


def test_realtime_on_sim_time_is_refused() -> None:
    with pytest.raises(ValueError, match="use_sim_time must be false"):
        PlantSimSettings.from_parameters(DEFAULTS, use_sim_time=True)


def test_every_parameter_is_read_only_and_named_once() -> None:
    names = [spec.name for spec in PARAMETERS]
    assert len(names) == len(set(names))
    assert all(spec.read_only for spec in PARAMETERS)
