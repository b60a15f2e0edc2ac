"""The device link's frames, byte for byte, and who may send them (ROS-free; standard library).

Both links carry the same two frames; the UDP link sends one frame per datagram, the serial
link wraps each frame in SLIP (RFC 1055) so that a receiver can find frame boundaries in a byte
stream. All fields are little-endian; the checksum is CRC-32 (IEEE 802.3, as ``zlib.crc32``) of
every byte of the frame before it. Version 2 (32 bytes), the same layout both ways::

    offset size type   field
    0      4    bytes  magic: b"DEAC" (command, host -> device) or b"DEAS" (sample, device -> host)
    4      1    uint8  version (2)
    5      1    uint8  flags: command bit 0 = output enabled (0: the device must drive 0 V);
                       sample bit 0 = output enabled, bit 1 = ADC at a rail
    6      2    code   command: uint16 DAC code; sample: int16 ADC code (two's complement)
    8      4    uint32 session: the sender's own (command: the host's; sample: the device's boot)
    12     4    uint32 peer_session: command: the device boot session it is meant for; sample:
                       the host session whose commands the device accepts (0: none)
    16     4    uint32 sequence number, +1 per frame within the sender's session, wrapping
    20     8    uint64 time, ns: command: host time (monotonic; for latency only); sample: the
                       device time of the sample (its timer tick) since the device started
    28     4    uint32 CRC-32 of bytes 0-27

Sessions tell a reboot from a replay. A device's boot session is a boot counter that only grows
(a counter in non-volatile memory; the emulator: the wall clock in ms); the host picks its
session newer than the one the device echoes. Session 0 means none and is never a sender's.
A receiver keeps one :class:`SessionFilter` for its peer: it adopts a session newer than the
current one only after :data:`CONFIRMATIONS` consecutive in-sequence frames of it (so a single
corrupted or forged frame that passes the CRC can neither take the link over nor lock it out),
never adopts an older one (a replay of an earlier boot: ``stale_session``), and within the
session accepts only newer sequence numbers (``out_of_order``), at most
:data:`SEQUENCE_WINDOW` ahead unless confirmed the same way (``sequence_jump``). Sessions and
sequence numbers compare as RFC 1982 serial numbers modulo 2^32 (:func:`is_newer`).

A CRC detects corruption, not forgery: nothing on this wire is authenticated.
"""

from __future__ import annotations

import enum
import struct
import zlib
from dataclasses import dataclass, field

VERSION = 2
COMMAND_MAGIC = b"DEAC"
SAMPLE_MAGIC = b"DEAS"
# magic, version, flags, code (16 bits), session, peer_session, sequence, time
_BODY = struct.Struct("<4sBBHIIIQ")
_CRC = struct.Struct("<I")
_VERSION_OFFSET = 4  # the version byte, read before the rest so that v1 frames say "version"
FRAME_SIZE = _BODY.size + _CRC.size  # 32 bytes
FLAG_OUTPUT_ENABLED = 0x01
FLAG_ADC_RAIL = 0x02
NO_SESSION = 0
CONFIRMATIONS = 3  # consecutive in-sequence frames of a new session before it is adopted
# frames a sequence number may jump ahead within a session (frames lost on the way): a frame
# further ahead counts as a candidate like a new session, so a stray one cannot take the
# sequence so far ahead that the real peer's next frames look old
SEQUENCE_WINDOW = 1024
# frames a candidate run may go without progress before another can take its place: stray
# frames of other sessions in between do not reset a real peer's run in progress
CANDIDATE_PATIENCE = 32
_MASK = 0xFFFFFFFF


class DropReason(enum.Enum):
    """Why a received frame was dropped."""

    LENGTH = "length"
    MAGIC = "magic"
    VERSION = "version"
    CHECKSUM = "checksum"
    OUT_OF_ORDER = "out_of_order"  # not newer than the last frame accepted of its session
    SEQUENCE_JUMP = "sequence_jump"  # more than SEQUENCE_WINDOW ahead, not yet confirmed
    FOREIGN_SOURCE = "foreign_source"  # UDP: not from the configured peer address
    FRAMING = "framing"  # serial: a bad SLIP escape, or no END within a few frames' length
    STALE_SESSION = "stale_session"  # a session older than the current one: an earlier boot
    UNCONFIRMED_SESSION = "unconfirmed_session"  # a newer session, not yet seen often enough
    WRONG_SESSION = "wrong_session"  # session 0, or (device) peer_session not its own
    ABOVE_CEILING = "above_ceiling"  # device: a DAC code above its own ceiling
    # UDP host: an ICMP "port unreachable" came back for a frame sent (the device was not
    # listening, e.g. rebooting); received in place of a frame, and counted like one
    DEVICE_UNREACHABLE = "device_unreachable"


