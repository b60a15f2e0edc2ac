"""``plant_sim``'s parameters: their table, and the settings they make once checked (ROS-free).

The node (:mod:`dea_plant_sim.plant_sim_node`) declares :data:`PARAMETERS` and refuses to start
on the first value their declaration (:func:`~dea_interfaces.parameters.validate`),
:meth:`PlantSimSettings.from_parameters` or :func:`make_plant` refuses, with the reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from dea_interfaces.actuator_run import FRAME_ID, RUN_PARAMETERS
from dea_interfaces.command_freshness import validate_max_age
from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
from dea_interfaces.parameters import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    REALTIME_PRIORITY,
    Choices,
    ParameterSpec,
    ParameterValue,
    Range,
    validate_all,
)
from dea_plant_sim.disturbances import PARAMETERS as DISTURBANCE_PARAMETERS
from dea_plant_sim.model import MODEL_RANGES, DeaModelParams
from dea_plant_sim.plant import DeaPlant
from dea_plant_sim.sensor import LK_H085_REPEATABILITY, MAX_BITS, LaserSensor

MODES = ("realtime", "lockstep")

# the paper's units (x in mm, U in kV, force in mN), converted to SI inside
_MODEL_UNITS = {
    "m": "g",
    "k": "N/m",
    "eta0": "N s/m",
    **{f"k{i}": "N/m" for i in range(1, 5)},
    **{f"eta{i}": "N s/m" for i in range(1, 5)},
    "b": "mN/(kV^2 mm^2)",
    "c": "mN/(kV^2 mm)",
    "d": "mN/kV^2",
}
_TABLE_1 = DeaModelParams()
_MAX_SAMPLE_RATE = 100_000.0  # Hz
PARAMETERS: tuple[ParameterSpec, ...] = (
    *(
        ParameterSpec(
            name,
            float(getattr(_TABLE_1, name)),
            "eq. (15), Table 1",
            read_only=True,
            unit=_MODEL_UNITS[name],
            allowed=MODEL_RANGES[name],
        )
        for name in DeaModelParams.field_names()
    ),
    ParameterSpec(
        "mode",
        "realtime",
        "realtime (wall clock) or lockstep (deterministic, publishes /clock)",
        read_only=True,
        allowed=Choices(MODES),
    ),
    ParameterSpec(
        "sample_rate",
        1000.0,
        "sensor samples per second",
        read_only=True,
        unit="Hz",
        allowed=Range(0.0, _MAX_SAMPLE_RATE, low_open=True),
    ),
    ParameterSpec(
        "min_voltage",
        0.0,
        "lowest amplifier output",
        read_only=True,
        unit="V",
        allowed=NON_NEGATIVE,
    ),
    ParameterSpec(
        "max_voltage",
        DEFAULT_MAX_VOLTAGE,
        "highest amplifier output (above min_voltage)",
        read_only=True,
        unit="V",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "sensor_range_min",
        -0.02,
        "lower end of the laser's range",
        read_only=True,
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec(
        "sensor_range_max",
        0.02,
        "upper end of the laser's range (above sensor_range_min)",
        read_only=True,
        unit="m",
        allowed=ANY,
    ),
    ParameterSpec(
        "sensor_bits",
        16,
        "ADC resolution over the range",
        read_only=True,
        allowed=Range(1, MAX_BITS),
    ),
    ParameterSpec(
        "sensor_noise_std",
        LK_H085_REPEATABILITY,
        "standard deviation of Gaussian sensor noise (the LK-H085's repeatability, 0.1 um)",
        read_only=True,
        unit="m",
        allowed=NON_NEGATIVE,
    ),
    ParameterSpec(
        "sensor_seed", 0, "seed of the sensor noise", read_only=True, allowed=NON_NEGATIVE
    ),
    ParameterSpec(
        "substeps", 1, "integrator steps per sample", read_only=True, allowed=Range(1, None)
    ),
    FRAME_ID,
    ParameterSpec(
        "resend_period",
        0.1,
        "wall-clock time after which lockstep re-sends an unanswered sample",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "clock_period",
        0.01,
        "sim time between /clock messages in lockstep (0 = with every sample); the "
        "samples' stamps always carry the exact time",
        read_only=True,
        unit="s",
        allowed=NON_NEGATIVE,
    ),
    ParameterSpec(
        "command_max_age",
        0.005,
        "realtime: a command acts only if it answers one of this node's samples of the last "
        "command_max_age (at least one sample period, at most command_timeout); others are "
        "dropped and counted",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    ParameterSpec(
        "command_timeout",
        0.05,
        "realtime: no fresh command for this long and the output falls to 0 V (the "
        "hardware driver's command watchdog)",
        read_only=True,
        unit="s",
        allowed=POSITIVE,
    ),
    REALTIME_PRIORITY,
    *DISTURBANCE_PARAMETERS,
    *RUN_PARAMETERS,
)


@dataclass(frozen=True)
class PlantSimSettings:
    """How the node samples and which commands act (SI units: s, Hz)."""

    mode: str  # one of MODES
    sample_rate: float  # Hz
    clock_period: float  # s of sim time between /clock messages (lockstep)
    resend_period: float  # s of wall clock before an unanswered sample is re-sent (lockstep)
    command_timeout: float  # s without a fresh command before 0 V (realtime)
    command_max_age: float  # s: how recent a sample a command must answer (realtime)
    frame_id: str

    @classmethod
    def from_parameters(
        cls, value: Mapping[str, ParameterValue], *, use_sim_time: bool
    ) -> PlantSimSettings:
        """Checked settings from parameter values; ValueError with the reason otherwise."""
        validate_all(PARAMETERS, value)
        mode = str(value["mode"])
        rate = float(value["sample_rate"])
        if mode == "realtime" and use_sim_time:
            msg = "realtime mode samples on the wall clock: use_sim_time must be false"
            raise ValueError(msg)
        command_timeout = float(value["command_timeout"])
        # Both are used in realtime only (lockstep applies nothing but the answer to the pending
        # sample), but a bad value is refused in either mode; the sample period bounds
        # command_max_age only where samples are due on the wall clock.
        command_max_age = validate_max_age(
            float(value["command_max_age"]),
            1.0 / rate if mode == "realtime" else 0.0,
            command_timeout,
        )
        return cls(
            mode=mode,
            sample_rate=rate,
            clock_period=float(value["clock_period"]),
            resend_period=float(value["resend_period"]),
            command_timeout=command_timeout,
            command_max_age=command_max_age,
            frame_id=str(value["frame_id"]),
        )

    @property
    def period_ns(self) -> int:
        """The sample period, ns."""
        return round(1e9 / self.sample_rate)

    @property
    def clock_every(self) -> int:
        """Samples between /clock messages (lockstep).

        Every /clock message wakes every node of the run, and the controllers take time from
        the samples' stamps, not from their clocks: so not one per sample.
        """
        return max(1, round(self.clock_period * 1e9 / self.period_ns))


def make_plant(value: Mapping[str, ParameterValue]) -> DeaPlant:
    """The simulated DEA (model, amplifier limits, sensor) the parameter values describe."""
    model = DeaModelParams(**{n: float(value[n]) for n in DeaModelParams.field_names()})
    return DeaPlant(
        model,
        min_voltage=float(value["min_voltage"]),
        max_voltage=float(value["max_voltage"]),
        sensor=LaserSensor(
            range_min=float(value["sensor_range_min"]),
            range_max=float(value["sensor_range_max"]),
            bits=int(value["sensor_bits"]),
            noise_std=float(value["sensor_noise_std"]),
            seed=int(value["sensor_seed"]),
        ),
        substeps=int(value["substeps"]),
    )
