"""The shipped lockstep parameter file configures a whole run by itself."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from dea_controller.experiments.processes import NodeProcess, find_share

from .harness import env_for, new_domain_id, ros_side, stamp_ns

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only


def test_lockstep_yaml_runs_the_loop_in_sim_time(tmp_path: Path) -> None:
    """plant_sim, reference_generator, pbsmc_controller with only --params-file lockstep.yaml."""
    params = find_share("dea_plant_sim") / "config" / "lockstep.yaml"
    domain = new_domain_id()
    env = env_for(domain)
    with ros_side(domain) as side:
        nodes = [
            NodeProcess(pkg, exe, {}, log_path=tmp_path / f"{exe}.log", env=env, params_file=params)
            for pkg, exe in (
                ("dea_controller", "reference_generator"),
                ("dea_controller", "pbsmc_controller"),
                ("dea_plant_sim", "plant_sim"),
            )
        ]
        try:
            reached = side.listener.wait_while_progressing(
                lambda lis: bool(lis.state) and stamp_ns(lis.state[-1]) >= 500_000_000, 60.0
            )
        finally:
            for node in reversed(nodes):
                node.stop()
    logs = {node.name: node.output() for node in nodes}
    assert reached, logs
    assert "plant_sim up: lockstep" in logs["plant_sim"]
    assert "lockstep: waits for the reference" in logs["pbsmc_controller"]
    stamps = [stamp_ns(s) for s in side.listener.state]
    assert stamps == sorted(stamps)
    assert all(b - a == 1_000_000 for a, b in itertools.pairwise(stamps))