class FrameError(ValueError):
    """A frame that must be dropped; ``reason`` says why."""

    def __init__(self, reason: DropReason, detail: str) -> None:
        """Keep the reason for the drop counters."""
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class Command:
    """What the host asks the device to output."""

    dac_code: int  # 0..65535
    sequence: int  # 0..2^32-1, +1 per command within ``session``
    time_ns: int
    output_enabled: bool = True
    session: int = NO_SESSION  # the host's
    peer_session: int = NO_SESSION  # the device boot session it is meant for


@dataclass(frozen=True)
class Sample:
    """What the device measured."""

    adc_code: int  # -32768..32767
    sequence: int  # +1 per sample within ``session``
    time_ns: int
    output_enabled: bool = True
    adc_rail: bool = False
    session: int = NO_SESSION  # the device's boot session
    peer_session: int = NO_SESSION  # the host session whose commands it accepts


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def encode_command(command: Command) -> bytes:
    """The 32-byte command frame."""
    flags = FLAG_OUTPUT_ENABLED if command.output_enabled else 0
    return _seal(
        _BODY.pack(
            COMMAND_MAGIC,
            VERSION,
            flags,
            command.dac_code,
            command.session,
            command.peer_session,
            command.sequence,
            command.time_ns,
        )
    )


def encode_sample(sample: Sample) -> bytes:
    """The 32-byte sample frame (the adc_code's 16 bits as two's complement)."""
    flags = (FLAG_OUTPUT_ENABLED if sample.output_enabled else 0) | (
        FLAG_ADC_RAIL if sample.adc_rail else 0
    )
    return _seal(
        _BODY.pack(
            SAMPLE_MAGIC,
            VERSION,
            flags,
            sample.adc_code & 0xFFFF,
            sample.session,
            sample.peer_session,
            sample.sequence,
            sample.time_ns,
        )
    )


def _open(frame: bytes, magic: bytes) -> tuple[int, int, int, int, int, int]:
    """(flags, code, session, peer_session, sequence, time) of a checked frame.

    Raises :class:`FrameError`. The magic and version are checked before the length, so that a
    version 1 frame (24 bytes, version byte 1) is counted as what it is.
    """
    if frame[:4] != magic and len(frame) >= 4:
        raise FrameError(DropReason.MAGIC, f"magic {frame[:4]!r}, expected {magic!r}")
    if len(frame) > _VERSION_OFFSET and frame[_VERSION_OFFSET] != VERSION:
        raise FrameError(
            DropReason.VERSION, f"version {frame[_VERSION_OFFSET]}, expected {VERSION}"
        )
    if len(frame) != FRAME_SIZE:
        raise FrameError(DropReason.LENGTH, f"{len(frame)} bytes, a frame has {FRAME_SIZE}")
    body, (crc,) = frame[: _BODY.size], _CRC.unpack(frame[_BODY.size :])
    if zlib.crc32(body) != crc:
        raise FrameError(DropReason.CHECKSUM, "CRC-32 mismatch")
    _, _, flags, code, session, peer_session, sequence, time_ns = _BODY.unpack(body)
    return flags, code, session, peer_session, sequence, time_ns


def decode_command(frame: bytes) -> Command:
    """A command frame's content; raises :class:`FrameError` for anything else."""
    flags, code, session, peer, sequence, time_ns = _open(frame, COMMAND_MAGIC)
    return Command(code, sequence, time_ns, bool(flags & FLAG_OUTPUT_ENABLED), session, peer)


def decode_sample(frame: bytes) -> Sample:
    """A sample frame's content; raises :class:`FrameError` for anything else."""
    flags, code, session, peer, sequence, time_ns = _open(frame, SAMPLE_MAGIC)
    signed = code - 0x10000 if code & 0x8000 else code
    return Sample(
        signed,
        sequence,
        time_ns,
        bool(flags & FLAG_OUTPUT_ENABLED),
        bool(flags & FLAG_ADC_RAIL),
        session,
        peer,
    )


def is_newer(number: int, last: int) -> bool:
    """Whether ``number`` follows ``last`` (serial-number arithmetic modulo 2^32, RFC 1982).

    Numbers exactly 2^31 apart are neither newer nor older (RFC 1982 leaves them undefined).
    """
    difference = (number - last) & _MASK
    return 0 < difference < 0x80000000


def next_session(echo: int, clock_ms: int) -> int:
    """A session newer than ``echo`` (0: none): the clock (ms, modulo 2^32) if newer, else echo + 1.

    A wall clock makes a restarted sender newer than its previous run without storing anything;
    taking echo + 1 when the clock is not newer (set back, or 24.8 days of wrap) keeps it so.
    Never 0, which means "no session".
    """
    session = clock_ms & _MASK
    if echo != NO_SESSION and not is_newer(session, echo):
        session = (echo + 1) & _MASK
    return session or 1


