"""When the actuator's end of the loop starts sampling and when its run ends."""

from __future__ import annotations

import pytest

from dea_interfaces.actuator_run import RUN_PARAMETERS, RunWindow

DEFAULTS = {spec.name: spec.default for spec in RUN_PARAMETERS}


def test_by_default_a_run_starts_at_once_and_never_ends() -> None:
    run = RunWindow.from_parameters(DEFAULTS)
    assert not run.held
    assert run.may_start(0, 0)
    assert not run.is_over(10**15)


def test_it_starts_once_the_readers_and_a_command_writer_are_matched_and_then_stays_started() -> (
    None
):
    run = RunWindow.from_parameters({**DEFAULTS, "wait_for_subscribers": 2})
    assert not run.may_start(1, 1)
    assert not run.may_start(2, 0)  # the commands could not reach the actuator yet
    assert run.held
    assert run.may_start(2, 1)
    assert not run.held
    assert run.may_start(0, 0)  # a reader leaving does not stop a started run


def test_the_duration_counts_from_the_first_sample() -> None:
    run = RunWindow.from_parameters({**DEFAULTS, "duration": 1.0})
    assert not run.is_over(5_000_000_000)  # the first sample
    assert not run.is_over(6_000_000_000)  # exactly 1 s of samples after it
    assert run.is_over(6_000_000_001)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"duration": -1.0}, "duration"),
        ({"duration": float("inf")}, "duration"),
        ({"wait_for_subscribers": -1}, "wait_for_subscribers"),
    ],
)
def test_bad_values_are_refused_with_the_reason(change: dict[str, object], reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        RunWindow.from_parameters({**DEFAULTS, **change})
