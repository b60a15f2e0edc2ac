"""PID position control with output limits and anti-windup: the paper's comparison baseline.

u = kp e + ki integral(e) + kd de/dt (the form of eq. 3 with the reference in place of the proxy),
e = x_d - x, the derivative a backward difference of the error, optionally low-pass filtered.

Anti-windup is conditional integration ("clamping"): while the output sits at a limit, the
integrator does not integrate errors that would push it further into that limit, and the
integral term itself is kept inside the output limits. Without it (``anti_windup=False``) the
integrator winds up during saturation and the loop overshoots on recovery.

The update is written once (:func:`pid_update`), for one loop (:class:`PidController`) and for
a batch of loops with gains of their own (:class:`PidBatch`).

Units: e in m, dt in s, output in N; kp N/m, ki N/(m s), kd N s/m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, NamedTuple

import numpy as np

from dea_controller.laws.base import (
    CheckedController,
    ControllerTerms,
    require_finite,
    require_non_negative,
)
from dea_controller.laws.batch import BatchController, State
from dea_controller.laws.catalogue import PID
from dea_controller.laws.elementwise import FloatArray, Value, clamp, exp, select


@dataclass(frozen=True)
class PidGains:
    """PID gains, each finite and non-negative."""

    kp: float  # N/m
    ki: float  # N/(m s)
    kd: float  # N s/m

    def __post_init__(self) -> None:
        """Refuse a negative or non-finite gain, naming it."""
        for name in ("kp", "ki", "kd"):
            require_non_negative(name, float(getattr(self, name)))


# Tuned like the PBSMC defaults, with the same optimiser, cost and cases
# (dea_controller.experiments.tuning, docs/tuning.md).
DEFAULT_PID_GAINS = PidGains(kp=101.0, ki=1.67e4, kd=0.0752)


@dataclass(frozen=True)
class OutputLimits:
    """Closed interval the output is clamped to, N."""

    lower: float
    upper: float

    def __post_init__(self) -> None:
        """Refuse an empty or non-finite interval."""
        require_finite("output lower limit", self.lower)
        require_finite("output upper limit", self.upper)
        if not self.lower < self.upper:
            msg = f"output limits must satisfy lower < upper, got [{self.lower}, {self.upper}]"
            raise ValueError(msg)

    def clamp(self, value: float) -> float:
        """``value`` limited to the interval."""
        return min(max(value, self.lower), self.upper)


class PidState(NamedTuple, Generic[Value]):
    """What the law keeps from one sample to the next."""

    integral: Value  # the I term itself, N (so a change of ki is bumpless)
    derivative: Value  # filtered de/dt, m/s
    error: Value  # e_k = x_d - x, m


class PidUpdate(NamedTuple, Generic[Value]):
    """One sample's output and terms."""

    output: Value  # clamped, N
    unsaturated: Value  # before the clamp, N
    p_term: Value  # N
    d_term: Value  # N
    state: PidState[Value]


def pid_update(
    gains: tuple[Value, Value, Value],
    limits: OutputLimits,
    anti_windup: bool,
    derivative_time_constant: float,
    previous: PidState[Value],
    error: Value,
    dt: Value,
) -> PidUpdate[Value]:
    """One PID step: ``gains`` (kp, ki, kd), ``error`` e_k (m), ``dt`` (s) since the last sample.

    Pass the error itself as ``previous.error`` on a law's first step (no rate to take).
    """
    kp, ki, kd = gains
    lower, upper = limits.lower, limits.upper
    raw_rate = (error - previous.error) / dt
    # first-order low-pass, discretised exactly for the measured dt
    tau = derivative_time_constant
    alpha = 1.0 if tau == 0.0 else 1.0 - exp(-dt / tau)
    derivative = previous.derivative + alpha * (raw_rate - previous.derivative)
    p_term = kp * error
    d_term = kd * derivative
    integral = previous.integral + ki * error * dt
    unsaturated = p_term + integral + d_term
    output = clamp(unsaturated, lower, upper)
    if anti_windup:
        # no integration that would push the output further into the limit it sits at
        pushing = ((unsaturated > upper) & (error > 0.0)) | ((unsaturated < lower) & (error < 0.0))
        integral = select(pushing, previous.integral, clamp(integral, lower, upper))
    return PidUpdate(output, unsaturated, p_term, d_term, PidState(integral, derivative, error))


