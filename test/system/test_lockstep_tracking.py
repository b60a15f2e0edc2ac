"""Table 3 in simulation: each controller, 0.1-4 Hz, lockstep, computed from the topics.

plant_sim (lockstep, 1 kHz) + reference_generator (sine) + one controller, three processes over
DDS. e_m and e_rms (eq. 17) come from what the test process received: the dea/displacement
samples against the reference the controller reported for the same stamps on
dea/controller_state (checked against dea/reference where both have a sample), over the whole
periods after the first.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.analysis.paper import PAPER_TABLE_3
from dea_controller.experiments.sweep_plan import SINE_FREQUENCIES

from .harness import run_loop

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only

FREQUENCIES = SINE_FREQUENCIES
PAPER = PAPER_TABLE_3  # (e_m, e_rms) in %
MEASURED: dict[str, dict[float, TrackingErrors]] = {"open_loop": {}, "pid": {}, "pbsmc": {}}


def measure(tmp_path: Path, controller: str, frequency: float) -> TrackingErrors:
    periods = 2 if frequency < 0.5 else 3  # the first is skipped; >= 1 whole period measured
    run = run_loop(
        tmp_path, controller=controller, frequency=frequency, sim_seconds=periods / frequency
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


@pytest.mark.parametrize("frequency", FREQUENCIES)
@pytest.mark.parametrize("controller", ["open_loop", "pid", "pbsmc"])
def test_tracking_errors_from_the_topics(
    tmp_path: Path, controller: str, frequency: float, report: list[str]
) -> None:
    """Every run closes the loop; PBSMC's e_m, e_rms are at or below the paper's PBSMC row."""
    e = measure(tmp_path, controller, frequency)
    MEASURED[controller][frequency] = e
    paper_m, paper_rms = PAPER[controller][frequency]
    report.append(
        f"{controller:>5} {frequency:4.1f} Hz: e_m {e.max_error_percent:6.2f} % "
        f"(paper {paper_m:5.2f}), e_rms {e.rms_error_percent:5.2f} % (paper {paper_rms:5.2f}), "
        f"{e.samples} samples"
    )
    if controller == "pbsmc":
        pbsmc_m, pbsmc_rms = PAPER["pbsmc"][frequency]
        assert e.max_error_percent <= pbsmc_m
        assert e.rms_error_percent <= pbsmc_rms


def test_open_loop_errors_grow_with_frequency() -> None:
    """The "None" baseline's errors grow from 0.1 to 4 Hz (needs the runs above)."""
    runs = MEASURED["open_loop"]
    if set(runs) != set(FREQUENCIES):
        pytest.skip("the open-loop runs of this session did not all run")
    rms = [runs[f].rms_error_percent for f in FREQUENCIES]
    peak = [runs[f].max_error_percent for f in FREQUENCIES]
    assert rms == sorted(rms)
    assert peak == sorted(peak)
