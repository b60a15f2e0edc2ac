"""The gain search: one procedure for both laws, tuned on training cases and scored on held-out
ones it never saw; it improves a deliberately poor start with a small budget, writes the gains
for the node, and refuses what it cannot tune."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from dea_controller.experiments import tuning, tuning_cases, tuning_cost
from dea_controller.experiments.tuning import main
from dea_controller.experiments.tuning_cases import (
    VOLTAGE_MAP,
    held_out_cases,
    perturbed_plant,
    training_cases,
    weak_plant,
    with_seeds,
)
from dea_controller.experiments.tuning_cost import (
    FAILED,
    candidate_costs,
    candidate_scores,
    case_errors,
    case_score,
    cost,
    open_loop_errors,
)
from dea_controller.experiments.tuning_search import BOUNDS, TUNING_SEARCH, default_gains, tune
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import build_controller
from dea_plant_sim.model import DeaModelParams, quasi_static_voltage

POOR_PID = {"kp": 2.0, "ki": 200.0, "kd": 1e-3}  # a hundred times too soft


def lockstep_4hz() -> list[tuning_cases.Case]:
    return [c for c in training_cases() if c.name == "sine 4 Hz, lockstep"]


def test_training_covers_lockstep_and_both_measured_profiles_and_held_out_is_apart() -> None:
    """Every training reference runs in lockstep and replaying both latency profiles, on Table 1
    and on the weak plant; the held-out cases share no name with them and hold the perturbed
    plant, which training lacks."""
    training, held_out = training_cases(), held_out_cases()
    assert {c.condition for c in training} == {"lockstep", "plant_sim_realtime", "emulated_rig"}
    assert {c.name for c in training}.isdisjoint(c.name for c in held_out)
    assert {c.plant for c in training} == {DeaModelParams(), weak_plant()}
    assert perturbed_plant() in {c.plant for c in held_out} - {c.plant for c in training}


def test_the_weak_training_plant_needs_nearly_the_whole_amplifier() -> None:
    """The weak plant holds the reference's peak at equilibrium only at 95-99 % of the
    amplifier's voltage (Table 1: 86 %), so a force bound below the amplifier's force binds in
    training; the held-out perturbed plant is another plant."""
    peak = tuning_cases.OFFSET + tuning_cases.AMPLITUDE
    limit = VOLTAGE_MAP.max_voltage
    assert 0.95 < quasi_static_voltage(peak, weak_plant().to_si()) / limit < 0.99
    assert quasi_static_voltage(peak, DeaModelParams().to_si()) / limit < 0.9
    assert weak_plant() not in (DeaModelParams(), perturbed_plant())


def test_the_search_only_ever_simulates_training_cases(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every case the search evaluates is a training case: the held-out scores come from gains
    tuned without them."""
    seen: list[str] = []
    simulate_case, simulate_batch = tuning_cost.case_errors, tuning_cost.batch_case_errors

    def recording(kind, gains, case, seed=0, reference_lead=0.0):  # type: ignore[no-untyped-def]
        seen.append(case.name)
        return simulate_case(kind, gains, case, seed, reference_lead)

    def recording_batch(kind, gain_sets, runs):  # type: ignore[no-untyped-def]
        seen.extend(case.name for case, _ in runs)
        return simulate_batch(kind, gain_sets, runs)

    monkeypatch.setattr(tuning_cost, "case_errors", recording)
    monkeypatch.setattr(tuning_cost, "batch_case_errors", recording_batch)
    few = [c for c in training_cases() if c.name.startswith("sine 4 Hz")]
    tune("pid", few, start=POOR_PID, search=replace(TUNING_SEARCH, popsize=2, maxiter=1, seed=1))
    held_out_names = {c.name for c in held_out_cases()}
    assert seen
    assert set(seen) - {"open loop"} <= {c.name for c in few}
    assert not set(seen) & held_out_names


def test_the_cost_is_the_worst_share_of_the_open_loops_error() -> None:
    """cost() of one case is max(e_m, e_rms) of the law over the open loop's on that case."""
    (case,) = lockstep_4hz()
    law, reference = case_errors("pid", POOR_PID, case), open_loop_errors(case)
    expected = max(
        law.max_error_percent / reference.max_error_percent,
        law.rms_error_percent / reference.rms_error_percent,
    )
    assert cost("pid", POOR_PID, [case]) == pytest.approx(expected)


