"""Eq. (17) live: fed a run's samples as they would arrive, period by period, the window's
figures at the end are those of the bag's metrics, and each period's are its own."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.bag_metrics import bag_metrics, run_series
from dea_controller.analysis.live_metrics import LiveTrackingErrors, PeriodErrors
from dea_controller.analysis.metrics import tracking_errors
from dea_controller.recording.bag_reader import read_bag
from loop_bags import write_loop_bag

AMPLITUDE, OFFSET = 1e-4, 1.5e-4


def sine_bag(path: Path, *, start: float = 0.0, seconds: float = 3.2, resend: bool = False) -> Path:
    """A 1 Hz sine at 100 Hz, a 1 kHz displacement from ``start`` with a 3 Hz error and a
    4 um spike at 1.5 s; ``resend``: every 100th sample twice (a lockstep re-send)."""
    t_ns = np.arange(round(start * 1000), round(seconds * 1000) + 1, dtype=np.int64) * 1_000_000
    if resend:
        t_ns = np.sort(np.concatenate([t_ns, t_ns[::100]]))
    t = t_ns * 1e-9
    t_ref = np.arange(0, round(seconds * 100) + 1, dtype=np.int64) * 10_000_000
    omega = 2 * math.pi
    error = 2e-6 * np.sin(2 * math.pi * 3 * t) + np.where(np.abs(t - 1.5) < 5e-4, 4e-6, 0.0)
    write_loop_bag(
        path,
        displacement=(t_ns, OFFSET + AMPLITUDE * np.sin(omega * t) + error),
        reference=(
            t_ref,
            OFFSET + AMPLITUDE * np.sin(omega * t_ref * 1e-9),
            AMPLITUDE * omega * np.cos(omega * t_ref * 1e-9),
        ),
        node_parameters={"reference_generator": {"waveform": "sine", "frequency": 1.0}},
    )
    return path


def fed(path: Path, period: float = 1.0) -> list[PeriodErrors]:
    """The bag's samples in stamp order (the reference first at equal stamps), as they come."""
    stamp = ("header.stamp.sec", "header.stamp.nanosec")
    contents = read_bag(
        path,
        {
            "/dea/displacement": (*stamp, "position"),
            "/dea/reference": (*stamp, "position", "velocity"),
        },
    )
    d, r = contents.fields["/dea/displacement"], contents.fields["/dea/reference"]
    d_ns = d[stamp[0]].astype(np.int64) * 1_000_000_000 + d[stamp[1]]
    r_ns = r[stamp[0]].astype(np.int64) * 1_000_000_000 + r[stamp[1]]
    events = sorted(
        [(int(t), 0, i) for i, t in enumerate(r_ns)] + [(int(t), 1, i) for i, t in enumerate(d_ns)]
    )
    live = LiveTrackingErrors(period)
    done: list[PeriodErrors] = []
    for t, kind, i in events:
        if kind == 0:
            live.add_reference(t, float(r["position"][i]), float(r["velocity"][i]))
        else:
            live.add_displacement(t, float(d["position"][i]))
        done += live.completed()
    return done


@pytest.mark.parametrize(
    ("start", "resend"),
    [(0.0, False), (0.35, False), (0.0, True)],
    ids=["lockstep", "late", "resent"],
)
def test_the_window_at_the_end_is_the_bags_metrics(
    tmp_path: Path, start: float, resend: bool
) -> None:
    """From the first sample, from 0.35 s (a wall-clock loop starts after its reference), and
    with re-sent samples: the last period's window gives the bag's e_m, e_rms and samples."""
    bag = sine_bag(tmp_path / "run", start=start, resend=resend)
    periods = fed(bag)
    expected = bag_metrics(bag)
    last = periods[-1]
    assert last.window is not None
    assert last.window.max_error_percent == pytest.approx(expected.e_m, rel=1e-9)
    assert last.window.rms_error_percent == pytest.approx(expected.e_rms, rel=1e-9)
    assert last.window.samples == expected.samples
    # the periods measured: the whole ones the displacement covers, the first outside the window
    first = math.ceil(start)
    assert [p.index for p in periods] == list(range(first, 3))
    assert periods[0].window is None


def test_each_period_is_measured_by_itself(tmp_path: Path) -> None:
    """Period k's own figures are eq. (17) over its samples; the spike at 1.5 s is period 1's."""
    bag = sine_bag(tmp_path / "run")
    series = run_series(bag)
    by_index = {p.index: p for p in fed(bag)}
    for k in (1, 2):
        inside = (series.time >= k) & (series.time < k + 1)
        own = tracking_errors(series.displacement[inside], series.reference[inside])
        assert by_index[k].period.max_error_percent == pytest.approx(own.max_error_percent)
        assert by_index[k].period.samples == own.samples
    assert by_index[1].period.max_error_percent > by_index[2].period.max_error_percent
    assert by_index[2].end_ns == 3_000_000_000


def test_a_period_that_cannot_be_is_refused() -> None:
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="period must be positive"):
            LiveTrackingErrors(bad)
    with pytest.raises(ValueError, match="skip must be >= 0"):
        LiveTrackingErrors(1.0, skip=-1)
