"""The controllers' names, nodes and labels, looked up in one place."""

from __future__ import annotations

import pytest

from dea_controller.laws.catalogue import (
    CONTROLLER_EXECUTABLES,
    CONTROLLER_LABELS,
    CONTROLLER_OF_EXECUTABLE,
    CONTROLLERS,
    OPEN_LOOP,
    controller_named,
)
from dea_controller.laws.open_loop import OpenLoopController
from dea_controller.loop.law_builders import BUILDERS


def test_every_controller_has_one_node_and_one_label_and_the_node_names_it_back() -> None:
    assert set(CONTROLLER_EXECUTABLES) == set(CONTROLLER_LABELS) == set(CONTROLLERS)
    assert {CONTROLLER_OF_EXECUTABLE[CONTROLLER_EXECUTABLES[c]] for c in CONTROLLERS} == set(
        CONTROLLERS
    )


def test_the_open_loop_has_one_name_and_its_former_name_none_is_still_taken() -> None:
    assert controller_named("none") == OPEN_LOOP == "open_loop"
    assert controller_named("pbsmc") == "pbsmc"
    # the name the sweep and the bags use is the one ControllerState.controller carries
    assert OpenLoopController.kind == BUILDERS[OPEN_LOOP].kind == OPEN_LOOP
    assert all(BUILDERS[name].kind == name for name in CONTROLLERS)
    with pytest.raises(ValueError, match="controllers must be some of"):
        controller_named("bang_bang")
