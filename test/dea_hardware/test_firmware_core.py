"""The firmware's C core (src/dea_hardware/firmware) against the protocol's Python definition.

The core is built for the host as a shared library (``make -C src/dea_hardware/firmware lib``)
and driven through ctypes with the same frames and bytes as :mod:`dea_hardware.wire`: every
decision (accepted, or the drop reason), every counter and every byte it sends must be the
Python one's. The C unit tests (cmocka, under the sanitizers) are ``make firmware``'s.
"""

from __future__ import annotations

import ctypes
import random
import subprocess
import zlib
from collections.abc import Iterator
from pathlib import Path

import pytest

from dea_hardware.wire import (
    FRAME_SIZE,
    Command,
    CommandReceiver,
    Sample,
    SlipDecoder,
    encode_command,
    encode_sample,
    slip_encode,
)
from rigkit.fuzz import extreme_frames

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "src" / "dea_hardware" / "firmware"
LIBRARY = REPO / "build" / "firmware" / "libdea_device.so"
SESSION = 900_000  # the device's boot session
HOST = 1_700_000_000  # a host session
# the core's dea_drop_reason values, in its order (wire.h)
REASONS = [
    "accepted",
    "length",
    "magic",
    "version",
    "checksum",
    "out_of_order",
    "sequence_jump",
    "framing",
    "stale_session",
    "unconfirmed_session",
    "wrong_session",
    "above_ceiling",
]


class _Command(ctypes.Structure):
    _fields_ = [
        ("dac_code", ctypes.c_uint16),
        ("sequence", ctypes.c_uint32),
        ("time_ns", ctypes.c_uint64),
        ("output_enabled", ctypes.c_bool),
        ("session", ctypes.c_uint32),
        ("peer_session", ctypes.c_uint32),
    ]


class _Sample(ctypes.Structure):
    _fields_ = [
        ("adc_code", ctypes.c_int16),
        ("sequence", ctypes.c_uint32),
        ("time_ns", ctypes.c_uint64),
        ("output_enabled", ctypes.c_bool),
        ("adc_rail", ctypes.c_bool),
        ("session", ctypes.c_uint32),
        ("peer_session", ctypes.c_uint32),
    ]


@pytest.fixture(scope="module")
def core() -> ctypes.CDLL:
    """The core, built for this host now (so that it is the source's).

    cc and make are what ``make setup`` requires (it installs build-essential): without them
    this fails, as the workspace's own build would.
    """
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "lib"], check=True)
    lib = ctypes.CDLL(str(LIBRARY))
    lib.dea_crc32.restype = ctypes.c_uint32
    lib.dea_crc32.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
    lib.dea_command_receiver_size.restype = ctypes.c_size_t
    lib.dea_command_receiver_init.restype = ctypes.c_bool
    lib.dea_command_receiver_init.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    lib.dea_command_receiver_receive.restype = ctypes.c_int
    lib.dea_command_receiver_receive.argtypes = [
        ctypes.c_void_p,
        ctypes.c_char_p,
        ctypes.c_size_t,
        ctypes.POINTER(_Command),
    ]
    lib.dea_command_receiver_host_session.restype = ctypes.c_uint32
    lib.dea_command_receiver_host_session.argtypes = [ctypes.c_void_p]
    lib.dea_command_receiver_drops.restype = ctypes.c_uint32
    lib.dea_command_receiver_drops.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.dea_command_receiver_accepted.restype = ctypes.c_uint32
    lib.dea_command_receiver_accepted.argtypes = [ctypes.c_void_p]
    lib.dea_encode_sample.argtypes = [ctypes.POINTER(_Sample), ctypes.c_char_p]
    lib.dea_encode_command.argtypes = [ctypes.POINTER(_Command), ctypes.c_char_p]
    lib.dea_slip_encode.restype = ctypes.c_size_t
    lib.dea_slip_encode.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p]
    lib.dea_slip_decoder_size.restype = ctypes.c_size_t
    lib.dea_slip_decoder_init.argtypes = [ctypes.c_void_p]
    lib.dea_slip_feed.restype = ctypes.c_bool
    lib.dea_slip_feed.argtypes = [ctypes.c_void_p, ctypes.c_uint8]
    lib.dea_slip_decoder_frame.restype = ctypes.POINTER(ctypes.c_uint8)
    lib.dea_slip_decoder_frame.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t)]
    lib.dea_slip_decoder_bad_frames.restype = ctypes.c_uint32
    lib.dea_slip_decoder_bad_frames.argtypes = [ctypes.c_void_p]
    return lib


