"""Desired trajectories x_d(t) with their derivatives: sine (eqs. A.4-A.6), triangle, step.

All in SI: t in s, positions in m, velocities in m/s, accelerations in m/s^2. Time is measured
from the start of the trajectory; sine and triangle start at their lowest point, offset -
amplitude, like the paper's r = A sin(2 pi f t - pi/2) + B; a step starts at the offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from dea_controller.laws.base import require_finite, require_positive


@dataclass(frozen=True)
class ReferenceSample:
    """x_d, its velocity and its acceleration at one instant."""

    position: float  # m
    velocity: float  # m/s
    acceleration: float  # m/s^2


class Trajectory(Protocol):
    """A desired trajectory: a pure function of time."""

    def sample(self, t: float) -> ReferenceSample:
        """x_d and its derivatives at time ``t`` (s) after the start."""


@dataclass(frozen=True)
class SineTrajectory:
    """r = A sin(2 pi f t - pi/2) + B (eq. A.4) and its derivatives (eqs. A.5, A.6)."""

    amplitude: float  # A, m
    offset: float  # B, m
    frequency: float  # f, Hz

    def __post_init__(self) -> None:
        """Refuse a non-finite amplitude or offset, or a non-positive frequency."""
        require_finite("amplitude", self.amplitude)
        require_finite("offset", self.offset)
        require_positive("frequency", self.frequency)

    def sample(self, t: float) -> ReferenceSample:
        """Eqs. (A.4)-(A.6) at ``t``."""
        w = 2.0 * math.pi * self.frequency
        phase = w * t - math.pi / 2.0
        return ReferenceSample(
            position=self.amplitude * math.sin(phase) + self.offset,
            velocity=w * self.amplitude * math.cos(phase),
            acceleration=-w * w * self.amplitude * math.sin(phase),
        )


@dataclass(frozen=True)
class TriangleTrajectory:
    """Symmetric triangle between B - A and B + A with the given period (the paper's Fig. 10)."""

    amplitude: float  # A, m
    offset: float  # B, m
    period: float  # s

    def __post_init__(self) -> None:
        """Refuse a non-finite amplitude or offset, or a non-positive period."""
        require_finite("amplitude", self.amplitude)
        require_finite("offset", self.offset)
        require_positive("period", self.period)

    def sample(self, t: float) -> ReferenceSample:
        """Rising for the first half period, falling for the second; acceleration 0."""
        phase = (t / self.period) % 1.0
        slope = 4.0 * self.amplitude / self.period
        if phase < 0.5:
            return ReferenceSample(
                self.offset - self.amplitude + slope * phase * self.period, slope, 0.0
            )
        return ReferenceSample(
            self.offset + self.amplitude - slope * (phase - 0.5) * self.period, -slope, 0.0
        )


@dataclass(frozen=True)
class StepTrajectory:
    """x_d = B before ``step_time``, B + A from then on."""

    amplitude: float  # A, m
    offset: float  # B, m
    step_time: float = 0.0  # s

    def __post_init__(self) -> None:
        """Refuse non-finite values."""
        require_finite("amplitude", self.amplitude)
        require_finite("offset", self.offset)
        require_finite("step_time", self.step_time)

    def sample(self, t: float) -> ReferenceSample:
        """A step: zero derivatives everywhere but at the edge, where they do not exist."""
        position = self.offset + (self.amplitude if t >= self.step_time else 0.0)
        return ReferenceSample(position, 0.0, 0.0)


WAVEFORMS = ("sine", "triangle", "step")


def make_trajectory(
    waveform: str,
    *,
    amplitude: float,
    offset: float,
    frequency: float,
    period: float,
    step_time: float = 0.0,
) -> Trajectory:
    """Build the trajectory named ``waveform``; ValueError names what is wrong."""
    if waveform == "sine":
        return SineTrajectory(amplitude, offset, frequency)
    if waveform == "triangle":
        return TriangleTrajectory(amplitude, offset, period)
    if waveform == "step":
        return StepTrajectory(amplitude, offset, step_time)
    msg = f"waveform must be one of {', '.join(WAVEFORMS)}, got {waveform!r}"
    raise ValueError(msg)
