"""The benchmarks' results writer (testkit/bench_results.py): both files, and what they hold."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from bench_results import BENCH, Figure, Floor, bare_timer, bare_timer_floor, write_results

ARGV = [str(BENCH / "some_bench.py"), "--seconds", "2"]  # as Python gives it, from anywhere


def test_writes_the_json_and_the_table_with_each_figure_beside_its_floor(tmp_path: Path) -> None:
    figures = [
        Figure("loop p99", 1.25e-3, "s", Floor("ping-pong p99", 1.0e-3, "s")),
        Figure("frames above the ceiling", 0, "frames"),
    ]
    json_path, md_path = write_results(
        "some_bench", figures, details={"runs": [1, 2]}, directory=tmp_path, argv=ARGV
    )
    assert (json_path, md_path) == (tmp_path / "some_bench.json", tmp_path / "some_bench.md")
    record = json.loads(json_path.read_text(encoding="utf-8"))
    assert record["bench"] == "some_bench"
    assert record["command"] == "python bench/some_bench.py --seconds 2"
    assert record["cpus"] >= 1
    assert record["python"].count(".") == 2
    assert record["timestamp"].endswith("+00:00")
    assert record["details"] == {"runs": [1, 2]}
    assert record["figures"] == [
        {
            "name": "loop p99",
            "value": 1.25e-3,
            "unit": "s",
            "floor": {"name": "ping-pong p99", "value": 1.0e-3, "unit": "s"},
        },
        {"name": "frames above the ceiling", "value": 0, "unit": "frames", "floor": None},
    ]
    table = md_path.read_text(encoding="utf-8")
    assert "`python bench/some_bench.py --seconds 2`" in table
    assert "| loop p99 | 0.00125 s | ping-pong p99: 0.001 s |" in table
    assert "| frames above the ceiling | 0 frames |  |" in table


def test_a_figure_that_is_not_finite_is_written_as_null_with_the_reason(tmp_path: Path) -> None:
    figures = [
        Figure("share within the bound", math.nan, "1", why="no trial measured"),
        Figure("ratio", math.inf, "1", Floor("baseline", math.nan, "1")),
    ]
    json_path, md_path = write_results(
        "empty_bench", figures, details={"rate": math.nan}, directory=tmp_path, argv=ARGV
    )
    text = json_path.read_text(encoding="utf-8")
    assert "NaN" not in text
    assert "Infinity" not in text
    first, second = json.loads(text)["figures"]
    assert first["value"] is None
    assert first["why"] == "no trial measured"
    assert second["value"] is None
    assert second["why"] == "not a finite number: inf"
    assert second["floor"]["value"] is None
    assert json.loads(text)["details"] == {"rate": None}
    assert "n/a (no trial measured)" in md_path.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("name", "figures", "reason"),
    [
        ("Bad Name", [Figure("x", 1.0, "s")], "snake_case"),
        ("no_figures", [], "no figures"),
        ("no_unit", [Figure("x", 1.0, " ")], "no unit"),
    ],
)
def test_a_bad_name_no_figures_or_a_missing_unit_is_refused_with_the_reason(
    tmp_path: Path, name: str, figures: list[Figure], reason: str
) -> None:
    with pytest.raises(ValueError, match=reason):
        write_results(name, figures, directory=tmp_path, argv=ARGV)
    assert list(tmp_path.iterdir()) == []


def test_a_value_that_is_no_number_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="a figure is a number"):
        write_results("some_bench", [Figure("x", "1.0", "s")], directory=tmp_path, argv=ARGV)


def test_the_bare_timer_is_measured_by_timer_floor_and_stands_as_a_floor() -> None:
    """Its structure only: whatever the machine's timing, the figure is a share of wakes."""
    timer = bare_timer(1000.0, 0.05)
    assert timer["cpus"], timer
    assert 0.0 <= timer["within_period"] <= 1.0, timer
    floor = bare_timer_floor(timer, "before the case")
    assert floor == Floor(
        "bare timer before the case, worst CPU within one period", timer["within_period"], "1"
    )
    assert bare_timer_floor({"error": "SCHED_FIFO 50 refused"}, "before the case") is None
