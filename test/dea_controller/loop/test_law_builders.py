"""Each law's parameters and builder: the one way nodes and the tuner make a controller."""

from __future__ import annotations

import pytest

from dea_controller.laws.catalogue import CONTROLLERS, OPEN_LOOP, PBSMC, PID
from dea_controller.laws.open_loop import OpenLoopController
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS, PbsmcController
from dea_controller.laws.pid import DEFAULT_PID_GAINS, PidController
from dea_controller.loop.law_builders import BUILDERS, build_controller
from dea_controller.loop.voltage_map import VoltageMap


def test_every_controller_of_the_catalogue_has_a_law_and_unique_parameter_names() -> None:
    assert set(BUILDERS) == set(CONTROLLERS)
    for law in BUILDERS.values():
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


def test_pbsmcs_bound_is_never_above_the_force_the_amplifier_delivers() -> None:
    """F = 1 N against an amplifier that delivers 10 mN at 4 kV: the law's bound is the 10 mN
    and a caveat says so; lowering max_voltage on a running controller lowers the bound with
    it (never refused: a lab lowers the voltage to be safe); an F within reach is kept, with
    no caveat."""
    law = BUILDERS[PBSMC]
    defaults = {spec.name: spec.default for spec in law.parameters}
    values = {**defaults, "force_bound": 1.0}
    vmap = VoltageMap()
    pbsmc = law.build(values, vmap)
    assert isinstance(pbsmc, PbsmcController)
    assert pbsmc.gains.force_bound == vmap.max_force
    (caveat,) = law.caveats(values, vmap)
    assert "force_bound 1 N" in caveat
    assert f"{vmap.max_force:.6g} N" in caveat
    lower = VoltageMap(max_voltage=2000.0)
    law.update(pbsmc, {**defaults, "force_bound": DEFAULT_PBSMC_GAINS.force_bound}, lower)
    assert pbsmc.gains.force_bound == pytest.approx(lower.max_force)
    assert law.caveats(defaults, vmap) == ()
    # the default F is the amplifier's force at the default 4 kV: the bound binds where it does
    assert build_controller(PBSMC, {}, vmap).gains.force_bound == DEFAULT_PBSMC_GAINS.force_bound
    assert pytest.approx(vmap.max_force, rel=1e-12) == DEFAULT_PBSMC_GAINS.force_bound
    assert BUILDERS[PID].caveats({}, vmap) == ()
