"""Eq. (17): e_m and e_rms in percent of the reference's range; the measurement window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dea_controller.analysis.metrics import tracking_errors, whole_periods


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