class CReceiver:
    """The core's command receiver, with CommandReceiver's answers."""

    def __init__(self, lib: ctypes.CDLL, session: int) -> None:
        self.lib = lib
        self.state = ctypes.create_string_buffer(lib.dea_command_receiver_size())
        assert lib.dea_command_receiver_init(self.state, session)

    def receive(self, frame: bytes) -> tuple[str, Command | None]:
        out = _Command()
        reason = REASONS[self.lib.dea_command_receiver_receive(self.state, frame, len(frame), out)]
        if reason != "accepted":
            return reason, None
        command = Command(
            out.dac_code,
            out.sequence,
            out.time_ns,
            out.output_enabled,
            out.session,
            out.peer_session,
        )
        return reason, command

    def drops(self) -> dict[str, int]:
        counts = {
            r: self.lib.dea_command_receiver_drops(self.state, i) for i, r in enumerate(REASONS)
        }
        return {r: n for r, n in counts.items() if n and r != "accepted"}

    @property
    def accepted(self) -> int:
        return int(self.lib.dea_command_receiver_accepted(self.state))

    @property
    def host_session(self) -> int:
        return int(self.lib.dea_command_receiver_host_session(self.state))


def python_answer(receiver: CommandReceiver, frame: bytes) -> tuple[str, Command | None]:
    """CommandReceiver.receive's answer, with the reason it counted when it drops."""
    before = dict(receiver.drops.by_reason)
    command = receiver.receive(frame)
    if command is not None:
        return "accepted", command
    (reason,) = [r for r, n in receiver.drops.by_reason.items() if n != before.get(r, 0)]
    return reason.value, None


def assert_same_receivers(core: ctypes.CDLL, frames: list[bytes]) -> dict[str, int]:
    """Both receivers, frame by frame: the same answers, counters and host session."""
    python, c = CommandReceiver(SESSION), CReceiver(core, SESSION)
    for k, frame in enumerate(frames):
        assert c.receive(frame) == python_answer(python, frame), k
        assert c.host_session == python.host_session, k
    assert c.drops() == {r.value: n for r, n in python.drops.by_reason.items()}
    assert c.accepted == python.accepted
    return c.drops()


def command(sequence: int, session: int = HOST, peer: int = SESSION, code: int = 1000) -> bytes:
    return encode_command(Command(code, sequence & 0xFFFFFFFF, sequence, True, session, peer))


def hosts_over_time(rng: random.Random) -> Iterator[bytes]:
    """A link's commands: hosts that start, restart, reorder, replay and lose frames."""
    sessions = [HOST, HOST + 1, HOST + 5, HOST - 3]
    sequence = {s: rng.choice([0, 2**32 - 5, 2**31]) for s in sessions}
    history: list[bytes] = []
    for _ in range(4000):
        session = rng.choice(sessions[:2]) if rng.random() < 0.9 else rng.choice(sessions)
        step = rng.choice([1, 1, 1, 1, 2, 0, -1, 1025, 2000, -(2**31)])
        sequence[session] = (sequence[session] + step) & 0xFFFFFFFF
        frame = command(sequence[session], session, rng.choice([SESSION] * 9 + [SESSION + 1]))
        if history and rng.random() < 0.05:
            frame = rng.choice(history)  # a replay
        history.append(frame)
        yield frame


def test_the_crc_is_zlibs(core: ctypes.CDLL) -> None:
    rng = random.Random(1)
    for size in [0, 1, 28, 31, 32, 1000]:
        data = rng.randbytes(size)
        assert core.dea_crc32(data, size) == zlib.crc32(data)


