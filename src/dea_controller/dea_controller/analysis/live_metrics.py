"""Eq. (17) live, period by period, as samples arrive (ROS-free).

The same measurement as :func:`~dea_controller.analysis.bag_metrics.bag_metrics`, computed as
the run goes: trajectory time counts from the first reference sample; the reference at a
displacement sample's stamp is the cubic Hermite interpolation on the reference samples around
it; displacement samples are taken once per stamp; the window is the whole periods after the
first ``skip`` ones from the first period boundary the displacement reaches
(:func:`~dea_controller.analysis.metrics.whole_periods`). Each period is measured once the
displacement and the reference have both reached its end: by itself (e_m, e_rms of that period),
and the window so far, whose figures at the run's end are those of the recorded bag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from dea_controller.analysis.metrics import TrackingErrors, tracking_errors


@dataclass(frozen=True)
class PeriodErrors:
    """One whole period measured, and the window up to it."""

    index: int  # k: the period [k T, (k+1) T) of trajectory time
    end_ns: int  # the period's end, on the samples' clock (ns)
    period: TrackingErrors  # of this period alone, % of its reference's range
    window: TrackingErrors | None  # over the window so far; None before it begins


class LiveTrackingErrors:
    """Feed reference and displacement samples (ns stamps); take the periods completed."""

    def __init__(self, period: float, skip: int = 1) -> None:
        """``period`` s of the reference; ``skip`` whole periods left out of the window."""
        if not (math.isfinite(period) and period > 0.0):
            msg = f"period must be positive and finite, got {period!r} s"
            raise ValueError(msg)
        if skip < 0:
            msg = f"skip must be >= 0 whole periods, got {skip}"
            raise ValueError(msg)
        self._period_ns = round(period * 1e9)
        self._skip = skip
        self._origin_ns: int | None = None  # the first reference sample's stamp
        self._reference: list[tuple[int, float, float]] = []  # (ns, m, m/s), from the origin
        self._displacement: list[tuple[int, float]] = []  # (ns, m) not yet measured
        self._last_displacement_ns: int | None = None
        self._next_index: int | None = None  # the next period to measure
        self._first_index: int | None = None  # the first whole period the displacement covers
        # the window so far: max |error|, sum of squared errors, samples, reference extremes
        self._max_error = 0.0
        self._square_sum = 0.0
        self._samples = 0
        self._low, self._high = math.inf, -math.inf

    def add_reference(self, stamp_ns: int, position: float, velocity: float) -> None:
        """A reference sample (m, m/s); samples older than the newest are ignored."""
        if self._origin_ns is None:
            self._origin_ns = stamp_ns
        if self._reference and stamp_ns <= self._reference[-1][0]:
            return
        self._reference.append((stamp_ns, position, velocity))

    def add_displacement(self, stamp_ns: int, position: float) -> None:
        """A displacement sample (m); a stamp already seen (a re-sent sample) is ignored."""
        if self._last_displacement_ns is not None and stamp_ns <= self._last_displacement_ns:
            return
        self._last_displacement_ns = stamp_ns
        if self._origin_ns is None or stamp_ns < self._origin_ns:
            return  # before the reference's span: not measured (as in the bag's metrics)
        if self._first_index is None:
            # the first period boundary the displacement reaches (whole_periods' rule)
            since = stamp_ns - self._origin_ns
            self._first_index = -(-since // self._period_ns)
            self._next_index = self._first_index
        self._displacement.append((stamp_ns, position))

    def completed(self) -> list[PeriodErrors]:
        """The periods whose end both the displacement and the reference have reached."""
        done: list[PeriodErrors] = []
        while self._next_index is not None and self._origin_ns is not None:
            start_ns = self._origin_ns + self._next_index * self._period_ns
            end_ns = start_ns + self._period_ns
            if not (
                self._displacement
                and self._displacement[-1][0] >= end_ns
                and self._reference[-1][0] >= end_ns
            ):
                break
            measured = self._measure(self._next_index, start_ns, end_ns)
            if measured is not None:
                done.append(measured)
            self._next_index += 1
        return done

    def _measure(self, index: int, start_ns: int, end_ns: int) -> PeriodErrors | None:
        inside = [(t, y) for t, y in self._displacement if start_ns <= t < end_ns]
        self._displacement = [(t, y) for t, y in self._displacement if t >= end_ns]
        # the reference samples around the period (a Hermite piece needs only its two knots)
        knots = [k for k, r in enumerate(self._reference) if r[0] >= start_ns]
        first = max((knots[0] if knots else len(self._reference)) - 1, 0)
        around = self._reference[first:]
        self._reference = self._reference[first:]  # later periods need nothing before
        origin = self._origin_ns
        if not inside or len(around) < 2 or origin is None:
            return None
        ref_t = np.array([(t - origin) * 1e-9 for t, _, _ in around])
        spline = CubicHermiteSpline(
            ref_t, np.array([p for _, p, _ in around]), np.array([v for _, _, v in around])
        )
        t = np.array([(s - origin) * 1e-9 for s, _ in inside])
        y = np.array([p for _, p in inside])
        r = spline(t)
        try:
            period = tracking_errors(y, r)
        except ValueError:
            return None  # a reference without range over the period (a step's level)
        window = None
        if self._first_index is not None and index >= self._first_index + self._skip:
            error = y - r
            self._max_error = max(self._max_error, float(np.max(np.abs(error))))
            self._square_sum += float(np.sum(error * error))
            self._samples += int(y.size)
            self._low = min(self._low, float(np.min(r)))
            self._high = max(self._high, float(np.max(r)))
            span = self._high - self._low
            window = TrackingErrors(
                max_error_percent=100.0 * self._max_error / span,
                rms_error_percent=100.0 * math.sqrt(self._square_sum / self._samples) / span,
                samples=self._samples,
            )
        return PeriodErrors(index, end_ns, period, window)
