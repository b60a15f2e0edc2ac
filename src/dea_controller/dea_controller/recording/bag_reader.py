"""Reading runs back from rosbag2 bags, and recovering a bag whose recorder was killed (ROS-free).

Messages are decoded with the definitions embedded in the bag (rosbags' AnyReader), so neither
this project's message packages nor a ROS install are needed to read a bag, whoever wrote it:
this project's recorder or ``ros2 bag record -s mcap``.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dea_controller.recording.bag_writer import RUN_INFO_FILE, describe_run, open_writer

RECOVER_COMMAND = "ros2 run dea_controller recover_bag"


class BagError(ValueError):
    """A bag that cannot give what was asked of it; the message says why."""


class BagNotClosedError(BagError):
    """A bag directory with an MCAP file but no metadata.yaml: its recorder did not finish."""


def _mcap_files(path: Path) -> list[Path]:
    return sorted(path.glob("*.mcap"))


def check_bag(path: Path) -> None:
    """Raise :class:`BagError` unless ``path`` is a finished rosbag2 bag directory."""
    if not path.is_dir():
        msg = f"{path}: not a bag directory"
        raise BagError(msg)
    if not (path / "metadata.yaml").is_file():
        if _mcap_files(path):
            msg = (
                f"{path}: no metadata.yaml, so the recording was not finished (killed?). "
                f"Recover what it holds with `{RECOVER_COMMAND} {path}` (or `ros2 bag reindex "
                f"{path}` on a ROS install), then read the recovered bag"
            )
            raise BagNotClosedError(msg)
        msg = f"{path}: no metadata.yaml and no .mcap file: not a rosbag2 bag"
        raise BagError(msg)


@dataclass
class BagContents:
    """Decoded fields of some topics of a bag, as arrays, plus what describes the run."""

    path: Path
    fields: dict[str, dict[str, np.ndarray]]  # topic -> field -> values, in log order
    counts: dict[str, int]  # topic -> messages in the bag, of every topic it has
    custom_data: dict[str, str] = field(default_factory=dict)


def read_bag(path: Path, wanted: Mapping[str, Sequence[str]]) -> BagContents:
    """Decode ``wanted`` (topic -> dotted field names, e.g. ``header.stamp.sec``) from a bag.

    Topics absent from the bag are absent from the result's ``fields``; the caller decides
    whether that is an error. Raises :class:`BagError` for something that is not a finished bag.
    """
    check_bag(path)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as error:  # rosbags raises its own error types for broken bags
        msg = f"{path}: cannot be read as a rosbag2 bag: {error}"
        raise BagError(msg) from error
    try:
        counts: dict[str, int] = {}
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        fields: dict[str, dict[str, np.ndarray]] = {}
        for topic, names in wanted.items():
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                continue
            columns: list[list[Any]] = [[] for _ in names]
            getters = [operator.attrgetter(name) for name in names]
            try:
                for connection, _, raw in reader.messages(connections=connections):
                    message = reader.deserialize(raw, connection.msgtype)
                    for column, getter in zip(columns, getters, strict=True):
                        column.append(getter(message))
            except AttributeError as error:
                msg = f"{path}: {topic} lacks a field that was asked for: {error}"
                raise BagError(msg) from error
            except Exception as error:  # rosbags' errors for a corrupt message or file
                msg = f"{path}: {topic} cannot be decoded: {type(error).__name__}: {error}"
                raise BagError(msg) from error
            fields[topic] = {
                name: np.asarray(column) for name, column in zip(names, columns, strict=True)
            }
    finally:
        reader.close()
    return BagContents(path=path, fields=fields, counts=counts, custom_data=_custom_data_of(path))


def _custom_data_of(path: Path) -> dict[str, str]:
    """custom_data of metadata.yaml (rosbag2 keeps it under rosbag2_bagfile_information)."""
    for source in (path / "metadata.yaml", path / RUN_INFO_FILE):
        if source.is_file():
            data = yaml.safe_load(source.read_text(encoding="utf-8")) or {}
            data = data.get("rosbag2_bagfile_information", data) or {}
            custom = data.get("custom_data") or {}
            if custom:
                return {str(k): str(v) for k, v in custom.items()}
    return {}


def node_parameters(contents: BagContents) -> dict[str, dict[str, Any]]:
    """The recorded nodes' parameters (node -> name -> value), if the bag carries them."""
    text = contents.custom_data.get("node_parameters")
    if not text:
        return {}
    data = yaml.safe_load(text) or {}
    return {
        str(node): dict(section.get("ros__parameters", {}))
        for node, section in data.items()
        if isinstance(section, dict)
    }


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` read back from an unfinished bag."""

    output: Path
    counts: dict[str, int]  # topic -> messages recovered
    truncated: bool  # the MCAP file ended inside a record (the lost tail)


def recover_bag(source: Path, output: Path | None = None) -> Recovery:
    """Rewrite the readable part of an unfinished bag (recorder killed) as a finished bag.

    Reads ``source``'s MCAP file record by record (mcap's stream reader) up to the end of the
    last complete chunk, and writes every schema, channel and message it holds to ``output``
    (default ``<source>_recovered``) with the run description of ``run_info.yaml``.
    """
    files = _mcap_files(source)
    if len(files) != 1:
        msg = f"{source}: expected one .mcap file to recover, found {len(files)}"
        raise BagError(msg)
    source = source.resolve()
    output = output or source.with_name(f"{source.name}_recovered")
    if output.exists():
        msg = f"{output} exists: give another --output (nothing is overwritten)"
        raise BagError(msg)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    truncated = False
    with files[0].open("rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except (McapError, EOFError, ValueError, struct.error) as error:
            truncated = True
            del error  # the tail after the last complete record is what the crash cut off
    if not messages:
        msg = (
            f"{source}: nothing to recover, no complete chunk reached the disk (the recording "
            "was cut within its first chunk_period)"
        )
        raise BagError(msg)
    store = get_typestore(Stores.ROS2_JAZZY)
    writer = open_writer(output)
    connections = {}
    for channel_id, channel in sorted(channels.items()):
        schema = schemas[channel.schema_id]
        if schema.name not in store.fielddefs:
            store.register(get_types_from_msg(schema.data.decode("utf-8"), schema.name))
        connections[channel_id] = writer.add_connection(
            channel.topic,
            schema.name,
            msgdef=schema.data.decode("utf-8"),
            rihs01=store.hash_rihs01(schema.name),
        )
    counts: dict[str, int] = dict.fromkeys((c.topic for c in channels.values()), 0)
    for message in messages:
        connection = connections[message.channel_id]
        writer.write(connection, message.log_time, message.data)
        counts[connection.topic] += 1
    run_info = source / RUN_INFO_FILE
    info = yaml.safe_load(run_info.read_text(encoding="utf-8")) if run_info.is_file() else None
    describe_run(writer, _custom_data_of(source), (info or {}).get("node_parameters") or {})
    writer.close()
    return Recovery(output=output, counts=counts, truncated=truncated)


def expand_bags(paths: Sequence[Path]) -> list[Path]:
    """Each path that is a bag (or an unfinished one), and the bags inside any other folder."""
    bags: list[Path] = []
    for path in paths:
        if path.is_dir() and not _is_bag(path):
            inside = sorted(p for p in path.iterdir() if p.is_dir() and _is_bag(p))
            bags.extend(inside or [path])
        else:
            bags.append(path)
    return bags


def _is_bag(path: Path) -> bool:
    return (path / "metadata.yaml").is_file() or any(path.glob("*.mcap"))
