"""Each law's parameters and builder: the one way nodes and the tuner make a controller."""

from __future__ import annotations

import pytest

from dea_controller.laws.catalogue import CONTROLLERS, OPEN_LOOP, PBSMC, PID
from dea_controller.laws.open_loop import OpenLoopController
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS, PbsmcController
from dea_controller.laws.pid import DEFAULT_PID_GAINS, PidController
from dea_controller.loop.law_builders import LAWS, build_controller
from dea_controller.loop.voltage_map import VoltageMap


def test_every_controller_of_the_catalogue_has_a_law_and_unique_parameter_names() -> None:
    assert set(LAWS) == set(CONTROLLERS)
    for law in LAWS.values():
        names = [spec.name for spec in law.parameters]
        assert len(names) == len(set(names))


def test_the_defaults_build_the_laws_default_gains() -> None:
    pbsmc = build_controller(PBSMC, {})
    assert isinstance(pbsmc, PbsmcController)
    assert pbsmc.gains == DEFAULT_PBSMC_GAINS
    pid = build_controller(PID, {})
    assert isinstance(pid, PidController)
    assert pid.gains == DEFAULT_PID_GAINS
    assert isinstance(build_controller(OPEN_LOOP, {}), OpenLoopController)


def test_given_values_override_the_defaults_and_the_voltage_map_sets_the_limits() -> None:
    vmap = VoltageMap(max_voltage=2000.0)
    pid = build_controller(PID, {"kp": 7.0}, vmap)
    assert isinstance(pid, PidController)
    assert pid.gains.kp == 7.0
    assert pid.gains.ki == DEFAULT_PID_GAINS.ki
    assert pid.limits.upper == pytest.approx(vmap.max_force)


def test_a_bad_gain_is_refused_with_its_name() -> None:
    with pytest.raises(ValueError, match="kp"):
        build_controller(PBSMC, {"kp": -1.0})
