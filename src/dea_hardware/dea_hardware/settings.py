"""The driver's configuration as flat ROS-style parameters, and back (ROS-free).

Each group (a frozen dataclass: :class:`UdpSettings`, :class:`SerialSettings`,
:class:`~dea_hardware.scaling.RigScaling`, :class:`~dea_hardware.safety.SafetyConfig`) has a
table of :class:`~dea_interfaces.parameters.ParameterSpec` here, one row per field: a field
``f`` of group ``g`` is the parameter ``g.f`` (``safety.max_voltage``, ``udp.device_port``),
which a YAML parameter file nests as ``g: {f: ...}``, and its default is the field's. The
defaults are the paper's rig and an emulator on loopback. A value outside its row's range is
refused with the reason (:func:`~dea_interfaces.parameters.validate`); what no range can say
(an IPv4 address, two limits in order) each group refuses itself (``ValueError``).
"""

from __future__ import annotations

import dataclasses
import ipaddress
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from dea_hardware.links import DeviceLink, SerialLink, UdpLink
from dea_hardware.safety import SafetyConfig
from dea_hardware.scaling import RigScaling
from dea_interfaces.actuator_run import FRAME_ID, RUN_PARAMETERS
from dea_interfaces.parameters import (
    ANY,
    PORT_NUMBERS,
    POSITIVE,
    REALTIME_PRIORITY,
    Choices,
    ParameterSpec,
    Range,
    validate_all,
)

BACKENDS = ("udp", "serial")
Value = float | int | bool | str


@dataclass(frozen=True)
class UdpSettings:
    """The UDP backend: where the driver listens and the only device it accepts."""

    local_address: str = "127.0.0.1"
    local_port: int = 50001
    device_address: str = "127.0.0.1"
    device_port: int = 50002

    def __post_init__(self) -> None:
        """Refuse what cannot be sent to (the ports' ranges are their parameters')."""
        for name in ("local_address", "device_address"):
            try:
                # an address, not a host name: a datagram's source is compared with it
                ipaddress.IPv4Address(getattr(self, name))
            except ValueError:
                msg = f"udp.{name} must be an IPv4 address, got {getattr(self, name)!r}"
                raise ValueError(msg) from None


@dataclass(frozen=True)
class SerialSettings:
    """The serial backend: a (USB) serial port to a microcontroller front-end."""

    port: str = "/dev/ttyACM0"
    baudrate: int = 921_600

    def __post_init__(self) -> None:
        """Refuse a port pyserial could not open (the baudrate's range is its parameter's)."""
        if not self.port:
            msg = "serial.port must not be empty"
            raise ValueError(msg)


Row = tuple[str, str, Range | Choices | None, str]  # field, unit, allowed, description


def _table(group: str, cls: type[Any], rows: tuple[Row, ...]) -> tuple[ParameterSpec, ...]:
    """The group's parameters, one per field of ``cls``, each with the field's default."""
    defaults = cls()
    names = [row[0] for row in rows]
    if names != [f.name for f in dataclasses.fields(cls)]:
        msg = f"the {group} table must name {cls.__name__}'s fields in order, got {names}"
        raise TypeError(msg)
    return tuple(
        ParameterSpec(
            f"{group}.{name}",
            getattr(defaults, name),
            description,
            read_only=True,
            unit=unit,
            allowed=allowed,
        )
        for name, unit, allowed, description in rows
    )


