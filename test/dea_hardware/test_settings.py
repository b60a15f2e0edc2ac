"""The driver's flat parameters: every group field is a parameter with a description, the
defaults are the paper's rig, and inconsistent values are refused with the reason."""

from __future__ import annotations

import pytest

from dea_hardware.links import UdpLink
from dea_hardware.settings import DriverSettings, group_parameters


def defaults() -> dict[str, float | int | bool | str]:
    return {"backend": "udp", **{p.name: p.default for p in group_parameters()}}


def test_every_parameter_has_a_default_and_a_description() -> None:
    params = list(group_parameters())
    assert {p.name.split(".")[0] for p in params} == {"udp", "serial", "scaling", "safety"}
    assert all(p.description for p in params)
    assert len({p.name for p in params}) == len(params)


def test_the_defaults_are_the_papers_rig_on_loopback() -> None:
    settings = DriverSettings.from_parameters(defaults())
    assert settings == DriverSettings()
    assert settings.safety.max_voltage == 4000.0
    assert settings.scaling.amplifier_gain == 1000.0
    assert settings.device == "udp 127.0.0.1:50002"


def test_open_link_opens_the_configured_backend() -> None:
    values = defaults() | {"udp.local_port": 0}
    link = DriverSettings.from_parameters(values).open_link()
    try:
        assert isinstance(link, UdpLink)
        assert link.device == ("127.0.0.1", 50002)
    finally:
        link.close()


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"backend": "can"}, "backend must be one of udp, serial"),
        ({"udp.device_port": 70000}, "udp.device_port must be a port number"),
        ({"udp.device_port": 0}, "must name the device's port"),
        ({"udp.device_address": "rig.local"}, "must be an IPv4 address"),
        ({"serial.port": ""}, "serial.port must not be empty"),
        ({"serial.baudrate": 0}, "serial.baudrate must be positive"),
        ({"safety.max_voltage": 5000.0}, "above the absolute ceiling"),
        ({"safety.command_timeout": 0.0}, "command_timeout must be positive"),
        ({"scaling.dac_bits": 20}, "dac_bits must be 2-16"),
    ],
)
def test_bad_values_are_refused_with_the_reason(
    changes: dict[str, float | int | str], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        DriverSettings.from_parameters(defaults() | changes)
