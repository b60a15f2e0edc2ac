"""The driver's publisher writes to DDS without holding the GIL, so a blocked write stops only
the thread that made it (dea_hardware/gil_free_publisher.py).

A blocked write is made on purpose: a reliable KEEP_ALL writer whose one reader is a process
stopped with SIGSTOP fills its history (5000 samples) and then waits out Fast DDS's
max_blocking_time (100 ms) on every write, which then fails. While that write waits, a second
thread of this process counts its own ticks.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile

from dea_hardware.gil_free_publisher import GilFreePublisher, PublishError
from dea_interfaces.msg import Displacement

from .harness import env_for, new_domain_id

TOPIC = "gil_test/displacement"
KEEP_ALL = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
HISTORY = 5000  # samples: Fast DDS's default resource limit for a KEEP_ALL writer
START = 30.0  # s for the reader's process to start and match, on a busy machine
READER = f"""
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile
from dea_interfaces.msg import Displacement
rclpy.init()
node = rclpy.create_node("stopped_reader")
qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
node.create_subscription(Displacement, "{TOPIC}", lambda msg: None, qos)
print("ready", flush=True)
rclpy.spin(node)
"""


@contextmanager
def node_on_a_domain_of_its_own() -> Iterator[tuple[Node, int]]:
    domain = new_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("gil_free_publisher_test", context=context)
    try:
        yield node, domain
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


class Ticker:
    """A second thread that counts its own ticks (every 1 ms) until stopped."""

    def __init__(self) -> None:
        self.ticks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run)

    def _run(self) -> None:
        while not self._stop.is_set():
            time.sleep(0.001)
            self.ticks += 1

    def __enter__(self) -> Ticker:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(10.0)


def first_failed_write(publish: Callable[[], None], ticker: Ticker) -> tuple[int, float]:
    """Write until a write fails (a history full of unacknowledged samples: it waits out
    max_blocking_time, then gives up); the ticks the other thread made during that write, and
    how long it took. At most three histories' worth of writes."""
    for _ in range(3 * HISTORY):
        before, begin = ticker.ticks, time.monotonic()
        try:
            publish()
        except Exception:
            return ticker.ticks - before, time.monotonic() - begin
    raise AssertionError(f"no write failed in {3 * HISTORY}: nothing blocked")


def test_messages_arrive_as_published() -> None:
    """What the GIL-free publisher writes is what a subscriber of the rclpy type receives."""
    with node_on_a_domain_of_its_own() as (node, _):
        received: list[Displacement] = []
        arrived = threading.Event()

        def on_message(msg: Displacement) -> None:
            received.append(msg)
            if len(received) == 3:
                arrived.set()

        node.create_subscription(Displacement, TOPIC, on_message, 10)
        publisher = GilFreePublisher(node.create_publisher(Displacement, TOPIC, 10))
        sent = []
        for k in range(3):
            msg = Displacement()
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000 + k, 123_456_789
            msg.header.frame_id = "laser"
            msg.position = 1.25e-3 * (k + 1)
            sent.append(msg)
            publisher.publish(msg)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while not arrived.is_set() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert received == sent


def test_a_blocked_write_leaves_the_other_threads_running(report: list[str]) -> None:
    """A write blocked on a stopped reader: another thread goes on ticking while the GIL-free
    publisher waits (and the failed write raises PublishError with rcl's reason); through
    rclpy's own publish the same wait stops the other thread."""
    with node_on_a_domain_of_its_own() as (node, domain):
        ours = GilFreePublisher(node.create_publisher(Displacement, TOPIC, KEEP_ALL))
        theirs = node.create_publisher(Displacement, TOPIC + "_rclpy", KEEP_ALL)
        readers = [
            subprocess.Popen(
                [sys.executable, "-c", READER.replace(TOPIC, topic)],
                env={**os.environ, **env_for(domain)},
                stdout=subprocess.PIPE,
                text=True,
            )
            for topic in (TOPIC, TOPIC + "_rclpy")
        ]
        try:
            for reader in readers:
                assert reader.stdout is not None
                assert reader.stdout.readline().strip() == "ready"
            deadline = time.monotonic() + START
            while (
                ours.publisher.get_subscription_count() < 1 or theirs.get_subscription_count() < 1
            ):
                assert time.monotonic() < deadline, "the stopped readers never matched"
                time.sleep(0.01)
            for reader in readers:
                os.kill(reader.pid, signal.SIGSTOP)
            with Ticker() as ticker:
                free_ticks, free_took = first_failed_write(
                    lambda: ours.publish(Displacement()), ticker
                )
                held_ticks, held_took = first_failed_write(
                    lambda: theirs.publish(Displacement()), ticker
                )
            with pytest.raises(PublishError, match=TOPIC):  # the reason, with rcl's words
                ours.publish(Displacement())
        finally:
            for reader in readers:
                reader.kill()
                reader.wait(10.0)
    report.append(
        f"a DDS write blocked on a stopped reader: {free_took * 1e3:.0f} ms through "
        f"GilFreePublisher, another thread ticked {free_ticks} times (every 1 ms); "
        f"{held_took * 1e3:.0f} ms through rclpy's publish, {held_ticks} ticks"
    )
    # both writes did block (else this proves nothing), for Fast DDS's max_blocking_time
    assert free_took >= 0.05, free_took
    assert held_took >= 0.05, held_took
    # ~100 ticks in 100 ms on an idle machine; a loaded one still gives some
    assert free_ticks >= 5, (free_ticks, free_took)
    assert held_ticks <= 2, (held_ticks, held_took)
