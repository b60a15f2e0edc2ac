"""The driver's configuration as flat ROS-style parameters, and back (ROS-free).

Each group is a frozen dataclass whose fields carry their description (with units) in
``metadata["doc"]``; a field ``f`` of group ``g`` is the parameter ``g.f`` (``safety.max_voltage``,
``udp.device_port``), which a YAML parameter file nests as ``g: {f: ...}``. The defaults are the
paper's rig and an emulator on loopback; every group refuses an inconsistent value with the
reason (``ValueError``).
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

BACKENDS = ("udp", "serial")
Value = float | int | bool | str


def _port(name: str, value: int) -> None:
    if not 0 <= value <= 65535:
        msg = f"{name} must be a port number 0-65535, got {value}"
        raise ValueError(msg)


@dataclass(frozen=True)
class UdpSettings:
    """The UDP backend: where the driver listens and the only device it accepts."""

    local_address: str = field(
        default="127.0.0.1",
        metadata={"doc": "address the driver binds (0.0.0.0: every interface)"},
    )
    local_port: int = field(default=50001, metadata={"doc": "port the driver binds (0: any)"})
    device_address: str = field(
        default="127.0.0.1",
        metadata={"doc": "the I/O device's address; datagrams from anywhere else are dropped"},
    )
    device_port: int = field(default=50002, metadata={"doc": "the I/O device's port"})

    def __post_init__(self) -> None:
        """Refuse what cannot be bound or sent to."""
        _port("udp.local_port", self.local_port)
        _port("udp.device_port", self.device_port)
        if self.device_port == 0:
            msg = "udp.device_port must name the device's port, got 0"
            raise ValueError(msg)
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

    port: str = field(default="/dev/ttyACM0", metadata={"doc": "the serial device"})
    baudrate: int = field(default=921_600, metadata={"doc": "bits/s (ignored by USB CDC devices)"})

    def __post_init__(self) -> None:
        """Refuse what pyserial could not open."""
        if not self.port:
            msg = "serial.port must not be empty"
            raise ValueError(msg)
        if self.baudrate <= 0:
            msg = f"serial.baudrate must be positive, got {self.baudrate}"
            raise ValueError(msg)


GROUPS: dict[str, type[Any]] = {
    "udp": UdpSettings,
    "serial": SerialSettings,
    "scaling": RigScaling,
    "safety": SafetyConfig,
}


@dataclass(frozen=True)
class ParameterDefault:
    """One flat parameter: its name, default value (whose type is its type) and description."""

    name: str
    default: Value
    description: str


def group_parameters() -> Iterator[ParameterDefault]:
    """Every parameter of every group, in declaration order."""
    for group, cls in GROUPS.items():
        for f in dataclasses.fields(cls):
            default = f.default
            if default is dataclasses.MISSING:
                msg = f"{group}.{f.name} has no default"
                raise TypeError(msg)
            yield ParameterDefault(f"{group}.{f.name}", default, f.metadata["doc"])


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
        """Refuse an unknown backend, and limits the DAC cannot represent."""
        if self.backend not in BACKENDS:
            msg = f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}"
            raise ValueError(msg)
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
        """From flat parameters (``backend`` and every name of :func:`group_parameters`)."""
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
