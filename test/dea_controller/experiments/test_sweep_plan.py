"""The sweep's runs, their lengths, and the summary tables (ROS-free)."""

from __future__ import annotations

import pytest

from dea_controller.analysis.paper import PAPER_TABLE_3
from dea_controller.experiments.sweep_plan import (
    RunResult,
    RunSpec,
    default_duration,
    pbsmc_verdict,
    plan,
    recorded,
    summary_json,
    summary_markdown,
)


def test_default_sweep_is_table_3() -> None:
    """Three controllers at 0.1, 0.5, 1 and 4 Hz; each run has a measured whole period."""
    runs = plan()
    assert [(r.controller, r.frequency) for r in runs[:3]] == [
        ("open_loop", 0.1),
        ("pid", 0.1),
        ("pbsmc", 0.1),
    ]
    assert sorted({round(r.frequency, 6) for r in runs}) == [0.1, 0.5, 1.0, 4.0]
    assert all(r.paper() == PAPER_TABLE_3[r.controller][round(r.frequency, 6)] for r in runs)
    assert {round(r.frequency, 6): r.duration for r in runs} == {
        0.1: 20.0,
        0.5: 6.0,
        1.0: 3.0,
        4.0: 2.25,
    }


@pytest.mark.parametrize("period", [10.0, 2.0, 1.0, 0.25, 12.0, 1.2])
def test_default_duration_measures_at_least_one_period_and_two_seconds(period: float) -> None:
    duration = default_duration(period)
    measured = duration - period  # the first period is skipped
    assert measured >= period
    assert measured >= 2.0 - 1e-9
    assert round(duration / period, 9).is_integer()


def test_triangle_sweep_uses_the_papers_periods() -> None:
    runs = plan(["pbsmc"], "triangle")
    assert [r.period for r in runs] == [12.0, 1.2]
    assert runs[0].name == "pbsmc_triangle_0.0833333hz"
    assert runs[0].paper() == (6.08, 1.59)
    assert plan(["pid"], "triangle")[0].paper() is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"controllers": ["lqr"]}, "controllers must be"),
        ({"controllers": []}, "controllers must be"),
        ({"waveform": "square"}, "waveform must be"),
        ({"frequencies": [0.0]}, "frequencies must be positive"),
        ({"frequencies": [1.0], "duration": 1.5}, "no whole period after the first"),
        ({"duration": -1.0}, "duration must be positive"),
        ({"frequencies": [1.0, 1.0]}, "frequencies must differ"),
    ],
)
def test_bad_sweep_choices_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plan(**kwargs)  # type: ignore[arg-type]


def test_the_open_loops_former_name_plans_the_open_loop() -> None:
    runs = plan(["none", "pbsmc"], frequencies=[1.0])
    assert [r.controller for r in runs] == ["open_loop", "pbsmc"]
    assert runs[0].name == "open_loop_sine_1hz"


def result(controller: str, frequency: float, e_m: float | None, e_rms: float | None) -> RunResult:
    spec = RunSpec(controller, "sine", 1.0 / frequency, 3.0 / frequency)
    error = None if e_m is not None else "plant_sim exited with status 1"
    return RunResult(spec=spec, bag=f"bags/{spec.name}", e_m=e_m, e_rms=e_rms, error=error)


def test_summary_puts_ours_beside_the_paper_and_lists_failures() -> None:
    results = [result("pbsmc", 1.0, 0.38, 0.13), result("pid", 1.0, None, None)]
    text = summary_markdown(results, "Table 3")
    assert "| PBSMC (ours) | 0.38 / 0.13 |" in text
    assert "| PBSMC (paper) | 4.81 / 1.24 |" in text
    assert "| PID (ours) | failed |" in text
    assert "- pid_sine_1hz: plant_sim exited with status 1" in text
    data = summary_json(results, {"mode": "lockstep"})
    assert data["mode"] == "lockstep"
    assert data["runs"][0]["paper_e_m"] == 4.81
    assert data["runs"][1]["e_m"] is None


def test_pbsmc_verdict_compares_with_the_papers_pbsmc_row() -> None:
    assert "is at or below" in str(pbsmc_verdict([result("pbsmc", 1.0, 4.81, 1.24)]))
    assert "NOT" in str(pbsmc_verdict([result("pbsmc", 1.0, 4.82, 1.0)]))
    assert "NOT" in str(pbsmc_verdict([result("pbsmc", 4.0, None, None)]))
    assert pbsmc_verdict([result("pid", 1.0, 0.1, 0.1)]) is None


def test_recorded_compares_published_and_written_per_topic() -> None:
    """A bag short of messages is reported, by topic, in the line and in the summary."""
    complete = result("pbsmc", 1.0, 0.38, 0.13)
    complete.published = complete.written = {
        "/dea/displacement": 3001,
        "/dea/voltage_command": 3001,
        "/dea/controller_state": 3001,
        "/dea/reference": 301,
    }
    assert recorded(complete) == "the bag holds all 9304 messages published"
    short = result("pid", 1.0, 0.39, 0.14)
    short.published = {"/dea/displacement": 3001, "/dea/controller_state": 3001}
    short.written = {"/dea/displacement": 3001, "/dea/controller_state": 2989}
    assert recorded(short).startswith("the bag differs")
    assert "/dea/controller_state 12 missing" in recorded(short)
    assert "/dea/reference published count unknown" in recorded(short)
    assert "- pid_sine_1hz: the bag differs" in summary_markdown([complete, short], "T")
