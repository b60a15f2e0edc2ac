"""The log-space search identification and tuning share."""

from __future__ import annotations

import math

import pytest

from dea_plant_sim.log_search import SearchSettings, log_space_search


def _bowl(values: dict[str, float]) -> float:
    """Least at a = 1e-3, b = 200 (in decades)."""
    return (math.log10(values["a"]) + 3.0) ** 2 + (math.log10(values["b"]) - math.log10(200)) ** 2


def test_it_finds_a_minimum_decades_away_within_the_bounds() -> None:
    found = log_space_search(
        _bowl, {"a": (-6.0, 0.0), "b": (0.0, 4.0)}, search=SearchSettings(maxiter=100, tol=1e-10)
    )
    assert found.values["a"] == pytest.approx(1e-3, rel=1e-3)
    assert found.values["b"] == pytest.approx(200.0, rel=1e-3)
    assert found.cost == pytest.approx(0.0, abs=1e-6)
    assert not found.stopped_by_budget


def test_a_spent_budget_stops_after_the_first_generation_with_the_best_so_far() -> None:
    seen: list[int] = []
    found = log_space_search(
        _bowl,
        {"a": (-6.0, 0.0), "b": (0.0, 4.0)},
        search=SearchSettings(budget=0.0),
        progress=lambda generation, _best, _values, _seconds: seen.append(generation),
    )
    assert seen == [1]
    assert found.generations == 1
    assert found.stopped_by_budget
    assert math.isfinite(found.cost)


def test_the_same_seed_gives_the_same_search() -> None:
    bounds = {"a": (-6.0, 0.0), "b": (0.0, 4.0)}
    assert log_space_search(_bowl, bounds, search=SearchSettings(maxiter=5)).values == (
        log_space_search(_bowl, bounds, search=SearchSettings(maxiter=5)).values
    )


def test_a_start_outside_the_bounds_is_clipped_into_them() -> None:
    found = log_space_search(_bowl, {"a": (-6.0, 0.0), "b": (0.0, 4.0)}, start={"a": 1e3, "b": 1.0})
    assert 1e-6 <= found.values["a"] <= 1.0


@pytest.mark.parametrize("bounds", [{}, {"a": (1.0, 1.0)}, {"a": (2.0, -2.0)}])
def test_empty_or_inverted_bounds_are_refused(bounds: dict[str, tuple[float, float]]) -> None:
    with pytest.raises(ValueError, match="log_bounds"):
        log_space_search(_bowl, bounds)
