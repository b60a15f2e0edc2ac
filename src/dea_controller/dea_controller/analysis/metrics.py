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
