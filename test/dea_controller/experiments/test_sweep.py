"""The sweep's run errors say what happened (the runs themselves: test/system/test_sweep.py)."""

from __future__ import annotations

from dea_controller.experiments.sweep import exit_reason


def test_a_node_that_ran_to_its_end_during_a_wait_is_told_apart_from_one_that_failed() -> None:
    """Status 0 while the sweep waited names the wait (a plant that ended its run before a
    starved recorder had its parameters read as "exited with status 0"); status 2 is a
    refusal to start; any other status, or 0 outside a wait, is the status."""
    waiting = "the recorder has not got hardware_driver's parameters"
    assert exit_reason(0, waiting) == (
        "ended its run (status 0) before the sweep could go on: the recorder has not got "
        "hardware_driver's parameters"
    )
    assert exit_reason(2, waiting) == "refused to start"
    assert exit_reason(1, waiting) == "exited with status 1"
    assert exit_reason(-9) == "exited with status -9"
    assert exit_reason(0) == "exited with status 0"
