"""Force command to voltage: U = sqrt(f / kappa), inside the amplifier's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dea_controller.loop.voltage_map import DEFAULT_ACTUATION_GAIN, VoltageMap


def test_square_root_map_inverts_the_quadratic_actuation() -> None:
    """force(voltage(f)) == f inside the limits; the default gain is Table 1's d in SI."""
    vmap = VoltageMap()
    assert pytest.approx(0.626e-3 / 1e6) == DEFAULT_ACTUATION_GAIN  # 0.626 mN/kV^2 in N/V^2
    for f in (1e-6, 1e-3, 5e-3):
        voltage, clipped = vmap.voltage(f)
        assert not clipped
        assert vmap.force(voltage) == pytest.approx(f)


@pytest.mark.parametrize(
    ("force", "voltage", "clipped"),
    [
        (-1.0, 0.0, False),
        (0.0, 0.0, False),
        (1.0, 4000.0, True),
        (math.nan, 0.0, True),
        (math.inf, 0.0, True),
        (-math.inf, 0.0, True),
    ],
)
def test_no_force_leaves_the_voltage_range(force: float, voltage: float, clipped: bool) -> None:
    """Negative force maps to 0 V (a DEA cannot pull), too much to max_voltage, NaN to 0 V."""
    assert VoltageMap().voltage(force) == (voltage, clipped)


def test_min_voltage_is_a_floor() -> None:
    """With a bias floor, small and negative forces give min_voltage, flagged as clipped."""
    assert VoltageMap(min_voltage=100.0).voltage(0.0) == (100.0, True)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"actuation_gain": 0.0},
        {"min_voltage": -1.0},
        {"max_voltage": math.nan},
        {"min_voltage": 5000.0},
    ],
)
def test_bad_map_parameters_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=r"voltage|gain"):
        VoltageMap(**kwargs)


def test_voltages_are_voltage_element_wise() -> None:
    """The batched map gives what the scalar one gives, the non-finite and negative included."""
    forces = np.array([-1.0, 0.0, 1e-6, 2e-3, 1.0, math.nan, math.inf, -math.inf])
    for vmap in (VoltageMap(), VoltageMap(min_voltage=100.0, max_voltage=3000.0)):
        volts, clipped = vmap.voltages(forces)
        for force, volt, clip in zip(forces, volts, clipped, strict=True):
            assert (volt, clip) == vmap.voltage(float(force))
