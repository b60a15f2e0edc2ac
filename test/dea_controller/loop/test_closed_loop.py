"""The control laws on the paper's plant, without ROS: the figures the nodes must reproduce."""

from __future__ import annotations

import pytest

from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.laws import OpenLoopController, PbsmcController, PidController
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.laws.pid import DEFAULT_PID_GAINS, OutputLimits
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams, quasi_static_voltage

PAPER_PBSMC = {0.5: (4.26, 0.86), 1.0: (4.81, 1.24), 4.0: (8.72, 3.88)}
VMAP = VoltageMap()


def errors(controller, frequency: float):  # type: ignore[no-untyped-def]
    record = simulate(controller, SineTrajectory(1e-4, 1.5e-4, frequency), 3 / frequency)
    window = whole_periods(record.time, 1 / frequency)
    return tracking_errors(record.measurement[window], record.reference[window])


@pytest.mark.parametrize("frequency", sorted(PAPER_PBSMC))
def test_default_pbsmc_beats_the_papers_pbsmc_row(frequency: float) -> None:
    e = errors(PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0), frequency)
    paper_m, paper_rms = PAPER_PBSMC[frequency]
    assert e.max_error_percent <= paper_m
    assert e.rms_error_percent <= paper_rms


def test_open_loop_errors_grow_with_frequency() -> None:
    model = DeaModelParams().to_si()
    e = [
        errors(OpenLoopController(lambda x: VMAP.force(quasi_static_voltage(x, model))), f)
        for f in (0.5, 1.0, 4.0)
    ]
    assert e[0].rms_error_percent < e[1].rms_error_percent < e[2].rms_error_percent
    assert e[0].max_error_percent < e[1].max_error_percent < e[2].max_error_percent


def test_default_pid_tracks_too() -> None:
    """The PID baseline, tuned with the same budget, is not handicapped (see README)."""
    pid = PidController(DEFAULT_PID_GAINS, OutputLimits(0.0, VMAP.max_force))
    assert errors(pid, 1.0).rms_error_percent < 1.0
