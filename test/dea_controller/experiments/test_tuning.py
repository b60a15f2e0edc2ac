"""The gain search: it improves a deliberately poor starting point with a small budget, writes
the gains for the node, and refuses what it cannot tune."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from dea_controller.experiments.tuning import before_after, cost, main, tune

POOR_PID = {"kp": 2.0, "ki": 200.0, "kd": 1e-3}  # a hundred times too soft


def test_the_search_improves_a_poor_start() -> None:
    before = cost("pid", POOR_PID, (4.0,))
    tuning = tune("pid", (4.0,), start=POOR_PID, popsize=4, maxiter=4, seed=2)
    assert tuning.start_cost == before
    assert before > 1.0  # worse than the paper's PBSMC row
    assert tuning.cost < 0.5 * before
    assert cost("pid", tuning.gains, (4.0,)) == pytest.approx(tuning.cost)


def test_a_loop_that_fails_costs_the_most() -> None:
    assert (
        cost("pbsmc", {"lambda_": 0.002, "force_bound": -1.0, "kp": 1, "ki": 1, "kd": 1}, (4.0,))
        == 1e3
    )


@pytest.mark.parametrize(
    ("kind", "frequencies", "match"),
    [("lqr", (4.0,), "kind must be one of"), ("pid", (2.0,), "frequencies must be some of")],
)
def test_bad_settings_are_refused(kind: str, frequencies: tuple[float, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        tune(kind, frequencies)


def test_the_command_line_writes_a_parameter_file_for_the_node(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "pid.yaml"
    args = ["pid", "--frequencies", "4", "--maxiter", "1", "--popsize", "2", "--output", str(out)]
    assert main(args) == 0
    gains = yaml.safe_load(out.read_text())["pid_controller"]["ros__parameters"]
    assert set(gains) == {"kp", "ki", "kd"}
    printed = capsys.readouterr().out
    assert "| 4 |" in printed
    assert "before: e_m / e_rms" in printed


def test_before_after_lists_every_table_3_frequency() -> None:
    table = before_after("pid", POOR_PID, POOR_PID)
    assert [line.split("|")[1].strip() for line in table.splitlines()[2:]] == [
        "0.1",
        "0.5",
        "1",
        "4",
    ]
