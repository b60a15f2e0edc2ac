"""``ros2 run dea_controller bag_info BAG``: what ``ros2 bag info`` prints of a bag (ROS-free).

Files, size, storage, duration, start and end, message count, and per topic its type, count,
serialization format and the QoS its publishers offered (reliability, durability, depth).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader

from dea_controller.recording.bag_reader import BagError, check_bag


def _when(ns: int) -> str:
    moment = datetime.fromtimestamp(ns * 1e-9, tz=UTC)
    return f"{moment:%b %d %Y %H:%M:%S.%f} UTC ({ns * 1e-9:.9f})"


def _storage(path: Path) -> str:
    info = yaml.safe_load((path / "metadata.yaml").read_text()) or {}
    return str(info.get("rosbag2_bagfile_information", {}).get("storage_identifier", "unknown"))


def describe(path: Path) -> str:
    """The text ``ros2 bag info`` gives for the bag at ``path``; BagError says why not."""
    check_bag(path)
    try:
        with Reader(path) as reader:
            files = sorted(p.name for p in path.iterdir() if p.suffix == ".mcap")
            size = sum((path / f).stat().st_size for f in files)
            lines = [
                f"Files:             {', '.join(files)}",
                f"Bag size:          {size / 1024:.1f} KiB",
                f"Storage id:        {_storage(path)}",
                f"Duration:          {reader.duration * 1e-9:.9f}s",
                f"Start:             {_when(reader.start_time)}",
                f"End:               {_when(reader.end_time)}",
                f"Messages:          {reader.message_count}",
                "Topic information:",
            ]
            for c in sorted(reader.connections, key=lambda c: c.topic):
                qos = getattr(c.ext, "offered_qos_profiles", ()) or ()
                offered = "; ".join(
                    f"{q.reliability.name.lower()}, {q.durability.name.lower()}, depth {q.depth}"
                    for q in qos
                )
                lines.append(
                    f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | "
                    f"Serialization Format: {getattr(c.ext, 'serialization_format', 'cdr')}"
                    + (f" | Offered QoS: {offered}" if offered else "")
                )
    except BagError:
        raise
    except Exception as error:  # rosbags raises its own errors for a bag it cannot read
        raise BagError(f"{path}: {error}") from error
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``bag_info``: exit status 1 with the reason for a bag it cannot read."""
    parser = argparse.ArgumentParser(prog="bag_info", description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="a rosbag2 bag directory")
    args = parser.parse_args(argv)
    try:
        print(describe(args.bag))
    except BagError as error:
        print(f"bag_info: {error}", file=sys.stderr)
        return 1
    return 0
