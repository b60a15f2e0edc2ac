"""``identify`` on open-loop bags: the fitted and held-out records, the plant_sim parameter file
and Table 2 are written; closed-loop bags are left out; no open-loop bag is an error."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from dea_controller.analysis.identify_cli import main
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import simulate_open_loop
from loop_bags import write_loop_bag

TRUTH = dataclasses.replace(DeaModelParams(), k=36.0, d=0.6)
DT = 1e-3


def open_loop_bag(
    path: Path, frequency: float, periods: float, controller: str = "open_loop"
) -> None:
    """The model driven from rest by a raised-cosine voltage, recorded as a lockstep run."""
    t = np.arange(0.0, periods / frequency, DT)
    phase = 2 * np.pi * frequency * t - np.pi / 2
    voltage = 1000.0 * np.sqrt(2.0 + 1.5 * np.sin(phase))
    after = simulate_open_loop(voltage, DT, TRUTH)
    displacement = np.concatenate(([0.0], after[:-1]))
    stamps = np.round(t * 1e9).astype(np.int64)
    reference = 1.5e-4 + 1e-4 * np.sin(phase)
    write_loop_bag(
        path,
        displacement=(stamps, displacement),
        reference=(stamps[::10], reference[::10], np.gradient(reference, t)[::10]),
        voltage=(stamps, voltage),
        custom_data={"controller": controller, "waveform": "sine"},
        node_parameters={"reference_generator": {"waveform": "sine", "frequency": frequency}},
    )


def test_identify_writes_the_parameter_file_and_table_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = tmp_path / "sweep"
    open_loop_bag(sweep / "none_4hz", 4.0, 3.0)
    open_loop_bag(sweep / "none_2hz", 2.0, 3.0)
    open_loop_bag(sweep / "pid_4hz", 4.0, 3.0, controller="pid")
    truth = tmp_path / "truth.yaml"
    values = {n: getattr(TRUTH, n) for n in DeaModelParams.field_names()}
    truth.write_text(yaml.safe_dump({"plant_sim": {"ros__parameters": values}}))
    out = tmp_path / "out"
    code = main(
        [
            str(sweep),
            *("--hold-out", "2", "--free", "k", "d", "--popsize", "6", "--maxiter", "15"),
            *("--truth", str(truth), "--output", str(out)),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "pid_4hz left out: not an open-loop run" in printed
    identified = yaml.safe_load((out / "identified_plant.yaml").read_text())
    params = identified["plant_sim"]["ros__parameters"]
    assert set(params) == set(DeaModelParams.field_names())
    assert params["k"] == pytest.approx(36.0, rel=0.05)
    assert params["eta1"] == DeaModelParams().eta1  # not searched
    table = (out / "table2.md").read_text()
    assert "| none_4hz | 4 | fit |" in table
    assert "| none_2hz | 2 | held out |" in table
    assert "| k |" in table
    assert "identified / truth" in table


def test_no_open_loop_bag_is_an_error(tmp_path: Path) -> None:
    open_loop_bag(tmp_path / "pid_4hz", 4.0, 2.0, controller="pid")
    assert main([str(tmp_path), "--output", str(tmp_path / "out")]) == 1


def test_a_truth_file_without_the_plant_is_refused_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    open_loop_bag(tmp_path / "none_4hz", 4.0, 3.0)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("pid_controller:\n  ros__parameters:\n    kp: 1.0\n")
    args = [str(tmp_path), "--truth", str(wrong), "--output", str(tmp_path / "out")]
    assert main(args) == 2
    assert "no plant_sim: ros__parameters: section" in capsys.readouterr().err
    assert main([*args[:2], str(tmp_path / "missing.yaml"), *args[3:]]) == 2
    assert "cannot be read as a parameter file" in capsys.readouterr().err
