"""Writing runs to rosbag2 directories with MCAP storage, crash-safe (ROS-free).

A bag written here is what ``ros2 bag record -s mcap`` writes: ``<bag>/metadata.yaml`` (rosbag2
format version 9) and ``<bag>/<bag>.mcap``, each channel with its message definition embedded
(schema encoding ``ros2msg``, dependencies included), so any MCAP reader decodes it without the
project's message packages. The storage is rosbags' MCAP writer; messages go in already
serialized (CDR from the subscription), never decoded and re-encoded.

Crash safety: the MCAP writer keeps messages in a pending chunk in memory. :meth:`flush` closes
that chunk and flushes it to disk; the recorder calls it every ``chunk_period`` (0.5 s by
default), so a ``kill -9`` loses at most the pending chunk and, if it cuts a flush short, the
one being written (recovery drops it). ``metadata.yaml`` and the MCAP summary
are written only by :meth:`close`; a bag without them is recovered by
:func:`dea_controller.recording.bag_reader.recover_bag`. What describes the run (custom data,
the nodes' parameters) is also kept in ``run_info.yaml`` beside the MCAP file from the start,
so recovery loses none of it.

Write errors (a full disk, a file-size limit, an I/O error): rosbags writes the MCAP file into
memory here (:class:`_StorageFile`) and only this module writes it to disk, so every write
error is an ``OSError`` raised here, between two complete records. A ``.reserve`` file in the
bag directory keeps, allocated, the room closing the bag needs (the pending chunk, the summary,
metadata.yaml; :meth:`BagWriter.closing_bytes`), grown as the summary grows; a file-size limit
(RLIMIT_FSIZE) is kept clear of the same room. On an error the bag stops writing, releases the
reserve and closes with every message it was given, then raises :class:`BagStorageError` with
the reason. Only if even that room is gone (someone else took it) are messages lost, those not
yet on disk: the bag closes with the others if its summary fits, else its file is left ending
with its last complete chunk, for recover_bag; the error says how many of which topic.
"""

from __future__ import annotations

import errno
import os
import resource
import shutil
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from io import BufferedWriter, BytesIO
from pathlib import Path
from typing import Any, Literal, cast

import yaml
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk
from rosbags.typesys.store import Typestore

from dea_controller.recording.parameter_files import parameters_file

RUN_INFO_FILE = "run_info.yaml"
RESERVE_FILE = ".reserve"  # allocated room for closing the bag; removed when it closes
ROSBAG2_VERSION: Literal[9] = 9  # the metadata.yaml version of Jazzy's rosbag2

# rosbags' McapWriter closes its pending chunk once the chunk holds more than this many bytes
_CHUNK_LIMIT = 2**20
_MESSAGE_RECORD_OVERHEAD = 31  # bytes: opcode, length, channel, sequence, two times
_MESSAGE_INDEX_ENTRY = 16  # bytes per message in a chunk's message index (time, offset)
_RESERVE_STEP = 2**20  # the reserve grows in whole MiB (few allocations, some slack)


class BagWriteError(RuntimeError):
    """The bag cannot be created or written."""


class BagStorageError(BagWriteError):
    """A write to the bag's files failed (disk full, file too large, I/O error).

    The bag is closed: with every message it was given (``lost`` empty), or, if there was no
    room even for that, with what reached the disk; ``lost`` says how many messages of each
    topic are not in it.
    """

    def __init__(self, message: str, lost: Mapping[str, int]) -> None:
        """``message``: the reason and what became of the bag; ``lost``: topic -> messages."""
        super().__init__(message)
        self.lost = dict(lost)


@dataclass(frozen=True)
class _DurableState:
    """The bag at the end of a commit, every closed chunk on disk: a state it can close in.

    ``end``: the file's length; ``chunks``: chunk indexes; ``counts``: messages per topic on
    disk; ``first_ns``/``last_ns``: their log time range.
    """

    end: int
    chunks: int
    counts: dict[str, int]
    first_ns: int
    last_ns: int


