"""``play``: a recorded run played into the recorder gives a bag that holds the same messages,
byte for byte and in order, without the voltage commands unless they are named; played into
``tracking_monitor``, the figures ``metrics`` gives for the bag."""

from __future__ import annotations

import bisect
import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from rosgraph_msgs.msg import Clock as ClockMsg

from dea_controller.analysis.bag_metrics import bag_metrics
from dea_controller.experiments.processes import NodeProcess, find_executable, ros_arguments
from dea_controller.experiments.run_monitor import BackgroundNode, RunMonitor
from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.experiments.sweep_run import SweepOptions
from dea_controller.experiments.sweep_schedule import run_sweep
from dea_interfaces.contract import TRACKING_ERRORS_TOPIC
from dea_interfaces.msg import Reference, TrackingErrors
from dea_interfaces.qos import REFERENCE_QOS, TRACKING_ERRORS_QOS
from loop_bags import write_loop_bag

from .harness import env_for, new_domain_id

pytestmark = pytest.mark.lockstep  # nothing it proves depends on timing

COMMAND = "/dea/voltage_command"


def recorded(bag: Path) -> dict[str, list[bytes]]:
    """Per topic, the serialized messages of a bag in log-time order (read with mcap)."""
    (mcap_file,) = bag.glob("*.mcap")
    topics: dict[str, list[bytes]] = {}
    with mcap_file.open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=True):
            topics.setdefault(channel.topic, []).append(message.data)
    return topics


@pytest.fixture(scope="module")
def source_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded lockstep run: PBSMC on a 4 Hz sine, 2.25 s."""
    out = tmp_path_factory.mktemp("source")
    (result,) = run_sweep(
        [RunSpec("pbsmc", "sine", 0.25, 2.25)],
        out,
        SweepOptions(),
        domain_base=new_domain_id(),
        out=sys.stdout,
    )
    assert result.error is None, result.error
    return Path(result.bag)


REPO = Path(__file__).resolve().parents[2]
ROS2 = str(REPO / "tools" / "bin" / "ros2")  # the stand-in: ros2 bag play/record/info


def play_into_recorder(
    source: Path,
    workdir: Path,
    play_args: list[str],
    played_topics: set[str],
    *,
    through_ros2: bool = False,
) -> tuple[dict[str, list[bytes]], str]:
    """Play ``source`` into a recorder on a domain of its own, until the recorder holds all of
    ``played_topics``; (the new bag's topics, the player's output). ``through_ros2``: both
    started as ``ros2 bag record`` / ``ros2 bag play`` (the stand-in), else as
    dea_controller's recorder and play."""
    domain = new_domain_id()
    env = {**os.environ, **env_for(domain)}
    bag = workdir / "replayed"
    monitor = RunMonitor(domain)
    if through_ros2:
        record = [ROS2, "bag", "record", "-o", str(bag), "-s", "mcap"]
        play = [ROS2, "bag", "play"]
    else:
        recorder_exe = str(find_executable("dea_controller", "recorder"))
        record = [recorder_exe, *ros_arguments({"output": str(bag)})]
        play = [str(find_executable("dea_controller", "play"))]
    log = (workdir / "recorder.log").open("wb")
    recorder = subprocess.Popen(record, stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        # every played topic subscribed first: nothing goes out before the recorder hears it
        played = subprocess.run(
            [*play, str(source), "--wait-for-subscribers", *play_args],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
            check=False,
        )
        output = played.stdout + played.stderr
        assert played.returncode == 0, output
        wanted = {t: len(m) for t, m in recorded(source).items() if t in played_topics}
        status = monitor.wait_for_status(
            lambda s: all(s.messages.get(t, 0) >= n for t, n in wanted.items()), timeout=60.0
        )
        assert status is not None, f"{monitor.status}"
    finally:
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=30) == 0, (workdir / "recorder.log").read_text()
        log.close()
        monitor.close()
    return recorded(bag), output


