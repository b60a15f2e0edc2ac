"""``live_view``: a real WebSocket client of its Foxglove server sees the loop's topics with
their full definitions, and decodes the messages it is served into what was published; the
shipped layout plots fields the view serves."""

from __future__ import annotations

import asyncio
import json
import re
import struct
import time
from pathlib import Path
from typing import Any

import pytest
import websockets
from ament_index_python.packages import get_package_share_directory

from dea_controller.analysis.live_view_node import VIEWED_TYPES
from dea_controller.experiments.processes import NodeProcess
from dea_controller.recording.message_types import typestore_for
from dea_interfaces.contract import DISPLACEMENT_TOPIC, DISPLACEMENT_TYPE, absolute, set_stamp
from dea_interfaces.msg import Displacement

from .harness import env_for, new_domain_id, ros_side

pytestmark = pytest.mark.lockstep  # nothing it proves depends on timing

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # the binary opcode of a served message
SENT = 50  # samples checked after the warm-up


def served_port(node: NodeProcess, timeout: float = 30.0) -> int:
    """The port the node logs once its server is up (it was asked for any free one)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if found := re.search(r"live view: ws://[\d.]+:(\d+)", node.output()):
            return int(found.group(1))
        assert node.returncode is None, node.output()
        time.sleep(0.05)
    pytest.fail(f"no server after {timeout} s:\n{node.output()}")


def sample(k: int) -> Displacement:
    msg = Displacement()
    set_stamp(msg.header.stamp, k * 1_000_000)
    msg.header.frame_id = "dea_laser"
    msg.position = 1e-4 + k * 1e-7
    return msg


def test_a_websocket_client_decodes_the_served_loop_into_what_was_published(
    tmp_path: Path,
) -> None:
    """Every viewed topic advertised as CDR with its ros2msg definition; subscribed to the
    displacement, the client decodes each served message into the sample published, in order."""
    store = typestore_for(VIEWED_TYPES.values())
    domain = new_domain_id()
    node = NodeProcess(
        "dea_controller",
        "live_view",
        {"port": 0},
        log_path=tmp_path / "live_view.log",
        env=env_for(domain),
    )
    try:
        port = served_port(node)
        with ros_side(domain, topics=()) as side:
            publisher = side.publisher(Displacement, DISPLACEMENT_TOPIC)
            side.wait_for_subscribers(DISPLACEMENT_TOPIC)
            decoded = asyncio.run(client(port, store, publisher))
    finally:
        node.stop()
    # the warm-up's last sample, then every one of the checked batch, in order
    positions = [p for _, p in decoded]
    stamps = [s for s, _ in decoded]
    start = stamps.index(1_000_000_000)
    assert stamps[start:] == [(1000 + k) * 1_000_000 for k in range(SENT)]
    assert positions[start:] == [sample(1000 + k).position for k in range(SENT)]


async def client(port: int, store: Any, publisher: Any) -> list[tuple[int, float]]:
    """Connect, check the advertisement, subscribe to the displacement, then publish."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
        channels: dict[str, dict[str, Any]] = {}
        while len(channels) < len(VIEWED_TYPES):
            message = json.loads(await asyncio.wait_for(ws.recv(), 30.0))
            if message.get("op") == "advertise":
                channels |= {c["topic"]: c for c in message["channels"]}
        for topic, msgtype in VIEWED_TYPES.items():
            channel = channels[absolute(topic)]
            assert (channel["encoding"], channel["schemaName"]) == ("cdr", msgtype)
            assert channel["schemaEncoding"] == "ros2msg"
            assert channel["schema"] == store.generate_msgdef(msgtype, ros_version=2)[0]
        displacement = channels[absolute(DISPLACEMENT_TOPIC)]
        await ws.send(
            json.dumps(
                {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": displacement["id"]}]}
            )
        )
        decoded: list[tuple[int, float]] = []

        async def take(until_stamp: int, timeout: float) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                try:
                    frame = await asyncio.wait_for(ws.recv(), max(deadline - time.monotonic(), 0))
                except TimeoutError:
                    return False
                if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                    (subscription,) = struct.unpack_from("<I", frame, 1)
                    assert subscription == 7
                    msg = store.deserialize_cdr(frame[13:], DISPLACEMENT_TYPE)
                    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                    decoded.append((stamp, msg.position))
                    if stamp >= until_stamp:
                        return True
            return False

        # warm-up: discovery is not symmetric in time, so send until one comes through
        for k in range(1000):
            publisher.publish(sample(k))
            if await take(k * 1_000_000, 0.2):
                break
        else:
            pytest.fail("nothing came through the live view")
        # the checked batch, after one more sample the client saw (stamp 1 s)
        publisher.publish(sample(1000))
        assert await take(1_000_000_000, 10.0)
        for k in range(1, SENT):
            publisher.publish(sample(1000 + k))
        assert await take((1000 + SENT - 1) * 1_000_000, 30.0), decoded[-3:]
        return decoded


def test_the_shipped_layout_plots_fields_the_view_serves() -> None:
    """Every path of foxglove_layout.json is a viewed topic and a field of its type."""
    share = Path(get_package_share_directory("dea_controller"))
    layout = json.loads((share / "config" / "foxglove_layout.json").read_text())
    store = typestore_for(VIEWED_TYPES.values())
    by_topic = {absolute(t): m for t, m in VIEWED_TYPES.items()}
    paths = [p["value"] for panel in layout["configById"].values() for p in panel["paths"]]
    assert len(paths) >= 10
    for path in paths:
        topic, _, field = path.partition(".")
        assert topic in by_topic, path
        fields = [name for name, _ in store.fielddefs[by_topic[topic]][1]]
        assert field in fields, path
    panels = set(layout["configById"])
    placed = re.findall(r'"(Plot![a-z_]+)"', json.dumps(layout["layout"]))
    assert set(placed) == panels
