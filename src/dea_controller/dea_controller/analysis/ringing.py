"""Ringing: a voltage oscillation that the reference does not have (ROS-free).

A loop that tracks a periodic reference asks, once settled, for a periodic voltage: the
reference's fundamental and its harmonics (eq. 15 is nonlinear, so the harmonics are there).
A loop driven unstable for a while (a burst of late commands, a device process descheduled for
tens of ms, gains too high for the loop's delay) oscillates at a frequency of its own, which no
period of the reference explains: 20-50 Hz for this plant and these gains at 1 kHz, where a
loop with 5 ms of delay or one starved for 30 ms rings (measured in-process; docs/realtime.md).
The sensor's quantisation (0.61 um steps) makes the commands of a healthy loop chatter too, but
at 200-500 Hz, sample by sample.

So, over the whole periods that eq. (17) measures:

1. the command in force at each recorded sample (an unanswered sample keeps the last one, as
   the plant does); where nothing was recorded for more than ``MAX_GAP_PERIODS`` sample periods
   (a recorder that fell behind) the window is cut, and each piece is scored on its own, on an
   even grid at the median sample period;
2. minus its slow periodic part: a least-squares Fourier series on the reference's period, with
   the harmonics below ``band_bottom`` (at most ``MAX_HARMONICS`` of them);
3. band-passed (zero phase) to ``band_bottom``-``band_top``: what is left of the reference's
   own shape and the loop's slow settling is below the band, the chatter above it, a ring in it;
4. its RMS over consecutive ``segment`` s slices, so that a short burst is not averaged away;
5. the score: the largest slice's RMS in % of the periodic part's span (peak-to-peak). The run
   rings if the score is above ``threshold``.

A healthy loop's command has little in the band: its periodic shape is slow (the reference is
0.1-4 Hz), so the score of a loop that does not ring is the in-band part of the chatter and
of the reference's higher harmonics.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.signal import butter, sosfiltfilt

RING_THRESHOLD = 5.0  # % of the voltage span, RMS over one segment: healthy loops 0.5-2.4
RING_SEGMENT = 0.1  # s
RING_BAND_BOTTOM = 15.0  # Hz: the reference's shape and the loop's settling are below
RING_BAND_TOP = 150.0  # Hz: a ring is below, the quantisation chatter above
MAX_HARMONICS = 50  # of the reference's frequency, in the periodic fit
MIN_SEGMENT_SAMPLES = 10  # a slice with fewer samples is not scored
MAX_GAP_PERIODS = 5  # sample periods without a recorded sample that split the window
FILTER_ORDER = 4


@dataclass(frozen=True)
class Ringing:
    """How far a run's voltage strays from a periodic one, and where."""

    score: float  # %: the largest segment's band-limited residual RMS over the voltage's span
    at: float  # s: where that segment starts (the time axis given)
    span: float  # V: peak-to-peak of the periodic part
    harmonics: int  # of the reference's frequency, fitted
    threshold: float  # %
    rings: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self)


def _fourier_basis(t: np.ndarray, frequency: float, harmonics: int) -> np.ndarray:
    """Columns 1, cos(2 pi k f t), sin(2 pi k f t) for k = 1..harmonics."""
    phase = 2.0 * math.pi * frequency * t
    columns = [np.ones_like(t)]
    for k in range(1, harmonics + 1):
        columns += [np.cos(k * phase), np.sin(k * phase)]
    return np.column_stack(columns)


def _held(voltage: np.ndarray) -> np.ndarray:
    """Each sample's command in force: a NaN (unanswered) sample keeps the one before it."""
    answered = np.isfinite(voltage)
    return voltage[np.maximum.accumulate(np.where(answered, np.arange(voltage.size), 0))]


def _pieces(time: np.ndarray, period: float) -> list[slice]:
    """The runs of samples without a gap of more than ``MAX_GAP_PERIODS`` sample periods.

    A gap is time nothing was recorded (a recorder or a sampler that fell behind): nothing is
    known of the command there, so it is neither held across nor filtered across.
    """
    breaks = np.flatnonzero(np.diff(time) > MAX_GAP_PERIODS * period) + 1
    edges = [0, *breaks.tolist(), time.size]
    return [slice(a, b) for a, b in itertools.pairwise(edges)]


