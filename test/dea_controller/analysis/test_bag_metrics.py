"""e_m / e_rms from bags with known errors, the window, the period's sources, and refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.bag_metrics import bag_metrics
from dea_controller.analysis.metrics_cli import metrics_main
from dea_controller.recording.bag_reader import BagError
from loop_bags import write_loop_bag

AMPLITUDE, OFFSET = 1e-4, 1.5e-4  # m: the paper's sine, range 2e-4 m
RANGE = 2 * AMPLITUDE


def reference_at(t: np.ndarray, frequency: float) -> tuple[np.ndarray, np.ndarray]:
    omega = 2 * math.pi * frequency
    return OFFSET + AMPLITUDE * np.sin(omega * t), AMPLITUDE * omega * np.cos(omega * t)


def loop_bag(
    path: Path,
    *,
    frequency: float = 1.0,
    seconds: float = 3.0,
    error: np.ndarray | None = None,
    start: float = 0.0,
    with_parameters: bool = True,
    reference_rate: float = 100.0,
    voltage: np.ndarray | None = None,
) -> Path:
    """A 1 kHz displacement = reference + ``error`` (m, per sample) from ``start`` s, and the
    ``voltage`` commands (V, per sample) answering the samples, if given."""
    t_ns = np.arange(round(start * 1000), round(seconds * 1000) + 1, dtype=np.int64) * 1_000_000
    t = t_ns * 1e-9
    step = round(1e9 / reference_rate)
    t_ref_ns = np.arange(0, round(seconds * 1e9) + 1, step, dtype=np.int64)
    position, velocity = reference_at(t_ref_ns * 1e-9, frequency)
    measured = reference_at(t, frequency)[0] + (0.0 if error is None else error)
    params = {
        "reference_generator": {"waveform": "sine", "frequency": frequency, "period": 12.0},
        "pbsmc_controller": {"kp": 65.0},
    }
    write_loop_bag(
        path,
        displacement=(t_ns, measured),
        reference=(t_ref_ns, position, velocity),
        node_parameters=params if with_parameters else None,
        voltage=None if voltage is None else (t_ns, voltage),
    )
    return path


def test_known_error_gives_known_e_m_and_e_rms(tmp_path: Path) -> None:
    """error = 2 um sin(2 pi 3 t) on a 200 um range: e_m = 1 %, e_rms = 1/sqrt(2) %."""
    t = np.arange(0, 3001) * 1e-3
    bag = loop_bag(tmp_path / "run", error=2e-6 * np.sin(2 * math.pi * 3 * t))
    m = bag_metrics(bag)
    assert m.e_m == pytest.approx(1.0, rel=1e-3)
    assert m.e_rms == pytest.approx(100 * 2e-6 / math.sqrt(2) / RANGE, rel=1e-3)
    assert (m.window_start, m.window_end) == (pytest.approx(1.0), pytest.approx(2.999))
    assert m.samples == 2000
    assert m.controller == "pbsmc"
    assert (m.waveform, m.period, m.period_source) == ("sine", 1.0, "parameters")


def test_the_interpolated_reference_is_the_trajectory(tmp_path: Path) -> None:
    """A perfect displacement scores ~0: Hermite on 100 Hz samples of a 4 Hz sine is that exact."""
    m = bag_metrics(loop_bag(tmp_path / "run", frequency=4.0, seconds=1.0))
    assert m.e_m < 1e-3
    assert m.e_rms < 1e-3


def test_errors_outside_the_window_do_not_count(tmp_path: Path) -> None:
    """A 50 um error in the first period and after the last whole one is not measured."""
    t = np.arange(0, 3501) * 1e-3
    error = np.where((t < 1.0) | (t >= 3.0), 5e-5, 1e-6)
    m = bag_metrics(loop_bag(tmp_path / "run", seconds=3.5, error=error))
    assert m.e_m == pytest.approx(0.5, rel=1e-3)
    assert m.samples == 2000


def test_a_loop_that_starts_after_its_reference_skips_its_own_first_period(
    tmp_path: Path,
) -> None:
    """Wall-clock runs: samples from 1.4 s; the window is [3 s, 5 s)."""
    t = np.arange(1400, 5201) * 1e-3
    error = np.where(t < 3.0, 5e-5, 1e-6)
    m = bag_metrics(loop_bag(tmp_path / "run", seconds=5.2, start=1.4, error=error))
    assert m.window_start == pytest.approx(3.0)
    assert m.e_m == pytest.approx(0.5, rel=1e-3)


def test_bag_without_parameters_gets_its_period_estimated(tmp_path: Path) -> None:
    """As from ``ros2 bag record``: no recorded parameters, the period comes from the data."""
    bag = loop_bag(tmp_path / "run", frequency=0.5, seconds=6.0, with_parameters=False)
    m = bag_metrics(bag)
    assert m.period_source == "estimated"
    assert m.period == pytest.approx(2.0, rel=1e-4)
    assert (m.controller, m.waveform) == ("unknown", "unknown")
    given = bag_metrics(bag, period=2.0)
    assert given.period_source == "given"
    assert given.samples == m.samples


def test_re_sent_samples_count_once(tmp_path: Path) -> None:
    """A displacement stamp recorded twice (a lockstep re-send) is one sample."""
    t_ns = np.arange(0, 3001, dtype=np.int64) * 1_000_000
    t_ns = np.sort(np.concatenate([t_ns, t_ns[1500:1510]]))
    t_ref = t_ns[::10]
    write_loop_bag(
        tmp_path / "run",
        displacement=(t_ns, reference_at(t_ns * 1e-9, 1.0)[0]),
        reference=(np.unique(t_ref), *reference_at(np.unique(t_ref) * 1e-9, 1.0)),
    )
    assert bag_metrics(tmp_path / "run", period=1.0).samples == 2000


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (
            lambda p: write_loop_bag(p, displacement=None, reference=([0, 10], [0.0, 1.0], [0, 0])),
            "no /dea/displacement topic",
        ),
        (
            lambda p: write_loop_bag(p, displacement=([0, 1], [0.0, 0.0]), reference=None),
            "no /dea/reference topic",
        ),
        (
            lambda p: write_loop_bag(p, displacement=([], []), reference=([0, 1], [0, 1], [0, 0])),
            "no /dea/displacement messages",
        ),
        (lambda p: loop_bag(p, seconds=1.5), "no whole period"),
        (lambda p: loop_bag(p, seconds=1.5, with_parameters=False), "cannot estimate"),
        (lambda p: p.mkdir(), "no metadata.yaml and no .mcap"),
        (lambda p: None, "not a bag directory"),
        (
            lambda p: write_loop_bag(
                p, displacement=([0, 1], [0.0, 0.0]), reference=([0], [0], [0])
            ),
            "one reference sample",
        ),
    ],
)
def test_a_bag_that_cannot_be_measured_is_refused_with_the_reason(
    tmp_path: Path, make: object, match: str
) -> None:
    bag = tmp_path / "run"
    make(bag)  # type: ignore[operator]
    with pytest.raises(BagError, match=match):
        bag_metrics(bag)


def test_metrics_command_prints_json_and_names_refused_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder of bags: JSON for the good one, the reason for the bad one, exit status 1."""
    loop_bag(tmp_path / "sweep" / "good")
    loop_bag(tmp_path / "sweep" / "short", seconds=1.5)
    status = metrics_main([str(tmp_path / "sweep"), "--json"])
    out, err = capsys.readouterr()
    assert status == 1
    rows = json.loads(out)
    assert [Path(r["bag"]).name for r in rows] == ["good"]
    assert rows[0]["e_m"] == pytest.approx(0.0, abs=1e-3)
    assert "short" in err
    assert "no whole period" in err


