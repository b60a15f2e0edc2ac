"""Ringing: a voltage oscillation that the reference does not have, told from chatter and shape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dea_controller.analysis.metrics import whole_periods
from dea_controller.analysis.ringing import RING_THRESHOLD, ringing
from dea_controller.laws import PbsmcController, PidController
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.laws.pid import DEFAULT_PID_GAINS, OutputLimits
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap

RATE = 1000.0  # Hz


def periodic_voltage(t: np.ndarray, frequency: float) -> np.ndarray:
    """A command of the reference's shape, its harmonics included: 1-3 kV (V)."""
    phase = 2 * math.pi * frequency * t
    return 2000.0 - 900.0 * np.cos(phase) + 120.0 * np.cos(2 * phase) - 40.0 * np.sin(3 * phase)


@pytest.mark.parametrize("frequency", [0.1, 1.0, 4.0])
def test_a_periodic_voltage_with_sample_by_sample_chatter_does_not_ring(frequency: float) -> None:
    """The reference's harmonics are fitted away and 150 V single-sample spikes on a fifth of
    the samples (the quantised sensor's chatter) are out of the band: the score stays low."""
    t = np.arange(round(2 / frequency * RATE)) / RATE
    rng = np.random.default_rng(1)
    chatter = np.where(rng.random(t.size) < 0.2, rng.choice([-150.0, 150.0], t.size), 0.0)
    result = ringing(t, periodic_voltage(t, frequency) + chatter, frequency)
    assert not result.rings
    assert result.score < RING_THRESHOLD
    assert result.span == pytest.approx(2 * 900.0, rel=0.15)


def test_the_references_harmonics_next_to_the_band_are_fitted_away() -> None:
    """A 4 Hz reference's third harmonic (12 Hz, 300 V) is just below the band, where the
    filter alone would pass much of it: the periodic fit takes it out, so it does not ring."""
    t = np.arange(2000) / RATE
    phase = 2 * math.pi * 4.0 * t
    result = ringing(t, 2000.0 - 900.0 * np.cos(phase) + 300.0 * np.cos(3 * phase), 4.0)
    assert result.harmonics == 3
    assert result.score < 0.1


def test_a_burst_of_oscillation_rings_and_is_located() -> None:
    """30 Hz at 20 % of the span (RMS 14 %) for 0.3 s, 1.2 s into a 1 Hz run: it rings, and
    the worst segment is found there."""
    t = np.arange(2000) / RATE
    voltage = periodic_voltage(t, 1.0)
    burst = (t >= 1.2) & (t < 1.5)
    span = float(np.ptp(voltage))
    voltage[burst] += 0.2 * span * np.sin(2 * math.pi * 30.0 * t[burst])
    result = ringing(t, voltage, 1.0)
    assert result.rings
    assert result.score > 2 * RING_THRESHOLD
    assert 1.1 <= result.at <= 1.5


def test_unanswered_samples_hold_the_last_command() -> None:
    """NaN (a sample nobody answered) is the command before it, as the plant holds it: a run
    with a fifth of its samples unanswered scores as the full run does."""
    t = np.arange(3000) / RATE
    voltage = periodic_voltage(t, 1.0)
    gaps = voltage.copy()
    gaps[np.random.default_rng(2).random(t.size) < 0.2] = math.nan
    gaps[0] = voltage[0]
    assert ringing(t, gaps, 1.0).score == pytest.approx(ringing(t, voltage, 1.0).score, abs=0.5)


def test_a_stretch_that_was_not_recorded_is_cut_out_not_held_across() -> None:
    """A 1 Hz run whose recording misses 0.8-1.9 s (a recorder that fell behind): the command
    before the gap is not held across it (which would be a step the loop never made), the two
    pieces score as the whole run does."""
    t = np.arange(3000) / RATE
    voltage = periodic_voltage(t, 1.0)
    kept = (t < 0.8) | (t >= 1.9)
    assert ringing(t[kept], voltage[kept], 1.0).score < 0.1
    assert ringing(t, voltage, 1.0).score < 0.1


