"""``ros2 run dea_controller composed_loop``: three nodes, one process, each as it is alone.

The loops it closes are in test_lockstep_determinism, test_lockstep_tracking, test_sweep and
test_hardware_driver; here, how the process starts, refuses and stops.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from dea_controller.experiments.processes import NodeProcess, find_executable, ros_arguments

from .harness import env_for, new_domain_id

pytestmark = pytest.mark.no_loop  # processes started, refused or stopped: no loop runs

LOOP_NODES = ("reference_generator", "pid_controller", "plant_sim")


def composed(
    tmp_path: Path, sections: dict[str, dict[str, object]], *arguments: str, **parameters: object
) -> subprocess.CompletedProcess[str]:
    """``composed_loop`` with a parameter file of ``sections`` (and ``-p`` ``parameters``),
    run to its exit."""
    params = tmp_path / "loop.yaml"
    params.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    command = [
        str(find_executable("dea_controller", "composed_loop")),
        *arguments,
        *ros_arguments(parameters, params),
    ]
    return subprocess.run(
        command,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env={**os.environ, **env_for(new_domain_id())},
    )


def written(path: Path) -> dict[str, object]:
    """A stats file once written whole; empty before."""
    try:
        stats = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return stats if isinstance(stats, dict) else {}


def test_a_node_that_refuses_its_parameters_refuses_the_process_with_its_reason(
    tmp_path: Path,
) -> None:
    """One bad parameter of one node: exit 2, the node's own reason, no loop."""
    done = composed(tmp_path, {"pid_controller": {"ki": -5.0}}, "--controller", "pid")
    assert done.returncode == 2, done.stdout + done.stderr
    assert "pid_controller: ki must be >= 0 N/(m s), got -5.0" in done.stderr


def test_nodes_that_ask_for_different_executors_are_refused_naming_them(tmp_path: Path) -> None:
    """The nodes of one process share its executor: a node asking for another one is named."""
    done = composed(tmp_path, {"plant_sim": {"executor": "single_threaded"}})
    assert done.returncode == 2, done.stdout + done.stderr
    assert "share one executor" in done.stderr
    assert "plant_sim single_threaded" in done.stderr
    assert "reference_generator events" in done.stderr


def test_an_unknown_plant_or_controller_is_refused_by_the_command_line(tmp_path: Path) -> None:
    """``--plant`` and ``--controller`` take the catalogue's words only (exit 2, usage)."""
    for arguments in (("--plant", "rig"), ("--controller", "lqr")):
        done = composed(tmp_path, {}, *arguments)
        assert done.returncode == 2, done.stdout + done.stderr
        assert "invalid choice" in done.stderr


def test_a_node_that_finishes_goes_alone_and_ctrl_c_stops_the_rest(tmp_path: Path) -> None:
    """The generator's trajectory ends (0.2 s): it is destroyed, with its statistics, while the
    controller and the held plant go on; SIGINT then stops those two, each with its own, and
    the process exits 0."""
    stats = {node: tmp_path / f"{node}.json" for node in LOOP_NODES}
    sections: dict[str, dict[str, object]] = {
        node: {"stats_file": str(path)} for node, path in stats.items()
    }
    sections["reference_generator"]["duration"] = 0.2
    # on the wall clock, held for readers that never come: no loop
    sections["plant_sim"].update({"mode": "realtime", "wait_for_subscribers": 5})
    params = tmp_path / "loop.yaml"
    params.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    with NodeProcess(
        "dea_controller",
        "composed_loop",
        {},
        log_path=tmp_path / "composed_loop.log",
        env=env_for(new_domain_id()),
        params_file=params,
        arguments=("--controller", "pid"),
    ) as loop:
        deadline = time.monotonic() + 30.0  # a node's start on a loaded machine
        while not (generator := written(stats["reference_generator"])):
            assert loop.returncode is None, loop.output()
            assert time.monotonic() < deadline, loop.output()
            time.sleep(0.05)
        assert generator["samples"] > 0
        assert loop.returncode is None, loop.output()  # the others go on
        assert not stats["plant_sim"].exists()
        assert not stats["pid_controller"].exists()
        status = loop.stop(timeout=20.0)
    assert status == 0, loop.output()
    assert json.loads(stats["plant_sim"].read_text())["samples"] == 0  # held: never sampled
    assert json.loads(stats["pid_controller"].read_text())["voltage_commands"] == 0
    assert "trajectory complete" in loop.output()