@dataclass
class DropCounts:
    """Frames dropped, by reason."""

    by_reason: dict[DropReason, int] = field(default_factory=dict)

    def add(self, reason: DropReason) -> None:
        """Count one drop."""
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1

    @property
    def total(self) -> int:
        """All drops."""
        return sum(self.by_reason.values())


class SessionFilter:
    """Which valid frames of a peer to accept, by their (session, sequence).

    The one rule both the host (for samples) and the device (for commands) apply:

    - A frame of the current session is accepted if its sequence number is newer than the last
      accepted (else ``out_of_order``: a replay or a reordering within the session) by at most
      ``SEQUENCE_WINDOW``; further ahead (the link lost more than that, or a stray frame) it
      is a candidate like a new session's (``sequence_jump`` until confirmed).
    - A frame of a session older than the current one is ``stale_session`` (a replay of an
      earlier boot or an earlier host), as is one exactly 2^31 away (neither newer nor older).
    - A frame of a newer session (or any session, while none is adopted) is a candidate: it is
      adopted by the ``confirmations``-th consecutive in-sequence frame of it (each at most
      ``SEQUENCE_WINDOW`` after the one before), which is accepted; until then each is
      ``unconfirmed_session``. A frame of the current session in between starts the count
      again. One run is confirmed at a time; frames of other sessions take its place only
      once it has made no progress for ``CANDIDATE_PATIENCE`` frames, so stray frames in
      between neither reset a real peer's run nor lock it out.
    - Session 0 is nobody's (``wrong_session``).
    - With ``take_back``, the session the current one took over from is stale only while the
      current one is alive: once ``CANDIDATE_PATIENCE`` frames have come with none of the
      current session accepted, a run of it is confirmed like a new session's (older
      sessions than that stay stale: replays of earlier boots never come back). A forged
      frame run that took the link over (valid CRCs: nothing on the wire is authenticated)
      goes quiet, and the real peer, still sending its own session, gets the link back
      within a few dozen frames instead of never. The host's samples use it; the device's
      commands do not: there, a replayed host session taking over would drive the amplifier,
      while a forged one holding the link only keeps the output at 0 V, and the driver steps
      past it (it picks a host session newer than the one the device echoes). The same holds
      within the current session: once it has been quiet that long, a confirmed run of its
      own frames behind the last accepted one (forged frames had moved the sequence on) sets
      the sequence back.
    """

    def __init__(self, confirmations: int = CONFIRMATIONS, *, take_back: bool = False) -> None:
        """No session adopted yet."""
        if confirmations < 1:
            msg = f"confirmations must be >= 1, got {confirmations}"
            raise ValueError(msg)
        self.confirmations = confirmations
        self.take_back = take_back
        self.session: int | None = None  # the adopted session
        self.adopted = 0  # sessions adopted so far (the first one included)
        self._last = 0  # the sequence of the last frame accepted
        self._quiet = 0  # frames checked since the current session last had one accepted
        self._replaced: int | None = None  # the session the current one took over from
        # the run being confirmed: session, last sequence, count, frames since it progressed
        self._candidate: tuple[int, int, int, int] | None = None

    def check(self, session: int, sequence: int) -> DropReason | None:
        """None to accept the frame (it becomes the last one), or why to drop it."""
        self._quiet += 1
        if session == NO_SESSION:
            return DropReason.WRONG_SESSION
        if session == self.session:
            if not is_newer(sequence, self._last):
                if self.take_back and self._quiet > CANDIDATE_PATIENCE:
                    # forged frames of this session moved its sequence on: the peer's own
                    # frames, in sequence among themselves, take it back
                    return self._confirm(session, sequence, DropReason.OUT_OF_ORDER)
                return DropReason.OUT_OF_ORDER
            if (sequence - self._last) & _MASK <= SEQUENCE_WINDOW:
                self._candidate = None
                self._last = sequence
                self._quiet = 0
                return None
            return self._confirm(session, sequence, DropReason.SEQUENCE_JUMP)
        if self.session is not None and not is_newer(session, self.session):
            if not (
                self.take_back and session == self._replaced and self._quiet > CANDIDATE_PATIENCE
            ):
                return DropReason.STALE_SESSION
            return self._confirm(session, sequence, DropReason.STALE_SESSION)
        return self._confirm(session, sequence, DropReason.UNCONFIRMED_SESSION)

    def _confirm(self, session: int, sequence: int, pending: DropReason) -> DropReason | None:
        """Count a candidate frame; adopt (session, sequence) at the last confirmation.

        In sequence means at most ``SEQUENCE_WINDOW`` after the candidate's last frame: frames
        of the same session with sequence numbers all over the place (forged, or corrupted and
        passing the CRC) neither confirm a run of their own nor add to a real one.
        """
        candidate = self._candidate
        if (
            candidate is not None
            and candidate[0] == session
            and 0 < (sequence - candidate[1]) & _MASK <= SEQUENCE_WINDOW
        ):
            count = candidate[2] + 1
        elif candidate is not None and candidate[3] < CANDIDATE_PATIENCE:
            # a run in progress keeps its place for a while: a stray frame cannot reset it
            session_, last, count_, idle = candidate
            self._candidate = (session_, last, count_, idle + 1)
            return pending
        else:
            count = 1
        if count < self.confirmations:
            self._candidate = (session, sequence, count, 0)
            return pending
        self._candidate = None
        if session == self.session:
            self._last = sequence
            self._quiet = 0
            return None
        self._replaced = self.session
        self.session, self._last = session, sequence
        self.adopted += 1
        self._quiet = 0
        return None