def test_the_frames_the_core_encodes_are_wire_pys_to_the_byte(core: ctypes.CDLL) -> None:
    """Samples and commands with fields at their edges and at random."""
    rng = random.Random(2)
    for _ in range(2000):
        sample = Sample(
            rng.choice([-32768, -1, 0, 1, 32767, rng.randint(-32768, 32767)]),
            rng.getrandbits(32),
            rng.getrandbits(64),
            rng.random() < 0.5,
            rng.random() < 0.5,
            rng.getrandbits(32),
            rng.getrandbits(32),
        )
        out = ctypes.create_string_buffer(FRAME_SIZE)
        c_sample = _Sample(
            sample.adc_code,
            sample.sequence,
            sample.time_ns,
            sample.output_enabled,
            sample.adc_rail,
            sample.session,
            sample.peer_session,
        )
        core.dea_encode_sample(c_sample, out)
        assert out.raw == encode_sample(sample)
        cmd = Command(rng.getrandbits(16), rng.getrandbits(32), rng.getrandbits(64))
        c_command = _Command(cmd.dac_code, cmd.sequence, cmd.time_ns, True, 0, 0)
        core.dea_encode_command(c_command, out)
        assert out.raw == encode_command(cmd)


def test_fuzzed_frames_get_the_same_answers_and_counts(core: ctypes.CDLL) -> None:
    """10,000 valid-CRC frames with extreme fields near both sessions, and as many with bytes
    flipped or cut: each answer (accepted, or the drop reason) is CommandReceiver's."""
    rng = random.Random(3)
    frames = extreme_frames(10_000, seed=4, sessions=(SESSION, HOST))
    damaged = []
    for frame in frames:
        cut = bytearray(frame[: rng.choice([FRAME_SIZE] * 6 + [0, 3, 4, 5, 24, 31])])
        if cut and rng.random() < 0.5:
            cut[rng.randrange(len(cut))] ^= 1 << rng.randrange(8)
        damaged.append(bytes(cut) + (rng.randbytes(1) if rng.random() < 0.05 else b""))
    drops = assert_same_receivers(core, frames + damaged)
    # the frames reached each check of a frame's own (the sessions': the next test)
    checks = {"length", "magic", "version", "checksum", "wrong_session", "unconfirmed_session"}
    assert checks <= set(drops)


def test_hosts_that_restart_replay_and_lose_frames_are_followed_alike(core: ctypes.CDLL) -> None:
    """Sessions adopted, jumps, replays and reorderings over 4,000 commands of four hosts, three
    times: the same answer to every frame, the same host session after each."""
    for seed in range(3):
        drops = assert_same_receivers(core, list(hosts_over_time(random.Random(seed))))
        checks = {"out_of_order", "sequence_jump", "stale_session", "unconfirmed_session"}
        assert checks | {"wrong_session"} <= set(drops)


def test_slip_streams_give_the_same_frames_and_bad_frame_counts(core: ctypes.CDLL) -> None:
    """Encoded frames with END and ESC in them, run together with junk, bad escapes and
    endless runs: the core's decoder finds what SlipDecoder finds, byte by byte."""
    rng = random.Random(5)
    stream = bytearray()
    for _ in range(3000):
        what = rng.random()
        if what < 0.6:
            frame = bytes(
                rng.choice([0xC0, 0xDB, 0xDC, 0xDD, rng.getrandbits(8)]) for _ in range(32)
            )
            encoded = slip_encode(frame)
            out = ctypes.create_string_buffer(2 * len(frame) + 2)
            size = core.dea_slip_encode(frame, len(frame), out)
            assert out.raw[:size] == encoded
            stream += encoded
        elif what < 0.8:
            stream += bytes([0xDB, rng.getrandbits(8)])  # an escape, maybe bad
        elif what < 0.9:
            stream += rng.randbytes(rng.randrange(1, 40))
        elif what < 0.95:  # frames at the decoder's length limit (4 frames), and one over
            stream += bytes([0xC0]) + bytes([0x55] * rng.choice([127, 128, 129])) + bytes([0xC0])
        else:
            stream += bytes(rng.getrandbits(8) & 0x7F for _ in range(300))  # no END for long
    python = SlipDecoder()
    expected = python.feed(bytes(stream))
    decoder = ctypes.create_string_buffer(core.dea_slip_decoder_size())
    core.dea_slip_decoder_init(decoder)
    found = []
    size = ctypes.c_size_t()
    for byte in stream:
        if core.dea_slip_feed(decoder, byte):
            frame = core.dea_slip_decoder_frame(decoder, ctypes.byref(size))
            found.append(bytes(frame[: size.value]))
    assert found == expected
    assert len(found) > 1000
    assert core.dea_slip_decoder_bad_frames(decoder) == python.bad_frames > 100
