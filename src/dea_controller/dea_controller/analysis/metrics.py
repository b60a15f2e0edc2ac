"""Tracking errors of the paper's eq. (17): e_m and e_rms, in percent of the reference's range."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class TrackingErrors:
    """e_m and e_rms of eq. (17), percent, and the number of samples they were computed on."""

    max_error_percent: float  # e_m
    rms_error_percent: float  # e_rms
    samples: int


def tracking_errors(measured: ArrayLike, reference: ArrayLike) -> TrackingErrors:
    """Eq. (17) with y_a the measured displacement and y_r the reference at the same stamps.

    e_m = max|y_a - y_r| / (max y_r - min y_r) x 100 %, e_rms likewise with the RMS error.
    Raises ValueError for empty, mismatched or non-finite input or a reference without range.
    """
    y_a = np.asarray(measured, dtype=float)
    y_r = np.asarray(reference, dtype=float)
    if y_a.ndim != 1 or y_a.shape != y_r.shape:
        msg = f"measured and reference must be 1-D and equally long, got {y_a.shape}, {y_r.shape}"
        raise ValueError(msg)
    if y_a.size == 0:
        msg = "no samples to compute tracking errors on"
        raise ValueError(msg)
    if not (np.all(np.isfinite(y_a)) and np.all(np.isfinite(y_r))):
        msg = "measured and reference must be finite"
        raise ValueError(msg)
    span = float(np.max(y_r) - np.min(y_r))
    if span <= 0.0:
        msg = "the reference has no range (max = min): eq. (17) is undefined"
        raise ValueError(msg)
    error = y_a - y_r
    return TrackingErrors(
        max_error_percent=100.0 * float(np.max(np.abs(error))) / span,
        rms_error_percent=100.0 * float(np.sqrt(np.mean(error * error))) / span,
        samples=int(y_a.size),
    )


def whole_periods(t: ArrayLike, period: float, skip: int = 1) -> np.ndarray:
    """Boolean mask of the samples in the whole periods after the first ``skip`` ones.

    ``t`` is time since the start of the reference (s), so periods begin at multiples of
    ``period``. The window is the same for every controller: it starts ``skip`` periods after
    the first period boundary the data reaches (0 s when the data starts with the reference, as
    in lockstep; later when the loop started after the reference, as on the wall clock) and ends
    at the last complete period.
    """
    times = np.asarray(t, dtype=float)
    if not period > 0.0:
        msg = f"period must be positive, got {period}"
        raise ValueError(msg)
    if times.size == 0:
        return np.zeros(0, dtype=bool)
    tolerance = 1e-9 * period
    first = int(np.ceil((float(np.min(times)) - tolerance) / period))
    end_period = int(np.floor((float(np.max(times)) + tolerance) / period))
    if end_period <= first + skip:
        msg = (
            f"no whole period to measure: the data spans {float(np.min(times)):.3f}-"
            f"{float(np.max(times)):.3f} s, {skip} period(s) of {period} s are skipped"
        )
        raise ValueError(msg)
    return (times >= (first + skip) * period - tolerance) & (times < end_period * period)


SETTLING_BAND = 0.02  # of the step height (of the reference's range): the 2 % band


def settled_from(t: ArrayLike, error: ArrayLike, band: float) -> float:
    """The time (s) from which ``|error|`` stays within ``band`` to the end (inf: never)."""
    times, errors = np.asarray(t, dtype=float), np.asarray(error, dtype=float)
    outside = np.flatnonzero(np.abs(errors) > band)
    if outside.size == 0:
        return float(times[0])
    last = int(outside[-1])
    return float(times[last + 1]) if last + 1 < times.size else float("inf")


@dataclass(frozen=True)
class StepResponse:
    """A step's overshoot and 2 % settling, and the errors once settled, in % of its height."""

    overshoot: float  # %: the largest excursion beyond the final level (0: none)
    settling_time: float  # s after the step into the band for good (inf: never)
    max_error_percent: float  # from the settling on (over the whole run if never settled)
    rms_error_percent: float


def step_response(
    t: ArrayLike, measured: ArrayLike, reference: ArrayLike, step_time: float, height: float
) -> StepResponse:
    """The response to a step of ``height`` (m, either sign) at ``step_time`` (s).

    The reference is the step at the same stamps; samples before the step are left out.
    Raises ValueError for a zero height or no sample from the step on.
    """
    times = np.asarray(t, dtype=float)
    y_a, y_r = np.asarray(measured, dtype=float), np.asarray(reference, dtype=float)
    if not (np.isfinite(height) and height != 0.0):
        msg = f"the step's height must be finite and non-zero, got {height!r} m"
        raise ValueError(msg)
    after = times >= step_time - 1e-9
    if not np.any(after):
        msg = f"no sample from the step at {step_time:g} s on"
        raise ValueError(msg)
    times, y_a, y_r = times[after], y_a[after], y_r[after]
    size = abs(height)
    error = y_a - y_r
    settle = settled_from(times, error, SETTLING_BAND * size)
    settled = times >= min(settle, float(times[-1]))
    beyond = float(np.max((y_a - y_r[-1]) * np.sign(height)))
    return StepResponse(
        overshoot=max(beyond, 0.0) / size * 100.0,
        settling_time=settle - step_time,
        max_error_percent=float(np.max(np.abs(error[settled]))) / size * 100.0,
        rms_error_percent=float(np.sqrt(np.mean(error[settled] ** 2))) / size * 100.0,
    )


@dataclass(frozen=True)
class EventRecovery:
    """How the loop came back from an event (an e-stop, a push), in % of the reference's range."""

    peak_after: float  # %: the largest error once the event has ended
    recovery_time: float  # s after the event's end into the 2 % band for good (inf: never)


def event_recovery(
    t: ArrayLike, measured: ArrayLike, reference: ArrayLike, end: float, span: float
) -> EventRecovery:
    """The recovery after an event that ended at ``end`` (s), ``span`` (m) the reference's range.

    Raises ValueError for a range that is not positive or no sample after the event.
    """
    times = np.asarray(t, dtype=float)
    if not (np.isfinite(span) and span > 0.0):
        msg = f"the reference's range must be positive, got {span!r} m"
        raise ValueError(msg)
    after = times >= end
    if not np.any(after):
        msg = f"no sample after the event's end at {end:g} s"
        raise ValueError(msg)
    error = np.asarray(measured, dtype=float)[after] - np.asarray(reference, dtype=float)[after]
    return EventRecovery(
        peak_after=float(np.max(np.abs(error))) / span * 100.0,
        recovery_time=settled_from(times[after], error, SETTLING_BAND * span) - end,
    )