class SampleReceiver:
    """The host's side: sample frames that are valid and pass the :class:`SessionFilter`."""

    def __init__(self) -> None:
        """No frame accepted yet."""
        self.drops = DropCounts()
        self.accepted = 0
        self.sessions = SessionFilter(take_back=True)

    def receive(self, frame: bytes) -> Sample | None:
        """The sample, or None (counted in ``drops``) for a frame that must be dropped."""
        try:
            sample = decode_sample(frame)
        except FrameError as error:
            self.drops.add(error.reason)
            return None
        reason = self.sessions.check(sample.session, sample.sequence)
        if reason is not None:
            self.drops.add(reason)
            return None
        self.accepted += 1
        return sample


class CommandReceiver:
    """The device's side: command frames that are valid, meant for this boot and in session.

    Meant for this boot: ``peer_session`` is the device's ``session`` (else ``wrong_session``);
    in session: the host's session and sequence pass the :class:`SessionFilter`.
    """

    def __init__(self, session: int) -> None:
        """For the device booted as ``session`` (not 0)."""
        if not 0 < session <= _MASK:
            msg = f"a device session must be 1..2^32-1, got {session}"
            raise ValueError(msg)
        self.session = session
        self.drops = DropCounts()
        self.accepted = 0
        self.hosts = SessionFilter()

    @property
    def host_session(self) -> int:
        """The host session whose commands are accepted (0: none yet), echoed in samples."""
        return self.hosts.session or NO_SESSION

    def receive(self, frame: bytes) -> Command | None:
        """The command, or None (counted in ``drops``) for a frame that must be dropped."""
        try:
            command = decode_command(frame)
        except FrameError as error:
            self.drops.add(error.reason)
            return None
        if command.peer_session != self.session:
            self.drops.add(DropReason.WRONG_SESSION)
            return None
        reason = self.hosts.check(command.session, command.sequence)
        if reason is not None:
            self.drops.add(reason)
            return None
        self.accepted += 1
        return command


# SLIP (RFC 1055) framing for the serial link
SLIP_END = 0xC0
SLIP_ESC = 0xDB
SLIP_ESC_END = 0xDC
SLIP_ESC_ESC = 0xDD


def slip_encode(frame: bytes) -> bytes:
    """``END`` + the frame with END and ESC escaped + ``END``."""
    out = bytearray([SLIP_END])
    for byte in frame:
        if byte == SLIP_END:
            out += bytes([SLIP_ESC, SLIP_ESC_END])
        elif byte == SLIP_ESC:
            out += bytes([SLIP_ESC, SLIP_ESC_ESC])
        else:
            out.append(byte)
    out.append(SLIP_END)
    return bytes(out)


class SlipDecoder:
    """Splits a serial byte stream into frames; a bad escape drops the frame it is in."""

    def __init__(self, max_frame: int = 4 * FRAME_SIZE) -> None:
        """Frames longer than ``max_frame`` bytes are dropped (a lost END cannot grow forever)."""
        self._max = max_frame
        self._buffer = bytearray()
        self._escaped = False
        self._broken = False
        self.bad_frames = 0  # dropped for a bad escape or for length

    def feed(self, data: bytes) -> list[bytes]:
        """The complete frames found in ``data`` (and what came before it)."""
        frames: list[bytes] = []
        for byte in data:
            if byte == SLIP_END:
                if self._broken:
                    self.bad_frames += 1
                elif self._buffer:
                    frames.append(bytes(self._buffer))
                self._buffer.clear()
                self._escaped = self._broken = False
                continue
            if self._broken:
                continue
            if self._escaped:
                self._escaped = False
                if byte == SLIP_ESC_END:
                    byte = SLIP_END
                elif byte == SLIP_ESC_ESC:
                    byte = SLIP_ESC
                else:
                    self._broken = True
                    continue
            elif byte == SLIP_ESC:
                self._escaped = True
                continue
            self._buffer.append(byte)
            if len(self._buffer) > self._max:
                self._broken = True
        return frames
