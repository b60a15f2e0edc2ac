"""Loop timing statistics as the plant sees them."""

import math

import pytest

from dea_interfaces.loop_timing import (
    HISTOGRAM_BIN,
    HISTOGRAM_RANGE,
    LoopTiming,
    latency_histogram,
)


def test_latency_rate_and_deadline_share() -> None:
    """Four samples 1 ms apart, answered after 0.2, 0.4, 0.6 and 2 ms: 3 of 4 within 1 ms."""
    timing = LoopTiming(period=1e-3)
    for k, latency in enumerate((0.2e-3, 0.4e-3, 0.6e-3, 2e-3)):
        timing.sent(k, k * 1e-3)
        timing.sent(k, k * 1e-3 + 0.5e-3)  # a re-send keeps the first time
        timing.answered(k, k * 1e-3 + latency)
        timing.answered(k, k * 1e-3 + 5e-3)  # a duplicate answer is not counted
    s = timing.summary()
    assert s.samples == 4
    assert s.answered == 4
    assert s.latency_median == pytest.approx(0.5e-3)
    assert s.latency_max == pytest.approx(2e-3)
    assert s.within_period == pytest.approx(0.75)
    assert s.sample_rate == pytest.approx(3 / (3e-3 - 0.2e-3))


def test_the_on_time_share_counts_each_sample_once_when_the_first_answer_comes_late() -> None:
    """The first two samples sent 0.3 ms apart (a timer catching up at the start), the first
    answer on time but after the second was sent, then one sample per period, all on time:
    10 of 10 (a count that left the second sample out would give 100.04 %)."""
    timing = LoopTiming(period=1e-3)
    timing.sent(0, 0.0)
    timing.sent(1, 0.3e-3)
    timing.answered(0, 0.5e-3)
    timing.answered(1, 0.8e-3)
    for k in range(2, 10):
        timing.sent(k, k * 1e-3)
        timing.answered(k, k * 1e-3 + 0.5e-3)
    assert timing.summary().within_period == 1.0
    timing.sent(10, 10e-3)  # one more, never answered: a miss
    assert timing.summary().within_period == pytest.approx(10 / 11)


def test_nothing_answered_gives_nan_not_numbers() -> None:
    timing = LoopTiming(period=1e-3)
    timing.sent(0, 0.0)
    s = timing.summary()
    assert s.answered == 0
    assert math.isnan(s.latency_median)
    assert math.isnan(s.sample_rate)


def test_histogram_counts_every_answer_once_in_fixed_bins() -> None:
    """The bins are HISTOGRAM_BIN wide from 0; a latency past HISTOGRAM_RANGE lands in the last."""
    timing = LoopTiming(period=1e-3)
    latencies = (0.5 * HISTOGRAM_BIN, 3.5 * HISTOGRAM_BIN, 3.6 * HISTOGRAM_BIN, 1.0)
    for k, latency in enumerate(latencies):
        timing.sent(k, 0.0)
        timing.answered(k, latency)
    histogram = timing.summary().latency_histogram
    assert len(histogram) == round(HISTOGRAM_RANGE / HISTOGRAM_BIN) + 1
    assert sum(histogram) == len(latencies)
    assert histogram[0] == 1
    assert histogram[3] == 2
    assert histogram[-1] == 1
    assert latency_histogram([]) == [0] * len(histogram)


def test_the_longest_sample_gap_counts_the_ticks_the_plant_never_took() -> None:
    """Samples 1 ms apart but for three ticks the device never took (stamps 11 -> 13 and
    14 -> 17 ms), all answered on time: within_period stays 100 %, the longest gap says 3 ms;
    a gap before the first answer is not part of the loop, one in the samples pending at the
    first answer is."""
    timing = LoopTiming(period=1e-3)
    timing.sent(0, 0.0)  # never answered: before the loop
    stamps = [10, 11, 13, 14, 17, 18]  # ms; the second is sent before the first is answered
    timing.sent(stamps[0] * 1_000_000, 10e-3)
    timing.sent(stamps[1] * 1_000_000, 10.3e-3)  # a timer catching up
    timing.answered(stamps[0] * 1_000_000, 10.5e-3)
    timing.answered(stamps[1] * 1_000_000, 10.8e-3)
    assert timing.summary().longest_sample_gap == pytest.approx(1e-3)
    for ms in stamps[2:]:
        timing.sent(ms * 1_000_000, ms * 1e-3)
        timing.answered(ms * 1_000_000, ms * 1e-3 + 0.5e-3)
    s = timing.summary()
    assert s.within_period == 1.0
    assert s.longest_sample_gap == pytest.approx(3e-3)
    assert math.isnan(LoopTiming(period=1e-3).summary().longest_sample_gap)
