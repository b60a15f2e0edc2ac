"""ROS parameter files (``--params-file`` YAML): node -> parameters, written and read."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml


def parameters_file(node_parameters: Mapping[str, Mapping[str, Any]]) -> str:
    """Node -> parameters as the text of a ROS parameter file (usable as ``--params-file``)."""
    return yaml.safe_dump(
        {
            node: {"ros__parameters": dict(params)}
            for node, params in sorted(node_parameters.items())
        },
        sort_keys=False,
    )


def read_parameters_file(path: Path) -> dict[str, dict[str, Any]]:
    """A ROS parameter file as node -> parameters (the inverse of :func:`parameters_file`).

    Raises ValueError with the reason for a file that is missing, not YAML, or not of
    ``node: ros__parameters: {...}`` sections.
    """
    try:
        loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        msg = f"{path}: cannot be read as a parameter file: {error}"
        raise ValueError(msg) from error
    sections = {}
    for node, section in (loaded or {}).items() if isinstance(loaded, dict) else ():
        values = section.get("ros__parameters") if isinstance(section, dict) else None
        if isinstance(values, dict):
            sections[str(node)] = dict(values)
    if not sections:
        msg = f"{path}: no node: ros__parameters: section"
        raise ValueError(msg)
    return sections