class PidController(CheckedController):
    """Discrete PID with the :class:`~.base.Controller` interface."""

    kind = PID

    def __init__(
        self,
        gains: PidGains,
        limits: OutputLimits,
        *,
        anti_windup: bool = True,
        derivative_time_constant: float = 0.0,
    ) -> None:
        """Start at rest. ``derivative_time_constant`` (s) low-passes the D term; 0 = none."""
        require_non_negative("derivative_time_constant", derivative_time_constant)
        self._gains = gains
        self._limits = limits
        self._anti_windup = anti_windup
        self._tau_d = derivative_time_constant
        self._integral = 0.0  # the I term itself, N (so a change of ki is bumpless)
        self.reset()

    @property
    def gains(self) -> PidGains:
        """The gains in use."""
        return self._gains

    @gains.setter
    def gains(self, gains: PidGains) -> None:
        """Change gains between steps; the integral term (in N) is kept, so it is bumpless."""
        self._gains = gains

    @property
    def anti_windup(self) -> bool:
        """Whether conditional integration is on."""
        return self._anti_windup

    @property
    def derivative_time_constant(self) -> float:
        """Low-pass time constant of the D term, s (0 = unfiltered)."""
        return self._tau_d

    @property
    def limits(self) -> OutputLimits:
        """The output limits in use."""
        return self._limits

    @limits.setter
    def limits(self, limits: OutputLimits) -> None:
        """Change the output limits between steps."""
        self._limits = limits
        if self._anti_windup:
            self._integral = limits.clamp(self._integral)

    def reset(self) -> None:
        """Clear the integrator and the error history."""
        self._integral = 0.0  # the I term itself, N (so a change of ki is bumpless)
        self._error_prev: float | None = None
        self._derivative = 0.0  # filtered de/dt, m/s
        self._terms = ControllerTerms()

    def _step(self, reference: float, measurement: float, dt: float) -> float:
        """Advance one sample; return the clamped output, N. The terms: P, I and D."""
        g = self._gains
        error = reference - measurement
        previous = PidState(
            self._integral,
            self._derivative,
            error if self._error_prev is None else self._error_prev,
        )
        update = pid_update(
            (g.kp, g.ki, g.kd), self._limits, self._anti_windup, self._tau_d, previous, error, dt
        )
        self._integral, self._derivative, self._error_prev = update.state
        self._terms = ControllerTerms(
            saturated=update.output != update.unsaturated,
            unsaturated_output=update.unsaturated,
            p_term=update.p_term,
            i_term=self._integral,
            d_term=update.d_term,
        )
        return update.output


class PidBatch(BatchController):
    """B PID loops stepped together, each with gains of its own: the batched controller.

    The same law as :class:`PidController` (the same :func:`pid_update`), over (B,) arrays; the
    loops share their output limits, anti-windup and D filter. The bookkeeping (inactive loops,
    resets by mask) is :class:`~.batch.BatchController`'s.
    """

    kind = PID

    def __init__(self, controllers: Sequence[PidController]) -> None:
        """The batch of ``controllers``' gains, all at rest; ValueError if they differ otherwise."""
        super().__init__(len(controllers), len(PidState._fields))
        first = controllers[0]
        shared = (first.limits, first.anti_windup, first.derivative_time_constant)
        if any(
            (c.limits, c.anti_windup, c.derivative_time_constant) != shared for c in controllers
        ):
            msg = "a PID batch shares its output limits, anti_windup and derivative_time_constant"
            raise ValueError(msg)
        self._limits, self._anti_windup, self._tau_d = shared
        self._gains = tuple(
            np.array([getattr(c.gains, name) for c in controllers], dtype=np.float64)
            for name in ("kp", "ki", "kd")
        )

    def _update(
        self, previous: State, error: FloatArray, dt: FloatArray
    ) -> tuple[FloatArray, FloatArray, State]:
        kp, ki, kd = self._gains
        update = pid_update(
            (kp, ki, kd),
            self._limits,
            self._anti_windup,
            self._tau_d,
            PidState(*previous),
            error,
            dt,
        )
        return update.output, update.unsaturated, tuple(update.state)
