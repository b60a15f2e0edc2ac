"""``ros2 run dea_controller play BAG [--rate R] [--clock [HZ]] [--topics T ...] [--loop]``.

Publishes a recorded bag back onto its topics, as ``ros2 bag play`` does: each message as it
was recorded (serialized, never decoded), with its topic's recorded QoS
(:func:`~dea_controller.recording.ros_conversions.played_qos`), on the recorded timeline
scaled by ``--rate`` (``inf``: as fast as they go out). ``--clock`` publishes ``/clock`` on the
bag's time, so that nodes with ``use_sim_time`` run on it. Command topics (a voltage command,
an emergency stop: they would act on a live rig) are never played unless ``--topics`` names
them; the node says which it left out. What is played is chosen by
:mod:`dea_controller.recording.playback` (ROS-free).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMsg

from dea_controller.recording.bag_reader import BagError
from dea_controller.recording.playback import (
    bag_topics,
    changed_definitions,
    check_rate,
    choose_topics,
    due_after,
    messages,
)
from dea_controller.recording.ros_conversions import message_class, played_qos
from dea_interfaces.contract import set_stamp
from dea_interfaces.node_runtime import NodeStartError, run_node

TICK = 1e-3  # s between looks at what is due (the timeline's resolution)
BATCH = 2000  # messages published per look at most: the executor still sees a stop request

CLOCK_DEPTH = 100


@dataclass(frozen=True)
class PlayOptions:
    """What ``play`` was asked to do."""

    bag: Path
    rate: float = 1.0  # x the recorded pace; inf: unpaced
    clock_rate: float = 0.0  # Hz of /clock on the bag's time; 0: no /clock
    topics: tuple[str, ...] | None = None  # None: every topic but the commands
    loop: bool = False
    wait_for_subscribers: bool = False  # start once every played topic has a subscriber


class PlayNode(Node):
    """Publishes the bag's messages when they are due; ``finished`` once the last is out."""

    def __init__(self, options: PlayOptions) -> None:
        """Open the bag and create a publisher per played topic; NodeStartError says why not."""
        super().__init__("bag_player")
        self._options = options
        try:
            available = bag_topics(options.bag)
            self._topics, withheld = choose_topics(available, options.topics)
        except (BagError, ValueError) as error:
            raise NodeStartError(str(error)) from error
        changed = changed_definitions(available, self._topics)
        if changed:
            raise NodeStartError("; ".join(changed))
        for topic in withheld:
            self.get_logger().warning(
                f"not playing {topic}: a command topic, which would act on a live rig "
                "(name it in --topics to play it)"
            )
        self._played_pubs = {}
        for topic in self._topics:
            try:
                cls = message_class(available[topic].msgtype)
            except (ImportError, AttributeError, ValueError) as error:
                msg = f"{topic}: no message type {available[topic].msgtype} here ({error})"
                raise NodeStartError(msg) from error
            qos = played_qos(available[topic].offered_qos)
            self._played_pubs[topic] = self.create_publisher(cls, topic, qos)
        self._clock_pub = (
            # a second of ticks at 100 Hz: a reliable reader that lags a little (a recorder of
            # /clock) still gets each one; rclpy's own time source reads it best-effort, depth 1
            self.create_publisher(ClockMsg, "/clock", QoSProfile(depth=CLOCK_DEPTH))
            if options.clock_rate > 0.0
            else None
        )
        self._clock_period_ns = round(1e9 / options.clock_rate) if options.clock_rate else 0
        self._last_clock_ns: int | None = None
        self.played = 0
        self.finished = False  # run_node stops the node once it is set
        self.acknowledge_on_exit = True  # the last messages reach their readers before the exit
        self._pending: Iterator[tuple[str, int, bytes]] = iter(())
        self._next: tuple[str, int, bytes] | None = None
        self._first_ns = 0
        self._started_at: float | None = None
        self._began_at: float | None = None
        self._rewind()
        total = sum(available[t].count for t in self._topics)
        self.get_logger().info(
            f"playing {total} messages on {len(self._topics)} topics at rate {options.rate:g}"
            + (
                " (once every played topic has a subscriber)"
                if options.wait_for_subscribers
                else ""
            )
        )
        self.create_timer(TICK, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _rewind(self) -> None:
        self._pending = messages(self._options.bag, self._topics)
        self._next = next(self._pending, None)
        self._started_at = None

    def _ready(self) -> bool:
        if not self._options.wait_for_subscribers:
            return True
        return all(p.get_subscription_count() > 0 for p in self._played_pubs.values())

    def _tick(self) -> None:
        if self.finished:
            return
        if self._next is None:  # an empty bag (or topics without messages): nothing to play
            self._finish()
            return
        if self._started_at is None:
            if not self._ready():
                return
            self._started_at = time.monotonic()
            self._began_at = self._began_at or self._started_at
            self._first_ns = self._next[1]
        elapsed = time.monotonic() - self._started_at
        rate = self._options.rate
        if math.isfinite(rate):  # the bag's time now, on the clock's own beat
            now_ns = self._first_ns + round(elapsed * rate * 1e9)
            self._publish_clock(min(now_ns, self._next[1]))
        for _ in range(BATCH):
            if self._next is None or due_after(self._next[1], self._first_ns, rate) > elapsed:
                break
            topic, time_ns, data = self._next
            self._publish_clock(time_ns)
            self._played_pubs[topic].publish(data)
            self.played += 1
            self._next = next(self._pending, None)
        if self._next is None:
            if self._options.loop:
                self._rewind()
            else:
                self._finish()

    def _publish_clock(self, time_ns: int) -> None:
        if self._clock_pub is None:
            return
        if self._last_clock_ns is None or time_ns - self._last_clock_ns >= self._clock_period_ns:
            clock = ClockMsg()
            set_stamp(clock.clock, time_ns)
            self._clock_pub.publish(clock)
            self._last_clock_ns = time_ns

    def _finish(self) -> None:
        self.finished = True
        if self._began_at is None:
            self.get_logger().info("played 0 messages: the bag holds none on the played topics")
            return
        seconds = time.monotonic() - self._began_at
        per_second = self.played / seconds if seconds > 0.0 else math.inf
        self.get_logger().info(
            f"played {self.played} messages in {seconds:.3f} s ({per_second:.0f} messages/s)"
        )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="play",
        description="Publish a recorded bag back onto its topics (as ros2 bag play does); "
        "command topics only if --topics names them.",
    )
    parser.add_argument("bag", type=Path, help="a rosbag2 bag directory")
    parser.add_argument(
        "--rate", type=float, default=1.0, help="x the recorded pace (inf: as fast as possible)"
    )
    parser.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=40.0,
        default=0.0,
        metavar="HZ",
        help="publish /clock on the bag's time, HZ times per second of it (default 40)",
    )
    parser.add_argument(
        "--topics", nargs="+", help="play only these (a command topic only if named here)"
    )
    parser.add_argument("--loop", action="store_true", help="start over at the end, until stopped")
    parser.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="start once every played topic has a subscriber matched",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``play``; exit status 2 with the reason for a bad request."""
    args_in = list(sys.argv if argv is None else ["play", *argv])
    args = _parser().parse_args(remove_ros_args(args_in)[1:])
    try:
        check_rate(args.rate)
        if not (math.isfinite(args.clock) and args.clock >= 0.0):
            msg = f"--clock must be a rate in Hz > 0, got {args.clock!r}"
            raise ValueError(msg)
    except ValueError as error:
        print(f"play: {error}", file=sys.stderr)
        return 2
    options = PlayOptions(
        bag=args.bag,
        rate=args.rate,
        clock_rate=args.clock,
        topics=tuple(args.topics) if args.topics else None,
        loop=args.loop,
        wait_for_subscribers=args.wait_for_subscribers,
    )
    return run_node(lambda: PlayNode(options), args_in)
