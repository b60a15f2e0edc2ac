"""Bare two-process rclpy ping-pong: the floor under the loop's latency (used by loop_bench).

``ping_pong.py echo --seconds S`` answers every ``Displacement`` on ``bench/ping`` with a
``VoltageCommand`` carrying its stamp on ``bench/pong``. ``ping_pong.py ping --count N`` sends
N pings and prints one JSON line with the round trips: one at a time, each after the previous
pong (the ceiling of a lockstep loop), or with ``--rate R`` one every 1/R s of the steady clock
whatever came back (as the plant samples on the wall clock). Same message types, QoS, executor
(``--executor``, as the nodes' ``executor`` parameter) and scheduling
(``--realtime-priority``) as the loop, none of its computation. The round trips also go to
``bench/results/ping_pong.json`` and ``.md`` (not with ``--no-results``, as loop_bench runs it).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from bench_results import Figure, write_results
from dea_interfaces.contract import set_stamp, stamp_to_ns
from dea_interfaces.loop_timing import latency_histogram
from dea_interfaces.msg import Displacement, VoltageCommand
from dea_interfaces.node_runtime import apply_realtime_priority, declare_parameters, spin_until
from dea_interfaces.parameters import EXECUTORS, REALTIME_PRIORITY, REALTIME_PRIORITY_PARAMETER
from dea_interfaces.qos import LATEST_QOS

_WARM_UP = 200  # round trips left out of the figures (discovery and caches settling)
_RESEND_AFTER = 0.1  # s: one at a time, a ping unanswered this long is sent again


def make_node(name: str, priority: int) -> Node:
    """A node with the loop's ``realtime_priority`` parameter, applied."""
    node = Node(
        name,
        parameter_overrides=[Parameter(REALTIME_PRIORITY_PARAMETER, value=priority)],
    )
    declare_parameters(node, (REALTIME_PRIORITY,))  # refuses a priority outside 0-99
    apply_realtime_priority(node)
    return node


def echo(args: argparse.Namespace) -> None:
    """Answer pings for ``args.seconds``."""
    node = make_node("bench_echo", args.realtime_priority)
    pub = node.create_publisher(VoltageCommand, "bench/pong", LATEST_QOS)

    def on_ping(msg: Displacement) -> None:
        answer = VoltageCommand()
        answer.header = msg.header
        pub.publish(answer)

    node.create_subscription(Displacement, "bench/ping", on_ping, LATEST_QOS)
    end = time.monotonic() + args.seconds
    spin_until(node, args.executor, lambda: time.monotonic() > end)


def ping(args: argparse.Namespace) -> None:
    """Send ``args.count`` pings; print the round trips as JSON."""
    node = make_node("bench_ping", args.realtime_priority)
    pub = node.create_publisher(Displacement, "bench/ping", LATEST_QOS)
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    sent: dict[int, float] = {}
    rtts: list[float] = []
    state = {"sent": 0, "ready": False, "start": 0.0, "end": 0.0, "last": 0.0}

    def send() -> None:
        if state["sent"] >= args.count + _WARM_UP:
            return
        msg = Displacement()
        now = time.monotonic()
        stamp = steady.now().nanoseconds
        set_stamp(msg.header.stamp, stamp)
        sent[stamp] = now
        state["last"] = now
        state["sent"] += 1
        if state["sent"] == _WARM_UP + 1:
            state["start"] = now
        pub.publish(msg)

    def on_pong(msg: VoltageCommand) -> None:
        sent_at = sent.pop(stamp_to_ns(msg.header.stamp), None)
        if sent_at is None:
            return
        now = time.monotonic()
        rtts.append(now - sent_at)
        state["end"] = now
        if not args.rate:
            send()

    def matched() -> bool:
        return bool(pub.get_subscription_count() > 0 and pong.get_publisher_count() > 0)

    def tick() -> None:
        if not state["ready"]:
            state["ready"] = matched()
            if state["ready"] and not args.rate:
                send()
        elif args.rate:
            send()
        elif sent and time.monotonic() - max(sent.values()) > _RESEND_AFTER:
            # one at a time: a ping or pong lost while discovery settled stops the chain
            sent.clear()
            state["sent"] -= 1
            send()

    pong = node.create_subscription(VoltageCommand, "bench/pong", on_pong, LATEST_QOS)
    node.create_timer(1.0 / args.rate if args.rate else _RESEND_AFTER / 2, tick, clock=steady)
    deadline = time.monotonic() + 60.0
    total = args.count + _WARM_UP

    def done() -> bool:
        now = time.monotonic()
        # paced, a pong may never come (keep-last-1, as in the loop): the last ping's period
        # and _RESEND_AFTER more, then it counts as late
        all_sent = state["sent"] >= total and now - state["last"] > _RESEND_AFTER
        return len(rtts) >= total or all_sent or now > deadline

    spin_until(node, args.executor, done)
    r = np.asarray(rtts[_WARM_UP:])
    if r.size == 0:
        sys.exit("ping: no pong came back (is the echo running on this ROS_DOMAIN_ID?)")
    period = 1.0 / args.rate if args.rate else float("nan")
    elapsed = state["end"] - state["start"]
    result = {
        "executor": args.executor,
        "rate_asked": args.rate,
        "realtime_priority": args.realtime_priority,
        "sent": state["sent"] - _WARM_UP,
        "round_trips": int(r.size),
        "rtt_median": float(np.median(r)),
        "rtt_p99": float(np.percentile(r, 99)),
        "rtt_p999": float(np.percentile(r, 99.9)),
        "rtt_max": float(np.max(r)),
        # a ping never answered is a miss too
        "within_period": (
            float(np.count_nonzero(r <= period)) / (state["sent"] - _WARM_UP)
            if args.rate
            else float("nan")
        ),
        "rate": r.size / elapsed if elapsed > 0 else float("nan"),
        "latency_histogram": latency_histogram(r),
    }
    if not args.no_results:
        write_results(
            "ping_pong",
            [
                Figure("round trip median", result["rtt_median"], "s"),
                Figure("round trip p99", result["rtt_p99"], "s"),
                Figure("round trip p99.9", result["rtt_p999"], "s"),
                Figure("round trip max", result["rtt_max"], "s"),
                Figure("round trips per second", result["rate"], "1/s"),
                Figure("pongs within one period", result["within_period"], "1", why="not paced"),
            ],
            details=result,
            note="The floor under the loop's latency (loop_bench.py measures it beside the loop).",
        )
    print(json.dumps(result))  # the last line: what loop_bench.py reads


def main() -> None:
    """``echo --seconds S`` or ``ping --count N [--rate R]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=("echo", "ping"))
    parser.add_argument("--seconds", type=float, default=60.0, help="echo: how long to answer")
    parser.add_argument("--count", type=int, default=5000, help="ping: round trips to measure")
    parser.add_argument(
        "--rate",
        type=float,
        default=0.0,
        help="ping: pings per second (0: each after the previous pong)",
    )
    parser.add_argument("--executor", choices=EXECUTORS, default=EXECUTORS[0])
    parser.add_argument("--realtime-priority", type=int, default=0, help="SCHED_FIFO 1-99, 0 = off")
    parser.add_argument(
        "--no-results",
        action="store_true",
        help="ping: write no bench/results file (for loop_bench.py, whose results hold these)",
    )
    args = parser.parse_args()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        (echo if args.role == "echo" else ping)(args)
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
