"""Table 3 in simulation: each controller, 0.1-4 Hz, lockstep, computed from the topics.

plant_sim (lockstep, 1 kHz) + reference_generator (sine) + one controller over DDS, composed
in one process (``composed_loop``; test_lockstep_determinism ties it to three processes).
e_m and e_rms (eq. 17) come from what the test process received: the dea/displacement
samples against the reference the controller reported for the same stamps on
dea/controller_state (checked against dea/reference where both have a sample), over the whole
periods after the first. They are held to the ROS-free loop of the same law and plant
(``closed_loop.simulate``), an independent computation of the same figures.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.analysis.paper import PAPER_TABLE_3
from dea_controller.experiments.sweep_plan import SINE_FREQUENCIES
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import build_controller
from dea_controller.loop.reference import SineTrajectory
from dea_plant_sim.sensor import LaserSensor

from .harness import run_loop

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only

FREQUENCIES = SINE_FREQUENCIES
PAPER = PAPER_TABLE_3  # (e_m, e_rms) in %
AMPLITUDE, OFFSET = 1e-4, 1.5e-4  # m: the reference generator's default sine
# The nodes interpolate a reference published at 100 Hz where the ROS-free loop samples it
# exactly, and their noise is drawn in another order: a sample's quantisation may flip, so
# e_m may differ by one sensor LSB; e_rms by a tenth.
LSB_PERCENT = 100.0 * LaserSensor().resolution / (2 * AMPLITUDE)  # 0.305 %
RMS_MARGIN = 1.1


def periods_of(frequency: float) -> int:
    return 2 if frequency < 0.5 else 3  # the first is skipped; >= 1 whole period measured


def measure(tmp_path: Path, controller: str, frequency: float) -> TrackingErrors:
    periods = periods_of(frequency)
    run = run_loop(
        tmp_path,
        controller=controller,
        frequency=frequency,
        sim_seconds=periods / frequency,
        composed=True,
    )
    assert run.finished, f"the loop did not reach its end; logs: {run.logs}"
    t, displacement, reference = run.aligned()
    assert np.all(np.isfinite(displacement))
    assert all(s.input_status == 0 for s in run.listener.state)
    # where the reference topic has a sample at a displacement stamp (every 10th at 100 Hz),
    # the controller used exactly that value
    published = dict(run.listener.reference)
    stamps = np.round(t * 1e9).astype(np.int64)
    common = [i for i, s in enumerate(stamps) if int(s) in published]
    assert len(common) >= t.size // 10
    assert all(reference[i] == published[int(stamps[i])] for i in common)
    window = whole_periods(t, 1.0 / frequency)
    # every sample of the measured periods came through, with its answer
    assert np.count_nonzero(window) == round((periods - 1) / frequency * 1000)
    return tracking_errors(displacement[window], reference[window])


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, float], TrackingErrors]:
    """The lockstep run of a controller at a frequency, run once for the module when first
    asked for (a test that needs runs another test made runs them itself if that one did not)."""

    @cache
    def run(controller: str, frequency: float) -> TrackingErrors:
        return measure(tmp_path_factory.mktemp(f"{controller}_{frequency}"), controller, frequency)

    return run


def ros_free(controller: str, frequency: float) -> TrackingErrors:
    """The same law (the node's defaults) on the same plant, without ROS."""
    duration = periods_of(frequency) / frequency
    record = simulate(
        build_controller(controller, {}), SineTrajectory(AMPLITUDE, OFFSET, frequency), duration
    )
    window = whole_periods(record.time, 1 / frequency)
    return tracking_errors(record.measurement[window], record.reference[window])


@pytest.mark.parametrize("frequency", FREQUENCIES)
@pytest.mark.parametrize("controller", ["open_loop", "pid", "pbsmc"])
def test_the_nodes_track_as_the_ros_free_loop_of_their_law(
    measured: Callable[[str, float], TrackingErrors],
    controller: str,
    frequency: float,
    report: list[str],
) -> None:
    """Every run closes the loop, with e_m within one LSB and e_rms within a tenth of the
    ROS-free loop's."""
    e = measured(controller, frequency)
    expected = ros_free(controller, frequency)
    paper_m, paper_rms = PAPER[controller][frequency]
    report.append(
        f"{controller:>9} {frequency:4.1f} Hz: e_m {e.max_error_percent:6.2f} % "
        f"(ROS-free {expected.max_error_percent:5.2f}, paper {paper_m:5.2f}), "
        f"e_rms {e.rms_error_percent:5.2f} % (ROS-free {expected.rms_error_percent:5.2f}, "
        f"paper {paper_rms:5.2f}), {e.samples} samples"
    )
    assert abs(e.max_error_percent - expected.max_error_percent) <= LSB_PERCENT
    assert e.rms_error_percent <= expected.rms_error_percent * RMS_MARGIN
    assert e.rms_error_percent >= expected.rms_error_percent / RMS_MARGIN


def test_open_loop_errors_grow_with_frequency(
    measured: Callable[[str, float], TrackingErrors],
) -> None:
    """The "None" baseline's errors grow from 0.1 to 4 Hz."""
    runs = [measured("open_loop", f) for f in FREQUENCIES]
    rms = [e.rms_error_percent for e in runs]
    peak = [e.max_error_percent for e in runs]
    assert rms == sorted(rms)
    assert peak == sorted(peak)