def test_metrics_command_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    error = np.full(3001, 2e-6)
    loop_bag(tmp_path / "run", error=error)
    assert metrics_main([str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert "e_m (%)" in out
    row = out.splitlines()[-1].split()
    assert row[:3] == ["run", "pbsmc", "sine"]
    assert float(row[4]) == pytest.approx(1.0, abs=0.01)


def test_a_negative_skip_is_refused(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="skip must be >= 0"):
        bag_metrics(loop_bag(tmp_path / "run"), skip=-1)


@pytest.mark.parametrize("topic", ["displacement", "reference"])
def test_non_finite_samples_are_refused_not_measured(tmp_path: Path, topic: str) -> None:
    """A NaN displacement or an inf reference: refused naming the topic, no number."""
    t_ns = np.arange(0, 3001, dtype=np.int64) * 1_000_000
    t_ref = t_ns[::10]
    measured = reference_at(t_ns * 1e-9, 1.0)[0]
    position, velocity = reference_at(t_ref * 1e-9, 1.0)
    if topic == "displacement":
        measured[1500] = math.nan
    else:
        position[50] = math.inf
    write_loop_bag(
        tmp_path / "run", displacement=(t_ns, measured), reference=(t_ref, position, velocity)
    )
    with pytest.raises(BagError, match=f"1 non-finite values on /dea/{topic}"):
        bag_metrics(tmp_path / "run", period=1.0)


def test_ringing_is_scored_from_the_voltage_commands_in_the_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The commands' ringing, from the bag: a 30 Hz burst at 1.5-1.8 s rings and is placed
    there (``metrics --ringing`` says RINGS), the same run without it does not, and a bag
    without commands cannot be scored (the reason, no number; its e_m and e_rms stand)."""
    t = np.arange(0, 3001) * 1e-3
    smooth = 2000.0 + 900.0 * np.sin(2 * math.pi * t)
    burst = np.where((t >= 1.5) & (t < 1.8), 400.0 * np.sin(2 * math.pi * 30.0 * t), 0.0)
    calm = bag_metrics(loop_bag(tmp_path / "calm", voltage=smooth), with_ringing=True)
    rang = bag_metrics(loop_bag(tmp_path / "rang", voltage=smooth + burst), with_ringing=True)
    assert calm.ringing is not None
    assert not calm.ringing.rings
    assert rang.ringing is not None
    assert rang.ringing.rings
    assert 1.4 <= rang.ringing.at < 1.8
    assert bag_metrics(tmp_path / "rang").ringing is None  # only when asked for
    assert metrics_main([str(tmp_path / "rang"), "--ringing"]) == 0
    assert "RINGS at 1." in capsys.readouterr().out
    unscored = bag_metrics(loop_bag(tmp_path / "none"), with_ringing=True)
    assert unscored.ringing is None
    assert "no ringing score: no sample was answered" in str(unscored.ringing_error)
    assert unscored.e_m == pytest.approx(0.0, abs=1e-3)  # its errors are still measured
    assert metrics_main([str(tmp_path / "none"), "--ringing"]) == 0
    assert "(no sample was answered" in capsys.readouterr().out


def test_a_window_that_the_samples_do_not_reach_is_refused_with_the_reason(
    tmp_path: Path,
) -> None:
    """Samples before and after the whole periods, none in them (the recorder got nothing in
    between): a BagError that says so, which a sweep reports as that run's failure."""
    t_ns = np.r_[np.arange(0, 990), np.arange(3000, 3500)].astype(np.int64) * 1_000_000
    t_ref_ns = np.arange(0, 3501, 10, dtype=np.int64) * 1_000_000
    position, velocity = reference_at(t_ref_ns * 1e-9, 1.0)
    write_loop_bag(
        tmp_path / "gap",
        displacement=(t_ns, reference_at(t_ns * 1e-9, 1.0)[0]),
        reference=(t_ref_ns, position, velocity),
        node_parameters={"reference_generator": {"waveform": "sine", "frequency": 1.0}},
    )
    with pytest.raises(BagError, match=r"no samples .* \(window of 0 samples\)"):
        bag_metrics(tmp_path / "gap")


def test_a_step_bag_gives_its_overshoot_settling_and_settled_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A recorded ``waveform: step`` (0.1 mm at 0.2 s from 0.05 mm): the displacement 10 %
    beyond from 0.25 s, 1 % off from 0.3 s. Measured as a step over the whole run (no period),
    in % of the step from its settling on; ``metrics`` prints the step's figures."""
    t_ns = np.arange(0, 1001, dtype=np.int64) * 1_000_000
    t = t_ns * 1e-9
    level, height, at = 5e-5, 1e-4, 0.2
    reference = np.where(t >= at, level + height, level)
    measured = reference.copy()
    measured[(t >= at) & (t < 0.25)] = level + 0.5 * height
    measured[(t >= 0.25) & (t < 0.3)] = level + 1.1 * height
    measured[t >= 0.3] = level + 1.01 * height
    bag = tmp_path / "step"
    write_loop_bag(
        bag,
        displacement=(t_ns, measured),
        # a step's reference samples carry zero velocity, and one on each side of the edge
        reference=(t_ns, reference, np.zeros(t.size)),
        node_parameters={
            "reference_generator": {
                "waveform": "step",
                "amplitude": height,
                "offset": level,
                "step_time": at,
            }
        },
    )
    m = bag_metrics(bag)
    assert (m.waveform, m.period_source) == ("step", "step")
    assert m.overshoot == pytest.approx(10.0)
    assert m.settling_time == pytest.approx(0.1)
    assert m.e_m == pytest.approx(1.0)
    assert m.samples == 1001
    assert m.peak_after is None
    assert metrics_main([str(bag)]) == 0
    assert "overshoot 10.00 %, settling 0.100 s" in capsys.readouterr().out


def test_a_recorded_e_stop_gives_the_peak_and_recovery_after_it(tmp_path: Path) -> None:
    """plant_sim's recorded estop_* (1.25-1.75 s): 40 % off during it, 25 % for 0.1 s after."""
    t = np.arange(0, 3001) * 1e-3
    error = np.where((t >= 1.25) & (t < 1.75), 0.4 * RANGE, 0.0)
    error[(t >= 1.75) & (t < 1.85)] = 0.25 * RANGE
    bag = loop_bag(tmp_path / "run", error=error)
    plain = bag_metrics(bag)
    assert plain.event is None
    assert plain.peak_after is None
    with_estop = tmp_path / "estop"
    t_ns = np.arange(0, 3001, dtype=np.int64) * 1_000_000
    t_ref_ns = np.arange(0, 3001, 10, dtype=np.int64) * 1_000_000
    write_loop_bag(
        with_estop,
        displacement=(t_ns, reference_at(t, 1.0)[0] + error),
        reference=(t_ref_ns, *reference_at(t_ref_ns * 1e-9, 1.0)),
        node_parameters={
            "reference_generator": {"waveform": "sine", "frequency": 1.0},
            "plant_sim": {"estop_start": 1.25, "estop_duration": 0.5},
        },
    )
    m = bag_metrics(with_estop)
    assert m.event == (pytest.approx(1.25), pytest.approx(1.75))
    assert m.peak_after == pytest.approx(25.0, rel=1e-3)
    assert m.recovery_time == pytest.approx(0.1, abs=1e-9)
    assert m.e_m == pytest.approx(plain.e_m)
