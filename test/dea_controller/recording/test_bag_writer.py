"""The bag layout: rosbag2 metadata, embedded definitions, two independent readers, crash safety."""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from dea_controller.recording.bag_reader import BagError, BagNotClosedError, check_bag, recover_bag
from dea_controller.recording.bag_writer import (
    RESERVE_FILE,
    RUN_INFO_FILE,
    BagStorageError,
    BagWriteError,
    BagWriter,
)
from dea_controller.recording.message_types import typestore_for
from loop_bags import write_loop_bag

DISPLACEMENT_TYPE = "dea_interfaces/msg/Displacement"


def sine_bag(path: Path, seconds: float = 2.0, **kwargs: object) -> None:
    t = np.arange(round(seconds * 1000) + 1, dtype=np.int64) * 1_000_000
    t_ref = t[::10]
    write_loop_bag(
        path,
        displacement=(t, np.sin(t * 1e-9)),
        reference=(t_ref, np.sin(t_ref * 1e-9), np.cos(t_ref * 1e-9)),
        **kwargs,  # type: ignore[arg-type]
    )


def mcap_of(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def test_metadata_yaml_is_rosbag2_version_9_with_custom_data(tmp_path: Path) -> None:
    """metadata.yaml has the fields ``ros2 bag info`` reads, and the run's custom data."""
    bag = tmp_path / "run"
    sine_bag(bag, custom_data={"controller": "pbsmc", "git_commit": "abc"})
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run.mcap"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/dea/displacement"]["message_count"] == 2001
    assert topics["/dea/displacement"]["topic_metadata"]["type"] == DISPLACEMENT_TYPE
    assert topics["/dea/displacement"]["topic_metadata"]["serialization_format"] == "cdr"
    assert info["message_count"] == 2001 + 201
    assert info["custom_data"] == {"controller": "pbsmc", "git_commit": "abc"}


