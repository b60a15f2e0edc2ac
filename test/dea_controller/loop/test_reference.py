"""Trajectories: the paper's sine (eqs. A.4-A.6), triangle, step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dea_controller.loop.reference import (
    SineTrajectory,
    StepTrajectory,
    TriangleTrajectory,
    make_trajectory,
)


def test_sine_is_eq_a4_with_the_derivatives_of_eqs_a5_a6() -> None:
    """r = A sin(2 pi f t - pi/2) + B; velocity and acceleration agree with differences."""
    sine = SineTrajectory(amplitude=1e-4, offset=1.5e-4, frequency=4.0)
    h = 1e-6
    for t in np.linspace(0.0, 1.0, 37):
        s = sine.sample(t)
        assert s.position == pytest.approx(1e-4 * math.sin(8 * math.pi * t - math.pi / 2) + 1.5e-4)
        velocity = (sine.sample(t + h).position - sine.sample(t - h).position) / (2 * h)
        acceleration = (sine.sample(t + h).velocity - sine.sample(t - h).velocity) / (2 * h)
        assert s.velocity == pytest.approx(velocity, rel=1e-6, abs=1e-12)
        assert s.acceleration == pytest.approx(acceleration, rel=1e-5, abs=1e-9)
    assert sine.sample(0.0).position == pytest.approx(0.5e-4)  # starts at its lowest point


def test_triangle_runs_between_its_extremes_with_constant_slope() -> None:
    """From B - A up to B + A in half a period and back, slope 4A/period."""
    tri = TriangleTrajectory(amplitude=1e-4, offset=1.5e-4, period=1.2)
    assert tri.sample(0.0).position == pytest.approx(0.5e-4)
    assert tri.sample(0.6).position == pytest.approx(2.5e-4)
    assert tri.sample(1.2).position == pytest.approx(0.5e-4)
    assert tri.sample(0.3).velocity == pytest.approx(4e-4 / 1.2)
    assert tri.sample(0.9).velocity == pytest.approx(-4e-4 / 1.2)
    assert tri.sample(0.3).acceleration == 0.0


def test_step_jumps_at_its_time() -> None:
    step = StepTrajectory(amplitude=1e-4, offset=2e-5, step_time=0.5)
    assert step.sample(0.49).position == pytest.approx(2e-5)
    assert step.sample(0.5).position == pytest.approx(1.2e-4)


def test_unknown_waveform_and_bad_numbers_are_refused() -> None:
    kwargs = {"amplitude": 1e-4, "offset": 1e-4, "frequency": 1.0, "period": 1.0}
    with pytest.raises(ValueError, match="waveform"):
        make_trajectory("square", **kwargs)
    with pytest.raises(ValueError, match="frequency"):
        make_trajectory("sine", **{**kwargs, "frequency": 0.0})
    with pytest.raises(ValueError, match="period"):
        make_trajectory("triangle", **{**kwargs, "period": -1.0})
    with pytest.raises(ValueError, match="amplitude"):
        make_trajectory("step", **{**kwargs, "amplitude": math.nan})