def test_the_search_improves_a_poor_start() -> None:
    cases = lockstep_4hz()
    before = cost("pid", POOR_PID, cases)
    found = tune(
        "pid", cases, start=POOR_PID, search=replace(TUNING_SEARCH, popsize=4, maxiter=4, seed=2)
    )
    assert found.start_cost == before
    assert found.cost < 0.5 * before
    assert cost("pid", found.gains, cases) == pytest.approx(found.cost)


def test_a_seeded_search_finds_the_same_gains_on_local_processes_and_on_dask(
    dask_scheduler: str,
    dask_transitions: Callable[[str], int],
) -> None:
    """Two generations scored in this process, on 2 spawned processes and on a real Dask
    cluster (a scheduler and 2 worker processes): the same gains, the same cost, the same
    evaluations (each candidate's cost is its own)."""
    cases = lockstep_4hz()
    here = tune(
        "pid", cases, start=POOR_PID, search=replace(TUNING_SEARCH, popsize=2, maxiter=2, seed=3)
    )
    on_processes = tune(
        "pid",
        cases,
        start=POOR_PID,
        search=replace(TUNING_SEARCH, popsize=2, maxiter=2, seed=3),
        workers=2,
    )
    before = dask_transitions(dask_scheduler)
    on_dask = tune(
        "pid",
        cases,
        start=POOR_PID,
        search=replace(TUNING_SEARCH, popsize=2, maxiter=2, seed=3),
        scheduler=dask_scheduler,
    )
    assert dask_transitions(dask_scheduler) > before  # the candidates were scored there
    for there in (on_processes, on_dask):
        assert there.gains == here.gains
        assert there.cost == here.cost
        assert there.evaluations == here.evaluations
    assert not here.converged  # two generations of a spread population: stopped by maxiter


def test_the_batched_cost_of_each_candidate_is_its_one_at_a_time_cost() -> None:
    """A search's batch of five (a soft, the default, a stiff, an odd and a refused PID): each
    candidate's cost is what its own loops, one at a time under the same latency draws, give
    (to 1e-9), FAILED for the refused one; on the 4 Hz sine in lockstep and under both measured
    profiles, two draws each."""
    cases = with_seeds([c for c in training_cases() if c.name.startswith("sine 4 Hz")], (0, 1))
    candidates = [
        POOR_PID,
        default_gains("pid"),
        {"kp": 300.0, "ki": 3e5, "kd": 0.01},
        {"kp": 3e3, "ki": 1e2, "kd": 1.0},
        {"kp": -1.0, "ki": 1.0, "kd": 1.0},
    ]
    batched = candidate_costs(candidates, "pid", cases)
    one_at_a_time = []
    for gains in candidates:
        try:
            one_at_a_time.append(max(case_score("pid", gains, case) for case in cases))
        except ValueError:
            one_at_a_time.append(FAILED)
    assert batched == pytest.approx([min(c, FAILED) for c in one_at_a_time], rel=1e-9)
    assert batched[4] == FAILED
    assert batched[0] > batched[1]


def test_the_mean_statistic_scores_each_case_by_its_draws_mean_and_the_cost_by_its_worst_case() -> (
    None
):
    """With ``mean``, a candidate's cost is the worst over the cases of the mean over each
    case's draws (one at a time, to 1e-9), never above the ``worst`` cost; a failed draw still
    fails its case; an unknown statistic is refused before anything runs."""
    cases = with_seeds([c for c in training_cases() if c.name.startswith("sine 4 Hz")], (0, 1, 2))
    candidates = [default_gains("pid"), {"kp": 300.0, "ki": 3e5, "kd": 0.01}]
    means = candidate_costs(candidates, "pid", cases, "mean")
    worsts = candidate_costs(candidates, "pid", cases, "worst")
    for gains, by_mean, by_worst in zip(candidates, means, worsts, strict=True):
        per_case = [
            float(np.mean([share for _, share in tuning_cost.draw_scores("pid", gains, case)]))
            for case in cases
        ]
        assert by_mean == pytest.approx(max(per_case), rel=1e-9)
        assert by_mean <= by_worst
    assert means[0] < worsts[0]  # the draws differ under a profile
    assert tuning_cost.draw_statistic([0.1, FAILED, 0.2], "mean") == FAILED
    assert tuning_cost.draw_statistic([0.1, 0.3], "mean") == pytest.approx(0.2)
    with pytest.raises(ValueError, match="statistic must be one of worst, mean"):
        candidate_costs(candidates, "pid", cases, "median")
    with pytest.raises(ValueError, match="statistic must be one of"):
        tune("pid", cases, statistic="median")