def test_a_command_that_moved_while_nothing_was_recorded_is_not_filtered_across() -> None:
    """10 ms unrecorded (more than MAX_GAP_PERIODS samples) while the command rose by 1 kV:
    each side is the reference's shape, so the run scores 0.23; filtered across the gap,
    the jump the recording never saw would score 4.5, near a ring."""
    t = np.arange(3000) / RATE
    kept = (t < 1.5) | (t >= 1.51)
    voltage = periodic_voltage(t, 1.0) + np.where(t >= 1.51, 1000.0, 0.0)
    assert ringing(t[kept], voltage[kept], 1.0).score < 0.5


def loop_ringing(controller, command_delay: int, frequency: float = 1.0):  # type: ignore[no-untyped-def]
    """The score of the simulated loop (the paper's plant and sensor) over eq. (17)'s window."""
    trajectory = SineTrajectory(1e-4, 1.5e-4, frequency)
    record = simulate(controller, trajectory, 3 / frequency, command_delay=command_delay)
    window = whole_periods(record.time, 1 / frequency)
    return ringing(record.time[window], record.voltage[window], frequency)


@pytest.mark.parametrize("frequency", [0.5, 1.0, 4.0])
def test_the_simulated_loops_do_not_ring_on_time_and_ring_five_samples_late(
    frequency: float,
) -> None:
    """PBSMC on the paper's plant with its quantised sensor: on time, and 2 samples late, no
    ring; 5 samples late (the loop is unstable there) it rings, far above the threshold."""
    pbsmc = PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0)
    for delay in (0, 2):
        pbsmc.reset()
        assert not loop_ringing(pbsmc, delay, frequency).rings
    pbsmc.reset()
    assert loop_ringing(pbsmc, 5, frequency).score > 4 * RING_THRESHOLD


def test_the_pid_baseline_does_not_ring_either() -> None:
    """The PID baseline's chatter (its derivative on a quantised sensor) is not a ring."""
    pid = PidController(DEFAULT_PID_GAINS, OutputLimits(0.0, VoltageMap().max_force))
    assert not loop_ringing(pid, 0, 0.5).rings


def test_the_command_delay_holds_commands_that_many_samples() -> None:
    """simulate's command_delay: the same law, its commands in force d samples later, follows
    the reference later; with d = 0 the record is the undelayed loop's, bit for bit."""
    trajectory = SineTrajectory(1e-4, 1.5e-4, 1.0)

    def run(delay: int | None):  # type: ignore[no-untyped-def]
        law = PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0)
        if delay is None:
            return simulate(law, trajectory, 0.5)
        return simulate(law, trajectory, 0.5, command_delay=delay)

    plain, zero, late = run(None), run(0), run(3)
    assert np.array_equal(plain.voltage, zero.voltage)
    assert np.array_equal(plain.measurement, zero.measurement)
    assert not np.array_equal(plain.measurement, late.measurement)
    with pytest.raises(ValueError, match="command_delay"):
        simulate(PbsmcController(DEFAULT_PBSMC_GAINS), trajectory, 0.1, command_delay=-1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"frequency": 0.0}, "frequency"),
        ({"threshold": -1.0}, "threshold"),
        ({"band_bottom": 200.0}, "band_top"),
        ({"time": np.arange(100)[::-1] / RATE}, "increasing"),
        ({"voltage": np.full(100, math.nan)}, "answered"),
        ({"time": np.arange(100) / 20.0}, "sampling"),
        ({"voltage": np.ones(5), "time": np.arange(5) / RATE}, "too few"),
        (
            {
                "time": np.concatenate([np.arange(60) + 80 * k for k in range(4)]) / RATE,
                "voltage": np.ones(240),
                "frequency": 4.0,
            },
            "gap-free stretch",
        ),
    ],
)
def test_what_cannot_be_scored_is_refused(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    arguments = {"time": np.arange(100) / RATE, "voltage": np.ones(100), "frequency": 1.0}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ringing(**arguments)
