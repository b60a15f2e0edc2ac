"""The wire format (version 2): the layout byte for byte, every kind of bad frame dropped and
counted, the session rules that tell a reboot from a replay, fuzzing."""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_hardware.wire import (
    CANDIDATE_PATIENCE,
    CONFIRMATIONS,
    FRAME_SIZE,
    SEQUENCE_WINDOW,
    Command,
    CommandReceiver,
    DropReason,
    FrameError,
    Sample,
    SampleReceiver,
    SessionFilter,
    SlipDecoder,
    decode_command,
    decode_sample,
    encode_command,
    encode_sample,
    is_newer,
    next_session,
    slip_encode,
)
from rigkit.fuzz import extreme_frames

SESSION = 1_000_000  # the device boot session of the frames made here


def test_frames_round_trip_and_have_the_documented_layout() -> None:
    """32 bytes: magic, version 2, flags, code, session, peer_session, sequence, time, CRC."""
    command = Command(
        dac_code=26214,
        sequence=7,
        time_ns=123_456_789,
        output_enabled=True,
        session=0x01020304,
        peer_session=0xA0B0C0D0,
    )
    frame = encode_command(command)
    assert len(frame) == FRAME_SIZE == 32
    assert frame[:4] == b"DEAC"
    assert (frame[4], frame[5]) == (2, 1)  # version, flags
    assert int.from_bytes(frame[6:8], "little") == 26214
    assert frame[8:12] == bytes([4, 3, 2, 1])  # session, little-endian
    assert int.from_bytes(frame[12:16], "little") == 0xA0B0C0D0
    assert int.from_bytes(frame[16:20], "little") == 7
    assert int.from_bytes(frame[20:28], "little") == 123_456_789
    assert int.from_bytes(frame[28:32], "little") == zlib.crc32(frame[:28])
    assert decode_command(frame) == command
    sample = Sample(
        adc_code=-123,
        sequence=2**32 - 1,
        time_ns=2**64 - 1,
        output_enabled=False,
        adc_rail=True,
        session=2**32 - 1,
        peer_session=0,
    )
    raw = encode_sample(sample)
    assert raw[:4] == b"DEAS"
    assert raw[5] == 0b10  # rail, output disabled
    assert int.from_bytes(raw[6:8], "little", signed=True) == -123
    assert decode_sample(raw) == sample


def test_a_version_1_frame_is_dropped_as_version() -> None:
    """The 24-byte frames of protocol version 1 are refused for their version, not length."""
    body = struct.pack("<4sBBHIQ", b"DEAS", 1, 1, 5, 1, 1000)
    v1 = body + struct.pack("<I", zlib.crc32(body))
    assert len(v1) == 24
    receiver = SampleReceiver()
    assert receiver.receive(v1) is None
    assert receiver.drops.by_reason == {DropReason.VERSION: 1}


def good(sequence: int, session: int = SESSION) -> bytes:
    return encode_sample(Sample(adc_code=100, sequence=sequence, time_ns=sequence, session=session))


def confirmed(first: int = 1, session: int = SESSION) -> SampleReceiver:
    """A receiver that has adopted ``session`` (its frames ``first`` .. ``first`` + 2)."""
    receiver = SampleReceiver()
    for k in range(CONFIRMATIONS):
        receiver.receive(good(first + k, session))
    assert receiver.sessions.session == session
    receiver.drops.by_reason.clear()
    return receiver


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
        (good(1)[:4] + b"\x01" + good(1)[5:], DropReason.VERSION),
        (corrupt_crc(good(1)), DropReason.CHECKSUM),
        (good(1)[:10] + b"\x55" + good(1)[11:], DropReason.CHECKSUM),  # a flipped payload byte
    ],
)
def test_malformed_frames_are_refused_with_their_reason(frame: bytes, reason: DropReason) -> None:
    with pytest.raises(FrameError) as caught:
        decode_sample(frame)
    assert caught.value.reason is reason
    receiver = confirmed()
    assert receiver.receive(frame) is None
    assert receiver.drops.by_reason == {reason: 1}


def test_out_of_order_and_replayed_frames_are_dropped() -> None:
    receiver = confirmed(first=7)  # 7, 8, 9
    for sequence in (10, 11, 9, 11, 12, 5, 13):
        receiver.receive(good(sequence))
    assert receiver.accepted == 1 + 4  # 9 (adopting), then 10, 11, 12, 13
    assert receiver.drops.by_reason == {DropReason.OUT_OF_ORDER: 3}


# -- sessions -----------------------------------------------------------------------------------