GROUPS: dict[str, type[Any]] = {
    "udp": UdpSettings,
    "serial": SerialSettings,
    "scaling": RigScaling,
    "safety": SafetyConfig,
}
_PORT = Range(1, 65535)
GROUP_PARAMETERS: dict[str, tuple[ParameterSpec, ...]] = {
    "udp": _table(
        "udp",
        UdpSettings,
        (
            ("local_address", "", None, "address the driver binds (0.0.0.0: every interface)"),
            ("local_port", "", PORT_NUMBERS, "port the driver binds (0: any)"),
            (
                "device_address",
                "",
                None,
                "the I/O device's IPv4 address; datagrams from anywhere else are dropped",
            ),
            ("device_port", "", _PORT, "the I/O device's port"),
        ),
    ),
    "serial": _table(
        "serial",
        SerialSettings,
        (
            ("port", "", None, "the serial device"),
            ("baudrate", "bit/s", POSITIVE, "line rate (ignored by USB CDC devices)"),
        ),
    ),
    "scaling": _table(
        "scaling",
        RigScaling,
        (
            ("amplifier_gain", "V/V", POSITIVE, "V across the DEA per V of amplifier input"),
            ("dac_bits", "", Range(2, 16), "DAC resolution, bits (the wire carries 16)"),
            ("dac_min_volts", "V", ANY, "amplifier input at code 0 (0 V within the DAC's range)"),
            ("dac_max_volts", "V", ANY, "amplifier input at the top DAC code"),
            ("adc_bits", "", Range(2, 16), "ADC resolution, bits (the wire carries 16)"),
            ("adc_min_volts", "V", ANY, "sensor output at the lowest ADC code"),
            ("adc_max_volts", "V", ANY, "sensor output one code above the top ADC code"),
            (
                "sensor_metres_per_volt",
                "m/V",
                ANY,
                "displacement per V of sensor output, non-zero (LK-H085: 2 mm/V)",
            ),
            ("sensor_offset", "m", ANY, "displacement at 0 V of sensor output"),
        ),
    ),
    "safety": _table(
        "safety",
        SafetyConfig,
        (
            ("max_voltage", "V", POSITIVE, "the highest output"),
            (
                "absolute_max_voltage",
                "V",
                POSITIVE,
                "the ceiling max_voltage cannot exceed (the DEA breaks down near it)",
            ),
            (
                "slew_rate",
                "V/s",
                POSITIVE,
                "the fastest the output follows the command, up or down",
            ),
            (
                "command_timeout",
                "s",
                POSITIVE,
                "time after the sample the last valid command answered, then 0 V",
            ),
            ("sample_timeout", "s", POSITIVE, "time without a valid sensor sample, then 0 V"),
            (
                "command_max_age",
                "s",
                POSITIVE,
                "a command is applied only if it answers a sample published this recently",
            ),
            (
                "sensor_min",
                "m",
                ANY,
                "samples at or below it latch a sensor fault (LK-H085: -20 mm)",
            ),
            (
                "sensor_max",
                "m",
                ANY,
                "samples at or above it latch a sensor fault (LK-H085: +20 mm)",
            ),
        ),
    ),
}


def group_parameters() -> Iterator[ParameterSpec]:
    """Every parameter of every group, in declaration order."""
    for specs in GROUP_PARAMETERS.values():
        yield from specs


BACKEND = ParameterSpec(
    "backend", "udp", "the device link", read_only=True, allowed=Choices(BACKENDS)
)
# The hardware_driver node's parameters (``hardware_driver_node``).
DRIVER_PARAMETERS: tuple[ParameterSpec, ...] = (
    BACKEND,
    *group_parameters(),
    ParameterSpec(
        "sample_rate",
        1000.0,
        "the device's sample rate: without a sample for 1/sample_rate s the driver sends "
        "its (safe) output anyway",
        read_only=True,
        unit="Hz",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        # short: a rebooted device's serial port comes back at the same path, and the loop
        # should resume within a second of it
        "reconnect_period",
        0.2,
        "time between attempts to reopen a broken link",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    FRAME_ID,
    ParameterSpec(
        "status_period",
        0.5,
        "time between /diagnostics reports",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec("autostart", True, "configure and activate at start (false: wait for a manager)"),
    *RUN_PARAMETERS,
    REALTIME_PRIORITY,
)


def _build(group: str, values: Mapping[str, Value]) -> Any:  # noqa: ANN401 (one of GROUPS)
    cls = GROUPS[group]
    return cls(**{f.name: values[f"{group}.{f.name}"] for f in dataclasses.fields(cls)})


@dataclass(frozen=True)
class DriverSettings:
    """Everything the driver is configured with."""

    backend: str = "udp"
    udp: UdpSettings = field(default_factory=UdpSettings)
    serial: SerialSettings = field(default_factory=SerialSettings)
    scaling: RigScaling = field(default_factory=RigScaling)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        """Refuse limits the DAC cannot represent."""
        top = self.scaling.max_voltage
        if self.safety.max_voltage > top:
            # e.g. a gain typed 100 for 1000: 4 kV would clamp to the top code, 10 kV on the
            # real amplifier (the device's own ceiling refuses it too)
            msg = (
                f"safety.max_voltage {self.safety.max_voltage:g} V is above what the DAC's top "
                f"code gives ({top:g} V: dac_max_volts {self.scaling.dac_max_volts:g} V x "
                f"amplifier_gain {self.scaling.amplifier_gain:g})"
            )
            raise ValueError(msg)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Value]) -> DriverSettings:
        """From flat parameters (``backend`` and every name of :func:`group_parameters`).

        ValueError with the reason for a value its parameter does not allow.
        """
        validate_all((BACKEND, *group_parameters()), values)
        return cls(
            backend=str(values["backend"]),
            udp=_build("udp", values),
            serial=_build("serial", values),
            scaling=_build("scaling", values),
            safety=_build("safety", values),
        )

    @property
    def device(self) -> str:
        """The device, as a person would name it (for logs and diagnostics)."""
        if self.backend == "udp":
            return f"udp {self.udp.device_address}:{self.udp.device_port}"
        return f"serial {self.serial.port}"

    def open_link(self) -> DeviceLink:
        """Open the configured backend; :class:`~dea_hardware.links.LinkError` if it cannot."""
        if self.backend == "udp":
            u = self.udp
            return UdpLink((u.local_address, u.local_port), (u.device_address, u.device_port))
        return SerialLink(self.serial.port, self.serial.baudrate)
