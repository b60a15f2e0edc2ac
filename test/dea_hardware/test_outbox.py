"""The outbox that keeps DDS writes off the device's I/O thread."""

import threading

import pytest

from dea_hardware.outbox import Outbox


def test_calls_run_in_order_on_another_thread():
    box = Outbox()
    seen: list[tuple[int, str]] = []
    for k in range(100):
        box.put(lambda k=k: seen.append((k, threading.current_thread().name)))
    assert box.drain(5.0)
    assert [k for k, _ in seen] == list(range(100))
    assert {name for _, name in seen} == {"outbox"}
    box.close()


def test_a_stuck_call_never_blocks_put_and_a_full_queue_drops_the_oldest_counted():
    box = Outbox(capacity=3)
    release = threading.Event()
    started = threading.Event()
    ran: list[int] = []

    def stuck() -> None:
        started.set()
        release.wait(5.0)

    box.put(stuck)
    assert started.wait(5.0)
    for k in range(10):  # returns at once while the thread is stuck
        box.put(lambda k=k: ran.append(k))
    assert box.dropped == 7
    release.set()
    assert box.drain(5.0)
    assert ran == [7, 8, 9]
    box.close()


def test_a_call_that_raises_is_counted_and_the_next_still_runs():
    box = Outbox()
    ran: list[str] = []

    def boom() -> None:
        raise RuntimeError("context gone")

    box.put(boom)
    box.put(lambda: ran.append("after"))
    assert box.drain(5.0)
    assert ran == ["after"]
    assert box.failed == 1
    assert isinstance(box.last_error, RuntimeError)
    box.close()


def test_close_runs_what_is_pending_then_ignores_more():
    box = Outbox()
    ran: list[int] = []
    for k in range(5):
        box.put(lambda k=k: ran.append(k))
    box.close()
    box.put(lambda: ran.append(99))
    assert ran == [0, 1, 2, 3, 4]


def test_a_capacity_that_holds_nothing_is_refused():
    with pytest.raises(ValueError, match="capacity must be positive"):
        Outbox(capacity=0)