def test_the_scores_under_every_statistic_from_one_simulation_are_each_statistics_costs() -> None:
    """candidate_scores (what tune_gains reports on the fresh draws) gives, per statistic,
    exactly what candidate_costs gives under that statistic alone, in the candidates' order,
    FAILED for a refused candidate under both; an unknown statistic, or none, is refused."""
    cases = with_seeds([c for c in training_cases() if c.name.startswith("sine 4 Hz")], (0, 1))
    candidates = [
        default_gains("pid"),
        {"kp": -1.0, "ki": 1.0, "kd": 1.0},
        {"kp": 300.0, "ki": 3e5, "kd": 0.01},
    ]
    scores = candidate_scores(candidates, "pid", cases)
    assert list(scores) == list(tuning_cost.DRAW_STATISTICS)
    for statistic, costs in scores.items():
        assert costs == candidate_costs(candidates, "pid", cases, statistic)
        assert costs[1] == FAILED
    assert scores["mean"][0] < scores["worst"][0]
    with pytest.raises(ValueError, match="statistic must be one of"):
        candidate_scores(candidates, "pid", cases, ("worst", "median"))
    with pytest.raises(ValueError, match="at least one statistic is needed"):
        candidate_scores(candidates, "pid", cases, ())


def test_a_loop_that_fails_costs_the_most() -> None:
    bad = {"lambda_": 0.002, "force_bound": -1.0, "kp": 1, "ki": 1, "kd": 1}
    assert cost("pbsmc", bad, lockstep_4hz()) == FAILED


def test_the_search_space_lets_the_force_bound_bind() -> None:
    """F at the low end of its search range saturates PBSMC on the 4 Hz training sine; the high
    end is the force the amplifier can deliver."""
    low, high = BOUNDS["pbsmc"]["force_bound"]
    assert 10**high == pytest.approx(VOLTAGE_MAP.max_force)
    (case,) = lockstep_4hz()
    gains = {"lambda_": 0.002, "force_bound": 10**low, "kp": 65.0, "ki": 3e4, "kd": 0.4}
    record = simulate(build_controller("pbsmc", gains, VOLTAGE_MAP), case.trajectory, 1.0)
    assert record.saturated.mean() > 0.2