def test_a_session_is_adopted_after_three_consecutive_in_sequence_frames() -> None:
    """The first two frames of a session are held back (unconfirmed); the third is accepted."""
    receiver = SampleReceiver()
    got = [receiver.receive(good(k)) for k in (1, 2, 3, 4)]
    assert [s is not None for s in got] == [False, False, True, True]
    assert receiver.drops.by_reason == {DropReason.UNCONFIRMED_SESSION: 2}
    assert receiver.sessions.session == SESSION


def test_frames_out_of_sequence_do_not_confirm_a_session() -> None:
    """Repeated or older frames of a candidate do not count towards its confirmation."""
    sessions = SessionFilter()
    verdicts = [sessions.check(SESSION, k) for k in (5, 6, 6, 4, 7)]
    assert verdicts == [DropReason.UNCONFIRMED_SESSION] * 4 + [None]


def test_frames_of_a_session_with_scattered_sequences_do_not_confirm_it() -> None:
    """Three frames of a new session, each newer than the last but far apart (forged, or
    corrupted past the CRC): not a run, not adopted."""
    sessions = SessionFilter()
    step = SEQUENCE_WINDOW + 1
    verdicts = [sessions.check(SESSION, k * step) for k in (1, 2, 3, 4)]
    assert verdicts == [DropReason.UNCONFIRMED_SESSION] * 4
    assert sessions.session is None


def test_a_rebooted_device_is_adopted_and_its_old_session_is_then_stale() -> None:
    """A newer session (the device rebooted: its sequence starts again) is adopted after three
    frames; the old boot's frames, replayed afterwards, are stale_session."""
    receiver = confirmed(first=5000)
    rebooted = SESSION + 42
    got = [receiver.receive(good(k, rebooted)) for k in (1, 2, 3, 4)]
    assert [s is not None for s in got] == [False, False, True, True]
    assert receiver.sessions.session == rebooted
    assert receiver.sessions.adopted == 2
    assert receiver.receive(good(5003)) is None  # the earlier boot, even further in sequence
    assert receiver.drops.by_reason == {
        DropReason.UNCONFIRMED_SESSION: 2,
        DropReason.STALE_SESSION: 1,
    }


def test_a_replay_of_an_earlier_boot_is_refused_however_long_while_the_device_speaks() -> None:
    """Frames of an older session never take over while the current one is alive, however
    many and however in sequence they are."""
    receiver = confirmed(session=SESSION)
    for k in range(1, 101):
        assert receiver.receive(good(10_000 + k, SESSION - 1)) is None
        assert receiver.receive(good(3 + k)) is not None  # the device's own frames
    assert receiver.drops.by_reason == {DropReason.STALE_SESSION: 100}


def test_a_forged_session_that_took_the_link_gives_it_back_to_the_real_device() -> None:
    """Three valid-CRC frames of a newer session in sequence (forged: nothing is
    authenticated) take the link; the real device, still sending its own session, is stale
    only until the forged one has been quiet for CANDIDATE_PATIENCE frames, then adopted again
    by a confirmed run. Without taking back, the device would be shut out for good."""
    receiver = confirmed(session=SESSION)
    forged = SESSION + 1
    for k in (1, 2, 3):
        receiver.receive(good(k, forged))
    assert receiver.sessions.session == forged
    back = [receiver.receive(good(100 + k)) is not None for k in range(60)]
    assert receiver.sessions.session == SESSION
    first_back = back.index(True)
    assert CANDIDATE_PATIENCE < first_back <= CANDIDATE_PATIENCE + CONFIRMATIONS + 1
    assert all(back[first_back:])
    device_filter = SessionFilter()  # the device's side: a replayed host never takes over
    for k in (1, 2, 3):
        device_filter.check(SESSION, k)
    for k in (1, 2, 3):
        device_filter.check(forged, k)
    assert all(device_filter.check(SESSION, 100 + k) is not None for k in range(200))


def test_forged_frames_that_moved_the_sequence_on_cannot_shut_the_device_out() -> None:
    """Valid-CRC frames of the device's own session, each up to the window ahead, push the
    last sequence thousands ahead of the device's: its own frames are out of order, but only
    until the session has been quiet for CANDIDATE_PATIENCE frames; then a run of three of
    them sets the sequence back and they come through again."""
    receiver = confirmed(session=SESSION)
    for k in range(1, 20):
        receiver.receive(good(3 + k * 1000))  # each within the window of the one before
    back = [receiver.receive(good(4 + k)) is not None for k in range(60)]
    first_back = back.index(True)
    assert CANDIDATE_PATIENCE - 20 < first_back <= CANDIDATE_PATIENCE + CONFIRMATIONS + 1
    assert all(back[first_back:])