class _StorageFile:
    """The MCAP file as rosbags' writer sees it: records gather in memory until :meth:`commit`.

    rosbags ignores what ``write`` returns and cannot tell how much of a record reached the
    disk before an error; here, rosbags never touches the disk, and :meth:`commit` knows exactly
    which bytes are written (``committed``), so a failed commit can be retried once there is
    room, the file continuing from its last byte.
    """

    def __init__(self, fd: int, position: int) -> None:
        self._fd = fd
        self.committed = position  # bytes on disk (the file's length)
        self._pending = bytearray()

    @property
    def pending(self) -> int:
        """Bytes written by rosbags and not yet to disk."""
        return len(self._pending)

    def write(self, data: bytes | bytearray | memoryview) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self.committed + len(self._pending)

    def fileno(self) -> int:
        return self._fd

    def commit(self) -> None:
        """Write the pending bytes; on an error, what was written stays committed (no rewind)."""
        # a copy: a view of the bytearray (kept alive by an error's traceback) would pin its size
        view = memoryview(bytes(self._pending))
        done = 0
        try:
            while done < len(view):
                written = os.pwrite(self._fd, view[done:], self.committed + done)
                if written <= 0:  # a regular file never does this; do not spin on it
                    raise OSError(errno.EIO, os.strerror(errno.EIO))
                done += written
        finally:
            self.committed += done
            del self._pending[:done]

    def flush(self) -> None:
        self.commit()

    def sync(self) -> None:
        os.fsync(self._fd)

    def truncate(self, size: int) -> None:
        """Cut the file, pending bytes included, to ``size`` bytes (a record boundary)."""
        if size >= self.committed:
            del self._pending[size - self.committed :]
        else:
            self._pending.clear()
            os.ftruncate(self._fd, size)
            self.committed = size

    def close(self) -> None:
        """Commit, sync and close (the last call rosbags makes, after the summary)."""
        self.commit()
        self.sync()
        os.close(self._fd)
        self._fd = -1

    def abandon(self) -> None:
        """Close without writing what is pending."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _write_yaml_atomically(path: Path, data: object) -> None:
    tmp = path.with_suffix(".tmp")
    try:
        tmp.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        tmp.replace(path)
    except OSError:
        tmp.unlink(missing_ok=True)  # a half-written copy only takes room the bag needs
        raise


def open_writer(path: Path) -> Writer:
    """A rosbags writer of a new rosbag2 bag at ``path``, MCAP storage, Jazzy's layout."""
    writer = Writer(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    return writer


def describe_run(
    writer: Writer,
    custom_data: Mapping[str, str],
    node_parameters: Mapping[str, Mapping[str, Any]],
) -> None:
    """Put the run's description into the bag's metadata.yaml (custom_data), before it closes.

    The nodes' parameters go in as one ``node_parameters`` entry, a ROS parameters file.
    """
    for key, value in custom_data.items():
        writer.set_custom_data(key, value)
    if node_parameters:
        writer.set_custom_data("node_parameters", parameters_file(node_parameters))


class BagWriter:
    """One rosbag2 MCAP bag being recorded: topics are added as they are found."""

    def __init__(self, path: Path, custom_data: Mapping[str, str] | None = None) -> None:
        """Create the bag directory ``path`` (it must not exist), its MCAP file and reserve."""
        self.path = path
        try:
            self._writer = open_writer(path)
        except Exception as error:  # rosbags raises WriterError or OSError
            msg = f"cannot create bag {path}: {error}"
            raise BagWriteError(msg) from error
        # rosbags opened the file buffered and wrote its header: from here on, it writes into
        # memory and this writer decides when the bytes go to disk (see _StorageFile)
        buffered = self.storage.bio
        self._file = _StorageFile(os.open(self.storage.path, os.O_WRONLY), buffered.tell())
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.custom_data: dict[str, str] = dict(custom_data or {})
        self.node_parameters: dict[str, dict[str, Any]] = {}
        self.failure: str | None = None  # why writing stopped, once it has
        self.lost: dict[str, int] = {}  # topic -> messages given but not in the closed bag
        self._reserve = path / RESERVE_FILE
        self.reserved = 0  # bytes allocated to the reserve
        self._largest_message = 0
        # where closing falls back to if there is no room for what is not on disk yet
        self._durable = _DurableState(self._file.committed, 0, {}, 2**63 - 1, 0)
        self._closed = False
        try:
            buffered.flush()
            buffered.close()
            self.storage.bio = cast("BufferedWriter", self._file)
            self._keep_reserve()
            self._write_run_info()
        except OSError as error:
            self._file.abandon()
            shutil.rmtree(path, ignore_errors=True)  # created just now: no half-made bag
            msg = (
                f"cannot create bag {path}: {error} (it needs {self.closing_bytes()} bytes "
                "free to be sure it can be closed)"
            )
            raise BagWriteError(msg) from error

    @property
    def storage(self) -> McapWriter:
        """The MCAP storage (rosbags') of the bag, for chunk control."""
        return cast("McapWriter", self._writer.storage)

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {topic: c.msgtype for topic, c in self._connections.items()}

    def add_topic(
        self, topic: str, msgtype: str, typestore: Typestore, offered_qos: Sequence[Qos] = ()
    ) -> None:
        """Add a channel for ``topic`` with ``msgtype``'s full definition from ``typestore``.

        ``offered_qos``: the publishers' QoS profiles, for metadata.yaml (``ros2 bag play``
        offers them again).
        """
        self._check_open()
        if topic in self._connections:
            msg = f"topic {topic} is already in the bag"
            raise BagWriteError(msg)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore, offered_qos_profiles=offered_qos
        )
        self.counts[topic] = 0
        self._guard(self._keep_reserve)  # its schema and channel are in the summary too

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message of ``topic`` logged at ``timestamp_ns``.

        Raises :class:`BagStorageError` if the chunk this message closed cannot be written: the
        bag is then closed, this message in it if there was room.
        """
        self._check_open()
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1
        self._largest_message = max(self._largest_message, len(data))
        if self._file.pending:  # rosbags closed the chunk (it reached its size limit)
            self._guard(self._commit)

    def flush(self) -> None:
        """Close the pending chunk and push it to disk: a crash after this loses nothing before.

        A chunk is closed only once it holds messages (the schemas and channels of topics
        added since go with the next one); the file is synced, so this holds for a power cut
        too. Raises :class:`BagStorageError` as :meth:`write`.
        """
        self._check_open()

        def close_chunk_and_commit() -> None:
            if self.storage.chunk.msgs:
                self.storage.close_chunk()
            self._commit()
            self._file.sync()

        self._guard(close_chunk_and_commit)

    def set_node_parameters(self, node: str, parameters: Mapping[str, Any]) -> None:
        """Keep ``node``'s parameters (name -> value): run_info.yaml now, custom_data at close."""
        self._check_open()
        self.node_parameters[node] = dict(parameters)
        self._guard(self._write_run_info)
        self._guard(self._keep_reserve)  # they are written twice when the bag closes

    def _write_run_info(self) -> None:
        _write_yaml_atomically(
            self.path / RUN_INFO_FILE,
            {"custom_data": self.custom_data, "node_parameters": self.node_parameters},
        )

    def _check_open(self) -> None:
        if self._closed:
            msg = f"bag {self.path} is closed" + (f" ({self.failure})" if self.failure else "")
            raise BagWriteError(msg)

    def _commit(self) -> None:
        """Write what rosbags has written so far, then keep the reserve up to what closing needs.

        A commit follows a chunk's closing, so the pending chunk holds no message: every
        message is on disk afterwards.
        """
        self._file.commit()
        if len(self.storage.chunks) > self._durable.chunks:
            self._durable = _DurableState(
                self._file.committed,
                len(self.storage.chunks),
                dict(self.counts),
                self.storage.message_start_time,
                self.storage.message_end_time,
            )
        self._keep_reserve()

    @property
    def on_disk(self) -> dict[str, int]:
        """Messages per topic in the chunks on disk."""
        return dict(self._durable.counts)

    def closing_bytes(self) -> int:
        """An upper bound of the bytes :meth:`close` writes beyond what is on disk.

        The largest pending data (a chunk closes past ``_CHUNK_LIMIT``, so one message more,
        with its message index: 16 bytes per message of at least 31), the summary (schemas,
        channels, one index per chunk, statistics), and the metadata twice (the MCAP file's
        copy and metadata.yaml), run description included.
        """
        storage = self.storage
        channels = len(storage.channels)
        chunk = _CHUNK_LIMIT + self._largest_message + _MESSAGE_RECORD_OVERHEAD
        chunk += chunk * _MESSAGE_INDEX_ENTRY // _MESSAGE_RECORD_OVERHEAD + 64 * channels + 128
        summary = sum(64 + len(s.name) + len(s.encoding) + len(s.data) for s in storage.schemas)
        summary += sum(
            64 + len(c.topic) + len(c.schema) + len(c.metadata) for c in storage.channels
        )
        summary += len(storage.chunks) * (128 + 10 * channels) + 10 * channels + 512
        run_description = sum(len(k) + len(v) + 8 for k, v in self.custom_data.items())
        if self.node_parameters:
            run_description += len(parameters_file(self.node_parameters))
        metadata = 2 * (4096 + 2048 * channels + run_description)
        # a file takes whole pages (a new metadata.yaml and its temporary copy)
        return chunk + summary + metadata + 64 * 1024

    def _keep_reserve(self) -> None:
        """Keep the room closing needs: on the disk (the reserve) and under a file-size limit.

        A limit (RLIMIT_FSIZE, read each time: it can be set on a running process) is a full
        disk for this file alone, which no reserve file can help: the bag stops while its file
        still has room under it to close.
        """
        closing = self.closing_bytes()
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if limit != resource.RLIM_INFINITY and self._file.tell() + closing > limit:
            msg = (
                f"{os.strerror(errno.EFBIG)}: the MCAP file has {self._file.tell()} bytes and "
                f"closing it may take {closing} more, over the file-size limit (RLIMIT_FSIZE) "
                f"of {limit} bytes"
            )
            raise OSError(errno.EFBIG, msg)
        needed = -(-closing // _RESERVE_STEP) * _RESERVE_STEP
        if needed <= self.reserved:
            return
        fd = os.open(self._reserve, os.O_WRONLY | os.O_CREAT, 0o600)
        try:
            os.posix_fallocate(fd, 0, needed)  # all or nothing: the disk is full if it fails
        finally:
            os.close(fd)
        self.reserved = needed

    def _guard(self, action: Callable[[], None]) -> None:
        """Run ``action``; on a write error, close the bag with what it has and say why."""
        try:
            action()
        except OSError as error:
            self.failure = f"writing bag {self.path} failed: {error}"
            self.close()  # raises BagStorageError itself if even closing finds no room
            kept = sum(self.counts.values())
            msg = f"{self.failure}; the bag is closed with all {kept} messages written to it"
            raise BagStorageError(msg, {}) from error

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml (with custom_data).

        The reserve is released first: it kept the room this needs. If there is no room even
        so, :class:`BagStorageError` says how many messages are not in the bag and why: those
        not yet on disk are given up (see :meth:`_close_failed`).
        """
        if self._closed:
            return
        self._closed = True
        self._reserve.unlink(missing_ok=True)
        self.reserved = 0
        describe_run(self._writer, self.custom_data, self.node_parameters)
        try:
            self._writer.close()
        except OSError as error:
            self._close_failed(error)

    def _close_failed(self, error: OSError) -> None:
        """No room to close with every message: close with those on disk, or leave them be.

        What was not yet on disk is given up, and the summary written after the last complete
        chunk; if even that fails, the file is left ending with that chunk, for recover_bag.
        Chunks on disk are never cut to make room: a bag to recover loses nothing of them.
        ``lost`` counts the messages not in the bag and the error says where the others are.
        """
        reason = self.failure or f"closing bag {self.path} failed: {error}"
        kept = dict(self.counts)  # messages in the file, once it is closed or cut back
        closed = self._mcap_closed()  # then only metadata.yaml failed
        if not closed:
            durable = self._durable
            kept = durable.counts
            self._file.truncate(durable.end)  # the summary rosbags had begun, the pending chunk
            self._restore(durable)
            try:
                self._writer.close()
                closed = True
            except OSError as retry_error:
                error = retry_error
                closed = self._mcap_closed()
                if not closed:
                    self._file.truncate(durable.end)
            self._file.abandon()
        self.lost = {t: n - kept.get(t, 0) for t, n in self.counts.items() if n > kept.get(t, 0)}
        what = ", ".join(f"{t} {n}" for t, n in self.lost.items())
        if not closed:
            msg = (
                f"{reason}; no room to close the bag even with its reserve released ({error}): "
                f"messages not on disk: {what or 'none'}; the {sum(kept.values())} on disk are "
                "recovered by recover_bag (the file has no summary, no metadata.yaml)"
            )
        elif self.lost:
            msg = (
                f"{reason}; no room for all of it even with the reserve released: closed with "
                f"the {sum(kept.values())} messages on disk, messages lost: {what}"
            )
        else:
            msg = f"{reason}; the MCAP file holds all {sum(kept.values())} messages"
        if closed and not (self.path / "metadata.yaml").is_file():
            msg += (
                f", but metadata.yaml could not be written ({error}): recover_bag rewrites the "
                "bag whole"
            )
        raise BagStorageError(msg, self.lost) from error

    def _mcap_closed(self) -> bool:
        """Rosbags' writer has closed its storage (the MCAP file is complete)."""
        return self._writer.storage is None

    def _restore(self, state: _DurableState) -> None:
        """Make rosbags' writer what it was at ``state`` (its file cut back to it already)."""
        storage = self.storage
        del storage.chunks[state.chunks :]
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        for topic, connection in self._connections.items():
            storage.channel_stats[connection.id] = state.counts.get(topic, 0)
            self._writer.counts[connection.id] = state.counts.get(topic, 0)
        storage.message_start_time = self._writer.min_timestamp = state.first_ns
        storage.message_end_time = self._writer.max_timestamp = state.last_ns
