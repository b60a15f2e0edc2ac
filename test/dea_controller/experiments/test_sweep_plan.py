"""The sweep's runs, their lengths, and the summary tables (ROS-free)."""

from __future__ import annotations

import pytest

from dea_controller.analysis.paper import PAPER_TABLE_3
from dea_controller.analysis.ringing import RING_THRESHOLD
from dea_controller.experiments.sweep_plan import (
    COUNTED_TOPICS,
    KEPT_TIME,
    RunResult,
    RunSpec,
    default_duration,
    kept_time,
    pbsmc_verdict,
    plan,
    recorded,
    repetition_markdown,
    repetition_rows,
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
        ({"repetitions": 0}, "repetitions must be at least 1"),
        ({"waveform": "step", "frequencies": [1.0]}, "a step has no frequency"),
        ({"waveform": "step", "duration": 0.0}, "duration must be positive"),
    ],
)
def test_bad_sweep_choices_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plan(**kwargs)  # type: ignore[arg-type]


def test_a_step_sweep_runs_each_controller_once_for_its_duration() -> None:
    """One run per controller, named without a frequency, 1.5 s unless given; repeated whole."""
    runs = plan(["pbsmc", "pid"], "step")
    assert [(r.controller, r.waveform, r.duration) for r in runs] == [
        ("pbsmc", "step", 1.5),
        ("pid", "step", 1.5),
    ]
    assert [r.name for r in runs] == ["pbsmc_step", "pid_step"]
    assert runs[0].paper() is None
    repeated = plan(["pid"], "step", duration=2.0, repetitions=2)
    assert [r.name for r in repeated] == ["pid_step_rep01", "pid_step_rep02"]
    assert all(r.duration == 2.0 for r in repeated)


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


def test_repetitions_run_the_whole_set_over_each_named_for_its_turn() -> None:
    """N repetitions: the set N times in turn (not each run N times in a row), distinct bag
    names; one repetition is the plain sweep, names unchanged."""
    once = plan(["pid", "pbsmc"], frequencies=[1.0, 4.0])
    runs = plan(["pid", "pbsmc"], frequencies=[1.0, 4.0], repetitions=3)
    assert len(runs) == 12
    assert [r.repetition for r in runs[:5]] == [1, 1, 1, 1, 2]
    assert [(r.controller, r.period) for r in runs[:4]] == [(r.controller, r.period) for r in once]
    assert runs[0].name == "pid_sine_1hz_rep01"
    assert len({r.name for r in runs}) == 12
    assert plan(["pid"], frequencies=[1.0], repetitions=1)[0].name == "pid_sine_1hz"


def repeated(
    controller: str,
    frequency: float,
    repetition: int,
    e_m: float | None,
    e_rms: float | None,
    ringing: float | None = 1.0,
    lost: int = 0,
    on_time: float | None = 0.995,
) -> RunResult:
    """A repetition's result; its bag short of ``lost`` displacement samples."""
    spec = RunSpec(controller, "sine", 1.0 / frequency, 3.0 / frequency, repetition)
    error = None if e_m is not None else "hardware_driver exited with status 1"
    published = dict.fromkeys(COUNTED_TOPICS, 1000)
    written = {**published, COUNTED_TOPICS[0]: 1000 - lost}
    return RunResult(
        spec=spec,
        bag=f"bags/{spec.name}",
        e_m=e_m,
        e_rms=e_rms,
        error=error,
        ringing=ringing,
        rings=None if ringing is None else ringing > RING_THRESHOLD,
        published=published,
        written=written,
        on_time=on_time,
    )


