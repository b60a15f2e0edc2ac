"""The report on a short synthetic sweep: every figure written as a non-empty PNG with the
numbers of eq. (17) in report.md, figures with nothing to show left out and said so, and bags
that cannot be shown named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.bag_metrics import bag_metrics, run_series
from dea_controller.analysis.report import main, write_report
from dea_controller.recording.bag_reader import BagError
from loop_bags import write_loop_bag

PNG = b"\x89PNG\r\n\x1a\n"
AMPLITUDE, OFFSET = 1e-4, 1.5e-4  # m


def synthetic_run(
    path: Path,
    controller: str,
    frequency: float,
    error: float,
    *,
    waveform: str = "sine",
    periods: int = 3,
) -> None:
    """A run with a sine (or triangle) reference and a displacement off by ``error`` m."""
    rate = 1000.0
    t = np.arange(0.0, periods / frequency, 1.0 / rate)
    stamps = np.round(t * 1e9).astype(np.int64) + 10**9
    phase = 2 * np.pi * frequency * t - np.pi / 2
    if waveform == "sine":
        r = AMPLITUDE * np.sin(phase) + OFFSET
        v = AMPLITUDE * 2 * np.pi * frequency * np.cos(phase)
    else:
        r = OFFSET + AMPLITUDE * (2 / np.pi) * np.arcsin(np.sin(phase))
        v = np.gradient(r, t)
    y = r + error * np.sin(2 * np.pi * 3 * frequency * t)
    voltage = 2000.0 + 1.5e7 * (y - OFFSET)  # a loop in the displacement-voltage plane
    shape = {"frequency": frequency} if waveform == "sine" else {"period": 1.0 / frequency}
    write_loop_bag(
        path,
        displacement=(stamps, y),
        reference=(stamps[::10], r[::10], v[::10]),
        voltage=(stamps, voltage),
        custom_data={"controller": controller, "waveform": waveform},
        node_parameters={"reference_generator": {"waveform": waveform, **shape}},
    )


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    for controller, error in (("open_loop", 2e-5), ("pid", 2e-6), ("pbsmc", 1e-6)):
        for frequency in (1.0, 4.0):
            synthetic_run(folder / f"{controller}_{frequency:g}hz", controller, frequency, error)
    synthetic_run(folder / "pbsmc_triangle", "pbsmc", 1.0 / 1.2, 1e-6, waveform="triangle")
    return folder


def test_every_figure_is_written_and_embedded_with_the_numbers(sweep: Path, tmp_path: Path) -> None:
    report = write_report(sorted(p for p in sweep.iterdir() if p.is_dir()), tmp_path, "Test")
    text = report.read_text()
    for name in (
        "fig7_tracking.png",
        "fig8_error.png",
        "fig9_loops.png",
        "fig3b_open_loop.png",
        "fig10_triangle.png",
    ):
        figure = tmp_path / name
        assert figure.read_bytes().startswith(PNG), name
        assert figure.stat().st_size > 10_000, name  # drawn, not an empty canvas
        assert f"]({name})" in text
    measured = bag_metrics(sweep / "pid_4hz")
    assert f"| pid_4hz | PID | sine | 4 | {measured.e_m:.2f} | {measured.e_rms:.2f} |" in text
    assert "| 15.95 / 10.50 |" in text  # the paper's PID at 4 Hz beside it


def test_a_figure_with_nothing_to_show_is_left_out_and_said_so(sweep: Path, tmp_path: Path) -> None:
    """Closed-loop sines only: no open-loop figure, no triangle figure, no step figure."""
    report = write_report([sweep / "pid_1hz", sweep / "pbsmc_1hz"], tmp_path)
    assert not (tmp_path / "fig3b_open_loop.png").exists()
    assert not (tmp_path / "fig10_triangle.png").exists()
    assert not (tmp_path / "step_response.png").exists()
    assert report.read_text().count("No run of this kind in these bags.") == 3


def test_bags_that_cannot_be_shown_are_named_and_none_is_an_error(
    sweep: Path, tmp_path: Path
) -> None:
    not_a_bag = tmp_path / "empty"
    not_a_bag.mkdir()
    report = write_report([sweep / "pid_1hz", not_a_bag], tmp_path / "out")
    assert f"- {not_a_bag}:" in report.read_text()
    with pytest.raises(BagError, match="no bag to report on"):
        write_report([not_a_bag], tmp_path / "none")


def test_the_command_line_writes_into_the_sweep_folder(
    sweep: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(sweep)]) == 0
    assert (sweep / "report.md").is_file()
    assert f"report: {sweep / 'report.md'}" in capsys.readouterr().out
    assert main([str(sweep / "no_such_bag")]) == 1


def test_voltage_is_aligned_to_the_samples_it_answers(sweep: Path) -> None:
    series = run_series(sweep / "open_loop_1hz", with_voltage=True)
    assert series.voltage is not None
    np.testing.assert_allclose(series.voltage, 2000.0 + 1.5e7 * (series.displacement - OFFSET))