def test_one_valid_frame_of_a_far_future_session_neither_hijacks_nor_locks_out() -> None:
    """A corrupted frame that passes the CRC by chance, claiming a session far ahead: it is
    dropped, and the current session's frames keep coming (none are called stale)."""
    receiver = confirmed()
    future = (SESSION + 2**31 - 1) & 0xFFFFFFFF
    assert receiver.receive(good(2**32 - 1, future)) is None
    assert [receiver.receive(good(k)) is not None for k in range(4, 10)] == [True] * 6
    assert receiver.sessions.session == SESSION
    assert receiver.drops.by_reason == {DropReason.UNCONFIRMED_SESSION: 1}


def test_one_stray_frame_before_the_device_is_heard_does_not_lock_it_out() -> None:
    """Before any session is adopted, a single far-future frame is not adopted, so the real
    device's (older) session is not refused as stale: its run starts once the stray's has
    waited CANDIDATE_PATIENCE frames in vain."""
    receiver = SampleReceiver()
    receiver.receive(good(1, (SESSION + 2**30) & 0xFFFFFFFF))
    accepted = [receiver.receive(good(k)) is not None for k in range(1, 40)]
    first = CANDIDATE_PATIENCE + CONFIRMATIONS
    assert accepted == [False] * (first - 1) + [True] * (40 - first)
    assert receiver.sessions.session == SESSION


def test_stray_frames_between_a_devices_first_frames_do_not_lock_it_out() -> None:
    """Valid frames of ever new sessions, 15 between each two of the real device's first
    frames: its session is adopted all the same (strays wait their turn and never progress),
    and from then on every frame of it is taken."""
    receiver = SampleReceiver()
    verdicts = []
    for k in range(1, 2001):
        for stray in range(15):
            receiver.receive(good(stray, (SESSION + 1000 * k + stray) & 0xFFFFFFFF))
        verdicts.append(receiver.receive(good(k)) is not None)
    first = verdicts.index(True)
    assert first < 1000
    assert all(verdicts[first:])
    assert receiver.sessions.session == SESSION


def test_stray_frames_between_a_new_sessions_frames_restart_its_count() -> None:
    """Frames of the current session in between mean the new one is not (yet) alone."""
    sessions = SessionFilter()
    for k in range(1, 4):
        sessions.check(SESSION, k)
    new = SESSION + 1
    verdicts = [
        sessions.check(new, 1),
        sessions.check(new, 2),
        sessions.check(SESSION, 4),  # the old session is still talking
        sessions.check(new, 3),
    ]
    assert verdicts == [DropReason.UNCONFIRMED_SESSION] * 2 + [None] + [
        DropReason.UNCONFIRMED_SESSION
    ]
    assert sessions.session == SESSION


def test_one_frame_far_ahead_in_the_session_does_not_lock_the_peer_out() -> None:
    """A frame of the current session 2^31 - 1 ahead (a stray, or a forged one) is dropped:
    the peer's next frames are not taken for old ones."""
    receiver = confirmed()
    assert receiver.receive(good(3 + 2**31 - 1)) is None
    assert receiver.receive(good(3 + SEQUENCE_WINDOW + 1)) is None
    assert [receiver.receive(good(k)) is not None for k in range(4, 8)] == [True] * 4
    assert receiver.drops.by_reason == {DropReason.SEQUENCE_JUMP: 2}


def test_a_session_resumes_after_a_longer_gap_than_the_window_after_three_frames() -> None:
    """The link lost more than SEQUENCE_WINDOW frames (a cable out for seconds): the session
    picks up again on the third consecutive in-sequence frame after the gap."""
    receiver = confirmed()
    later = 3 + 10 * SEQUENCE_WINDOW
    got = [receiver.receive(good(later + k)) is not None for k in range(5)]
    assert got == [False, False, True, True, True]
    assert receiver.drops.by_reason == {DropReason.SEQUENCE_JUMP: 2}
    assert receiver.sessions.adopted == 1  # the same session, not a new one


def test_session_zero_is_nobodys() -> None:
    receiver = SampleReceiver()
    for k in range(1, 6):
        assert receiver.receive(good(k, 0)) is None
    assert receiver.drops.by_reason == {DropReason.WRONG_SESSION: 5}