@pytest.mark.parametrize(("kind", "match"), [("lqr", "kind must be one of"), ("pid", "no cases")])
def test_bad_settings_are_refused(kind: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        tune(kind, None if kind == "lqr" else [])


def test_the_command_line_writes_a_parameter_file_for_the_node(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--quick: tuned on the 4 Hz lockstep case; the gains go to a parameter file for the node,
    and both the training and the shortest held-out case are scored for the defaults and the
    result."""
    out = tmp_path / "pid.yaml"
    args = ["pid", "--quick", "--maxiter", "1", "--popsize", "2", "--output", str(out)]
    assert main(args) == 0
    gains = yaml.safe_load(out.read_text())["pid_controller"]["ros__parameters"]
    assert set(gains) == {"kp", "ki", "kd"}
    printed = capsys.readouterr().out
    assert "| sine 4 Hz, lockstep |" in printed
    assert "held-out cases:" in printed
    assert "| sine 4 Hz, perturbed plant, lockstep |" in printed  # the shortest held out
    assert "latency draws the search never saw (seeds 10-19)" in printed
    assert "scores: the worst of each case's draws" in printed
    assert "training (worst)" in printed
    assert "held-out (mean)" in printed


def test_the_command_line_searches_on_the_statistic_it_is_given(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--draw-statistic mean reaches the search and the score tables; an unknown one is
    refused by the parser."""
    seen: list[str] = []
    real = tuning.tune

    def recording(*args, statistic="worst", **kwargs):  # type: ignore[no-untyped-def]
        seen.append(statistic)
        return real(*args, statistic=statistic, **kwargs)

    monkeypatch.setattr(tuning, "tune", recording)
    out = tmp_path / "pid.yaml"
    args = ["pid", "--quick", "--maxiter", "1", "--popsize", "2", "--output", str(out)]
    assert main([*args, "--draw-statistic", "mean"]) == 0
    assert seen == ["mean"]
    assert "scores: the mean of each case's draws" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([*args, "--draw-statistic", "median"])


@pytest.mark.parametrize("draws", ["0", "11"])
def test_draws_outside_the_search_seeds_are_refused(draws: str) -> None:
    """--draws 1-10: seed 10 on is the fresh draws' the result is scored on."""
    with pytest.raises(SystemExit):
        main(["pid", "--quick", "--draws", draws])


def test_draws_set_the_latency_seeds_the_search_scores_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """--draws 5: every wall-clock training case the search gets has seeds 0-4, lockstep 0."""

    class SearchReachedError(Exception):
        pass

    given: list[tuning_cases.Case] = []

    def capture(kind, cases, **_):  # type: ignore[no-untyped-def]
        given.extend(cases)
        raise SearchReachedError

    monkeypatch.setattr(tuning, "tune", capture)
    with pytest.raises(SearchReachedError):
        main(["pid", "--draws", "5"])
    assert {c.seeds for c in given if c.profile is not None} == {(0, 1, 2, 3, 4)}
    assert {c.seeds for c in given if c.profile is None} == {(0,)}


def test_the_search_carries_on_from_the_gains_of_a_parameter_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--start FILE: the search starts from its gains (the start's cost is the file's gains'
    cost, and they are scored as "start" beside the defaults); a file without the law's
    section is refused with its name."""
    start = tmp_path / "earlier.yaml"
    start.write_text(yaml.safe_dump({"pid_controller": {"ros__parameters": POOR_PID}}))
    out = tmp_path / "pid.yaml"
    args = ["pid", "--quick", "--maxiter", "1", "--popsize", "2", "--output", str(out)]
    assert main([*args, "--start", str(start)]) == 0
    printed = capsys.readouterr().out
    quick = [c for c in training_cases() if c.name == "sine 4 Hz, lockstep"]
    assert f"(the start: {cost('pid', POOR_PID, quick):.3f};" in printed
    assert "start: e_m / e_rms (score)" in printed
    wrong = tmp_path / "pbsmc.yaml"
    wrong.write_text(yaml.safe_dump({"pbsmc_controller": {"ros__parameters": {"kp": 1.0}}}))
    with pytest.raises(SystemExit):
        main([*args, "--start", str(wrong)])
    assert "no pid_controller gains" in capsys.readouterr().err


def test_fresh_draws_replace_a_profile_cases_seeds_and_leave_lockstep_alone() -> None:
    cases = training_cases()
    fresh = with_seeds(cases, (10, 11))
    assert [c.name for c in fresh] == [c.name for c in cases]
    assert {c.seeds for c in fresh if c.profile is not None} == {(10, 11)}
    assert all(f == c for f, c in zip(fresh, cases, strict=True) if c.profile is None)


def test_a_case_under_a_latency_profile_scores_its_worst_draw() -> None:
    """Under a profile the score is the worst of the case's three seeded draws; in lockstep
    there is one run."""
    (case,) = [c for c in training_cases() if c.name == "sine 4 Hz, emulated_rig"]
    assert case.seeds == tuning_cases.LATENCY_SEEDS
    assert len(case.seeds) == 3
    reference = open_loop_errors(case)
    per_draw = []
    for seed in case.seeds:
        e = case_errors("pid", POOR_PID, case, seed)
        per_draw.append(
            max(
                e.max_error_percent / reference.max_error_percent,
                e.rms_error_percent / reference.rms_error_percent,
            )
        )
    assert len(set(per_draw)) > 1  # the draws differ
    assert tuning_cost.case_score("pid", POOR_PID, case) == max(per_draw)
    (lockstep,) = lockstep_4hz()
    assert lockstep.seeds == (0,)
