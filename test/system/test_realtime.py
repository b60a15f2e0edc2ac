"""The same loop on the wall clock at 1 kHz: it runs, and reports its timing."""

from __future__ import annotations

import math
from pathlib import Path

from dea_controller.metrics import tracking_errors, whole_periods

from .harness import run_loop


def test_realtime_loop_runs_and_reports_its_statistics(tmp_path: Path, report: list[str]) -> None:
    """3 s of PBSMC at 1 Hz in realtime: commands come back, the plant writes its statistics."""
    run = run_loop(tmp_path, controller="pbsmc", frequency=1.0, sim_seconds=3.0, mode="realtime")
    assert run.finished, run.logs
    stats = run.stats
    assert stats is not None, run.logs
    assert stats["mode"] == "realtime"
    assert stats["answered"] >= 0.95 * stats["samples"] > 0
    for key in ("sample_rate", "latency_median", "latency_p99", "within_period"):
        assert math.isfinite(stats[key])
    t, displacement, reference = run.aligned()
    t = t - t[0]
    window = whole_periods(t, 1.0)
    e = tracking_errors(displacement[window], reference[window])
    report.append(
        f"realtime 1 kHz, pbsmc 1 Hz: {stats['sample_rate']:.1f} samples/s, "
        f"{stats['within_period']:.2%} of commands within one period, latency median "
        f"{stats['latency_median'] * 1e3:.3f} ms, p99 {stats['latency_p99'] * 1e3:.3f} ms; "
        f"e_m {e.max_error_percent:.2f} %, e_rms {e.rms_error_percent:.2f} %"
    )