def test_a_played_bag_records_back_the_same_messages_without_the_commands(
    source_bag: Path, tmp_path: Path
) -> None:
    """``ros2 bag play`` at 4x the recorded pace into ``ros2 bag record`` (the stand-in's
    verbs): every topic but the voltage commands comes back with the same bytes in the same
    order; the player says it left the commands out."""
    source = recorded(source_bag)
    assert len(source[COMMAND]) > 1000
    replayed, output = play_into_recorder(
        source_bag, tmp_path, ["--rate", "4"], set(source) - {COMMAND}, through_ros2=True
    )
    assert "not playing /dea/voltage_command" in output
    assert COMMAND not in replayed or not replayed[COMMAND]
    for topic, data in source.items():
        if topic != COMMAND:
            assert replayed.get(topic) == data, topic


def test_a_command_topic_is_played_only_when_named(source_bag: Path, tmp_path: Path) -> None:
    """``--topics dea/voltage_command`` at an unpaced rate: exactly the recorded commands."""
    replayed, output = play_into_recorder(
        source_bag, tmp_path, ["--rate", "inf", "--topics", "dea/voltage_command"], {COMMAND}
    )
    assert "not playing" not in output
    assert replayed[COMMAND] == recorded(source_bag)[COMMAND]
    assert set(t for t, m in replayed.items() if m) == {COMMAND}


