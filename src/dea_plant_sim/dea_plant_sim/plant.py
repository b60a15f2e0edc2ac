"""Simulated DEA plant: amplifier limit, eq. (15) dynamics and laser sensor.

:class:`DeaPlant` is what a simulation node ticks: each :meth:`DeaPlant.step`
clips the voltage command to the amplifier's range, holds it over the tick
(zero-order hold, as the paper's 16-bit DAC and Trek amplifier do) and
advances the state of eq. (A.1) with :class:`ExponentialEulerStepper`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
from dea_plant_sim.integrator import ExponentialEulerStepper
from dea_plant_sim.model import (
    POSITION_INDEX,
    STATE_SIZE,
    VELOCITY_INDEX,
    DeaModelParams,
    SiParams,
    dea_dynamics,
    dea_jacobian,
)
from dea_plant_sim.sensor import LaserSensor

FloatArray = NDArray[np.float64]

DEFAULT_PARAMS: Final[DeaModelParams] = DeaModelParams()
"""Table 1 of the paper."""
DEFAULT_MIN_VOLTAGE: Final[float] = 0.0
"""Lowest amplifier output (V)."""


def validate_voltage_limits(min_voltage: float, max_voltage: float) -> None:
    """ValueError unless the amplifier's range is finite with 0 <= min_voltage < max_voltage."""
    if not (math.isfinite(min_voltage) and math.isfinite(max_voltage)):
        msg = f"voltage limits must be finite, got [{min_voltage!r}, {max_voltage!r}] V"
        raise ValueError(msg)
    if not 0.0 <= min_voltage < max_voltage:
        msg = (
            "voltage limits must satisfy 0 <= min_voltage < max_voltage, got "
            f"[{min_voltage!r}, {max_voltage!r}] V"
        )
        raise ValueError(msg)


