"""The one interface every control law implements, and the telemetry it exposes."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class ControllerTerms:
    """Internal terms of the last step, for telemetry (``dea_interfaces/ControllerState``).

    A controller fills the fields of its own law and leaves the others at zero.
    """

    saturated: bool = False
    # PBSMC (paper eqs. 1-13)
    proxy_position: float = 0.0  # x_p, m
    proxy_integral: float = 0.0  # a, eq. (4), m s
    sliding_variable: float = 0.0  # sigma, eq. (5), m
    proxy_sliding_variable: float = 0.0  # sigma_1, eq. (6), m
    unsaturated_output: float = 0.0  # f* before the bound, N
    # PID (eq. 3 for a plain PID)
    p_term: float = 0.0  # N
    i_term: float = 0.0  # N
    d_term: float = 0.0  # N


class Controller(Protocol):
    """A discrete-time position controller: the shape shared by PBSMC, PID and open loop.

    ``step`` takes the reference x_d and the measured position x (m) at one sample and the
    measured time since the previous sample (s), and returns the actuation force command f (N).
    """

    kind: str

    def reset(self) -> None:
        """Forget all state, as if no sample had been seen."""

    def step(self, reference: float, measurement: float, dt: float) -> float:
        """Advance one sample and return the output, N."""

    @property
    def terms(self) -> ControllerTerms:
        """The internal terms of the last ``step``."""


class CheckedController(ABC):
    """A :class:`Controller` whose law sees only inputs it can use, and keeps its last terms.

    :meth:`step` refuses what no law can use (:func:`check_step_inputs`) and hands the rest to
    the law's :meth:`_step`, which leaves the step's terms in ``_terms``.
    """

    kind: str
    _terms: ControllerTerms = ControllerTerms()  # before the first step: none

    @property
    def terms(self) -> ControllerTerms:
        """The internal terms of the last ``step`` (its law's fields; the others zero)."""
        return self._terms

    def step(self, reference: float, measurement: float, dt: float) -> float:
        """Advance one sample and return the output, N; ValueError for unusable inputs."""
        check_step_inputs(reference, measurement, dt)
        return self._step(reference, measurement, dt)

    @abstractmethod
    def _step(self, reference: float, measurement: float, dt: float) -> float:
        """The law's step of checked inputs: its output, N, its terms in ``_terms``."""


def require_finite(name: str, value: float) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is a finite number."""
    if not math.isfinite(value):
        msg = f"{name} must be finite, got {value!r}"
        raise ValueError(msg)


def require_positive(name: str, value: float, why: str = "") -> None:
    """Raise ValueError naming ``name`` unless ``value`` is finite and > 0."""
    if not (math.isfinite(value) and value > 0.0):
        msg = f"{name} must be positive and finite{why}, got {value!r}"
        raise ValueError(msg)


def require_non_negative(name: str, value: float) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is finite and >= 0."""
    if not (math.isfinite(value) and value >= 0.0):
        msg = f"{name} must be non-negative and finite, got {value!r}"
        raise ValueError(msg)


def check_step_inputs(reference: float, measurement: float, dt: float) -> None:
    """Refuse inputs no control law can use: a node filters them before calling ``step``."""
    require_finite("reference", reference)
    require_finite("measurement", measurement)
    require_positive("dt", dt)
