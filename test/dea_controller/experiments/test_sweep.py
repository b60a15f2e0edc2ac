"""The sweep's run errors say what happened (the runs themselves: test/system/test_sweep.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.experiments.sweep_run import Run, SweepOptions, exit_reason


def test_a_node_that_ran_to_its_end_during_a_wait_is_told_apart_from_one_that_failed() -> None:
    """Status 0 while the sweep waited names the wait (a plant may end its run before a
    starved recorder has its parameters, and "exited with status 0" alone would not say why
    the sweep stopped); status 2 is a refusal to start; any other status, or 0 outside a
    wait, is the status."""
    waiting = "the recorder has not got hardware_driver's parameters"
    assert exit_reason(0, waiting) == (
        "ended its run (status 0) before the sweep could go on: the recorder has not got "
        "hardware_driver's parameters"
    )
    assert exit_reason(2, waiting) == "refused to start"
    assert exit_reason(1, waiting) == "exited with status 1"
    assert exit_reason(-9) == "exited with status -9"
    assert exit_reason(0) == "exited with status 0"


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_a_runs_on_time_share_is_the_plants_own_count_on_the_wall_clock_only(
    tmp_path: Path, mode: str
) -> None:
    """On the wall clock the share is the plant's (or driver's) within_period from its stats
    file; in lockstep, where every sample waits for its answer, there is none; nor without a
    stats file, or with a non-finite share (a run without an answer)."""
    spec = RunSpec("pid", "sine", 1.0, 3.0, 1)
    run = Run(spec, tmp_path / "bag", tmp_path, 1, SweepOptions(mode=mode), {}, lambda _done: None)
    assert run.on_time() is None  # no stats file yet
    run.stats_file.write_text(json.dumps({"within_period": 0.9734}), encoding="utf-8")
    assert run.on_time() == (0.9734 if mode == "realtime" else None)
    run.stats_file.write_text('{"within_period": NaN}', encoding="utf-8")
    assert run.on_time() is None
