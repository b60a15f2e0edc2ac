"""Robustness maps: the plants drawn as said, each plant's errors those of its own closed loop,
the same wherever they run, and the command's table, CSV and figure."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.experiments.robustness import (
    LAWS,
    draw_factors,
    main,
    plant,
    plant_errors,
    robustness_map,
)
from dea_controller.experiments.sweep_plan import default_duration
from dea_controller.experiments.tuning_cases import AMPLITUDE, OFFSET
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import build_controller
from dea_controller.loop.reference import SineTrajectory
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import DeaPlant


def test_factors_are_log_uniform_within_the_spread_and_seeded() -> None:
    """Every factor within [0.7, 1.3], their logs spread uniformly over that interval; the same
    seed gives the same draw, another seed another; a bad spread or count is refused."""
    factors = draw_factors(2000, 0.3, seed=1)
    assert factors.shape == (2000, len(DeaModelParams.field_names()))
    assert factors.min() >= 0.7
    assert factors.max() <= 1.3
    logs = np.log(factors).ravel()
    histogram, _ = np.histogram(logs, bins=6, range=(np.log(0.7), np.log(1.3)))
    assert histogram.min() > 0.9 * logs.size / 6
    np.testing.assert_array_equal(factors, draw_factors(2000, 0.3, seed=1))
    assert not np.array_equal(factors, draw_factors(2000, 0.3, seed=2))
    with pytest.raises(ValueError, match="spread"):
        draw_factors(3, 1.0)
    with pytest.raises(ValueError, match="count"):
        draw_factors(0)


def test_a_plants_errors_are_those_of_its_own_closed_loop() -> None:
    """plant_errors' e_m and e_rms for two drawn plants equal eq. (17) over the one-at-a-time
    closed loop of each law, at its default gains, on that plant (to 1e-9 %)."""
    factors = draw_factors(2, seed=3)
    frequency = 4.0
    rows = plant_errors(list(factors), [frequency]).reshape(2, 2, len(LAWS), 1)
    for b in range(2):
        for i, law in enumerate(LAWS):
            record = simulate(
                build_controller(law, {}),
                SineTrajectory(AMPLITUDE, OFFSET, frequency),
                default_duration(1 / frequency),
                plant=DeaPlant(plant(factors[b])),
            )
            window = whole_periods(record.time, 1 / frequency, skip=1)
            e = tracking_errors(record.measurement[window], record.reference[window])
            assert rows[b, 0, i, 0] == pytest.approx(e.max_error_percent, abs=1e-9)
            assert rows[b, 1, i, 0] == pytest.approx(e.rms_error_percent, abs=1e-9)


def test_the_map_is_the_same_on_two_processes_and_on_dask_and_its_own_plant_is_table_1(
    dask_scheduler: str,
    dask_transitions: Callable[[str], int],
) -> None:
    """Two local processes and a real Dask cluster (a scheduler and 2 worker processes) give
    the one-process numbers bit for bit; the nominal errors are Table 1's plant's; a plant out
    of the amplifier's reach (d at 0.6 of Table 1's) has both laws' e_m more than doubled."""
    one = robustness_map(6, seed=4, frequencies=(4.0,))
    on_processes = robustness_map(6, seed=4, frequencies=(4.0,), workers=2)
    before = dask_transitions(dask_scheduler)
    on_dask = robustness_map(6, seed=4, frequencies=(4.0,), scheduler=dask_scheduler)
    assert dask_transitions(dask_scheduler) > before  # the plants were run there
    for other in (on_processes, on_dask):
        np.testing.assert_array_equal(one.e_m, other.e_m)
        np.testing.assert_array_equal(one.e_rms, other.e_rms)
        np.testing.assert_array_equal(one.nominal_e_m, other.nominal_e_m)
    nominal = plant_errors([np.ones(one.factors.shape[1])], [4.0]).reshape(2, len(LAWS), 1)
    np.testing.assert_array_equal(one.nominal_e_m, nominal[0])
    assert plant(np.ones(one.factors.shape[1])) == DeaModelParams()
    weak = np.ones(one.factors.shape[1])
    weak[DeaModelParams.field_names().index("d")] = 0.6  # 4 kV holds 0.6 of the peak's force
    e_m = plant_errors([weak], [4.0]).reshape(2, len(LAWS))[0]
    assert (e_m > 2 * one.nominal_e_m[:, 0]).all(), (e_m, one.nominal_e_m)


def test_the_command_writes_its_table_csv_and_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """robustness_map --plants 5 --frequencies 4: the printed table has a row per law and metric
    and the comparison a row per frequency, the CSV a row per plant with the map's own numbers,
    the figure is a PNG; bad input refused."""
    assert (
        main(["--plants", "5", "--frequencies", "4", "--seed", "2", "--output", str(tmp_path)]) == 0
    )
    printed = capsys.readouterr().out
    for law in LAWS:
        assert f"| {law} | 4 | e_m |" in printed
        assert f"| {law} | 4 | e_rms |" in printed
    assert "| 4 | all (5) |" in printed  # PBSMC against PID, plant by plant
    assert "5 plants" in (tmp_path / "robustness.md").read_text()
    with (tmp_path / "robustness.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 5
    expected = robustness_map(5, seed=2, frequencies=(4.0,))
    for k, row in enumerate(rows):
        assert float(row["e_m_pbsmc_4hz"]) == pytest.approx(expected.e_m[k, 0, 0], rel=1e-5)
        assert float(row["e_rms_pid_4hz"]) == pytest.approx(expected.e_rms[k, 1, 0], rel=1e-5)
        assert float(row["k_factor"]) == pytest.approx(expected.factors[k, 1], rel=1e-5)
    assert (tmp_path / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SystemExit):
        main(["--plants", "0", "--output", str(tmp_path)])
    with pytest.raises(SystemExit):
        main(["--frequencies", "-1", "--output", str(tmp_path)])
