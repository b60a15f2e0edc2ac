"""Hostile frames for fuzzing a receiver of the wire protocol (ROS-free; standard library).

Random bytes almost never pass the CRC-32 (1 in 2^32), so they test the framing and nothing
behind it. These frames are sealed with a valid CRC and carry fields at and around their
extremes (sessions and sequence numbers near 0, 2^31 and 2^32 - 1 and near a given session,
times near 2^63 and 2^64, codes at the rails), under either magic and a few versions, so that
every check past the CRC is exercised: the version, the peer session, the session rules, the
DAC ceiling. :func:`fuzz_frames` mixes them with random bytes and mutated genuine frames.
Used by the tests and the benchmarks of the device contract.
"""

from __future__ import annotations

import random
import struct
import zlib
from collections.abc import Iterator

from dea_hardware.wire import COMMAND_MAGIC, FRAME_SIZE, SAMPLE_MAGIC, VERSION

_BODY = struct.Struct("<4sBBHIIIQ")  # the layout of dea_hardware.wire, written out on purpose


def extreme_frames(count: int, seed: int, sessions: tuple[int, ...] = ()) -> list[bytes]:
    """``count`` frames with a valid CRC and extreme fields, the same for the same ``seed``.

    ``sessions`` are values to stay near (a receiver's own boot session, its peer's), so that
    some frames get past the session checks and reach the ones behind them.
    """
    rng = random.Random(seed)
    near = [s + d for s in sessions for d in (-1, 0, 1)]
    edges32 = [0, 1, 2, 2**31 - 1, 2**31, 2**31 + 1, 2**32 - 1, *near]
    edges64 = [0, 1, 2**63 - 1, 2**63, 2**64 - 1]

    def pick32() -> int:
        return (rng.choice(edges32) if rng.random() < 0.7 else rng.getrandbits(32)) & 0xFFFFFFFF

    frames = []
    for _ in range(count):
        body = _BODY.pack(
            rng.choice([SAMPLE_MAGIC, COMMAND_MAGIC]),
            rng.choice([VERSION, VERSION, VERSION, 1, 0, 255]),
            rng.getrandbits(8),
            rng.choice([0, 1, 0x7FFF, 0x8000, 0xFFFE, 0xFFFF, rng.getrandbits(16)]),
            pick32(),
            pick32(),
            pick32(),
            rng.choice(edges64) if rng.random() < 0.7 else rng.getrandbits(64),
        )
        frames.append(body + struct.pack("<I", zlib.crc32(body)))
    return frames


def fuzz_frames(
    templates: list[bytes], count: int, rng: random.Random, sessions: tuple[int, ...]
) -> Iterator[bytes]:
    """``count`` hostile frames made from genuine ``templates`` (frames seen on the link).

    A fifth are :func:`extreme_frames` near the link's ``sessions``; the rest are random bytes,
    genuine frames cut short, genuine frames replayed, and genuine frames with bytes changed
    under the old checksum (now wrong) or a new valid one (extreme fields past the CRC check),
    so that their sessions and sequence numbers are close to real.
    """
    extremes = iter(extreme_frames(count, rng.randrange(2**32), sessions))
    for _ in range(count):
        if rng.random() < 0.2:
            yield next(extremes)
            continue
        base = bytearray(rng.choice(templates))
        roll = rng.random()
        if roll < 0.15:
            yield rng.randbytes(rng.randrange(0, 3 * FRAME_SIZE))
            continue
        if roll < 0.25:
            yield bytes(base[: rng.randrange(0, len(base))]) + rng.randbytes(rng.randrange(0, 8))
            continue
        if roll < 0.35:
            yield bytes(base)  # a replay of a genuine frame
            continue
        body = base[:-4]
        for _ in range(rng.randrange(1, 4)):
            i = rng.randrange(len(body))
            body[i] = rng.choice([0x00, 0xFF, 0x7F, 0x80, rng.randrange(256)])
        if roll < 0.5:
            yield bytes(body) + bytes(base[-4:])  # the checksum no longer matches
        else:
            # a valid checksum over extreme fields: what random bytes never get past
            yield bytes(body) + zlib.crc32(bytes(body)).to_bytes(4, "little")
