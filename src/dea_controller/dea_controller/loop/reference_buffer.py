"""Reference samples received ahead of time, looked up at a measurement's stamp.

The reference generator publishes its trajectory ahead of the loop, so the controller never
waits for it on the critical path: each displacement sample is answered against the reference
at that sample's stamp. Between two received samples the position is interpolated with a cubic
Hermite spline on the received velocities (error of order (omega h)^4 for a sine sampled every h),
velocity and acceleration linearly.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from dea_controller.loop.reference import ReferenceSample


@dataclass(frozen=True)
class BufferedReference:
    """A looked-up reference and whether it leans on a held sample (a rejected input)."""

    sample: ReferenceSample
    held: bool


class ReferenceBuffer:
    """Time-ordered reference samples keyed by integer nanosecond stamps."""

    def __init__(self, max_samples: int = 100_000) -> None:
        """Keep at most ``max_samples`` samples (the oldest are dropped first)."""
        if max_samples < 2:
            msg = f"max_samples must be at least 2, got {max_samples}"
            raise ValueError(msg)
        self._max = max_samples
        self._stamps: list[int] = []
        self._samples: list[ReferenceSample] = []
        self._held: list[bool] = []
        self.out_of_order = 0  # samples refused because they were older than the newest

    def __len__(self) -> int:
        """Number of samples held."""
        return len(self._stamps)

    def nearest(self, stamp_ns: int) -> ReferenceSample | None:
        """The received sample nearest in time to ``stamp_ns`` (an end of the window), or None."""
        if not self._stamps:
            return None
        return self._samples[0] if stamp_ns < self._stamps[0] else self._samples[-1]

    def add(self, stamp_ns: int, sample: ReferenceSample, *, held: bool = False) -> bool:
        """Append a sample; a repeat of the newest stamp is ignored, an older one is refused.

        ``held`` marks a sample that stands in for a rejected one (the last valid value held).

        Returns whether the sample was stored.
        """
        if self._stamps and stamp_ns <= self._stamps[-1]:
            if stamp_ns < self._stamps[-1]:
                self.out_of_order += 1
            return False
        self._stamps.append(stamp_ns)
        self._samples.append(sample)
        self._held.append(held)
        if len(self._stamps) > self._max:
            self._drop(len(self._stamps) - self._max)
        return True

    def _drop(self, count: int) -> None:
        del self._stamps[:count]
        del self._samples[:count]
        del self._held[:count]

    def covers(self, stamp_ns: int) -> bool:
        """Whether a lookup at ``stamp_ns`` would be answered from received samples."""
        return bool(self._stamps) and self._stamps[0] <= stamp_ns <= self._stamps[-1]

    def at(self, stamp_ns: int) -> BufferedReference | None:
        """The reference at ``stamp_ns``, or None when no two samples bracket it."""
        if not self.covers(stamp_ns):
            return None
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if self._stamps[i] == stamp_ns:
            return BufferedReference(self._samples[i], self._held[i])
        t0, t1 = self._stamps[i - 1], self._stamps[i]
        s0, s1 = self._samples[i - 1], self._samples[i]
        h = (t1 - t0) * 1e-9
        u = (stamp_ns - t0) / (t1 - t0)
        u2, u3 = u * u, u * u * u
        position = (
            (2 * u3 - 3 * u2 + 1) * s0.position
            + (u3 - 2 * u2 + u) * h * s0.velocity
            + (-2 * u3 + 3 * u2) * s1.position
            + (u3 - u2) * h * s1.velocity
        )
        sample = ReferenceSample(
            position=position,
            velocity=s0.velocity + u * (s1.velocity - s0.velocity),
            acceleration=s0.acceleration + u * (s1.acceleration - s0.acceleration),
        )
        return BufferedReference(sample, self._held[i - 1] or self._held[i])

    def discard_before(self, stamp_ns: int) -> None:
        """Drop samples no longer needed to answer lookups at or after ``stamp_ns``."""
        i = bisect.bisect_right(self._stamps, stamp_ns) - 1
        if i > 0:
            self._drop(i)
