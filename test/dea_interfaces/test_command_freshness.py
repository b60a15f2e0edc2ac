"""The command gate and watchdog that the driver and plant_sim share."""

import pytest

from dea_interfaces.command_freshness import (
    CommandGate,
    CommandVerdict,
    CommandWatchdog,
    validate_max_age,
)

MS = 1_000_000


def gate_with_samples(n: int, max_age_ms: int = 5) -> CommandGate:
    gate = CommandGate(max_age_ns=max_age_ms * MS)
    for k in range(n):
        gate.published(k * MS)
    return gate


def test_an_answer_to_a_recent_sample_is_fresh_and_becomes_the_command_in_force():
    gate = gate_with_samples(10)
    assert gate.check(9 * MS, 9 * MS + 200_000) is CommandVerdict.FRESH
    assert gate.check(8 * MS, 9 * MS + 300_000) is CommandVerdict.STALE  # older than in force
    assert gate.accepted == 1
    assert gate.drops == {CommandVerdict.STALE: 1}


def test_a_replayed_bag_ten_seconds_old_is_stale_or_unknown_never_fresh():
    gate = gate_with_samples(20_000)  # 20 s of samples at 1 kHz
    now = 20_000 * MS
    verdicts = {gate.check(k * MS, now) for k in range(0, 10_000, 7)}
    assert CommandVerdict.FRESH not in verdicts
    assert gate.accepted == 0


def test_a_stamp_between_samples_is_unknown_and_one_after_the_newest_is_future():
    gate = gate_with_samples(10)
    assert gate.check(9 * MS - 1, 9 * MS) is CommandVerdict.UNKNOWN
    assert gate.check(10 * MS, 9 * MS) is CommandVerdict.FUTURE
    assert CommandGate(max_age_ns=MS).check(0, 0) is CommandVerdict.UNKNOWN  # nothing published


def test_a_sample_answered_too_late_is_stale():
    gate = gate_with_samples(10, max_age_ms=5)
    assert gate.check(9 * MS, 14 * MS + 1) is CommandVerdict.STALE
    gate2 = gate_with_samples(10, max_age_ms=5)
    assert gate2.check(9 * MS, 14 * MS) is CommandVerdict.FRESH  # exactly max_age old


def test_memory_is_bounded_by_capacity():
    gate = CommandGate(max_age_ns=10**12, capacity=100)
    for k in range(10_000):
        gate.published(k)
    assert len(gate._stamps) <= 100
    assert len(gate._members) <= 100


def test_the_watchdog_expires_after_its_timeout_and_counts_each_expiry_once():
    dog = CommandWatchdog(timeout_ns=50 * MS)
    assert dog.expired(0)  # no command yet
    dog.feed(0)
    assert not dog.expired(50 * MS)
    assert dog.expired(50 * MS + 1)
    assert dog.expired(60 * MS)
    assert dog.expirations == 1
    dog.feed(61 * MS)
    assert not dog.expired(62 * MS)


def test_the_watchdog_runs_out_timeout_after_the_sample_the_command_answered():
    """Fed with the answered sample's stamp (5 ms), not the arrival (9 ms): it runs out at 55 ms."""
    dog = CommandWatchdog(timeout_ns=50 * MS)
    assert dog.runs_out_ns is None
    dog.feed(5 * MS)
    assert dog.runs_out_ns == 55 * MS
    assert not dog.expired(55 * MS)
    assert dog.expired(55 * MS + 1)


@pytest.mark.parametrize(
    ("max_age", "period", "timeout", "words"),
    [
        (0.0, 1e-3, None, "positive"),
        (float("nan"), 1e-3, None, "positive"),
        (5e-4, 1e-3, None, "below one sample period"),
        (0.1, 1e-3, 0.05, "exceeds command_timeout"),
    ],
)
def test_a_max_age_that_admits_nothing_or_outlives_the_watchdog_is_refused(
    max_age, period, timeout, words
):
    with pytest.raises(ValueError, match=words):
        validate_max_age(max_age, period, timeout)
