"""Every numeric parameter's descriptor carries its range, as ``ros2 param describe`` shows it.

Read back from real node processes through their parameter services (``list_parameters``, then
``describe_parameters``), and compared with the declarations the nodes were built from.
"""

from __future__ import annotations

import os
import subprocess
import threading
from pathlib import Path
from typing import Any

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters

from dea_controller.experiments.processes import NodeProcess, find_executable
from dea_controller.loop.law_builders import PbsmcBuilder
from dea_controller.nodes.controller_node import COMMON_PARAMETERS
from dea_interfaces.parameters import EXIT_ACK_TIMEOUT, Range
from dea_plant_sim.plant_sim_settings import PARAMETERS as PLANT_SIM_PARAMETERS

from .harness import RosSide, env_for, new_domain_id, ros_side

pytestmark = pytest.mark.no_loop  # parameters described, set and refused: no loop runs

NUMERIC = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER)


def _call(side: RosSide, service: type[Any], name: str, request: Any) -> Any:
    client = side.node.create_client(service, name)
    assert client.wait_for_service(timeout_sec=30.0), name
    future = client.call_async(request)
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(10.0), name
    return future.result()


def _descriptors(side: RosSide, node: str) -> dict[str, Any]:
    names = _call(side, ListParameters, f"/{node}/list_parameters", ListParameters.Request())
    listed = list(names.result.names)
    described = _call(
        side,
        DescribeParameters,
        f"/{node}/describe_parameters",
        DescribeParameters.Request(names=listed),
    )
    return {d.name: d for d in described.descriptors}


@pytest.mark.parametrize(
    ("package", "executable", "specs"),
    [
        ("dea_plant_sim", "plant_sim", PLANT_SIM_PARAMETERS),
        ("dea_controller", "pbsmc_controller", (*COMMON_PARAMETERS, *PbsmcBuilder.parameters)),
    ],
)
def test_every_numeric_parameter_describes_its_range_through_the_parameter_service(
    tmp_path: Path, package: str, executable: str, specs: tuple[Any, ...]
) -> None:
    """Each DOUBLE has one floating_point_range, each INTEGER one integer_range, with the
    declared bounds (an open end as its inclusive neighbour) and the exact words in
    additional_constraints; use_sim_time (rclpy's own, a bool) aside, none is left out."""
    domain = new_domain_id()
    with ros_side(domain) as side:
        node = NodeProcess(
            package, executable, {}, log_path=tmp_path / "node.log", env=env_for(domain)
        )
        try:
            descriptors = _descriptors(side, executable)
        finally:
            node.stop()
    numeric = {name: d for name, d in descriptors.items() if d.type in NUMERIC}
    by_name = {spec.name: spec for spec in (*specs, EXIT_ACK_TIMEOUT)}
    assert set(numeric) == {n for n, s in by_name.items() if isinstance(s.allowed, Range)}
    for name, descriptor in numeric.items():
        spec = by_name[name]
        assert isinstance(spec.allowed, Range)
        if descriptor.type == ParameterType.PARAMETER_DOUBLE:
            assert len(descriptor.floating_point_range) == 1, name
            assert not descriptor.integer_range, name
            got = descriptor.floating_point_range[0]
        else:
            assert len(descriptor.integer_range) == 1, name
            got = descriptor.integer_range[0]
        integer = descriptor.type == ParameterType.PARAMETER_INTEGER
        assert (got.from_value, got.to_value) == spec.allowed.inclusive_bounds(integer), name
        assert got.step == 0, name
        assert descriptor.additional_constraints == spec.constraint, name
        assert descriptor.description.startswith(f"{spec.unit}; " if spec.unit else ""), name
    if executable == "plant_sim":
        rate = numeric["sample_rate"].floating_point_range[0]
        assert (rate.from_value, rate.to_value) == (0.0, 100_000.0)
        assert numeric["sample_rate"].additional_constraints == "(0, 100000] Hz"
        assert numeric["sample_rate"].read_only
        assert len(numeric) == 39  # the count: 38 of the table and exit_ack_timeout
    else:
        assert len(numeric) == 16


def test_a_value_inside_the_ros_range_but_outside_the_open_end_is_refused_with_the_reason(
    tmp_path: Path,
) -> None:
    """kp = 0.0 is within the descriptor's inclusive [0, inf], rclpy would take it: the
    declaration's exact > 0 refuses it, and so a value below the ROS range, in the same words."""
    domain = new_domain_id()
    with ros_side(domain) as side:
        node = NodeProcess(
            "dea_controller",
            "pbsmc_controller",
            {},
            log_path=tmp_path / "c.log",
            env=env_for(domain),
        )
        try:
            for value, reason in (
                (0.0, "pbsmc_controller: kp must be > 0 N/m, got 0.0"),
                (-3.0, "pbsmc_controller: kp must be > 0 N/m, got -3.0"),
            ):
                kp = Parameter(
                    name="kp",
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
                )
                answer = _call(
                    side,
                    SetParameters,
                    "/pbsmc_controller/set_parameters",
                    SetParameters.Request(parameters=[kp]),
                )
                assert not answer.results[0].successful
                assert answer.results[0].reason == reason
        finally:
            node.stop()


def test_a_value_outside_the_ros_range_from_a_params_file_is_refused_with_the_reason(
    tmp_path: Path,
) -> None:
    """rclpy refuses an override outside the descriptor's range at declaration, in its own
    words; the node still exits with status 2 and the declaration's reason."""
    params = tmp_path / "bad.yaml"
    params.write_text("plant_sim:\n  ros__parameters:\n    sample_rate: -5.0\n", encoding="utf-8")
    result = subprocess.run(
        [str(find_executable("dea_plant_sim", "plant_sim")), "--ros-args", "--params-file", params],
        capture_output=True,
        text=True,
        timeout=30,
        env={**os.environ, **env_for(new_domain_id())},
        check=False,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert "plant_sim: sample_rate must be in (0, 100000] Hz, got -5.0" in result.stderr
