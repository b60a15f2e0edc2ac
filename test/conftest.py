"""Shared test set-up: the workspace's packages come from install/ (``source env.sh``)."""

from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dea_interfaces.blas_threads import limit_blas_threads

# the tests step the plant in this process, as a node would: with one BLAS thread
limit_blas_threads()


@pytest.fixture
def old_displacement_bag(tmp_path: Path) -> Path:
    """A bag (MCAP, written by rosbags) of one /dea/displacement and one /clock message, its
    Displacement of the definition before ``output_stopped`` was added to it."""
    store = get_typestore(Stores.ROS2_JAZZY)
    old = "std_msgs/Header header\nfloat64 position\n"
    store.register(get_types_from_msg(old, "dea_interfaces/msg/Displacement"))
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="laser")
    path = tmp_path / "old_bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, msgtype, message in (
            (
                "/dea/displacement",
                "dea_interfaces/msg/Displacement",
                {"header": header, "position": 0.0},
            ),
            ("/clock", "rosgraph_msgs/msg/Clock", {"clock": stamp}),
        ):
            connection = writer.add_connection(topic, msgtype, typestore=store)
            data = store.serialize_cdr(types[msgtype](**message), msgtype)
            writer.write(connection, 0, data)
    return path