def test_repetitions_are_summarised_by_median_and_worst_against_lockstep() -> None:
    """Median and worst of the finished repetitions, the worst's ratio to lockstep (the larger
    of e_m's and e_rms's), the rings counted, runs with incomplete bags counted, failed runs
    counted apart; the verdicts."""
    results = [
        repeated("pbsmc", 1.0, 1, 0.70, 0.30),
        repeated("pbsmc", 1.0, 2, 0.60, 0.28, ringing=7.5),
        repeated("pbsmc", 1.0, 3, 1.20, 0.29, lost=12),
        repeated("pbsmc", 1.0, 4, None, None, ringing=None),
        repeated("pid", 1.0, 1, 0.40, 0.14),
    ]
    lockstep = [result("pbsmc", 1.0, 0.64, 0.27), result("pid", 1.0, 0.39, 0.14)]
    lockstep[0].ringing = 0.5
    rows = repetition_rows(results, lockstep)
    assert [(r.controller, r.frequency) for r in rows] == [("pid", 1.0), ("pbsmc", 1.0)]
    pbsmc = rows[1]
    assert (pbsmc.runs, pbsmc.failed, pbsmc.incomplete, pbsmc.rang) == (3, 1, 1, 1)
    assert (pbsmc.median_e_m, pbsmc.median_e_rms) == (0.70, 0.29)
    assert (pbsmc.worst_e_m, pbsmc.worst_e_rms) == (1.20, 0.30)
    assert pbsmc.worst_ratio == pytest.approx(1.20 / 0.64)
    assert (pbsmc.worst_ringing, pbsmc.lockstep_ringing) == (7.5, 0.5)
    assert rows[0].worst_ratio == pytest.approx(0.40 / 0.39)
    text = repetition_markdown(rows, "repeated")
    assert (
        "| PBSMC | 1 | 3 (1 incomplete, +1 failed) | 0.70 / 0.29 | 1.20 / 0.30 | 0.64 / 0.27 "
        "| 1.88 |" in text
    )
    assert "NOT met at pbsmc 1 Hz (x1.88)" in text
    assert "Closed-loop runs that rang: 1 of 4." in text
    assert rows[0].as_dict()["worst_ratio"] == pytest.approx(0.40 / 0.39)
    calm = repetition_rows(results[:2], lockstep)
    assert "met wherever measured" in repetition_markdown(calm, "repeated")
    assert repetition_rows(results[:1])[0].worst_ratio is None  # no lockstep run to compare


def test_the_runs_that_kept_time_are_counted_and_their_worst_is_set_against_lockstep() -> None:
    """A repetition kept time if its loop answered KEPT_TIME of its samples within a period;
    the lowest share is shown, and the worst of the runs that kept time gets its own ratio to
    lockstep, so that a late machine's runs do not stand for the law; a run without a share
    (no stats file) did not keep time."""
    results = [
        repeated("pbsmc", 1.0, 1, 0.70, 0.30, on_time=0.996),
        repeated("pbsmc", 1.0, 2, 0.90, 0.28, on_time=KEPT_TIME),
        repeated("pbsmc", 1.0, 3, 40.0, 9.0, on_time=0.41),
        repeated("pbsmc", 1.0, 4, 50.0, 9.5, on_time=None),
        repeated("pid", 1.0, 1, 30.0, 4.0, on_time=0.52),
    ]
    assert [kept_time(r) for r in results] == [True, True, False, False, False]
    lockstep = [result("pbsmc", 1.0, 0.64, 0.27), result("pid", 1.0, 0.39, 0.14)]
    pid, pbsmc = repetition_rows(results, lockstep)
    assert (pbsmc.kept, pbsmc.worst_on_time) == (2, 0.41)
    assert (pbsmc.kept_worst_e_m, pbsmc.kept_worst_e_rms) == (0.90, 0.30)
    assert pbsmc.kept_worst_ratio == pytest.approx(0.90 / 0.64)
    assert pbsmc.worst_ratio == pytest.approx(50.0 / 0.64)
    assert (pid.kept, pid.kept_worst_ratio) == (0, None)
    assert pbsmc.as_dict()["kept_worst_ratio"] == pytest.approx(0.90 / 0.64)
    text = repetition_markdown([pid, pbsmc], "repeated")
    assert "| 41.0% | 2 of 4 | 1.41 |" in text
    assert "| 52.0% | 0 of 1 | — |" in text
    assert "NOT met at pid 1 Hz (x76.92), pbsmc 1 Hz (x78.12)" in text
    assert (
        "Of the runs that kept time (2 of 5 closed-loop runs), the worst within 1.5x "
        "lockstep: met wherever one kept time." in text
    )
    late = repetition_markdown(repetition_rows(results[2:], lockstep), "repeated")
    assert "(0 of 3 closed-loop runs), the worst within 1.5x lockstep: no run kept time." in late
