"""The device link's frames, byte for byte (ROS-free; standard library only).

Both links carry the same two frames; the UDP link sends one frame per datagram, the serial
link wraps each frame in SLIP (RFC 1055) so that a receiver can find frame boundaries in a byte
stream. All fields are little-endian; the checksum is CRC-32 (IEEE 802.3, as ``zlib.crc32``) of
every byte of the frame before it.

Command, host -> device (24 bytes)::

    offset size type   field
    0      4    bytes  magic b"DEAC"
    4      1    uint8  version (1)
    5      1    uint8  flags: bit 0 = output enabled (0: the device must drive 0 V)
    6      2    uint16 dac_code: the amplifier input DAC's code (0 = 0 V)
    8      4    uint32 sequence number, +1 per command, wrapping at 2^32
    12     8    uint64 host time of the command, ns (monotonic; for latency only)
    20     4    uint32 CRC-32 of bytes 0-19

Sample, device -> host (24 bytes)::

    offset size type   field
    0      4    bytes  magic b"DEAS"
    4      1    uint8  version (1)
    5      1    uint8  flags: bit 0 = output enabled, bit 1 = ADC at a rail
    6      2    int16  adc_code: the laser's analog output on the ADC (two's complement)
    8      4    uint32 sequence number, +1 per sample, wrapping at 2^32
    12     8    uint64 device time of the sample, ns since the device started
    20     4    uint32 CRC-32 of bytes 0-19

A receiver drops, and counts by reason, any frame that is too short or too long, has the wrong
magic or version, fails its checksum, or is not newer than the last one it accepted (sequence
numbers compared modulo 2^32, so a replayed or reordered frame is refused).
"""

from __future__ import annotations

import enum
import struct
import zlib
from dataclasses import dataclass, field

VERSION = 1
COMMAND_MAGIC = b"DEAC"
SAMPLE_MAGIC = b"DEAS"
_BODY = struct.Struct("<4sBBHIQ")  # magic, version, flags, code (16 bits), sequence, time
_CRC = struct.Struct("<I")
FRAME_SIZE = _BODY.size + _CRC.size  # 24 bytes
FLAG_OUTPUT_ENABLED = 0x01
FLAG_ADC_RAIL = 0x02


class DropReason(enum.Enum):
    """Why a received frame was dropped."""

    LENGTH = "length"
    MAGIC = "magic"
    VERSION = "version"
    CHECKSUM = "checksum"
    OUT_OF_ORDER = "out_of_order"
    FOREIGN_SOURCE = "foreign_source"
    FRAMING = "framing"  # serial: a bad SLIP escape, or no END within a few frames' length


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
    sequence: int  # 0..2^32-1
    time_ns: int
    output_enabled: bool = True


@dataclass(frozen=True)
class Sample:
    """What the device measured."""

    adc_code: int  # -32768..32767
    sequence: int
    time_ns: int
    output_enabled: bool = True
    adc_rail: bool = False


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def encode_command(command: Command) -> bytes:
    """The 24-byte command frame."""
    flags = FLAG_OUTPUT_ENABLED if command.output_enabled else 0
    return _seal(
        _BODY.pack(
            COMMAND_MAGIC, VERSION, flags, command.dac_code, command.sequence, command.time_ns
        )
    )


def encode_sample(sample: Sample) -> bytes:
    """The 24-byte sample frame (the adc_code's 16 bits as two's complement)."""
    flags = (FLAG_OUTPUT_ENABLED if sample.output_enabled else 0) | (
        FLAG_ADC_RAIL if sample.adc_rail else 0
    )
    code = sample.adc_code & 0xFFFF
    return _seal(_BODY.pack(SAMPLE_MAGIC, VERSION, flags, code, sample.sequence, sample.time_ns))


def _open(frame: bytes, magic: bytes) -> tuple[int, int, int, int]:
    """(flags, code, sequence, time) of a checked frame; raises :class:`FrameError`."""
    if len(frame) != FRAME_SIZE:
        raise FrameError(DropReason.LENGTH, f"{len(frame)} bytes, a frame has {FRAME_SIZE}")
    body, (crc,) = frame[: _BODY.size], _CRC.unpack(frame[_BODY.size :])
    got_magic, version, flags, code, sequence, time_ns = _BODY.unpack(body)
    if got_magic != magic:
        raise FrameError(DropReason.MAGIC, f"magic {got_magic!r}, expected {magic!r}")
    if version != VERSION:
        raise FrameError(DropReason.VERSION, f"version {version}, expected {VERSION}")
    if zlib.crc32(body) != crc:
        raise FrameError(DropReason.CHECKSUM, "CRC-32 mismatch")
    return flags, code, sequence, time_ns


def decode_command(frame: bytes) -> Command:
    """A command frame's content; raises :class:`FrameError` for anything else."""
    flags, code, sequence, time_ns = _open(frame, COMMAND_MAGIC)
    return Command(code, sequence, time_ns, bool(flags & FLAG_OUTPUT_ENABLED))


def decode_sample(frame: bytes) -> Sample:
    """A sample frame's content; raises :class:`FrameError` for anything else."""
    flags, code, sequence, time_ns = _open(frame, SAMPLE_MAGIC)
    signed = code - 0x10000 if code & 0x8000 else code
    return Sample(
        signed,
        sequence,
        time_ns,
        bool(flags & FLAG_OUTPUT_ENABLED),
        bool(flags & FLAG_ADC_RAIL),
    )


def is_newer(sequence: int, last: int) -> bool:
    """Whether ``sequence`` follows ``last`` (serial-number arithmetic modulo 2^32, RFC 1982)."""
    difference = (sequence - last) & 0xFFFFFFFF
    return 0 < difference < 0x80000000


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


class SampleReceiver:
    """Checks incoming sample frames: valid, and newer than the last one accepted."""

    def __init__(self) -> None:
        """No frame accepted yet."""
        self.drops = DropCounts()
        self.accepted = 0
        self._last: int | None = None

    def receive(self, frame: bytes) -> Sample | None:
        """The sample, or None (counted in ``drops``) for a frame that must be dropped."""
        try:
            sample = decode_sample(frame)
        except FrameError as error:
            self.drops.add(error.reason)
            return None
        if self._last is not None and not is_newer(sample.sequence, self._last):
            self.drops.add(DropReason.OUT_OF_ORDER)
            return None
        self._last = sample.sequence
        self.accepted += 1
        return sample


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
