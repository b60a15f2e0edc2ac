"""What a run does to the simulated plant besides its commands: a push, an e-stop, dropouts.

Times are s of plant time, from the run's first sample (lockstep: trajectory time).

- A push: ``push_force`` N along +x (negative: against the actuation force) over
  [``push_start``, ``push_start + push_duration``), as a load or a finger would.
- An e-stop: the amplifier's output held at 0 V over [``estop_start``, ``estop_start +
  estop_duration``) whatever it is commanded (a driver's or a hand's emergency stop); the
  samples taken meanwhile say so (``Displacement.output_stopped``, as the hardware driver's do
  under a latched stop), and the controller rests its law on them.
- Dropouts: from ``dropout_start`` on, the sensor is silent for ``dropout_length`` s out of every
  ``dropout_every`` s: no sample is taken or published, the plant runs on under the command in
  force, and the controller steps over the gap, as on a rig whose sensor or device stalls.

``plant_sim`` applies all three (parameters of the same names) and the ROS-free regimes of
``dea_controller.experiments.regimes`` use the same schedule, so a recorded run and a simulated
one see the same events.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from dea_interfaces.parameters import ANY, NON_NEGATIVE, ParameterSpec, ParameterValue

# s: a plant's time is a sum of float steps (1.2499999999999 after 1250 steps of 1 ms); an
# instant this close to an edge is taken as on it, so every path decides an edge the same way
_EDGE = 1e-9


def _within(t: float, start: float, duration: float) -> bool:
    """Whether ``t`` lies in [start, start + duration), edges decided to within ``_EDGE``."""
    return start <= t + _EDGE < start + duration


@dataclass(frozen=True)
class Disturbances:
    """A push, an e-stop and a dropout pattern; the defaults disturb nothing."""

    push_force: float = 0.0  # N
    push_start: float = 0.0  # s
    push_duration: float = 0.0  # s
    estop_start: float = 0.0  # s
    estop_duration: float = 0.0  # s; 0 = no e-stop
    dropout_every: float = 0.0  # s; 0 = no dropouts
    dropout_length: float = 0.0  # s
    dropout_start: float = 0.0  # s

    def __post_init__(self) -> None:
        """Refuse a non-finite or negative time, a non-finite force, a silence of all time."""
        if not math.isfinite(self.push_force):
            msg = f"push_force must be finite, got {self.push_force!r} N"
            raise ValueError(msg)
        for name in (
            "push_start",
            "push_duration",
            "estop_start",
            "estop_duration",
            "dropout_every",
            "dropout_length",
            "dropout_start",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                msg = f"{name} must be finite and >= 0 s, got {value!r}"
                raise ValueError(msg)
        if self.dropout_every > 0.0 and not self.dropout_length < self.dropout_every:
            msg = (
                f"dropout_length must be shorter than dropout_every, got {self.dropout_length} s "
                f"of every {self.dropout_every} s"
            )
            raise ValueError(msg)

    def force_at(self, t: float) -> float:
        """The push at plant time ``t`` (s), N."""
        pushed = _within(t, self.push_start, self.push_duration)
        return self.push_force if pushed else 0.0

    def stopped_at(self, t: float) -> bool:
        """Whether the e-stop holds the amplifier's output at 0 V at plant time ``t`` (s)."""
        return _within(t, self.estop_start, self.estop_duration)

    @property
    def event(self) -> tuple[float, float] | None:
        """s, s: when the e-stop (or else the push) begins and ends; None: neither."""
        if self.estop_duration > 0.0:
            return (self.estop_start, self.estop_start + self.estop_duration)
        if self.push_duration > 0.0:
            return (self.push_start, self.push_start + self.push_duration)
        return None

    def silent_at(self, t: float) -> bool:
        """Whether the sensor takes no sample at plant time ``t`` (s)."""
        if self.dropout_every <= 0.0 or t < self.dropout_start:
            return False
        # a sample on an edge of the silence is at or after it, whatever the float rounding
        phase = math.fmod(t - self.dropout_start + 1e-9, self.dropout_every) - 1e-9
        return phase < self.dropout_length - 1e-9

    @classmethod
    def from_parameters(cls, value: Mapping[str, ParameterValue]) -> Disturbances:
        """From ``plant_sim``'s parameters of :data:`PARAMETERS`; ValueError says what is wrong."""
        return cls(**{spec.name: float(value[spec.name]) for spec in PARAMETERS})


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "push_force",
        0.0,
        "along +x pushed on the actuator (negative: against it)",
        read_only=True,
        unit="N",
        allowed=ANY,
    ),
    *(
        ParameterSpec(name, 0.0, description, read_only=True, unit="s", allowed=NON_NEGATIVE)
        for name, description in (
            ("push_start", "when the push begins, after the run's first sample"),
            ("push_duration", "how long the push lasts (0 = no push)"),
            (
                "estop_start",
                "when the e-stop begins holding the output at 0 V (its samples flagged), after "
                "the run's first sample",
            ),
            ("estop_duration", "how long the e-stop lasts (0 = no e-stop)"),
            ("dropout_every", "the sensor falls silent once every this long (0 = never)"),
            ("dropout_length", "length of each silence: no samples taken"),
            ("dropout_start", "when the first silence begins, after the run's first sample"),
        )
    ),
)
