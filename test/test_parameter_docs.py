"""The parameter tables of docs/topics-and-parameters.md and the shipped YAML parameter files
agree with the nodes' declarations (``dea_interfaces.parameters.ParameterSpec`` tables)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

import parameter_tables
from dea_interfaces.parameters import validate

REPO = Path(__file__).resolve().parents[1]
TOOL = REPO / "tools" / "parameter_docs.py"
YAML_FILES = sorted(REPO.glob("src/*/config/*.yaml"))
# parameters every rclpy node has, which no table of the suite declares
ROS_PARAMETERS = {"use_sim_time", "start_type_description_service"}


def test_the_committed_document_is_what_the_declarations_generate() -> None:
    """Fails when a declaration changed and the document was not regenerated (or the other
    way round): the failure message names the command that regenerates it."""
    done = subprocess.run(
        [sys.executable, str(TOOL), "--check"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, (
        "docs/topics-and-parameters.md differs from the declarations; regenerate it with "
        f"`python tools/parameter_docs.py`:\n{done.stdout}{done.stderr}"
    )


def test_a_changed_declaration_changes_the_generated_document() -> None:
    """The check can fail: a different default gives a different table."""
    tool = parameter_tables
    text = tool.DOC.read_text(encoding="utf-8")
    assert tool.generate(text) == text
    original = tool.TABLES["live_view"]
    tool.TABLES["live_view"] = lambda: original().replace("8765", "8766")
    assert tool.generate(text) != text
    tool.TABLES["live_view"] = original


def test_the_qos_table_shows_the_depths_of_qos_py() -> None:
    from dea_interfaces.qos import LOOP_QOS

    assert f"| `LOOP_QOS` | reliable | volatile | keep_last | {LOOP_QOS.depth:,} |" in (
        parameter_tables.qos_table()
    )


def _flat(prefix: str, values: dict[str, Any]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        flat.update(_flat(f"{name}.", value) if isinstance(value, dict) else {name: value})
    return flat


@pytest.mark.parametrize("path", YAML_FILES, ids=lambda p: p.name)
def test_a_shipped_parameter_file_sets_only_declared_parameters_to_allowed_values(
    path: Path,
) -> None:
    """Each node's key is a declared parameter of that node and its value passes the
    declaration's check; ``/**`` (every node) sets only parameters every node has."""
    nodes = parameter_tables.NODE_PARAMETERS
    for node, section in yaml.safe_load(path.read_text(encoding="utf-8")).items():
        values = _flat("", section["ros__parameters"])
        if node == "/**":
            assert set(values) <= ROS_PARAMETERS | {"executor", "exit_ack_timeout"}, values
            continue
        specs = {spec.name: spec for spec in nodes[node.lstrip("/")]}
        for name, value in values.items():
            if name in ROS_PARAMETERS:
                continue
            assert name in specs, f"{path.name}: {node} has no parameter {name}"
            validate(specs[name], value, node)


def test_the_hardware_driver_file_holds_every_group_parameter_at_its_default() -> None:
    """hardware_driver.yaml says every value in it is the node's default: so it is, and it
    names every parameter of the driver's settings groups."""
    from dea_hardware.settings import DRIVER_PARAMETERS, group_parameters

    path = REPO / "src" / "dea_hardware" / "config" / "hardware_driver.yaml"
    values = _flat(
        "", yaml.safe_load(path.read_text(encoding="utf-8"))["hardware_driver"]["ros__parameters"]
    )
    defaults = {spec.name: spec.default for spec in DRIVER_PARAMETERS}
    assert {name: defaults[name] for name in values} == values
    assert {spec.name for spec in group_parameters()} <= set(values)
