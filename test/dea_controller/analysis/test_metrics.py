"""Eq. (17): e_m and e_rms in percent of the reference's range; the measurement window; a step's
response and an event's recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dea_controller.analysis.metrics import (
    event_recovery,
    settled_from,
    step_response,
    tracking_errors,
    whole_periods,
)


def test_known_errors_of_a_constant_offset_and_a_spike() -> None:
    """Reference range 2; error 0.1 everywhere but one sample of 0.5: e_m 25 %, e_rms known."""
    reference = np.sin(np.linspace(0, 2 * np.pi, 1001))  # range 2
    error = np.full(1001, 0.1)
    error[500] = 0.5
    e = tracking_errors(reference + error, reference)
    assert e.max_error_percent == pytest.approx(25.0)
    assert e.rms_error_percent == pytest.approx(100 * math.sqrt((1000 * 0.01 + 0.25) / 1001) / 2)
    assert e.samples == 1001


@pytest.mark.parametrize(
    ("measured", "reference", "match"),
    [
        ([], [], "no samples"),
        ([1.0, 2.0], [1.0], "equally long"),
        ([1.0, 1.0], [1.0, 1.0], "range"),
        ([math.nan, 1.0], [0.0, 1.0], "finite"),
    ],
)
def test_uncomputable_inputs_are_refused(
    measured: list[float], reference: list[float], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        tracking_errors(measured, reference)


def test_window_is_the_whole_periods_after_the_first() -> None:
    """1 kHz over 3.5 periods of 1 s: the window is [1 s, 3 s)."""
    t = np.arange(0, 3501) * 1e-3
    mask = whole_periods(t, 1.0)
    assert t[mask][0] == pytest.approx(1.0)
    assert t[mask][-1] == pytest.approx(2.999)
    assert np.count_nonzero(mask) == 2000


def test_no_whole_period_to_measure_is_refused() -> None:
    with pytest.raises(ValueError, match="no whole period"):
        whole_periods(np.arange(0, 1500) * 1e-3, 1.0)


def test_window_of_data_that_starts_late_skips_its_first_whole_period() -> None:
    """Data from 2.3 s (a wall-clock loop started after its reference): window [4 s, 6 s)."""
    t = np.arange(2300, 6501) * 1e-3
    mask = whole_periods(t, 1.0)
    assert t[mask][0] == pytest.approx(4.0)
    assert t[mask][-1] == pytest.approx(5.999)
    assert np.count_nonzero(mask) == 2000


def test_a_step_response_gives_its_overshoot_settling_and_settled_errors() -> None:
    """A 0.2 mm step at 0.5 s, before it 0 m: the response 10 % beyond at 0.6 s, 1 % off from
    0.7 s on; samples before the step do not count, either sign of step."""
    t = np.round(np.arange(0.0, 1.5, 1e-3), 9)
    for sign in (1.0, -1.0):
        height = sign * 2e-4
        r = np.where(t >= 0.5, height, 0.0)
        x = r.copy()
        x[t < 0.5] = sign * 5e-4  # far off before the step: not the step's response
        x[(t >= 0.5) & (t < 0.6)] = 0.5 * height
        x[(t >= 0.6) & (t < 0.7)] = 1.1 * height
        x[t >= 0.7] = 1.01 * height
        step = step_response(t, x, r, 0.5, height)
        assert step.overshoot == pytest.approx(10.0)
        assert step.settling_time == pytest.approx(0.2)
        assert step.max_error_percent == pytest.approx(1.0)
        assert step.rms_error_percent == pytest.approx(1.0)


def test_a_step_never_settled_or_not_reached_is_said() -> None:
    t = np.linspace(0.0, 1.0, 101)
    r = np.full(t.size, 1e-4)
    never = step_response(t, np.where(t < 1.0, 0.0, 0.5e-4), r, 0.0, 1e-4)
    assert math.isinf(never.settling_time)
    assert never.overshoot == 0.0
    with pytest.raises(ValueError, match="height must be finite and non-zero"):
        step_response(t, r, r, 0.0, 0.0)
    with pytest.raises(ValueError, match="no sample from the step"):
        step_response(t, r, r, 2.0, 1e-4)


def test_an_event_recovery_is_measured_from_its_end() -> None:
    """40 % off during the event (not counted), 25 % for 0.1 s after it, then within 2 %."""
    t = np.round(np.arange(0.0, 3.0, 1e-3), 9)
    r = np.zeros(t.size)
    x = np.where((t >= 1.25) & (t < 1.75), 0.4, 0.0)
    x[(t >= 1.75) & (t < 1.85)] = 0.25
    recovery = event_recovery(t, x, r, 1.75, 1.0)
    assert recovery.peak_after == pytest.approx(25.0)
    assert recovery.recovery_time == pytest.approx(0.1)
    assert settled_from(t, x, 0.02) == pytest.approx(1.85)
    with pytest.raises(ValueError, match="no sample after"):
        event_recovery(t, x, r, 5.0, 1.0)
    with pytest.raises(ValueError, match="range must be positive"):
        event_recovery(t, x, r, 1.75, 0.0)
