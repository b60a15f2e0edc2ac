"""The middleware profile every started node gets (processes.middleware_environment)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from dea_controller.experiments.processes import (
    FASTDDS_PROFILE_VARIABLE,
    PUBLICATION_MODE_VARIABLE,
    find_share,
    middleware_environment,
    realtime_environment,
)

NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_installed_profile_is_the_default_participant_profile_with_a_short_announcement() -> (
    None
):
    """The file is Fast DDS XML whose default participant announces every 0.5 s."""
    profile = find_share("dea_interfaces") / "config" / "fastdds_profile.xml"
    root = ET.parse(profile).getroot()
    participant = root.find("dds:profiles/dds:participant", NS)
    assert participant is not None
    assert participant.get("is_default_profile") == "true"
    period = participant.find("dds:rtps/dds:builtin/dds:discovery_config/dds:leaseAnnouncement", NS)
    assert period is not None
    seconds = (
        int(period.findtext("dds:sec", "0", NS))
        + int(period.findtext("dds:nanosec", "0", NS)) * 1e-9
    )
    assert seconds == pytest.approx(0.5)


def test_a_child_gets_the_profile_unless_the_user_chose_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Unset: the installed file; set (even to another file): nothing is overridden."""
    monkeypatch.delenv(FASTDDS_PROFILE_VARIABLE, raising=False)
    chosen = middleware_environment()
    assert chosen == {
        FASTDDS_PROFILE_VARIABLE: str(
            find_share("dea_interfaces") / "config" / "fastdds_profile.xml"
        )
    }
    monkeypatch.setenv(FASTDDS_PROFILE_VARIABLE, "/somewhere/else.xml")
    assert middleware_environment() == {}


def test_a_loop_under_sched_fifo_publishes_asynchronously_unless_the_user_chose(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Asynchronous publication only for a SCHED_FIFO loop (where it measured better), never
    on the default scheduler, and never over a mode the user set."""
    monkeypatch.delenv(PUBLICATION_MODE_VARIABLE, raising=False)
    assert realtime_environment(50) == {PUBLICATION_MODE_VARIABLE: "ASYNCHRONOUS"}
    assert realtime_environment(0) == {}
    monkeypatch.setenv(PUBLICATION_MODE_VARIABLE, "SYNCHRONOUS")
    assert realtime_environment(50) == {}