def _segment_rms(
    t: np.ndarray, residual: np.ndarray, period: float, sos: np.ndarray, segment: float
) -> tuple[float, float]:
    """(largest RMS, its segment's start) of one gap-free piece, on an even grid, filtered."""
    grid = t[0] + period * np.arange(math.floor((t[-1] - t[0]) / period + 1e-9) + 1)
    if grid.size <= 3 * (2 * len(sos) + 1) or grid[-1] - grid[0] < segment:
        return 0.0, float(t[0])  # too short to filter or to hold one segment
    filtered = sosfiltfilt(sos, np.interp(grid, t, residual))
    slices = np.floor((grid - grid[0]) / segment + 1e-9).astype(int)
    counts = np.bincount(slices)
    sums = np.bincount(slices, weights=filtered * filtered)
    rms = np.where(counts >= MIN_SEGMENT_SAMPLES, np.sqrt(sums / np.maximum(counts, 1)), 0.0)
    worst = int(np.argmax(rms))
    return float(rms[worst]), float(grid[0] + worst * segment)


def ringing(
    time: np.ndarray,
    voltage: np.ndarray,
    frequency: float,
    *,
    threshold: float = RING_THRESHOLD,
    segment: float = RING_SEGMENT,
    band_bottom: float = RING_BAND_BOTTOM,
    band_top: float = RING_BAND_TOP,
) -> Ringing:
    """The ringing score of ``voltage`` (V) at ``time`` (s); the reference is at ``frequency`` Hz.

    Give the samples of the measured window (whole periods), in time order; a NaN voltage is a
    sample left unanswered. Raises ValueError for what cannot be scored: unsorted or too few
    samples, none answered, a non-positive frequency, segment, band or threshold.
    """
    time, voltage = np.asarray(time, dtype=float), np.asarray(voltage, dtype=float)
    if time.shape != voltage.shape or time.ndim != 1:
        msg = f"time and voltage must be 1-D and alike, got {time.shape} and {voltage.shape}"
        raise ValueError(msg)
    for name, value in (
        ("frequency", frequency),
        ("segment", segment),
        ("threshold", threshold),
        ("band_bottom", band_bottom),
        ("band_top", band_top),
    ):
        if not (math.isfinite(value) and value > 0.0):
            msg = f"{name} must be positive, got {value}"
            raise ValueError(msg)
    if band_top <= band_bottom:
        msg = f"band_top must be above band_bottom, got {band_bottom:g}-{band_top:g} Hz"
        raise ValueError(msg)
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0.0):
        msg = "time must be finite and increasing"
        raise ValueError(msg)
    if not np.any(np.isfinite(voltage)):
        msg = "no sample was answered: there is no voltage to score"
        raise ValueError(msg)
    first = int(np.argmax(np.isfinite(voltage)))  # the window's commands start at its first
    t, v = time[first:], _held(voltage[first:])
    period = float(np.median(np.diff(t))) if t.size > 1 else math.inf
    nyquist = 0.5 / period
    if band_bottom >= nyquist:
        msg = f"{2 * nyquist:g} Hz sampling cannot show a ring above {band_bottom:g} Hz"
        raise ValueError(msg)
    harmonics = max(1, min(MAX_HARMONICS, math.ceil(band_bottom / frequency) - 1))
    basis = _fourier_basis(t, frequency, harmonics)
    if t.size < 4 * basis.shape[1]:
        msg = (
            f"{t.size} samples are too few to fit {harmonics} harmonics "
            f"(needs {4 * basis.shape[1]})"
        )
        raise ValueError(msg)
    coefficients, *_ = np.linalg.lstsq(basis, v, rcond=None)
    periodic = basis @ coefficients
    residual = v - periodic
    band = [band_bottom / nyquist, min(band_top / nyquist, 0.99)]
    pieces = _pieces(t, period)
    if not any(t[p][-1] - t[p][0] >= segment for p in pieces):
        msg = f"no gap-free stretch of the window lasts one {segment:g} s segment"
        raise ValueError(msg)
    sos = butter(FILTER_ORDER, band, btype="bandpass", output="sos")  # designed once
    rms, at = max(_segment_rms(t[p], residual[p], period, sos, segment) for p in pieces)
    span = float(np.ptp(periodic))
    # a constant voltage (an idle run) has no span: any residual at all is then a ring
    score = 100.0 * rms / span if span > 0.0 else (math.inf if rms > 0 else 0.0)
    return Ringing(
        score=float(score),
        at=at,
        span=span,
        harmonics=harmonics,
        threshold=threshold,
        rings=bool(score > threshold),
    )
