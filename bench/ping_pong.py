"""Bare two-process rclpy ping-pong: the floor under the loop's latency (used by loop_bench).

``ping_pong.py echo SECONDS`` answers every ``Displacement`` on ``bench/ping`` with a
``VoltageCommand`` carrying its stamp on ``bench/pong``; ``ping_pong.py ping COUNT`` sends COUNT
pings one at a time and prints one JSON line with the round-trip times. Same message types, QoS
and executor as the loop, none of its computation.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from dea_interfaces.msg import Displacement, VoltageCommand

QOS = QoSProfile(depth=10)


def echo(seconds: float) -> None:
    """Answer pings for ``seconds``."""
    node = Node("bench_echo")
    pub = node.create_publisher(VoltageCommand, "bench/pong", QOS)

    def on_ping(msg: Displacement) -> None:
        answer = VoltageCommand()
        answer.header = msg.header
        pub.publish(answer)

    node.create_subscription(Displacement, "bench/ping", on_ping, QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # stopped by the benchmark once the pings are done


def ping(count: int) -> None:
    """Send ``count`` pings, each after the previous pong; print the round trips as JSON."""
    node = Node("bench_ping")
    pub = node.create_publisher(Displacement, "bench/ping", QOS)
    rtts: list[float] = []
    sent = {"k": 0, "t": 0.0}

    def send() -> None:
        msg = Displacement()
        msg.header.stamp.nanosec = sent["k"]
        sent["t"] = time.perf_counter()
        pub.publish(msg)

    def on_pong(_: VoltageCommand) -> None:
        rtts.append(time.perf_counter() - sent["t"])
        sent["k"] += 1
        if sent["k"] < count:
            send()

    node.create_subscription(VoltageCommand, "bench/pong", on_pong, QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 10.0
    while node.count_subscribers("bench/ping") == 0 or node.count_publishers("bench/pong") == 0:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            sys.exit("ping: no echo process found")
    # let discovery settle on both sides before timing
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.05)
    start = time.monotonic()
    send()
    while len(rtts) < count and time.monotonic() - start < 60.0:
        executor.spin_once(timeout_sec=0.1)
    elapsed = time.monotonic() - start
    r = np.asarray(rtts)
    print(
        json.dumps(
            {
                "round_trips": int(r.size),
                "rtt_median": float(np.median(r)),
                "rtt_p99": float(np.percentile(r, 99)),
                "rate": r.size / elapsed,
            }
        )
    )


def main() -> None:
    """``echo SECONDS`` or ``ping COUNT``."""
    rclpy.init()
    try:
        if sys.argv[1] == "echo":
            echo(float(sys.argv[2]))
        else:
            ping(int(sys.argv[2]))
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
