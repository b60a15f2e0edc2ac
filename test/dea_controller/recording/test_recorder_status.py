"""The recorder's /diagnostics status, taken apart by its readers (ROS-free)."""

from __future__ import annotations

from dea_controller.recording.recorder_status import (
    LAST_STAMP_KEY,
    LOST_KEY,
    MESSAGES_KEY,
    PARAMETERS_KEY,
    PUBLISHERS_KEY,
    parse_status,
)


def test_counts_per_topic_come_back_by_prefix_and_other_keys_are_ignored() -> None:
    pairs = [
        (MESSAGES_KEY + "/dea/displacement", "3001"),
        (MESSAGES_KEY + "/dea/reference", "351"),
        (LAST_STAMP_KEY + "/dea/displacement", "3000000000"),
        (PUBLISHERS_KEY + "/dea/displacement", "1"),
        (PARAMETERS_KEY + "plant_sim", "31"),
        (LOST_KEY + "/dea/displacement", "2"),  # the recorder's own business
        ("bag", "/tmp/run_0"),
    ]
    status = parse_status(pairs, reports=7)
    assert status.messages == {"/dea/displacement": 3001, "/dea/reference": 351}
    assert status.last_stamp_ns == {"/dea/displacement": 3_000_000_000}
    assert status.publishers == {"/dea/displacement": 1}
    assert status.parameters == {"plant_sim": 31}  # whose parameters the bag holds
    assert status.reports == 7
