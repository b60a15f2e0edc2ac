"""Reference samples received ahead, looked up at measurement stamps."""

from __future__ import annotations

import pytest

from dea_controller.loop.reference import ReferenceSample, SineTrajectory
from dea_controller.loop.reference_buffer import ReferenceBuffer


def filled(period_ns: int, count: int, trajectory: SineTrajectory) -> ReferenceBuffer:
    buffer = ReferenceBuffer()
    for k in range(count):
        buffer.add(k * period_ns, trajectory.sample(k * period_ns * 1e-9))
    return buffer


def test_a_stamp_that_was_published_is_returned_exactly() -> None:
    sine = SineTrajectory(1e-4, 1.5e-4, 4.0)
    buffer = filled(1_000_000, 100, sine)
    got = buffer.at(37_000_000)
    assert got is not None
    assert got.sample == sine.sample(37_000_000 * 1e-9)
    assert not got.held


def test_hermite_interpolation_between_coarse_samples_is_accurate() -> None:
    """Samples 5 ms apart of a 4 Hz sine: interpolated positions within 1e-6 of the range."""
    sine = SineTrajectory(1e-4, 1.5e-4, 4.0)
    buffer = filled(5_000_000, 200, sine)
    worst = max(
        abs(buffer.at(t_ns).sample.position - sine.sample(t_ns * 1e-9).position)  # type: ignore[union-attr]
        for t_ns in range(0, 995_000_000, 1_000_000)
    )
    assert worst < 1e-6 * 2e-4


def test_stamps_outside_the_received_window_are_not_covered() -> None:
    buffer = filled(1_000_000, 10, SineTrajectory(1e-4, 0.0, 1.0))
    assert buffer.covers(9_000_000)
    assert not buffer.covers(9_000_001)
    assert buffer.at(10_000_000) is None
    assert ReferenceBuffer().at(0) is None


def test_repeats_are_ignored_and_older_samples_refused_and_counted() -> None:
    buffer = ReferenceBuffer()
    sample = ReferenceSample(1.0, 0.0, 0.0)
    assert buffer.add(5, sample)
    assert not buffer.add(5, sample)  # transient-local re-delivery
    assert not buffer.add(3, sample)
    assert buffer.out_of_order == 1
    assert len(buffer) == 1


def test_a_held_sample_marks_lookups_that_lean_on_it() -> None:
    buffer = ReferenceBuffer()
    buffer.add(0, ReferenceSample(1.0, 0.0, 0.0))
    buffer.add(10, ReferenceSample(1.0, 0.0, 0.0), held=True)
    buffer.add(20, ReferenceSample(2.0, 0.0, 0.0))
    assert not buffer.at(0).held  # type: ignore[union-attr]
    assert buffer.at(5).held  # type: ignore[union-attr]
    assert buffer.at(15).held  # type: ignore[union-attr]
    assert not buffer.at(20).held  # type: ignore[union-attr]


def test_discard_keeps_what_later_lookups_need_and_size_is_bounded() -> None:
    buffer = ReferenceBuffer(max_samples=50)
    for k in range(100):
        buffer.add(k, ReferenceSample(float(k), 0.0, 0.0))
    assert len(buffer) == 50
    buffer.discard_before(75)
    assert buffer.covers(75)
    assert not buffer.covers(74)
    with pytest.raises(ValueError, match="max_samples"):
        ReferenceBuffer(max_samples=1)


def test_nearest_is_the_window_end_closest_in_time() -> None:
    """What the wall-clock controller holds when no sample covers a stamp."""
    buffer = ReferenceBuffer()
    assert buffer.nearest(0) is None
    buffer.add(10, ReferenceSample(1.0, 0.0, 0.0))
    buffer.add(20, ReferenceSample(2.0, 0.0, 0.0))
    assert buffer.nearest(5) == ReferenceSample(1.0, 0.0, 0.0)
    assert buffer.nearest(25) == ReferenceSample(2.0, 0.0, 0.0)
