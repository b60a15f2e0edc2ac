"""A run's push, e-stop and sensor dropouts: when each is in force, and what is refused."""

from __future__ import annotations

import math

import pytest

from dea_plant_sim.disturbances import PARAMETERS, Disturbances


def test_nothing_is_disturbed_by_default() -> None:
    quiet = Disturbances()
    assert all(quiet.force_at(t / 10) == 0.0 for t in range(100))
    assert not any(quiet.silent_at(t / 10) for t in range(100))
    assert not any(quiet.stopped_at(t / 10) for t in range(100))
    assert quiet.event is None


def test_the_push_acts_over_its_half_open_interval() -> None:
    push = Disturbances(push_force=-3e-3, push_start=1.25, push_duration=0.5)
    assert push.force_at(1.2499) == 0.0
    assert push.force_at(1.25) == -3e-3
    assert push.force_at(1.7499) == -3e-3
    assert push.force_at(1.75) == 0.0


def test_the_e_stop_holds_over_its_half_open_interval_and_is_the_event() -> None:
    """The e-stop's interval is the run's event, before a push's."""
    estop = Disturbances(estop_start=1.25, estop_duration=0.5)
    assert [estop.stopped_at(t) for t in (1.2499, 1.25, 1.7499, 1.75)] == [
        False,
        True,
        True,
        False,
    ]
    assert estop.event == (1.25, 1.75)
    push = Disturbances(push_force=-3e-3, push_start=0.5, push_duration=0.25)
    assert push.event == (0.5, 0.75)
    # a plant's time is a float sum: 1250 steps of 1 ms fall short of 1.25, and still hold
    t = 0.0
    for _ in range(1250):
        t += 1e-3
    assert t < 1.25
    assert estop.stopped_at(t)
    assert Disturbances(push_force=1.0, push_start=1.25, push_duration=1.0).force_at(t) == 1.0
    both = Disturbances(push_force=-3e-3, push_duration=0.1, estop_start=1.0, estop_duration=0.5)
    assert both.event == (1.0, 1.5)


def test_the_sensor_is_silent_for_its_length_out_of_every_period_from_its_start() -> None:
    """20 ms of every 200 ms from 1 s, sampled at 1 kHz on float times: samples 1000-1019,
    1200-1219, ... silent, the edges decided the same way whatever the rounding of k / 1000."""
    silences = Disturbances(dropout_every=0.2, dropout_length=0.02, dropout_start=1.0)
    silent = [k for k in range(3000) if silences.silent_at(k / 1000.0)]
    expected = [k for k in range(1000, 3000) if (k - 1000) % 200 < 20]
    assert silent == expected


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"push_force": math.nan}, "push_force must be finite"),
        ({"push_duration": -1.0}, "push_duration must be finite and >= 0"),
        ({"estop_duration": math.nan}, "estop_duration must be finite and >= 0"),
        ({"dropout_start": math.inf}, "dropout_start must be finite"),
        ({"dropout_every": 0.01, "dropout_length": 0.01}, "dropout_length must be shorter"),
    ],
)
def test_a_disturbance_no_run_can_have_is_refused_with_its_name(
    kwargs: dict[str, float], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        Disturbances(**kwargs)


def test_the_node_parameters_are_the_fields_with_their_defaults() -> None:
    """plant_sim declares one parameter per field, defaulting to no disturbance."""
    assert [spec.name for spec in PARAMETERS] == list(Disturbances.__dataclass_fields__)
    assert Disturbances.from_parameters({s.name: s.default for s in PARAMETERS}) == Disturbances()
