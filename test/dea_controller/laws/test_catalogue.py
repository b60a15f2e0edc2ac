"""The controllers' names, nodes and labels, looked up in one place."""

from __future__ import annotations

from dea_controller.laws.catalogue import (
    CONTROLLER_EXECUTABLES,
    CONTROLLER_LABELS,
    CONTROLLER_OF_EXECUTABLE,
    CONTROLLERS,
)


def test_every_controller_has_one_node_and_one_label_and_the_node_names_it_back() -> None:
    assert set(CONTROLLER_EXECUTABLES) == set(CONTROLLER_LABELS) == set(CONTROLLERS)
    assert {CONTROLLER_OF_EXECUTABLE[CONTROLLER_EXECUTABLES[c]] for c in CONTROLLERS} == set(
        CONTROLLERS
    )
