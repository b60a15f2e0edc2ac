"""The wire formats: round trips, every kind of bad frame dropped and counted, fuzzing."""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_hardware.wire import (
    FRAME_SIZE,
    Command,
    DropReason,
    FrameError,
    Sample,
    SampleReceiver,
    SlipDecoder,
    decode_command,
    decode_sample,
    encode_command,
    encode_sample,
    is_newer,
    slip_encode,
)


def test_frames_round_trip_and_have_the_documented_layout() -> None:
    command = Command(dac_code=26214, sequence=7, time_ns=123_456_789, output_enabled=True)
    frame = encode_command(command)
    assert len(frame) == FRAME_SIZE == 24
    assert frame[:4] == b"DEAC"
    assert (frame[4], frame[5]) == (1, 1)  # version, flags
    assert int.from_bytes(frame[6:8], "little") == 26214
    assert int.from_bytes(frame[20:24], "little") == zlib.crc32(frame[:20])
    assert decode_command(frame) == command
    sample = Sample(adc_code=-123, sequence=2**32 - 1, time_ns=5, adc_rail=True)
    raw = encode_sample(sample)
    assert int.from_bytes(raw[6:8], "little", signed=True) == -123
    assert decode_sample(raw) == sample


def good(sequence: int) -> bytes:
    return encode_sample(Sample(adc_code=100, sequence=sequence, time_ns=sequence))


def corrupt_crc(frame: bytes) -> bytes:
    return frame[:-1] + bytes([frame[-1] ^ 0xFF])


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (good(1)[:-3], DropReason.LENGTH),  # truncated
        (good(1) + b"\x00", DropReason.LENGTH),
        (b"", DropReason.LENGTH),
        (b"XXXX" + good(1)[4:], DropReason.MAGIC),
        (encode_command(Command(1, 1, 1)), DropReason.MAGIC),  # a command is not a sample
        (good(1)[:4] + b"\x02" + good(1)[5:], DropReason.VERSION),
        (corrupt_crc(good(1)), DropReason.CHECKSUM),
        (good(1)[:10] + b"\x55" + good(1)[11:], DropReason.CHECKSUM),  # a flipped payload byte
    ],
)
def test_malformed_frames_are_refused_with_their_reason(frame: bytes, reason: DropReason) -> None:
    with pytest.raises(FrameError) as caught:
        decode_sample(frame)
    assert caught.value.reason is reason
    receiver = SampleReceiver()
    assert receiver.receive(frame) is None
    assert receiver.drops.by_reason == {reason: 1}


def test_out_of_order_and_replayed_frames_are_dropped() -> None:
    receiver = SampleReceiver()
    for sequence in (10, 11, 9, 11, 12, 5, 13):
        receiver.receive(good(sequence))
    assert receiver.accepted == 4  # 10, 11, 12, 13
    assert receiver.drops.by_reason == {DropReason.OUT_OF_ORDER: 3}


def test_sequence_numbers_wrap() -> None:
    assert is_newer(0, 2**32 - 1)
    assert is_newer(5, 2**32 - 10)
    assert not is_newer(2**32 - 1, 0)
    assert not is_newer(7, 7)


def test_slip_survives_escapes_noise_and_broken_frames() -> None:
    """Frames holding END and ESC bytes come through; a bad escape loses only its own frame."""
    tricky = encode_sample(Sample(adc_code=0xC0DB - 0x10000, sequence=2, time_ns=0xDBC0C0))
    assert b"\xc0" in tricky
    assert b"\xdb" in tricky
    stream = b"garbage\xdb\x01" + slip_encode(good(1)) + slip_encode(tricky)
    stream += b"\xc0\x01\xdb\x99\x02\xc0"  # a frame with a bad escape
    stream += b"".join(slip_encode(good(k)) for k in range(3, 7))
    decoder = SlipDecoder()
    out = []
    for k in range(0, len(stream), 7):  # in pieces, as a serial port delivers it
        out += decoder.feed(stream[k : k + 7])
    receiver = SampleReceiver()
    accepted = [s for s in (receiver.receive(f) for f in out) if s is not None]
    assert [s.sequence for s in accepted] == [1, 2, 3, 4, 5, 6]
    assert accepted[1] == decode_sample(tricky)
    assert decoder.bad_frames == 2  # the garbage before the first END, the bad escape
    assert receiver.drops.total == 0


@settings(max_examples=500, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=30))
def test_random_datagrams_never_crash_the_receiver(datagrams: list[bytes]) -> None:
    """Fuzz: anything is either a valid newer sample or a counted drop."""
    receiver = SampleReceiver()
    for datagram in datagrams:
        receiver.receive(datagram)
    assert receiver.accepted + receiver.drops.total == len(datagrams)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000), st.lists(st.integers(0, 2**32 - 1), max_size=5))
def test_random_serial_bytes_never_crash_and_never_hide_a_good_frame(
    noise: bytes, sequences: list[int]
) -> None:
    """Fuzz: random bytes, then good frames: each good frame after the noise is recovered."""
    decoder = SlipDecoder()
    frames = decoder.feed(noise)
    assert all(len(f) <= 4 * FRAME_SIZE for f in frames)
    good_frames = [good(s) for s in sequences]
    recovered = decoder.feed(b"".join(slip_encode(f) for f in good_frames))
    assert recovered[len(recovered) - len(good_frames) :] == good_frames


def test_the_readme_example_frame() -> None:
    """The package README's example sample frame is what the encoder writes, byte for byte."""
    readme = Path(__file__).parents[2] / "src" / "dea_hardware" / "README.md"
    match = re.search(r"`((?:[0-9a-f]{2} ){23}[0-9a-f]{2})`", readme.read_text(encoding="utf-8"))
    assert match is not None
    assert encode_sample(Sample(-5, 1, 1000)) == bytes.fromhex(match.group(1))
