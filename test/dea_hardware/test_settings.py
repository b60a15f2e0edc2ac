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
        ({"udp.device_port": 70000}, r"udp.device_port must be in \[1, 65535\], got 70000"),
        ({"udp.device_port": 0}, r"udp.device_port must be in \[1, 65535\], got 0"),
        ({"udp.device_address": "rig.local"}, "must be an IPv4 address"),
        ({"serial.port": ""}, "serial.port must not be empty"),
        ({"serial.baudrate": 0}, "serial.baudrate must be > 0 bit/s, got 0"),
        ({"safety.max_voltage": 5000.0}, "above the absolute ceiling"),
        ({"safety.command_timeout": 0.0}, "safety.command_timeout must be > 0 s, got 0.0"),
        ({"scaling.dac_bits": 20}, r"scaling.dac_bits must be in \[2, 16\], got 20"),
        # scalings under which the limit or 0 V cannot be represented
        ({"scaling.amplifier_gain": 0.0}, "scaling.amplifier_gain must be > 0 V/V, got 0.0"),
        ({"scaling.amplifier_gain": -1000.0}, "scaling.amplifier_gain must be > 0 V/V"),
        (
            {"scaling.dac_min_volts": 1.0},
            r"0 V must be within the DAC's range .* \(1000 to 10000 V across the DEA\)",
        ),
        (
            {"scaling.dac_min_volts": -10.0, "scaling.dac_max_volts": -1.0},
            "0 V must be within the DAC's range for the output to be disabled",
        ),
        (  # a gain typed 100 for 1000: the top code gives 1 kV, so 4 kV would clamp to it
            {"scaling.amplifier_gain": 100.0},
            r"safety.max_voltage 4000 V is above what the DAC's top code gives \(1000 V",
        ),
        (
            {"scaling.dac_max_volts": 3.0},
            r"safety.max_voltage 4000 V is above what the DAC's top code gives \(3000 V",
        ),
    ],
)
def test_bad_values_are_refused_with_the_reason(
    changes: dict[str, float | int | str], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        DriverSettings.from_parameters(defaults() | changes)


def test_a_limit_the_dac_can_just_reach_and_a_bipolar_dac_are_accepted() -> None:
    """max_voltage at the top code's voltage is fine; so is a -10..10 V DAC (0 V inside)."""
    at_top = defaults() | {"scaling.dac_max_volts": 4.0}
    assert DriverSettings.from_parameters(at_top).scaling.max_voltage == 4000.0
    bipolar = defaults() | {"scaling.dac_min_volts": -10.0}
    assert DriverSettings.from_parameters(bipolar).scaling.zero_code == 32767
