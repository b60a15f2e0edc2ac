"""What ``play`` publishes from a bag: which topics (never a command unless named), the bytes
and times as recorded, in order, and when each is due."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from dea_controller.recording.bag_reader import BagError
from dea_controller.recording.playback import (
    COMMAND_TOPICS,
    bag_topics,
    changed_definitions,
    check_rate,
    choose_topics,
    due_after,
    messages,
)
from loop_bags import write_loop_bag

OLD_DISPLACEMENT = "std_msgs/Header header\nfloat64 position\n"  # test/conftest.py's
DISPLACEMENT, REFERENCE, COMMAND = "/dea/displacement", "/dea/reference", "/dea/voltage_command"


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    """50 samples at 1 kHz with their commands, and 6 reference samples at 100 Hz."""
    t_ns = np.arange(50, dtype=np.int64) * 1_000_000
    t_ref = np.arange(6, dtype=np.int64) * 10_000_000
    path = tmp_path / "run"
    write_loop_bag(
        path,
        displacement=(t_ns, 1e-4 + 1e-6 * np.arange(50)),
        reference=(t_ref, np.full(6, 1e-4), np.zeros(6)),
        voltage=(t_ns, 1000.0 + np.arange(50)),
    )
    return path


def test_the_commands_are_withheld_unless_named(bag: Path) -> None:
    """By default every topic but the voltage command (said as withheld); named topics are
    played exactly, the command too; a topic the bag lacks is refused by name."""
    topics = bag_topics(bag)
    assert set(topics) == {DISPLACEMENT, REFERENCE, COMMAND}
    assert topics[DISPLACEMENT].count == 50
    assert topics[DISPLACEMENT].msgtype == "dea_interfaces/msg/Displacement"
    assert choose_topics(topics) == ([DISPLACEMENT, REFERENCE], [COMMAND])
    assert COMMAND in COMMAND_TOPICS
    assert choose_topics(topics, ["dea/voltage_command", DISPLACEMENT]) == (
        [DISPLACEMENT, COMMAND],
        [],
    )
    with pytest.raises(ValueError, match="not in the bag: /dea/applied_voltage"):
        choose_topics(topics, ["dea/applied_voltage"])


def test_a_topic_whose_message_definition_changed_since_it_was_recorded_is_refused(
    bag: Path, old_displacement_bag: Path
) -> None:
    """A Displacement recorded before output_stopped was added: its bytes would not decode in
    this build's nodes, so it is refused with both field lists; the same build's bag, and the
    old bag's other topic, are not."""
    assert changed_definitions(bag_topics(bag), sorted(bag_topics(bag))) == []
    topics = bag_topics(old_displacement_bag)
    assert topics[DISPLACEMENT].definition.startswith(OLD_DISPLACEMENT)
    (reason,) = changed_definitions(topics, [DISPLACEMENT, "/clock"])
    assert reason.startswith(f"{DISPLACEMENT}: its dea_interfaces/msg/Displacement was recorded")
    assert "fields header, position;" in reason
    assert "has header, position, output_stopped" in reason
    assert changed_definitions(topics, ["/clock"]) == []


def test_a_recorded_definition_that_cannot_be_parsed_is_refused_not_a_crash(bag: Path) -> None:
    """A topic whose recorded definition is garbage (a damaged bag): a reason naming it and the
    parser's complaint, instead of rosbags' exception out of play."""
    topics = dict(bag_topics(bag))
    topics[DISPLACEMENT] = dataclasses.replace(topics[DISPLACEMENT], definition="%%%\n")
    (reason,) = changed_definitions(topics, [DISPLACEMENT, REFERENCE])
    assert reason.startswith(f"{DISPLACEMENT}: the dea_interfaces/msg/Displacement definition")
    assert "cannot be read (TypesysError: Could not parse:" in reason


def test_the_messages_are_the_recorded_bytes_in_time_order(bag: Path) -> None:
    """The played bytes and times of each topic are those an independent MCAP reader finds."""
    played = list(messages(bag, [DISPLACEMENT, REFERENCE]))
    times = [t for _, t, _ in played]
    assert times == sorted(times)
    assert len(played) == 56
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        recorded = [
            (channel.topic, message.log_time, message.data)
            for _, channel, message in make_reader(stream).iter_messages(
                topics=[DISPLACEMENT, REFERENCE]
            )
        ]
    assert sorted(played) == sorted(recorded)


def test_each_message_is_due_at_its_recorded_time_over_the_rate() -> None:
    assert due_after(3_000_000_000, 1_000_000_000, 1.0) == pytest.approx(2.0)
    assert due_after(3_000_000_000, 1_000_000_000, 4.0) == pytest.approx(0.5)
    assert due_after(3_000_000_000, 1_000_000_000, math.inf) == 0.0
    assert check_rate(math.inf) == math.inf
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="rate must be > 0"):
            check_rate(bad)


def test_what_is_not_a_finished_bag_is_refused_with_the_reason(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="not a bag directory"):
        bag_topics(tmp_path / "nothing")
