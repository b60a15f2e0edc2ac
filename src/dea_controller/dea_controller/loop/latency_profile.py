"""The sensor-to-command latency a wall-clock loop showed, to replay it in the ROS-free loop.

A wall-clock run's plant (``plant_sim`` in realtime, or the hardware driver) times every sample
from its sending to the arrival of the command answering it, and writes the latencies as a
histogram in its stats file (:mod:`dea_interfaces.loop_timing`: bins of 20 us from 0, the last
one open at 5 ms), with the samples no command ever answered. A :class:`LatencyProfile` sums
those over runs; :meth:`LatencyProfile.sampler` draws from it, so that the closed loop
(:func:`dea_controller.loop.closed_loop.simulate`) delays each command as that loop did and
leaves unanswered the share of samples it left unanswered.

Times in s.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dea_interfaces.loop_timing import HISTOGRAM_BIN

# What a draw gives: the latency in s, or None for a sample never answered.
LatencySampler = Callable[[], float | None]
FloatArray = NDArray[np.float64]


def draw_sequence(sampler: LatencySampler, n: int) -> FloatArray:
    """N draws of ``sampler`` (s; NaN for None, a missed sample), as the batched loop takes them.

    Raises ValueError naming the sample of a draw that is neither None nor finite and >= 0.
    """
    draws = np.empty(n)
    for k in range(n):
        delay = checked_draw(sampler(), k)
        draws[k] = math.nan if delay is None else delay
    return draws


def checked_draw(delay: float | None, sample: int) -> float | None:
    """``delay`` if it is a draw (None, or finite and >= 0 s); ValueError naming ``sample``."""
    if delay is not None and not (math.isfinite(delay) and delay >= 0.0):
        msg = f"a latency draw must be None or finite and >= 0 s, got {delay!r} (sample {sample})"
        raise ValueError(msg)
    return delay


@dataclass(frozen=True)
class LatencyProfile:
    """A latency histogram (bins of ``bin_width`` s from 0, the last one open) and the misses."""

    name: str
    counts: tuple[int, ...]  # answers per bin; the last bin holds every latency from its start
    unanswered: int  # samples no command answered
    source: str = ""  # what was measured: where, when, how many runs
    bin_width: float = HISTOGRAM_BIN  # s

    def __post_init__(self) -> None:
        """Refuse a histogram with nothing in it, negative counts or a bad bin width."""
        if not (math.isfinite(self.bin_width) and self.bin_width > 0.0):
            msg = f"bin_width must be positive, got {self.bin_width}"
            raise ValueError(msg)
        if any(c < 0 for c in self.counts) or self.unanswered < 0:
            msg = "counts must be non-negative"
            raise ValueError(msg)
        if sum(self.counts) == 0:
            msg = f"latency profile {self.name!r} has no answered sample"
            raise ValueError(msg)

    @property
    def samples(self) -> int:
        """Samples sent: answered and unanswered."""
        return sum(self.counts) + self.unanswered

    @property
    def missed_share(self) -> float:
        """The share of samples no command answered."""
        return self.unanswered / self.samples

    def quantile(self, q: float) -> float:
        """The latency (s, a bin's upper edge) below which a share ``q`` of the answers lie."""
        cumulative = np.cumsum(self.counts)
        index = int(np.searchsorted(cumulative, q * cumulative[-1]))
        return (index + 1) * self.bin_width

    def sampler(self, seed: int = 0) -> LatencySampler:
        """Draws (seeded): a latency uniform within a bin drawn by its count, or None (missed).

        A latency in the open last bin is taken as the bin's start.
        """
        rng = np.random.default_rng(seed)
        weights = np.array([*self.counts, self.unanswered], dtype=float)
        cumulative = np.cumsum(weights / weights.sum())
        last = len(self.counts) - 1
        width = self.bin_width

        def draw() -> float | None:
            index = min(int(np.searchsorted(cumulative, rng.random(), side="right")), last + 1)
            if index > last:
                return None
            offset = 0.0 if index == last else float(rng.random())
            return (index + offset) * width

        return draw

    def draws(self, seed: int, n: int) -> FloatArray:
        """The first n draws of :meth:`sampler` of ``seed`` as an array (s; NaN: missed)."""
        return draw_sequence(self.sampler(seed), n)

    @classmethod
    def from_stats(
        cls, name: str, stats: Iterable[Mapping[str, Any]], source: str = ""
    ) -> LatencyProfile:
        """Sum the plants' (or drivers') stats files of several runs into one profile."""
        counts: list[int] = []
        unanswered = 0
        for run in stats:
            histogram = [int(c) for c in run["latency_histogram"]]
            if counts and len(histogram) != len(counts):
                msg = "the runs' latency histograms have different bins"
                raise ValueError(msg)
            counts = (
                [a + b for a, b in zip(counts, histogram, strict=True)] if counts else histogram
            )
            unanswered += int(run["unanswered"])
        return cls(name=name, counts=tuple(counts), unanswered=unanswered, source=source)

    def to_json(self) -> str:
        """The profile as JSON (what :meth:`load` reads)."""
        return json.dumps(
            {
                "name": self.name,
                "source": self.source,
                "bin_width": self.bin_width,
                "unanswered": self.unanswered,
                "counts": list(self.counts),
            },
            indent=1,
        )

    @classmethod
    def load(cls, path: Path) -> LatencyProfile:
        """A profile written by :meth:`to_json`."""
        data = json.loads(path.read_text(encoding="utf-8"))
        return cls(
            name=str(data["name"]),
            counts=tuple(int(c) for c in data["counts"]),
            unanswered=int(data["unanswered"]),
            source=str(data.get("source", "")),
            bin_width=float(data["bin_width"]),
        )