def test_the_device_takes_commands_only_for_its_boot_and_in_session() -> None:
    """CommandReceiver: peer_session must be the device's; then the session rules above."""
    device = CommandReceiver(session=77)

    def command(sequence: int, session: int = 5, peer: int = 77) -> bytes:
        return encode_command(Command(100, sequence, 0, session=session, peer_session=peer))

    assert device.receive(command(1, peer=0)) is None  # the host has not heard it yet
    assert device.receive(command(2, peer=76)) is None  # meant for an earlier boot
    assert [device.receive(command(k)) is not None for k in (3, 4, 5, 6)] == [
        False,
        False,
        True,
        True,
    ]
    assert device.host_session == 5
    assert device.receive(command(6)) is None  # replayed
    assert device.receive(command(99, session=4)) is None  # an earlier host
    assert device.drops.by_reason == {
        DropReason.WRONG_SESSION: 2,
        DropReason.UNCONFIRMED_SESSION: 2,
        DropReason.OUT_OF_ORDER: 1,
        DropReason.STALE_SESSION: 1,
    }


def test_next_session_is_newer_than_the_echo_and_never_zero() -> None:
    assert next_session(0, 123_456) == 123_456  # the clock, when nothing is echoed
    assert next_session(100, 123_456) == 123_456  # the clock is newer
    assert next_session(200_000, 123_456) == 200_001  # the clock was set back
    assert next_session(2**32 - 1, 2**32 - 1) == 1  # wraps past 0, which means none
    assert next_session(0, 2**32) == 1
    for echo in (1, 2**31, 2**32 - 1, 12345):
        assert is_newer(next_session(echo, 12345), echo)


def test_sequence_numbers_wrap() -> None:
    assert is_newer(0, 2**32 - 1)
    assert is_newer(5, 2**32 - 10)
    assert not is_newer(2**32 - 1, 0)
    assert not is_newer(7, 7)


def test_slip_survives_escapes_noise_and_broken_frames() -> None:
    """Frames holding END and ESC bytes come through; a bad escape loses only its own frame."""
    tricky = encode_sample(
        Sample(adc_code=0xC0DB - 0x10000, sequence=2, time_ns=0xDBC0C0, session=0xC0DBC0DB)
    )
    assert b"\xc0" in tricky
    assert b"\xdb" in tricky
    stream = b"garbage\xdb\x01" + slip_encode(good(1)) + slip_encode(tricky)
    stream += b"\xc0\x01\xdb\x99\x02\xc0"  # a frame with a bad escape
    stream += b"".join(slip_encode(good(k)) for k in range(3, 7))
    decoder = SlipDecoder()
    out = []
    for k in range(0, len(stream), 7):  # in pieces, as a serial port delivers it
        out += decoder.feed(stream[k : k + 7])
    assert [decode_sample(f).sequence for f in out] == [1, 2, 3, 4, 5, 6]
    assert out[1] == tricky
    assert decoder.bad_frames == 2  # the garbage before the first END, the bad escape


@settings(max_examples=500, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=30))
def test_random_datagrams_never_crash_the_receiver(datagrams: list[bytes]) -> None:
    """Fuzz: anything is either a valid newer sample or a counted drop."""
    receiver = SampleReceiver()
    for datagram in datagrams:
        receiver.receive(datagram)
    assert receiver.accepted + receiver.drops.total == len(datagrams)


def test_thousands_of_valid_crc_frames_with_extreme_fields_never_raise_and_are_counted() -> None:
    """2000 such frames into a host receiver and into a device receiver, each confirmed on a
    session first: every frame is accepted or counted, and the real peer is still heard."""
    frames = extreme_frames(2000, seed=10, sessions=(SESSION, 9))
    host = confirmed()
    device = CommandReceiver(session=SESSION)
    for k in range(1, CONFIRMATIONS + 1):
        device.receive(encode_command(Command(0, k, 0, session=9, peer_session=SESSION)))
    before = device.accepted + device.drops.total
    for frame in frames:
        host.receive(frame)
        device.receive(frame)
    assert host.accepted + host.drops.total == 1 + len(frames)  # the adopting frame
    assert device.accepted + device.drops.total == before + len(frames)
    reasons = set(host.drops.by_reason) | set(device.drops.by_reason)
    assert {DropReason.MAGIC, DropReason.VERSION, DropReason.STALE_SESSION} <= reasons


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
    match = re.search(r"`((?:[0-9a-f]{2} ){31}[0-9a-f]{2})`", readme.read_text(encoding="utf-8"))
    assert match is not None
    example = Sample(-5, 1, 1000, session=3, peer_session=2)
    assert encode_sample(example) == bytes.fromhex(match.group(1))