def test_rosbags_and_mcap_read_the_same_messages_from_the_embedded_definitions(
    tmp_path: Path,
) -> None:
    """Both readers count the same messages per topic; mcap decodes them with the bag's schemas.

    mcap-ros2's decoder knows no message package: it can only use the definitions in the file.
    """
    bag = tmp_path / "run"
    sine_bag(bag)
    with AnyReader([bag]) as reader:
        by_rosbags: dict[str, int] = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            by_rosbags[connection.topic] = by_rosbags.get(connection.topic, 0) + 1
    by_mcap: dict[str, int] = {}
    positions = []
    with mcap_of(bag).open("rb") as stream:
        for schema, channel, _, decoded in make_reader(
            stream, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            assert schema is not None
            assert schema.encoding == "ros2msg"
            assert "MSG: std_msgs/Header" in schema.data.decode()
            by_mcap[channel.topic] = by_mcap.get(channel.topic, 0) + 1
            if channel.topic == "/dea/displacement":
                positions.append(decoded.position)
    assert by_rosbags == by_mcap == {"/dea/displacement": 2001, "/dea/reference": 201}
    assert positions[1000] == pytest.approx(np.sin(1.0))


def test_an_existing_bag_is_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    with pytest.raises(BagWriteError, match="exists"):
        BagWriter(tmp_path / "run")


def test_flushed_messages_survive_a_crash_and_are_recovered(tmp_path: Path) -> None:
    """A copy of the file as it is on disk right after flush(): recovery gets every message.

    Messages written after the last flush are still in memory, so a crash loses them (and only
    them); recovery also brings back the run description kept in run_info.yaml.
    """
    store = typestore_for([DISPLACEMENT_TYPE])
    cls = store.types[DISPLACEMENT_TYPE]
    header = store.types["std_msgs/msg/Header"]
    time = store.types["builtin_interfaces/msg/Time"]
    bag = BagWriter(tmp_path / "live", {"controller": "pid"})
    bag.add_topic("/dea/displacement", DISPLACEMENT_TYPE, store)
    bag.set_node_parameters("plant_sim", {"mode": "lockstep", "k": 32.196})

    def write(i: int) -> None:
        message = cls(
            header=header(stamp=time(sec=0, nanosec=i), frame_id="x"),
            position=i,
            output_stopped=False,
        )
        bag.write("/dea/displacement", i, store.serialize_cdr(message, DISPLACEMENT_TYPE))

    for i in range(500):
        write(i)
    bag.flush()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    shutil.copy(mcap_of(tmp_path / "live"), crashed / "crashed.mcap")
    shutil.copy(tmp_path / "live" / RUN_INFO_FILE, crashed / RUN_INFO_FILE)
    for i in range(500, 600):
        write(i)  # pending in memory: what a kill -9 now would lose
    with (crashed / "crashed.mcap").open("ab") as stream:
        stream.write(b"\x06\xff\xff")  # and a chunk record cut off mid-header
    bag.close()

    with pytest.raises(BagNotClosedError, match="recover_bag"):
        check_bag(crashed)
    recovery = recover_bag(crashed)
    assert recovery.truncated
    assert recovery.counts == {"/dea/displacement": 500}
    with AnyReader([recovery.output]) as reader:
        stamps = [
            reader.deserialize(raw, c.msgtype).header.stamp.nanosec
            for c, _, raw in reader.messages()
        ]
    assert stamps == list(range(500))
    with pytest.raises(BagError, match="exists"):
        recover_bag(crashed)  # never over an earlier recovery
    info = yaml.safe_load((recovery.output / "metadata.yaml").read_text())
    custom = info["rosbag2_bagfile_information"]["custom_data"]
    assert custom["controller"] == "pid"
    assert yaml.safe_load(custom["node_parameters"]) == {
        "plant_sim": {"ros__parameters": {"mode": "lockstep", "k": 32.196}}
    }


def test_a_bag_cut_before_its_first_chunk_has_nothing_to_recover(tmp_path: Path) -> None:
    """An MCAP file with only its header: refused with the reason, no empty 'recovered' bag."""
    bag = BagWriter(tmp_path / "live")
    store = typestore_for([DISPLACEMENT_TYPE])
    bag.add_topic("/dea/displacement", DISPLACEMENT_TYPE, store)
    bag.storage.bio.flush()  # the header is on disk, the first chunk is not
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    shutil.copy(mcap_of(tmp_path / "live"), crashed / "crashed.mcap")
    with pytest.raises(BagError, match="nothing to recover"):
        recover_bag(crashed)
    assert not (tmp_path / "crashed_recovered").exists()
    bag.close()


class FullDisk:
    """``os.pwrite`` of a disk that fills at ``limit`` bytes of the bag's MCAP file.

    Like a real one: a write across the limit writes what fits, the next raises ENOSPC. Once
    the bag's reserve file is gone (released), ``freed`` more bytes fit: the room it held.
    """

    def __init__(self, bag: Path, limit: int, freed: int) -> None:
        self.bag = bag
        self.limit = limit
        self.freed = freed
        self.failures = 0
        self._pwrite = os.pwrite

    def __call__(self, fd: int, data: bytes | memoryview, offset: int) -> int:
        end = self.limit + (0 if (self.bag / RESERVE_FILE).exists() else self.freed)
        room = end - offset
        if room <= 0:
            self.failures += 1
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._pwrite(fd, memoryview(data)[:room], offset)


def displacement_writer(bag: BagWriter) -> Callable[[int], None]:
    """A function writing displacement message ``i`` (stamp i ns, padded to ~1 kB) to ``bag``."""
    store = typestore_for([DISPLACEMENT_TYPE])
    cls = store.types[DISPLACEMENT_TYPE]
    header = store.types["std_msgs/msg/Header"]
    time = store.types["builtin_interfaces/msg/Time"]
    bag.add_topic("/dea/displacement", DISPLACEMENT_TYPE, store)

    def write(i: int) -> None:
        stamp = time(sec=0, nanosec=i)
        message = cls(
            header=header(stamp=stamp, frame_id="x" * 1000), position=float(i), output_stopped=False
        )
        bag.write("/dea/displacement", i, store.serialize_cdr(message, DISPLACEMENT_TYPE))

    return write


def stamps_by_both_readers(bag: Path) -> tuple[list[int], list[int]]:
    with AnyReader([bag]) as reader:
        by_rosbags = [
            reader.deserialize(raw, c.msgtype).header.stamp.nanosec
            for c, _, raw in reader.messages()
        ]
    with mcap_of(bag).open("rb") as stream:
        by_mcap = [
            decoded.header.stamp.nanosec
            for _, _, _, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        ]
    return by_rosbags, by_mcap


def record_until_the_disk_is_full(
    bag: BagWriter, write: Callable[[int], None]
) -> tuple[int, BagStorageError]:
    """Write messages 0, 1, ... with a flush every 100, as the recorder does, until it fails.

    Returns how many messages were given to the bag (the one whose write failed included: it
    was handed over) and the error.
    """
    for i in range(100_000):
        try:
            write(i)
            if i % 100 == 99:
                bag.flush()
        except BagStorageError as error:
            return (i + 1, error)
    pytest.fail("the disk never filled")


def test_a_full_disk_closes_the_bag_with_every_message_given_before_the_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ENOSPC mid-chunk (a partial write, then the error): the bag stops, releases its reserve,
    closes with metadata.yaml, and both readers see every message given to it, in order."""
    path = tmp_path / "run"
    bag = BagWriter(path)
    write = displacement_writer(bag)
    disk = FullDisk(path, limit=700_000, freed=bag.reserved)
    monkeypatch.setattr(os, "pwrite", disk)
    given, error = record_until_the_disk_is_full(bag, write)
    reason = str(error)
    assert error.lost == {}
    assert disk.failures == 1
    assert "No space left on device" in reason
    assert f"all {given} messages" in reason
    assert (path / "metadata.yaml").is_file()
    assert not (path / RESERVE_FILE).exists()
    check_bag(path)
    by_rosbags, by_mcap = stamps_by_both_readers(path)
    assert by_rosbags == by_mcap == list(range(given))
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == given
    with pytest.raises(BagWriteError, match=r"closed .*No space left on device"):
        write(given)  # stopped: nothing more is taken


def test_a_full_chunk_that_fails_at_its_size_limit_is_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without flushes, the error comes from the chunk rosbags closes at 1 MiB inside write():
    the message that closed it and all before are in the closed bag."""
    path = tmp_path / "run"
    bag = BagWriter(path)
    write = displacement_writer(bag)
    monkeypatch.setattr(os, "pwrite", FullDisk(path, limit=300_000, freed=bag.reserved))
    given = 0

    def write_until_it_fails() -> None:
        nonlocal given
        while True:
            given += 1
            write(given - 1)

    with pytest.raises(BagStorageError, match="No space left on device"):
        write_until_it_fails()
    assert given > 900  # a 1 MiB chunk of ~1.1 kB messages
    by_rosbags, by_mcap = stamps_by_both_readers(path)
    assert by_rosbags == by_mcap == list(range(given))


def test_closing_on_a_full_disk_uses_the_reserve(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A recorder stopped (SIGINT) when the disk is already full: close() still writes the
    pending chunk, the summary and metadata.yaml, in the room the reserve kept."""
    path = tmp_path / "run"
    bag = BagWriter(path)
    write = displacement_writer(bag)
    for i in range(500):
        write(i)
    bag.flush()
    for i in range(500, 700):
        write(i)  # pending: the disk fills now
    on_disk = mcap_of(path).stat().st_size
    monkeypatch.setattr(os, "pwrite", FullDisk(path, limit=on_disk, freed=bag.reserved))
    bag.close()
    by_rosbags, by_mcap = stamps_by_both_readers(path)
    assert by_rosbags == by_mcap == list(range(700))


def test_a_disk_another_writer_fills_closes_the_bag_with_what_is_on_disk_and_counts_the_rest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The room the reserve freed taken at once by someone else: the messages not yet on disk
    are given up, the summary and metadata.yaml written after the last whole chunk; the error
    counts exactly the messages given up, and both readers find every other one, in order."""
    path = tmp_path / "run"
    bag = BagWriter(path)
    write = displacement_writer(bag)
    monkeypatch.setattr(os, "pwrite", FullDisk(path, limit=700_000, freed=0))
    given, error = record_until_the_disk_is_full(bag, write)
    monkeypatch.undo()
    assert "no room for all of it" in str(error)
    lost = error.lost["/dea/displacement"]
    assert 0 < lost <= 100 + 1  # since the last flush, and the message in hand
    assert f"messages lost: /dea/displacement {lost}" in str(error)
    check_bag(path)
    by_rosbags, by_mcap = stamps_by_both_readers(path)
    assert by_rosbags == by_mcap == list(range(given - lost))
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == given - lost


class FailingDisk:
    """``os.pwrite`` of a disk that fails for good (EIO) once ``limit`` bytes are written."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.broken = False
        self._pwrite = os.pwrite

    def __call__(self, fd: int, data: bytes | memoryview, offset: int) -> int:
        if self.broken or offset + len(data) > self.limit:
            self.broken = True
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        return self._pwrite(fd, data, offset)


def test_a_disk_that_fails_for_good_leaves_a_recoverable_bag_and_counts_the_loss(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Nothing can be written any more (I/O error): the error names every message not on disk,
    per topic, the file is cut back to its last whole chunk, and recover_bag gets exactly all
    the others."""
    path = tmp_path / "run"
    bag = BagWriter(path)
    write = displacement_writer(bag)
    monkeypatch.setattr(os, "pwrite", FailingDisk(limit=700_000))
    given, error = record_until_the_disk_is_full(bag, write)
    monkeypatch.undo()
    assert "Input/output error" in str(error)
    assert "no room to close the bag" in str(error)
    lost = error.lost["/dea/displacement"]
    assert lost > 0
    assert f"messages not on disk: /dea/displacement {lost}" in str(error)
    assert not (path / "metadata.yaml").exists()
    recovery = recover_bag(path)
    assert recovery.counts == {"/dea/displacement": given - lost}
    with AnyReader([recovery.output]) as reader:
        stamps = [
            reader.deserialize(raw, c.msgtype).header.stamp.nanosec
            for c, _, raw in reader.messages()
        ]
    assert stamps == list(range(given - lost))