def test_ros2_bag_info_lists_the_topics_with_their_counts_and_qos(source_bag: Path) -> None:
    """The stand-in's ``ros2 bag info``: one line per topic with the recorded count."""
    info = subprocess.run(
        [ROS2, "bag", "info", str(source_bag)], capture_output=True, text=True, check=False
    )
    assert info.returncode == 0, info.stderr
    for topic, data in recorded(source_bag).items():
        assert f"Topic: {topic} |" in info.stdout
        assert f"| Count: {len(data)} |" in info.stdout
    assert "reliable, transient_local" in info.stdout  # the reference's offered QoS
    missing = subprocess.run(
        [ROS2, "bag", "info", str(source_bag / "nothing")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert missing.returncode == 1
    assert "not a bag directory" in missing.stderr


def play(bag: Path, args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    """dea_controller's ``play`` of ``bag`` with ``args``, its output captured."""
    return subprocess.run(
        [str(find_executable("dea_controller", "play")), str(bag), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )


def test_the_tracking_monitor_on_a_played_bag_gives_the_bags_metrics(
    source_bag: Path, tmp_path: Path
) -> None:
    """The reference and the displacement played into ``tracking_monitor``: one message per
    whole period, and the last one's window e_m / e_rms are what ``metrics`` gives for the bag;
    /diagnostics warns for a period above ``warn_e_m`` (here 1 %, below PBSMC's 4 Hz figure)."""
    domain = new_domain_id()
    env = {**os.environ, **env_for(domain)}
    expected = bag_metrics(source_bag)
    last_period = round(expected.window_end / 0.25 - 0.5)  # the window's last whole period
    errors: list[Any] = []
    levels: list[int] = []
    arrived = threading.Condition()

    def keep(target: list[Any], value: Callable[[Any], Any]) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with arrived:
                target.append(value(msg))
                arrived.notify_all()

        return callback

    listener = BackgroundNode("test_listener", domain)
    subscriptions = [
        listener.node.create_subscription(
            TrackingErrors, TRACKING_ERRORS_TOPIC, keep(errors, lambda m: m), TRACKING_ERRORS_QOS
        ),
        listener.node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            keep(levels, lambda m: next(ord(s.level) for s in m.status)),
            100,
        ),
    ]
    monitor = NodeProcess(
        "dea_controller",
        "tracking_monitor",
        {"period": 0.25, "warn_e_m": 1.0},
        log_path=tmp_path / "monitor.log",
        env=env_for(domain),
    )
    try:
        # this listener matched with the monitor's publishers before anything is played
        deadline = time.monotonic() + 30.0
        while not all(sub.get_publisher_count() > 0 for sub in subscriptions):
            assert time.monotonic() < deadline, monitor.output()
            time.sleep(0.02)
        played = play(
            source_bag,
            [
                "--rate",
                "4",
                "--wait-for-subscribers",
                "--topics",
                "dea/reference",
                "dea/displacement",
            ],
            env,
        )
        assert played.returncode == 0, played.stdout + played.stderr
        with arrived:
            assert arrived.wait_for(
                lambda: any(e.period_index == last_period for e in errors), timeout=30.0
            ), (errors[-1:], monitor.output())
    finally:
        monitor.stop()
        listener.close()
    last = next(e for e in errors if e.period_index == last_period)
    assert last.e_m == pytest.approx(expected.e_m, rel=1e-9)
    assert last.e_rms == pytest.approx(expected.e_rms, rel=1e-9)
    assert last.samples == expected.samples
    assert [e.period_index for e in errors] == list(range(last_period + 1))
    assert math.isnan(errors[0].e_m)  # the first period is outside the window
    assert ord(DiagnosticStatus.WARN) in levels


def test_clock_follows_the_bags_time(source_bag: Path, tmp_path: Path) -> None:
    """``--clock 100``: /clock on the bag's time, non-decreasing, within its span, at most 100
    per second of it, and a tick at most 10 ms (of the bag) before each message."""
    domain = new_domain_id()
    clocks: list[int] = []
    references: list[int] = []
    arrived = threading.Condition()
    listener = BackgroundNode("test_listener", domain)

    def keep(target: list[int], stamp: Callable[[Any], Any]) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with arrived:
                target.append(stamp(msg).sec * 1_000_000_000 + stamp(msg).nanosec)
                arrived.notify_all()

        return callback

    listener.node.create_subscription(ClockMsg, "/clock", keep(clocks, lambda m: m.clock), 10_000)
    listener.node.create_subscription(
        Reference, "dea/reference", keep(references, lambda m: m.header.stamp), REFERENCE_QOS
    )
    expected = len(recorded(source_bag)["/dea/reference"])
    try:
        played = play(
            source_bag,
            [
                "--clock",
                "100",
                "--rate",
                "2",
                "--wait-for-subscribers",
                "--topics",
                "dea/reference",
            ],
            {**os.environ, **env_for(domain)},
        )
        assert played.returncode == 0, played.stdout + played.stderr
        with arrived:
            assert arrived.wait_for(lambda: len(references) >= expected, timeout=30.0)
    finally:
        listener.close()
    (mcap_file,) = source_bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        times = [
            m.log_time for _, _, m in make_reader(stream).iter_messages(topics=["/dea/reference"])
        ]
    assert clocks == sorted(clocks)
    assert min(times) <= clocks[0]
    assert clocks[-1] <= max(times)
    # never faster than 100 Hz of bag time, and every message preceded by a tick of at most a
    # period before it (the ticks between messages follow the player's timer, which a loaded
    # machine delays: their count is not a property)
    period = 10_000_000
    assert all(b - a >= period for a, b in itertools.pairwise(clocks)), clocks[:20]
    for t in times:
        before = bisect.bisect_right(clocks, t)
        assert before > 0, t
        assert t - clocks[before - 1] <= period, t


def test_an_empty_bag_plays_as_nothing_and_ends(tmp_path: Path) -> None:
    """A bag with a topic and no message: play says so and exits 0 (it waited forever before)."""
    bag = tmp_path / "empty"
    write_loop_bag(bag, displacement=(np.zeros(0, dtype=np.int64), np.zeros(0)), reference=None)
    played = play(bag, [], {**os.environ, **env_for(new_domain_id())})
    assert played.returncode == 0, played.stdout + played.stderr
    assert "played 0 messages" in played.stdout + played.stderr


def test_a_bag_whose_message_definition_changed_is_refused_with_the_reason(
    old_displacement_bag: Path,
) -> None:
    """A Displacement recorded before output_stopped: play exits 2 naming the topic and both
    field lists; with that topic left out (--topics /clock) it plays the rest."""
    env = {**os.environ, **env_for(new_domain_id())}
    refused = play(old_displacement_bag, [], env)
    assert refused.returncode == 2, refused.stdout + refused.stderr
    said = refused.stdout + refused.stderr
    assert "/dea/displacement: its dea_interfaces/msg/Displacement was recorded" in said
    assert "this build's has header, position, output_stopped" in said
    played = play(old_displacement_bag, ["--topics", "/clock"], env)
    assert played.returncode == 0, played.stdout + played.stderr
    assert "played 1 messages" in played.stdout + played.stderr