class DeaPlant:
    """The planar DEA of the paper, as a discrete-time simulated plant.

    Args:
        params: Model parameters in the paper's units (validated).
        min_voltage: Lowest voltage the amplifier can apply (V).
        max_voltage: Highest voltage the amplifier can apply (V).
        sensor: Position sensor; a default :class:`LaserSensor` if None.
        substeps: Integrator sub-steps per :meth:`step` (int >= 1).

    Raises:
        ValueError: If the parameters are invalid, the voltage limits are
            not finite with ``0 <= min_voltage < max_voltage``, or
            ``substeps`` is not an int >= 1.

    """

    def __init__(
        self,
        params: DeaModelParams = DEFAULT_PARAMS,
        *,
        min_voltage: float = DEFAULT_MIN_VOLTAGE,
        max_voltage: float = DEFAULT_MAX_VOLTAGE,
        sensor: LaserSensor | None = None,
        substeps: int = 1,
    ) -> None:
        """Validate the configuration and put the plant at rest at zero."""
        si = params.to_si()  # validates
        validate_voltage_limits(min_voltage, max_voltage)
        self._params = params
        self._si = si
        self._min_voltage = float(min_voltage)
        self._max_voltage = float(max_voltage)
        self._sensor = LaserSensor() if sensor is None else sensor
        self._stepper: ExponentialEulerStepper[SiParams] = ExponentialEulerStepper(
            dea_dynamics, dea_jacobian, substeps=substeps
        )
        self._state: FloatArray = np.zeros(STATE_SIZE, dtype=np.float64)
        self._time = 0.0
        self._applied_voltage = self._clip(0.0)
        self._rejected_commands = 0

    def _clip(self, voltage: float) -> float:
        return min(max(voltage, self._min_voltage), self._max_voltage)

    def reset(self) -> None:
        """Return to rest at zero: state, time, counters, sensor noise, no external force."""
        self._si = dataclasses.replace(self._si, external_force=0.0)
        self._state = np.zeros(STATE_SIZE, dtype=np.float64)
        self._time = 0.0
        self._applied_voltage = self._clip(0.0)
        self._rejected_commands = 0
        self._sensor.reset()

    def step(self, voltage: float, dt: float) -> None:
        """Apply a voltage command for ``dt`` seconds and advance the state.

        The command is clipped to [min_voltage, max_voltage] (the amplifier
        limit). A non-finite command is treated as 0 V (then clipped) and
        counted in :attr:`rejected_commands`. The applied voltage is held
        constant over the step.

        Args:
            voltage: Commanded voltage (V).
            dt: Step length (s), finite and > 0.

        Raises:
            ValueError: If ``dt`` is not finite and > 0 (nothing is changed).
            RuntimeError: If the state becomes non-finite, e.g. beyond
                pull-in when the voltage limit is set very high (nothing is
                changed).

        """
        if not (math.isfinite(dt) and dt > 0.0):
            msg = f"dt must be finite and > 0, got {dt!r}"
            raise ValueError(msg)
        command = float(voltage)
        rejected = not math.isfinite(command)
        applied = self._clip(0.0 if rejected else command)
        new_state = self._stepper.step(self._time, self._state, applied, dt, self._si)
        # the sum is non-finite if any component is (or the state is absurdly large)
        if not math.isfinite(float(new_state.sum())):
            msg = (
                f"plant state became non-finite at t = {self._time + dt!r} s "
                f"under {applied!r} V (electromechanical pull-in?)"
            )
            raise RuntimeError(msg)
        if rejected:
            self._rejected_commands += 1
        self._state = new_state
        self._time += dt
        self._applied_voltage = applied

    @property
    def external_force(self) -> float:
        """A force on the actuator from outside (a load, a disturbance), N along +x; 0 default."""
        return self._si.external_force

    @external_force.setter
    def external_force(self, force: float) -> None:
        """Apply ``force`` (N) from the next :meth:`step` on; ValueError if not finite."""
        if not math.isfinite(force):
            msg = f"external_force must be finite, got {force!r} N"
            raise ValueError(msg)
        self._si = dataclasses.replace(self._si, external_force=float(force))

    @property
    def output_stopped(self) -> bool:
        """Whether the amplifier's output is stopped now (an emergency stop): never, here.

        A plant whose amplifier can be stopped says so here, as ``plant_sim`` and the hardware
        driver flag their samples (``Displacement.output_stopped``).
        """
        return False

    def measure(self) -> float:
        """Return the sensor reading of the current position (m)."""
        return self._sensor.measure(self.position)

    @property
    def params(self) -> DeaModelParams:
        """Model parameters in the paper's units."""
        return self._params

    @property
    def si_params(self) -> SiParams:
        """Model parameters in SI units."""
        return self._si

    @property
    def sensor(self) -> LaserSensor:
        """The position sensor."""
        return self._sensor

    @property
    def min_voltage(self) -> float:
        """Lowest amplifier output (V)."""
        return self._min_voltage

    @property
    def max_voltage(self) -> float:
        """Highest amplifier output (V)."""
        return self._max_voltage

    @property
    def substeps(self) -> int:
        """Integrator sub-steps per :meth:`step`."""
        return self._stepper.substeps

    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        return self._time

    @property
    def state(self) -> FloatArray:
        """Copy of the state ``[z1, z2, z3, z4, x, x']`` of eq. (A.1) (m, m/s)."""
        return self._state.copy()

    @property
    def position(self) -> float:
        """True actuator displacement x (m)."""
        return float(self._state[POSITION_INDEX])

    @property
    def velocity(self) -> float:
        """True actuator velocity x' (m/s)."""
        return float(self._state[VELOCITY_INDEX])

    @property
    def applied_voltage(self) -> float:
        """Voltage held over the most recent step (V); the clipped 0 V before any."""
        return self._applied_voltage

    @property
    def rejected_commands(self) -> int:
        """Number of non-finite commands since the last reset."""
        return self._rejected_commands


def simulate_open_loop(
    voltages: ArrayLike,
    dt: float,
    params: DeaModelParams = DEFAULT_PARAMS,
    substeps: int = 1,
    *,
    min_voltage: float = DEFAULT_MIN_VOLTAGE,
    max_voltage: float = DEFAULT_MAX_VOLTAGE,
) -> FloatArray:
    """Drive a fresh :class:`DeaPlant` with a voltage sequence, one value per step.

    Each voltage is held (zero-order hold) for ``dt`` and goes through the
    plant's amplifier clipping, like :meth:`DeaPlant.step`.

    Args:
        voltages: Commanded voltages (V), a 1-D sequence.
        dt: Step length (s), finite and > 0.
        params: Model parameters in the paper's units.
        substeps: Integrator sub-steps per step.
        min_voltage: Lowest amplifier output (V).
        max_voltage: Highest amplifier output (V).

    Returns:
        The true position (m) after each step, same length as ``voltages``.

    Raises:
        ValueError: If ``voltages`` is not 1-D, or as for :class:`DeaPlant`.

    """
    commands = np.asarray(voltages, dtype=np.float64)
    if commands.ndim != 1:
        msg = f"voltages must be 1-D, got shape {commands.shape}"
        raise ValueError(msg)
    plant = DeaPlant(params, min_voltage=min_voltage, max_voltage=max_voltage, substeps=substeps)
    positions = np.empty(commands.shape[0], dtype=np.float64)
    for i, command in enumerate(commands.tolist()):
        plant.step(command, dt)
        positions[i] = plant.position
    return positions
